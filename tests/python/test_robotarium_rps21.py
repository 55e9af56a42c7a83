"""rps 2.1's API on nidmpc: ``nidmpc.robotarium.robotarium`` (``Robotarium``), ``robotarium_abc``
and ``utilities.{transformations,controllers,misc}``.

Names are checked against rps 2.1's source when ``NIDMPC_RPS_PATH`` points at it (read with
``ast``, not imported: the environment may hold classic rps under the same name).
"""

from __future__ import annotations

import ast
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import nidmpc
import nidmpc.robotarium.robotarium as robotarium
from nidmpc.control.base import ControlOutput
from nidmpc.loop.tick import Observation, Sent, tick
from nidmpc.plant.euler import EulerPlant
from nidmpc.robotarium import robotarium_abc
from nidmpc.robotarium.robotarium import ClassicRobotarium, Robotarium
from nidmpc.robotarium.utilities import controllers, misc, transformations

RPS = os.environ.get("NIDMPC_RPS_PATH", "")
MODULES = {
    "robotarium": robotarium,
    "robotarium_abc": robotarium_abc,
    "utilities/transformations": transformations,
    "utilities/controllers": controllers,
    "utilities/misc": misc,
}


def make(n: int, poses: np.ndarray, **kwargs: object) -> Robotarium:
    return Robotarium(
        number_of_robots=n,
        show_figure=False,
        sim_in_real_time=False,
        initial_conditions=poses,
        skip_initialization=True,
        **kwargs,
    )


@pytest.mark.skipif(not (Path(RPS) / "rps" / "robotarium_abc.py").is_file(), reason="no rps 2.1")
def test_every_public_name_of_rps_2_1_exists() -> None:
    for module, ours in MODULES.items():
        tree = ast.parse((Path(RPS) / "rps" / f"{module}.py").read_text())
        names = {
            node.name
            for node in tree.body
            if isinstance(node, (ast.FunctionDef, ast.ClassDef)) and not node.name.startswith("_")
        }
        assert names, module
        missing = sorted(name for name in names if not hasattr(ours, name))
        assert not missing, f"{module}: {missing}"


def test_constants_and_defaults_are_rps_2_1s() -> None:
    assert Robotarium.BASE_LENGTH == 0.11
    assert Robotarium.MAX_WHEEL_VELOCITY == pytest.approx(12.5)
    assert Robotarium.COLLISION_DIAMETER == 0.135
    r = Robotarium(number_of_robots=2, sim_in_real_time=False, skip_initialization=True)
    assert r.show_figure is False
    # The loop's tick uses the same numbers.
    tick_robot = (r._robot.wheel_radius, r._robot.base_length, r._robot.wheel_speed_limit)
    assert tick_robot == (r.WHEEL_RADIUS, r.BASE_LENGTH, r.MAX_WHEEL_VELOCITY)
    assert (r._robot.max_speed, r._robot.period) == (r.MAX_LINEAR_VELOCITY, r.TIME_STEP)
    poses = r.get_poses()
    assert poses.shape == (3, 2) and np.all(np.abs(poses[:2]) < 1.4)
    with pytest.raises(ValueError, match="number_of_robots"):
        Robotarium(sim_in_real_time=False)
    with pytest.raises(TypeError, match="plant"):
        Robotarium(number_of_robots=1, plant="euler")


def test_classic_switch_returns_the_classic_simulator() -> None:
    r = Robotarium(number_of_robots=2, show_figure=False, rps_version="0.0.0")
    assert isinstance(r, ClassicRobotarium) and r.base_length == 0.105
    with pytest.raises(ValueError, match="rps_version"):
        Robotarium(number_of_robots=2, rps_version="1.0")


def test_step_is_euler_after_per_wheel_clipping_at_base_length_0_11() -> None:
    rng = np.random.default_rng(3)
    poses = np.vstack((rng.uniform(-1, 1, 5), rng.uniform(-0.8, 0.8, 5), rng.uniform(-3, 3, 5)))
    r = make(5, poses.copy())
    expected = poses.copy()
    for _ in range(30):
        r.get_poses()
        dxu = np.vstack((rng.uniform(-0.3, 0.3, 5), rng.uniform(-6, 6, 5)))
        r.set_velocities(np.arange(5), dxu)
        r.step()
        left = np.clip((dxu[0] - 0.055 * dxu[1]) / 0.016, -12.5, 12.5)
        right = np.clip((dxu[0] + 0.055 * dxu[1]) / 0.016, -12.5, 12.5)
        v, w = 0.008 * (left + right), 0.016 / 0.11 * (right - left)
        expected[0] += 0.033 * v * np.cos(expected[2])
        expected[1] += 0.033 * v * np.sin(expected[2])
        expected[2] = np.arctan2(np.sin(expected[2] + 0.033 * w), np.cos(expected[2] + 0.033 * w))
    np.testing.assert_allclose(r.get_poses(), expected, atol=1e-12)


