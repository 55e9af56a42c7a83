"""The compiled core seen from Python: results equal the C++ golden values, every binding works."""

from __future__ import annotations

import math
import re
import threading
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

import nidmpc

POSE_A = np.array([0.4, 0.0, math.pi / 2])
POSE_B = np.zeros(3)
# Golden values from an independent implementation: (pose, l, dt, dJ/dl, dJ/ddt).
GOLDEN = [
    (POSE_A, 0.1, 1.0, -0.424798, -0.932008),
    (POSE_A, 0.5, 4.0, -0.147119, -0.028233),
    (POSE_B, 0.1, 1.0, -3.114080, -0.728539),
    (POSE_B, 0.5, 4.0, -0.818730, +0.003460),
]


def paper_settings(**kwargs: object) -> nidmpc.SolverSettings:
    options: dict[str, object] = {
        "p_lower": [0.01],
        "p_upper": [0.5],
        "dt_lower": 0.05,
        "dt_upper": 5.0,
    }
    options.update(kwargs)
    return nidmpc.SolverSettings(**options)  # type: ignore[arg-type]


@pytest.fixture
def problem() -> nidmpc.TrackingProblem:
    return nidmpc.TrackingProblem(nidmpc.RobotProfile.gritsbot(), beta=0.01)


def _keeps_running_during(solve: Callable[[], object]) -> None:
    """Run ``solve`` on another thread and check that this thread kept running meanwhile (the
    GIL released): it counts its 1 ms sleeps while the solve lasts at least 0.1 s."""
    done = threading.Event()

    def work() -> None:
        solve()
        done.set()

    thread = threading.Thread(target=work)
    started = time.perf_counter()
    thread.start()
    ticks = 0
    while not done.is_set():
        ticks += 1
        time.sleep(0.001)
    thread.join()
    elapsed = time.perf_counter() - started
    assert elapsed > 0.1  # the solve is long enough to measure
    assert ticks > 0.3 * elapsed / 0.001 * 0.1  # this thread kept running during the solve


@pytest.mark.parametrize(
    ("backend", "options"),
    [("cvodes", {"rtol": 1e-11, "atol": 1e-13}), ("rk4", {"rk4_steps": 2000})],
)
@pytest.mark.parametrize(("pose", "l", "dt", "grad_l", "grad_dt"), GOLDEN)
def test_gradients_equal_the_golden_values(
    problem: nidmpc.TrackingProblem,
    backend: str,
    options: dict[str, float],
    pose: np.ndarray,
    l: float,
    dt: float,
    grad_l: float,
    grad_dt: float,
) -> None:
    solver = nidmpc.Solver(problem, backend=backend, **options)  # type: ignore[arg-type]
    result = solver.evaluate(pose, 0.0, l, dt)
    assert result.grad_p.shape == (1,)
    assert result.grad_p[0] == pytest.approx(grad_l, abs=1e-6)
    assert result.grad_dt == pytest.approx(grad_dt, abs=1e-6)
    assert solver.evaluate_cost(pose, 0.0, l, dt) == pytest.approx(result.cost, rel=1e-9)


def test_solver_finds_the_bounded_optimum(problem: nidmpc.TrackingProblem) -> None:
    solver = nidmpc.Solver(problem, paper_settings(tolerance=1e-8))
    result = solver.solve(POSE_A, 0.0, 0.078, 1.0)
    assert result.status == nidmpc.SolverStatus.converged
    assert result.converged
    assert result.p[0] == 0.5
    assert list(result.active) == [1, 0]
    assert result.dt == pytest.approx(4.769, abs=1e-3)
    assert result.cost == pytest.approx(0.29959, abs=1e-5)


def test_algorithm_one_needs_far_more_sweeps_than_bfgs(problem: nidmpc.TrackingProblem) -> None:
    gd = nidmpc.Solver(
        problem,
        paper_settings(
            method=nidmpc.SolverMethod.gradient_descent, tolerance=1e-4, max_iterations=100000
        ),
        backend="rk4",
    )
    bfgs = nidmpc.Solver(problem, paper_settings(tolerance=1e-4), backend="rk4")
    a = gd.solve(POSE_A, 0.0, 0.078, 1.0)
    b = bfgs.solve(POSE_A, 0.0, 0.078, 1.0)
    assert a.converged and b.converged
    assert a.cost == pytest.approx(b.cost, abs=1e-6)
    assert a.sweeps > 50 * b.sweeps


def test_online_step_warm_starts_and_takes_one_sweep(problem: nidmpc.TrackingProblem) -> None:
    solver = nidmpc.Solver(
        problem, paper_settings(method=nidmpc.SolverMethod.gradient_descent), backend="rk4"
    )
    assert not solver.has_solution
    with pytest.raises(RuntimeError, match="previous solution"):
        solver.step(POSE_A, 0.0)
    first = solver.solve(POSE_A, 0.0, 0.078, 1.0)
    tick = solver.step(POSE_A + np.array([0.0, 0.001, 0.0]), 0.033, max_iterations=1)
    assert tick.sweeps == 1
    assert tick.iterations == 1
    assert abs(tick.p[0] - first.p[0]) < 0.01
    solver.reset()
    assert not solver.has_solution


