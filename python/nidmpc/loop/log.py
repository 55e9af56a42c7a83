"""The loop's log: every tick of every robot in CSV, written as it happens; summaries and figures.

A run folder holds ``run.json`` (written before the first tick: robots, controllers, profile,
period, time scale, references), ``ticks.csv`` (one row per robot per tick, columns
:data:`LOG_COLUMNS`, the whole tick written with one ``write`` and flushed, so a crash of the loop
loses at most the tick it was in) and, after a run that ended normally or by an exception or a
signal, ``summary.json``. :class:`TickLog` feeds every tick it writes to its
:class:`nidmpc.loop.summary.SummaryAccumulator`, so the run's summary needs no re-read of the log.
:class:`LogChunks` reads a log in chunks of whole ticks up to its last complete tick (so the log of
a killed run is readable) in memory independent of its length: :func:`summarize_log` and
:func:`nidmpc.analysis.metrics.paper_metrics_log` use it; :func:`read_log` reads it whole into
arrays for plots and analysis (its peak is about 830 bytes per row: 1.8 GB for an hour of 20
robots).

Column meanings (units): ``tick`` index of the deadline (gaps are missed deadlines), ``t`` the
controller's time ``tick * period`` (s, emulated), ``wall`` real seconds since the first deadline,
``x, y, theta`` the pose the controller saw (m, m, rad), ``pose_age`` its age (s, emulated),
``stale`` 1 if it was too old to act on, ``r_*``/``rdot_*`` the reference (m, m/s), ``l`` (m),
``dt`` (s), ``xsi_*`` the NID point (m), ``v`` (m/s), ``w`` (rad/s), ``wheel_*_cmd`` wheel speeds
before saturation and ``wheel_*`` as sent (rad/s), ``wheel_*_meas`` the true wheel speeds from the
emulator's tracker feed (NaN from a real tracker), ``saturated`` 1 if saturation changed the
command, ``sent`` 1 if a command was sent, ``link`` the link's state (``ok``, ``stale`` = not sent,
``busy`` = previous command still unanswered, ``pending`` = not acknowledged within the tick,
``no_input`` = the controller had no input for it (its solver failed) and a stop was sent, or the
error's name), ``body_error = ||xbar - r||`` and ``nid_error = ||x_si - r||`` (m) of the pose the
controller acted on, ``iterations`` of the solver, ``x_true, y_true, theta_true`` the true pose of
a simulated plant (NaN for real robots), and per tick: ``solve_time`` (s, real) of the
controller, ``lateness`` (s, real) after the deadline, ``latency`` (s, real) from the pose's
arrival to the commands' acknowledgement, ``overrun`` 1 if the tick's work up to its log write
(pose, controller, send, link report, progress line) ended after the next deadline: the deadlines
it covered are skipped, so every gap in ``tick`` follows a row with ``overrun`` 1; then that
latency by stage (s, real; :class:`nidmpc.loop.tick.Stages`): ``pose_read`` from the pose's
arrival to the controller's start, (``solve_time``,) ``wheel_map`` from the controller's end to
the first write, ``send`` from the first write to the last, ``ack`` from the last write to the
last acknowledgement (or the send's budget); ``pose_read + solve_time + wheel_map + send`` is
the pose's way to the last board. NaN where a stage has no meaning: all four on a simulated
plant, ``send`` and ``ack`` where the plant does not report its writes (then ``wheel_map`` ends
at the send's start). :data:`REAL_TIME_COLUMNS` are the columns measured on the wall clock. A
log of an earlier version, without the stage columns, reads with them NaN.
"""

from __future__ import annotations

import csv
import errno
import io
import itertools
import json
import math
import os
import time
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

import nidmpc
from nidmpc._core import float_rows_text
from nidmpc._types import FloatArray
from nidmpc.control.base import Controller, ControllerGroups
from nidmpc.control.goto import GoToPose
from nidmpc.control.tracking import ReferenceTracker
from nidmpc.driver.lifetime import Closing
from nidmpc.loop.settings import LoopSettings
from nidmpc.loop.summary import SummaryAccumulator
from nidmpc.loop.tick import NO_STAGES, STAGE_COLUMNS, Stages