def commands(seed: int, n: int, steps: int) -> list[np.ndarray]:
    """Unicycle commands (2, n) per step, many over the wheel limit."""
    rng = np.random.default_rng(seed)
    return [np.vstack((rng.uniform(-0.3, 0.3, n), rng.uniform(-6, 6, n))) for _ in range(steps)]


def test_step_is_one_tick_of_the_loop_on_rps_euler_bit_for_bit() -> None:
    rng = np.random.default_rng(5)
    n = 6
    poses = np.vstack((rng.uniform(-1, 1, n), rng.uniform(-0.8, 0.8, n), rng.uniform(-3, 3, n)))
    r = make(n, poses.copy())
    # The same commands through the loop's tick directly, on the same plant.
    robot = nidmpc.RobotProfile(
        wheel_radius=0.016, base_length=0.11, max_speed=0.2, wheel_speed_limit=12.5, period=0.033
    )
    plant = EulerPlant(robot, poses.T)
    # And written out as rps 2.1 writes its step: wheels, per-wheel clip, back, Euler, wrap.
    p = poses.copy()
    clipped = 0
    for k, dxu in enumerate(commands(8, n, 300)):
        np.testing.assert_array_equal(r.get_poses(), plant.true_poses().T, err_msg=f"step {k}")
        np.testing.assert_array_equal(r._poses, p, err_msg=f"step {k}")
        r.set_velocities(np.arange(n), dxu)
        r.step()
        out = ControlOutput.blank(n)
        out.v, out.w = dxu[0].copy(), dxu[1].copy()
        now = plant.true_poses()
        seen = Observation(now, now, np.zeros(n), np.ones(n, bool), np.full((n, 2), np.nan), now)
        record = tick(
            k * 0.033,
            seen,
            lambda poses, t, active, out=out: out,
            robot,
            "clipped",
            lambda wheels, mask: Sent(["ok"] * n, plant.step(wheels)),
        )
        clipped += bool(np.any(record.values["saturated"]))
        wheels = np.vstack(
            ((2 * dxu[0] - 0.11 * dxu[1]) / 0.032, (2 * dxu[0] + 0.11 * dxu[1]) / 0.032)
        )
        wheels = np.clip(wheels, -12.5, 12.5)
        u = np.vstack((0.008 * (wheels[0] + wheels[1]), 0.016 / 0.11 * (wheels[1] - wheels[0])))
        np.testing.assert_array_equal(r._velocities, u)
        distance = 0.033 * u[0]
        p[0] += distance * np.cos(p[2])
        p[1] += distance * np.sin(p[2])
        p[2] += 0.033 * u[1]
        p[2] = np.arctan2(np.sin(p[2]), np.cos(p[2]))
    np.testing.assert_array_equal(r.get_poses(), p)
    assert clipped > 100 and r.verdict.exceeded_actuator_limits == clipped


