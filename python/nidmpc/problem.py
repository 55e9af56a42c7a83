"""nidmpc.Problem: a PMPC problem from Python callables, with named errors and an optional check.

The compiled class (``nidmpc._core.Problem``) does the work; this subclass names a missing or
non-callable callback with the signature and shape it must have, keeps the callables (for
``nidmpc.check_problem``) and, with ``check=True``, compares every derivative it is given with
central differences once, on construction.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any, Union

import numpy as np

from nidmpc import _core

#: The callbacks of a Problem: (required, what it takes and returns).
CALLBACKS: dict[str, tuple[bool, str]] = {
    "dynamics": (True, "(x (n,), p (m,), t) -> f, shape (n,)"),
    "running_cost": (True, "(x (n,), p (m,), t) -> L, a float"),
    "horizon_cost": (True, "(dt) -> C(dt), a float"),
    "df_dx": (True, "(x (n,), p (m,), t) -> ∂f/∂x, shape (n, n)"),
    "df_dp": (True, "(x (n,), p (m,), t) -> ∂f/∂p, shape (n, m)"),
    "dcost_dx": (True, "(x (n,), p (m,), t) -> ∂L/∂x, shape (n,)"),
    "dcost_dp": (True, "(x (n,), p (m,), t) -> ∂L/∂p, shape (m,)"),
    "horizon_cost_derivative": (True, "(dt) -> C'(dt), a float"),
    "df_dt": (False, "(x (n,), p (m,), t) -> ∂f/∂t, shape (n,)"),
    "dcost_dt": (False, "(x (n,), p (m,), t) -> ∂L/∂t, a float"),
    "check_parameters": (False, "(p (m,)) -> None, raising ValueError for an invalid p"),
}

#: What check= takes: False, True (a default point) or (x0 (n,), p (m,), dt).
CheckPoint = Union[bool, tuple[Sequence[float], Sequence[float], float]]


def signature(name: str, n: int | None = None, m: int | None = None) -> str:
    """The expected signature of callback `name`, with the dimensions filled in when known."""
    text = CALLBACKS[name][1]
    if n is not None:
        text = text.replace("(n,)", f"({n},)").replace("(n, n)", f"({n}, {n})")
        text = text.replace("(n, m)", f"({n}, m)")
    if m is not None:
        text = text.replace("(m,)", f"({m},)").replace(", m)", f", {m})")
    return text


class Problem(_core.Problem):
    """A PMPC problem defined by Python callables (any state_dim n and param_dim m).

    Each of dynamics, running_cost, df_dx, df_dp, dcost_dx, dcost_dp (and the optional df_dt,
    dcost_dt) takes (x (n,), p (m,), t); horizon_cost and horizon_cost_derivative take dt (see
    CALLBACKS for what each returns). df_dt and dcost_dt, used only by the exact RK4 adjoint,
    default to central differences in t. check=True compares every derivative given with central
    differences at a default point (or check=(x0, p, dt) at that point) and raises ValueError
    naming the worst entry when one is off. Each evaluation takes the GIL: for speed, write the
    problem symbolically (nidmpc.symbolic.compile_problem).
    """

    def __init__(
        self,
        state_dim: int,
        param_dim: int,
        *,
        dynamics: Callable[..., Any] | None = None,
        running_cost: Callable[..., Any] | None = None,
        horizon_cost: Callable[..., Any] | None = None,
        df_dx: Callable[..., Any] | None = None,
        df_dp: Callable[..., Any] | None = None,
        dcost_dx: Callable[..., Any] | None = None,
        dcost_dp: Callable[..., Any] | None = None,
        horizon_cost_derivative: Callable[..., Any] | None = None,
        df_dt: Callable[..., Any] | None = None,
        dcost_dt: Callable[..., Any] | None = None,
        check_parameters: Callable[..., Any] | None = None,
        check: CheckPoint = False,
    ) -> None:
        given = {
            "dynamics": dynamics,
            "running_cost": running_cost,
            "horizon_cost": horizon_cost,
            "df_dx": df_dx,
            "df_dp": df_dp,
            "dcost_dx": dcost_dx,
            "dcost_dp": dcost_dp,
            "horizon_cost_derivative": horizon_cost_derivative,
            "df_dt": df_dt,
            "dcost_dt": dcost_dt,
            "check_parameters": check_parameters,
        }
        for name, value in (("state_dim", state_dim), ("param_dim", param_dim)):
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
                raise ValueError(f"{name} = {value!r}: expected an integer >= 1")
        n, m = int(state_dim), int(param_dim)
        missing = [k for k, (required, _) in CALLBACKS.items() if required and given[k] is None]
        if missing:
            lines = "; ".join(f"{k}: {signature(k, n, m)}" for k in missing)
            raise TypeError(f"Problem: missing callback(s) {', '.join(missing)} ({lines})")
        for name, fn in given.items():
            if fn is not None and not callable(fn):
                raise TypeError(
                    f"Problem: {name} is a {type(fn).__name__}: expected a callable "
                    f"{signature(name, n, m)}"
                )
        super().__init__(n, m, **given)
        self.callbacks: dict[str, Callable[..., Any]] = {
            k: v for k, v in given.items() if v is not None
        }
        if check is not False:
            from nidmpc.check import check_problem, default_point

            point: tuple[Any, Any, float]
            if check is True:
                point = default_point(n, m)
            else:
                try:
                    x0, p, dt = check
                    point = (x0, p, float(dt))
                except (TypeError, ValueError):
                    raise ValueError("check: expected False, True or a tuple (x0, p, dt)") from None
            report = check_problem(self, *point)
            if not report.ok:
                raise ValueError(f"Problem(check=True): {report}")
