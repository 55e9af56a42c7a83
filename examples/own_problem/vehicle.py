"""A 6-state vehicle (dynamic bicycle model) returning to a lane, with PMPC-chosen gains.

State [X, Y, ψ, v_x, v_y, r]: position (m), heading (rad), longitudinal and lateral speed in
the body frame (m/s) and yaw rate (rad/s). Linear tyres: lateral forces C_f α_f and C_r α_r with
slip angles α_f = δ - (v_y + l_f r) / v_x and α_r = -(v_y - l_r r) / v_x. The steering is the
lane-keeping feedback δ = -k_y Y - k_ψ ψ with p = [k_y, k_ψ] (the lane is Y = 0), the speed is
held by a = k_v (v_ref - v_x). Running cost L = Y² + q_ψ ψ² + ρ δ² + β ‖p‖², horizon cost
C(Δt) = c / Δt. The independent optimum is IPOPT's on the same RK4 discretisation
(ipopt_reference.py).

Run: ``python examples/own_problem/vehicle.py``.
"""

from __future__ import annotations

import os
from typing import Any

import casadi as ca
import numpy as np
from ipopt_reference import optimum

import nidmpc
from nidmpc.symbolic import compile_problem

MASS, YAW_INERTIA = 1500.0, 2500.0  #: kg, kg m²
LF, LR = 1.2, 1.4  #: distances of the axles from the centre of mass (m)
CF, CR = 8.0e4, 8.0e4  #: cornering stiffnesses (N/rad)
V_REF, SPEED_GAIN = 10.0, 1.0  #: reference speed (m/s) and its gain (1/s)
HEADING_WEIGHT, STEER_WEIGHT, GAIN_WEIGHT = 1.0, 10.0, 0.05  #: q_ψ, ρ, β
HORIZON_WEIGHT = 0.2  #: c
X0 = np.array([0.0, 1.0, 0.0, 10.0, 0.0, 0.0])  #: 1 m off the lane, straight, at speed
P0, DT0 = np.array([0.1, 0.5]), 2.0


def steering(x: Any, p: Any) -> Any:
    return -p[0] * x[1] - p[1] * x[2]


def dynamics(x: Any, p: Any, t: Any) -> list[Any]:
    _, _, psi, vx, vy, r = (x[i] for i in range(6))
    delta = steering(x, p)
    front = CF * (delta - (vy + LF * r) / vx)
    rear = CR * (-(vy - LR * r) / vx)
    return [
        vx * ca.cos(psi) - vy * ca.sin(psi),
        vx * ca.sin(psi) + vy * ca.cos(psi),
        r,
        SPEED_GAIN * (V_REF - vx) + r * vy,
        (front * ca.cos(delta) + rear) / MASS - r * vx,
        (LF * front * ca.cos(delta) - LR * rear) / YAW_INERTIA,
    ]


def running_cost(x: Any, p: Any, t: Any) -> Any:
    delta = steering(x, p)
    return (
        x[1] ** 2
        + HEADING_WEIGHT * x[2] ** 2
        + STEER_WEIGHT * delta**2
        + GAIN_WEIGHT * (p[0] ** 2 + p[1] ** 2)
    )


def horizon_cost(dt: Any) -> Any:
    return HORIZON_WEIGHT / dt


def problem(cache: str | os.PathLike[str] | None = None) -> nidmpc.CompiledProblem:
    return compile_problem(
        6,
        2,
        dynamics=dynamics,
        running_cost=running_cost,
        horizon_cost=horizon_cost,
        name="vehicle",
        cache=cache,
    )


def reference_optimum(steps: int = 50) -> tuple[np.ndarray, float, float]:
    return optimum(6, 2, dynamics, running_cost, horizon_cost, X0, 0.0, P0, DT0, steps=steps)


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
