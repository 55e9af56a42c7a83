// SPDX-License-Identifier: MIT
#pragma once

// Umbrella header of nidmpc: PMPC for the near-identity diffeomorphism (Glotfelter, Egerstedt).
//
// NIDMPC_WITH_CVODES says whether the CVODES backend (CvodesSweep, which needs SUNDIALS) is
// included. The CMake targets define it: nidmpc::rk4 to 0, nidmpc::cvodes and nidmpc::nidmpc
// (when SUNDIALS was found) to 1. Without it, it is 1 exactly when <cvodes/cvodes.h> is on the
// include path. Every header but nidmpc/cvodes_sweep.hpp needs only Eigen.
#if !defined(NIDMPC_WITH_CVODES)
#if defined(__has_include)
#if __has_include(<cvodes/cvodes.h>)
#define NIDMPC_WITH_CVODES 1
#endif
#endif
#endif
#if !defined(NIDMPC_WITH_CVODES)
#define NIDMPC_WITH_CVODES 0
#endif

#include "nidmpc/autodiff_problem.hpp"
#if NIDMPC_WITH_CVODES
#include "nidmpc/cvodes_sweep.hpp"
#endif
#include "nidmpc/errors.hpp"
#include "nidmpc/problem.hpp"
#include "nidmpc/reference.hpp"
#include "nidmpc/rk4_sweep.hpp"
#include "nidmpc/robot.hpp"
#include "nidmpc/solver.hpp"
#include "nidmpc/static_selection.hpp"
#include "nidmpc/sweep.hpp"
#include "nidmpc/tracking_problem.hpp"
#include "nidmpc/unicycle.hpp"
// FleetSolver and TrackingFloorSweep report failures by exceptions (not yet by statuses), so they
// are left out where exceptions are off.
#if defined(__cpp_exceptions)
#include "nidmpc/fleet_solver.hpp"
#include "nidmpc/tracking_floor.hpp"
#endif
