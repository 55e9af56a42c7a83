"""check_problem: every derivative a problem supplies against central differences.

For a ``nidmpc.Problem`` the derivatives are its callbacks (df_dx, df_dp, dcost_dx, dcost_dp,
df_dt and dcost_dt when given, horizon_cost_derivative); for a ``nidmpc.CompiledProblem`` they
are its full derivatives, the vector-Jacobian product the RK4 adjoint calls and the
Jacobian-vector products its forward mode calls. Each is compared, entry by entry, with central
differences of the values (dynamics, running_cost, horizon_cost) at three points along the
trajectory from x0 (t0, t0 + dt/2, t0 + dt), and the worst entry is reported by name.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from nidmpc import _core

Array = NDArray[np.float64]

__all__ = ["CheckReport", "EntryError", "check_problem", "default_point"]


@dataclass(frozen=True)
class EntryError:
    """One checked entry: the supplied value against the central-difference estimate."""

    name: str  #: e.g. "df_dx[1, 2]"
    supplied: float
    estimate: float
    error: float  #: |supplied - estimate| / max(1, |supplied|, |estimate|)
    where: str  #: the point, e.g. "x = [...], p = [...], t = 0.5"

    def __str__(self) -> str:
        return (
            f"{self.name} = {self.supplied:.10g} supplied, {self.estimate:.10g} by central "
            f"differences (error {self.error:.2e}) at {self.where}"
        )


@dataclass(frozen=True)
class CheckReport:
    """The outcome of check_problem: the worst entry and how many were checked."""

    worst: EntryError
    checked: int
    tolerance: float
    #: the worst entry of each derivative, by derivative name
    per_derivative: dict[str, EntryError] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        """True when every entry is within the tolerance."""
        return self.worst.error <= self.tolerance

    def __str__(self) -> str:
        verdict = "ok" if self.ok else f"FAILED (tolerance {self.tolerance:.1e})"
        return f"derivative check {verdict} over {self.checked} entries; worst: {self.worst}"


def default_point(n: int, m: int) -> tuple[Array, Array, float]:
    """A fixed, generic point (x0, p, dt) for checks: entries in [0.3, 0.9], dt = 0.5."""
    rng = np.random.default_rng(12345)
    return rng.uniform(0.3, 0.9, n), rng.uniform(0.3, 0.9, m), 0.5


def _array(value: Any, shape: tuple[int, ...], call: str) -> Array:
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(
            f"{call} returned {type(value).__name__}: expected an array of shape {shape}"
        ) from None
    if a.shape != shape and not (a.size == int(np.prod(shape)) and a.ndim <= 1 and len(shape) == 1):
        want = f"({shape[0]},)" if len(shape) == 1 else str(shape)
        raise ValueError(f"{call} returned shape {a.shape}: expected {want}")
    return a.reshape(shape)


def _scalar(value: Any, call: str) -> float:
    a = np.asarray(value, dtype=float)
    if a.size != 1:
        raise ValueError(f"{call} returned shape {a.shape}: expected a float")
    return float(a.reshape(()))


class _Source:
    """Values and supplied derivatives of one problem, with shape checks."""

    def __init__(self, problem: Any) -> None:
        self.compiled = isinstance(problem, _core.CompiledProblem)
        self.problem = problem
        if not self.compiled:
            callbacks = getattr(problem, "callbacks", None)
            if not isinstance(callbacks, dict):
                raise TypeError(
                    f"check_problem: expected a nidmpc.Problem or a nidmpc.CompiledProblem, "
                    f"got {type(problem).__name__} (build callback problems with nidmpc.Problem)"
                )
            self.callbacks: dict[str, Callable[..., Any]] = callbacks
        self.n = int(problem.state_dim)
        self.m = int(problem.param_dim)

    def value(self, x: Array, p: Array, t: float) -> tuple[Array, float]:
        if self.compiled:
            f, cost = self.problem.dynamics(x, p, t)
            return np.asarray(f, dtype=float), float(cost)
        c = self.callbacks
        f = _array(c["dynamics"](x, p, t), (self.n,), "dynamics(x, p, t)")
        return f, _scalar(c["running_cost"](x, p, t), "running_cost(x, p, t)")

    def horizon(self, dt: float) -> float:
        if self.compiled:
            return float(self.problem.horizon_cost(dt))
        return _scalar(self.callbacks["horizon_cost"](dt), "horizon_cost(dt)")

    def horizon_derivative(self, dt: float) -> float:
        if self.compiled:
            return float(self.problem.horizon_cost_derivative(dt))
        return _scalar(self.callbacks["horizon_cost_derivative"](dt), "horizon_cost_derivative(dt)")

    def derivatives(self, x: Array, p: Array, t: float) -> dict[str, Array]:
        """Supplied full derivatives by name, each with the shape of its callback."""
        n, m = self.n, self.m
        shapes = {
            "df_dx": (n, n),
            "df_dp": (n, m),
            "df_dt": (n,),
            "dcost_dx": (n,),
            "dcost_dp": (m,),
            "dcost_dt": (),
        }
        if self.compiled:
            d = self.problem.derivatives(x, p, t)
            return {k: np.asarray(d[k], dtype=float).reshape(s) for k, s in shapes.items()}
        out = {}
        for name, shape in shapes.items():
            if name in self.callbacks:
                value = self.callbacks[name](x, p, t)
                call = f"{name}(x, p, t)"
                out[name] = (
                    np.asarray(_scalar(value, call)) if shape == () else _array(value, shape, call)
                )
        return out


def _difference(fn: Callable[[float], Array], h: float) -> Array:
    return (fn(h) - fn(-h)) / (2.0 * h)


def _step(v: float) -> float:
    return 1e-6 * max(1.0, abs(v))


def _trajectory(
    src: _Source, x0: Array, p: Array, t0: float, dt: float
) -> list[tuple[Array, float]]:
    """(x, t) at t0, t0 + dt/2 and t0 + dt by RK4 (points that are not finite are left out)."""
    points = [(x0.copy(), t0)]
    x, t, steps = x0.copy(), t0, 16
    h = dt / (2 * steps)
    for half in range(2):
        for _ in range(steps):
            k1 = src.value(x, p, t)[0]
            k2 = src.value(x + h / 2 * k1, p, t + h / 2)[0]
            k3 = src.value(x + h / 2 * k2, p, t + h / 2)[0]
            k4 = src.value(x + h * k3, p, t + h)[0]
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            t += h
        if not np.all(np.isfinite(x)):
            break
        points.append((x.copy(), t0 + dt * (half + 1) / 2))
    return points


def _index(name: str, idx: tuple[int, ...]) -> str:
    return name if not idx else f"{name}[{', '.join(str(i) for i in idx)}]"


def _check_point(
    src: _Source,
    x: Array,
    p: Array,
    t: float,
    rng: np.random.Generator,
    compare: Callable[[str, Array, Array], None],
) -> None:
    """Compares what src supplies at (x, p, t) with central differences of its values."""
    n, m = src.n, src.m

    def values(xs: Array, ps: Array, ts: float) -> Array:
        f, cost = src.value(xs, ps, ts)
        return np.append(f, cost)

    def along(dx: Array, dp: Array, dtime: float) -> Callable[[float], Array]:
        return lambda s: values(x + s * dx, p + s * dp, t + s * dtime)

    eye_n, eye_m = np.eye(n), np.eye(m)
    dx_fd = np.column_stack(
        [_difference(along(eye_n[j], np.zeros(m), 0.0), _step(x[j])) for j in range(n)]
    )
    dp_fd = np.column_stack(
        [_difference(along(np.zeros(n), eye_m[j], 0.0), _step(p[j])) for j in range(m)]
    )
    dt_fd = _difference(along(np.zeros(n), np.zeros(m), 1.0), _step(t))
    estimates = {
        "df_dx": dx_fd[:n],
        "df_dp": dp_fd[:n],
        "df_dt": dt_fd[:n],
        "dcost_dx": dx_fd[n],
        "dcost_dp": dp_fd[n],
        "dcost_dt": dt_fd[n],
    }
    for name, value in src.derivatives(x, p, t).items():
        compare(name, value, estimates[name])
    if not src.compiled:
        return
    # The products the RK4 sweeps call, with generic weights and directions.
    bar_f = rng.uniform(-1.0, 1.0, n)
    bar_cost = float(rng.uniform(0.5, 1.5))
    bar_x, bar_p, bar_t = src.problem.adjoint(x, p, t, bar_f, bar_cost)
    w = np.append(bar_f, bar_cost)
    compare("adjoint bar_x", np.asarray(bar_x), w @ dx_fd)
    compare("adjoint bar_p", np.asarray(bar_p), w @ dp_fd)
    compare("adjoint bar_t", np.asarray(bar_t), np.asarray(w @ dt_fd))
    dx = rng.uniform(-1.0, 1.0, (n, m + 1))
    dtime = float(rng.uniform(0.5, 1.5))
    _, _, df, dcost = src.problem.tangent(x, p, t, dx, dtime)
    h = 1e-6 * max(1.0, float(np.max(np.abs(x))), float(np.max(np.abs(p))), abs(t))
    fd = np.column_stack(
        [
            _difference(along(dx[:, j], eye_m[j] if j < m else np.zeros(m), dtime * (j == m)), h)
            for j in range(m + 1)
        ]
    )
    compare("tangent df", np.asarray(df), fd[:n])
    compare("tangent dcost", np.asarray(dcost), fd[n])


def check_problem(
    problem: Any,
    x0: Sequence[float] | Array,
    p: Sequence[float] | Array | float,
    dt: float,
    *,
    t0: float = 0.0,
    tolerance: float = 1e-5,
) -> CheckReport:
    """Compares every derivative `problem` supplies with central differences.

    problem: a nidmpc.Problem or a nidmpc.CompiledProblem; x0 (n,), p (m,) and dt > 0 give the
    trajectory whose points (t0, t0 + dt/2, t0 + dt) are checked, and dt the point of C'(dt).
    An entry's error is |supplied - estimate| / max(1, |supplied|, |estimate|); the report is ok
    when every error is at most `tolerance`. Raises ValueError naming a callback that returns the
    wrong shape, TypeError for another kind of problem.
    """
    src = _Source(problem)
    n, m = src.n, src.m
    x0a = np.asarray(x0, dtype=float).reshape(-1)
    pa = np.atleast_1d(np.asarray(p, dtype=float)).reshape(-1)
    if x0a.shape != (n,):
        raise ValueError(f"x0 has shape {x0a.shape}: expected ({n},)")
    if pa.shape != (m,):
        raise ValueError(f"p has shape {pa.shape}: expected ({m},)")
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"dt = {dt!r}: expected a finite number > 0")
    if not (np.all(np.isfinite(x0a)) and np.all(np.isfinite(pa)) and np.isfinite(t0)):
        raise ValueError("x0, p and t0 must be finite")

    entries: list[EntryError] = []

    def compare(name: str, supplied: Array, estimate: Array, where: str) -> None:
        s = np.asarray(supplied, dtype=float)
        e = np.asarray(estimate, dtype=float).reshape(s.shape)
        for idx in np.ndindex(s.shape):
            a, b = float(s[idx]), float(e[idx])
            err = abs(a - b) / max(1.0, abs(a), abs(b))
            if not np.isfinite(err):
                err = np.inf
            entries.append(EntryError(_index(name, idx), a, b, err, where))

    rng = np.random.default_rng(2024)
    for x, t in _trajectory(src, x0a, pa, t0, dt):
        where = (
            f"x = {np.array2string(x, precision=6)}, p = {np.array2string(pa, precision=6)}, "
            f"t = {t:.6g}"
        )

        def at_point(name: str, a: Array, b: Array, w: str = where) -> None:
            compare(name, a, b, w)

        _check_point(src, x, pa, t, rng, at_point)
    c_fd = _difference(lambda s: np.asarray([src.horizon(dt + s)]), 1e-6 * max(dt, 1e-3))
    compare(
        "horizon_cost_derivative",
        np.asarray(src.horizon_derivative(dt)),
        np.asarray(c_fd[0]),
        f"dt = {dt:.6g}",
    )
    per: dict[str, EntryError] = {}
    for e in entries:
        key = e.name.split("[")[0]
        if key not in per or e.error > per[key].error:
            per[key] = e
    worst = max(entries, key=lambda e: e.error)
    return CheckReport(worst, len(entries), tolerance, per)
