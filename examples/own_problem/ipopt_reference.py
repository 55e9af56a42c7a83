"""An independent optimum of a PMPC problem: CasADi's IPOPT on the same RK4 discretisation.

nidmpc's RK4 backend minimises the J of a fixed-step RK4 scheme (the RK4 quadrature of L plus
C(Δt), with Δt entering through the step h = Δt / N). Here that J is written out as one CasADi
expression in z = [p; Δt] (N steps of four stages, at the same stage times) and minimised by
IPOPT with CasADi's exact derivatives and Hessian: the model is the user's, but the integration,
the derivatives and the optimiser are not nidmpc's.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import casadi as ca
import numpy as np


def rk4_cost(
    n: int,
    m: int,
    dynamics: Callable[[Any, Any, Any], Any],
    running_cost: Callable[[Any, Any, Any], Any],
    horizon_cost: Callable[[Any], Any],
    x0: Sequence[float],
    t0: float,
    steps: int = 50,
) -> tuple[ca.MX, ca.MX]:
    """(z, J(z)): the RK4-`steps` cost as a CasADi expression in z = [p; Δt]."""
    # One RK4 step as an SX function, applied `steps` times in an MX graph (a small graph for
    # IPOPT's exact Hessian, where one SX expression of all steps takes long to differentiate).
    xs, qs = ca.SX.sym("x", n), ca.SX.sym("q")
    ps, hs, ts = ca.SX.sym("p", m), ca.SX.sym("h"), ca.SX.sym("t")

    def fl(x: ca.SX, t: ca.SX) -> tuple[ca.SX, ca.SX]:
        f = dynamics(x, ps, t)
        return (ca.vertcat(*f) if isinstance(f, (list, tuple)) else f), running_cost(x, ps, t)

    k1, l1 = fl(xs, ts)
    k2, l2 = fl(xs + hs / 2 * k1, ts + hs / 2)
    k3, l3 = fl(xs + hs / 2 * k2, ts + hs / 2)
    k4, l4 = fl(xs + hs * k3, ts + hs)
    step = ca.Function(
        "rk4_step",
        [xs, qs, ps, hs, ts],
        [xs + hs / 6 * (k1 + 2 * k2 + 2 * k3 + k4), qs + hs / 6 * (l1 + 2 * l2 + 2 * l3 + l4)],
    )
    z = ca.MX.sym("z", m + 1)
    p, dt = z[:m], z[m]
    h = dt / steps
    x: Any = ca.MX(ca.DM(np.asarray(x0, dtype=float)))
    quadrature: Any = ca.MX(0)
    for k in range(steps):
        x, quadrature = step(x, quadrature, p, h, t0 + k * h)
    return z, quadrature + horizon_cost(dt)


def optimum(
    n: int,
    m: int,
    dynamics: Callable[[Any, Any, Any], Any],
    running_cost: Callable[[Any, Any, Any], Any],
    horizon_cost: Callable[[Any], Any],
    x0: Sequence[float],
    t0: float,
    p0: Sequence[float],
    dt0: float,
    *,
    steps: int = 50,
    p_lower: Sequence[float] | None = None,
    dt_lower: float = 1e-3,
) -> tuple[np.ndarray, float, float]:
    """(p*, Δt*, J*) by IPOPT from (p0, Δt0), to a tolerance of 1e-12."""
    z, cost = rk4_cost(n, m, dynamics, running_cost, horizon_cost, x0, t0, steps)
    solver = ca.nlpsol(
        "reference",
        "ipopt",
        {"x": z, "f": cost},
        {"ipopt.tol": 1e-12, "ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes"},
    )
    lower = list(p_lower) if p_lower is not None else [-np.inf] * m
    solution = solver(x0=[*p0, dt0], lbx=[*lower, dt_lower], ubx=[np.inf] * (m + 1))
    if not solver.stats()["success"]:
        raise RuntimeError(f"IPOPT did not converge: {solver.stats()['return_status']}")
    zs = np.asarray(solution["x"], dtype=float).reshape(-1)
    return zs[:m], float(zs[m]), float(solution["f"])
