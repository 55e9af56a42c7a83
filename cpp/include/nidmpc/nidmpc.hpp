// SPDX-License-Identifier: MIT
#pragma once

// Umbrella header of nidmpc: PMPC for the near-identity diffeomorphism (Glotfelter, Egerstedt).
#include "nidmpc/autodiff_problem.hpp"
#include "nidmpc/cvodes_sweep.hpp"
#include "nidmpc/errors.hpp"
#include "nidmpc/fleet_solver.hpp"
#include "nidmpc/problem.hpp"
#include "nidmpc/reference.hpp"
#include "nidmpc/rk4_sweep.hpp"
#include "nidmpc/robot.hpp"
#include "nidmpc/solver.hpp"
#include "nidmpc/static_selection.hpp"
#include "nidmpc/sweep.hpp"
#include "nidmpc/tracking_floor.hpp"
#include "nidmpc/tracking_problem.hpp"
#include "nidmpc/unicycle.hpp"