def numpy_tracking_problem(beta: float = 0.01) -> nidmpc.Problem:
    """The paper's problem written in NumPy with hand derivatives: an independent Python copy."""
    k2 = (1 - beta) * (0.03 / 0.005) ** 2

    def parts(x: np.ndarray, p: np.ndarray, t: float) -> tuple[float, ...]:
        c, s = math.cos(x[2]), math.sin(x[2])
        e1 = 0.4 * math.cos(t / 10) - 0.04 * math.sin(t / 10) - x[0]
        e2 = 0.2 * math.sin(t / 10) + 0.02 * math.cos(t / 10) - x[1]
        rho, sigma = c * e1 + s * e2, -s * e1 + c * e2
        return c, s, rho, sigma, rho - p[0], sigma / p[0]

    def dynamics(x: np.ndarray, p: np.ndarray, t: float) -> np.ndarray:
        c, s, _, _, v, w = parts(x, p, t)
        return np.array([v * c, v * s, w])

    def running_cost(x: np.ndarray, p: np.ndarray, t: float) -> float:
        w = parts(x, p, t)[5]
        return k2 * w * w + beta * p[0] ** 2

    def dw(x: np.ndarray, p: np.ndarray, t: float) -> tuple[np.ndarray, float]:
        c, s, rho, sigma, _, _ = parts(x, p, t)
        return np.array([s, -c, -rho]) / p[0], -sigma / p[0] ** 2

    def df_dx(x: np.ndarray, p: np.ndarray, t: float) -> np.ndarray:
        c, s, _, sigma, v, _ = parts(x, p, t)
        dv = np.array([-c, -s, sigma])
        return np.array([dv * c + [0, 0, -v * s], dv * s + [0, 0, v * c], dw(x, p, t)[0]])

    def df_dp(x: np.ndarray, p: np.ndarray, t: float) -> np.ndarray:
        c, s = parts(x, p, t)[:2]
        return np.array([[-c], [-s], [dw(x, p, t)[1]]])

    def dcost_dx(x: np.ndarray, p: np.ndarray, t: float) -> np.ndarray:
        return 2 * k2 * parts(x, p, t)[5] * dw(x, p, t)[0]

    def dcost_dp(x: np.ndarray, p: np.ndarray, t: float) -> np.ndarray:
        return np.array([2 * k2 * parts(x, p, t)[5] * dw(x, p, t)[1] + 2 * beta * p[0]])

    def check(p: np.ndarray) -> None:
        if not p[0] > 0:
            raise ValueError(f"l = {p[0]}: expected > 0")

    return nidmpc.Problem(
        3,
        1,
        dynamics=dynamics,
        running_cost=running_cost,
        horizon_cost=lambda dt: 1.0 / dt,
        df_dx=df_dx,
        df_dp=df_dp,
        dcost_dx=dcost_dx,
        dcost_dp=dcost_dp,
        horizon_cost_derivative=lambda dt: -1.0 / dt**2,
        check_parameters=check,
    )


@pytest.mark.parametrize("backend", ["cvodes", "rk4"])
def test_python_defined_problem_gives_the_built_in_gradient(
    problem: nidmpc.TrackingProblem, backend: str
) -> None:
    built_in = nidmpc.Solver(problem, backend=backend, rtol=1e-10, atol=1e-12, rk4_steps=40)
    scripted = nidmpc.Solver(
        numpy_tracking_problem(), backend=backend, rtol=1e-10, atol=1e-12, rk4_steps=40
    )
    for pose, l, dt, _, _ in GOLDEN[:3]:
        a = built_in.evaluate(pose, 0.0, l, dt)
        b = scripted.evaluate(pose, 0.0, [l], dt)
        assert b.cost == pytest.approx(a.cost, rel=1e-8)
        assert b.grad_p[0] == pytest.approx(a.grad_p[0], rel=1e-6)
        # RK4's exact dt gradient uses ∂t f, taken by differences for the Python problem.
        assert b.grad_dt == pytest.approx(a.grad_dt, rel=1e-5)
    solved = nidmpc.Solver(
        numpy_tracking_problem(), paper_settings(tolerance=1e-6), backend=backend
    ).solve(POSE_A, 0.0, [0.078], 1.0)
    assert solved.converged
    assert solved.p[0] == 0.5
    assert solved.dt == pytest.approx(4.769, abs=2e-2)


def test_callable_reference_equals_the_built_in_ellipse() -> None:
    ellipse = nidmpc.EllipseReference(a=0.3, b=0.25, omega=0.2, phase=0.5, center_x=0.1)

    def reference(t: float) -> tuple[np.ndarray, np.ndarray]:
        return ellipse(t)

    robot = nidmpc.RobotProfile.gritsbot_x()
    a = nidmpc.Solver(nidmpc.TrackingProblem(robot, reference=ellipse), backend="rk4")
    b = nidmpc.Solver(nidmpc.TrackingProblem(robot, reference=reference), backend="rk4")
    ra, rb = a.evaluate(POSE_B, 1.0, 0.1, 2.0), b.evaluate(POSE_B, 1.0, 0.1, 2.0)
    assert rb.cost == pytest.approx(ra.cost, rel=1e-12)
    assert rb.grad_p[0] == pytest.approx(ra.grad_p[0], rel=1e-10)
    assert rb.grad_dt == pytest.approx(ra.grad_dt, rel=1e-6)  # r̈ by differences
    r, rdot = nidmpc.TrackingProblem(robot, reference=ellipse).reference_at(2.0)
    np.testing.assert_allclose(r, ellipse(2.0)[0])
    np.testing.assert_allclose(rdot, ellipse(2.0)[1])


def test_fleet_batch_equals_single_calls(problem: nidmpc.TrackingProblem) -> None:
    rng = np.random.default_rng(7)
    n = 100
    poses = np.column_stack(
        [rng.uniform(-0.5, 0.5, n), rng.uniform(-0.3, 0.3, n), rng.uniform(-3, 3, n)]
    )
    settings = paper_settings(method=nidmpc.SolverMethod.gradient_descent, max_iterations=200)
    fleet = nidmpc.FleetSolver(problem, settings, count=n, backend="rk4")
    assert len(fleet) == n
    first = fleet.solve(poses, 0.0, l0=0.078, dt0=1.0)
    moved = poses + np.array([0.001, 0.0, 0.01])
    tick = fleet.step(moved, 0.033, max_iterations=1)
    for i in range(n):
        single = nidmpc.Solver(problem, settings, backend="rk4")
        s0 = single.solve(poses[i], 0.0, 0.078, 1.0)
        s1 = single.step(moved[i], 0.033, 1)
        assert first.l[i] == s0.p[0] and first.dt[i] == s0.dt
        assert tick.l[i] == s1.p[0] and tick.dt[i] == s1.dt
        assert tick.cost[i] == s1.cost and tick.sweeps[i] == s1.sweeps
        v, w = problem.control(moved[i], s1.p[0], 0.033)
        assert tick.v[i] == pytest.approx(v, rel=1e-14, abs=1e-15)
        assert tick.w[i] == pytest.approx(w, rel=1e-14, abs=1e-15)
    assert tick.updated.all()


