"""The summary of a loop run, computed incrementally in memory that does not grow with the run.

A :class:`SummaryAccumulator` is fed blocks of log rows (:meth:`SummaryAccumulator.add_rows`):
one tick at a time by :class:`nidmpc.loop.log.TickLog` while the loop runs, or fixed-size chunks
of ``ticks.csv`` by :func:`nidmpc.loop.log.summarize_log`. Its state is a few numbers per robot
and three fixed histograms (:class:`Quantiles`), so an hour of 20 robots costs what a second does.

Exactness against the same statistics computed on whole arrays: counts, maxima, last values and
the first link error are exact; means are sums in file order (equal to NumPy's pairwise mean to
within rounding, about 1e-15 relative); the percentiles p50 and p99 come from the histogram and are
within 2**-12 (2.4e-4) relative of NumPy's (``np.percentile``, linear interpolation), and exact
when the order statistics they interpolate are alone in their bin.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from nidmpc._types import BoolArray, FloatArray
from nidmpc.loop.tick import STAGE_COLUMNS

IntArray = NDArray[np.intp]

__all__ = ["QUANTILE_RELATIVE_ERROR", "Quantiles", "SummaryAccumulator"]

_SUB_BITS = 12
_SUB = 1 << _SUB_BITS
_LOW_EXP = -30
_HIGH_EXP = 32
_BINS = (_HIGH_EXP - _LOW_EXP) * _SUB + 2

QUANTILE_RELATIVE_ERROR = 2.0**-_SUB_BITS
"""Largest relative error of a percentile of :class:`Quantiles` (the width of a bin)."""


class Quantiles:
    """``count``, ``mean``, ``p50``, ``p99`` and ``max`` of a stream of values in fixed memory.

    A histogram with 4096 bins per octave (each bin's count and sum) over ``2**-30`` to ``2**32``
    in the values' unit; values below (zero, negative) share one bin and values above another,
    each with its exact minimum and maximum. A percentile interpolates like ``np.percentile``
    between the two order statistics it needs, each taken as the mean of its bin: within
    :data:`QUANTILE_RELATIVE_ERROR` of the exact one inside the binned range. Non-finite values
    are left out. About 4 MB of address space, touched only where values fall.
    """

    def __init__(self) -> None:
        """An empty histogram."""
        self._counts = np.zeros(_BINS, dtype=np.int64)
        self._sums = np.zeros(_BINS)
        self._edge_min = [math.inf, math.inf]
        self._edge_max = [-math.inf, -math.inf]
        self.count = 0
        self.total = 0.0
        self.min = math.inf
        self.max = -math.inf

    def add_value(self, value: float) -> None:
        """Add one value (left out unless finite)."""
        if not math.isfinite(value):
            return
        mantissa, exponent = math.frexp(value)
        if value <= 0 or exponent <= _LOW_EXP:
            at = 0
        elif exponent > _HIGH_EXP:
            at = _BINS - 1
        else:
            at = 1 + (exponent - _LOW_EXP - 1) * _SUB + int((mantissa - 0.5) * (2 * _SUB))
        self._counts[at] += 1
        self._sums[at] += value
        if at in (0, _BINS - 1):
            edge = 0 if at == 0 else 1
            self._edge_min[edge] = min(self._edge_min[edge], value)
            self._edge_max[edge] = max(self._edge_max[edge], value)
        self.count += 1
        self.total += value
        self.min = min(self.min, value)
        self.max = max(self.max, value)

    def add(self, values: FloatArray) -> None:
        """Add the finite entries of ``values`` (1-D)."""
        finite = values[np.isfinite(values)]
        if finite.size <= 1:
            if finite.size:
                self.add_value(float(finite[0]))
            return
        mantissa, exponent = np.frexp(finite)
        inside = (finite > 0) & (exponent > _LOW_EXP) & (exponent <= _HIGH_EXP)
        index = np.where(finite > 0, _BINS - 1, 0)
        sub = ((mantissa[inside] - 0.5) * (2 * _SUB)).astype(np.int64)
        index[inside] = 1 + (exponent[inside].astype(np.int64) - _LOW_EXP - 1) * _SUB + sub
        np.add.at(self._counts, index, 1)
        np.add.at(self._sums, index, finite)
        for edge, at in ((0, 0), (1, _BINS - 1)):
            chosen = finite[index == at]
            if chosen.size:
                self._edge_min[edge] = min(self._edge_min[edge], float(np.min(chosen)))
                self._edge_max[edge] = max(self._edge_max[edge], float(np.max(chosen)))
        self.count += int(finite.size)
        self.total += float(np.sum(finite))
        self.min = min(self.min, float(np.min(finite)))
        self.max = max(self.max, float(np.max(finite)))

    def _order_statistic(self, cumulative: NDArray[np.int64], rank: int) -> float:
        """The ``rank``-th smallest value (0-based), as the mean of its bin."""
        at = int(np.searchsorted(cumulative, rank, side="right"))
        value = float(self._sums[at] / self._counts[at])
        if at in (0, _BINS - 1):
            edge = 0 if at == 0 else 1
            value = min(max(value, self._edge_min[edge]), self._edge_max[edge])
        return min(max(value, self.min), self.max)

    def percentile(self, p: float) -> float:
        """The ``p``-th percentile (0..100) as ``np.percentile`` (linear) gives it, NaN if empty."""
        if self.count == 0:
            return math.nan
        h = (self.count - 1) * (p / 100)
        below = math.floor(h)
        above = min(below + 1, self.count - 1)
        cumulative = np.cumsum(self._counts)
        a = self._order_statistic(cumulative, below)
        b = self._order_statistic(cumulative, above)
        t = h - below
        if t >= 0.5:
            return b - (b - a) * (1 - t)
        return a + (b - a) * t

    def describe(self) -> dict[str, float]:
        """The statistics of :func:`nidmpc.loop.clock.describe`: count, mean, p50, p99, max."""
        if self.count == 0:
            nan = math.nan
            return {"count": 0.0, "mean": nan, "p50": nan, "p99": nan, "max": nan}
        return {
            "count": float(self.count),
            "mean": self.total / self.count,
            "p50": self.percentile(50),
            "p99": self.percentile(99),
            "max": self.max,
        }


_LINK_CODES = {"ok": 0, "stale": 1, "busy": 2, "pending": 3, "no_input": 4}
_ERROR = len(_LINK_CODES)
_INPUTS = (
    "tick",
    "t",
    "wall",
    "robot",
    "stale",
    "sent",
    "body_error",
    "nid_error",
    "l",
    "dt",
    "w",
    "saturated",
    "solve_time",
    "lateness",
    "latency",
    "overrun",
    *STAGE_COLUMNS,
)
_MEANS = ("body_error", "body_error_after_10s", "nid_error", "l", "dt", "w2")


_ADDITIVE = (
    "rows",
    "sent",
    "stale",
    "saturated_sent",
    "link_ok",
    "link_stale",
    "link_busy",
    "link_pending",
    "link_no_input",
    "link_error",
    *(f"{m}_sum" for m in _MEANS),
    *(f"{m}_count" for m in _MEANS),
)
"""Per-robot fields that are sums over rows (one column each of a block's contributions)."""
_FIELDS = (
    *_ADDITIVE,
    "first_error_t",
    "body_error_max",
    "nid_error_max",
    "body_error_final",
    "nid_error_final",
)
_AT = {name: i for i, name in enumerate(_FIELDS)}
_SUMS = slice(0, len(_ADDITIVE))
_MAXIMA = slice(_AT["body_error_max"], _AT["nid_error_max"] + 1)
_FINALS = slice(_AT["body_error_final"], _AT["nid_error_final"] + 1)
_FIRST = _AT["first_error_t"]
_ONE_HOT = np.eye(_ERROR + 1)
_LINK_TERMS = slice(4, 4 + _ERROR + 1)
"""The columns of :data:`_ADDITIVE` counting each link state, in code order."""
_PER_TICK = ("tick", "t", "wall", "solve_time", "lateness", "latency", "overrun", *STAGE_COLUMNS)
_STAGE_NAMES = (*STAGE_COLUMNS, "pose_to_last_write")
"""The summary's ``stages_ms`` entries: the log's stage columns and their sum up to the last
write (with the controller's ``solve_time``)."""


def _column(values: FloatArray | float, count: int) -> FloatArray:
    """``values`` as ``count`` float64 entries (a number: repeated)."""
    if isinstance(values, (int, float)):
        return np.full(count, float(values))
    array = np.asarray(values, dtype=np.float64)
    return array if array.shape == (count,) else np.broadcast_to(array, (count,))


def _contributions(
    cols: Mapping[str, FloatArray | float], link: Sequence[str]
) -> tuple[FloatArray, FloatArray, IntArray]:
    """Per row: its terms of the :data:`_ADDITIVE` sums, its ``(body_error, nid_error)`` (for
    maxima and last values) and its link state's code. Per-robot columns are arrays of one entry
    per row; ``t`` may be one number."""
    count = len(link)
    sent = np.greater(cols["sent"], 0)
    body = cols["body_error"]
    values = np.empty((count, 6))
    values[:, 0] = body
    values[:, 1] = np.where(np.greater_equal(cols["t"], 10.0), body, math.nan)
    values[:, 2] = cols["nid_error"]
    values[:, 3] = cols["l"]
    values[:, 4] = cols["dt"]
    values[:, 5] = np.where(sent, np.square(cols["w"]), math.nan)
    finite = np.isfinite(values)
    codes = np.fromiter((_LINK_CODES.get(s, _ERROR) for s in link), np.intp, count)
    terms = np.empty((count, len(_ADDITIVE)))
    terms[:, 0] = 1.0
    terms[:, 1] = sent
    terms[:, 2] = np.greater(cols["stale"], 0)
    terms[:, 3] = sent & np.greater(cols["saturated"], 0)
    terms[:, _LINK_TERMS] = _ONE_HOT[codes]
    means = _LINK_TERMS.stop
    terms[:, means : means + len(_MEANS)] = np.where(finite, values, 0.0)
    terms[:, means + len(_MEANS) :] = finite
    return terms, values[:, [0, 2]], codes


class SummaryAccumulator:
    """The summary of a run (:meth:`summary`), fed blocks of log rows as they come.

    ``meta`` is the run's ``run.json`` (robots, controller names, period, time scale); without
    ``robots`` in it the fleet is as large as the highest robot index seen. State: 26 numbers
    per robot and eight :class:`Quantiles` (lateness, solve time, latency, the stages), whatever
    the number of rows. A block of one row per robot in robot order (one tick, as
    :class:`TickLog` writes it) takes a short path: a few dozen NumPy operations whatever the
    fleet size.
    """

    def __init__(self, meta: Mapping[str, Any] | None = None) -> None:
        """An empty summary of the run ``meta`` describes."""
        self.meta = dict(meta or {})
        self._fixed = int(self.meta.get("robots", 0) or 0)
        self._robots = 0
        self._per = np.zeros((0, len(_FIELDS)))
        self._names: list[str | None] = []
        self._missing_names = False
        self._order = np.zeros(0, dtype=np.intp)
        self._grow(self._fixed)
        self.ticks = 0
        self.overruns = 0
        self.missed = 0
        self._last_tick = math.nan
        self._last_t = 0.0
        self._last_wall = 0.0
        self.jitter = Quantiles()
        self.solve = Quantiles()
        self.latency = Quantiles()
        self.stages = {name: Quantiles() for name in _STAGE_NAMES}

    def _grow(self, robots: int) -> None:
        if robots <= self._robots:
            return
        per = np.zeros((robots, len(_FIELDS)))
        per[:, _FIRST] = math.nan
        per[:, _FINALS] = math.nan
        per[:, _MAXIMA] = -math.inf
        per[: self._robots] = self._per
        self._per = per
        self._names += [None] * (robots - self._robots)
        self._missing_names = True
        self._robots = robots
        self._order = np.arange(robots, dtype=np.intp)

    @property
    def robots(self) -> int:
        """The fleet size."""
        return self._robots

    def add_rows(
        self,
        columns: Mapping[str, FloatArray | float],
        controller: Sequence[str],
        link: Sequence[str],
    ) -> None:
        """Add rows in file order: ``columns[name]`` one entry per row (a number: the same for
        every row) for ``tick, t, wall, robot, stale, sent, body_error, nid_error, l, dt, w,
        saturated, solve_time, lateness, latency, overrun``; ``controller`` and ``link`` one text
        per row."""
        count = len(link)
        if count == 0:
            return
        robot = _column(columns["robot"], count)
        if count == self._robots and np.array_equal(robot, self._order):
            self._add_tick(columns, controller, link)
            return
        cols = {name: _column(columns[name], count) for name in _INPUTS}
        valid = (robot >= 0) & (robot == np.floor(robot))
        if not self._fixed and np.any(valid):
            self._grow(int(np.max(robot[valid])) + 1)
        valid &= robot < self._robots
        if not np.all(valid):
            keep = np.flatnonzero(valid)
            cols = {name: values[keep] for name, values in cols.items()}
            link = [link[i] for i in keep.tolist()]
            controller = [controller[i] for i in keep.tolist()]
            if not link:
                return
        index = cols["robot"].astype(np.intp)
        self._add_robots(index, cols, controller, link)
        self._add_ticks(index == 0, cols)

    def _add_tick(
        self,
        columns: Mapping[str, FloatArray | float],
        controller: Sequence[str],
        link: Sequence[str],
    ) -> None:
        """One row per robot in robot order: elementwise, no scatter."""
        per = self._per
        terms, extremes, codes = _contributions(columns, link)
        per[:, _SUMS] += terms
        per[:, _MAXIMA] = np.fmax(per[:, _MAXIMA], extremes)
        per[:, _FINALS] = np.where(np.isfinite(extremes), extremes, per[:, _FINALS])
        errors = codes == _ERROR
        if np.any(errors):
            new = errors & np.isnan(per[:, _FIRST])
            per[new, _FIRST] = np.broadcast_to(columns["t"], (len(link),))[new]
        self._names_from(self._order, controller)
        scalars = [columns[name] for name in _PER_TICK]
        if all(isinstance(value, float) for value in scalars):
            tick, t, wall, solve, late, latency, overrun, *stages = (float(v) for v in scalars)
            stages.append(stages[0] + solve + stages[1] + stages[2])  # pose to the last write
            for name, value in zip(_STAGE_NAMES, stages):
                self.stages[name].add_value(value * 1e3)
            if tick - self._last_tick > 1:
                self.missed += int(tick - self._last_tick - 1)
            self.ticks += 1
            self._last_tick, self._last_t, self._last_wall = tick, t, wall
            self.overruns += int(overrun > 0)
            self.jitter.add_value(late * 1e3)
            self.solve.add_value(solve * 1e3)
            self.latency.add_value(latency * 1e3)
        else:
            cols = {name: _column(columns[name], len(link)) for name in _PER_TICK}
            self._add_ticks(self._order == 0, cols)

    def _names_from(self, index: IntArray, controller: Sequence[str]) -> None:
        if not self._missing_names:
            return
        for robot, name in zip(index.tolist(), controller):
            if self._names[robot] is None:
                self._names[robot] = name
        self._missing_names = any(name is None for name in self._names)

    def _add_robots(
        self,
        index: IntArray,
        cols: Mapping[str, FloatArray],
        controller: Sequence[str],
        link: Sequence[str],
    ) -> None:
        """Rows of any robots in any order: scattered by robot index."""
        per, robots = self._per, self._robots
        terms, extremes, codes = _contributions(cols, link)
        np.add.at(per[:, _SUMS], index, terms)
        finite = np.isfinite(extremes)
        np.maximum.at(per[:, _MAXIMA], index, np.where(finite, extremes, -math.inf))
        for j in range(2):
            rows = np.flatnonzero(finite[:, j])
            if rows.size:
                last = np.full(robots, -1)
                np.maximum.at(last, index[rows], rows)
                found = last >= 0
                per[found, _FINALS.start + j] = extremes[last[found], j]
        errors = codes == _ERROR
        if np.any(errors):
            rows = np.flatnonzero(errors)
            first = np.full(robots, len(link))
            np.minimum.at(first, index[rows], rows)
            found = (first < len(link)) & np.isnan(per[:, _FIRST])
            per[found, _FIRST] = cols["t"][first[found]]
        self._names_from(index, controller)

    def _add_ticks(self, first: BoolArray, cols: Mapping[str, FloatArray]) -> None:
        if not np.any(first):
            return
        ticks = cols["tick"][first]
        self.ticks += int(ticks.size)
        steps = np.diff(np.concatenate(([self._last_tick], ticks))) - 1
        self.missed += int(np.sum(steps[steps > 0]))
        self._last_tick = float(ticks[-1])
        self._last_t = float(cols["t"][first][-1])
        self._last_wall = float(cols["wall"][first][-1])
        self.overruns += int(np.count_nonzero(cols["overrun"][first] > 0))
        self.jitter.add(cols["lateness"][first] * 1e3)
        self.solve.add(cols["solve_time"][first] * 1e3)
        self.latency.add(cols["latency"][first] * 1e3)
        for name in STAGE_COLUMNS:
            self.stages[name].add(cols[name][first] * 1e3)
        to_write = cols["pose_read"] + cols["solve_time"] + cols["wheel_map"] + cols["send"]
        self.stages["pose_to_last_write"].add(to_write[first] * 1e3)

    def _controller(self, robot: int) -> str:
        names = self.meta.get("controllers")
        if isinstance(names, list) and robot < len(names):
            return str(names[robot])
        return self._names[robot] or ""

    def _robot(self, robot: int) -> dict[str, Any]:
        values = self._per[robot]

        def get(name: str) -> float:
            return float(values[_AT[name]])

        def mean(name: str) -> float:
            count = get(f"{name}_count")
            return get(f"{name}_sum") / count if count else math.nan

        def maximum(name: str) -> float:
            return get(f"{name}_max") if get(f"{name}_count") else math.nan

        sent = int(get("sent"))
        busy, late, errors = int(get("link_busy")), int(get("link_pending")), int(get("link_error"))
        no_input = int(get("link_no_input"))
        return {
            "robot": robot,
            "controller": self._controller(robot),
            "ticks": int(get("rows")),
            "sent": sent,
            "stale": int(get("stale")),
            "link_problems": busy + late + no_input + errors,
            "link_errors": errors,
            "link_busy": busy,
            "link_late": late,
            "no_input": no_input,
            "first_link_error_t": get("first_error_t"),
            "body_error_mean": mean("body_error"),
            "body_error_max": maximum("body_error"),
            "body_error_final": get("body_error_final"),
            "body_error_mean_after_10s": mean("body_error_after_10s"),
            "nid_error_mean": mean("nid_error"),
            "nid_error_max": maximum("nid_error"),
            "nid_error_final": get("nid_error_final"),
            "l_mean": mean("l"),
            "dt_mean": mean("dt"),
            "w_rms": math.sqrt(mean("w2")) if sent else math.nan,
            "saturated_fraction": get("saturated_sent") / sent if sent else 0.0,
        }

    def summary(
        self, *, dropped: int = 0, extra: Mapping[str, Any] | None = None
    ) -> dict[str, Any]:
        """The summary (:func:`nidmpc.loop.log.summarize`'s keys) of the rows added so far;
        ``dropped`` rows the reader left out, ``extra`` entries added at the top level."""
        summary: dict[str, Any] = {
            "robots": self._robots,
            "ticks": self.ticks,
            "duration": self._last_t if self.ticks else 0.0,
            "wall": self._last_wall if self.ticks else 0.0,
            "time_scale": float(self.meta.get("time_scale", 1.0)),
            "period": float(self.meta.get("period", math.nan)),
            "overruns": self.overruns,
            "missed": self.missed,
            "jitter_ms": self.jitter.describe(),
            "solve_ms": self.solve.describe(),
            "latency_ms": self.latency.describe(),
            "stages_ms": {name: q.describe() for name, q in self.stages.items()},
            "dropped_rows": dropped,
            "per_robot": [self._robot(i) for i in range(self._robots)],
        }
        if extra:
            summary.update(extra)
        return summary
