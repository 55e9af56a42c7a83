"""Controllers (nidmpc.control): the tracker, go-to-pose, single integrators, groups."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import nidmpc
from conftest import simulate
from nidmpc.control import (
    ControllerGroups,
    GoToPose,
    ReferenceTracker,
    SingleIntegratorController,
    consensus,
)
from nidmpc.loop import (
    LoopSettings,
    read_log,
)

ROBOT = nidmpc.RobotProfile.gritsbot()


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
    tracker = ReferenceTracker(ROBOT, refs, mode="pmpc_paper")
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


@pytest.mark.timeout(30)
def test_a_robot_whose_solver_fails_gets_no_input_and_the_others_run_as_without_it() -> None:
    """Robot 1 reported 999 m away: its RK4 sweep overflows. It gets NaN (v, w) (the loop stops
    it) while robots 0 and 2, before and after it in the fleet's order, get exactly what they
    get in a fleet where robot 1 is fine; once its pose is sane again it is served again."""
    robot = nidmpc.RobotProfile.gritsbot_x()
    refs = [nidmpc.EllipseReference(phase=2 * math.pi * i / 3) for i in range(3)]

    def nominal(t: float) -> np.ndarray:
        rows = []
        for ref in refs:
            r, rdot = ref(t)
            rows.append([r[0], r[1], math.atan2(rdot[1], rdot[0])])
        return np.array(rows)

    trackers = [
        ReferenceTracker(robot, refs, mode="pmpc_paper", l_bounds=(0.01, 0.05)) for _ in range(2)
    ]
    for tracker in trackers:
        tracker.start(nominal(0.0), 0.0)
    active = np.ones(3, dtype=bool)
    failed = []
    for k in range(1, 40):
        t = k * 0.033
        bad = nominal(t)
        if 10 <= k < 25:
            bad[1] = (999.0, 999.0, 0.0)
        out = trackers[0].compute(bad, t, active)
        same = trackers[1].compute(nominal(t), t, active)
        failed.append(bool(np.isnan(out.v[1])))
        assert np.isnan(out.v[1]) == np.isnan(out.w[1])
        for i in (0, 2):
            assert (out.v[i], out.w[i], out.l[i]) == (same.v[i], same.w[i], same.l[i])
    assert sum(failed[9:24]) >= 10 and not any(failed[:9]) and not any(failed[26:])
    assert trackers[0].failure(1).startswith("integration_failed: RK4 sweep produced a non-finite")
    assert trackers[0].failure(0) == trackers[0].failure(2) == ""
