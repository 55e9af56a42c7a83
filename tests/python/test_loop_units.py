"""The control loop without the emulator: clock, controllers, saturation, log, stop behaviour."""

from __future__ import annotations

import math
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import nidmpc
from nidmpc.loop import (
    Controller,
    ControllerGroups,
    ControlLoop,
    ControlOutput,
    Deadlines,
    GoToPose,
    LoopSettings,
    PoseSample,
    ReferenceTracker,
    SingleIntegratorController,
    consensus,
    read_log,
    simulate,
    wheel_commands,
)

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


@pytest.mark.timeout(10)
def test_deadlines_are_absolute_and_skip_missed_ticks() -> None:
    now = [100.0]
    clock = Deadlines(0.01, clock=lambda: now[0])
    clock.start()
    assert clock.deadline(5) == pytest.approx(100.05)
    now[0] = 100.0105  # tick 0's work ended just after tick 1's deadline
    assert clock.next_index(0, now[0]) == 2
    now[0] = 100.0001
    assert clock.next_index(0, now[0]) == 1
    stop = threading.Event()
    stop.set()
    waiting = Deadlines(10.0)
    waiting.start()
    began = time.monotonic()
    assert waiting.wait(1, stop) is None  # a set stop ends the wait at once
    assert time.monotonic() - began < 1.0


@pytest.mark.timeout(10)
def test_static_tracker_is_the_paper_law_for_every_robot() -> None:
    refs = [nidmpc.EllipseReference(), nidmpc.EllipseReference(phase=1.0, center_x=0.5)]
    tracker = ReferenceTracker(ROBOT, refs, mode="static")
    poses = np.array([[0.3, 0.1, 0.4], [0.6, -0.2, 2.0]])
    out = tracker.compute(poses, 2.5, np.ones(2, bool))
    l_star = nidmpc.optimal_static_l(0.99, ROBOT)
    for i, ref in enumerate(refs):
        problem = nidmpc.TrackingProblem(ROBOT, reference=ref)
        expected = problem.control(poses[i], l_star, 2.5)
        assert [out.v[i], out.w[i]] == pytest.approx(list(expected), rel=1e-12, abs=1e-12)
    assert np.all(out.l == pytest.approx(l_star))
    assert np.all(np.isnan(out.dt))


@pytest.mark.timeout(20)
def test_pmpc_tracker_steps_every_robot_in_one_batch_and_skips_inactive() -> None:
    refs = [nidmpc.EllipseReference(phase=0.3 * i) for i in range(3)]
    tracker = ReferenceTracker(ROBOT, refs, mode="pmpc")
    poses = np.array([[0.4, 0.0, math.pi / 2], [0.35, 0.1, 2.0], [0.3, 0.15, 2.5]])
    tracker.start(poses, 0.0)
    out = tracker.compute(poses, 0.033, np.array([True, False, True]))
    assert np.all((out.l >= 0.01) & (out.l <= 0.5))
    assert np.all((out.dt >= 0.05) & (out.dt <= 5.0))
    assert out.iterations[1] == 0 and out.iterations[0] >= 1
    # The NID map of the chosen l is the paper's law.
    problem = nidmpc.TrackingProblem(ROBOT, reference=refs[2])
    expected = problem.control(poses[2], float(out.l[2]), 0.033)
    assert [out.v[2], out.w[2]] == pytest.approx(list(expected), rel=1e-9, abs=1e-12)


@pytest.mark.timeout(10)
def test_direction_preserving_saturation_keeps_curvature_and_nan_means_stop() -> None:
    out = ControlOutput.blank(3)
    out.v[:] = [0.5, 0.01, np.nan]
    out.w[:] = [2.0, 0.1, 1.0]
    commanded, sent, saturated, finite = wheel_commands(out, ROBOT, "scaled")
    assert saturated.tolist() == [True, False, False]
    assert np.max(np.abs(sent[0])) == pytest.approx(ROBOT.wheel_speed_limit)
    assert sent[0, 1] / sent[0, 0] == pytest.approx(commanded[0, 1] / commanded[0, 0])
    assert finite.tolist() == [True, True, False] and sent[2].tolist() == [0.0, 0.0]
    _, clipped, _, _ = wheel_commands(out, ROBOT, "clipped")
    assert clipped[0].tolist() == pytest.approx([ROBOT.wheel_speed_limit] * 2)


@pytest.mark.timeout(30)
def test_go_to_pose_and_single_integrator_controllers_reach_their_targets(tmp_path: Path) -> None:
    goals = np.array([[0.3, 0.2, math.pi / 2], [-0.2, -0.1, 0.0]])
    starts = np.array([[0.0, 0.0, 0.0], [0.1, 0.1, math.pi]])
    goto = GoToPose(ROBOT, goals)
    settings = LoopSettings(duration=40.0)
    result = simulate(goto, ROBOT, starts, settings, tmp_path / "goto")
    log = read_log(tmp_path / "goto")
    for i in range(2):
        final = log.robot(i)
        assert np.hypot(final["x"][-1] - goals[i, 0], final["y"][-1] - goals[i, 1]) < 0.03
    assert result.end == "completed"
    starts = np.array([[0.4 * math.cos(a), 0.4 * math.sin(a), a] for a in (0.0, 2.0, 4.0)])
    si = SingleIntegratorController(ROBOT, 3, consensus)
    simulate(si, ROBOT, starts, LoopSettings(duration=10.0), tmp_path / "si")
    log = read_log(tmp_path / "si")
    points = np.array([[log.robot(i)["xsi_x"][-1], log.robot(i)["xsi_y"][-1]] for i in range(3)])
    assert np.max(np.ptp(points, axis=0)) < 0.02  # the NID points met


@pytest.mark.timeout(10)
def test_controller_groups_cover_every_robot_once() -> None:
    static = ReferenceTracker(ROBOT, [nidmpc.EllipseReference()], mode="static")
    goto = GoToPose(ROBOT, [[0.0, 0.0, 0.0]])
    group = ControllerGroups([(goto, [1]), (static, [0])])
    assert group.robot_names() == ["static", "goto"]
    out = group.compute(np.array([[0.4, 0.0, 1.5], [0.5, 0.5, 0.0]]), 0.0, np.ones(2, bool))
    assert np.isfinite(out.l[0]) and np.isnan(out.l[1])
    with pytest.raises(ValueError, match=r"each of 0\.\.N-1 once"):
        ControllerGroups([(goto, [1]), (static, [1])])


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


@pytest.mark.timeout(10)
def test_log_reader_drops_a_truncated_line_and_an_incomplete_tick(tmp_path: Path) -> None:
    tracker = ReferenceTracker(ROBOT, [nidmpc.EllipseReference()] * 2, mode="static")
    simulate(tracker, ROBOT, [[0.4, 0.0, 1.5]] * 2, LoopSettings(duration=0.33), tmp_path)
    path = tmp_path / "ticks.csv"
    text = path.read_text()
    lines = text.splitlines(keepends=True)
    assert len(lines) == 1 + 2 * 10
    path.write_text("".join(lines[:-1]) + lines[-1][:40])  # half of the last tick's last row
    log = read_log(tmp_path)
    assert log.ticks == 9 and log.dropped == 2
    assert log.per_tick("tick").tolist() == list(range(9))
