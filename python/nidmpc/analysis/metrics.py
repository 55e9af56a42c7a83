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
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from nidmpc._types import BoolArray, FloatArray
from nidmpc.control.base import nid_points
from nidmpc.loop.log import LogChunks, LoopLog
from nidmpc.loop.summary import Quantiles

__all__ = [
    "METRICS",
    "SWEEP_COLUMNS",
    "TRADEOFF_MARGIN",
    "MetricsAccumulator",
    "PaperMetrics",
    "compute_metrics",
    "format_metrics_markdown",
    "format_sweep_markdown",
    "largest_l",
    "paper_metrics",
    "paper_metrics_log",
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
the tick's controller time (every robot of the run) and its max includes the first tick. Ticks
without an error (a stale pose) are left out of the error statistics."""


def sharp_mask(t: ArrayLike, omega: float) -> BoolArray:
    """True where the reference is on the sharp (left and right) sides of the ellipse.

    The reference phase ``omega t`` is within 45 degrees of 0 or pi, which is where the curvature
    of the ellipse is highest (``a > b``); the rest are the flat (top and bottom) parts.
    """
    phase = omega * np.asarray(t, dtype=np.float64)
    return np.abs(np.cos(phase)) > math.sqrt(0.5)


def _errors(run: Mapping[str, FloatArray], *, force: bool = False) -> tuple[FloatArray, FloatArray]:
    """``(body_error, nid_error)`` of the true pose where the log has it (``force``: computed
    from ``x_true`` even where it is NaN), else as logged."""
    if "x_true" not in run or not (force or np.all(np.isfinite(run["x_true"]))):
        return run["body_error"], run["nid_error"]
    poses = np.column_stack([run["x_true"], run["y_true"], run["theta_true"]])
    r = np.column_stack([run["r_x"], run["r_y"]])
    xsi = nid_points(poses, run["l"])
    body: FloatArray = np.hypot(*(poses[:, :2] - r).T)
    nid: FloatArray = np.hypot(*(xsi - r).T)
    return body, nid


class MetricsAccumulator:
    """The metrics of :data:`METRICS` of one robot, fed its rows in blocks (:meth:`add`) in
    memory that does not grow with the run; :func:`compute_metrics` is one block of it.

    ``omega`` (rad/s) is the reference's rate (for :func:`sharp_mask`), ``wheel_speed_limit``
    (rad/s) the robot's, ``l_upper`` the upper bound on ``l``. The median solve time comes from
    a :class:`nidmpc.loop.summary.Quantiles` histogram (within 2.4e-4 relative); every other
    metric is exact up to the rounding of a sum.
    """

    def __init__(self, omega: float, wheel_speed_limit: float, l_upper: float) -> None:
        """No rows yet."""
        self.omega = float(omega)
        self.limit = float(wheel_speed_limit)
        self.l_upper = float(l_upper)
        self.rows = 0
        self._x_true_finite = 0
        self._sums: dict[str, float] = {}
        self._peaks = {"w": -math.inf, "wheel_diff": -math.inf, "solve": -math.inf}
        self._solve = Quantiles()
        self._solve_nonfinite = 0

    def _add(self, key: str, values: FloatArray, mask: BoolArray | None = None) -> None:
        """Sum and count of the finite ``values`` (where ``mask``) under ``key``."""
        chosen = values[np.isfinite(values) if mask is None else mask & np.isfinite(values)]
        self._sums[key] = self._sums.get(key, 0.0) + float(np.sum(chosen))
        self._sums[key + "#"] = self._sums.get(key + "#", 0.0) + chosen.size

    def _peak(self, key: str, value: float) -> None:
        old = self._peaks[key]
        self._peaks[key] = math.nan if math.isnan(value) or math.isnan(old) else max(old, value)

    def add(self, run: Mapping[str, FloatArray]) -> None:
        """Add a block of the robot's rows (its columns, as :meth:`LoopLog.robot` gives them)."""
        t = run["t"]
        if t.size == 0:
            return
        self.rows += int(t.size)
        sharp = sharp_mask(t, self.omega)
        late = t >= 10.0
        if "x_true" in run:
            self._x_true_finite += int(np.count_nonzero(np.isfinite(run["x_true"])))
            body, nid = _errors(run, force=True)
            self._errors("true", body, nid, late)
        self._errors("logged", run["body_error"], run["nid_error"], late)
        w = run["w"]
        wheels = np.stack([run["wheel_left_cmd"], run["wheel_right_cmd"]], axis=1)
        self._sums["w2"] = self._sums.get("w2", 0.0) + float(np.sum(w * w))
        self._peak("w", float(np.max(np.abs(w))))
        self._peak("wheel_diff", float(np.max(np.abs(wheels[:, 1] - wheels[:, 0]))))
        over = np.max(np.abs(wheels), axis=1) > self.limit * (1 + 1e-9)
        self._sums["over"] = self._sums.get("over", 0.0) + int(np.count_nonzero(over))
        ell, dt = run["l"], run["dt"]
        self._sums["l"] = self._sums.get("l", 0.0) + float(np.sum(ell))
        self._add("l_flat", ell, ~sharp)
        self._add("l_sharp", ell, sharp)
        upper = ell >= self.l_upper * (1 - 1e-6)
        self._sums["l_upper"] = self._sums.get("l_upper", 0.0) + int(np.count_nonzero(upper))
        self._add("dt", dt)
        self._add("dt_flat", dt, ~sharp)
        self._add("dt_sharp", dt, sharp)
        solve_ms = run["solve_time"] * 1e3
        self._solve.add(solve_ms)
        self._solve_nonfinite += int(np.count_nonzero(~np.isfinite(solve_ms)))
        self._peak("solve", float(np.max(solve_ms)))

    def _errors(self, kind: str, body: FloatArray, nid: FloatArray, late: BoolArray) -> None:
        self._add(f"{kind}_body", body)
        self._add(f"{kind}_body_late", body, late)
        self._add(f"{kind}_nid", nid)
        for name, values in (("body", body), ("nid", nid)):
            finite = values[np.isfinite(values)]
            if finite.size:
                key = f"{kind}_{name}_max"
                self._sums[key] = max(self._sums.get(key, -math.inf), float(np.max(finite)))

    def _mean(self, key: str) -> float:
        count = self._sums.get(key + "#", 0.0)
        return self._sums[key] / count if count else math.nan

    def metrics(self) -> dict[str, float]:
        """The metrics of the rows added so far (NaN where one does not apply)."""
        if self.rows == 0:
            return {key: math.nan for key, _ in METRICS}
        kind = "true" if self.rows and self._x_true_finite == self.rows else "logged"
        is_pmpc = self._sums.get("dt#", 0.0) > 0
        median = self._solve.percentile(50) if not self._solve_nonfinite else math.nan
        return {
            "body_error_mean": self._mean(f"{kind}_body"),
            "body_error_max": self._sums.get(f"{kind}_body_max", math.nan),
            "body_error_mean_after_10s": self._mean(f"{kind}_body_late"),
            "nid_error_mean": self._mean(f"{kind}_nid"),
            "nid_error_max": self._sums.get(f"{kind}_nid_max", math.nan),
            "w_rms": math.sqrt(self._sums["w2"] / self.rows),
            "w_peak": self._peaks["w"],
            "wheel_diff_peak": self._peaks["wheel_diff"],
            "ticks_over_limit": float(self._sums["over"]),
            "l_mean": self._sums["l"] / self.rows,
            "l_flat_mean": self._mean("l_flat"),
            "l_sharp_mean": self._mean("l_sharp"),
            "l_at_upper_fraction": self._sums["l_upper"] / self.rows if is_pmpc else math.nan,
            "dt_mean": self._mean("dt"),
            "dt_flat_mean": self._mean("dt_flat"),
            "dt_sharp_mean": self._mean("dt_sharp"),
            "solve_time_median_ms": median if is_pmpc else math.nan,
            "solve_time_max_ms": self._peaks["solve"] if is_pmpc else math.nan,
        }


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
    upper = l_upper if l_upper is not None else float(np.nanmax(run["l"]))
    accumulator = MetricsAccumulator(omega, wheel_speed_limit, upper)
    accumulator.add(run)
    return accumulator.metrics()


def _paper_robots(meta: Mapping[str, Any], robots: int) -> dict[int, float]:
    """The robots that tracked the paper's ellipse (centred, phase 0): their ``omega``."""
    refs = meta.get("references", [])
    chosen: dict[int, float] = {}
    for index in range(robots):
        ref = refs[index] if index < len(refs) else {}
        if ref.get("kind") != "ellipse" or ref.get("phase") or ref.get("center_x"):
            continue
        if ref.get("center_y"):
            continue
        chosen[index] = float(ref["omega"])
    return chosen


def paper_metrics(log: LoopLog) -> dict[str, dict[str, float]]:
    """:func:`compute_metrics` for every robot of ``log`` that tracked the paper's ellipse
    (centred, phase 0), by run name (:meth:`nidmpc.loop.log.LoopLog.run_names`)."""
    limit = float(log.meta.get("profile", {}).get("wheel_speed_limit", math.inf))
    l_upper = (log.meta.get("l_bounds") or [None, None])[1]
    chosen = _paper_robots(log.meta, log.robots)
    runs: dict[str, dict[str, float]] = {}
    for index, name in log.run_names(log.robots).items():
        if index in chosen:
            runs[name] = compute_metrics(log.robot(index), chosen[index], limit, l_upper)
    return runs


class PaperMetrics:
    """:func:`paper_metrics` fed a log chunk by chunk (:class:`nidmpc.loop.log.LogChunks`).

    ``meta`` is the run's ``run.json``; ``l_upper`` the upper bound on ``l`` of each robot when
    ``meta`` has no ``l_bounds`` (see :attr:`needs_upper`).
    """

    def __init__(self, meta: Mapping[str, Any], l_upper: Mapping[int, float] | None = None) -> None:
        """Pick the robots on the paper's ellipse; no rows yet."""
        self.meta = meta
        self.robots = int(meta.get("robots", 0) or 0)
        limit = float(meta.get("profile", {}).get("wheel_speed_limit", math.inf))
        self.chosen = _paper_robots(meta, self.robots)
        bound = (meta.get("l_bounds") or [None, None])[1]
        self.needs_upper = bool(self.chosen) and bound is None and l_upper is None
        """True when the bound must come from a first pass (:func:`largest_l`)."""
        uppers = dict(l_upper or {})
        self._accumulators = {
            index: MetricsAccumulator(
                omega, limit, float(bound) if bound is not None else uppers.get(index, math.inf)
            )
            for index, omega in self.chosen.items()
        }
        self._rows = np.zeros(self.robots, dtype=np.int64)

    def add(self, chunk: LoopLog) -> None:
        """Add a chunk of the log."""
        if not self.chosen:
            return
        robot = chunk.columns["robot"]
        inside = robot[(robot >= 0) & (robot < self.robots) & (robot == np.floor(robot))]
        self._rows += np.bincount(inside.astype(np.intp), minlength=self.robots)
        for index, accumulator in self._accumulators.items():
            accumulator.add(chunk.robot(index))

    def metrics(self) -> dict[str, dict[str, float]]:
        """The metrics by run name, as :func:`paper_metrics` gives them."""
        if not self.chosen:
            return {}
        names = LoopLog({}, [], [], self.robots, dict(self.meta)).robot_controller
        indices = [i for i in range(self.robots) if self._rows[i]]
        labels = [names(i) for i in indices]
        unique = len(set(labels)) == len(labels)
        return {
            label if unique else f"robot {i} {label}": self._accumulators[i].metrics()
            for i, label in zip(indices, labels)
            if i in self._accumulators
        }


def largest_l(path: Path | str, robots: Iterable[int]) -> dict[int, float]:
    """The largest finite ``l`` of each of ``robots`` in the log at ``path`` (one pass)."""
    uppers = {index: -math.inf for index in robots}
    for chunk in LogChunks(path):
        for index in uppers:
            ell = chunk.robot(index)["l"]
            ell = ell[np.isfinite(ell)]
            if ell.size:
                uppers[index] = max(uppers[index], float(np.max(ell)))
    return uppers


def paper_metrics_log(path: Path | str) -> dict[str, dict[str, float]]:
    """:func:`paper_metrics` of the log at ``path`` (``ticks.csv`` or its run folder), read in
    chunks (:class:`nidmpc.loop.log.LogChunks`): memory independent of the log's length."""
    chunks = LogChunks(path)
    metrics = PaperMetrics(chunks.meta)
    if metrics.needs_upper:
        metrics = PaperMetrics(chunks.meta, largest_l(path, metrics.chosen))
    if metrics.chosen:
        for chunk in chunks:
            metrics.add(chunk)
    return metrics.metrics()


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
