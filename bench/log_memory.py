"""Benchmark of the memory a long run's log costs (not a test).

Writes a ``ticks.csv`` of ``--robots`` robots (default 20) for ``--duration`` seconds of the
0.033 s loop (default one hour: 109,091 ticks) into a temporary folder, through
:class:`nidmpc.loop.log.TickLog` itself (the schema, the ``run.json`` and the incremental summary
of a real run; robot 0 tracks the paper's ellipse, so the metrics table is computed too), then
prints:

- the RSS of this process before the first tick and after the last one: what the summary kept
  during the run costs (the accumulator fed every tick), and the accumulator's time per tick;
- the peak RSS (``getrusage`` of the child) and wall time of ``nidmpc run --from-log FOLDER
  --no-figures``: the report of the log, read in chunks; with ``--figures`` also with its
  figures, drawn from the log thinned to at most ``FIGURE_TICKS`` ticks.

The folder is deleted at the end (``--keep`` keeps it). Run::

    PYTHONPATH=python .venv/bin/python bench/log_memory.py [--duration 3600] [--robots 20]
"""

from __future__ import annotations

import argparse
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import nidmpc
from nidmpc.analysis.plots import FIGURE_TICKS
from nidmpc.control import ReferenceTracker
from nidmpc.loop import LoopSettings, TickLog
from nidmpc.loop.log import LOG_COLUMNS, LOG_NAME, META_NAME, run_meta, write_json
from nidmpc.loop.summary import SummaryAccumulator

PERIOD = 0.033
ROBOT_COLUMNS = [c for c in LOG_COLUMNS[5:-4] if c != "link"]
VARIANTS = 257
"""Distinct random ticks cycled through (their values also drift with the tick)."""


