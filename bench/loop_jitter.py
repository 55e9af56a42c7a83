"""Benchmark of the control loop in real time on the emulator (not a test).

For 1, 5 and 20 emulated GRITSbots (``--robots`` to change), runs the paper's PMPC tracker on
ellipses spread over phases at the real 0.033 s period (time scale 1) for ``--duration`` seconds
each (default 60) and prints, per fleet size: the period jitter (how late each tick woke after its
absolute deadline) p50/p99/max, the latency from a pose's arrival to every board's
acknowledgement of the command computed from it p50/p99/max, the controller's solve time, the
tick's whole work, and the overruns and missed deadlines; then the same latency split into its
stages, tick by tick, from the loop's own log (its stage columns): the pose's age when the
controller starts (pose read), the controller (control), from its end to the first board write
(wheel map, saturation), from there to the last board's write (send), from the last write to the
last acknowledgement (acknowledgement), the sum of the first four (pose to the last write), and
that sum without the pose read (the tick's own part: controller start to the last write).
Run::

    PYTHONPATH=python NIDMPC_GRITSBOT_SIM=build/loop/firmware_sim/gritsbot-sim \\
        .venv/bin/python bench/loop_jitter.py --duration 60
"""

from __future__ import annotations

import argparse
import collections
import contextlib
import itertools
import math
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

import nidmpc
from nidmpc.control import ReferenceTracker
from nidmpc.driver import GRITSBOT, Emulator
from nidmpc.loop import ControlLoop, LoopSettings, describe, read_log
from nidmpc.plant.base import PoseSample
from nidmpc.plant.boards import BoardFleet, TrackerPoses

#: Robots per emulator process (its limit); a larger fleet runs on several.
PER_EMULATOR = 64


class JoinedPoses:
    """The poses of several tracker feeds, robot after robot: the newest sample of each, dated
    by the oldest of them (so a pose's age is never understated)."""

    def __init__(self, sources: list[TrackerPoses]) -> None:
        self.sources = sources

    def newest(self) -> PoseSample | None:
        samples = [source.newest() for source in self.sources]
        if any(sample is None for sample in samples):
            return None
        got = [sample for sample in samples if sample is not None]
        if len(got) == 1:
            return got[0]
        wheels = [sample.wheels for sample in got if sample.wheels is not None]
        return PoseSample(
            np.concatenate([sample.poses for sample in got]),
            min(sample.received for sample in got),
            max(sample.age_offset for sample in got),
            np.concatenate(wheels) if len(wheels) == len(got) else None,
            got[0].seq,
        )


def run_fleet(count: int, duration: float, mode: str, folder: Path) -> dict[str, Any]:
    """One real-time run of ``count`` robots (on as many emulators as it takes); returns the
    loop summary plus work statistics."""
    robot = nidmpc.RobotProfile.gritsbot()
    refs = [nidmpc.EllipseReference(phase=2 * math.pi * i / count) for i in range(count)]
    flags = []
    for ref in refs:
        r, rdot = ref(0.0)
        heading = math.atan2(float(rdot[1]), float(rdot[0]))
        flags.append(["--pose", f"{float(r[0])!r},{float(r[1])!r},{heading!r}"])
    with contextlib.ExitStack() as stack:
        emulators = []
        for first in range(0, count, PER_EMULATOR):
            part = flags[first : first + PER_EMULATOR]
            args = ["--profile", "gritsbot", *itertools.chain.from_iterable(part)]
            emulators.append(stack.enter_context(Emulator(len(part), 1.0, args)))
        fleet = BoardFleet.open(
            [device for e in emulators for device in e.devices],
            profile=GRITSBOT,
            providers=[e.device_provider(i) for e in emulators for i in range(e.robots)],
        )
        try:
            fleet.prepare()
            trackers = [stack.enter_context(e.tracker()) for e in emulators]
            poses = JoinedPoses([TrackerPoses(t, e.robots) for t, e in zip(trackers, emulators)])
            controller = ReferenceTracker(robot, refs, mode=mode)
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
    summary["link_states"] = dict(collections.Counter(links))
    summary["pose_age_ms"] = describe(log.columns["pose_age"], 1e3)
    stages = summary["stages_ms"]
    summary["stages_ms"] = {
        "pose read": stages["pose_read"],
        "control": summary["solve_ms"],
        "wheel map": stages["wheel_map"],
        "send": stages["send"],
        "acknowledgement": stages["ack"],
        "pose to last write": stages["pose_to_last_write"],
    }
    start_to_write = log.per_tick("solve_time") + log.per_tick("wheel_map") + log.per_tick("send")
    summary["stages_ms"]["controller start to last write"] = describe(start_to_write, 1e3)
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
    for count, s in rows:
        if s["link_states"]:
            print(f"{count} robots, link states not ok: {s['link_states']}")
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
