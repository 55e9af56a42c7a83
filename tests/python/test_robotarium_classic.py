"""nidmpc.robotarium.Robotarium: rps's step semantics, counters, errors and the end summary."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

import nidmpc
from nidmpc.control.base import ControlOutput
from nidmpc.loop.tick import Observation, Sent, tick
from nidmpc.plant.base import SteppedPlant
from nidmpc.plant.euler import EulerPlant
from nidmpc.plant.sim import PlantProfile, SimPlant, SimSettings, arc_step
from nidmpc.robotarium import ClassicRobotarium as Robotarium

R_W, L_W, WHEEL_LIMIT, T = 0.016, 0.105, 12.5, 0.033


def expected_step(poses: np.ndarray, dxu: np.ndarray) -> np.ndarray:
    """rps's step written out: per-wheel clip at 12.5 rad/s, forward Euler, atan2 wrap."""
    out = poses.copy()
    for i in range(poses.shape[1]):
        v, w = dxu[:, i]
        left = (v - 0.5 * L_W * w) / R_W
        right = (v + 0.5 * L_W * w) / R_W
        left = min(max(left, -WHEEL_LIMIT), WHEEL_LIMIT)
        right = min(max(right, -WHEEL_LIMIT), WHEEL_LIMIT)
        v = 0.5 * R_W * (left + right)
        w = R_W / L_W * (right - left)
        x, y, theta = poses[:, i]
        theta_next = theta + T * w
        out[:, i] = (
            x + T * math.cos(theta) * v,
            y + T * math.sin(theta) * v,
            math.atan2(math.sin(theta_next), math.cos(theta_next)),
        )
    return out


def test_constants_are_the_gritsbot_x_of_classic_rps() -> None:
    r = Robotarium(number_of_robots=1, show_figure=False)
    assert r.time_step == 0.033
    assert (r.wheel_radius, r.base_length, r.robot_diameter) == (0.016, 0.105, 0.11)
    assert r.max_linear_velocity == 0.2
    assert r.max_wheel_velocity == pytest.approx(12.5)
    assert r.max_angular_velocity == pytest.approx(0.4 / 0.11)
    assert r.boundaries == [-1.6, -1.0, 3.2, 2.0]
    assert (r.collision_diameter, r.collision_offset) == (0.135, 0.025)
    assert Robotarium.BOUNDARIES == (-1.6, 1.6, -1.0, 1.0)
    # The loop's tick uses the same numbers.
    tick_robot = (r.robot.wheel_radius, r.robot.base_length, r.robot.wheel_speed_limit)
    assert tick_robot == (r.wheel_radius, r.base_length, r.max_wheel_velocity)
    assert (r.robot.max_speed, r.robot.period) == (r.max_linear_velocity, r.time_step)


def test_scripted_run_matches_euler_with_per_wheel_clipping_step_by_step() -> None:
    start = np.array([[-0.5, 0.0, 0.6], [0.2, -0.4, 0.3], [0.0, 2.0, -3.0]])
    r = Robotarium(number_of_robots=3, show_figure=False, initial_conditions=start)
    rng = np.random.default_rng(1)
    expected = start.copy()
    clipped_steps = 0
    for k in range(200):
        poses = r.get_poses()
        np.testing.assert_allclose(poses, expected, atol=1e-12, err_msg=f"step {k}")
        # Commands up to 0.3 m/s and 6 rad/s: many exceed the wheel limit and get clipped.
        dxu = np.vstack((rng.uniform(-0.3, 0.3, 3), rng.uniform(-6.0, 6.0, 3)))
        r.set_velocities(np.arange(3), dxu)
        r.step()
        wheels = np.vstack(
            ((dxu[0] - 0.5 * L_W * dxu[1]) / R_W, (dxu[0] + 0.5 * L_W * dxu[1]) / R_W)
        )
        clipped_steps += bool(np.any(np.abs(wheels) > WHEEL_LIMIT))
        expected = expected_step(expected, dxu)
    assert clipped_steps > 50
    assert r.actuator_limit_iterations == clipped_steps
    assert np.all(np.abs(r.get_poses()[2]) <= math.pi)


