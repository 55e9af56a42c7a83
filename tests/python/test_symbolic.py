"""nidmpc.symbolic: CasADi expressions compiled to C and loaded as a problem through the C ABI."""

from __future__ import annotations

import subprocess
import sys
import threading
from collections.abc import Callable
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import nidmpc
from nidmpc.symbolic import compile_problem
from nidmpc.symbolic.build import cache_dir
from nidmpc.symbolic.paper import compile_tracking_problem

EXAMPLES = Path(__file__).resolve().parents[2] / "examples" / "own_problem"
POSE_A = np.array([0.4, 0.0, np.pi / 2])
POINTS = [
    (POSE_A, 0.0, 0.078, 1.0),
    (np.array([0.1, -0.2, 0.3]), 2.5, 0.05, 0.7),
    (np.array([-0.3, 0.25, -2.0]), 10.0, 0.2, 3.0),
]


@pytest.fixture(scope="session")
def cache(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One cache directory per test session: each problem is compiled once."""
    return tmp_path_factory.mktemp("nidmpc-cache")


@pytest.fixture(scope="session")
def paper(cache: Path) -> nidmpc.CompiledProblem:
    return compile_tracking_problem(cache=cache)


def oscillator(cache: Path, **kwargs: object) -> nidmpc.CompiledProblem:
    """A small problem of its own (n = 2, m = 2) for the error and cache tests."""
    options = {
        "dynamics": lambda x, p, t: [x[1], -p[0] * x[0] - p[1] * x[1] + ca.sin(t)],
        "running_cost": lambda x, p, t: x[0] ** 2 + 0.1 * (p[0] ** 2 + p[1] ** 2),
        "horizon_cost": lambda dt: 1 / dt,
        "name": "oscillator",
        "cache": cache,
    }
    options.update(kwargs)
    return compile_problem(2, 2, **options)  # type: ignore[arg-type]


@pytest.mark.parametrize("backend", ["rk4", "cvodes"])
def test_paper_problem_written_symbolically_sweeps_as_the_hand_written_one(
    paper: nidmpc.CompiledProblem, backend: str
) -> None:
    # RK4 takes the same steps: the same J and gradient to rounding. CVODES chooses its steps
    # from the values, which differ in the last bits, so they agree to its tolerance (at the
    # default rtol = 1e-6 the gradients differ by up to 8e-7 relative).
    options = {"rtol": 1e-10, "atol": 1e-12} if backend == "cvodes" else {}
    hand = nidmpc.Solver(nidmpc.TrackingProblem(), backend=backend, **options)
    symbolic = nidmpc.Solver(paper, backend=backend, **options)
    tol = 1e-12 if backend == "rk4" else 1e-8
    for x0, t0, l, dt in POINTS:
        a, b = hand.evaluate(x0, t0, l, dt), symbolic.evaluate(x0, t0, l, dt)
        assert b.cost == pytest.approx(a.cost, rel=tol, abs=tol)
        assert b.grad_p[0] == pytest.approx(a.grad_p[0], rel=tol, abs=tol)
        assert b.grad_dt == pytest.approx(a.grad_dt, rel=tol, abs=tol)
        assert symbolic.evaluate_cost(x0, t0, l, dt) == pytest.approx(a.cost, rel=tol)


def test_paper_problem_written_symbolically_solves_to_the_same_optimum(
    paper: nidmpc.CompiledProblem,
) -> None:
    settings = nidmpc.SolverSettings(p_upper=[0.5], tolerance=1e-8)
    a = nidmpc.Solver(nidmpc.TrackingProblem(), settings).solve(POSE_A, 0.0, 0.078, 1.0)
    b = nidmpc.Solver(paper, settings).solve(POSE_A, 0.0, 0.078, 1.0)
    assert a.converged and b.converged
    assert b.p[0] == pytest.approx(a.p[0], abs=1e-9) and b.dt == pytest.approx(a.dt, abs=1e-9)
    assert b.cost == pytest.approx(a.cost, rel=1e-12)
    # Online steps and the two-level cold solve work as for any problem.
    online = nidmpc.Solver(paper, settings)
    online.solve(POSE_A, 0.0, 0.078, 1.0)
    assert online.step(POSE_A + 0.001, 0.033, max_iterations=20).converged
    coarse = nidmpc.Solver(paper, settings, rk4_steps=10)
    coarse.solve(POSE_A, 0.0, 0.078, 1.0)
    fine = nidmpc.Solver(paper, settings).solve_from(coarse, POSE_A, 0.0)
    assert fine.converged and fine.cost == pytest.approx(a.cost, rel=1e-10)


def test_compiled_problem_keeps_the_domain_bound(paper: nidmpc.CompiledProblem) -> None:
    assert paper.parameter_lower_bound.tolist() == [1e-3]
    assert paper.state_dim == 3 and paper.param_dim == 1 and paper.name == "paper_tracking"
    solver = nidmpc.Solver(paper)
    with pytest.raises(ValueError, match=r"p\[0\] = 0.0001"):
        solver.evaluate(POSE_A, 0.0, 1e-4, 1.0)
    with pytest.raises(ValueError, match="size of x0"):
        solver.evaluate(np.zeros(2), 0.0, 0.1, 1.0)
    with pytest.raises(ValueError, match="size of x"):
        paper.dynamics(np.zeros(4), np.array([0.1]), 0.0)
    with pytest.raises(ValueError, match=r"shape of dx = \(3, 1\)"):
        paper.tangent(POSE_A, np.array([0.1]), 0.0, np.zeros((3, 1)), 1.0)


def test_problem_with_two_parameters_solves_on_both_backends(tmp_path: Path) -> None:
    problem = oscillator(tmp_path)
    # The RK4 adjoint (m = 2) and CVODES agree with the gradient of J by differences.
    rk4 = nidmpc.Solver(problem, backend="rk4", rk4_steps=200)
    cvodes = nidmpc.Solver(problem, backend="cvodes", rtol=1e-10, atol=1e-12)
    x0, p, dt = np.array([1.0, 0.0]), np.array([2.0, 0.5]), 1.5
    a, b = rk4.evaluate(x0, 0.0, p, dt), cvodes.evaluate(x0, 0.0, p, dt)
    h = 1e-6
    fd = [
        (rk4.evaluate_cost(x0, 0.0, p + h * e, dt) - rk4.evaluate_cost(x0, 0.0, p - h * e, dt))
        / (2 * h)
        for e in np.eye(2)
    ]
    np.testing.assert_allclose(a.grad_p, fd, rtol=1e-6)
    np.testing.assert_allclose(b.grad_p, a.grad_p, rtol=1e-6)
    assert b.cost == pytest.approx(a.cost, rel=1e-8)
    assert nidmpc.Solver(problem).solve(x0, 0.0, p, dt).converged


def test_compiled_once_then_loaded_from_the_cache(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("NIDMPC_CACHE_DIR", str(tmp_path / "env"))
    assert cache_dir() == tmp_path / "env"
    first = oscillator(None)
    objects = list((tmp_path / "env").glob("*.so"))
    assert len(objects) == 1 and objects[0].name.startswith("oscillator-")
    stamp = objects[0].stat().st_mtime_ns
    second = oscillator(None)
    assert objects[0].stat().st_mtime_ns == stamp  # not compiled again
    assert list((tmp_path / "env").glob("*.so")) == objects
    assert (
        first.dynamics([1.0, 2.0], [3.0, 4.0], 0.0)[1]
        == second.dynamics([1.0, 2.0], [3.0, 4.0], 0.0)[1]
    )
    # Another expression is another object; the argument overrides the variable.
    oscillator(tmp_path / "arg", horizon_cost=lambda dt: 2 / dt)
    assert len(list((tmp_path / "arg").glob("*.so"))) == 1
    monkeypatch.delenv("NIDMPC_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache_dir() == tmp_path / "xdg" / "nidmpc"


def test_concurrent_compiles_of_one_problem_all_load(tmp_path: Path) -> None:
    results: list[object] = []

    def run() -> None:
        try:
            results.append(oscillator(tmp_path).param_dim)
        except Exception as error:  # reported below
            results.append(error)

    threads = [threading.Thread(target=run) for _ in range(3)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=120)
    assert results == [2, 2, 2]
    # Only the finished object (and its source) remain: the temporary files were renamed.
    assert sorted(p.suffix for p in tmp_path.iterdir()) == [".c", ".so"]


def test_wrong_expressions_are_named(tmp_path: Path) -> None:
    with pytest.raises(
        ValueError, match=r"dynamics\(x, p, t\) returned shape \(1, 1\): expected \(2,\)"
    ):
        oscillator(tmp_path, dynamics=lambda x, p, t: x[0])
    with pytest.raises(ValueError, match=r"running_cost\(x, p, t\) returned shape \(2, 1\)"):
        oscillator(tmp_path, running_cost=lambda x, p, t: x)
    stray = ca.SX.sym("k")
    with pytest.raises(ValueError, match=r"running_cost\(x, p, t\) depends on symbols \['k'\]"):
        oscillator(tmp_path, running_cost=lambda x, p, t: stray * x[0] ** 2)
    with pytest.raises(ValueError, match=r"horizon_cost\(dt\) depends on symbols"):
        oscillator(tmp_path, horizon_cost=lambda dt: 1 / dt + ca.SX.sym("z"))
    with pytest.raises(ValueError, match="dynamics\\(x, p, t\\) returned str"):
        oscillator(tmp_path, dynamics=lambda x, p, t: "x")
    with pytest.raises(TypeError, match="running_cost: expected a callable"):
        oscillator(tmp_path, running_cost=3.0)
    with pytest.raises(ValueError, match="parameter_lower_bound has 1 entries"):
        oscillator(tmp_path, parameter_lower_bound=[0.0])
    assert not list(tmp_path.glob("*.so"))


def test_compile_and_load_failures_are_reported(tmp_path: Path) -> None:
    with pytest.raises(RuntimeError, match="compiling problem 'oscillator' failed"):
        oscillator(tmp_path, compiler="false")
    with pytest.raises(RuntimeError, match="not found on PATH"):
        oscillator(tmp_path, compiler="no-such-compiler-nidmpc")
    assert not list(tmp_path.iterdir())  # nothing half-written is left behind
    with pytest.raises(RuntimeError, match="cannot load compiled problem"):
        nidmpc.CompiledProblem(str(tmp_path / "missing.so"))
    source = tmp_path / "empty.c"
    source.write_text("int nothing_here(void) { return 0; }\n")
    subprocess.run(
        ["cc", "-shared", "-fPIC", "-o", str(tmp_path / "empty.so"), str(source)], check=True
    )
    with pytest.raises(RuntimeError, match="no entry point nidmpc_get_problem_v1"):
        nidmpc.CompiledProblem(str(tmp_path / "empty.so"))


@pytest.mark.timeout(120)
@pytest.mark.parametrize("backend", ["rk4", "cvodes"])
def test_fleet_of_compiled_problems_matches_the_fleet_of_tracking_problems(
    paper: nidmpc.CompiledProblem, backend: str
) -> None:
    # The tolerances of the single-solver tests above: RK4 sweeps agree to rounding, so the
    # optima to 1e-9 and J to 1e-12; CVODES chooses its steps from values that differ in the last
    # bits. Where a robot's gradient norm ends within rounding of the tolerance, one of the
    # two may stop by a failed line search instead: robots are compared where both converged.
    options: dict[str, object] = {"rtol": 1e-10, "atol": 1e-12} if backend == "cvodes" else {}
    n = 24 if backend == "rk4" else 6
    rng = np.random.default_rng(3)
    poses = np.column_stack(
        [rng.uniform(-0.5, 0.5, n), rng.uniform(-0.3, 0.3, n), rng.uniform(-np.pi, np.pi, n)]
    )
    tolerance = 1e-8 if backend == "rk4" else 1e-6  # CVODES's gradients are rounder
    settings = nidmpc.SolverSettings(p_lower=[0.01], p_upper=[0.5], tolerance=tolerance)
    hand = nidmpc.FleetSolver(
        nidmpc.TrackingProblem(), settings, count=n, backend=backend, **options
    )
    symbolic = nidmpc.FleetSolver(paper, settings, count=n, threads=2, backend=backend, **options)
    tol, cost_tol = (1e-9, 1e-12) if backend == "rk4" else (1e-6, 1e-8)
    a, b = hand.solve(poses, 0.0), symbolic.solve(poses, 0.0)
    for k in range(3):
        done = int(nidmpc.SolverStatus.converged)
        converged = (a.status == done) & (b.status == done)
        assert converged.mean() > 0.8, (k, a.status, b.status)
        np.testing.assert_allclose(b.l[converged], a.l[converged], rtol=0, atol=tol)
        np.testing.assert_allclose(b.dt[converged], a.dt[converged], rtol=0, atol=tol)
        np.testing.assert_allclose(b.cost[converged], a.cost[converged], rtol=cost_tol)
        assert np.isnan(b.v).all() and np.isnan(b.w).all()  # no tracking controller to map
        assert not b.failures
        poses = poses + 0.001
        a, b = (f.step(poses, 0.033 * (k + 1), max_iterations=50) for f in (hand, symbolic))


@pytest.fixture(scope="session")
def vehicle(cache: Path) -> nidmpc.CompiledProblem:
    """The 6-state vehicle of examples/own_problem (n = 6, m = 2, fixed sizes in the solver)."""
    sys.path.insert(0, str(EXAMPLES))
    try:
        import vehicle as example
    finally:
        sys.path.remove(str(EXAMPLES))
    return example.problem(cache)  # type: ignore[no-any-return]


@pytest.fixture(scope="session")
def chain(cache: Path) -> nidmpc.CompiledProblem:
    """Two damped oscillators and a driven lag (n = 5, m = 3: sizes the solver keeps dynamic)."""
    return compile_problem(
        5,
        3,
        dynamics=lambda x, p, t: [
            x[1],
            -p[0] * x[0] - p[1] * x[1] + x[2],
            x[3],
            -p[2] * x[2] - x[3],
            -x[4] + ca.sin(t),
        ],
        running_cost=lambda x, p, t: x[0] ** 2 + x[2] ** 2 + x[4] ** 2 + 0.1 * ca.sumsqr(p),
        horizon_cost=lambda dt: 1 / dt,
        name="chain",
        cache=cache,
    )


FLEET_STARTS = {
    "vehicle": (np.array([0.0, 1.0, 0.0, 10.0, 0.0, 0.0]), np.array([0.1, 0.5]), 2.0),
    "chain": (np.array([1.0, 0.0, 0.5, 0.0, 0.2]), np.array([1.0, 1.0, 1.0]), 1.0),
}


@pytest.mark.timeout(120)
@pytest.mark.parametrize("threads", [1, 2])
@pytest.mark.parametrize("backend", ["rk4", "cvodes"])
@pytest.mark.parametrize("name", ["vehicle", "chain"])
def test_fleet_of_a_compiled_problem_equals_one_solver_per_robot(
    request: pytest.FixtureRequest, name: str, backend: str, threads: int
) -> None:
    # Each robot of the fleet runs exactly as a Solver of its own: the same floating-point
    # operations, so the same bits, whatever the backend and the thread count.
    problem = request.getfixturevalue(name)
    x0, p0, dt0 = FLEET_STARTS[name]
    n, m, count = len(x0), len(p0), 4
    rng = np.random.default_rng(11)
    states = x0 + rng.normal(0.0, 0.1, (count, n))
    starts = p0 + rng.uniform(0.0, 0.2, (count, m))
    fleet = nidmpc.FleetSolver(problem, count=count, threads=threads, backend=backend)
    solvers = [nidmpc.Solver(problem, backend=backend) for _ in range(count)]
    assert (fleet.state_dim, fleet.param_dim) == (n, m)
    result = fleet.solve(states, 0.0, p0=starts, dt0=dt0)
    singles = [s.solve(states[i], 0.0, starts[i], dt0) for i, s in enumerate(solvers)]
    for k in range(4):
        assert result.p.shape == (count, m) and result.grad_p.shape == (count, m)
        assert not result.failures
        for i, single in enumerate(singles):
            np.testing.assert_array_equal(result.p[i], single.p)
            np.testing.assert_array_equal(result.grad_p[i], single.grad_p)
            assert result.dt[i] == single.dt and result.cost[i] == single.cost
            assert result.grad_dt[i] == single.grad_dt
            assert result.iterations[i] == single.iterations
            assert result.sweeps[i] == single.sweeps
            assert result.status[i] == int(single.status)
        np.testing.assert_array_equal(result.l, result.p[:, 0])
        np.testing.assert_array_equal(result.grad_l, result.grad_p[:, 0])
        assert np.isnan(result.v).all() and np.isnan(result.w).all()  # no tracking controller
        states = states + 0.01
        t = 0.033 * (k + 1)
        result = fleet.step(states, t, max_iterations=5)
        singles = [s.step(states[i], t, max_iterations=5) for i, s in enumerate(solvers)]


def test_fleet_start_parameters_broadcast_and_states_go_by_keyword(
    vehicle: nidmpc.CompiledProblem,
) -> None:
    x0, p0, dt0 = FLEET_STARTS["vehicle"]
    states = np.array([x0, x0 + 0.05, x0 - 0.05])
    a = nidmpc.FleetSolver(vehicle, count=3).solve(states, 0.0, p0=p0, dt0=dt0)
    b = nidmpc.FleetSolver(vehicle, count=3).solve(
        states=states, t0=0.0, p0=np.tile(p0, (3, 1)), dt0=[dt0] * 3
    )
    for field in ("p", "grad_p", "dt", "cost", "grad_dt", "iterations", "status"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field), err_msg=field)
    fleet = nidmpc.FleetSolver(vehicle, count=3)
    fleet.solve(states, 0.0, p0=p0, dt0=dt0)
    by_keyword = fleet.step(states=states + 0.01, t0=0.033, active=np.array([True, False, True]))
    assert list(by_keyword.updated) == [True, False, True]
    # A fleet of TrackingProblems has m = 1: p is l as a column, l0 and p0 say the same.
    poses = np.array([POSE_A, POSE_A + 0.1])
    by_l0 = nidmpc.FleetSolver(nidmpc.TrackingProblem(), count=2).solve(
        poses, 0.0, l0=np.array([0.078, 0.1])
    )
    by_p0 = nidmpc.FleetSolver(nidmpc.TrackingProblem(), count=2).solve(
        poses, 0.0, p0=np.array([[0.078], [0.1]])
    )
    assert by_l0.p.shape == (2, 1) and not by_l0.failures
    np.testing.assert_array_equal(by_l0.p[:, 0], by_l0.l)
    np.testing.assert_array_equal(by_p0.p, by_l0.p)
    np.testing.assert_array_equal(by_p0.grad_p[:, 0], by_l0.grad_l)
    np.testing.assert_array_equal(by_p0.v, by_l0.v)


def test_fleet_robots_share_their_sizes(
    paper: nidmpc.CompiledProblem, vehicle: nidmpc.CompiledProblem, cache: Path
) -> None:
    mixed = nidmpc.FleetSolver([paper, nidmpc.TrackingProblem()])  # 3 states, 1 parameter each
    assert len(mixed) == 2 and mixed.problem(0) is paper
    with pytest.raises(
        ValueError,
        match=r"problems\[1\]: CompiledProblem 'oscillator' has 2 states and 2 parameters, "
        r"problems\[0\] \(CompiledProblem 'paper_tracking'\) 3 states and 1 parameter: the "
        r"robots of one fleet share n and m",
    ):
        nidmpc.FleetSolver([paper, oscillator(cache)])
    with pytest.raises(
        ValueError,
        match=r"problems\[2\]: CompiledProblem 'vehicle' has 6 states and 2 parameters, "
        r"problems\[0\] \(TrackingProblem\) 3 states and 1 parameter",
    ):
        nidmpc.FleetSolver([nidmpc.TrackingProblem(), nidmpc.TrackingProblem(), vehicle])
    with pytest.raises(ValueError, match="count: required"):
        nidmpc.FleetSolver(paper)


def test_fleet_shapes_are_named(vehicle: nidmpc.CompiledProblem) -> None:
    x0, p0, _ = FLEET_STARTS["vehicle"]
    fleet = nidmpc.FleetSolver(vehicle, count=4)
    states = np.tile(x0, (4, 1))
    calls: list[tuple[Callable[[], object], str]] = [
        (
            lambda: fleet.solve(np.zeros((4, 3)), 0.0, p0=p0),
            r"^states: expected shape \(N, 6\) with N = 4, got \(4, 3\)$",
        ),
        (
            lambda: fleet.solve(states=states[:3], t0=0.0, p0=p0),
            r"^states: expected shape \(N, 6\) with N = 4, got \(3, 6\)$",
        ),
        (
            lambda: fleet.solve(states, 0.0, p0=np.array([0.1, 0.5, 1.0])),
            r"^p0: expected shape \(N, 2\) with N = 4, or \(2,\) for every robot, got \(3,\)$",
        ),
        (
            lambda: fleet.solve(states, 0.0, p0=np.zeros((4, 3))),
            r"^p0: expected shape \(N, 2\) .* got \(4, 3\)$",
        ),
        (lambda: fleet.solve(states, 0.0), r"^p0: required for problems of 2 parameters"),
        (lambda: fleet.solve(states, 0.0, 0.1), r"^l0: the problems of this fleet have 2 param"),
        (
            lambda: fleet.solve(states, 0.0, p0=np.array([0.1, np.nan])),
            r"^p0 = .*nan.*: expected finite",
        ),
        (
            lambda: fleet.solve(states, 0.0, p0=p0, dt0=np.array([1.0, 2.0])),
            r"^dt0 has 2 entries",
        ),
    ]
    for call, match in calls:
        with pytest.raises(ValueError, match=match):
            call()
    fleet.solve(states, 0.0, p0=p0)
    with pytest.raises(ValueError, match=r"^states: expected shape \(N, 6\) .* got \(6,\)$"):
        fleet.step(x0, 0.033)
    tracking = nidmpc.FleetSolver(nidmpc.TrackingProblem(), count=3)
    with pytest.raises(ValueError, match=r"^poses: expected shape \(N, 3\) with N = 3, got \(2,"):
        tracking.solve(np.zeros((2, 3)), 0.0)
    with pytest.raises(ValueError, match=r"^l0 and p0: give one of them"):
        tracking.solve(np.zeros((3, 3)), 0.0, l0=0.1, p0=0.1)
    with pytest.raises(ValueError, match=r"^l0: expected shape a scalar, \(N,\) or \(N, 1\)"):
        tracking.solve(np.zeros((3, 3)), 0.0, l0=np.array([0.1, 0.2]))
