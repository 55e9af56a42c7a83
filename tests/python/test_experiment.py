"""The Sec. V experiment on short runs: controllers, metrics, outputs and the command."""

from __future__ import annotations

import argparse
import csv
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from nidmpc import experiment
from nidmpc.cli import COMMANDS, Command, build_parser, main
from nidmpc.experiment import (
    EllipseTrack,
    ExperimentSettings,
    StaticController,
    compute_metrics,
    nid_control,
    optimal_static_l,
    run_controller,
)
from nidmpc.sim import PlantProfile, Saturation


def _has_solver() -> bool:
    try:
        import nidmpc
    except ImportError:
        return False
    return all(hasattr(nidmpc, n) for n in ("Solver", "SolverSettings", "TrackingProblem"))


needs_solver = pytest.mark.skipif(not _has_solver(), reason="nidmpc._core has no Solver yet")


def test_static_l_is_the_papers_value() -> None:
    assert optimal_static_l(0.99, PlantProfile.gritsbot()) == pytest.approx(0.078, abs=5e-4)
    assert ExperimentSettings().static_l == pytest.approx(0.0778, abs=1e-4)


def test_nid_control_inverts_r_l() -> None:
    pose = np.array([0.3, -0.1, 2.0])
    r, rdot = np.array([0.1, 0.2]), np.array([-0.03, 0.01])
    ell = 0.07
    v, w, x_si = nid_control(pose, ell, r, rdot)
    c, s = math.cos(pose[2]), math.sin(pose[2])
    # R_l(theta) [v, w] must give back u_si = r - x_si + rdot.
    u_si = np.array([c * v - ell * s * w, s * v + ell * c * w])
    np.testing.assert_allclose(u_si, r - x_si + rdot, atol=1e-15)
    np.testing.assert_allclose(x_si, pose[:2] + ell * np.array([c, s]))


def test_static_nid_point_converges_by_about_e_per_second() -> None:
    settings = ExperimentSettings(
        duration=4.0, start_pose=(0.5, -0.1, 0.3), saturation=Saturation.NONE, controllers=()
    )
    record = run_controller(StaticController(settings.static_l), settings)
    t, err = record["t"], record["nid_error"]
    per_tick = settings.profile.period
    for start in (0.0, 1.0, 2.0):
        k0 = round(start / per_tick)
        k1 = round((start + 1.0) / per_tick)
        rate = math.log(err[k0] / err[k1]) / (t[k1] - t[k0])
        assert rate == pytest.approx(1.0, rel=0.05)
    assert np.all(np.diff(err) < 0.0)


@pytest.mark.parametrize("mode", [Saturation.CLIPPED, Saturation.SCALED])
def test_saturation_caps_the_peak_wheel_speed(mode: Saturation) -> None:
    # Start 0.4 m off the reference, facing away: the controller asks for far more than 20 rad/s.
    base = ExperimentSettings(duration=3.0, start_pose=(0.0, 0.0, math.pi), controllers=())
    limit = base.profile.wheel_speed_limit
    free = run_controller(
        StaticController(base.static_l), replace(base, saturation=Saturation.NONE)
    )
    peak_free = np.max(np.abs([free["wheel_left"], free["wheel_right"]]))
    assert peak_free > 2 * limit
    capped = run_controller(StaticController(base.static_l), replace(base, saturation=mode))
    applied = np.abs([capped["wheel_left"], capped["wheel_right"]])
    assert np.max(applied) == pytest.approx(limit)
    assert compute_metrics(capped)["ticks_over_limit"] > 0
    assert np.all(capped["saturated"][np.max(applied, axis=0) >= limit * (1 - 1e-12)] == 1.0)


