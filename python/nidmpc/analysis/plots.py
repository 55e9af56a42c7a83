"""Figures of the experiment (PNG, matplotlib), drawn from plain per-tick arrays or a loop log.

Every function takes NumPy arrays (or mappings of run name to arrays) and a file path.
:func:`save_figures` draws every figure from a loop log (:func:`nidmpc.loop.log.read_log`), one
run per robot. A "run" for :func:`save_all_figures` is any mapping with the column names of the
loop log (:data:`nidmpc.loop.log.LOG_COLUMNS`: ``t``, ``x``, ``y``, ``r_x``, ``r_y``, ``l``,
``dt``, ``w``, ``body_error``, ``nid_error``, ``wheel_left_cmd``, ``wheel_right_cmd``,
``wheel_left``, ``wheel_right``).

Figures are built on :class:`matplotlib.figure.Figure` directly (no pyplot state), so they work
headless and from threads.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from numpy.typing import ArrayLike, NDArray

from nidmpc.loop.log import LoopLog

__all__ = [
    "FIGURE_TICKS",
    "plot_angular_velocity",
    "plot_parameter_and_horizon",
    "plot_path",
    "plot_sweep",
    "plot_tracking_errors",
    "plot_wheel_speeds",
    "save_all_figures",
    "save_figures",
]

Series = Mapping[str, ArrayLike]
"""One run's per-tick arrays by column name."""

_STYLES = ("-", "--", ":", "-.")


def _arr(values: ArrayLike) -> NDArray[np.float64]:
    return np.asarray(values, dtype=np.float64)


def _save(fig: Figure, path: Path | str) -> Path:
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    from nidmpc.loop.log import open_output

    with open_output(target, "wb") as file:
        fig.savefig(file, dpi=120, format=target.suffix.lstrip(".") or "png")
    return target


def plot_parameter_and_horizon(
    runs: Mapping[str, tuple[ArrayLike, ArrayLike, ArrayLike]],
    path: Path | str,
    static_l: float | None = None,
    l_bounds: tuple[float, float] | None = None,
    dt_bounds: tuple[float, float] | None = None,
) -> Path:
    """The paper's "parameter (left) and sampling horizon (right)" figure.

    ``runs`` maps a run name to ``(t, l, dt)`` (s, m, s); ``static_l`` (m) is drawn as a
    reference line, ``l_bounds`` and ``dt_bounds`` as dotted lines.
    """
    fig = Figure(figsize=(10, 3.8))
    ax_l, ax_dt = fig.subplots(1, 2)
    for index, (name, (t, ell, dt)) in enumerate(runs.items()):
        style = _STYLES[index % len(_STYLES)]
        ax_l.plot(_arr(t), _arr(ell), style, label=name)
        ax_dt.plot(_arr(t), _arr(dt), style, label=name)
    if static_l is not None:
        ax_l.axhline(static_l, color="k", lw=0.8, label=f"static l* = {static_l:.3f} m")
    for axis, bounds in ((ax_l, l_bounds), (ax_dt, dt_bounds)):
        if bounds is not None:
            for bound in bounds:
                axis.axhline(bound, color="grey", lw=0.8, ls=":")
    ax_l.set(xlabel="t (s)", ylabel="l (m)", title="parameter l(t)")
    ax_dt.set(xlabel="t (s)", ylabel="dt (s)", title="sampling horizon dt(t)")
    ax_l.legend(fontsize=8)
    ax_dt.legend(fontsize=8)
    return _save(fig, path)


def plot_angular_velocity(
    runs: Mapping[str, tuple[ArrayLike, ArrayLike]], path: Path | str
) -> Path:
    """The paper's "angular velocity" figure: ``w(t)`` (rad/s) per run, ``runs[name] = (t, w)``."""
    fig = Figure(figsize=(8, 3.8))
    ax = fig.subplots()
    for index, (name, (t, w)) in enumerate(runs.items()):
        ax.plot(_arr(t), _arr(w), _STYLES[index % len(_STYLES)], label=name)
    ax.set(xlabel="t (s)", ylabel="w (rad/s)", title="angular velocity w(t) (commanded)")
    ax.legend(fontsize=8)
    return _save(fig, path)