def test_fleet_skips_inactive_robots(problem: nidmpc.TrackingProblem) -> None:
    fleet = nidmpc.FleetSolver(
        [problem, nidmpc.TrackingProblem(reference=nidmpc.EllipseReference(phase=1.0))],
        paper_settings(),
    )
    poses = np.array([POSE_A, POSE_B])
    first = fleet.solve(poses, 0.0)
    tick = fleet.step(poses + 0.01, 0.033, max_iterations=1, active=np.array([False, True]))
    assert list(tick.updated) == [False, True]
    assert tick.l[0] == first.l[0] and tick.dt[0] == first.dt[0]
    with pytest.raises(ValueError, match="poses"):
        fleet.step(np.zeros((3, 3)), 0.0)
    with pytest.raises(ValueError, match="active"):
        fleet.step(poses, 0.0, active=np.array([True]))


def line_fleet(n: int, threads: int = 1) -> nidmpc.FleetSolver:
    problem = nidmpc.TrackingProblem(
        nidmpc.RobotProfile.gritsbot_x(), beta=0.9, gain=1e-9, reference=nidmpc.EllipseReference()
    )
    settings = paper_settings(p_lower=[0.01], p_upper=[0.1], dt_lower=0.05, dt_upper=5.0)
    return nidmpc.FleetSolver(problem, settings, count=n, threads=threads)


def test_fleet_line_references_are_the_python_line_references() -> None:
    from nidmpc.robotarium.transformations import line_reference

    rng = np.random.default_rng(21)
    n = 40
    anchors = rng.uniform(-1.5, 1.5, (n, 2))
    velocities = rng.uniform(-0.3, 0.3, (n, 2))
    velocities[3] = 0.0  # a point
    velocities[4] = [0.0, -0.2]  # atan2 on an axis
    velocities[5] = [-0.1, 0.0]
    fleet = line_fleet(n)
    fleet.set_line_references(anchors, velocities, 2e-6)
    fields = ("a", "b", "omega", "phase", "center_x", "center_y")
    for i in range(n):
        expected = line_reference(anchors[i], velocities[i], 2e-6)
        got = fleet.problem(i).reference
        assert [getattr(got, f) for f in fields] == [getattr(expected, f) for f in fields], i
    # Only the robots given change; the solve follows the new references.
    before = fleet.problem(1).reference.center_x
    fleet.set_line_references(anchors + 1.0, velocities, robots=np.array([0, 2]))
    assert fleet.problem(1).reference.center_x == before
    assert (
        fleet.problem(0).reference.center_x
        == line_reference(anchors[0] + 1.0, velocities[0]).center_x
    )


def test_fleet_solves_the_robots_given_each_as_its_own_solver() -> None:
    from nidmpc.robotarium.transformations import line_reference

    rng = np.random.default_rng(22)
    n = 30
    poses = np.column_stack(
        [rng.uniform(-1, 1, n), rng.uniform(-1, 1, n), rng.uniform(-np.pi, np.pi, n)]
    )
    anchors = poses[:, :2] + 0.05 * np.column_stack((np.cos(poses[:, 2]), np.sin(poses[:, 2])))
    velocities = 0.15 * np.column_stack((np.cos(poses[:, 2] + 1.0), np.sin(poses[:, 2] + 1.0)))
    l0, dt0 = rng.uniform(0.01, 0.1, n), rng.uniform(0.1, 4.0, n)
    fleets = [line_fleet(n, threads) for threads in (1, 2)]
    robots = np.array([7, 2, 29, 0, 13])
    for fleet in fleets:
        fleet.set_line_references(anchors, velocities, robots=robots)
    results = [f.solve(poses, 0.0, l0, dt0, robots=robots) for f in fleets]
    assert_same_fleet_result(results[0], results[1])
    assert len(results[0].l) == robots.size and results[0].updated.all()
    settings = paper_settings(p_lower=[0.01], p_upper=[0.1], dt_lower=0.05, dt_upper=5.0)
    for row, i in enumerate(robots):
        problem = nidmpc.TrackingProblem(
            nidmpc.RobotProfile.gritsbot_x(),
            beta=0.9,
            gain=1e-9,
            reference=line_reference(anchors[i], velocities[i]),
        )
        own = nidmpc.Solver(problem, settings, backend="rk4").solve(poses[i], 0.0, l0[i], dt0[i])
        assert results[0].l[row] == own.p[0] and results[0].dt[row] == own.dt
        assert results[0].cost[row] == own.cost and results[0].sweeps[row] == own.sweeps
    assert len(fleets[0].solve(poses, 0.0, robots=np.array([], dtype=np.intp)).l) == 0