def test_metrics_on_a_run_without_solver() -> None:
    settings = ExperimentSettings(duration=2.0, saturation=Saturation.NONE, controllers=())
    record = run_controller(StaticController(settings.static_l), settings)
    metrics = compute_metrics(record)
    assert metrics["l_mean"] == pytest.approx(settings.static_l)
    assert math.isnan(metrics["dt_mean"])
    assert math.isnan(metrics["solve_time_median_ms"])
    w = record["w"]
    assert metrics["w_rms"] == pytest.approx(float(np.sqrt(np.mean(w**2))))
    diff = record["wheel_right_cmd"] - record["wheel_left_cmd"]
    # |w_r - w_l| = (l_w / r_w) |w| (paper Sec. II).
    assert metrics["wheel_diff_peak"] == pytest.approx(6.0 * metrics["w_peak"])
    assert metrics["wheel_diff_peak"] == pytest.approx(float(np.max(np.abs(diff))))
    # Starting on the reference, the NID point starts l* ahead of it.
    assert record["nid_error"][0] == pytest.approx(settings.static_l)
    assert len(record) == settings.ticks == 61


def test_sharp_sides_are_the_ends_of_the_major_axis() -> None:
    track = EllipseTrack()
    t = np.array([0.0, 5.0, 15.0, 10 * math.pi, 50.0])
    np.testing.assert_array_equal(experiment.sharp_mask(t, track), [True, True, False, True, False])


def test_bad_settings_raise_value_error() -> None:
    with pytest.raises(ValueError, match="l bounds"):
        ExperimentSettings(l_lower=0.5, l_upper=0.1)
    with pytest.raises(ValueError, match="beta"):
        ExperimentSettings(beta=1.0)
    with pytest.raises(ValueError, match="controller"):
        ExperimentSettings(controllers=("nope",))


@needs_solver
@pytest.mark.parametrize("name", ["pmpc_paper", "pmpc_converged"])
def test_pmpc_keeps_l_and_dt_inside_their_bounds(name: str) -> None:
    settings = ExperimentSettings(
        duration=3.0,
        l_lower=0.05,
        l_upper=0.3,
        dt_lower=0.2,
        dt_upper=3.0,
        l0=0.6,  # outside: the controller must project the first guess
        initial_max_iterations=20_000,
        controllers=(name,),
    )
    record = run_controller(experiment.make_controller(name, settings), settings)
    ell, dt = record["l"], record["dt"]
    assert np.all(np.isfinite(ell)) and np.all(np.isfinite(dt))
    assert np.all((ell >= 0.05) & (ell <= 0.3))
    assert np.all((dt >= 0.2) & (dt <= 3.0))
    assert np.all(record["solve_time"] > 0.0)


@needs_solver
def test_pmpc_paper_moves_l_by_at_most_one_gradient_step_per_tick() -> None:
    settings = ExperimentSettings(duration=2.0, controllers=("pmpc_paper",))
    record = run_controller(experiment.make_controller("pmpc_paper", settings), settings)
    assert np.all(record["iterations"][1:] <= 1)


def _read_csv(path: Path) -> list[dict[str, str]]:
    with path.open(newline="", encoding="utf-8") as handle:
        return list(csv.DictReader(handle))


def test_paper_command_writes_every_output_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    controllers = "static,pmpc_paper,pmpc_converged" if _has_solver() else "static"
    out = tmp_path / "paper"
    status = main(
        ["paper", "--duration", "1.0", "--controllers", controllers, "--output", str(out)]
    )
    assert status == 0
    printed = capsys.readouterr()
    assert str(out.resolve()) in printed.out
    assert "mean ||xbar - r|| (m)" in printed.out
    names = controllers.split(",")
    for name in names:
        rows = _read_csv(out / f"ticks_{name}.csv")
        assert len(rows) == 31
        assert float(rows[0]["t"]) == 0.0
        assert set(experiment.COLUMNS) <= set(rows[0])
    with np.load(out / "runs.npz") as runs:
        for name in names:
            assert runs[f"{name}/w"].shape == (31,)
    metrics = _read_csv(out / "metrics.csv")
    assert [row["controller"] for row in metrics] == names
    assert "| mean l (m) |" in (out / "metrics.md").read_text(encoding="utf-8")
    assert '"beta": 0.01' in (out / "settings.json").read_text(encoding="utf-8")
    figures = ["angular_velocity", "path", "tracking_error", "wheel_speeds"]
    if _has_solver():
        figures.append("parameter_and_horizon")
    import matplotlib.image

    for figure in figures:
        image = matplotlib.image.imread(out / f"{figure}.png")
        assert image.ndim == 3 and image.shape[0] > 100