__all__ = [
    "LOG_COLUMNS",
    "LOG_NAME",
    "META_NAME",
    "REAL_TIME_COLUMNS",
    "SUMMARY_NAME",
    "LogChunks",
    "LoopLog",
    "TickLog",
    "format_summary",
    "read_log",
    "read_meta",
    "run_meta",
    "summarize",
    "summarize_log",
    "write_json",
]

LOG_NAME = "ticks.csv"
META_NAME = "run.json"
SUMMARY_NAME = "summary.json"

LOG_COLUMNS = (
    "tick",
    "t",
    "wall",
    "robot",
    "controller",
    "x",
    "y",
    "theta",
    "pose_age",
    "stale",
    "r_x",
    "r_y",
    "rdot_x",
    "rdot_y",
    "l",
    "dt",
    "xsi_x",
    "xsi_y",
    "v",
    "w",
    "wheel_left_cmd",
    "wheel_right_cmd",
    "wheel_left",
    "wheel_right",
    "wheel_left_meas",
    "wheel_right_meas",
    "saturated",
    "sent",
    "link",
    "body_error",
    "nid_error",
    "iterations",
    "x_true",
    "y_true",
    "theta_true",
    "solve_time",
    "lateness",
    "latency",
    "overrun",
    *STAGE_COLUMNS,
)
"""Columns of ``ticks.csv``, in file order (see the module docstring)."""
REAL_TIME_COLUMNS = ("wall", "solve_time", "lateness", "latency", *STAGE_COLUMNS)
"""The columns measured on the wall clock: the rest of a simulated run's log is the same on
every run of the same settings."""
_EARLIER_COLUMNS = LOG_COLUMNS[: -len(STAGE_COLUMNS)]
"""The columns of a log written before the stage columns existed."""

_TEXT_COLUMNS = ("controller", "link")
_ROBOT_COLUMNS = LOG_COLUMNS[5 : LOG_COLUMNS.index("solve_time")]
_NUMERIC_ROBOT = tuple(c for c in _ROBOT_COLUMNS if c != "link")
_LINK_AT = _ROBOT_COLUMNS.index("link")
_SUMMARY_ROBOT = [
    (c, _NUMERIC_ROBOT.index(c))
    for c in ("stale", "sent", "body_error", "nid_error", "l", "dt", "w", "saturated")
]
"""The per-robot columns the summary needs, with their place in a tick's table."""


def _number(value: float) -> str:
    return repr(float(value))


