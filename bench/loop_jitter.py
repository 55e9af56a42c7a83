"""Benchmark of the control loop in real time on the emulator (not a test).

For 1, 5 and 20 emulated GRITSbots (``--robots`` to change), runs the paper's PMPC tracker on
ellipses spread over phases at the real 0.033 s period (time scale 1) for ``--duration`` seconds
each (default 60) and prints, per fleet size: the period jitter (how late each tick woke after its
absolute deadline) p50/p99/max, the latency from a pose's arrival to every board's
acknowledgement of the command computed from it p50/p99/max, the controller's solve time, the
tick's whole work, and the overruns and missed deadlines; then the same latency split into its
stages, tick by tick: the pose's age when the controller starts (pose read), the controller
(control), from its end to the first board write (wheel map, saturation), from there to the
last board's write (send), from the last write to the last acknowledgement (acknowledgement),
and the sum of the first four (pose to the last write). The stages are timed here by wrapping
the controller's ``compute``, the fleet's ``send`` and each board's serial ``write`` (the
loop itself is unchanged). Run::

    PYTHONPATH=python NIDMPC_GRITSBOT_SIM=build/loop/firmware_sim/gritsbot-sim \\
        .venv/bin/python bench/loop_jitter.py --duration 60
"""

from __future__ import annotations

import argparse
import math
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

import nidmpc
from nidmpc.control import ReferenceTracker
from nidmpc.driver import GRITSBOT, Emulator
from nidmpc.loop import ControlLoop, LoopSettings, describe, read_log
from nidmpc.plant.boards import BoardFleet, TrackerPoses


class Stages:
    """The latency's stages, one row per tick (see the module text), in ms."""

    def __init__(self) -> None:
        self.rows: list[tuple[float, float, float, float, float]] = []
        self._lock = threading.Lock()
        self._writes: list[float] = []
        self._began = self._ended = self._age = 0.0

    def wrap(self, controller: Any, poses: Any, fleet: Any) -> None:
        """Time ``controller.compute``, ``fleet.send`` and every board's serial writes."""
        compute, send = controller.compute, fleet.send

        def timed_compute(*args: Any) -> Any:
            sample = poses.newest()
            self._began = time.monotonic()
            self._age = self._began - sample.received if sample is not None else math.nan
            out = compute(*args)
            self._ended = time.monotonic()
            return out

        def timed_send(*args: Any) -> Any:
            with self._lock:
                self._writes = []
            states = send(*args)
            returned = time.monotonic()
            with self._lock:
                writes = sorted(self._writes)
            if writes:
                self.rows.append(
                    (
                        1e3 * self._age,
                        1e3 * (self._ended - self._began),
                        1e3 * (writes[0] - self._ended),
                        1e3 * (writes[-1] - writes[0]),
                        1e3 * (returned - writes[-1]),
                    )
                )
            return states

        controller.compute, fleet.send = timed_compute, timed_send
        for board in fleet.boards:
            port = board._serial  # a benchmark's probe on the real port (not kept on reopen)
            write = port.write

            def timed_write(data: bytes, write: Any = write) -> Any:
                result = write(data)
                with self._lock:
                    self._writes.append(time.monotonic())
                return result

            port.write = timed_write

    def describe(self) -> dict[str, dict[str, float]]:
        """p50/p99/max of each stage and of pose to the last write, in ms."""
        a = np.asarray(self.rows)
        names = ("pose read", "control", "wheel map", "send", "acknowledgement")
        out = {name: describe(a[:, k]) for k, name in enumerate(names)}
        out["pose to last write"] = describe(a[:, :4].sum(axis=1))
        return out


def run_fleet(count: int, duration: float, mode: str, folder: Path) -> dict[str, Any]:
    """One real-time run of ``count`` robots; returns the loop summary plus work statistics."""
    robot = nidmpc.RobotProfile.gritsbot()
    refs = [nidmpc.EllipseReference(phase=2 * math.pi * i / count) for i in range(count)]
    flags = ["--profile", "gritsbot"]
    for ref in refs:
        r, rdot = ref(0.0)
        heading = math.atan2(float(rdot[1]), float(rdot[0]))
        flags += ["--pose", f"{float(r[0])!r},{float(r[1])!r},{heading!r}"]
    with Emulator(count, 1.0, flags) as emulator:
        fleet = BoardFleet.from_emulator(emulator, profile=GRITSBOT)
        try:
            fleet.prepare()
            with emulator.tracker() as tracker:
                controller = ReferenceTracker(robot, refs, mode=mode)
                poses = TrackerPoses(tracker, count)
                stages = Stages()
                stages.wrap(controller, poses, fleet)
                loop = ControlLoop(
                    controller,
                    robot,
                    poses,
                    fleet,
                    LoopSettings(time_scale=1.0, duration=duration),
                    folder,
                    warn=lambda text: None,
                )
                result = loop.run()
        finally:
            fleet.close()
    summary = result.summary
    log = read_log(folder)
    links = [state for state in log.link if state not in ("ok",)]
    summary["link_not_ok"] = len(links)
    summary["pose_age_ms"] = describe(log.columns["pose_age"], 1e3)
    summary["stages_ms"] = stages.describe()
    return summary


def main() -> None:
    """Run every fleet size and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=60.0, help="seconds per fleet size")
    parser.add_argument(
        "--robots", type=lambda s: [int(n) for n in s.split(",")], default=[1, 5, 20]
    )
    parser.add_argument(
        "--controller", choices=("pmpc_paper", "pmpc_converged", "static"), default="pmpc_paper"
    )
    args = parser.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as scratch:
        for count in args.robots:
            summary = run_fleet(count, args.duration, args.controller, Path(scratch) / str(count))
            rows.append((count, summary))
            print(f"done: {count} robots, {summary['ticks']} ticks", flush=True)

    def triple(stats: dict[str, float]) -> str:
        return f"{stats['p50']:.3f} / {stats['p99']:.3f} / {stats['max']:.3f}"

    print()
    print(
        f"control loop, real time (0.033 s period), {args.controller}, "
        f"{args.duration:g} s per fleet; times in ms, p50 / p99 / max"
    )
    print()
    print(
        "| robots | ticks | jitter (wake-up late) | pose-to-command latency | solve | "
        "pose age at tick | overruns | missed | link not ok |"
    )
    print("| ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
    for count, s in rows:
        print(
            f"| {count} | {s['ticks']} | {triple(s['jitter_ms'])} | {triple(s['latency_ms'])} | "
            f"{triple(s['solve_ms'])} | {triple(s['pose_age_ms'])} | {s['overruns']} | "
            f"{s['missed']} | {s['link_not_ok']} |"
        )
    print()
    print("the latency by stage, per tick (ms, p50 / p99 / max):")
    print()
    names = list(rows[0][1]["stages_ms"])
    print("| robots | " + " | ".join(names) + " |")
    print("| ---: |" + " ---: |" * len(names))
    for count, s in rows:
        print(f"| {count} | " + " | ".join(triple(s["stages_ms"][n]) for n in names) + " |")


if __name__ == "__main__":
    main()
