"""rps's forward-Euler plant (nidmpc.plant.euler): the step written out, both roundings, through
the loop's Stepper."""

from __future__ import annotations

import math

import numpy as np
import pytest

import nidmpc
from nidmpc.loop import LoopSettings, Stepper
from nidmpc.loop.settings import Saturation
from nidmpc.plant.euler import EulerPlant
from nidmpc.plant.sim import PlantProfile

PROFILE = PlantProfile(0.016, 0.11, 0.2, 12.5, 0.033)


def written_out(poses: np.ndarray, wheels: np.ndarray, heading_first: bool) -> np.ndarray:
    """One step of every robot (N, 3) as rps writes it (NumPy over the robots, as rps)."""
    x, y, theta = poses.T.copy()
    left, right = wheels.T
    v = 0.016 / 2 * (left + right)
    w = 0.016 / 0.11 * (right - left)
    if heading_first:  # classic rps: x + T cos(theta) v
        x, y = x + 0.033 * np.cos(theta) * v, y + 0.033 * np.sin(theta) * v
    else:  # rps 2.1: d = T v; x += d cos(theta)
        d = 0.033 * v
        x += d * np.cos(theta)
        y += d * np.sin(theta)
    theta += 0.033 * w
    return np.column_stack((x, y, np.arctan2(np.sin(theta), np.cos(theta))))


@pytest.mark.parametrize("heading_first", [False, True])
def test_each_step_is_rps_forward_euler_to_the_last_bit(heading_first: bool) -> None:
    rng = np.random.default_rng(7)
    starts = np.column_stack((rng.uniform(-1, 1, 4), rng.uniform(-1, 1, 4), rng.uniform(-3, 3, 4)))
    plant = EulerPlant(PROFILE, starts, heading_first=heading_first)
    expected = starts.copy()
    for _ in range(300):
        wheels = rng.uniform(-12.5, 12.5, (4, 2))
        applied = plant.step(wheels)
        np.testing.assert_array_equal(applied, wheels)
        expected = written_out(expected, wheels, heading_first)
        np.testing.assert_array_equal(plant.true_poses(), expected)
    assert np.all(np.abs(plant.true_poses()[:, 2]) <= math.pi)
    np.testing.assert_array_equal(plant.measure(), plant.true_poses())


def test_the_two_roundings_differ_only_in_the_last_bits() -> None:
    starts = np.array([[0.1, -0.2, 0.7]])
    a, b = EulerPlant(PROFILE, starts), EulerPlant(PROFILE, starts, heading_first=True)
    for _ in range(500):
        a.step(np.array([[7.3, 9.1]]))
        b.step(np.array([[7.3, 9.1]]))
    np.testing.assert_allclose(a.true_poses(), b.true_poses(), rtol=0, atol=1e-13)
    assert not np.array_equal(a.true_poses(), b.true_poses())


def test_start_poses_are_kept_as_given_and_copied() -> None:
    starts = np.array([[0.0, 0.0, 4.0]])  # not wrapped until the first step
    plant = EulerPlant(PROFILE, starts)
    starts[0, 0] = 9.0
    np.testing.assert_array_equal(plant.true_poses(), [[0.0, 0.0, 4.0]])
    plant.true_poses()[0, 0] = 5.0
    assert plant.true_poses()[0, 0] == 0.0
    plant.step(np.zeros((1, 2)))
    assert plant.true_poses()[0, 2] == pytest.approx(4.0 - 2 * math.pi)


def test_bad_poses_and_wheels_are_refused() -> None:
    with pytest.raises(ValueError, match=r"expected \(N, 3\)"):
        EulerPlant(PROFILE, np.zeros((3, 2)))
    with pytest.raises(ValueError, match="NaN or inf"):
        EulerPlant(PROFILE, np.array([[0.0, math.nan, 0.0]]))
    plant = EulerPlant(PROFILE, np.zeros((2, 3)))
    with pytest.raises(ValueError, match=r"expected finite \(N, 2\).*N = 2"):
        plant.step(np.zeros((1, 2)))
    with pytest.raises(ValueError, match="finite"):
        plant.step(np.array([[0.0, math.inf], [0.0, 0.0]]))
    np.testing.assert_array_equal(plant.true_poses(), np.zeros((2, 3)))


def test_the_stepper_drives_it_with_the_tick_clipping_each_wheel() -> None:
    robot = nidmpc.RobotProfile(
        wheel_radius=0.016, base_length=0.11, max_speed=0.2, wheel_speed_limit=12.5, period=0.033
    )
    plant = EulerPlant(robot, np.zeros((2, 3)))
    with Stepper(robot, plant, 2, LoopSettings(saturation=Saturation.CLIPPED)) as stepper:
        record = stepper.step([0.3, 0.1], [0.0, 1.0])
    # 0.3 m/s asks 18.75 rad/s of both wheels: clipped to 12.5, so 0.2 m/s.
    np.testing.assert_array_equal(record.values["saturated"], [1.0, 0.0])
    np.testing.assert_allclose(plant.true_poses()[0], [0.2 * 0.033, 0.0, 0.0], atol=1e-15)
    np.testing.assert_array_equal(record.values["x_true"], [0.0, 0.0])  # the pose it acted on
