"""The paper's Sec. V experiment (nidmpc.experiments.paper) through the loop."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import nidmpc
from nidmpc.analysis.metrics import compute_metrics
from nidmpc.control.tracking import ReferenceTracker
from nidmpc.experiments.paper import ExperimentSettings, run_experiment, run_sweep
from nidmpc.loop.log import read_log
from nidmpc.plant.sim import Saturation

FloatArray = np.ndarray


def run_one(name: str, settings: ExperimentSettings, folder: Path) -> dict[str, FloatArray]:
    """Run the one controller ``name`` of the experiment; its logged columns."""
    run_experiment(replace(settings, controllers=(name,)), folder)
    return read_log(folder).robot(0)


def test_static_l_is_the_papers_value() -> None:
    assert ExperimentSettings().static_l == pytest.approx(0.0778, abs=1e-4)


def test_static_nid_point_converges_by_about_e_per_second(tmp_path: Path) -> None:
    settings = ExperimentSettings(
        duration=4.0, start_pose=(0.5, -0.1, 0.3), saturation=Saturation.NONE
    )
    record = run_one("static", settings, tmp_path)
    t, err = record["t"], record["nid_error"]
    per_tick = settings.profile.period
    for start in (0.0, 1.0, 2.0):
        k0 = round(start / per_tick)
        k1 = round((start + 1.0) / per_tick)
        rate = math.log(err[k0] / err[k1]) / (t[k1] - t[k0])
        assert rate == pytest.approx(1.0, rel=0.05)
    assert np.all(np.diff(err) < 0.0)


@pytest.mark.parametrize("mode", [Saturation.CLIPPED, Saturation.SCALED])
def test_saturation_caps_the_peak_wheel_speed(mode: Saturation, tmp_path: Path) -> None:
    # Start 0.4 m off the reference, facing away: the controller asks for far more than 20 rad/s.
    base = ExperimentSettings(duration=3.0, start_pose=(0.0, 0.0, math.pi))
    limit = base.profile.wheel_speed_limit
    free = run_one("static", replace(base, saturation=Saturation.NONE), tmp_path / "free")
    peak_free = np.max(np.abs([free["wheel_left_meas"], free["wheel_right_meas"]]))
    assert peak_free > 2 * limit
    capped = run_one("static", replace(base, saturation=mode), tmp_path / "capped")
    applied = np.abs([capped["wheel_left_meas"], capped["wheel_right_meas"]])
    assert np.max(applied) == pytest.approx(limit)
    assert compute_metrics(capped, 0.1, limit)["ticks_over_limit"] > 0


def test_bad_settings_raise_value_error() -> None:
    with pytest.raises(ValueError, match="l bounds"):
        ExperimentSettings(l_lower=0.5, l_upper=0.1)
    with pytest.raises(ValueError, match="beta"):
        ExperimentSettings(beta=1.0)
    with pytest.raises(ValueError, match="controller"):
        ExperimentSettings(controllers=("nope",))


@pytest.mark.parametrize("name", ["pmpc_paper", "pmpc_converged"])
def test_pmpc_keeps_l_and_dt_inside_their_bounds(name: str, tmp_path: Path) -> None:
    settings = ExperimentSettings(
        duration=3.0,
        l_lower=0.05,
        l_upper=0.3,
        dt_lower=0.2,
        dt_upper=3.0,
        l0=0.6,  # outside: the controller must project the first guess
        initial_max_iterations=20_000,
    )
    record = run_one(name, settings, tmp_path)
    ell, dt = record["l"], record["dt"]
    assert np.all(np.isfinite(ell)) and np.all(np.isfinite(dt))
    assert np.all((ell >= 0.05) & (ell <= 0.3))
    assert np.all((dt >= 0.2) & (dt <= 3.0))
    assert np.all(record["solve_time"] > 0.0)


def test_pmpc_paper_moves_l_by_at_most_one_gradient_step_per_tick(tmp_path: Path) -> None:
    record = run_one("pmpc_paper", ExperimentSettings(duration=2.0), tmp_path)
    assert np.all(record["iterations"][1:] <= 1)


def test_the_three_controllers_share_one_plant_and_one_log(tmp_path: Path) -> None:
    settings = ExperimentSettings(duration=1.0)
    result = run_experiment(settings, tmp_path)
    log = read_log(tmp_path)
    assert result.end == "completed" and log.robots == 3 and log.ticks == settings.ticks == 31
    assert [log.robot_controller(i) for i in range(3)] == list(settings.controllers)
    assert log.meta["experiment"]["beta"] == 0.01 and log.meta["source"] == "paper"
    for index in range(3):
        run = log.robot(index)
        np.testing.assert_array_equal(run["x_true"][0], settings.start_pose[0])
        # Without noise the controller saw the true pose.
        np.testing.assert_array_equal(run["x"], run["x_true"])


def test_pmpc_paper_start_reaches_the_optimum_of_alg_1_run_to_termination() -> None:
    """The decision: the first tick converges by projected BFGS, then Alg. 1 from there, instead
    of Alg. 1 alone from (l*, 1 s). Measured: both put l on its upper bound 0.5 m and dt within
    3.2e-3 s of each other (4.7689 against 4.7658 s, 7e-4 relative): Alg. 1 alone stops at its
    tolerance, 1e-4 on the projected gradient, short of the optimum that BFGS (tolerance 1e-6)
    reaches; BFGS takes 10 iterations where Alg. 1 alone takes 20,157."""
    settings = ExperimentSettings()
    robot = settings.robot
    pose = np.array([settings.start_pose])
    ours = ReferenceTracker(robot, [nidmpc.EllipseReference()], mode="pmpc_paper")
    ours.start(pose, 0.0)
    assert ours.initial is not None
    problem = nidmpc.TrackingProblem(robot, beta=settings.beta)
    alg1 = nidmpc.Solver(
        problem,
        nidmpc.SolverSettings(
            method=nidmpc.SolverMethod.gradient_descent,
            gamma_p=settings.gamma_p,
            gamma_dt=settings.gamma_dt,
            tolerance=settings.tolerance,
            max_iterations=settings.initial_max_iterations,
            p_lower=[settings.l_lower],
            p_upper=[settings.l_upper],
            dt_lower=settings.dt_lower,
            dt_upper=settings.dt_upper,
        ),
    )
    alone = alg1.solve(pose[0], 0.0, np.array([settings.static_l]), settings.dt0)
    assert str(alone.status).endswith("converged")
    assert float(ours.initial.l[0]) == pytest.approx(float(np.asarray(alone.p)[0]), abs=2e-5)
    assert float(ours.initial.dt[0]) == pytest.approx(float(alone.dt), abs=4e-3)
    assert int(alone.iterations) > 1000 * int(ours._initial.solve(pose, 0.0).iterations[0])


def test_pmpc_is_a_deprecated_name_of_pmpc_paper() -> None:
    robot = nidmpc.RobotProfile.gritsbot()
    with pytest.warns(DeprecationWarning, match="pmpc_paper"):
        tracker = ReferenceTracker(robot, [nidmpc.EllipseReference()], mode="pmpc")
    assert tracker.mode == "pmpc_paper"


def test_sweep_runs_every_pair_and_finds_the_bound_at_the_papers_beta(tmp_path: Path) -> None:
    base = ExperimentSettings(duration=3.0)
    rows = run_sweep(base, [0.01, 0.95], [0.5, 0.2], tmp_path)
    assert [(row["beta"], row["l_upper"]) for row in rows] == [
        (0.01, 0.5), (0.95, 0.5), (0.01, 0.2), (0.95, 0.2)
    ]  # fmt: skip
    # With the corrected cost and beta = 0.01 the optimum sits on the upper bound of l.
    assert rows[0]["l_at_upper_fraction"] > 0.9 and rows[2]["l_at_upper_fraction"] > 0.9
    assert rows[1]["l_mean"] < 0.2
    assert (tmp_path / "beta=0.95_l_upper=0.2" / "ticks.csv").exists()
