"""Bad input raises ValueError naming what was wrong; failed integrations raise IntegrationError."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest

import nidmpc

POSE = np.array([0.4, 0.0, math.pi / 2])


@pytest.fixture
def solver() -> nidmpc.Solver:
    return nidmpc.Solver(nidmpc.TrackingProblem(nidmpc.RobotProfile.gritsbot()))


@pytest.mark.parametrize(
    ("x0", "t0", "l", "dt", "match"),
    [
        (POSE, 0.0, 0.0, 1.0, r"l = 0: expected a finite number > 0"),
        (POSE, 0.0, -0.2, 1.0, r"l = -0.2"),
        (POSE, 0.0, 0.1, 0.0, r"dt = 0: expected a finite number > 0"),
        (POSE, 0.0, 0.1, -1.0, r"dt = -1"),
        (np.array([np.nan, 0, 0]), 0.0, 0.1, 1.0, r"x0 = \[nan"),
        (POSE, math.inf, 0.1, 1.0, r"t0 = inf"),
        (POSE, 0.0, math.nan, 1.0, r"p = \[nan\]"),
        (POSE, 0.0, 0.1, math.nan, r"dt = nan"),
        (np.zeros(4), 0.0, 0.1, 1.0, r"size of x0 = 4: expected 3"),
        (POSE, 0.0, [0.1, 0.2], 1.0, r"size of p = 2: expected 1"),
    ],
)
def test_sweep_arguments_are_checked(
    solver: nidmpc.Solver, x0: np.ndarray, t0: float, l: object, dt: float, match: str
) -> None:
    with pytest.raises(ValueError, match=match):
        solver.evaluate(x0, t0, l, dt)


def test_solver_settings_are_checked() -> None:
    with pytest.raises(ValueError, match="p_lower, p_upper"):
        nidmpc.SolverSettings(p_lower=[0.6], p_upper=[0.5])
    with pytest.raises(ValueError, match="dt_upper"):
        nidmpc.SolverSettings(dt_lower=1.0, dt_upper=0.5)
    with pytest.raises(ValueError, match="dt_lower"):
        nidmpc.SolverSettings(dt_lower=0.0)
    with pytest.raises(ValueError, match="gamma_p"):
        nidmpc.SolverSettings(gamma_p=-1.0)
    problem = nidmpc.TrackingProblem()
    with pytest.raises(ValueError, match="size of p_lower = 2: expected 0 \\(unbounded\\) or 1"):
        nidmpc.Solver(problem, nidmpc.SolverSettings(p_lower=[0.1, 0.1], p_upper=[1.0, 1.0]))
    with pytest.raises(ValueError, match="backend = 'euler'"):
        nidmpc.Solver(problem, backend="euler")
    with pytest.raises(ValueError, match="steps = 0"):
        nidmpc.Solver(problem, backend="rk4", rk4_steps=0)
    with pytest.raises(ValueError, match="rtol"):
        nidmpc.Solver(problem, rtol=0.0)
    with pytest.raises(ValueError, match="dt0"):
        nidmpc.Solver(problem).solve(POSE, 0.0, 0.1, -1.0)


def test_profiles_weights_and_maps_are_checked() -> None:
    with pytest.raises(ValueError, match="wheel_radius"):
        nidmpc.RobotProfile(wheel_radius=0.0, base_length=0.1, max_speed=0.1, wheel_speed_limit=1)
    with pytest.raises(ValueError, match="beta"):
        nidmpc.TrackingProblem(beta=1.0)
    with pytest.raises(ValueError, match="reference"):
        nidmpc.TrackingProblem(reference=3)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="alpha"):
        nidmpc.optimal_static_l(0.0, nidmpc.RobotProfile.gritsbot())
    with pytest.raises(ValueError, match=r"shape of poses = \(2, 2\)"):
        nidmpc.nid_point(np.zeros((2, 2)), 0.1)
    with pytest.raises(ValueError, match="poses has a non-finite entry"):
        nidmpc.nid_point(np.array([0.0, np.inf, 0.0]), 0.1)
    with pytest.raises(ValueError, match="l = 0"):
        nidmpc.si_to_unicycle(POSE, np.zeros(2), 0.0)
    with pytest.raises(ValueError, match="u_si"):
        nidmpc.si_to_unicycle(np.zeros((3, 3)), np.zeros((2, 2)), 0.1)
    with pytest.raises(ValueError, match="limit"):
        nidmpc.saturate_scaled(np.zeros(2), 0.0)
    with pytest.raises(ValueError, match="wheels"):
        nidmpc.saturate_clipped(np.array(["a", "b"]), 1.0)


def test_cvodes_failure_raises_integration_error() -> None:
    solver = nidmpc.Solver(nidmpc.TrackingProblem(), backend="cvodes", max_steps=2)
    assert issubclass(nidmpc.IntegrationError, RuntimeError)
    with pytest.raises(nidmpc.IntegrationError, match="CV_TOO_MUCH_WORK"):
        solver.evaluate(POSE, 0.0, 0.1, 4.0)


@pytest.mark.parametrize("backend", ["cvodes", "rk4"])
def test_errors_raised_in_python_callbacks_reach_the_caller(backend: str) -> None:
    calls = {"n": 0}

    def reference(t: float) -> tuple[np.ndarray, np.ndarray]:
        calls["n"] += 1
        if calls["n"] > 5:
            raise KeyError("reference table exhausted")
        return np.zeros(2), np.zeros(2)

    solver = nidmpc.Solver(nidmpc.TrackingProblem(reference=reference), backend=backend)
    with pytest.raises(KeyError, match="reference table exhausted"):
        solver.evaluate(POSE, 0.0, 0.1, 1.0)


def test_wrong_callback_shapes_name_the_callback() -> None:
    problem = nidmpc.TrackingProblem(reference=lambda t: (np.zeros(3), np.zeros(2)))
    with pytest.raises(ValueError, match=r"reference\(t\)\[0\] \(r\) returned shape \(3,\)"):
        nidmpc.Solver(problem, backend="rk4").evaluate(POSE, 0.0, 0.1, 1.0)
    with pytest.raises(ValueError, match="expected \\(r, rdot\\)"):
        nidmpc.Solver(
            nidmpc.TrackingProblem(reference=lambda t: np.zeros(2)), backend="rk4"
        ).evaluate(POSE, 0.0, 0.1, 1.0)
    with pytest.raises(TypeError, match=r"missing callback\(s\) dynamics, running_cost"):
        nidmpc.Problem(
            1,
            1,
            dynamics=None,
            running_cost=None,
            horizon_cost=None,
            df_dx=None,
            df_dp=None,
            dcost_dx=None,
            dcost_dp=None,
            horizon_cost_derivative=None,
        )


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: nidmpc.rotation_l(math.nan, 0.1), r"theta = nan: expected a finite number"),
        (lambda: nidmpc.rotation_l(0.1, math.nan), r"l = nan: expected a finite number > 0"),
        (lambda: nidmpc.rotation_l(0.1, 0.0), r"l = 0: expected a finite number > 0"),
        (lambda: nidmpc.rotation_l(0.1, -1.0), r"l = -1: expected a finite number > 0"),
        (lambda: nidmpc.rotation_l_inverse(math.nan, 0.1), r"theta = nan"),
        (lambda: nidmpc.rotation_l_inverse(0.0, 1e-320), r"rotation_l_inverse: theta = 0 and l"),
        (lambda: nidmpc.EllipseReference()(math.nan), r"t = nan: expected a finite number"),
        (
            lambda: nidmpc.nid_point(np.array([1e308, 1e308, 0.5]), 1e308),
            r"nid_point: poses = \[1e\+308, 1e\+308, 0.5\] and l = 1e\+308 give a non-finite",
        ),
        (
            lambda: nidmpc.si_to_unicycle(np.array([[0, 0, 0.5]]), np.array([[1e308, 1e308]]), 0.1),
            r"si_to_unicycle: poses\[0\] = \[0, 0, 0.5\], l = 0.1\d* and u_si\[0\] = \[1e\+308",
        ),
        (
            lambda: nidmpc.unicycle_to_wheels(
                np.array([1e308, -1e308]), nidmpc.RobotProfile.gritsbot()
            ),
            r"unicycle_to_wheels: u_x = \[1e\+308, -1e\+308\] give a non-finite result",
        ),
        (
            lambda: nidmpc.wheels_to_unicycle(
                np.array([1e308, -1e308]), nidmpc.RobotProfile.gritsbot_x()
            ),
            r"wheels_to_unicycle: wheels = \[1e\+308, -1e\+308\] give a non-finite result",
        ),
    ],
)
def test_maps_never_return_nan_or_inf(call: Callable[[], object], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        call()


@pytest.mark.parametrize("backend", ["cvodes", "rk4"])
def test_complex_and_bool_states_are_refused_by_name(backend: str) -> None:
    solver = nidmpc.Solver(nidmpc.TrackingProblem(), backend=backend)
    x0 = POSE + 1j
    with pytest.raises(ValueError, match=r"x0: expected real numbers, got complex values"):
        solver.evaluate(x0, 0.0, 0.1, 1.0)
    with pytest.raises(ValueError, match=r"x0: expected real numbers, got complex"):
        solver.evaluate_cost(x0, 0.0, 0.1, 1.0)
    with pytest.raises(ValueError, match=r"x0: expected real numbers, got complex"):
        solver.solve(x0, 0.0, 0.1, 1.0)
    with pytest.raises(ValueError, match=r"x0: expected real numbers, got bool"):
        solver.solve(np.array([True, False, True]), 0.0, 0.1, 1.0)
    solver.solve(POSE, 0.0, 0.1, 1.0)
    with pytest.raises(ValueError, match=r"x0: expected real numbers, got complex"):
        solver.step(x0, 0.1)
    with pytest.raises(ValueError, match=r"x0: expected real numbers, got complex"):
        solver.solve_from(solver, x0, 0.1)
    with pytest.raises(ValueError, match=r"p: expected real numbers, got complex"):
        solver.evaluate(POSE, 0.0, 0.1 + 0j, 1.0)
    with pytest.raises(ValueError, match=r"shape of x0 = \(3, 1\)"):
        solver.evaluate(POSE.reshape(3, 1), 0.0, 0.1, 1.0)
    problem = nidmpc.TrackingProblem()
    with pytest.raises(ValueError, match=r"x: expected real numbers, got complex"):
        problem.dynamics(x0, 0.1, 0.0)
    with pytest.raises(ValueError, match=r"poses: expected real numbers, got complex"):
        problem.control(x0, 0.1, 0.0)
    with pytest.raises(ValueError, match=r"poses: expected real numbers, got complex"):
        nidmpc.nid_point(x0, 0.1)
    fleet = nidmpc.FleetSolver(problem, count=2, backend=backend)
    with pytest.raises(ValueError, match=r"poses: expected real numbers, got complex"):
        fleet.solve(np.array([x0, x0]), 0.0)


def test_fleet_arguments_name_the_rule() -> None:
    problem = nidmpc.TrackingProblem()
    fleet = nidmpc.FleetSolver(problem, count=3)
    poses = np.array([POSE, POSE, POSE])
    fleet.solve(poses, 0.0)
    for active, match in [
        (["yes", "no", "x"], r"active has dtype <U3: expected a bool array of shape \(3,\)"),
        ([2, 0, 1], r"active has dtype int64: expected a bool array of shape \(3,\)"),
        ([True, False], r"shape of active = \(2,\): expected a bool array of shape \(3,\)"),
    ]:
        with pytest.raises(ValueError, match=match):
            fleet.step(poses, 0.033, active=active)
    assert list(fleet.step(poses, 0.033, active=[True, False, True]).updated) == [True, False, True]
    assert fleet.problem(2) is problem
    with pytest.raises(IndexError, match=r"index = 5: expected 0 <= index < 3 \(the number of"):
        fleet.problem(5)
    with pytest.raises(IndexError, match=r"index = -1"):
        fleet.problem(-1)
    python_problem = nidmpc.Problem(
        1,
        1,
        dynamics=lambda x, p, t: -x,
        running_cost=lambda x, p, t: 0.0,
        horizon_cost=lambda dt: 0.0,
        df_dx=lambda x, p, t: -np.eye(1),
        df_dp=lambda x, p, t: np.zeros((1, 1)),
        dcost_dx=lambda x, p, t: np.zeros(1),
        dcost_dp=lambda x, p, t: np.zeros(1),
        horizon_cost_derivative=lambda dt: 0.0,
    )
    with pytest.raises(
        ValueError, match=r"FleetSolver takes TrackingProblems or CompiledProblems .* got Problem"
    ):
        nidmpc.FleetSolver(python_problem, count=2)  # type: ignore[arg-type]
    with pytest.raises(
        ValueError, match=r"FleetSolver takes TrackingProblems or CompiledProblems, got an entry"
    ):
        nidmpc.FleetSolver([problem, python_problem])  # type: ignore[list-item]