def plot_path(
    reference: tuple[ArrayLike, ArrayLike],
    runs: Mapping[str, tuple[ArrayLike, ArrayLike]],
    path: Path | str,
) -> Path:
    """Robot paths over the reference: ``reference = (r_x, r_y)``, ``runs[name] = (x, y)`` (m)."""
    fig = Figure(figsize=(7, 4.6))
    ax = fig.subplots()
    ax.plot(_arr(reference[0]), _arr(reference[1]), color="k", lw=2.5, alpha=0.3, label="reference")
    for index, (name, (x, y)) in enumerate(runs.items()):
        xs, ys = _arr(x), _arr(y)
        ax.plot(xs, ys, _STYLES[index % len(_STYLES)], label=name)
        ax.plot(xs[:1], ys[:1], "o", color="k", ms=4)
    ax.set(xlabel="x (m)", ylabel="y (m)", title="robot body path over the reference")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(fontsize=8)
    return _save(fig, path)


def plot_tracking_errors(
    runs: Mapping[str, tuple[ArrayLike, ArrayLike, ArrayLike]], path: Path | str
) -> Path:
    """Tracking errors over time: ``runs[name] = (t, ||xbar - r||, ||x_si - r||)`` (s, m, m)."""
    fig = Figure(figsize=(10, 3.8))
    ax_body, ax_nid = fig.subplots(1, 2, sharey=False)
    for index, (name, (t, body, nid)) in enumerate(runs.items()):
        style = _STYLES[index % len(_STYLES)]
        ax_body.plot(_arr(t), _arr(body), style, label=name)
        ax_nid.plot(_arr(t), _arr(nid), style, label=name)
    ax_body.set(xlabel="t (s)", ylabel="m", title="robot body error ||xbar - r||")
    ax_nid.set(xlabel="t (s)", ylabel="m", title="NID point error ||x_si - r||")
    ax_nid.set_yscale("log")
    ax_body.legend(fontsize=8)
    ax_nid.legend(fontsize=8)
    return _save(fig, path)


def plot_wheel_speeds(
    runs: Mapping[str, tuple[ArrayLike, ArrayLike, ArrayLike]],
    limit: float,
    path: Path | str,
    applied: Mapping[str, tuple[ArrayLike, ArrayLike]] | None = None,
) -> Path:
    """Wheel speeds against their limit, one panel per run.

    ``runs[name] = (t, left, right)`` commanded (rad/s); ``applied[name] = (left, right)`` what the
    actuators did, if known; ``limit`` (rad/s) drawn at plus and minus.
    """
    count = max(1, len(runs))
    fig = Figure(figsize=(10, 2.6 * count))
    axes = fig.subplots(count, 1, sharex=True, squeeze=False)[:, 0]
    for ax, (name, (t, left, right)) in zip(axes, runs.items()):
        ts = _arr(t)
        ax.plot(ts, _arr(left), lw=0.9, label="left (cmd)")
        ax.plot(ts, _arr(right), lw=0.9, label="right (cmd)")
        if applied is not None and name in applied:
            app_left, app_right = applied[name]
            ax.plot(ts, _arr(app_left), "--", lw=0.8, label="left (applied)")
            ax.plot(ts, _arr(app_right), "--", lw=0.8, label="right (applied)")
        for sign in (1.0, -1.0):
            ax.axhline(sign * limit, color="r", lw=0.8, ls=":")
        ax.set(ylabel="rad/s", title=f"{name}: wheel speeds, limit +-{limit:g} rad/s")
        ax.legend(fontsize=7, ncol=4, loc="upper right")
    axes[-1].set_xlabel("t (s)")
    return _save(fig, path)


