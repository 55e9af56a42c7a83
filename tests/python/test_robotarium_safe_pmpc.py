"""The guarded PMPC mapping: near other robots exactly the fixed mapping, a barrier certificate's
margin kept on random swaps, and the wheel-limit floor on ``l``."""

from __future__ import annotations

import numpy as np
import pytest

from nidmpc.robotarium.robotarium import Robotarium
from nidmpc.robotarium.robotarium21 import _barrier
from nidmpc.robotarium.safe_pmpc import SafePmpcSettings, feasibility_floor, nearest_distance
from nidmpc.robotarium.utilities.transformations import (
    create_pmpc_si_to_uni_dynamics,
    create_pmpc_si_to_uni_mapping,
    create_si_to_uni_dynamics,
    create_si_to_uni_dynamics_with_backwards_motion,
    create_si_to_uni_mapping,
    gternal,
)

RADIUS = 0.15


def test_near_other_robots_the_commands_are_the_fixed_mappings_exactly() -> None:
    rng = np.random.default_rng(5)
    pmpc, points = create_pmpc_si_to_uni_mapping()
    fixed, _ = create_si_to_uni_mapping()
    inner = SafePmpcSettings().inner_distance
    assert inner == pytest.approx(0.15 + 2 * 0.1 + 0.05)
    poses = np.vstack((rng.uniform(-1.2, 1.2, 8), rng.uniform(-0.8, 0.8, 8), rng.uniform(-3, 3, 8)))
    guarded = 0
    for _ in range(60):
        dxi = rng.uniform(-0.15, 0.15, (2, 8))
        dxu = pmpc(dxi, poses)
        near = nearest_distance(poses) < inner
        guarded += int(near.sum())
        np.testing.assert_array_equal(dxu[:, near], fixed(dxi, poses)[:, near])
        np.testing.assert_array_equal(pmpc.l[near], 0.05)
        np.testing.assert_allclose(
            points(poses)[:, near],
            poses[:2, near] + 0.05 * np.vstack((np.cos(poses[2, near]), np.sin(poses[2, near]))),
        )
        poses = poses + np.vstack((rng.normal(0, 0.05, (2, 8)), rng.normal(0, 0.3, 8)))
    assert guarded > 50
    assert not np.all(pmpc.l == 0.05)  # the robots far from the others did choose their l


def swap(mapping: str, seed: int, n: int = 6, steps: int = 300) -> tuple[int, float, float]:
    """Robots swap places in random pairs with the SI barrier on the NID points; rps 2.1's
    too-close count, and the smallest point and body distances over the run."""
    rng = np.random.default_rng(seed)
    start = np.vstack(
        (rng.uniform(-1.0, 1.0, n), rng.uniform(-0.6, 0.6, n), rng.uniform(-np.pi, np.pi, n))
    )
    while np.min(nearest_distance(start)) < 0.3:
        start[:2] = np.vstack((rng.uniform(-1.0, 1.0, n), rng.uniform(-0.6, 0.6, n)))
    goals = start[:2, rng.permutation(n)]
    r = Robotarium(
        number_of_robots=n,
        sim_in_real_time=False,
        initial_conditions=start,
        skip_initialization=True,
    )
    if mapping == "pmpc":
        si_to_uni, points = create_pmpc_si_to_uni_mapping()
    else:
        si_to_uni, points = create_si_to_uni_mapping()
    closest_points = closest_bodies = np.inf
    for _ in range(steps):
        x = r.get_poses()
        xi = points(x)
        closest_points = min(closest_points, float(np.min(nearest_distance(np.vstack((xi, x[2]))))))
        closest_bodies = min(closest_bodies, float(np.min(nearest_distance(x))))
        dxi = goals - xi
        norms = np.hypot(*dxi)
        dxi[:, norms > 0.15] *= 0.15 / norms[norms > 0.15]
        r.set_velocities(np.arange(n), si_to_uni(_barrier(dxi, xi, RADIUS, 100.0, 0.2), x))
        r.step()
    return r._errors.get("robots_too_close", 0), closest_points, closest_bodies


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_random_swaps_keep_the_barriers_margin(seed: int) -> None:
    fixed = swap("fixed", seed)
    pmpc = swap("pmpc", seed)
    # The barrier's guarantee with the fixed mapping: points RADIUS apart, bodies RADIUS - 2 l.
    assert pmpc[1] >= min(fixed[1], RADIUS) - 0.005
    assert pmpc[2] >= min(fixed[2], RADIUS - 2 * 0.05) - 0.005
    assert pmpc[0] <= fixed[0]
    if fixed[0] == 0:
        assert pmpc[0] == 0


def test_feasibility_floor_is_the_smallest_l_within_the_wheel_limit() -> None:
    robot = gternal()
    rng = np.random.default_rng(6)
    poses = np.vstack((np.zeros((2, 200)), rng.uniform(-np.pi, np.pi, 200)))
    angle = rng.uniform(-np.pi, np.pi, 200)
    dxi = 0.15 * np.vstack((np.cos(angle), np.sin(angle)))
    floor = feasibility_floor(dxi, poses, robot, (0.01, 0.1))

    def worst_wheel(l: np.ndarray) -> np.ndarray:
        c, s = np.cos(poses[2]), np.sin(poses[2])
        v, w = c * dxi[0] + s * dxi[1], (-s * dxi[0] + c * dxi[1]) / l
        return (np.abs(v) + 0.5 * robot.base_length * np.abs(w)) / robot.wheel_radius

    inside = (floor > 0.01) & (floor < 0.1)
    assert inside.sum() > 20
    np.testing.assert_allclose(worst_wheel(floor)[inside], 12.5, rtol=1e-9)
    assert np.all(worst_wheel(np.where(inside, 0.99 * floor, 0.1))[inside] > 12.5)
    assert np.all(worst_wheel(np.full(200, 0.1))[floor == 0.1] >= 12.5 - 1e-9)


