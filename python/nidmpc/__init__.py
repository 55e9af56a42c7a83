"""nidmpc: parametric MPC for the near-identity diffeomorphism of differential-drive robots.

Implements Glotfelter and Egerstedt, "A Parametric MPC Approach to Balancing the Cost of
Abstraction for Differential-Drive Mobile Robots": the NID maps, the static selection l*, and a
PMPC solver that picks l and the horizon dt online (CVODES or RK4 adjoint sweeps).
"""

from __future__ import annotations

from nidmpc._core import (
    CompiledProblem,
    CvodesMethod,
    EllipseReference,
    FleetResult,
    FleetSolver,
    IntegrationError,
    RobotProfile,
    Solver,
    SolveResult,
    SolverMethod,
    SolverSettings,
    SolverStatus,
    SweepResult,
    TrackingProblem,
    __version__,
    abstraction_cost,
    maneuverability_cost,
    nid_point,
    optimal_static_l,
    precision_cost,
    rotation_l,
    rotation_l_inverse,
    saturate_clipped,
    saturate_scaled,
    si_to_unicycle,
    unicycle_to_si,
    unicycle_to_wheels,
    wheels_to_unicycle,
)
from nidmpc.check import CheckReport, check_problem
from nidmpc.problem import Problem

__all__ = [
    "CheckReport",
    "CompiledProblem",
    "CvodesMethod",
    "EllipseReference",
    "FleetResult",
    "FleetSolver",
    "IntegrationError",
    "Problem",
    "RobotProfile",
    "SolveResult",
    "Solver",
    "SolverMethod",
    "SolverSettings",
    "SolverStatus",
    "SweepResult",
    "TrackingProblem",
    "__version__",
    "abstraction_cost",
    "check_problem",
    "maneuverability_cost",
    "nid_point",
    "optimal_static_l",
    "precision_cost",
    "rotation_l",
    "rotation_l_inverse",
    "saturate_clipped",
    "saturate_scaled",
    "si_to_unicycle",
    "unicycle_to_si",
    "unicycle_to_wheels",
    "wheels_to_unicycle",
]
