"""A unicycle whose NID point tracks a circle, with a running cost other than the paper's.

State [x, y, θ], parameter p = [l] (the NID distance) as in the paper, but the reference is the
circle r(t) = R [cos ωt, sin ωt] and the running cost weighs the robot's speeds and how far its
centre (not its NID point) is from the reference:
L = ρ_v v² + ρ_w w² + q ‖r(t) - (x, y)‖², with C(Δt) = c / Δt. The controller is the paper's:
u_si = k (r - x_si) + ṙ mapped to [v, w] by the inverse NID map. The independent optimum is
IPOPT's on the same RK4 discretisation (ipopt_reference.py).

Run: ``python examples/own_problem/unicycle_circle.py``.
"""

from __future__ import annotations

import os
from typing import Any

import casadi as ca
import numpy as np
from ipopt_reference import optimum

import nidmpc
from nidmpc.symbolic import compile_problem

RADIUS, OMEGA, GAIN = 0.5, 0.2, 1.0  #: the circle (m, rad/s) and the tracking gain k
SPEED_WEIGHT, TURN_WEIGHT, ERROR_WEIGHT = 1.0, 0.2, 10.0  #: ρ_v, ρ_w, q
HORIZON_WEIGHT = 0.2  #: c
L_MIN = 1e-3  #: the edge of l's domain (m)
X0 = np.array([0.6, -0.1, 1.2])
P0, DT0 = np.array([0.1]), 1.0


def inputs(x: Any, p: Any, t: Any) -> tuple[Any, Any]:
    """[v, w] of the NID tracking controller at state x, l = p[0], time t."""
    l = p[0]
    r = (RADIUS * ca.cos(OMEGA * t), RADIUS * ca.sin(OMEGA * t))
    rdot = (-RADIUS * OMEGA * ca.sin(OMEGA * t), RADIUS * OMEGA * ca.cos(OMEGA * t))
    c, s = ca.cos(x[2]), ca.sin(x[2])
    e1 = GAIN * (r[0] - x[0] - l * c) + rdot[0]
    e2 = GAIN * (r[1] - x[1] - l * s) + rdot[1]
    return c * e1 + s * e2, (-s * e1 + c * e2) / l


def dynamics(x: Any, p: Any, t: Any) -> list[Any]:
    v, w = inputs(x, p, t)
    return [v * ca.cos(x[2]), v * ca.sin(x[2]), w]


def running_cost(x: Any, p: Any, t: Any) -> Any:
    v, w = inputs(x, p, t)
    ex = RADIUS * ca.cos(OMEGA * t) - x[0]
    ey = RADIUS * ca.sin(OMEGA * t) - x[1]
    return SPEED_WEIGHT * v**2 + TURN_WEIGHT * w**2 + ERROR_WEIGHT * (ex**2 + ey**2)


def horizon_cost(dt: Any) -> Any:
    return HORIZON_WEIGHT / dt


def problem(cache: str | os.PathLike[str] | None = None) -> nidmpc.CompiledProblem:
    return compile_problem(
        3,
        1,
        dynamics=dynamics,
        running_cost=running_cost,
        horizon_cost=horizon_cost,
        parameter_lower_bound=[L_MIN],
        name="unicycle_circle",
        cache=cache,
    )


def reference_optimum(steps: int = 50) -> tuple[np.ndarray, float, float]:
    return optimum(
        3,
        1,
        dynamics,
        running_cost,
        horizon_cost,
        X0,
        0.0,
        P0,
        DT0,
        steps=steps,
        p_lower=[L_MIN],
    )


def main() -> None:
    result = nidmpc.Solver(problem()).solve(X0, 0.0, P0, DT0)
    p, dt, cost = reference_optimum()
    print(f"nidmpc (default solver): {result}")
    print(f"IPOPT on the same RK4:   p = {p}, dt = {dt:.12f}, cost = {cost:.12f}")
    print(
        f"differences: |p| {np.max(np.abs(result.p - p)):.2e}, dt {abs(result.dt - dt):.2e}, "
        f"cost {abs(result.cost - cost):.2e}"
    )


if __name__ == "__main__":
    main()