class TickLog(Closing):
    """Writes ``ticks.csv`` one tick at a time: one ``write`` per tick, flushed at once.

    ``fsync`` also forces every tick to the disk (survives a power cut, costs a sync per tick);
    without it a tick survives the death of the process, not of the machine.
    """

    def __init__(
        self,
        path: Path | str,
        names: Sequence[str],
        *,
        fsync: bool = False,
        meta: Mapping[str, Any] | None = None,
    ) -> None:
        """Create (truncate) ``path``, write the header; ``names``: each robot's controller,
        ``meta``: the run's ``run.json`` (period, time scale) for :attr:`accumulator`."""
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.names = [str(n) for n in names]
        self.fsync = fsync
        self._file = open_output(self.path)
        self._file.write(",".join(LOG_COLUMNS) + "\n")
        self._file.flush()
        self.ticks = 0
        info = dict(meta or {})
        info["robots"] = len(self.names)
        info.setdefault("controllers", self.names)
        self.accumulator = SummaryAccumulator(info)
        """The run's summary so far, fed every tick as it is written (no re-read of the log)."""
        self._robot = np.arange(len(self.names), dtype=np.float64)
        self._prefixes = [f"{i},{_csv_text(name)}," for i, name in enumerate(self.names)]

    def write_tick(
        self,
        tick: int,
        t: float,
        wall: float,
        values: Mapping[str, Any],
        link: Sequence[str],
        solve_time: float,
        lateness: float,
        latency: float,
        overrun: bool,
        stages: Stages = NO_STAGES,
    ) -> None:
        """Append one tick: ``values[column]`` an array with one entry per robot for every
        per-robot numeric column, ``link`` one state per robot, then the per-tick timings and
        the latency's ``stages``."""
        count = len(self.names)
        table = np.empty((count, len(_NUMERIC_ROBOT)))
        for j, c in enumerate(_NUMERIC_ROBOT):
            table[:, j] = np.asarray(values[c], dtype=np.float64).reshape(count)
        head = f"{tick},{_number(t)},{_number(wall)},"
        tail = (
            f",{_number(solve_time)},{_number(lateness)},{_number(latency)},{int(overrun)},"
            + ",".join(map(_number, stages))
            + "\n"
        )
        # The numbers' text is repr's (_number's), made in C++: no Python call per number.
        before = float_rows_text(table[:, :_LINK_AT])
        after = float_rows_text(table[:, _LINK_AT:])
        lines = [
            f"{head}{prefix}{left},{state},{right}{tail}"
            for prefix, left, state, right in zip(self._prefixes, before, link, after)
        ]
        self._file.write("".join(lines))
        self._file.flush()
        if self.fsync:
            os.fsync(self._file.fileno())
        self.ticks += 1
        columns: dict[str, FloatArray | float] = {c: table[:, j] for c, j in _SUMMARY_ROBOT}
        columns.update(
            tick=float(tick),
            t=float(t),
            wall=float(wall),
            robot=self._robot,
            solve_time=float(solve_time),
            lateness=float(lateness),
            latency=float(latency),
            overrun=float(overrun),
        )
        columns.update(zip(STAGE_COLUMNS, map(float, stages)))
        self.accumulator.add_rows(columns, self.names, link)

    def close(self) -> None:
        """Flush and close the file. Closing twice is harmless."""
        if not self._file.closed:
            self._file.flush()
            self._file.close()


def _csv_text(text: str) -> str:
    if any(ch in text for ch in ',"\n\r'):
        buffer = io.StringIO()
        csv.writer(buffer).writerow([text])
        return buffer.getvalue().rstrip("\r\n")
    return text


@dataclass
class LoopLog:
    """A log read back: ``columns[name]`` one entry per row (robot-major within a tick) for every
    numeric column, ``controller`` and ``link`` the text columns, ``robots`` the fleet size,
    ``meta`` the contents of ``run.json`` (empty if absent), ``dropped`` rows left out (a
    truncated last line or an incomplete last tick)."""

    columns: dict[str, FloatArray]
    controller: list[str]
    link: list[str]
    robots: int
    meta: dict[str, Any] = field(default_factory=dict)
    dropped: int = 0

    @property
    def rows(self) -> int:
        """Number of rows."""
        return len(self.controller)

    @property
    def ticks(self) -> int:
        """Number of complete ticks."""
        return self.rows // self.robots if self.robots else 0

    def robot(self, index: int) -> dict[str, FloatArray]:
        """Every numeric column of robot ``index``, one entry per tick (the plots' columns)."""
        mask = self.columns["robot"] == index
        return {name: values[mask] for name, values in self.columns.items()}

    def robot_controller(self, index: int) -> str:
        """The controller name of robot ``index``."""
        names = self.meta.get("controllers")
        if isinstance(names, list) and index < len(names):
            return str(names[index])
        rows = np.flatnonzero(self.columns["robot"] == index)
        return self.controller[int(rows[0])] if rows.size else ""

    def run_names(self, max_robots: int = 8) -> dict[int, str]:
        """A name per robot that has rows (at most ``max_robots``, the first ones): its
        controller's name when every robot runs its own, else ``robot <i> <controller>``."""
        indices = [i for i in range(min(self.robots, max_robots)) if self.robot(i)["t"].size]
        names = [self.robot_controller(i) for i in indices]
        if len(set(names)) == len(names):
            return dict(zip(indices, names))
        return {i: f"robot {i} {name}" for i, name in zip(indices, names)}

    def robot_links(self, index: int) -> list[str]:
        """The ``link`` column of robot ``index``."""
        mask = self.columns["robot"] == index
        return [state for state, keep in zip(self.link, mask.tolist()) if keep]

    def per_tick(self, name: str) -> FloatArray:
        """A per-tick column (``tick``, ``t``, ``wall``, timings), one entry per tick."""
        values: FloatArray = self.columns[name][self.columns["robot"] == 0]
        return values


