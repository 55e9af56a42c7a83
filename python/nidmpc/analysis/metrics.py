"""Metrics of the paper's Sec. V experiment, read from a loop log; the sweep's table.

:func:`compute_metrics` takes one robot's columns of a loop log
(:meth:`nidmpc.loop.log.LoopLog.robot`) and gives the values of :data:`METRICS`;
:func:`paper_metrics` does it for every robot of a log that tracked the paper's ellipse (centred,
phase 0). Where the log holds a simulated plant's true pose (``x_true``, ...), the tracking errors
are those of the true pose; otherwise of the pose the controller saw."""

from __future__ import annotations

import csv
import math
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from nidmpc._types import BoolArray, FloatArray
from nidmpc.control.base import nid_points
from nidmpc.loop.log import LoopLog

__all__ = [
    "METRICS",
    "SWEEP_COLUMNS",
    "TRADEOFF_MARGIN",
    "compute_metrics",
    "format_metrics_markdown",
    "format_sweep_markdown",
    "paper_metrics",
    "save_metrics",
    "save_sweep",
    "sharp_mask",
    "sweep_row",
]

METRICS: tuple[tuple[str, str], ...] = (
    ("body_error_mean", "mean ||xbar - r|| (m)"),
    ("body_error_max", "max ||xbar - r|| (m)"),
    ("body_error_mean_after_10s", "mean ||xbar - r|| after 10 s (m)"),
    ("nid_error_mean", "mean ||x_si - r|| (m)"),
    ("nid_error_max", "max ||x_si - r|| (m)"),
    ("w_rms", "RMS w (rad/s)"),
    ("w_peak", "peak |w| (rad/s)"),
    ("wheel_diff_peak", "peak |w_r - w_l| (rad/s)"),
    ("ticks_over_limit", "ticks over wheel limit"),
    ("l_mean", "mean l (m)"),
    ("l_flat_mean", "mean l, flat parts (m)"),
    ("l_sharp_mean", "mean l, sharp sides (m)"),
    ("l_at_upper_fraction", "ticks with l at upper bound"),
    ("dt_mean", "mean dt (s)"),
    ("dt_flat_mean", "mean dt, flat parts (s)"),
    ("dt_sharp_mean", "mean dt, sharp sides (s)"),
    ("solve_time_median_ms", "median solve time (ms)"),
    ("solve_time_max_ms", "max solve time (ms)"),
)
"""Metric keys and their labels, in table order. Commanded ``w`` and wheel speeds are used (what
the controller asks for); flat and sharp parts are split by :func:`sharp_mask`; the solve time is
the tick's controller time (every robot of the run) and its max includes the first tick."""


def sharp_mask(t: ArrayLike, omega: float) -> BoolArray:
    """True where the reference is on the sharp (left and right) sides of the ellipse.

    The reference phase ``omega t`` is within 45 degrees of 0 or pi, which is where the curvature
    of the ellipse is highest (``a > b``); the rest are the flat (top and bottom) parts.
    """
    phase = omega * np.asarray(t, dtype=np.float64)
    return np.abs(np.cos(phase)) > math.sqrt(0.5)


def _errors(run: Mapping[str, FloatArray]) -> tuple[FloatArray, FloatArray]:
    """``(body_error, nid_error)`` of the true pose where the log has it, else as logged."""
    if "x_true" not in run or not np.all(np.isfinite(run["x_true"])):
        return run["body_error"], run["nid_error"]
    poses = np.column_stack([run["x_true"], run["y_true"], run["theta_true"]])
    r = np.column_stack([run["r_x"], run["r_y"]])
    xsi = nid_points(poses, run["l"])
    body: FloatArray = np.hypot(*(poses[:, :2] - r).T)
    nid: FloatArray = np.hypot(*(xsi - r).T)
    return body, nid


def compute_metrics(
    run: Mapping[str, FloatArray],
    omega: float,
    wheel_speed_limit: float,
    l_upper: float | None = None,
) -> dict[str, float]:
    """The metrics of :data:`METRICS` for one robot's columns (NaN where one does not apply).

    ``omega`` (rad/s) is the reference's rate (for :func:`sharp_mask`), ``wheel_speed_limit``
    (rad/s) the robot's, ``l_upper`` the upper bound on ``l`` (default the largest ``l``).
    """
    t = run["t"]
    body, nid = _errors(run)
    w = run["w"]
    wheels = np.stack([run["wheel_left_cmd"], run["wheel_right_cmd"]], axis=1)
    ell = run["l"]
    dt = run["dt"]
    sharp = sharp_mask(t, omega)
    flat = ~sharp
    late = t >= 10.0

    def mean_where(values: FloatArray, mask: BoolArray) -> float:
        chosen = values[mask & np.isfinite(values)]
        return float(np.mean(chosen)) if chosen.size else math.nan

    solve_ms = run["solve_time"] * 1e3
    is_pmpc = bool(np.any(np.isfinite(dt)))
    upper = l_upper if l_upper is not None else float(np.nanmax(ell))
    return {
        "body_error_mean": float(np.mean(body)),
        "body_error_max": float(np.max(body)),
        "body_error_mean_after_10s": mean_where(body, late),
        "nid_error_mean": float(np.mean(nid)),
        "nid_error_max": float(np.max(nid)),
        "w_rms": float(np.sqrt(np.mean(w * w))),
        "w_peak": float(np.max(np.abs(w))),
        "wheel_diff_peak": float(np.max(np.abs(wheels[:, 1] - wheels[:, 0]))),
        "ticks_over_limit": float(
            np.count_nonzero(np.max(np.abs(wheels), axis=1) > wheel_speed_limit * (1 + 1e-9))
        ),
        "l_mean": float(np.mean(ell)),
        "l_flat_mean": mean_where(ell, flat),
        "l_sharp_mean": mean_where(ell, sharp),
        "l_at_upper_fraction": float(np.mean(ell >= upper * (1 - 1e-6))) if is_pmpc else math.nan,
        "dt_mean": mean_where(dt, np.ones_like(sharp)),
        "dt_flat_mean": mean_where(dt, flat),
        "dt_sharp_mean": mean_where(dt, sharp),
        "solve_time_median_ms": float(np.median(solve_ms)) if is_pmpc else math.nan,
        "solve_time_max_ms": float(np.max(solve_ms)) if is_pmpc else math.nan,
    }


