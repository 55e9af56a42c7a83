"""Against the Robotarium Python simulator itself (``rps``), when it is installed.

``pip install robotarium-python-simulator`` gives rps 0.0.0 (2020), which ships no example
scripts; the script below is a classic rps go-to-point with barrier certificates, written with
rps's own Robotarium, controller and barrier certificate, and only the si-to-unicycle
mapping swapped for nidmpc's. Skipped when rps (or its cvxopt) is absent; nidmpc does not
depend on it.
"""

from __future__ import annotations

import numpy as np
import pytest

rps_transformations = pytest.importorskip("rps.utilities.transformations")
pytest.importorskip("cvxopt")
import matplotlib  # noqa: E402

matplotlib.use("Agg")

from rps import robotarium as rps_robotarium  # noqa: E402
from rps.utilities import barrier_certificates, controllers  # noqa: E402

from nidmpc import robotarium as ours  # noqa: E402


def random_case(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    poses = np.vstack((rng.uniform(-1.5, 1.5, n), rng.uniform(-0.9, 0.9, n), rng.uniform(-4, 4, n)))
    return poses, rng.uniform(-0.2, 0.2, (2, n))


def test_our_factories_equal_rps_on_random_inputs() -> None:
    poses, dxi = random_case(50, seed=1)
    for l in (0.05, 0.03, 0.12):
        theirs = rps_transformations.create_si_to_uni_mapping(projection_distance=l)
        mine = ours.create_si_to_uni_mapping(projection_distance=l)
        np.testing.assert_allclose(mine[0](dxi, poses), theirs[0](dxi, poses), atol=1e-12)
        np.testing.assert_allclose(mine[1](poses), theirs[1](poses), atol=1e-14)
        dxu = mine[0](dxi, poses)
        np.testing.assert_allclose(
            ours.create_uni_to_si_dynamics(l)(dxu, poses),
            rps_transformations.create_uni_to_si_dynamics(l)(dxu, poses),
            atol=1e-12,
        )
    for gain, limit in ((1.0, np.pi), (0.8, 2.0)):
        np.testing.assert_allclose(
            ours.create_si_to_uni_dynamics(gain, limit)(dxi, poses),
            rps_transformations.create_si_to_uni_dynamics(gain, limit)(dxi, poses),
            atol=1e-12,
        )


def test_our_robotarium_steps_like_rps_within_the_limits() -> None:
    start, _ = random_case(4, seed=2)
    theirs = rps_robotarium.Robotarium(
        number_of_robots=4,
        show_figure=False,
        sim_in_real_time=False,
        initial_conditions=start.copy(),
    )
    mine = ours.ClassicRobotarium(
        number_of_robots=4, show_figure=False, initial_conditions=start.copy()
    )
    rng = np.random.default_rng(3)
    for _ in range(100):
        np.testing.assert_allclose(mine.get_poses(), theirs.get_poses(), atol=1e-12)
        # rps 0.0.0 clamps v and w instead of clipping wheels: compare inside both limits.
        dxu = np.vstack((rng.uniform(-0.1, 0.1, 4), rng.uniform(-1.5, 1.5, 4)))
        theirs.set_velocities(np.arange(4), dxu.copy())
        mine.set_velocities(np.arange(4), dxu)
        theirs.step()
        mine.step()


@pytest.mark.timeout(120)
@pytest.mark.parametrize("mapping", ["fixed", "pmpc"])
def test_rps_go_to_point_script_runs_with_our_mapping(mapping: str) -> None:
    N = 5
    initial_conditions = np.array(
        [[-1.0, -0.5, 0.0, 0.5, 1.0], [0.6, -0.6, 0.6, -0.6, 0.6], [0.0, 3.0, -1.5, 1.5, 2.5]]
    )
    r = rps_robotarium.Robotarium(
        number_of_robots=N,
        show_figure=False,
        sim_in_real_time=False,
        initial_conditions=initial_conditions,
    )
    goal_points = np.array([[1.0, 0.5, 0.0, -0.5, -1.0], [-0.5, 0.5, -0.5, 0.5, -0.5]])

    # --- the only change to the rps script: where the mapping comes from ---
    if mapping == "fixed":
        si_to_uni_dyn, uni_to_si_states = ours.create_si_to_uni_mapping()
    else:
        si_to_uni_dyn, uni_to_si_states = ours.create_pmpc_si_to_uni_mapping()
    # ------------------------------------------------------------------------
    si_barrier_cert = (
        barrier_certificates.create_single_integrator_barrier_certificate_with_boundary()
    )
    single_integrator_position_controller = controllers.create_si_position_controller()

    x = r.get_poses()
    x_si = uni_to_si_states(x)
    r.step()
    steps = 0
    # rps 0.0.0's at_position raises NameError (rps issue #15): use nidmpc's.
    while np.size(ours.at_position(x_si, goal_points, position_error=0.05)) != N:
        x = r.get_poses()
        x_si = uni_to_si_states(x)
        dxi = single_integrator_position_controller(x_si, goal_points[:2][:])
        dxi = si_barrier_cert(dxi, x_si)
        dxu = si_to_uni_dyn(dxi, x)
        r.set_velocities(np.arange(N), dxu)
        r.step()
        steps += 1
        assert steps < 1500, "did not reach the goals"
    r.call_at_scripts_end()
    errors = r._errors
    assert "collision" not in errors
    if mapping == "pmpc":
        assert np.all(si_to_uni_dyn.l <= 0.1 + 1e-12)