def read_meta(path: Path | str) -> dict[str, Any]:
    """The ``run.json`` beside ``ticks.csv`` (``path``: the log or its run folder); empty if it
    is absent or is not a JSON object."""
    target = _log_path(path)
    meta_path = target.parent / META_NAME
    if not meta_path.exists():
        return {}
    try:
        loaded = json.loads(meta_path.read_text(encoding="utf-8"))
    except ValueError:
        return {}
    return loaded if isinstance(loaded, dict) else {}


def _log_path(path: Path | str) -> Path:
    target = Path(path)
    return target / LOG_NAME if target.is_dir() else target


_NUMERIC_AT = [i for i, c in enumerate(LOG_COLUMNS) if c not in _TEXT_COLUMNS]
_NUMERIC_NAMES = [LOG_COLUMNS[i] for i in _NUMERIC_AT]
_CONTROLLER_AT = LOG_COLUMNS.index("controller")
_LINK_AT_ROW = LOG_COLUMNS.index("link")
_TICK_AT = _NUMERIC_NAMES.index("tick")
_ROBOT_AT = _NUMERIC_NAMES.index("robot")


class LogChunks:
    """``ticks.csv`` (or a run folder holding it) read in chunks of at most about ``rows`` rows,
    each a :class:`LoopLog` of whole ticks, in memory independent of the log's length.

    Iterate once. Left out, as :func:`read_log` does: a last line without its newline, rows that
    do not parse, and a last tick with fewer rows than robots (the loop was killed while writing
    it); :attr:`dropped` counts them once the iteration has ended, :attr:`robots` is the fleet
    size (``run.json``'s, else the highest robot index + 1).
    """

    def __init__(self, path: Path | str, rows: int = 8192) -> None:
        """Open nothing yet; ``rows`` (>= 1) bounds a chunk."""
        self.path = _log_path(path)
        self.meta = read_meta(self.path)
        self.rows = max(1, int(rows))
        self.dropped = 0
        self.robots = int(self.meta.get("robots", 0) or 0)
        self._highest = -1
        self._width = len(LOG_COLUMNS)

    def __iter__(self) -> Iterator[LoopLog]:
        """The chunks, in file order."""
        with self.path.open(encoding="utf-8") as file:
            lines = self._complete_lines(file)
            header = next(csv.reader(itertools.islice(lines, 1)), None)
            if header is not None and tuple(header) == _EARLIER_COLUMNS:
                self._width = len(_EARLIER_COLUMNS)  # without the stages: read as NaN
            elif header is None or tuple(header) != LOG_COLUMNS:
                raise ValueError(
                    f"{self.path}: header {header!r} is not the loop log's {list(LOG_COLUMNS)}"
                )
            held: tuple[FloatArray, list[str], list[str]] | None = None
            while True:
                batch = list(itertools.islice(lines, self.rows))
                if not batch:
                    break
                table, controller, link = self._parse(batch)
                if held is not None:
                    table = np.concatenate((held[0], table))
                    controller = held[1] + controller
                    link = held[2] + link
                    held = None
                if not link:
                    continue
                # The rows of the newest tick wait for the next chunk: it may be incomplete.
                ticks = table[:, _TICK_AT]
                newest = np.flatnonzero(ticks != ticks[-1])
                split = int(newest[-1]) + 1 if newest.size else 0
                limit = self.robots if self.robots else self.rows
                if len(link) - split < limit:
                    held = (table[split:], controller[split:], link[split:])
                    table, controller, link = table[:split], controller[:split], link[:split]
                if link:
                    yield self._chunk(table, controller, link)
            if held is not None:
                if not self.robots:
                    self.robots = self._highest + 1
                if len(held[2]) < self.robots:
                    self.dropped += len(held[2])
                else:
                    yield self._chunk(*held)
        if not self.robots:
            self.robots = self._highest + 1

    def _complete_lines(self, file: Iterable[str]) -> Iterator[str]:
        for line in file:
            if line.endswith("\n"):
                yield line
            else:
                self.dropped += 1

    def _parse(self, batch: list[str]) -> tuple[FloatArray, list[str], list[str]]:
        """The rows of ``batch`` (complete lines) that parse: numbers, controllers, links."""
        width = self._width
        numeric = [i for i in _NUMERIC_AT if i < width]
        table: FloatArray | None = None
        if any('"' in line for line in batch):  # quoted names: the csv module's reader
            parsed = list(csv.reader(batch))
            rows = [row for row in parsed if len(row) == width]
            self.dropped += len(parsed) - len(rows)
        else:
            lines = [line for line in batch if line.count(",") == width - 1]
            self.dropped += len(batch) - len(lines)
            try:  # NumPy's C parser, every row at once; the text columns by splitting
                table = (
                    np.loadtxt(lines, delimiter=",", usecols=numeric, ndmin=2, comments=None)
                    if lines
                    else np.zeros((0, len(numeric)))
                )
                heads = [line.split(",", _LINK_AT_ROW + 1) for line in lines]
                controller = [head[_CONTROLLER_AT] for head in heads]
                link = [head[_LINK_AT_ROW] for head in heads]
            except ValueError:  # some row does not parse: row by row
                rows = [line[:-1].split(",") for line in lines]
        if table is None:
            kept: list[list[str]] = []
            numbers: list[list[float]] = []
            for row in rows:
                try:
                    numbers.append([float(row[i]) for i in numeric])
                except ValueError:
                    self.dropped += 1
                    continue
                kept.append(row)
            table = np.asarray(numbers, dtype=np.float64).reshape(len(kept), len(numeric))
            controller = [row[_CONTROLLER_AT] for row in kept]
            link = [row[_LINK_AT_ROW] for row in kept]
        absent = len(_NUMERIC_AT) - len(numeric)  # the stage columns of an earlier log
        if absent:
            table = np.hstack((table, np.full((len(table), absent), np.nan)))
        if table.size:
            self._highest = max(self._highest, int(np.max(table[:, _ROBOT_AT])))
        return table, controller, link

    def _chunk(self, table: FloatArray, controller: list[str], link: list[str]) -> LoopLog:
        columns = {name: table[:, j].copy() for j, name in enumerate(_NUMERIC_NAMES)}
        return LoopLog(columns, controller, link, self.robots, self.meta)