def test_fleet_line_references_and_robots_are_checked() -> None:
    n = 4
    fleet = line_fleet(n)
    good = np.zeros((n, 2))
    poses = np.zeros((n, 3))
    before = fleet.problem(0).reference.center_x
    with pytest.raises(ValueError, match=r"anchors: expected shape \(N, 2\) with N = 4"):
        fleet.set_line_references(np.zeros((3, 2)), good)
    with pytest.raises(ValueError, match=r"shape of velocities = \(4, 3\)"):
        fleet.set_line_references(good, np.zeros((n, 3)))
    bad = good.copy()
    bad[2, 1] = np.nan
    with pytest.raises(ValueError, match=r"anchors has a non-finite entry nan"):
        fleet.set_line_references(bad, good)
    with pytest.raises(ValueError, match=r"omega = 0.0: expected a finite number > 0"):
        fleet.set_line_references(good, good, 0.0)
    huge = good.copy()
    huge[1] = [1e303, 0.0]
    with pytest.raises(ValueError, match=r"velocities\[1\].*radius \|velocity\| / omega"):
        fleet.set_line_references(np.ones((n, 2)), huge)
    assert fleet.problem(0).reference.center_x == before  # nothing changed
    for robots, message in (
        (np.array([True, False, True, True]), r"dtype bool.*np.flatnonzero"),
        (np.array([0, 4]), r"robots\[1\] = 4: expected a 1-D array of distinct robot indices"),
        (np.array([-1]), r"robots\[0\] = -1"),
        (np.array([1, 3, 1]), r"robots\[2\] = 1 is repeated"),
        (np.array([[0, 1]]), r"shape of robots = \(1, 2\)"),
        (np.array([0.5]), r"robots has dtype float64"),
        ("01", r"robots has dtype <U2"),
    ):
        with pytest.raises(ValueError, match=message):
            fleet.set_line_references(good, good, robots=robots)
        with pytest.raises(ValueError, match=message):
            fleet.solve(poses, 0.0, robots=robots)
    fleet.solve(poses, 0.0, robots=np.array([1, 3]))  # the scratch state was reset
    callable_problem = nidmpc.TrackingProblem(reference=lambda t: (np.zeros(2), np.zeros(2)))
    mixed = nidmpc.FleetSolver([fleet.problem(0), callable_problem], paper_settings())
    mixed.set_line_references(np.zeros((2, 2)), np.zeros((2, 2)), robots=np.array([0]))
    with pytest.raises(ValueError, match=r"robot 1's problem is a TrackingProblem with a callable"):
        mixed.set_line_references(np.zeros((2, 2)), np.zeros((2, 2)))


def random_poses(n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.column_stack(
        [rng.uniform(-0.5, 0.5, n), rng.uniform(-0.3, 0.3, n), rng.uniform(-np.pi, np.pi, n)]
    )


FLEET_FIELDS = ("l", "dt", "cost", "grad_l", "grad_dt", "v", "w", "iterations", "sweeps", "status")


def assert_same_fleet_result(a: nidmpc.FleetResult, b: nidmpc.FleetResult) -> None:
    for field in FLEET_FIELDS:
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field), err_msg=field)


@pytest.mark.timeout(120)
@pytest.mark.parametrize("backend", ["rk4", "cvodes"])
def test_fleet_on_threads_gives_the_results_of_one_thread(
    problem: nidmpc.TrackingProblem, backend: str
) -> None:
    n = 200 if backend == "rk4" else 12
    poses = random_poses(n, 11)
    fleets = [
        nidmpc.FleetSolver(problem, paper_settings(), count=n, threads=t, backend=backend)
        for t in (1, 2, 0)
    ]
    assert [f.threads for f in fleets[:2]] == [1, 2] and fleets[2].threads >= 1
    assert "threads=2" in repr(fleets[1])
    results = [f.solve(poses, 0.0, l0=0.078, dt0=1.0) for f in fleets]
    # Robots on random headings: most converge, and whatever they end with is the same.
    assert np.mean(results[0].status == int(nidmpc.SolverStatus.converged)) > 0.8
    for other in results[1:]:
        assert_same_fleet_result(results[0], other)
    for k in range(1, 4):
        poses = poses + 0.033 * np.column_stack(
            (results[0].v * np.cos(poses[:, 2]), results[0].v * np.sin(poses[:, 2]), results[0].w)
        )
        active = np.arange(n) % 5 != k  # a different fifth skipped each tick
        results = [f.step(poses, 0.033 * k, max_iterations=50, active=active) for f in fleets]
        for other in results[1:]:
            assert_same_fleet_result(results[0], other)
            np.testing.assert_array_equal(other.updated, active)


@pytest.mark.timeout(120)
@pytest.mark.parametrize("threads", [1, 2])
def test_fleet_floor_backend_is_each_robots_own_floor_solver(threads: int) -> None:
    # The floor backend's fleet evaluates four robots' sweeps at once in SIMD lanes, replaying
    # each robot's solver logic; every robot still gets what a Solver of its own gives, through
    # cold solves, warm ticks, skipped robots, a lost pose and an overflowing one.
    rng = np.random.default_rng(31)
    n = 23
    problems = [
        nidmpc.TrackingProblem(reference=nidmpc.EllipseReference(phase=float(rng.uniform(0, 6))))
        for _ in range(n)
    ]
    settings = paper_settings()
    fleet = nidmpc.FleetSolver(problems, settings, threads=threads, backend="floor")
    own = [nidmpc.Solver(p, settings, backend="floor") for p in problems]
    # Exact where the build's lanes do the scalar sweep's operations; elsewhere within a rounding.
    exact = nidmpc._core.FLOOR_LANES_EXACT

    def own_call(call: Callable[[], nidmpc.SolveResult]) -> nidmpc.SolveResult | Exception:
        try:
            return call()
        except (ValueError, RuntimeError) as error:  # nidmpc.IntegrationError is a RuntimeError
            return error

    def check(
        result: nidmpc.FleetResult,
        expected: list[nidmpc.SolveResult | Exception | None],
        poses: np.ndarray,
        t: float,
    ) -> None:
        for i, e in enumerate(expected):
            if e is None:  # skipped this tick
                assert not result.updated[i] and i not in result.failures, i
            elif isinstance(e, Exception):
                assert result.status[i] >= int(nidmpc.SolverStatus.no_solution), i
                assert result.v[i] == 0.0 and result.w[i] == 0.0, i
                assert str(e) in result.failures[i], (i, result.failures[i], str(e))
            else:
                assert i not in result.failures, i
                got = (result.l[i], result.dt[i], result.cost[i], result.grad_l[i])
                want = (e.p[0], e.dt, e.cost, e.grad_p[0])
                if exact:
                    assert got == want and result.grad_dt[i] == e.grad_dt, i
                else:
                    np.testing.assert_allclose(got, want, rtol=1e-11, err_msg=str(i))
                assert (result.sweeps[i], result.status[i]) == (e.sweeps, int(e.status)), i
                v, w = problems[i].control(poses[i], e.p[0], t)
                assert result.v[i] == pytest.approx(v, rel=1e-12, abs=1e-15), i
                assert result.w[i] == pytest.approx(w, rel=1e-12, abs=1e-15), i

    poses = random_poses(n, 12)
    result = fleet.solve(poses, 0.0, l0=0.078, dt0=1.0)
    check(result, [own[i].solve(poses[i], 0.0, 0.078, 1.0) for i in range(n)], poses, 0.0)
    assert np.mean(result.status == int(nidmpc.SolverStatus.converged)) > 0.8
    failed_ticks = 0
    for k in range(1, 6):
        t = 0.033 * k
        v, w = np.nan_to_num(result.v), np.nan_to_num(result.w)
        poses = poses + 0.033 * np.column_stack(
            (v * np.cos(poses[:, 2]), v * np.sin(poses[:, 2]), w)
        )
        given = poses.copy()
        if k == 2:
            given[1] = [np.nan, 0.0, 0.0]  # the tracker lost robot 1
            given[3] = [1e300, 0.0, 0.0]  # finite, but J overflows
        active = np.arange(n) % 4 != k % 4  # a different quarter skipped each tick
        result = fleet.step(given, t, max_iterations=50, active=active)
        expected = [
            own_call(lambda i=i, x=given, t=t: own[i].step(x[i], t, 50)) if active[i] else None
            for i in range(n)
        ]
        failed_ticks += sum(isinstance(e, Exception) for e in expected)
        check(result, expected, given, t)
    assert failed_ticks >= 2  # the bad poses were seen


