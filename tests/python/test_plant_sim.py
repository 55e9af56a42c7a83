"""The in-process plant against closed-form motion, saturation, delay and noise."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from nidmpc.plant.sim import (
    DifferentialDriveSim,
    PlantProfile,
    Saturation,
    SimSettings,
    arc_step,
    clip_wheels,
    rk4_step,
    scale_wheels,
    unicycle_from_wheel_rows,
    unicycle_from_wheels,
    wheels_from_unicycle,
)

GRITSBOT = PlantProfile.gritsbot()


def circle_pose(pose0: np.ndarray, v: float, w: float, t: float) -> np.ndarray:
    """Closed form of a constant-(v, w) unicycle: a circle of radius v/w about a fixed centre."""
    x0, y0, th0 = pose0
    radius = v / w
    cx, cy = x0 - radius * math.sin(th0), y0 + radius * math.cos(th0)
    th = th0 + w * t
    return np.array([cx + radius * math.sin(th), cy - radius * math.cos(th), th])


@pytest.mark.parametrize("integrator", ["arc", "rk4"])
def test_constant_wheels_follow_the_closed_form_circle(integrator: str) -> None:
    pose0 = np.array([0.1, -0.2, 0.3])
    wheels = np.array([8.0, 14.0])  # left, right (rad/s)
    sim = DifferentialDriveSim(GRITSBOT, pose0, SimSettings(integrator=integrator))
    v, w = 0.005 / 2 * (14.0 + 8.0), 0.005 / 0.03 * (14.0 - 8.0)
    for k in range(1, 200):
        sim.step(wheels)
        expected = circle_pose(pose0, v, w, k * GRITSBOT.period)
        np.testing.assert_allclose(sim.pose, expected, atol=1e-10 if integrator == "arc" else 1e-9)


def test_full_turn_returns_to_start() -> None:
    pose0 = np.array([0.4, 0.0, math.pi / 2])
    v, w = 0.05, 0.5
    end = arc_step(pose0, v, w, 2 * math.pi / w)
    np.testing.assert_allclose(end[:2], pose0[:2], atol=1e-12)
    assert end[2] == pytest.approx(pose0[2] + 2 * math.pi)


def test_straight_line_and_turn_in_place() -> None:
    np.testing.assert_allclose(
        arc_step([1.0, 2.0, math.pi / 4], 0.1, 0.0, 2.0),
        [1.0 + 0.2 / math.sqrt(2), 2.0 + 0.2 / math.sqrt(2), math.pi / 4],
    )
    np.testing.assert_allclose(arc_step([1.0, 2.0, 0.5], 0.0, 3.0, 0.1), [1.0, 2.0, 0.8])
    # Near-zero turn rate must agree with the straight line to rounding, not blow up.
    np.testing.assert_allclose(arc_step([0, 0, 0], 0.1, 1e-9, 1.0), [0.1, 5e-11, 1e-9], atol=1e-15)


def test_rk4_matches_arc_on_a_long_arc() -> None:
    pose0 = np.array([0.0, 0.0, -1.0])
    np.testing.assert_allclose(
        rk4_step(pose0, 0.1, 2.0, 1.5, 50), arc_step(pose0, 0.1, 2.0, 1.5), atol=1e-9
    )


def test_wheel_kinematics_round_trip_and_paper_formula() -> None:
    v, w = unicycle_from_wheels([10.0, 10.0], GRITSBOT)
    assert (v, w) == pytest.approx((0.05, 0.0))
    v, w = unicycle_from_wheels([-6.0, 6.0], GRITSBOT)
    assert (v, w) == pytest.approx((0.0, 0.005 / 0.03 * 12.0))
    wheels = wheels_from_unicycle(0.07, -1.3, GRITSBOT)
    assert unicycle_from_wheels(wheels, GRITSBOT) == pytest.approx((0.07, -1.3))


def test_the_wheel_map_of_many_rows_is_the_one_robot_map_row_by_row() -> None:
    table = np.random.default_rng(2).uniform(-20.0, 20.0, (50, 2))
    rows = unicycle_from_wheel_rows(table, GRITSBOT)
    assert rows.shape == (2, 50)
    each = np.array([unicycle_from_wheels(wheels, GRITSBOT) for wheels in table]).T
    np.testing.assert_array_equal(rows, each)
    assert unicycle_from_wheel_rows(np.zeros((0, 2)), GRITSBOT).shape == (2, 0)
    with pytest.raises(ValueError, match=r"expected \(N, 2\)"):
        unicycle_from_wheel_rows(np.zeros(2), GRITSBOT)


def test_scaled_saturation_keeps_direction_and_clipped_clips_each_wheel() -> None:
    wheels = np.array([30.0, -10.0])
    scaled = scale_wheels(wheels, 20.0)
    np.testing.assert_allclose(scaled, [20.0, -20.0 / 3.0])
    assert scaled[1] / scaled[0] == pytest.approx(wheels[1] / wheels[0])
    np.testing.assert_allclose(clip_wheels(wheels, 20.0), [20.0, -10.0])
    np.testing.assert_array_equal(scale_wheels([5.0, -3.0], 20.0), [5.0, -3.0])


@pytest.mark.parametrize("mode", [Saturation.SCALED, Saturation.CLIPPED])
def test_saturated_plant_never_exceeds_the_limit(mode: Saturation) -> None:
    sim = DifferentialDriveSim(GRITSBOT, [0, 0, 0], SimSettings(saturation=mode))
    sample = sim.step([50.0, 35.0])
    assert sample.saturated
    assert np.max(np.abs(sample.applied)) == pytest.approx(GRITSBOT.wheel_speed_limit)
    # The motion is that of the saturated wheels, not of the command.
    expected = DifferentialDriveSim(GRITSBOT, [0, 0, 0])
    expected.step(sample.applied)
    np.testing.assert_allclose(sim.pose, expected.pose)
    free = DifferentialDriveSim(GRITSBOT, [0, 0, 0])
    assert not free.step([50.0, 35.0]).saturated


def test_actuation_delay_holds_the_previous_command() -> None:
    delay = 0.05  # one and a half ticks
    sim = DifferentialDriveSim(GRITSBOT, [0, 0, 0], SimSettings(delay=delay))
    sim.step([10.0, 10.0])
    np.testing.assert_array_equal(sim.pose, [0, 0, 0])
    sim.step([20.0, 20.0])
    # 0.016 s of the first command (0.05 m/s) has acted by the end of the second tick.
    assert sim.pose[0] == pytest.approx(0.05 * (2 * 0.033 - delay))
    sample = sim.step([20.0, 20.0])
    # Third tick: 0.017 s more of the first command, then 0.016 s of the second (0.1 m/s).
    assert sim.pose[0] == pytest.approx(0.05 * 0.033 + 0.1 * (3 * 0.033 - 2 * 0.033 - 0.017))
    np.testing.assert_array_equal(sample.applied, [20.0, 20.0])


def test_pose_noise_is_seeded_and_leaves_the_true_pose_alone() -> None:
    settings = SimSettings(pose_noise_std=(0.01, 0.02, 0.05), seed=3)
    sim = DifferentialDriveSim(GRITSBOT, [0.1, 0.2, 0.3], settings)
    samples = np.array([sim.measure() for _ in range(4000)])
    np.testing.assert_array_equal(sim.pose, [0.1, 0.2, 0.3])
    np.testing.assert_allclose(samples.std(axis=0), [0.01, 0.02, 0.05], rtol=0.05)
    np.testing.assert_allclose(samples.mean(axis=0), [0.1, 0.2, 0.3], atol=0.004)
    again = DifferentialDriveSim(GRITSBOT, [0.1, 0.2, 0.3], settings)
    np.testing.assert_array_equal(again.measure(), samples[0])


def test_any_profile_like_object_is_accepted() -> None:
    profile = SimpleNamespace(
        wheel_radius=0.016, base_length=0.105, max_speed=0.2, wheel_speed_limit=12.5, period=0.05
    )
    sim = DifferentialDriveSim(profile, [0, 0, 0], SimSettings(saturation=Saturation.CLIPPED))
    sim.step([20.0, 20.0])
    assert sim.time == pytest.approx(0.05)
    assert sim.pose[0] == pytest.approx(0.016 * 12.5 * 0.05)


def test_bad_arguments_raise_value_error() -> None:
    with pytest.raises(ValueError, match="wheel_radius"):
        PlantProfile(0.0, 0.03, 0.1, 20.0)
    with pytest.raises(ValueError, match="delay"):
        SimSettings(delay=-1.0)
    with pytest.raises(ValueError, match="pose"):
        DifferentialDriveSim(GRITSBOT, [0, 0])
    sim = DifferentialDriveSim(GRITSBOT, [0, 0, 0])
    with pytest.raises(ValueError, match="wheels"):
        sim.step([1.0, math.nan])