@pytest.mark.skipif(not (Path(RPS) / "rps" / "robotarium.py").is_file(), reason="no rps 2.1")
@pytest.mark.timeout(120)
def test_step_moves_the_robots_as_rps_2_1_does() -> None:
    n = 6
    poses = np.vstack((np.linspace(-1.2, 1.2, n), np.linspace(-0.7, 0.7, n), np.linspace(-3, 3, n)))
    steps = commands(9, n, 300)
    script = (
        "import json, sys\n"
        f"sys.path.insert(0, {RPS!r})\n"
        "import numpy as np\n"
        "from rps.robotarium import Robotarium\n"
        "data = json.load(sys.stdin)\n"
        "r = Robotarium(number_of_robots=len(data['poses'][0]), show_figure=False,\n"
        "    sim_in_real_time=False, initial_conditions=np.array(data['poses']),\n"
        "    skip_initialization=True)\n"
        "for dxu in data['commands']:\n"
        "    r.get_poses()\n"
        "    r.set_velocities(np.arange(len(dxu[0])), np.array(dxu))\n"
        "    r.step()\n"
        "print(json.dumps({'poses': r.get_poses().tolist(), 'errors': r._errors}))\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", script],
        input=json.dumps({"poses": poses.tolist(), "commands": [c.tolist() for c in steps]}),
        env={**os.environ, "MPLBACKEND": "Agg"},
        capture_output=True,
        text=True,
        timeout=100,
        check=False,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    theirs = json.loads(done.stdout.splitlines()[-1])
    r = make(n, poses.copy())
    for dxu in steps:
        r.get_poses()
        r.set_velocities(np.arange(n), dxu)
        r.step()
    # rps 2.1 multiplies by 1 / (2 r) where the tick divides by r: the same to rounding.
    np.testing.assert_allclose(r.get_poses(), np.array(theirs["poses"]), rtol=0, atol=1e-12)
    assert r._errors == theirs["errors"]


def test_counters_and_verdict_are_rps_2_1s(capsys: pytest.CaptureFixture[str]) -> None:
    # Robots 0, 1, 2 within 0.1 m of each other: three pairs too close per step; robot 3 outside.
    poses = np.array([[0.0, 0.1, 0.05, 1.7], [0.0, 0.0, 0.05, 0.0], [0.0, 0.0, 0.0, 0.0]])
    r = make(4, poses)
    r.get_poses()
    r.set_velocities(np.arange(4), np.array([[0.0, 0.0, 0.0, 0.3], [0.0, 0.0, 0.0, 0.0]]))
    r.step()
    r.get_poses()
    r.set_velocities(np.arange(4), np.zeros((2, 4)))
    r.step()
    verdict = r.debug()
    assert (verdict.robots_too_close, verdict.robots_outside_boundaries) == (6, 2)
    assert verdict.exceeded_actuator_limits == 1 and not verdict.accepted
    out = capsys.readouterr().out
    assert "will NOT run on the Robotarium" in out and "6 time steps" in out
    alone = make(1, np.zeros((3, 1)))
    alone.get_poses()
    alone.set_velocities([0], np.array([[0.21], [0.0]]))
    alone.step()
    assert alone.debug().accepted
    assert "1 out of 1" in capsys.readouterr().out


def test_get_poses_and_step_alternate() -> None:
    r = make(1, np.zeros((3, 1)))
    with pytest.raises(RuntimeError, match="get_poses"):
        r.step()
    r.get_poses()
    with pytest.raises(RuntimeError, match="once per call"):
        r.get_poses()


def test_initialization_drives_from_the_chargers_to_the_initial_conditions() -> None:
    np.random.seed(0)
    goal = np.array([[0.3], [0.2], [1.0]])
    r = Robotarium(number_of_robots=1, sim_in_real_time=False, initial_conditions=goal)
    x = r.get_poses()
    assert np.hypot(*(x[:2] - goal[:2]))[0] <= 0.05
    assert abs(np.angle(np.exp(1j * (x[2, 0] - goal[2, 0])))) <= 0.2
    assert r._iteration > 10 and r._errors == {}


def test_sim_in_real_time_paces_every_step_without_a_figure() -> None:
    r = Robotarium(
        number_of_robots=1, initial_conditions=np.zeros((3, 1)), skip_initialization=True
    )
    start = time.monotonic()
    for _ in range(6):
        r.get_poses()
        r.step()
    assert time.monotonic() - start >= 5 * 0.033


def test_encoders_count_the_wheel_turns() -> None:
    np.random.seed(1)
    r = make(1, np.zeros((3, 1)))
    for _ in range(100):
        r.get_poses()
        r.set_velocities([0], np.array([[0.1], [1.0]]))
        r.step()
    wheels = np.array([0.1 - 0.055, 0.1 + 0.055]) / 0.016 * 3.3  # rad over 100 steps
    counts = wheels * 28 * 100.37 / (2 * np.pi)
    np.testing.assert_allclose(r.get_encoders()[:, 0], counts, rtol=0.02)