@pytest.mark.parametrize("plant", ["euler", "sim"])
def test_step_is_one_tick_of_the_loop_bit_for_bit(plant: str) -> None:
    start = np.array([[-0.5, 0.0, 0.6, 1.0], [0.2, -0.4, 0.3, 0.8], [0.0, 2.0, -3.0, 1.5]])
    settings = SimSettings(delay=0.05) if plant == "sim" else None
    r = Robotarium(
        number_of_robots=4,
        show_figure=False,
        initial_conditions=start,
        plant=plant,
        sim_settings=settings,
    )
    # The same commands through the loop's tick directly, on the same plant.
    robot = nidmpc.RobotProfile(
        wheel_radius=R_W, base_length=L_W, max_speed=0.2, wheel_speed_limit=WHEEL_LIMIT, period=T
    )
    profile = PlantProfile.of(robot)
    direct: SteppedPlant = (
        EulerPlant(profile, start.T, heading_first=True)
        if plant == "euler"
        else SimPlant(profile, start.T, settings)
    )
    rng = np.random.default_rng(4)
    clipped = 0
    for k in range(300):
        truth = direct.true_poses()
        if plant == "sim":  # the sim's theta is continuous, the Robotarium's wrapped
            truth[:, 2] = np.arctan2(np.sin(truth[:, 2]), np.cos(truth[:, 2]))
        np.testing.assert_array_equal(r.get_poses(), truth.T, err_msg=f"step {k}")
        dxu = np.vstack((rng.uniform(-0.3, 0.3, 4), rng.uniform(-6.0, 6.0, 4)))
        r.set_velocities(np.arange(4), dxu)
        r.step()
        out = ControlOutput.blank(4)
        out.v, out.w = dxu[0].copy(), dxu[1].copy()
        now = direct.true_poses()
        seen = Observation(now, now, np.zeros(4), np.ones(4, bool), np.full((4, 2), np.nan), now)
        record = tick(
            k * T,
            seen,
            lambda poses, t, active, out=out: out,
            robot,
            "clipped",
            lambda wheels, mask: Sent(["ok"] * 4, direct.step(wheels)),
        )
        clipped += bool(np.any(record.values["saturated"]))
        sent = np.column_stack((record.values["wheel_left"], record.values["wheel_right"]))
        np.testing.assert_array_equal(
            r.applied_velocities, nidmpc.wheels_to_unicycle(sent, robot).T
        )
    assert clipped > 100 and r.actuator_limit_iterations == clipped


def test_sim_plant_follows_exact_arcs() -> None:
    start = np.array([[0.0], [0.0], [0.3]])
    r = Robotarium(number_of_robots=1, show_figure=False, initial_conditions=start, plant="sim")
    expected = start[:, 0].copy()
    for _ in range(50):
        r.get_poses()
        r.set_velocities([0], np.array([[0.1], [1.0]]))
        r.step()
        expected = arc_step(expected, 0.1, 1.0, T)
    pose = r.get_poses()[:, 0]
    np.testing.assert_allclose(pose[:2], expected[:2], atol=1e-12)
    assert pose[2] == pytest.approx(math.atan2(math.sin(expected[2]), math.cos(expected[2])))


def test_sim_plant_reports_noisy_measurements() -> None:
    settings = SimSettings(pose_noise_std=(0.01, 0.01, 0.0), seed=3)
    r = Robotarium(
        number_of_robots=2,
        show_figure=False,
        initial_conditions=np.zeros((3, 2)),
        plant="sim",
        sim_settings=settings,
    )
    r.get_poses()
    r.set_velocities([0, 1], np.zeros((2, 2)))
    r.step()
    measured = r.get_poses()
    np.testing.assert_array_equal(r.poses, np.zeros((3, 2)))
    assert np.max(np.abs(measured[:2])) > 1e-4


def test_boundary_counter_counts_steps_outside_per_robot() -> None:
    start = np.array([[1.55, 0.0], [0.0, 0.0], [0.0, 0.0]])
    r = Robotarium(number_of_robots=2, show_figure=False, initial_conditions=start)
    for _ in range(10):  # 0.1 m/s: x crosses 1.6 after 16 steps of 3.3 mm
        r.get_poses()
        r.set_velocities([0, 1], np.array([[0.1, 0.0], [0.0, 0.0]]))
        r.step()
    for _ in range(10):
        r.get_poses()
        r.step()
    # Validation looks at the pose each step starts from: x > 1.6 from the 17th step on.
    assert list(r.boundary_violations) == [4, 0]
    assert r.errors == {"boundary": 4}