def plot_sweep(
    rows: Sequence[Mapping[str, float]], path: Path | str, static_l: float | None = None
) -> Path:
    """Mean ``l`` on the flat parts and the sharp sides against ``beta``, one line per
    ``l_upper`` (rows carry ``beta``, ``l_upper``, ``l_flat_mean``, ``l_sharp_mean``,
    ``dt_flat_mean``, ``dt_sharp_mean``)."""
    fig = Figure(figsize=(10, 3.8))
    ax_l, ax_dt = fig.subplots(1, 2)
    uppers = sorted({float(row["l_upper"]) for row in rows})
    for index, upper in enumerate(uppers):
        chosen = sorted((r for r in rows if float(r["l_upper"]) == upper), key=lambda r: r["beta"])
        beta = [r["beta"] for r in chosen]
        color = f"C{index}"
        for ax, quantity in ((ax_l, "l"), (ax_dt, "dt")):
            for part, style in (("flat", "o-"), ("sharp", "s--")):
                ax.plot(
                    beta,
                    [r[f"{quantity}_{part}_mean"] for r in chosen],
                    style,
                    color=color,
                    label=f"{part}, l<={upper:g}",
                )
    if static_l is not None:
        ax_l.axhline(static_l, color="k", lw=0.8, label=f"static l* = {static_l:.3f}")
    for ax in (ax_l, ax_dt):
        ax.set_xscale("logit")
        ax.set_xlabel("beta")
        ax.legend(fontsize=7)
    ax_l.set(ylabel="mean l (m)", title="parameter by region")
    ax_dt.set(ylabel="mean dt (s)", title="horizon by region")
    return _save(fig, path)


def save_all_figures(
    runs: Mapping[str, Series],
    folder: Path | str,
    wheel_speed_limit: float,
    static_l: float | None = None,
    l_bounds: tuple[float, float] | None = None,
    dt_bounds: tuple[float, float] | None = None,
) -> list[Path]:
    """Draw every figure of the experiment into ``folder``; returns the PNG paths.

    ``runs`` maps a run name to its columns (see the module docstring). Runs whose ``dt`` is all
    NaN (a static NID) are left out of the parameter and horizon figure.
    """
    out = Path(folder)
    written: list[Path] = []
    pmpc = {
        name: (run["t"], run["l"], run["dt"])
        for name, run in runs.items()
        if np.any(np.isfinite(_arr(run["dt"])))
    }
    if pmpc:
        written.append(
            plot_parameter_and_horizon(
                pmpc, out / "parameter_and_horizon.png", static_l, l_bounds, dt_bounds
            )
        )
    written.append(
        plot_angular_velocity(
            {name: (run["t"], run["w"]) for name, run in runs.items()},
            out / "angular_velocity.png",
        )
    )
    first = next(iter(runs.values()))
    written.append(
        plot_path(
            (first["r_x"], first["r_y"]),
            {name: (run["x"], run["y"]) for name, run in runs.items()},
            out / "path.png",
        )
    )
    written.append(
        plot_tracking_errors(
            {name: (run["t"], run["body_error"], run["nid_error"]) for name, run in runs.items()},
            out / "tracking_error.png",
        )
    )
    written.append(
        plot_wheel_speeds(
            {
                name: (run["t"], run["wheel_left_cmd"], run["wheel_right_cmd"])
                for name, run in runs.items()
            },
            wheel_speed_limit,
            out / "wheel_speeds.png",
            applied={name: (run["wheel_left"], run["wheel_right"]) for name, run in runs.items()},
        )
    )
    return written


#: Ticks a loop log's figures draw at the most: a longer log is read thinned
#: (:func:`nidmpc.loop.log.read_log` ``max_ticks``), so drawing a long run's figures needs bounded
#: memory. 4000 ticks are 2.2 minutes at the 0.033 s period, more points per line than a
#: figure's width has pixels.
FIGURE_TICKS = 4000


def save_figures(log: LoopLog, folder: Path | str, *, max_robots: int = 8) -> list[Path]:
    """Every figure of :func:`save_all_figures` from a loop log, one run per robot (named by
    :meth:`~nidmpc.loop.log.LoopLog.run_names`). Limits and bounds come from ``run.json``. The
    wheel figure's "applied" lines are the speeds sent after the loop's saturation. Returns the
    PNG paths."""
    meta = log.meta
    runs = {name: log.robot(index) for index, name in log.run_names(max_robots).items()}
    if not runs:
        return []
    profile = meta.get("profile", {})
    limit = float(profile.get("wheel_speed_limit", math.nan))
    if not math.isfinite(limit):
        limit = float(max(np.nanmax(np.abs(r["wheel_left"])) for r in runs.values()))
    l_bounds = meta.get("l_bounds")
    dt_bounds = meta.get("dt_bounds")
    static_l = meta.get("static_l")
    return save_all_figures(
        runs,
        folder,
        limit,
        float(static_l) if static_l is not None else None,
        (float(l_bounds[0]), float(l_bounds[1])) if l_bounds else None,
        (float(dt_bounds[0]), float(dt_bounds[1])) if dt_bounds else None,
    )