def rss_kib() -> int:
    """This process's resident set now (kB), from /proc."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    return -1


def tick_values(robots: int, rng: np.random.Generator) -> list[dict[str, np.ndarray]]:
    """Per-robot column values of ``VARIANTS`` plausible ticks (finite, random digits)."""
    variants = []
    for _ in range(VARIANTS):
        values = {c: rng.normal(0.0, 0.3, robots) for c in ROBOT_COLUMNS}
        values["stale"] = np.zeros(robots)
        values["sent"] = np.ones(robots)
        values["saturated"] = (rng.random(robots) < 0.1).astype(np.float64)
        values["iterations"] = rng.integers(1, 5, robots).astype(np.float64)
        values["l"] = rng.uniform(0.05, 0.1, robots)
        values["dt"] = rng.uniform(0.5, 5.0, robots)
        values["body_error"] = np.abs(values["body_error"])
        values["nid_error"] = np.abs(values["nid_error"])
        variants.append(values)
    return variants


def write_log(folder: Path, robots: int, duration: float) -> tuple[int, int, float, int]:
    """Write the log; return (RSS before, RSS after (kB), seconds, ticks)."""
    robot = nidmpc.RobotProfile.gritsbot()
    refs = [nidmpc.EllipseReference(phase=2 * math.pi * i / robots) for i in range(robots)]
    settings = LoopSettings(period=PERIOD, duration=duration)
    meta = run_meta(ReferenceTracker(robot, refs, mode="pmpc_paper"), robot, settings)
    write_json(folder / META_NAME, meta)
    rng = np.random.default_rng(7)
    variants = tick_values(robots, rng)
    links = ["ok"] * robots
    total = settings.ticks
    timings = rng.gamma(2.0, 1.0, (4096, 3)) * np.array([2e-4, 4e-4, 1.8e-2])
    before = rss_kib()
    began = time.perf_counter()
    with TickLog(folder / LOG_NAME, meta["controllers"], meta=meta) as log:
        for k in range(total):
            values = variants[k % VARIANTS]
            late, solve, latency = timings[k % 4096].tolist()
            t = k * PERIOD
            log.write_tick(k, t, t + late, values, links, solve, late, latency, False)
        summary = log.accumulator.summary()
    seconds = time.perf_counter() - began
    after = rss_kib()
    assert summary["ticks"] == total
    return before, after, seconds, total


def accumulator_cost(robots: int, ticks: int) -> float:
    """CPU microseconds per tick of the summary accumulator alone (``ticks`` ticks)."""
    rng = np.random.default_rng(3)
    variants = tick_values(robots, rng)
    accumulator = SummaryAccumulator({"robots": robots})
    robot = np.arange(robots, dtype=np.float64)
    names = ["pmpc_paper"] * robots
    links = ["ok"] * robots
    began = time.process_time()
    for k in range(ticks):
        columns: dict[str, np.ndarray | float] = dict(variants[k % VARIANTS])
        columns.update(
            tick=float(k),
            t=k * PERIOD,
            wall=k * PERIOD,
            robot=robot,
            solve_time=4e-4,
            lateness=2e-4,
            latency=1.8e-2,
            overrun=0.0,
        )
        accumulator.add_rows(columns, names, links)
    return 1e6 * (time.process_time() - began) / ticks


def child(command: list[str], output: Path) -> tuple[int, float, int]:
    """Run ``command`` (stdout into ``output``); its own peak RSS (kB, ``wait4``), wall time
    and exit status."""
    began = time.perf_counter()
    with output.open("w") as sink:
        process = subprocess.Popen(command, stdout=sink, stderr=subprocess.STDOUT)
        _, status, usage = os.wait4(process.pid, 0)
    process.returncode = os.waitstatus_to_exitcode(status)
    return usage.ru_maxrss, time.perf_counter() - began, process.returncode


def report_child(folder: Path, out: Path, figures: bool = False) -> tuple[int, float, str]:
    """Peak RSS (kB) and wall time of ``nidmpc run --from-log`` in a child; its stdout."""
    command = [sys.executable, "-m", "nidmpc", "run", "--from-log", str(folder)]
    command += ([] if figures else ["--no-figures"]) + ["--output", str(out)]
    text = out.parent / "report.txt"
    peak, seconds, code = child(command, text)
    if code != 0:
        raise SystemExit(f"nidmpc run --from-log failed ({code}): {text.read_text()}")
    return peak, seconds, text.read_text()


def read_log_child(folder: Path) -> tuple[int, float]:
    """Peak RSS (kB) and wall time of a child that reads the log whole (``read_log``)."""
    code = "import sys; from nidmpc.loop import read_log; print(read_log(sys.argv[1]).rows)"
    peak, seconds, _ = child([sys.executable, "-c", code, str(folder)], folder / "rows.txt")
    return peak, seconds


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=3600.0, help="emulated seconds")
    parser.add_argument("--robots", type=int, default=20)
    parser.add_argument("--keep", action="store_true", help="keep the generated folder")
    parser.add_argument(
        "--figures", action="store_true", help="also measure the report with its figures"
    )
    parser.add_argument(
        "--read-log", action="store_true", help="also measure read_log (the whole log in arrays)"
    )
    args = parser.parse_args()
    root = Path(tempfile.mkdtemp(prefix="nidmpc-log-memory-"))
    try:
        folder = root / "run"
        folder.mkdir()
        before, after, seconds, ticks = write_log(folder, args.robots, args.duration)
        size = (folder / LOG_NAME).stat().st_size
        print(
            f"log: {ticks} ticks x {args.robots} robots = {ticks * args.robots} rows, "
            f"{size / 1e6:.1f} MB, written in {seconds:.1f} s through TickLog"
        )
        print(
            f"writer process RSS: {before / 1024:.1f} MB before the first tick, "
            f"{after / 1024:.1f} MB after the last (+{(after - before) / 1024:.1f} MB)"
        )
        cost = accumulator_cost(args.robots, 20000)
        print(f"summary accumulator alone: {cost:.1f} us of CPU per tick ({args.robots} robots)")
        peak, wall, stdout = report_child(folder, root / "report")
        print(
            f"nidmpc run --from-log --no-figures: peak RSS {peak / 1024:.1f} MB, "
            f"{wall:.1f} s wall ({ticks * args.robots / wall / 1e3:.0f} k rows/s)"
        )
        print(stdout.split("\n\n")[0])
        if args.figures:
            peak, wall, _ = report_child(folder, root / "figures", figures=True)
            print(
                f"nidmpc run --from-log (figures, the log thinned to at most {FIGURE_TICKS} "
                f"ticks): peak RSS {peak / 1024:.1f} MB, {wall:.1f} s wall"
            )
        if args.read_log:
            peak, wall = read_log_child(folder)
            print(f"read_log (whole, arrays): peak RSS {peak / 1024:.1f} MB, {wall:.1f} s wall")
        if args.keep:
            print(f"kept: {root}")
    finally:
        if not args.keep:
            shutil.rmtree(root, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
