"""The loop driven step by step by a script (nidmpc.loop.stepper) on a simulated plant and on
the emulator (real ptys, the real gritsbot-sim process)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import nidmpc
from conftest import EmulatorFactory
from nidmpc.control.base import nid_points, nid_to_unicycle
from nidmpc.driver import GRITSBOT
from nidmpc.loop import LoopSettings, Stepper, read_log
from nidmpc.plant.base import PlantPair
from nidmpc.plant.boards import BoardFleet, TrackerPoses
from nidmpc.plant.sim import PlantProfile, Saturation, SimPlant, SimSettings

ROBOT = nidmpc.RobotProfile.gritsbot()


def _script(stepper: Stepper, steps: int, l: float = 0.05) -> None:
    """A script's loop: read poses, compute the NID law toward the origin, send it."""
    for _ in range(steps):
        poses = stepper.poses()
        u_si = -nid_points(poses, l)
        v, w = nid_to_unicycle(poses, u_si, l)
        stepper.step(v, w, l)


def test_a_script_steps_a_simulated_plant_through_the_one_tick(tmp_path: Path) -> None:
    starts = np.array([[0.3, 0.1, 0.0], [-0.2, 0.3, 2.0]])
    plant = SimPlant(PlantProfile.gritsbot(), starts, SimSettings(saturation=Saturation.CLIPPED))
    with Stepper(ROBOT, plant, 2, LoopSettings(), folder=tmp_path) as stepper:
        _script(stepper, 150)
        assert stepper.t == pytest.approx(150 * 0.033)
    log = read_log(tmp_path)
    assert log.ticks == 150 and log.robots == 2
    final = np.array([[log.robot(i)[c][-1] for c in ("xsi_x", "xsi_y")] for i in range(2)])
    # The NID points converge to the origin by e^-t (slower while the wheels clip): after 4.9 s
    # 2 to 3 % is left.
    assert np.all(np.hypot(*final.T) < 0.05 * np.hypot(*nid_points(starts, 0.05).T))
    np.testing.assert_array_equal(log.robot(0)["x"], log.robot(0)["x_true"])
    for stage in ("pose_read", "wheel_map", "send", "ack"):  # no latency on a simulated plant
        assert np.all(np.isnan(log.per_tick(stage))), stage
    with pytest.raises(RuntimeError, match="closed"):
        stepper.poses()


@pytest.mark.timeout(60)
def test_a_script_drives_the_emulator_and_close_stops_every_robot(
    emulator: EmulatorFactory, tmp_path: Path
) -> None:
    starts = np.array([[0.3, 0.1, 0.0], [-0.2, 0.3, 2.0]])
    flags = ["--profile", "gritsbot"]
    for pose in starts.tolist():
        flags += ["--pose", ",".join(repr(v) for v in pose)]
    emu = emulator(2, 2.0, flags)
    fleet = BoardFleet.from_emulator(emu, profile=GRITSBOT)
    try:
        fleet.prepare()
        with emu.tracker() as tracker:
            plant = PlantPair(TrackerPoses(tracker, 2), fleet)
            settings = LoopSettings(time_scale=emu.time_scale)
            with Stepper(ROBOT, plant, 2, settings, folder=tmp_path) as stepper:
                _script(stepper, 90)
            assert stepper.stops == ["", ""]
            log = read_log(tmp_path)
            assert log.ticks >= 80
            # Most commands were acknowledged (late ones, "pending", on a loaded machine).
            states = [s for i in range(2) for s in log.robot_links(i)]
            assert states.count("ok") + states.count("pending") > 0.5 * len(states)
            # The latency's stages reach the log through the plant pair from the boards.
            send = log.per_tick("send")
            assert np.count_nonzero(np.isfinite(send)) >= 0.9 * log.ticks
            assert np.all(np.isfinite(log.per_tick("pose_read")))
            # The emulator's ground truth: the robots stand still after close.
            frame, _ = tracker.wait_for_frame(1.0)
            assert frame.wheels is not None
            assert np.allclose(np.asarray(frame.wheels, dtype=float), 0.0)
            before = np.hypot(*nid_points(starts, 0.05).T)
            last = np.array([[log.robot(i)[c][-1] for c in ("xsi_x", "xsi_y")] for i in range(2)])
            assert np.all(np.hypot(*last.T) < 0.5 * before)
    finally:
        fleet.close()
    assert math.isfinite(float(log.per_tick("wall")[-1]))