def test_fleet_floor_backend_is_for_the_ellipse_only() -> None:
    def ellipse(t: float) -> tuple[np.ndarray, np.ndarray]:
        return np.array([np.cos(t), np.sin(t)]), np.array([-np.sin(t), np.cos(t)])

    callable_problem = nidmpc.TrackingProblem(reference=ellipse)
    for make in (nidmpc.Solver, lambda p, **k: nidmpc.FleetSolver(p, count=2, **k)):
        with pytest.raises(ValueError, match=r"backend = 'floor': only for a TrackingProblem"):
            make(callable_problem, backend="floor")
    with pytest.raises(ValueError, match=r"expected 'rk4', 'cvodes' or 'floor'"):
        nidmpc.Solver(nidmpc.TrackingProblem(), backend="rk5")
    with pytest.raises(ValueError, match=r"steps = 0"):
        nidmpc.FleetSolver(nidmpc.TrackingProblem(), count=2, backend="floor", rk4_steps=0)


def test_fleet_threads_are_checked(problem: nidmpc.TrackingProblem) -> None:
    assert nidmpc.FleetSolver(problem, count=3, threads=8).threads == 3  # never more than N
    with pytest.raises(ValueError, match=r"threads = -1: expected an integer >= 0"):
        nidmpc.FleetSolver(problem, count=3, threads=-1)


@pytest.mark.timeout(60)
def test_fleet_on_threads_releases_the_gil(problem: nidmpc.TrackingProblem) -> None:
    settings = paper_settings(
        method=nidmpc.SolverMethod.gradient_descent, tolerance=1e-9, max_iterations=6000
    )
    fleet = nidmpc.FleetSolver(problem, settings, count=12, threads=2)
    _keeps_running_during(lambda: fleet.solve(random_poses(12, 3), 0.0))


@pytest.mark.timeout(60)
@pytest.mark.parametrize("threads", [1, 2])
def test_fleet_failures_stay_with_their_robot(
    problem: nidmpc.TrackingProblem, threads: int
) -> None:
    n = 6
    poses = random_poses(n, 5)
    bad = poses.copy()
    bad[1] = [np.nan, 0.0, 0.0]  # a tracker that lost robot 1
    bad[3] = [1e300, 0.0, 0.0]  # finite, but J overflows
    fleet = nidmpc.FleetSolver(problem, paper_settings(), count=n, threads=threads)
    good = nidmpc.FleetSolver(problem, paper_settings(), count=n, threads=threads)
    first, reference = fleet.solve(bad, 0.0), good.solve(poses, 0.0)
    invalid, failed = (
        int(nidmpc.SolverStatus.invalid_input),
        int(nidmpc.SolverStatus.integration_failed),
    )
    assert first.status[1] == invalid and first.status[3] == failed
    assert sorted(first.failures) == [1, 3]
    assert "x0" in first.failures[1] and "nan" in first.failures[1]
    assert "non-finite" in first.failures[3]
    # A failed robot is told to stop and has no cost; before any result its l and dt are NaN.
    for i in (1, 3):
        assert first.v[i] == 0.0 and first.w[i] == 0.0 and np.isnan(first.cost[i])
        assert np.isnan(first.l[i]) and np.isnan(first.dt[i])
    others = [0, 2, 4, 5]
    for field in FLEET_FIELDS:
        np.testing.assert_array_equal(
            getattr(first, field)[others], getattr(reference, field)[others], err_msg=field
        )
    # The next tick: robot 1 has nothing to warm-start from and says so; robot 3's pose is good
    # again but its solve had failed, so neither has a solution; the others run on.
    moved = poses + 0.001
    tick, reference = fleet.step(moved, 0.033), good.step(moved, 0.033)
    no_solution = int(nidmpc.SolverStatus.no_solution)
    assert tick.status[1] == no_solution and tick.status[3] == no_solution
    assert "no previous solution" in tick.failures[1]
    for field in FLEET_FIELDS:
        np.testing.assert_array_equal(
            getattr(tick, field)[others], getattr(reference, field)[others], err_msg=field
        )
    # A solve from good poses recovers them; a NaN pose after a result keeps that l and dt.
    again = fleet.solve(poses, 0.1)
    assert not again.failures and (again.status < no_solution).all()
    stale = poses.copy()
    stale[2, 2] = np.inf
    held = fleet.step(stale, 0.133)
    assert held.status[2] == invalid and held.v[2] == 0.0 and held.w[2] == 0.0
    assert held.l[2] == again.l[2] and held.dt[2] == again.dt[2]
    assert list(held.failures) == [2]
    with pytest.raises(RuntimeError, match="no previous solve"):
        nidmpc.FleetSolver(problem, count=2).step(poses[:2], 0.0)


