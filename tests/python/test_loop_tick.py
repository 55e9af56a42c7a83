"""The one tick (nidmpc.loop.tick): wheel commands, saturation and the link monitor."""

from __future__ import annotations

import numpy as np
import pytest

import nidmpc
from nidmpc.control import (
    ControlOutput,
)
from nidmpc.loop import (
    wheel_commands,
)
from nidmpc.loop.tick import LinkMonitor

ROBOT = nidmpc.RobotProfile.gritsbot()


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


class _Links:
    def last_error(self, index: int) -> str:
        return "LinkTimeout: no reply"


def test_state_changes_are_rate_limited_per_robot() -> None:
    """A link that flips every tick gives one line per interval, saying what it did not show;
    the other robot's first change is still announced at once."""
    lines: list[str] = []
    monitor = LinkMonitor(_Links(), 0.1, lines.append, min_interval=5.0)  # type: ignore[arg-type]
    age = np.zeros(2)
    for k in range(300):  # 10 s at 30 Hz: robot 0 busy every other tick
        states = ["busy" if k % 2 else "ok", "ok" if k < 150 else "LinkTimeout"]
        monitor.report(k / 30, states, age)
    robot0 = [line for line in lines if "robot 0" in line]
    robot1 = [line for line in lines if "robot 1" in line]
    assert 2 <= len(robot0) <= 3  # not 300
    assert "link busy (LinkTimeout: no reply)" in robot0[0]
    assert "more changes in the last 5 s not shown" in robot0[1]
    assert len(robot1) == 1 and robot1[0].startswith("t=5.00 s robot 1: link LinkTimeout")
    assert monitor.link_total == 150 + 150


def test_a_robot_without_controller_input_is_sent_a_stop_and_marked() -> None:
    from nidmpc.loop.tick import NO_INPUT, Observation, Sent, tick

    poses = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    seen = Observation(poses, poses, np.zeros(2), np.ones(2, dtype=bool), np.zeros((2, 2)))
    sent: list[np.ndarray] = []

    def decide(p: np.ndarray, t: float, active: np.ndarray) -> ControlOutput:
        out = ControlOutput.blank(2)
        out.v[:] = [0.05, np.nan]  # robot 1: its solver failed
        return out

    def send(wheels: np.ndarray, mask: np.ndarray) -> Sent:
        sent.append(wheels.copy())
        return Sent(["ok", "ok"])

    record = tick(0.0, seen, decide, ROBOT, "scaled", send)
    assert sent[0][1].tolist() == [0.0, 0.0] and sent[0][0, 0] > 0
    assert record.states == ["ok", NO_INPUT]
    lines: list[str] = []
    monitor = LinkMonitor(_Links(), 0.1, lines.append)  # type: ignore[arg-type]
    monitor.report(0.0, record.states, np.zeros(2))
    assert monitor.no_input == {1: 1} and not monitor.link_errors
    assert lines == [
        "t=0.00 s robot 1: no input from the controller (its solver failed); stopped; "
        "the others keep running"
    ]


def test_the_longest_stretch_without_a_command_is_kept_per_robot() -> None:
    """Stale, then busy (the board still on the previous command): 20 ticks without a command;
    a late acknowledgement (pending) is a command sent."""
    monitor = LinkMonitor(_Links(), 0.1, lambda line: None)  # type: ignore[arg-type]
    for k in range(60):
        first = "stale" if 10 <= k < 25 else "busy" if 25 <= k < 30 or 40 <= k < 44 else "ok"
        monitor.report(k * 0.033, [first, "pending"], np.zeros(2))
    assert monitor.idle_longest[0] == pytest.approx(20 * 0.033)
    assert monitor.idle_longest[1] == 0.0
