"""The real-time loop (nidmpc.loop.runner.ControlLoop) against in-process pose sources and sinks."""

from __future__ import annotations

import gc
import time
import weakref
from pathlib import Path

import numpy as np
import pytest

import nidmpc
from nidmpc.control import (
    Controller,
    ControlOutput,
    ReferenceTracker,
)
from nidmpc.loop import (
    ControlLoop,
    LoopSettings,
    read_log,
)
from nidmpc.plant.base import PoseSample

ROBOT = nidmpc.RobotProfile.gritsbot()


class FakePoses:
    """Poses that are always fresh unless ``age`` (real s) says otherwise."""

    def __init__(self, poses: np.ndarray, age: float = 0.0) -> None:
        self.poses = poses
        self.age = age

    def newest(self) -> PoseSample:
        return PoseSample(self.poses.copy(), time.monotonic() - self.age)


class FakeSink:
    """Records every send and stop."""

    def __init__(self, count: int) -> None:
        self.count = count
        self.sent: list[tuple[np.ndarray, np.ndarray]] = []
        self.stops = 0

    def send(self, wheels: np.ndarray, mask: np.ndarray, deadline: float) -> list[str]:
        self.sent.append((wheels.copy(), mask.copy()))
        return ["ok" if m else "stale" for m in mask]

    def stop_all(self, timeout: float) -> list[str]:
        self.stops += 1
        return [""] * self.count

    def last_error(self, index: int) -> str:
        return ""


class Exploding(Controller):
    """Fails at tick ``at``."""

    def __init__(self, at: int) -> None:
        super().__init__("exploding", 1)
        self.at = at
        self.calls = 0

    def compute(self, poses: np.ndarray, t: float, active: np.ndarray) -> ControlOutput:
        self.calls += 1
        if self.calls > self.at:
            raise RuntimeError("controller failed")
        return ControlOutput.blank(1)


class Slow(Controller):
    """Sleeps ``delay`` real seconds at tick ``at``."""

    def __init__(self, at: int, delay: float) -> None:
        super().__init__("slow", 1)
        self.at, self.delay, self.calls = at, delay, 0

    def compute(self, poses: np.ndarray, t: float, active: np.ndarray) -> ControlOutput:
        self.calls += 1
        if self.calls == self.at:
            time.sleep(self.delay)
        return ControlOutput.blank(1)


@pytest.mark.timeout(20)
def test_stale_pose_is_skipped_and_reported(tmp_path: Path) -> None:
    tracker = ReferenceTracker(ROBOT, [nidmpc.EllipseReference()] * 2, mode="static")
    poses = FakePoses(np.array([[0.4, 0.0, 1.5], [0.4, 0.0, 1.5]]), age=1.0)
    sink = FakeSink(2)
    warnings: list[str] = []
    loop = ControlLoop(
        tracker,
        ROBOT,
        poses,
        sink,
        LoopSettings(time_scale=10.0, duration=0.33, first_pose_timeout=0.2),
        tmp_path,
        warn=warnings.append,
    )
    result = loop.run()
    assert all(not mask.any() for _, mask in sink.sent)  # nothing acted on a stale pose
    log = read_log(tmp_path)
    assert np.all(log.columns["stale"] == 1) and np.all(log.columns["sent"] == 0)
    assert set(log.link) == {"stale"}
    assert any("robot 0: pose stale" in w for w in warnings)
    assert result.summary["per_robot"][1]["stale"] == log.ticks
    assert sink.stops == 1


@pytest.mark.timeout(20)
def test_exception_stops_every_robot_and_keeps_the_log(tmp_path: Path) -> None:
    sink = FakeSink(1)
    loop = ControlLoop(
        Exploding(at=5),
        ROBOT,
        FakePoses(np.array([[0.0, 0.0, 0.0]])),
        sink,
        LoopSettings(time_scale=10.0, duration=1.0),
        tmp_path,
    )
    with pytest.raises(RuntimeError, match="controller failed"):
        loop.run()
    assert sink.stops == 1
    assert read_log(tmp_path).ticks == 5
    summary = (tmp_path / "summary.json").read_text()
    assert "error: RuntimeError" in summary


@pytest.mark.timeout(20)
def test_overrun_is_counted_and_deadlines_do_not_drift(tmp_path: Path) -> None:
    settings = LoopSettings(period=0.02, duration=0.6)
    loop = ControlLoop(
        Slow(at=5, delay=0.065),
        ROBOT,
        FakePoses(np.array([[0.0, 0.0, 0.0]])),
        FakeSink(1),
        settings,
        tmp_path,
    )
    result = loop.run()
    ticks = read_log(tmp_path).per_tick("tick")
    assert result.summary["overruns"] >= 1
    assert result.summary["missed"] >= 2  # the slow tick covered three deadlines
    assert ticks[-1] == settings.ticks - 1  # the schedule kept its end, no drift
    wall = read_log(tmp_path).per_tick("wall")
    assert wall[-1] == pytest.approx(ticks[-1] * 0.02, abs=0.015)