def test_distance_sensors_see_a_wall_and_other_robots() -> None:
    np.random.seed(2)
    wall = np.array([[[0.5, -1.0], [0.5, 1.0]]])
    r = make(
        2,
        np.array([[0.0, -0.5], [0.0, 0.0], [0.0, 0.0]]),
        use_distance_sensors=True,
        obstacles=wall,
    )
    readings = []
    for _ in range(40):
        r.get_poses()
        r.step()
        readings.append(r.get_distances()[3])
    front = np.array(readings)
    # Robot 0's front sensor sits 0.05 m + 0.01 m ahead of its axle: 0.44 m from the wall.
    good = front[:, 0][front[:, 0] >= 0]
    assert good.size > 30 and abs(np.median(good) - 0.44) < 0.02
    # Robot 1, 0.5 m behind, sees robot 0's circle (0.055 m, centred 0.01 m ahead of its axle).
    seen = front[:, 1][front[:, 1] >= 0]
    assert seen.size > 30 and abs(np.median(seen) - (0.5 - 0.06 + 0.01 - 0.055)) < 0.02
    ends = r.get_distance_endpoints()
    assert ends.shape == (2, 7, 2)


def test_nid_maps_do_not_clip_w() -> None:
    si_to_uni, uni_to_si = transformations.create_si_to_uni_mapping(0.05)
    x = np.array([[0.0], [0.0], [0.0]])
    dxu = si_to_uni(np.array([[0.0], [0.2]]), x)
    np.testing.assert_allclose(dxu[:, 0], [0.0, 4.0])
    back, positions = transformations.create_uni_to_si_mapping(0.05)
    np.testing.assert_allclose(back(dxu, x)[:, 0], [0.0, 0.2])
    np.testing.assert_allclose(positions(x, uni_to_si(x)), x[:2])


def test_heading_maps() -> None:
    x = np.array([[0.0, 0.0], [0.0, 0.0], [0.0, 0.0]])
    dxi = np.array([[0.1, -0.1], [0.1, 0.0]])
    forward = transformations.create_si_to_uni_dynamics(0.8, np.pi)(dxi, x)
    np.testing.assert_allclose(forward[:, 0], [0.08, np.pi / 2])
    np.testing.assert_allclose(forward[:, 1], [-0.08, 2 * np.pi])
    back = transformations.create_si_to_uni_dynamics_with_backwards_motion(0.8, np.pi)(dxi, x)
    np.testing.assert_allclose(back[:, 1], [-0.08, 0.0], atol=1e-12)


def test_controllers() -> None:
    si = controllers.create_si_position_controller()
    dxi = si(np.zeros((2, 2)), np.array([[1.0, 0.01], [0.0, 0.0]]))
    np.testing.assert_allclose(dxi, [[0.15, 0.008], [0.0, 0.0]])
    clf = controllers.create_pose_controller_clf()
    dxu = clf(np.zeros((3, 1)), np.array([[1.0], [0.0], [0.0]]))
    np.testing.assert_allclose(dxu[:, 0], [0.16, 0.0])  # v = e = 1: wheels 62.5 scaled to 10
    hybrid = controllers.create_pose_controller_hybrid()
    state = np.ones(1)
    dxu, state = hybrid(np.zeros((3, 1)), np.array([[0.0], [0.0], [1.0]]), state)
    assert dxu[0, 0] == 0.0 and dxu[1, 0] == pytest.approx(2.0) and state[0] == 0
    parked = controllers.create_pose_parking_controller_hybrid()
    assert np.all(parked(np.zeros((3, 1)), np.zeros((3, 1))) == 0.0)


def test_misc() -> None:
    np.random.seed(4)
    poses = misc.generate_random_poses(8, spacing=0.4)
    distance = np.hypot(*(poses[:2, :, None] - poses[:2, None, :]))
    assert poses.shape == (3, 8) and np.all(distance[np.triu_indices(8, 1)] >= 0.4)
    with pytest.raises(ValueError, match="cannot fit"):
        misc.generate_random_positions(100, spacing=0.5)
    done, each = misc.create_at_pose()(np.zeros((3, 2)), np.array([[0.0, 0.1], [0, 0], [0, 0]]))
    assert not done and each.tolist() == [True, False]
    assert misc.rotation_matrix([0.0, np.pi / 2]).shape == (3, 3, 2)
    assert misc.unique_filename("run").startswith("run_") and misc.unique_filename("x").endswith(
        ".npy"
    )
    chargers = misc.generate_initial_poses(4)
    assert chargers.shape == (3, 4) and set(np.round(np.abs(chargers[2]), 6)) == {
        round(np.pi / 2, 6)
    }