def _thinned(part: LoopLog, step: int) -> LoopLog:
    """The rows of ``part`` whose tick number is a multiple of ``step`` (whole ticks)."""
    if step == 1:
        return part
    keep = np.remainder(part.columns["tick"], step) == 0
    rows = np.flatnonzero(keep)
    return LoopLog(
        {name: values[keep] for name, values in part.columns.items()},
        [part.controller[i] for i in rows],
        [part.link[i] for i in rows],
        part.robots,
        part.meta,
        part.dropped,
    )


def read_log(path: Path | str, *, max_ticks: int | None = None) -> LoopLog:
    """Read ``ticks.csv`` (or a run folder holding it) up to its last complete tick into arrays
    (for plots and analysis; a summary needs only :func:`summarize_log`).

    With ``max_ticks``, a log of more ticks is thinned as it is read: only the ticks whose
    number is a multiple of a power of two are kept, the smallest that keeps at most
    ``max_ticks`` of them, so memory is bounded whatever the log's length (figures of a long
    run); a log of at most ``max_ticks`` ticks is read whole either way.

    A last line without its newline, rows that do not parse, and a last tick with fewer rows
    than robots (the loop was killed while writing it) are left out and counted in ``dropped``.
    """
    if max_ticks is not None and (isinstance(max_ticks, bool) or max_ticks < 1):
        raise ValueError(f"max_ticks must be a positive integer or None, got {max_ticks!r}")
    chunks = LogChunks(path, rows=65536 if max_ticks is None else 8192)
    parts: list[LoopLog] = []
    step = 1
    kept = 0
    for part in chunks:
        parts.append(_thinned(part, step))
        kept += len(np.unique(parts[-1].columns["tick"]))
        while max_ticks is not None and kept > max_ticks:
            step *= 2
            parts = [_thinned(p, step) for p in parts]
            kept = sum(len(np.unique(p.columns["tick"])) for p in parts)
    columns = {
        name: np.concatenate([part.columns[name] for part in parts]) if parts else np.zeros(0)
        for name in _NUMERIC_NAMES
    }
    controller = [name for part in parts for name in part.controller]
    link = [state for part in parts for state in part.link]
    return LoopLog(columns, controller, link, chunks.robots, chunks.meta, chunks.dropped)


