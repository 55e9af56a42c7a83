"""The paper's problem (``nidmpc.TrackingProblem`` with its ellipse) written symbolically.

The same f, L and C as the hand-written C++ problem: the NID point tracks the ellipse
r(t) = c + [a cos(ωt + φ), b sin(ωt + φ)] with u_si = k (r - x_si) + ṙ, [v, w] = R_l(θ)⁻¹ u_si,
L = (1 - β) ((l_w / r_w) w)² + β l² and C(Δt) = c_h / Δt. A template for a problem of your own
(change the reference, the controller or the costs), and what the tests and
bench/symbolic_problem.py compare with the hand-written problem.
"""

from __future__ import annotations

import os
from typing import Any

import casadi as ca

from nidmpc._core import CompiledProblem, EllipseReference, RobotProfile
from nidmpc.symbolic import compile_problem

#: The shortest l the solver may step to (m), as TrackingProblem's.
MINIMUM_L = 1e-3


def compile_tracking_problem(
    robot: RobotProfile | None = None,
    *,
    beta: float = 0.01,
    horizon_weight: float = 1.0,
    gain: float = 1.0,
    reference: EllipseReference | None = None,
    cache: str | os.PathLike[str] | None = None,
) -> CompiledProblem:
    """The compiled equivalent of TrackingProblem(robot, beta=..., horizon_weight=..., gain=...,
    reference=...) (an EllipseReference or None for the paper's ellipse)."""
    robot = robot if robot is not None else RobotProfile.gritsbot()
    e = reference if reference is not None else EllipseReference()
    wheel_weight = (1.0 - beta) * (robot.base_length / robot.wheel_radius) ** 2

    def inputs(x: Any, p: Any, t: Any) -> tuple[Any, Any]:
        l = p[0]
        angle = e.omega * t + e.phase
        r = (e.center_x + e.a * ca.cos(angle), e.center_y + e.b * ca.sin(angle))
        rdot = (-e.a * e.omega * ca.sin(angle), e.b * e.omega * ca.cos(angle))
        c, s = ca.cos(x[2]), ca.sin(x[2])
        e1 = gain * (r[0] - x[0] - l * c) + rdot[0]
        e2 = gain * (r[1] - x[1] - l * s) + rdot[1]
        return c * e1 + s * e2, (-s * e1 + c * e2) / l

    def dynamics(x: Any, p: Any, t: Any) -> list[Any]:
        v, w = inputs(x, p, t)
        return [v * ca.cos(x[2]), v * ca.sin(x[2]), w]

    def running_cost(x: Any, p: Any, t: Any) -> Any:
        _, w = inputs(x, p, t)
        return wheel_weight * w**2 + beta * p[0] ** 2

    return compile_problem(
        3,
        1,
        dynamics=dynamics,
        running_cost=running_cost,
        horizon_cost=lambda dt: horizon_weight / dt,
        parameter_lower_bound=[MINIMUM_L],
        name="paper_tracking",
        cache=cache,
    )