def paper_metrics(log: LoopLog) -> dict[str, dict[str, float]]:
    """:func:`compute_metrics` for every robot of ``log`` that tracked the paper's ellipse
    (centred, phase 0), by run name (:meth:`nidmpc.loop.log.LoopLog.run_names`)."""
    refs = log.meta.get("references", [])
    limit = float(log.meta.get("profile", {}).get("wheel_speed_limit", math.inf))
    l_upper = (log.meta.get("l_bounds") or [None, None])[1]
    runs: dict[str, dict[str, float]] = {}
    for index, name in log.run_names(log.robots).items():
        ref = refs[index] if index < len(refs) else {}
        if ref.get("kind") != "ellipse" or ref.get("phase") or ref.get("center_x"):
            continue
        if ref.get("center_y"):
            continue
        runs[name] = compute_metrics(log.robot(index), float(ref["omega"]), limit, l_upper)
    return runs


def _format_value(key: str, value: float) -> str:
    if math.isnan(value):
        return "n/a"
    if key == "ticks_over_limit":
        return f"{int(value)}"
    if key == "l_at_upper_fraction":
        return f"{100 * value:.1f} %"
    if abs(value) >= 100:
        return f"{value:.1f}"
    return f"{value:.4g}"


def format_metrics_markdown(metrics: Mapping[str, Mapping[str, float]]) -> str:
    """A Markdown table: one row per metric, one column per run."""
    names = list(metrics)
    lines = [
        "| metric | " + " | ".join(names) + " |",
        "| --- | " + " | ".join("---:" for _ in names) + " |",
    ]
    for key, label in METRICS:
        cells = [_format_value(key, metrics[name][key]) for name in names]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def save_metrics(metrics: Mapping[str, Mapping[str, float]], folder: Path) -> Path:
    """Write ``metrics.md`` (the table) into ``folder``."""
    folder.mkdir(parents=True, exist_ok=True)
    markdown = folder / "metrics.md"
    markdown.write_text(format_metrics_markdown(metrics), encoding="utf-8")
    return markdown


SWEEP_COLUMNS = (
    "beta",
    "l_upper",
    "l_mean",
    "l_flat_mean",
    "l_sharp_mean",
    "l_at_upper_fraction",
    "dt_flat_mean",
    "dt_sharp_mean",
    "body_error_mean_after_10s",
    "w_rms",
    "tradeoff",
)
"""Columns of the sweep table. ``tradeoff`` is 1 when the run shows the trade-off the paper
describes: ``l`` inside its bounds most of the time (at the upper bound on < 10 % of ticks),
at least 5 % larger on the sharp sides than on the flat parts, smaller than the static ``l*`` on
the flat parts, and ``dt`` at least 5 % shorter on the sharp sides (the margins keep a difference
of rounding, e.g. both horizons pinned at their upper bound, from counting)."""

TRADEOFF_MARGIN = 0.05
"""Relative difference the sweep asks of ``l`` and ``dt`` between sharp sides and flat parts."""


def _tradeoff(row: Mapping[str, float], static_l: float) -> bool:
    return bool(
        row["l_at_upper_fraction"] < 0.10
        and row["l_sharp_mean"] >= (1.0 + TRADEOFF_MARGIN) * row["l_flat_mean"]
        and row["l_flat_mean"] < static_l
        and row["dt_sharp_mean"] <= (1.0 - TRADEOFF_MARGIN) * row["dt_flat_mean"]
    )


def sweep_row(
    metrics: Mapping[str, float], beta: float, l_upper: float, static_l: float
) -> dict[str, float]:
    """One row of :data:`SWEEP_COLUMNS` from a run's metrics."""
    row = {key: metrics[key] for key in SWEEP_COLUMNS if key in metrics}
    row["beta"] = float(beta)
    row["l_upper"] = float(l_upper)
    row["tradeoff"] = float(_tradeoff(row, static_l))
    return row


def format_sweep_markdown(rows: Iterable[Mapping[str, float]]) -> str:
    """The sweep as a Markdown table."""
    lines = [
        "| " + " | ".join(SWEEP_COLUMNS) + " |",
        "| " + " | ".join("---:" for _ in SWEEP_COLUMNS) + " |",
    ]
    for row in rows:
        cells = []
        for key in SWEEP_COLUMNS:
            value = row[key]
            if key == "tradeoff":
                cells.append("yes" if value else "no")
            else:
                cells.append(_format_value(key, value))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def save_sweep(rows: Sequence[Mapping[str, float]], folder: Path) -> tuple[Path, Path]:
    """Write ``sweep.md`` and ``sweep.csv`` into ``folder``."""
    folder.mkdir(parents=True, exist_ok=True)
    markdown = folder / "sweep.md"
    markdown.write_text(format_sweep_markdown(rows), encoding="utf-8")
    table = folder / "sweep.csv"
    with table.open("w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        writer.writerow(SWEEP_COLUMNS)
        for row in rows:
            writer.writerow([repr(row[key]) for key in SWEEP_COLUMNS])
    return markdown, table