def test_collision_counter_uses_offset_points() -> None:
    # Centres 0.16 m apart, facing each other: offset points 0.16 - 2 * 0.025 = 0.11 < 0.135.
    facing = np.array([[0.0, 0.16, 1.0], [0.0, 0.0, 0.5], [0.0, math.pi, 0.0]])
    r = Robotarium(number_of_robots=3, show_figure=False, initial_conditions=facing)
    for _ in range(3):
        r.get_poses()
        r.step()
    assert list(r.collisions) == [3, 3, 0]
    # Facing away, the offset points are 0.21 m apart: no collision.
    away = np.array([[0.0, 0.16], [0.0, 0.0], [math.pi, 0.0]])
    r = Robotarium(number_of_robots=2, show_figure=False, initial_conditions=away)
    r.get_poses()
    r.step()
    assert list(r.collisions) == [0, 0]


def test_actuator_counter_counts_commands_not_clipped_motion() -> None:
    r = Robotarium(number_of_robots=2, show_figure=False, initial_conditions=np.zeros((3, 2)))
    inside = np.array([[0.1, 0.0], [0.0, 1.0]])
    over = np.array([[0.19, 0.0], [0.5, 0.0]])  # (0.19 + 0.02625) / 0.016 = 13.5 rad/s
    for dxu in (inside, over, over, inside):
        r.get_poses()
        r.set_velocities([0, 1], dxu)
        r.step()
    assert r.actuator_limit_iterations == 2
    assert list(r.actuator_limit_hits) == [2, 0]
    np.testing.assert_allclose(r.applied_velocities[:, 0], inside[:, 0], atol=1e-15)


def test_summary_prints_what_rps_prints(capsys: pytest.CaptureFixture[str]) -> None:
    start = np.array([[1.7, 0.0], [0.0, 0.0], [0.0, 0.0]])
    r = Robotarium(number_of_robots=2, show_figure=False, initial_conditions=start)
    for _ in range(31):
        r.get_poses()
        r.set_velocities([1], np.array([[0.0], [10.0]]))
        r.step()
    summary = r.call_at_scripts_end()
    out = capsys.readouterr().out
    assert "approximately 2 real seconds" in out  # ceil(31 * 0.033) = ceil(1.023)
    assert "Simulation had 31 iteration(s) robots were outside the boundaries." in out
    assert "Simulation had 31 iteration(s) where the actuator limits" in out
    assert "collided" not in out
    assert (summary.boundary, summary.collision, summary.actuator) == (31, 0, 31)
    assert not summary.ok

    clean = Robotarium(number_of_robots=1, show_figure=False, initial_conditions=np.zeros((3, 1)))
    clean.get_poses()
    clean.step()
    assert clean.call_at_scripts_end().ok
    assert "No errors in your simulation!" in capsys.readouterr().out


def test_get_poses_and_step_alternate() -> None:
    r = Robotarium(number_of_robots=1, show_figure=False)
    with pytest.raises(RuntimeError, match="call get_poses before calling step"):
        r.step()
    r.get_poses()
    with pytest.raises(RuntimeError, match="once per call of step"):
        r.get_poses()
    r.step()
    r.get_poses()


def test_get_poses_is_a_copy_and_set_velocities_keeps_the_callers_array() -> None:
    r = Robotarium(number_of_robots=2, show_figure=False, initial_conditions=np.zeros((3, 2)))
    poses = r.get_poses()
    poses[:] = 5.0
    dxu = np.array([[0.5, 0.0], [9.0, 0.0]])
    r.set_velocities(np.arange(2), dxu)
    np.testing.assert_array_equal(dxu, [[0.5, 0.0], [9.0, 0.0]])
    r.step()
    assert np.all(np.abs(r.get_poses()) < 0.1)


