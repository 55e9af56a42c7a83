"""Metrics, the sweep table and the figures, read from loop logs (nidmpc.analysis)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from nidmpc.analysis import metrics
from nidmpc.analysis.metrics import (
    PaperMetrics,
    compute_metrics,
    paper_metrics,
    paper_metrics_log,
)
from nidmpc.analysis.plots import save_figures
from nidmpc.experiments.paper import ExperimentSettings, run_experiment
from nidmpc.loop.log import LogChunks, read_log
from nidmpc.loop.summary import QUANTILE_RELATIVE_ERROR
from nidmpc.plant.sim import Saturation


def test_metrics_on_a_run_without_solver(tmp_path: Path) -> None:
    settings = ExperimentSettings(duration=2.0, saturation=Saturation.NONE, controllers=("static",))
    run_experiment(settings, tmp_path)
    log = read_log(tmp_path)
    record = log.robot(0)
    values = compute_metrics(record, 0.1, settings.profile.wheel_speed_limit)
    assert values["l_mean"] == pytest.approx(settings.static_l)
    assert math.isnan(values["dt_mean"])
    assert math.isnan(values["solve_time_median_ms"])
    w = record["w"]
    assert values["w_rms"] == pytest.approx(float(np.sqrt(np.mean(w**2))))
    diff = record["wheel_right_cmd"] - record["wheel_left_cmd"]
    # |w_r - w_l| = (l_w / r_w) |w| (paper Sec. II).
    assert values["wheel_diff_peak"] == pytest.approx(6.0 * values["w_peak"])
    assert values["wheel_diff_peak"] == pytest.approx(float(np.max(np.abs(diff))))
    # Starting on the reference, the NID point starts l* ahead of it.
    assert record["nid_error"][0] == pytest.approx(settings.static_l)
    assert len(record["t"]) == settings.ticks == 61
    assert list(paper_metrics(log)) == ["static"]


def test_sharp_sides_are_the_ends_of_the_major_axis() -> None:
    t = np.array([0.0, 5.0, 15.0, 10 * math.pi, 50.0])
    np.testing.assert_array_equal(metrics.sharp_mask(t, 0.1), [True, True, False, True, False])


def test_sweep_flags_the_tradeoff_only_when_all_conditions_hold() -> None:
    good = {"l_at_upper_fraction": 0.0, "l_flat_mean": 0.05, "l_sharp_mean": 0.07,
            "dt_sharp_mean": 1.0, "dt_flat_mean": 2.0}  # fmt: skip
    assert metrics._tradeoff(good, static_l=0.078)
    assert not metrics._tradeoff({**good, "l_at_upper_fraction": 0.5}, static_l=0.078)
    assert not metrics._tradeoff({**good, "l_flat_mean": 0.08}, static_l=0.078)
    assert not metrics._tradeoff({**good, "dt_sharp_mean": 3.0}, static_l=0.078)
    # Both horizons pinned at the same bound is no trade-off, nor is a rounding difference.
    assert not metrics._tradeoff({**good, "dt_sharp_mean": 1.99}, static_l=0.078)
    assert not metrics._tradeoff({**good, "l_sharp_mean": 0.051}, static_l=0.078)


def test_true_pose_errors_are_used_when_the_plant_is_noisy(tmp_path: Path) -> None:
    settings = ExperimentSettings(
        duration=1.0, controllers=("static",), pose_noise_std=(0.01, 0.01, 0.0)
    )
    run_experiment(settings, tmp_path)
    run = read_log(tmp_path).robot(0)
    true_error = np.hypot(run["x_true"] - run["r_x"], run["y_true"] - run["r_y"])
    values = compute_metrics(run, 0.1, settings.profile.wheel_speed_limit)
    assert values["body_error_max"] == pytest.approx(float(np.max(true_error)))
    assert not np.allclose(run["body_error"], true_error)


def test_figures_are_drawn_from_a_log(tmp_path: Path) -> None:
    run_experiment(ExperimentSettings(duration=0.5), tmp_path)
    written = save_figures(read_log(tmp_path), tmp_path)
    import matplotlib.image

    assert {p.stem for p in written} == {
        "angular_velocity", "path", "tracking_error", "wheel_speeds", "parameter_and_horizon"
    }  # fmt: skip
    for path in written:
        image = matplotlib.image.imread(path)
        assert image.ndim == 3 and image.shape[0] > 100


def test_stale_ticks_are_left_out_of_the_error_statistics(tmp_path: Path) -> None:
    run_experiment(ExperimentSettings(duration=1.0, controllers=("static",)), tmp_path)
    run = dict(read_log(tmp_path).robot(0))
    for name in ("x_true", "body_error", "nid_error"):
        run[name] = run[name].copy()
    run["x_true"][:] = np.nan  # a real plant: no true pose, errors of the pose seen
    run["body_error"][3] = np.nan  # a stale tick
    run["nid_error"][3] = np.nan
    values = compute_metrics(run, 0.1, 20.0)
    kept = np.delete(run["body_error"], 3)
    assert values["body_error_mean"] == pytest.approx(float(np.mean(kept)))
    assert values["nid_error_max"] == pytest.approx(float(np.max(np.delete(run["nid_error"], 3))))


def test_sweep_figure_draws_l_and_dt_per_upper_bound(tmp_path: Path) -> None:
    from nidmpc.analysis.plots import plot_sweep

    rows = [
        {
            "l_upper": upper,
            "beta": beta,
            "l_flat_mean": 0.1 * upper,
            "l_sharp_mean": 0.2 * upper,
            "dt_flat_mean": 1.0,
            "dt_sharp_mean": 2.0,
        }
        for upper in (0.1, 0.5)
        for beta in (0.01, 0.5, 0.95)
    ]
    path = plot_sweep(rows, tmp_path / "sweep.png", static_l=0.078)
    assert path.exists() and path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.timeout(60)
def test_metrics_read_in_chunks_equal_the_metrics_of_the_whole_log(tmp_path: Path) -> None:
    settings = ExperimentSettings(duration=11.0, pose_noise_std=(0.01, 0.01, 0.0))
    run_experiment(settings, tmp_path)
    want = paper_metrics(read_log(tmp_path))
    assert len(want) == 3
    chunks = LogChunks(tmp_path, rows=5)
    streamed = PaperMetrics(chunks.meta)
    for chunk in chunks:
        streamed.add(chunk)
    for got in (streamed.metrics(), paper_metrics_log(tmp_path)):
        assert list(got) == list(want)
        for name, values in want.items():
            for key, value in values.items():
                if math.isnan(value):
                    assert math.isnan(got[name][key]), key
                elif key == "solve_time_median_ms":
                    assert got[name][key] == pytest.approx(value, rel=QUANTILE_RELATIVE_ERROR)
                else:
                    assert got[name][key] == pytest.approx(value, rel=1e-12), key