@pytest.mark.timeout(60)
@pytest.mark.parametrize("threads", [1, 2])
def test_fleet_robot_whose_reference_raises_fails_alone(threads: int) -> None:
    ellipse = nidmpc.EllipseReference()

    def broken(t: float) -> tuple[np.ndarray, np.ndarray]:
        if t > 0.5:
            raise ZeroDivisionError("the reference ends at t = 0.5")
        return ellipse(t)

    problems = [nidmpc.TrackingProblem(reference=r) for r in (ellipse, broken, ellipse)]
    fleet = nidmpc.FleetSolver(problems, paper_settings(), threads=threads)
    result = fleet.solve(np.array([POSE_A, POSE_A, POSE_B]), 0.0)
    assert result.status[1] == int(nidmpc.SolverStatus.integration_failed)
    assert "ZeroDivisionError" in result.failures[1] and "t = 0.5" in result.failures[1]
    assert list(result.failures) == [1]
    single = nidmpc.Solver(problems[0], paper_settings()).solve(POSE_B, 0.0, 0.078, 1.0)
    assert result.l[2] == single.p[0] and result.dt[2] == single.dt
    assert result.status[0] == int(nidmpc.SolverStatus.converged)


def test_vectorised_maps_equal_the_nid_formula() -> None:
    rng = np.random.default_rng(1)
    poses = rng.uniform(-1, 1, (50, 3))
    u = rng.uniform(-0.2, 0.2, (50, 2))
    l = 0.07
    c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
    xsi = nidmpc.nid_point(poses, l)
    np.testing.assert_allclose(xsi, poses[:, :2] + l * np.column_stack([c, s]), rtol=1e-14)
    ux = nidmpc.si_to_unicycle(poses, u, l)
    np.testing.assert_allclose(ux[:, 0], c * u[:, 0] + s * u[:, 1], rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(ux[:, 1], (-s * u[:, 0] + c * u[:, 1]) / l, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(nidmpc.unicycle_to_si(poses, ux, l), u, rtol=1e-12, atol=1e-15)
    robot = nidmpc.RobotProfile.gritsbot_x()
    wheels = nidmpc.unicycle_to_wheels(ux, robot)
    np.testing.assert_allclose(
        wheels[:, 1] - wheels[:, 0], ux[:, 1] * robot.base_length / robot.wheel_radius, rtol=1e-12
    )
    np.testing.assert_allclose(nidmpc.wheels_to_unicycle(wheels, robot), ux, rtol=1e-12)
    # One pose in, one row out.
    assert nidmpc.nid_point(POSE_A, l).shape == (2,)
    assert nidmpc.si_to_unicycle(POSE_A, u[0], l).shape == (2,)
    np.testing.assert_allclose(
        nidmpc.rotation_l(0.3, l) @ nidmpc.rotation_l_inverse(0.3, l), np.eye(2), atol=1e-14
    )


def test_per_robot_l_equals_the_scalar_call_row_by_row() -> None:
    rng = np.random.default_rng(3)
    poses = rng.uniform(-1, 1, (20, 3))
    u = rng.uniform(-0.2, 0.2, (20, 2))
    ls = rng.uniform(0.01, 0.2, 20)
    xsi = nidmpc.nid_point(poses, ls)
    ux = nidmpc.si_to_unicycle(poses, u, ls)
    usi = nidmpc.unicycle_to_si(poses, u, ls)
    assert xsi.shape == ux.shape == usi.shape == (20, 2)
    for i in range(20):
        np.testing.assert_array_equal(xsi[i], nidmpc.nid_point(poses[i], float(ls[i])))
        np.testing.assert_array_equal(ux[i], nidmpc.si_to_unicycle(poses[i], u[i], float(ls[i])))
        np.testing.assert_array_equal(usi[i], nidmpc.unicycle_to_si(poses[i], u[i], float(ls[i])))
    # A list works as an array; one pose takes l of shape (1,) too.
    np.testing.assert_array_equal(nidmpc.nid_point(poses[:2], list(ls[:2])), xsi[:2])
    np.testing.assert_array_equal(nidmpc.nid_point(poses[0], ls[:1]), xsi[0])


@pytest.mark.parametrize(
    ("l", "match"),
    [
        (np.full(2, 0.1), r"shape of l = \(2,\): expected a scalar or \(3,\), one per pose"),
        (np.full((3, 1), 0.1), r"shape of l = \(3, 1\): expected a scalar or \(3,\)"),
        (np.array([0.1, 0.0, 0.1]), r"l\[1\] = 0: expected a finite number > 0"),
        (np.array([0.1, 0.1, np.nan]), r"l\[2\] = nan: expected a finite number > 0"),
        (np.array([-0.1, 0.1, 0.1]), r"l\[0\] = -0.1"),
        (-0.1, r"l = -0.1"),
    ],
)
def test_per_robot_l_is_checked_by_name(l: object, match: str) -> None:
    poses = np.zeros((3, 3))
    for call in (
        lambda: nidmpc.nid_point(poses, l),
        lambda: nidmpc.si_to_unicycle(poses, np.zeros((3, 2)), l),
        lambda: nidmpc.unicycle_to_si(poses, np.zeros((3, 2)), l),
    ):
        with pytest.raises(ValueError, match=match):
            call()


def test_saturations_meet_the_limit() -> None:
    wheels = np.array([[30.0, -10.0], [3.0, 4.0]])
    scaled = nidmpc.saturate_scaled(wheels, 12.5)
    assert np.abs(scaled[0]).max() == pytest.approx(12.5)
    assert scaled[0, 0] / scaled[0, 1] == pytest.approx(-3.0)
    np.testing.assert_array_equal(scaled[1], wheels[1])
    np.testing.assert_array_equal(nidmpc.saturate_clipped(wheels, 12.5)[0], [12.5, -10.0])


def test_static_selection_matches_the_paper() -> None:
    robot = nidmpc.RobotProfile.gritsbot()
    l_star = nidmpc.optimal_static_l(0.99, robot)
    assert l_star == pytest.approx(0.0778, abs=5e-5)
    assert nidmpc.precision_cost(l_star) == l_star
    assert nidmpc.maneuverability_cost(0.1, robot) == pytest.approx(0.03 * 0.1 / (0.005 * 0.1))
    assert nidmpc.abstraction_cost(l_star, 0.99, robot) < nidmpc.abstraction_cost(
        1.1 * l_star, 0.99, robot
    )


def test_profiles_and_reprs() -> None:
    x = nidmpc.RobotProfile.gritsbot_x()
    assert (x.wheel_radius, x.base_length, x.max_speed, x.wheel_speed_limit, x.period) == (
        0.016,
        0.105,
        0.2,
        12.5,
        0.033,
    )
    custom = nidmpc.RobotProfile(
        wheel_radius=0.02, base_length=0.1, max_speed=0.3, wheel_speed_limit=15.0
    )
    assert "wheel_radius=0.02" in repr(custom)
    problem = nidmpc.TrackingProblem(custom, beta=0.2)
    solver = nidmpc.Solver(problem, paper_settings())
    result = solver.solve(POSE_B, 0.0, 0.1, 1.0)
    for obj, text in [
        (problem, "TrackingProblem(beta=0.2"),
        (nidmpc.EllipseReference(), "EllipseReference(a=0.4"),
        (paper_settings(), "SolverSettings(method=projected_bfgs"),
        (solver, "Solver(backend='rk4'"),
        (result, "SolveResult(p=["),
        (solver.evaluate(POSE_B, 0.0, 0.1, 1.0), "SweepResult(cost="),
        (nidmpc.FleetSolver(problem, count=2).solve(np.zeros((2, 3)), 0.0), "FleetResult(N=2)"),
        (nidmpc.FleetSolver(problem, count=2), "FleetSolver(N=2, backend='rk4', threads=1)"),
        (numpy_tracking_problem(), "Problem(state_dim=3, param_dim=1)"),
    ]:
        assert repr(obj).startswith(text), repr(obj)
    assert problem.robot.wheel_radius == 0.02 and problem.beta == 0.2


def test_every_public_callable_has_a_docstring() -> None:
    for name in nidmpc.__all__:
        obj = getattr(nidmpc, name)
        if callable(obj):
            assert obj.__doc__, name
    for cls in (nidmpc.Solver, nidmpc.FleetSolver, nidmpc.TrackingProblem, nidmpc.RobotProfile):
        for attr in dir(cls):
            if not attr.startswith("_") and callable(getattr(cls, attr)):
                assert getattr(cls, attr).__doc__, f"{cls.__name__}.{attr}"


@pytest.mark.timeout(60)
def test_solves_release_the_gil(problem: nidmpc.TrackingProblem) -> None:
    solver = nidmpc.Solver(
        problem,
        paper_settings(
            method=nidmpc.SolverMethod.gradient_descent, tolerance=1e-9, max_iterations=40000
        ),
        backend="rk4",
    )
    _keeps_running_during(lambda: solver.solve(POSE_A, 0.0, 0.078, 1.0))


def test_version_is_the_one_in_pyproject() -> None:
    text = (Path(__file__).resolve().parents[2] / "pyproject.toml").read_text(encoding="utf-8")
    match = re.search(r'^version = "([0-9.]+)"$', text, re.MULTILINE)
    assert match is not None
    assert nidmpc.__version__ == match.group(1)


@pytest.mark.timeout(60)
@pytest.mark.parametrize("backend", ["cvodes", "rk4"])
def test_threads_sharing_one_solver_take_turns(
    problem: nidmpc.TrackingProblem, backend: str
) -> None:
    solver = nidmpc.Solver(problem, paper_settings(), backend=backend)
    fleet = nidmpc.FleetSolver(problem, paper_settings(), count=4, backend=backend)
    fleet_poses = np.tile(POSE_A, (4, 1))
    expected = solver.evaluate(POSE_A, 0.0, 0.1, 1.0).grad_p[0]
    expected_l = fleet.solve(fleet_poses, 0.0).l.copy()
    results: list[float] = []
    errors: list[BaseException] = []

    def work() -> None:
        try:
            for _ in range(50):
                results.append(solver.evaluate(POSE_A, 0.0, 0.1, 1.0).grad_p[0])
                np.testing.assert_array_equal(fleet.solve(fleet_poses, 0.0).l, expected_l)
        except BaseException as exc:  # reported below, in the test's thread
            errors.append(exc)

    threads = [threading.Thread(target=work) for _ in range(4)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert not errors
    assert results == [expected] * 200


def test_max_sweeps_bounds_one_solve(problem: nidmpc.TrackingProblem) -> None:
    settings = paper_settings(tolerance=1e-12, max_sweeps=3)
    result = nidmpc.Solver(problem, settings, backend="rk4").solve(POSE_B, 0.0, 0.078, 1.0)
    assert result.status == nidmpc.SolverStatus.sweep_limit
    assert 3 <= result.sweeps <= 3 + 8
    assert "max_sweeps=3" in repr(settings)


def test_extrapolated_warm_start_reaches_the_same_optima_in_fewer_sweeps(
    problem: nidmpc.TrackingProblem,
) -> None:
    poses = np.array([POSE_A, POSE_B, [0.1, -0.1, 1.0]])
    plain = nidmpc.FleetSolver(problem, paper_settings(), count=3, backend="rk4")
    settings = paper_settings(extrapolate_warm_start=True)
    assert settings.extrapolate_warm_start and "extrapolate_warm_start=True" in repr(settings)
    extrapolating = nidmpc.FleetSolver(problem, settings, count=3, backend="rk4")
    a, b = plain.solve(poses, 0.0), extrapolating.solve(poses, 0.0)
    sweeps = np.zeros(2)
    for k in range(1, 40):
        # The robots move under the plain solver's controls (Euler, one tick); both fleets see
        # the same poses.
        poses = poses + 0.033 * np.column_stack(
            (a.v * np.cos(poses[:, 2]), a.v * np.sin(poses[:, 2]), a.w)
        )
        a = plain.step(poses, 0.033 * k, max_iterations=50)
        b = extrapolating.step(poses, 0.033 * k, max_iterations=50)
        converged = int(nidmpc.SolverStatus.converged)
        assert (a.status == converged).all() and (b.status == converged).all(), k
        np.testing.assert_allclose(b.dt, a.dt, atol=1e-3)
        np.testing.assert_allclose(b.l, a.l, atol=1e-3)
        np.testing.assert_allclose(b.cost, a.cost, rtol=1e-8)
        sweeps += [a.sweeps.sum(), b.sweeps.sum()]
    assert sweeps[1] < 0.75 * sweeps[0], sweeps


def test_two_level_cold_solve_reaches_the_fine_optimum(problem: nidmpc.TrackingProblem) -> None:
    settings = paper_settings()
    direct = nidmpc.Solver(problem, settings, backend="rk4").solve(POSE_A, 0.0, 0.1, 1.0)
    coarse = nidmpc.Solver(problem, settings, backend="rk4", rk4_steps=10)
    fine = nidmpc.Solver(problem, settings, backend="rk4")
    with pytest.raises(RuntimeError, match="no solution"):
        fine.solve_from(coarse, POSE_A, 0.0)
    coarse.solve(POSE_A, 0.0, 0.1, 1.0)
    result = fine.solve_from(coarse, POSE_A, 0.0)
    assert result.converged and result.sweeps <= 3 < direct.sweeps
    assert result.cost == pytest.approx(direct.cost, rel=1e-9)
    assert result.dt == pytest.approx(direct.dt, abs=1e-4)
    # Across backends, and the fine solver continues online from its own solution.
    tight = nidmpc.Solver(problem, settings, backend="cvodes", rtol=1e-9, atol=1e-12)
    assert tight.solve_from(coarse, POSE_A, 0.0).dt == pytest.approx(direct.dt, abs=1e-3)
    assert tight.step(POSE_A, 0.0, max_iterations=50).converged
    other = nidmpc.Solver(numpy_tracking_problem(), settings, backend="rk4")
    other.solve(POSE_A, 0.0, 0.1, 1.0)
    with pytest.raises(ValueError, match="coarse"):
        fine.solve_from(other, POSE_A, 0.0)


def test_bdf_backend_gives_the_adams_gradient(problem: nidmpc.TrackingProblem) -> None:
    adams = nidmpc.Solver(problem, backend="cvodes", rtol=1e-10, atol=1e-12)
    bdf = nidmpc.Solver(
        problem,
        backend="cvodes",
        rtol=1e-10,
        atol=1e-12,
        cvodes_method=nidmpc.CvodesMethod.bdf,
    )
    a, b = adams.evaluate(POSE_B, 0.0, 0.1, 1.0), bdf.evaluate(POSE_B, 0.0, 0.1, 1.0)
    assert b.grad_p[0] == pytest.approx(a.grad_p[0], rel=1e-6)
    assert b.grad_dt == pytest.approx(a.grad_dt, rel=1e-6)


def test_line_search_settings_reach_the_solver(problem: nidmpc.TrackingProblem) -> None:
    default = nidmpc.SolverSettings()
    assert (default.armijo, default.backtrack, default.max_backtracks, default.max_expansions) == (
        1e-4,
        0.5,
        20,
        8,
    )
    s = nidmpc.SolverSettings(armijo=0.3, backtrack=0.25, max_backtracks=3, max_expansions=0)
    assert (s.armijo, s.backtrack, s.max_backtracks, s.max_expansions) == (0.3, 0.25, 3, 0)
    assert "max_backtracks=3" in repr(s)
    for kwargs, name in [
        ({"armijo": 1.0}, "armijo"),
        ({"backtrack": 0.0}, "backtrack"),
        ({"max_backtracks": 0}, "max_backtracks"),
        ({"max_expansions": -1}, "max_expansions"),
    ]:
        with pytest.raises(ValueError, match=name):
            nidmpc.SolverSettings(**kwargs)  # type: ignore[arg-type]

    # The line search's settings reach the solver: a stricter Armijo condition takes far more
    # sweeps, and a first step too long for one backtrack fails the line search.
    def cold_solve(**kwargs: object) -> nidmpc.SolveResult:
        solver = nidmpc.Solver(problem, paper_settings(**kwargs), backend="rk4")
        return solver.solve(POSE_A, 0.0, 0.1, 1.0)

    default_solve = cold_solve()
    assert default_solve.converged
    assert cold_solve(armijo=0.9).sweeps > 10 * default_solve.sweeps
    assert cold_solve(armijo=0.9, backtrack=0.9).sweeps > cold_solve(armijo=0.9).sweeps
    assert cold_solve(gamma_dt=10.0).converged
    failed = cold_solve(gamma_dt=10.0, max_backtracks=1)
    assert failed.status == nidmpc.SolverStatus.line_search_failed


def test_fleet_takes_the_cvodes_options(problem: nidmpc.TrackingProblem) -> None:
    poses = np.array([POSE_A, POSE_B])
    short = nidmpc.FleetSolver(problem, count=2, backend="cvodes", max_steps=2).solve(poses, 0.0)
    assert (short.status == int(nidmpc.SolverStatus.integration_failed)).all()
    assert "CV_TOO_MUCH_WORK" in short.failures[0] and "CV_TOO_MUCH_WORK" in short.failures[1]
    bdf = nidmpc.FleetSolver(
        problem, count=2, backend="cvodes", cvodes_method=nidmpc.CvodesMethod.bdf
    ).solve(poses, 0.0)
    single = nidmpc.Solver(problem, backend="cvodes", cvodes_method=nidmpc.CvodesMethod.bdf).solve(
        POSE_B, 0.0, 0.078, 1.0
    )
    assert bdf.l[1] == single.p[0] and bdf.cost[1] == single.cost


def test_robot_profiles_are_read_only() -> None:
    robot = nidmpc.RobotProfile.gritsbot_x()
    with pytest.raises(AttributeError):
        robot.wheel_speed_limit = -1.0  # type: ignore[misc]
    assert robot.wheel_speed_limit == 12.5
