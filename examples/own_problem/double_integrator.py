"""A double integrator with a free horizon, whose optimum is known in closed form.

State x = [q, v] (position, velocity), q̇ = v, v̇ = u with the open-loop input u(t) = a0 + a1 t
over the horizon (p = [a0, a1], t0 = 0), running cost L = w (q² + v² + ρ u²) and horizon cost
C(Δt) = c / Δt. The trajectory is a cubic in t, so J(p, Δt) = pᵀ H(Δt) p + 2 g(Δt)ᵀ p + r(Δt) +
c / Δt with polynomial H, g, r: for each Δt the best p solves H p = -g, and the best Δt is where
the reduced cost's derivative L(x(Δt), p*(Δt), Δt) - c / Δt² (envelope theorem) is zero.
``analytic_optimum`` computes that with NumPy's polynomials and a bisection, independently of
nidmpc; ``main`` solves the same problem symbolically with a default ``nidmpc.Solver``.

Run: ``python examples/own_problem/double_integrator.py``.
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np
from numpy.polynomial import Polynomial

import nidmpc
from nidmpc.symbolic import compile_problem

WEIGHT = 10.0  #: w in L = w (q² + v² + ρ u²)
RHO = 1.0  #: ρ, the weight of u² against the state's
HORIZON_WEIGHT = 10.0  #: c in C(Δt) = c / Δt
X0 = np.array([1.0, 0.0])  #: start at rest 1 m from the origin
P0 = np.array([0.0, 0.0])  #: the solver's initial guess
DT0 = 1.0


def dynamics(x: Any, p: Any, t: Any) -> list[Any]:
    return [x[1], p[0] + p[1] * t]


def running_cost(x: Any, p: Any, t: Any) -> Any:
    u = p[0] + p[1] * t
    return WEIGHT * (x[0] ** 2 + x[1] ** 2 + RHO * u**2)


def horizon_cost(dt: Any) -> Any:
    return HORIZON_WEIGHT / dt


def problem(cache: str | os.PathLike[str] | None = None) -> nidmpc.CompiledProblem:
    return compile_problem(
        2,
        2,
        dynamics=dynamics,
        running_cost=running_cost,
        horizon_cost=horizon_cost,
        name="double_integrator",
        cache=cache,
    )


def analytic_optimum(x0: np.ndarray = X0) -> tuple[np.ndarray, float, float]:
    """(p*, Δt*, J*) of the continuous problem from x0 at t0 = 0, in closed form."""
    s = Polynomial([0.0, 1.0])
    # q, v and u as (constant part, coefficient of a0, coefficient of a1), polynomials in s.
    q = (x0[0] + x0[1] * s, s**2 / 2, s**3 / 6)
    v = (Polynomial([x0[1]]), s, s**2 / 2)
    u = (Polynomial([0.0]), Polynomial([1.0]), s)

    def inner(i: int, j: int) -> Polynomial:
        """∫_0^T of the (i, j) product of L's terms, as a polynomial in T."""
        integrand = WEIGHT * (q[i] * q[j] + v[i] * v[j] + RHO * u[i] * u[j])
        return integrand.integ()

    h = [[inner(i, j) for j in (1, 2)] for i in (1, 2)]
    g = [inner(0, j) for j in (1, 2)]

    def best_p(T: float) -> np.ndarray:
        hm = np.array([[h[i][j](T) for j in range(2)] for i in range(2)])
        return np.asarray(np.linalg.solve(hm, -np.array([g[0](T), g[1](T)])), dtype=float)

    def cost(p: np.ndarray, T: float) -> float:
        qT = q[0] + p[0] * q[1] + p[1] * q[2]
        vT = v[0] + p[0] * v[1] + p[1] * v[2]
        uT = u[0] + p[0] * u[1] + p[1] * u[2]
        return float(WEIGHT * (qT**2 + vT**2 + RHO * uT**2).integ()(T) + HORIZON_WEIGHT / T)

    def slope(T: float) -> float:
        """dJ*/dT = L(x(T), p*(T), T) - c / T²."""
        p = best_p(T)
        qT = (q[0] + p[0] * q[1] + p[1] * q[2])(T)
        vT = (v[0] + p[0] * v[1] + p[1] * v[2])(T)
        uT = (u[0] + p[0] * u[1] + p[1] * u[2])(T)
        return float(WEIGHT * (qT**2 + vT**2 + RHO * uT**2) - HORIZON_WEIGHT / T**2)

    grid = np.linspace(0.05, 10.0, 400)
    signs = [slope(T) for T in grid]
    k = next(i for i in range(len(grid) - 1) if signs[i] < 0 <= signs[i + 1])
    lo, hi = grid[k], grid[k + 1]
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if slope(mid) < 0:
            lo = mid
        else:
            hi = mid
        if hi - lo <= 4 * np.finfo(float).eps * hi:
            break
    T = 0.5 * (lo + hi)
    p = best_p(T)
    return p, T, cost(p, T)


def main() -> None:
    solver = nidmpc.Solver(problem())
    result = solver.solve(X0, 0.0, P0, DT0)
    p, dt, cost = analytic_optimum()
    print(f"nidmpc (default solver): {result}")
    print(f"analytic optimum:        p = {p}, dt = {dt:.12f}, cost = {cost:.12f}")
    print(
        f"differences: |p| {np.max(np.abs(result.p - p)):.2e}, dt {abs(result.dt - dt):.2e}, "
        f"cost {abs(result.cost - cost):.2e}"
    )


if __name__ == "__main__":
    main()