class Teleported(FakePoses):
    """Fresh poses; from call ``at`` on robot 1's x is ``x`` (a forged or corrupted frame)."""

    def __init__(self, poses: np.ndarray, at: int, x: float) -> None:
        super().__init__(poses)
        self.at, self.x, self.calls = at, x, 0

    def newest(self) -> PoseSample:
        self.calls += 1
        poses = self.poses.copy()
        if self.calls > self.at:
            poses[1, 0] = self.x
        return PoseSample(poses, time.monotonic())


@pytest.mark.timeout(30)
def test_an_absurd_finite_pose_makes_that_robot_stale_not_the_run_fail(tmp_path: Path) -> None:
    tracker = ReferenceTracker(ROBOT, [nidmpc.EllipseReference()] * 2, mode="pmpc_paper")
    start = np.array([[0.4, 0.0, 1.5707963267948966]] * 2)
    poses = Teleported(start, at=5, x=1e300)
    sink = FakeSink(2)
    warnings: list[str] = []
    loop = ControlLoop(
        tracker,
        ROBOT,
        poses,
        sink,
        LoopSettings(time_scale=4.0, duration=0.66, first_pose_timeout=0.5),
        tmp_path,
        warn=warnings.append,
    )
    result = loop.run()  # the PMPC solve on x = 1e300 used to raise IntegrationError here
    assert result.end == "completed"
    log = read_log(tmp_path)
    stale = [log.robot(i)["stale"] for i in range(2)]
    assert not stale[0].any()  # robot 0 runs on
    assert stale[1][-1] == 1 and stale[1].sum() >= 1  # robot 1 stale once its pose is absurd
    assert sink.sent[-1][1].tolist() == [True, False]  # nothing acts on it
    assert any("robot 1: pose missing or implausible" in w for w in warnings)


class SlowStream:
    """A progress stream (a slow terminal or pipe) whose ``at``-th write takes ``delay`` s."""

    def __init__(self, at: int, delay: float) -> None:
        self.at, self.delay, self.writes = at, delay, 0

    def write(self, text: str) -> int:
        self.writes += 1
        if self.writes == self.at:
            time.sleep(self.delay)
        return len(text)

    def flush(self) -> None:
        pass


@pytest.mark.timeout(20)
def test_a_tick_made_late_by_its_bookkeeping_is_an_overrun(tmp_path: Path) -> None:
    # The progress line runs after the commands: a tick whose progress write takes 2.5 periods
    # skips deadlines, so its row must say overrun and the summary must count it.
    settings = LoopSettings(
        period=0.02, duration=0.6, progress=SlowStream(3, 0.05), progress_interval=0.001
    )
    loop = ControlLoop(
        ReferenceTracker(ROBOT, [nidmpc.EllipseReference()], mode="static"),
        ROBOT,
        FakePoses(np.array([[0.4, 0.0, 1.5]])),
        FakeSink(1),
        settings,
        tmp_path,
    )
    result = loop.run()
    log = read_log(tmp_path)
    ticks = log.per_tick("tick")
    overrun = log.per_tick("overrun") > 0
    gaps = np.diff(ticks) - 1
    assert result.summary["missed"] == int(np.sum(gaps)) >= 2
    # every skipped deadline follows a row flagged overrun, every overrun row is followed by a gap
    assert np.array_equal(gaps > 0, overrun[:-1])
    assert result.summary["overruns"] == int(np.count_nonzero(overrun)) >= 1


class Littering(Controller):
    """Leaves reference cycles behind on every tick and notes whether Python's garbage collector
    ran while it computed (``inside``)."""

    def __init__(self) -> None:
        super().__init__("littering", 1)
        self.computing = False
        self.inside = 0
        self.alive: weakref.WeakSet[Littering.Node] = weakref.WeakSet()

    class Node:
        def __init__(self) -> None:
            self.other: object = None

    def on_gc(self, phase: str, info: dict[str, int]) -> None:
        if phase == "start" and self.computing:
            self.inside += 1

    def compute(self, poses: np.ndarray, t: float, active: np.ndarray) -> ControlOutput:
        self.computing = True
        try:
            for _ in range(2000):  # enough to cross the young generation's threshold (700)
                a, b = Littering.Node(), Littering.Node()
                a.other, b.other = b, a
                self.alive.add(a)
            return ControlOutput.blank(1)
        finally:
            self.computing = False


@pytest.mark.timeout(20)
def test_garbage_is_collected_between_ticks_not_inside_them(tmp_path: Path) -> None:
    controller = Littering()
    gc.callbacks.append(controller.on_gc)
    try:
        result = ControlLoop(
            controller,
            ROBOT,
            FakePoses(np.array([[0.0, 0.0, 0.0]])),
            FakeSink(1),
            LoopSettings(time_scale=2.0, duration=2.0),
            tmp_path,
        ).run()
    finally:
        gc.callbacks.remove(controller.on_gc)
    assert gc.isenabled()  # restored when the run ends
    assert controller.inside == 0
    collections = result.summary["gc_collections"]
    # Freed in the slack after each tick or, without slack, at least every 30 ticks.
    assert sum(collections) >= result.summary["ticks"] // 30 and collections[1] > 0
    assert len(controller.alive) <= 30 * 2000