def test_progress_bar_reports_every_run(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    main(["paper", "--duration", "0.5", "--controllers", "static", "--no-figures",
          "--output", str(tmp_path)])  # fmt: skip
    err = capsys.readouterr().err
    assert "static" in err and "100.0 %" in err and "16/16" in err


def test_a_new_subcommand_is_one_registration() -> None:
    calls: list[int] = []

    def add(parser: argparse.ArgumentParser) -> None:
        parser.add_argument("--count", type=int, default=1)

    def handler(args: argparse.Namespace) -> int:
        calls.append(args.count)
        return 0

    parser = build_parser([*COMMANDS, Command("count", "count things", add, handler)])
    args = parser.parse_args(["count", "--count", "3"])
    assert args.handler(args) == 0
    assert calls == [3]
    assert {c.name for c in COMMANDS} >= {"paper", "sweep", "run"}


def test_sweep_flags_the_tradeoff_only_when_all_conditions_hold() -> None:
    good = {"l_at_upper_fraction": 0.0, "l_flat_mean": 0.05, "l_sharp_mean": 0.07,
            "dt_sharp_mean": 1.0, "dt_flat_mean": 2.0}  # fmt: skip
    assert experiment._tradeoff(good, static_l=0.078)
    assert not experiment._tradeoff({**good, "l_at_upper_fraction": 0.5}, static_l=0.078)
    assert not experiment._tradeoff({**good, "l_flat_mean": 0.08}, static_l=0.078)
    assert not experiment._tradeoff({**good, "dt_sharp_mean": 3.0}, static_l=0.078)
    # Both horizons pinned at the same bound is no trade-off, nor is a rounding difference.
    assert not experiment._tradeoff({**good, "dt_sharp_mean": 1.99}, static_l=0.078)
    assert not experiment._tradeoff({**good, "l_sharp_mean": 0.051}, static_l=0.078)


@needs_solver
def test_controller_law_and_wheel_map_agree_with_the_library() -> None:
    import nidmpc

    profile = nidmpc.RobotProfile.gritsbot()
    pose = np.array([0.3, -0.1, 2.0])
    r, rdot = np.array([0.1, 0.2]), np.array([-0.03, 0.01])
    v, w, x_si = nid_control(pose, 0.07, r, rdot)
    np.testing.assert_allclose(nidmpc.nid_point(pose[None, :], 0.07)[0], x_si, atol=1e-15)
    u_x = nidmpc.si_to_unicycle(pose[None, :], (r - x_si + rdot)[None, :], 0.07)[0]
    np.testing.assert_allclose(u_x, [v, w], rtol=1e-12)
    from nidmpc.sim import wheels_from_unicycle

    np.testing.assert_allclose(
        nidmpc.unicycle_to_wheels(np.array([[v, w]]), profile)[0],
        wheels_from_unicycle(v, w, profile),
        rtol=1e-12,
    )
    assert nidmpc.optimal_static_l(0.99, profile) == pytest.approx(optimal_static_l(0.99, profile))


@needs_solver
def test_sweep_runs_every_pair_and_finds_the_bound_at_the_papers_beta() -> None:
    base = ExperimentSettings(duration=3.0)
    rows = experiment.run_sweep(base, [0.01, 0.95], [0.5, 0.2])
    assert [(row["beta"], row["l_upper"]) for row in rows] == [
        (0.01, 0.5), (0.95, 0.5), (0.01, 0.2), (0.95, 0.2)
    ]  # fmt: skip
    # With the corrected cost and beta = 0.01 the optimum sits on the upper bound of l.
    assert rows[0]["l_at_upper_fraction"] > 0.9 and rows[2]["l_at_upper_fraction"] > 0.9
    assert rows[1]["l_mean"] < 0.2
