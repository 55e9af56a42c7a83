"""Soak of the whole stack in real time (not a test): ``nidmpc run --emulate N`` (20 robots by
default, the paper's PMPC on ellipses spread over phases) for ``--duration`` seconds (default
600), watched from outside.

Twice a second it reads the resident memory (``VmRSS`` in ``/proc``) of the ``nidmpc run`` process
and of every process under it (the ``gritsbot-sim`` emulator). At the end it reads the run's
``ticks.csv`` line by line (one robot's rows: the per-tick columns are the same for all) and
prints, per minute of the run, the peak RSS of each process, the ticks, the wake-up lateness
(jitter) p50/p99/max, the overruns and missed deadlines, and the pose-to-command latency
p50/p99/max; then the run's end and the peak RSS of its report phase (summary, after the loop)::

    PYTHONPATH=python .venv/bin/python bench/soak.py --duration 600
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

import nidmpc


def _rss_kb(pid: int) -> int:
    """Resident memory of ``pid`` (kB), 0 once it is gone."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    except (FileNotFoundError, ProcessLookupError):
        pass
    return 0


def _children(pid: int) -> list[int]:
    try:
        text = Path(f"/proc/{pid}/task/{pid}/children").read_text()
    except FileNotFoundError:
        return []
    return [int(p) for p in text.split()]


def _name(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/comm").read_text().strip()
    except FileNotFoundError:
        return str(pid)


def _stats(values: list[float]) -> str:
    if not values:
        return "-"
    a = np.asarray(values) * 1e3
    return f"{np.percentile(a, 50):.2f} / {np.percentile(a, 99):.2f} / {a.max():.2f}"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=600.0, help="run time (s, real)")
    parser.add_argument("--robots", type=int, default=20)
    parser.add_argument("--folder", type=Path, help="keep the run here (default: a temp dir)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="nidmpc-soak-") as scratch:
        folder = args.folder if args.folder is not None else Path(scratch) / "soak"
        return _soak(args.robots, args.duration, folder)


def _soak(robots: int, duration: float, folder: Path) -> int:
    env = dict(os.environ)
    root = str(Path(nidmpc.__file__).resolve().parents[1])
    env["PYTHONPATH"] = root + os.pathsep + env.get("PYTHONPATH", "")
    command = [sys.executable, "-m", "nidmpc", "run", "--emulate", str(robots)]
    command += ["--duration", repr(duration), "--time-scale", "1", "--controller", "pmpc_paper"]
    command += ["--output", str(folder), "--no-figures", "--quiet"]
    log = folder / "ticks.csv"
    began = time.monotonic()
    folder.parent.mkdir(parents=True, exist_ok=True)
    with (
        (folder.parent / "soak.stdout").open("wb") as stdout,
        (folder.parent / "soak.stderr").open("wb") as stderr,
    ):
        process = subprocess.Popen(command, env=env, stdout=stdout, stderr=stderr)
    rss: dict[str, dict[int, int]] = defaultdict(dict)  # process -> minute -> peak kB
    report: dict[str, int] = defaultdict(int)
    first: float | None = None  # when the loop's first tick was logged
    while process.poll() is None:
        now = time.monotonic()
        if first is None and log.exists() and log.stat().st_size > 4096:
            first = now
        minute = 0 if first is None else int((now - first) // 60)
        for pid in [process.pid, *_children(process.pid)]:
            name = "nidmpc run" if pid == process.pid else _name(pid)
            kb = _rss_kb(pid)
            if first is not None and now - first >= duration - 0.5:  # the loop has ended
                report[name] = max(report[name], kb)
            else:
                rss[name][minute] = max(rss[name].get(minute, 0), kb)
        time.sleep(0.5)
    process.wait()
    wall = time.monotonic() - began
    per_minute = _ticks_per_minute(log)
    names = list(rss)
    head = ["minute", *[f"RSS {n} (MB)" for n in names], "ticks", "lateness p50/p99/max (ms)"]
    head += ["overruns", "missed", "pose-to-command p50/p99/max (ms)"]
    print("| " + " | ".join(head) + " |")
    print("| " + " | ".join("---:" if i else "---" for i in range(len(head))) + " |")
    for minute in sorted(per_minute):
        m = per_minute[minute]
        cells = [str(minute)]
        cells += [f"{rss[n].get(minute, 0) / 1024:.1f}" for n in names]
        cells += [str(m.ticks), _stats(m.lateness), str(m.overruns), str(m.missed)]
        cells += [_stats(m.latency)]
        print("| " + " | ".join(cells) + " |")
    peaks = ", ".join(f"{n} {kb / 1024:.1f} MB" for n, kb in report.items()) or "not sampled"
    print(f"\nreport phase (after the loop) peak RSS: {peaks}")
    print(f"exit status {process.returncode}, {wall:.1f} s real; the run printed:")
    printed = (folder.parent / "soak.stdout").read_text(encoding="utf-8").splitlines()
    print("\n".join([line for line in printed if line.strip()][:2]))
    errors = (folder.parent / "soak.stderr").read_text(encoding="utf-8").strip()
    if errors:
        print("stderr: " + errors.splitlines()[-1])
    return 0 if process.returncode == 0 else 1


@dataclass
class Minute:
    """One minute of the run's ticks."""

    ticks: int = 0
    overruns: int = 0
    missed: int = 0
    lateness: list[float] = field(default_factory=list)
    latency: list[float] = field(default_factory=list)


def _ticks_per_minute(log: Path) -> dict[int, Minute]:
    """Per minute of ``wall``: ticks, lateness, latency, overruns, missed deadlines, from robot
    0's rows of ``log`` read one line at a time."""
    minutes: dict[int, Minute] = {}
    previous = -1
    with log.open(encoding="utf-8", newline="") as file:
        reader = csv.reader(file)
        header = next(reader)
        names = ("tick", "robot", "wall", "lateness", "latency", "overrun")
        at = {name: header.index(name) for name in names}
        for row in reader:
            if len(row) != len(header) or row[at["robot"]] != "0":
                continue
            tick = int(row[at["tick"]])
            m = minutes.setdefault(int(float(row[at["wall"]]) // 60), Minute())
            m.ticks += 1
            m.lateness.append(float(row[at["lateness"]]))
            latency = float(row[at["latency"]])
            if math.isfinite(latency):
                m.latency.append(latency)
            m.overruns += int(row[at["overrun"]])
            if previous >= 0:
                m.missed += max(0, tick - previous - 1)
            previous = tick
    return minutes


if __name__ == "__main__":
    sys.exit(main())
