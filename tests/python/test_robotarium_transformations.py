"""nidmpc.robotarium.transformations: rps call shapes, the NID formulas, the PMPC mapping."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

import nidmpc
from nidmpc.control.base import nid_points, nid_to_unicycle
from nidmpc.robotarium import (
    create_pmpc_si_to_uni_mapping,
    create_si_to_uni_dynamics,
    create_si_to_uni_dynamics_with_backwards_motion,
    create_si_to_uni_mapping,
    create_uni_to_si_dynamics,
    create_uni_to_si_mapping,
)
from nidmpc.robotarium import transformations as tr


def random_case(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    poses = np.vstack(
        (rng.uniform(-1.5, 1.5, n), rng.uniform(-0.9, 0.9, n), rng.uniform(-4.0, 4.0, n))
    )
    dxi = rng.uniform(-0.2, 0.2, (2, n))
    return poses, dxi


def nid_formula(dxi: np.ndarray, poses: np.ndarray, l: Any) -> np.ndarray:
    """The NID written out column by column (reference notes 2.5), independent of nidmpc."""
    out = np.empty_like(dxi)
    for i in range(dxi.shape[1]):
        c, s = math.cos(poses[2, i]), math.sin(poses[2, i])
        li = float(np.broadcast_to(l, (dxi.shape[1],))[i])
        out[0, i] = c * dxi[0, i] + s * dxi[1, i]
        out[1, i] = (-s * dxi[0, i] + c * dxi[1, i]) / li
    return out


@pytest.mark.parametrize("l", [0.05, 0.02, 0.3])
def test_fixed_mapping_equals_the_nid_formula(l: float) -> None:
    poses, dxi = random_case(40, seed=int(l * 1000))
    si_to_uni_dyn, uni_to_si_states = create_si_to_uni_mapping(
        projection_distance=l, angular_velocity_limit=np.inf
    )
    np.testing.assert_allclose(si_to_uni_dyn(dxi, poses), nid_formula(dxi, poses, l), atol=1e-12)
    expected = poses[:2] + l * np.vstack((np.cos(poses[2]), np.sin(poses[2])))
    np.testing.assert_allclose(uni_to_si_states(poses), expected, atol=1e-14)


def test_fixed_mapping_clips_w_like_classic_rps() -> None:
    poses, dxi = random_case(200, seed=3)
    dxu = create_si_to_uni_mapping()[0](dxi, poses)  # l = 0.05, limit pi
    plain = nid_formula(dxi, poses, 0.05)
    assert np.any(np.abs(plain[1]) > np.pi)
    np.testing.assert_allclose(dxu[0], plain[0], atol=1e-12)
    np.testing.assert_allclose(dxu[1], np.clip(plain[1], -np.pi, np.pi), atol=1e-12)


def test_inverse_maps_round_trip() -> None:
    poses, dxi = random_case(25, seed=4)
    si_to_uni_dyn, uni_to_si_states = create_si_to_uni_mapping(0.07, np.inf)
    uni_to_si_dyn = create_uni_to_si_dynamics(0.07)
    np.testing.assert_allclose(uni_to_si_dyn(si_to_uni_dyn(dxi, poses), poses), dxi, atol=1e-12)
    mapped_dyn, si_to_uni_states = create_uni_to_si_mapping(0.07)
    np.testing.assert_allclose(mapped_dyn(si_to_uni_dyn(dxi, poses), poses), dxi, atol=1e-12)
    np.testing.assert_allclose(
        si_to_uni_states(poses, uni_to_si_states(poses)), poses[:2], atol=1e-14
    )


def test_heading_maps_follow_rps_formulas() -> None:
    poses, dxi = random_case(30, seed=5)
    dxu = create_si_to_uni_dynamics(linear_velocity_gain=0.8, angular_velocity_limit=2.0)(
        dxi, poses
    )
    c, s = np.cos(poses[2]), np.sin(poses[2])
    along, lateral = c * dxi[0] + s * dxi[1], -s * dxi[0] + c * dxi[1]
    np.testing.assert_allclose(dxu[0], 0.8 * along, atol=1e-12)
    expected_w = 2.0 * np.arctan2(lateral, 0.8 * along) / (np.pi / 2)
    np.testing.assert_allclose(dxu[1], expected_w, atol=1e-12)
    assert np.all(np.abs(dxu[1]) <= 4.0 + 1e-12)


def test_backwards_motion_reverses_instead_of_turning_around() -> None:
    poses = np.array([[0.0], [0.0], [0.0]])
    behind = np.array([[-0.1], [0.01]])  # the command points almost straight back
    forward_only = create_si_to_uni_dynamics()(behind, poses)
    backwards = create_si_to_uni_dynamics_with_backwards_motion()(behind, poses)
    assert backwards[0, 0] < 0.0
    assert abs(backwards[1, 0]) < 0.2 * abs(forward_only[1, 0])


@pytest.mark.parametrize(
    ("dxi", "poses", "message"),
    [
        (np.zeros((3, 2)), np.zeros((3, 2)), r"dxi has shape \(3, 2\)"),
        (np.zeros((2, 3)), np.zeros((2, 3)), r"poses has shape \(2, 3\): expected \(3, N\)"),
        (np.zeros((2, 4)), np.zeros((4, 3)), r"one row per robot .* pass poses.T"),
        (np.zeros((2, 2)), np.zeros((3, 3)), r"dxi has 2 columns but poses has 3"),
        (np.array([[np.nan], [0.0]]), np.zeros((3, 1)), r"non-finite entries .* columns \[0\]"),
        (np.array([["a"], ["b"]]), np.zeros((3, 1)), r"expected a real numeric array"),
        (np.zeros(2), np.zeros(3), r"for one robot pass a \(2, 1\) column"),
    ],
)
def test_bad_arrays_raise_clear_value_errors(dxi: Any, poses: Any, message: str) -> None:
    si_to_uni_dyn, _ = create_si_to_uni_mapping()
    with pytest.raises(ValueError, match=message):
        si_to_uni_dyn(dxi, poses)
    pmpc, _ = create_pmpc_si_to_uni_mapping()
    with pytest.raises(ValueError, match=message):
        pmpc(dxi, poses)


@pytest.mark.parametrize("bad", [0.0, -0.05, float("nan"), float("inf")])
def test_projection_distance_must_be_positive_and_finite(bad: float) -> None:
    with pytest.raises(ValueError, match="projection_distance"):
        create_si_to_uni_mapping(projection_distance=bad)


def test_mapping_does_not_write_into_its_inputs() -> None:
    poses, dxi = random_case(5, seed=6)
    before = (poses.copy(), dxi.copy())
    create_si_to_uni_mapping()[0](dxi, poses)
    create_pmpc_si_to_uni_mapping()[0](dxi, poses)
    np.testing.assert_array_equal(poses, before[0])
    np.testing.assert_array_equal(dxi, before[1])


# ------------------------------------------------------------------------------------ PMPC


def test_line_reference_is_a_straight_line_from_the_anchor() -> None:
    anchor, velocity = np.array([0.3, -0.2]), np.array([-0.12, 0.05])
    reference = tr.line_reference(anchor, velocity)
    speed = float(np.hypot(*velocity))
    for t in (0.0, 1.0, 5.0):
        r, rdot = reference(t)
        # A circle of radius speed / omega: it leaves the line by speed * omega * t^2 / 2.
        assert np.hypot(*(r - anchor - velocity * t)) <= speed * tr.LINE_OMEGA * t * t + 1e-9
        assert np.hypot(*(rdot - velocity)) <= speed * tr.LINE_OMEGA * t + 1e-12


def test_pmpc_command_is_the_nid_with_the_exposed_l() -> None:
    poses, dxi = random_case(8, seed=7)
    si_to_uni_dyn, uni_to_si_states = create_pmpc_si_to_uni_mapping(compensate=False)
    start = uni_to_si_states(poses)
    np.testing.assert_allclose(start, create_si_to_uni_mapping(0.05)[1](poses), atol=1e-14)
    dxu = si_to_uni_dyn(dxi, poses)
    l = si_to_uni_dyn.l
    assert l.shape == (8,)
    np.testing.assert_array_equal(l, uni_to_si_states.l)
    assert np.all((l >= 0.01 - 1e-12) & (l <= 0.1 + 1e-12))
    expected = nid_formula(dxi, poses, l)
    expected[1] = np.clip(expected[1], -np.pi, np.pi)
    np.testing.assert_allclose(dxu, expected, atol=1e-12)
    # uni_to_si_states now uses the l of the last command, robot by robot.
    points = poses[:2] + l * np.vstack((np.cos(poses[2]), np.sin(poses[2])))
    np.testing.assert_allclose(uni_to_si_states(poses), points, atol=1e-14)


@pytest.mark.parametrize("backend", ["rk4", "floor"])
def test_pmpc_l_equals_a_solve_against_the_exact_line_reference(backend: str) -> None:
    """The circle that stands in for the moving reference gives the optimum of the exact line,
    with either sweep (the floor's, on the circle, against RK4 on the line)."""
    poses, dxi = random_case(4, seed=8)
    si_to_uni_dyn, _ = create_pmpc_si_to_uni_mapping(
        max_l_rate=None, compensate=False, backend=backend
    )
    si_to_uni_dyn(dxi, poses)
    settings = tr.PmpcSettings()
    anchors = nidmpc.nid_point(poses.T, settings.initial_l)
    robot = nidmpc.RobotProfile.gritsbot_x()
    for i in range(4):

        def line(t: float, i: int = i) -> tuple[np.ndarray, np.ndarray]:
            return anchors[i] + dxi[:, i] * t, dxi[:, i].copy()

        problem = nidmpc.TrackingProblem(robot, beta=settings.beta, gain=1e-9, reference=line)
        solver = nidmpc.Solver(
            problem, settings.solver_settings(settings.max_iterations), backend="rk4"
        )
        exact = solver.solve(poses[:, i], 0.0, [settings.initial_l], settings.initial_dt)
        assert si_to_uni_dyn.l[i] == pytest.approx(exact.p[0], abs=1e-6)
        assert si_to_uni_dyn.dt[i] == pytest.approx(exact.dt, abs=1e-5)


def test_pmpc_takes_a_larger_l_for_a_sharper_turn() -> None:
    angles = np.array([0.0, 0.3, 0.8, 1.5, 2.5])
    poses = np.vstack((np.zeros(5), np.linspace(-0.8, 0.8, 5), np.zeros(5)))
    dxi = 0.15 * np.vstack((np.cos(angles), np.sin(angles)))
    si_to_uni_dyn, _ = create_pmpc_si_to_uni_mapping(max_l_rate=None, compensate=False)
    si_to_uni_dyn(dxi, poses)
    l = si_to_uni_dyn.l
    assert np.all(np.diff(l) >= -1e-9), l
    assert l[0] == pytest.approx(0.01) and l[-1] == pytest.approx(0.1)


def test_pmpc_serves_all_robots_with_one_fleet_made_once(monkeypatch: pytest.MonkeyPatch) -> None:
    made: list[int] = []
    solved: list[int] = []
    real = tr.core.FleetSolver

    class Counting:
        def __init__(self, problems: object, *args: Any, **kwargs: Any) -> None:
            self.inner = real(problems, *args, **kwargs)
            made.append(len(self.inner))

        def set_line_references(self, *args: Any, **kwargs: Any) -> None:
            self.inner.set_line_references(*args, **kwargs)

        def solve(self, *args: Any, **kwargs: Any) -> Any:
            result = self.inner.solve(*args, **kwargs)
            solved.append(len(result.l))
            return result

    monkeypatch.setattr(tr.core, "FleetSolver", Counting)
    poses, dxi = random_case(7, seed=9)
    si_to_uni_dyn, _ = create_pmpc_si_to_uni_mapping()
    for _ in range(3):
        si_to_uni_dyn(dxi, poses)
    assert made == [7]
    assert solved == [7, 7, 7]


def test_pmpc_keeps_l_for_a_robot_told_to_stand_still() -> None:
    poses, dxi = random_case(3, seed=10)
    dxi[:, 1] = 0.0
    si_to_uni_dyn, _ = create_pmpc_si_to_uni_mapping()
    si_to_uni_dyn(dxi, poses)
    assert si_to_uni_dyn.l[1] == 0.05
    assert list(si_to_uni_dyn.mapping.last_active) == [True, False, True]


def test_pmpc_rate_limit_bounds_the_change_of_l() -> None:
    poses = np.array([[0.0], [0.0], [0.0]])
    sideways = np.array([[0.0], [0.15]])  # optimum at the upper bound, far from 0.05
    si_to_uni_dyn, _ = create_pmpc_si_to_uni_mapping(max_l_rate=0.05, compensate=False)
    si_to_uni_dyn(sideways, poses)
    assert si_to_uni_dyn.mapping.optimal_l[0] == pytest.approx(0.1)
    assert si_to_uni_dyn.l[0] == pytest.approx(0.05 + 0.05 * 0.033)


def test_pmpc_compensation_keeps_the_nid_point_continuous() -> None:
    """After one Euler tick the point at the new l is where the old point was plus dxi * T."""
    poses, dxi = random_case(6, seed=11)
    dxi *= 0.5
    si_to_uni_dyn, uni_to_si_states = create_pmpc_si_to_uni_mapping(
        max_l_rate=None, angular_velocity_limit=np.inf
    )
    before = uni_to_si_states(poses)
    dxu = si_to_uni_dyn(dxi, poses)
    l_change = si_to_uni_dyn.l - 0.05
    jump = np.abs(l_change)
    assert np.max(jump) > 1e-3
    T = 0.033
    after = poses + T * np.vstack((np.cos(poses[2]) * dxu[0], np.sin(poses[2]) * dxu[0], dxu[1]))
    error = np.hypot(*(uni_to_si_states(after) - (before + T * dxi)))
    # First order in T: what is left is O(T^2 |w| (|v| + l |w|)), a small part of the jump.
    assert np.all(error <= 0.2 * jump + 2e-4), (error, jump)


def test_pmpc_compensation_stays_within_the_wheel_limit() -> None:
    rng = np.random.default_rng(12)
    poses = np.vstack((np.zeros(30), np.zeros(30), rng.uniform(-np.pi, np.pi, 30)))
    dxi = 0.1 * np.vstack((np.cos(rng.uniform(0, 6.3, 30)), np.sin(rng.uniform(0, 6.3, 30))))
    si_to_uni_dyn, _ = create_pmpc_si_to_uni_mapping(max_l_rate=None)
    robot = nidmpc.RobotProfile.gritsbot_x()
    for _ in range(5):
        dxu = si_to_uni_dyn(dxi, poses)
        wheels = nidmpc.unicycle_to_wheels(dxu.T, robot)
        nid_only = nidmpc.unicycle_to_wheels(nid_formula(dxi, poses, si_to_uni_dyn.l).T, robot)
        # Never worse than the plain NID at the chosen l, and within the limit where that is.
        over = np.max(np.abs(wheels), axis=1)
        assert np.all(
            over <= np.maximum(np.max(np.abs(nid_only), axis=1), robot.wheel_speed_limit) + 1e-9
        )


def test_pmpc_fixes_the_number_of_robots() -> None:
    poses, dxi = random_case(3, seed=13)
    si_to_uni_dyn, uni_to_si_states = create_pmpc_si_to_uni_mapping()
    uni_to_si_states(poses)
    with pytest.raises(ValueError, match="set up for 3"):
        si_to_uni_dyn(dxi[:, :2], poses[:, :2])


def test_pmpc_settings_are_checked() -> None:
    with pytest.raises(ValueError, match="beta"):
        create_pmpc_si_to_uni_mapping(beta=1.0)
    with pytest.raises(ValueError, match="l_bounds"):
        create_pmpc_si_to_uni_mapping(l_bounds=(0.1, 0.01))
    with pytest.raises(ValueError, match="initial_l"):
        create_pmpc_si_to_uni_mapping(initial_l=0.5)
    with pytest.raises(TypeError, match="unknown PMPC settings"):
        create_pmpc_si_to_uni_mapping(projection_distance=0.05)


class PerCallRebuild:
    """Mixin: the mapping's solve written out plainly, new problems (one ``line_reference`` per
    robot) and a new ``FleetSolver`` on one thread every call."""

    def _solve(self: Any, x: np.ndarray, u: np.ndarray, rows: np.ndarray, cold: bool) -> None:
        if rows.size == 0:
            return
        points = poses_points(x, self._l)
        problems = [
            nidmpc.TrackingProblem(
                self.robot,
                beta=self.settings.beta,
                horizon_weight=self.settings.horizon_weight,
                gain=1e-9,
                reference=tr.line_reference(points[:, i], u[:, i]),
            )
            for i in rows
        ]
        fleet = nidmpc.FleetSolver(
            problems,
            self._cold if cold else self._online,
            backend=self.settings.backend,
            rk4_steps=self.settings.rk4_steps,
        )
        start = self.initial_l(cold)[rows]
        result = fleet.solve(np.ascontiguousarray(x[:, rows].T), 0.0, start, self._dt[rows])
        self.record(rows, result)


def poses_points(x: np.ndarray, l: np.ndarray) -> np.ndarray:
    """NID points (2, N), as the mapping computed them."""
    points: np.ndarray = nid_points(x.T, l).T
    return points


@pytest.mark.parametrize(
    ("factory", "options"),
    [
        ("classic", {}),
        ("classic", {"threads": 1, "iterations_per_tick": 2, "min_speed": 0.02}),
        ("classic", {"threads": 2, "max_l_rate": None, "compensate": False}),
        ("rps2.1", {}),
    ],
)
def test_pmpc_mapping_equals_a_per_call_rebuild_bit_for_bit(
    factory: str, options: dict[str, Any]
) -> None:
    """A long random run: the mapping's one fleet gives exactly the commands, l, dt and last
    results of new problems and a new solver every call, with robots stopping and starting (so
    that cold and warm robots are solved in one call) and commands over the wheel limit."""
    from nidmpc.robotarium.utilities import transformations as rps21

    n, calls = 12, 120
    make = (
        rps21.create_pmpc_si_to_uni_mapping
        if factory == "rps2.1"
        else create_pmpc_si_to_uni_mapping
    )
    new, _ = make(**options)
    old, _ = make(**options)
    base = type(old.mapping)
    old.mapping.__class__ = type("Rebuilt", (PerCallRebuild, base), {})
    rng = np.random.default_rng(31)
    poses = np.vstack(
        (rng.uniform(-1.5, 1.5, n), rng.uniform(-1.0, 1.0, n), rng.uniform(-np.pi, np.pi, n))
    )
    heading = rng.uniform(-np.pi, np.pi, n)
    both = 0
    for k in range(calls):
        heading = heading + rng.normal(0.0, 0.4, n)
        speed = rng.choice([0.0, 0.01, 0.15, 0.15, 0.15, 0.4], n)
        if k < 5:
            speed[: n // 2] = 0.0  # half the robots start later: cold among warm ones
        dxi = speed * np.vstack((np.cos(heading), np.sin(heading)))
        moving = np.hypot(dxi[0], dxi[1]) > new.mapping.settings.min_speed
        solved = new.mapping._solved if k else np.zeros(n, dtype=bool)
        both += int(np.any(moving & solved) and np.any(moving & ~solved))
        dxu = new(dxi, poses)
        expected = old(dxi, poses)
        np.testing.assert_array_equal(dxu, expected)
        a, b = new.mapping, old.mapping
        for name in ("l", "dt", "optimal_l", "last_active"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
        assert (a.failures, a.failed_solves) == (b.failures, b.failed_solves)
        if b.last_result is None:
            assert a.last_result is None
        else:
            for name in ("l", "dt", "status", "iterations", "sweeps", "cost"):
                np.testing.assert_array_equal(
                    getattr(a.last_result, name), getattr(b.last_result, name), err_msg=name
                )
        poses = poses + 0.033 * np.vstack(
            (dxu[0] * np.cos(poses[2]), dxu[0] * np.sin(poses[2]), dxu[1])
        )
    assert new.mapping.calls == calls
    assert both > 0  # some calls solved cold robots beside warm ones


def test_pmpc_threads_setting_is_checked() -> None:
    for bad in (-1, 1.5, True):
        with pytest.raises(ValueError, match="threads"):
            tr.PmpcSettings(threads=bad)  # type: ignore[arg-type]


def test_the_mappings_nid_helpers_are_the_controllers_maps_bit_for_bit() -> None:
    """The PMPC mapping calls the compiled maps directly; the values are those of
    nidmpc.control.base's nid_points and nid_to_unicycle exactly."""
    poses, dxi = random_case(50, seed=41)
    per_robot = np.random.default_rng(42).uniform(0.01, 0.1, 50)
    for l in (0.05, per_robot):
        np.testing.assert_array_equal(tr._nid_points(poses, l), nid_points(poses.T, l).T)
        v, w = nid_to_unicycle(poses.T, dxi.T, l)
        dxu = tr.nid_si_to_uni(dxi, poses, l)
        np.testing.assert_array_equal(dxu, np.vstack((v, w)))
        assert dxu.flags.c_contiguous and dxu.flags.writeable