def test_set_velocities_honours_ids() -> None:
    r = Robotarium(number_of_robots=3, show_figure=False, initial_conditions=np.zeros((3, 3)))
    r.set_velocities([0, 1, 2], np.array([[0.1, 0.1, 0.1], [0.0, 0.0, 0.0]]))
    r.set_velocities([2], np.array([[0.0], [1.0]]))
    np.testing.assert_array_equal(r.velocities, [[0.1, 0.1, 0.0], [0.0, 0.0, 1.0]])
    with pytest.raises(ValueError, match=r"indices in \[0, 3\)"):
        r.set_velocities([3], np.zeros((2, 1)))
    with pytest.raises(ValueError, match="at most once"):
        r.set_velocities([1, 1], np.zeros((2, 2)))
    with pytest.raises(ValueError, match="one column per id"):
        r.set_velocities([0, 1], np.zeros((2, 3)))
    with pytest.raises(ValueError, match="non-finite"):
        r.set_velocities([0], np.array([[np.nan], [0.0]]))


@pytest.mark.parametrize(
    ("initial", "error", "message"),
    [
        (np.zeros((3, 2), dtype=int), ValueError, r"dtype int64: expected floats .*astype"),
        (np.zeros((2, 2)), ValueError, r"initial_conditions has shape \(2, 2\)"),
        (np.zeros((3, 3)), ValueError, r"has 3 columns: expected \(3, 2\)"),
        (np.full((3, 2), np.nan), ValueError, "non-finite"),
        (np.zeros((2, 3)), ValueError, r"one row per robot .* pass initial_conditions.T"),
    ],
)
def test_bad_initial_conditions_raise(initial: np.ndarray, error: type, message: str) -> None:
    with pytest.raises(error, match=message):
        Robotarium(number_of_robots=2, show_figure=False, initial_conditions=initial)


def test_constructor_checks_its_arguments() -> None:
    with pytest.raises(ValueError, match="0 to 50"):
        Robotarium(show_figure=False)  # rps's default -1
    with pytest.raises(ValueError, match="0 to 50"):
        Robotarium(number_of_robots=51, show_figure=False)
    with pytest.raises(TypeError, match="expected an int"):
        Robotarium(number_of_robots=2.0, show_figure=False)  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="show_figure"):
        Robotarium(number_of_robots=2, show_figure=1)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="plant"):
        Robotarium(number_of_robots=2, show_figure=False, plant="rk45")


def test_random_initial_conditions_are_spaced_inside_the_arena() -> None:
    r = Robotarium(number_of_robots=20, show_figure=False, seed=4)
    poses = r.get_poses()
    assert poses.shape == (3, 20)
    assert np.all(np.abs(poses[0]) <= 1.25) and np.all(np.abs(poses[1]) <= 0.75)
    gaps = np.hypot(*(poses[:2, :, None] - poses[:2, None, :]))
    assert np.min(gaps[~np.eye(20, dtype=bool)]) >= 0.2 - 1e-12
    again = Robotarium(number_of_robots=20, show_figure=False, seed=4).get_poses()
    np.testing.assert_array_equal(poses, again)


def test_headless_has_no_figure_and_is_not_paced() -> None:
    r = Robotarium(number_of_robots=2, show_figure=False, sim_in_real_time=True)
    assert r.figure is None
    start = time.monotonic()
    for _ in range(30):
        r.get_poses()
        r.step()
    assert time.monotonic() - start < 30 * 0.033 / 2


@pytest.mark.timeout(30)
def test_figure_draws_and_paces_in_real_time() -> None:
    matplotlib = pytest.importorskip("matplotlib")
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    r = Robotarium(
        number_of_robots=2,
        show_figure=True,
        sim_in_real_time=True,
        initial_conditions=np.array([[0.0, 0.5], [0.0, 0.0], [0.0, 1.0]]),
    )
    try:
        assert r.figure is not None
        start = time.monotonic()
        for _ in range(6):
            r.get_poses()
            r.set_velocities([0, 1], np.array([[0.1, 0.1], [0.0, 0.0]]))
            r.step()
        assert time.monotonic() - start >= 5 * 0.033
        assert r._chassis[0].xy == pytest.approx((6 * 0.033 * 0.1, 0.0))
    finally:
        plt.close(r.figure)