def test_pmpc_keeps_l_above_the_floor_away_from_others() -> None:
    si_to_uni, _ = create_pmpc_si_to_uni_mapping()
    poses = np.array([[0.0], [0.0], [0.0]])
    dxi = np.array([[0.05], [0.14]])  # sharp turn at 0.15 m/s: floor about 0.048 m
    for _ in range(3):
        dxu = si_to_uni(dxi, poses)
    floor = si_to_uni.mapping.last_floor[0]
    assert 0.04 < floor < 0.06 and si_to_uni.l[0] >= floor - 1e-12
    assert abs(dxu[0, 0]) + 0.055 * abs(dxu[1, 0]) <= 0.2 + 1e-9


def test_pmpc_stays_at_or_above_the_fixed_l_while_moving_and_below_it_as_it_stops() -> None:
    si_to_uni, _ = create_pmpc_si_to_uni_mapping()
    poses = np.array([[0.0], [0.0], [0.0]])
    cruise = np.array([[0.1], [0.0]])  # straight ahead: the solver alone would shorten l
    for _ in range(60):
        si_to_uni(cruise, poses)
        assert si_to_uni.l[0] >= 0.05
    assert si_to_uni.mapping.optimal_l[0] < 0.05
    fading = np.array([[0.004], [0.0]])  # a fifth of stop_speed: l may fall to 0.018 m
    for _ in range(60):
        si_to_uni(fading, poses)
    assert si_to_uni.l[0] == pytest.approx(0.05 - 0.8 * (0.05 - 0.01))
    assert si_to_uni.mapping.stop_edge(cruise)[0] == 0.05


def test_heading_map_drop_in_uses_pmpc_only_for_saturating_commands_ahead_away_from_others() -> (
    None
):
    heading = create_si_to_uni_dynamics()
    drop_in = create_pmpc_si_to_uni_dynamics()
    poses = np.array([[0.0, 0.2, 1.0, -1.0, 1.0], [0.0, 0.0, 0.5, -0.5, -0.5], [0.0] * 5])
    # 0, 1: 0.2 m apart (near); 0 feasible, 1 behind and saturating. 2: far, behind, saturating
    # (w about 5.4 rad/s). 3: far, within the limit. 4: far, ahead, saturating (v 0.12 m/s,
    # w pi/2 rad/s: 0.12 + 0.055 pi/2 > 0.2 m/s; the NID's floor is 0.0825 m).
    dxi = np.array([[0.1, -0.1, -0.1, 0.05, 0.12], [0.0, 0.02, 0.05, 0.02, 0.12]])
    out = drop_in(dxi, poses)
    expected = heading(dxi, poses)
    np.testing.assert_array_equal(out[:, :4], expected[:, :4])
    assert drop_in.last_heading.tolist() == [True, True, True, True, False]
    # Robot 4 gets the NID [e.u; n.u / l] with PMPC's l above the floor, within the limit.
    l4 = drop_in.l[4]
    assert 0.0825 - 1e-9 <= l4 <= 0.1
    np.testing.assert_allclose(out[:, 4], [0.12, 0.12 / l4], rtol=1e-12)
    assert abs(out[0, 4]) + 0.055 * abs(out[1, 4]) <= 0.2 + 1e-9


def test_backwards_heading_map_drop_in_keeps_reversing_for_commands_behind() -> None:
    heading = create_si_to_uni_dynamics_with_backwards_motion()
    drop_in = create_pmpc_si_to_uni_dynamics(backwards=True)
    poses = np.array([[-1.0, 1.0], [0.0, 0.0], [0.0, 0.0]])
    # Robot 0: behind and to the side, fast: the heading map reverses, over the wheel limit.
    # Robot 1: ahead and to the side, over the wheel limit: the NID.
    dxi = np.array([[-0.12, 0.12], [0.12, 0.12]])
    expected = heading(dxi, poses)
    assert expected[0, 0] < 0 and abs(expected[0, 0]) + 0.055 * abs(expected[1, 0]) > 0.2
    out = drop_in(dxi, poses)
    np.testing.assert_array_equal(out[:, 0], expected[:, 0])
    assert drop_in.last_heading.tolist() == [True, False]


def test_nearest_distance_is_the_least_hypot_over_all_others_to_the_last_bit() -> None:
    def every_pair(poses: np.ndarray) -> np.ndarray:
        distance = np.hypot(poses[0][:, None] - poses[0], poses[1][:, None] - poses[1])
        np.fill_diagonal(distance, np.inf)
        least: np.ndarray = distance.min(axis=1)
        return least

    rng = np.random.default_rng(11)
    fleets = [
        np.vstack((rng.uniform(-1.5, 1.5, n), rng.uniform(-1, 1, n), rng.uniform(-3, 3, n)))
        for n in (2, 3, 20, 100)
        for _ in range(50)
    ]
    grid = np.stack(np.meshgrid(np.arange(6) * 0.3, np.arange(4) * 0.3), 0).reshape(2, -1)
    fleets.append(np.vstack((grid, np.zeros(grid.shape[1]))))  # ties everywhere
    fleets.append(np.array([[0.1, 0.1, 0.5], [0.2, 0.2, -0.4], [0.0, 1.0, 2.0]]))  # coincident
    fleets.append(np.array([[0.0, 1e-170, 3e-170], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]))  # tiny
    for poses in fleets:
        assert np.array_equal(nearest_distance(poses), every_pair(poses)), poses
    assert nearest_distance(np.zeros((3, 1))).tolist() == [np.inf]