def summarize(log: LoopLog, *, extra: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The summary of a run from its log read whole (:class:`nidmpc.loop.summary.SummaryAccumulator`
    over all its rows): loop timing statistics (ms, real time) and one entry per robot (ticks,
    commands sent, stale skips, link problems, tracking errors, ``l``, ``dt``).

    ``extra`` entries (e.g. how the run ended) are added at the top level.
    """
    meta = dict(log.meta)
    meta["robots"] = log.robots
    accumulator = SummaryAccumulator(meta)
    accumulator.add_rows(log.columns, log.controller, log.link)
    return accumulator.summary(dropped=log.dropped, extra=extra)


def summarize_log(path: Path | str, *, extra: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """:func:`summarize` of the log at ``path`` (``ticks.csv`` or its run folder), read in chunks:
    the memory it needs does not grow with the log."""
    chunks = LogChunks(path)
    accumulator = SummaryAccumulator(chunks.meta)
    for chunk in chunks:
        accumulator.add_rows(chunk.columns, chunk.controller, chunk.link)
    return accumulator.summary(dropped=chunks.dropped, extra=extra)


def _cell(value: Any) -> str:
    if isinstance(value, float):
        if math.isnan(value):
            return "n/a"
        return f"{value:.4g}"
    return str(value)


def format_summary(summary: Mapping[str, Any]) -> str:
    """The summary as text: one line of loop timing, then a Markdown table of the robots."""
    jitter, solve, latency = summary["jitter_ms"], summary["solve_ms"], summary["latency_ms"]
    lines = [
        f"{summary['ticks']} ticks, {summary['duration']:.2f} s at time scale "
        f"{summary['time_scale']:g} ({summary['wall']:.2f} s real), "
        f"ended: {summary.get('end', 'unknown')}",
        f"jitter p50/p99/max {jitter['p50']:.3f}/{jitter['p99']:.3f}/{jitter['max']:.3f} ms, "
        f"solve p50/p99/max {solve['p50']:.3f}/{solve['p99']:.3f}/{solve['max']:.3f} ms, "
        f"pose-to-command p50/p99/max {latency['p50']:.3f}/{latency['p99']:.3f}/"
        f"{latency['max']:.3f} ms, overruns {summary['overruns']}, missed {summary['missed']}",
    ]
    stages = summary.get("stages_ms", {})
    to_write = stages.get("pose_to_last_write", {})
    if to_write.get("count", 0) > 0:
        parts = [("pose read", stages["pose_read"]), ("control", solve)]
        parts += [(name.replace("_", " "), stages[name]) for name in STAGE_COLUMNS[1:]]
        lines.append(
            f"pose to last write p50/p99/max {to_write['p50']:.3f}/{to_write['p99']:.3f}/"
            f"{to_write['max']:.3f} ms; by stage p50/p99 "
            + ", ".join(f"{name} {q['p50']:.3f}/{q['p99']:.3f}" for name, q in parts)
            + " ms"
        )
    lines.append("")
    keys = (
        ("robot", "robot"),
        ("controller", "controller"),
        ("sent", "sent"),
        ("stale", "stale"),
        ("link_errors", "link errors"),
        ("link_busy", "busy"),
        ("link_late", "late acks"),
        ("body_error_mean", "mean ||xbar-r|| (m)"),
        ("body_error_final", "final ||xbar-r|| (m)"),
        ("nid_error_mean", "mean ||x_si-r|| (m)"),
        ("nid_error_final", "final ||x_si-r|| (m)"),
        ("l_mean", "mean l (m)"),
        ("dt_mean", "mean dt (s)"),
        ("w_rms", "RMS w (rad/s)"),
    )
    lines.append("| " + " | ".join(label for _, label in keys) + " |")
    lines.append("| " + " | ".join("---:" for _ in keys) + " |")
    for robot in summary["per_robot"]:
        lines.append("| " + " | ".join(_cell(robot[key]) for key, _ in keys) + " |")
    return "\n".join(lines) + "\n"


def _tracker_parts(controller: Controller) -> list[ReferenceTracker]:
    if isinstance(controller, ReferenceTracker):
        return [controller]
    if isinstance(controller, ControllerGroups):
        return [part for c, _ in controller.parts for part in _tracker_parts(c)]
    return []


def _reference_meta(controller: Controller) -> list[dict[str, Any]]:
    refs: list[dict[str, Any]] = [{"kind": "none"} for _ in range(controller.count)]
    parts: list[tuple[Controller, NDArray[np.intp]]]
    if isinstance(controller, ControllerGroups):
        parts = list(controller.parts)
    else:
        parts = [(controller, np.arange(controller.count))]
    for part, rows in parts:
        if isinstance(part, ReferenceTracker):
            for row, ref in zip(rows.tolist(), part.references.references):
                if isinstance(ref, nidmpc.EllipseReference):
                    refs[row] = {
                        "kind": "ellipse",
                        "a": ref.a,
                        "b": ref.b,
                        "omega": ref.omega,
                        "phase": ref.phase,
                        "center_x": ref.center_x,
                        "center_y": ref.center_y,
                    }
                else:
                    refs[row] = {"kind": "callable", "repr": repr(ref)}
        elif isinstance(part, GoToPose):
            for row, goal in zip(rows.tolist(), np.asarray(part.goals).tolist()):
                refs[row] = {"kind": "goal", "pose": goal}
    return refs


def run_meta(
    controller: Controller,
    robot: nidmpc.RobotProfile,
    settings: LoopSettings,
    extra: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """What ``run.json`` records about a run."""
    trackers = _tracker_parts(controller)
    meta: dict[str, Any] = {
        "robots": controller.count,
        "controllers": controller.robot_names(),
        "period": settings.period,
        "time_scale": settings.time_scale,
        "duration": settings.duration,
        "saturation": settings.saturation.value,
        "max_pose_age": settings.max_pose_age,
        "profile": {
            "wheel_radius": robot.wheel_radius,
            "base_length": robot.base_length,
            "max_speed": robot.max_speed,
            "wheel_speed_limit": robot.wheel_speed_limit,
        },
        "static_l": trackers[0].static_l if trackers else None,
        "l_bounds": list(trackers[0].l_bounds) if trackers else None,
        "dt_bounds": list(trackers[0].dt_bounds) if trackers else None,
        "references": _reference_meta(controller),
        "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }
    if extra:
        meta.update(extra)
    return meta


def open_output(path: Path | str, mode: str = "w") -> Any:
    """Open a run's output file ``path`` for writing (``"w"`` text, ``"wb"`` binary), created or
    truncated, never through a symbolic link: a link there (which could point anywhere) is an
    OSError naming it, and nothing is written."""
    flags = os.O_WRONLY | os.O_CREAT | os.O_TRUNC | os.O_NOFOLLOW | os.O_CLOEXEC
    try:
        fd = os.open(path, flags, 0o644)
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise OSError(
                errno.ELOOP,
                f"{path} is a symbolic link: nidmpc writes its outputs only as regular files",
            ) from None
        raise
    if "b" in mode:
        return os.fdopen(fd, mode)
    return os.fdopen(fd, mode, encoding="utf-8", newline="")


def write_json(path: Path, data: Mapping[str, Any]) -> None:
    """Write ``data`` as indented JSON (``run.json``, ``summary.json``)."""
    with open_output(path) as file:
        file.write(json.dumps(data, indent=2, default=str) + "\n")
