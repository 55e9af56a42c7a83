"""The run's summary kept incrementally (nidmpc.loop.summary) against the same statistics computed
on the whole log's arrays."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import nidmpc
from conftest import simulate
from nidmpc.control import ReferenceTracker
from nidmpc.loop import LoopSettings, TickLog, read_log
from nidmpc.loop.log import LOG_COLUMNS, LogChunks, LoopLog, summarize_log
from nidmpc.loop.summary import QUANTILE_RELATIVE_ERROR, Quantiles, SummaryAccumulator

ROBOT = nidmpc.RobotProfile.gritsbot()


def _finite(values: np.ndarray) -> np.ndarray:
    return values[np.isfinite(values)]


def _stat(values: np.ndarray, how: str) -> float:
    finite = _finite(values)
    if not finite.size:
        return math.nan
    return float({"mean": np.mean, "max": np.max, "last": lambda v: v[-1]}[how](finite))


def _timing(values: np.ndarray) -> dict[str, float]:
    finite = _finite(values) * 1e3
    if not finite.size:
        return {"count": 0.0, "mean": math.nan, "p50": math.nan, "p99": math.nan, "max": math.nan}
    return {
        "count": float(finite.size),
        "mean": float(np.mean(finite)),
        "p50": float(np.percentile(finite, 50)),
        "p99": float(np.percentile(finite, 99)),
        "max": float(np.max(finite)),
    }


def _reference(log: LoopLog) -> dict[str, Any]:
    """The summary's statistics straight from the whole log's arrays (NumPy, no accumulator)."""
    ticks = log.per_tick("tick")
    gaps = np.diff(ticks) - 1
    robots = []
    for i in range(log.robots):
        run, links = log.robot(i), log.robot_links(i)
        sent = run["sent"] > 0
        errors = [k for k, s in enumerate(links) if s not in ("ok", "stale", "busy", "pending")]
        w2 = run["w"][sent] ** 2
        robots.append(
            {
                "robot": i,
                "controller": log.robot_controller(i),
                "ticks": len(links),
                "sent": int(np.count_nonzero(sent)),
                "stale": int(np.count_nonzero(run["stale"] > 0)),
                "link_problems": sum(s not in ("ok", "stale") for s in links),
                "link_errors": len(errors),
                "link_busy": links.count("busy"),
                "link_late": links.count("pending"),
                "first_link_error_t": float(run["t"][errors[0]]) if errors else math.nan,
                "body_error_mean": _stat(run["body_error"], "mean"),
                "body_error_max": _stat(run["body_error"], "max"),
                "body_error_final": _stat(run["body_error"], "last"),
                "body_error_mean_after_10s": _stat(run["body_error"][run["t"] >= 10], "mean"),
                "nid_error_mean": _stat(run["nid_error"], "mean"),
                "nid_error_max": _stat(run["nid_error"], "max"),
                "nid_error_final": _stat(run["nid_error"], "last"),
                "l_mean": _stat(run["l"], "mean"),
                "dt_mean": _stat(run["dt"], "mean"),
                "w_rms": math.sqrt(_stat(w2, "mean")) if np.any(sent) else math.nan,
                "saturated_fraction": float(np.mean(run["saturated"][sent] > 0))
                if np.any(sent)
                else 0.0,
            }
        )
    return {
        "robots": log.robots,
        "ticks": int(ticks.size),
        "duration": float(log.per_tick("t")[-1]),
        "wall": float(log.per_tick("wall")[-1]),
        "time_scale": float(log.meta.get("time_scale", 1.0)),
        "period": float(log.meta.get("period", math.nan)),
        "overruns": int(np.count_nonzero(log.per_tick("overrun") > 0)),
        "missed": int(np.sum(gaps[gaps > 0])),
        "jitter_ms": _timing(log.per_tick("lateness")),
        "solve_ms": _timing(log.per_tick("solve_time")),
        "latency_ms": _timing(log.per_tick("latency")),
        "dropped_rows": log.dropped,
        "per_robot": robots,
    }


def _assert_matches(got: Any, want: Any, key: str = "") -> None:
    """Exact, but means to rounding and percentiles within the histogram's stated error."""
    if isinstance(want, dict):
        assert set(got) >= set(want), key
        for name in want:
            _assert_matches(got[name], want[name], name)
    elif isinstance(want, list):
        assert len(got) == len(want)
        for a, b in zip(got, want):
            _assert_matches(a, b, key)
    elif isinstance(want, float) and math.isnan(want):
        assert math.isnan(got), key
    elif key in ("p50", "p99"):
        assert got == pytest.approx(want, rel=QUANTILE_RELATIVE_ERROR), key
    elif "mean" in key or key == "w_rms":
        assert got == pytest.approx(want, rel=1e-12), key
    else:
        assert got == want, key


@pytest.mark.timeout(60)
def test_the_run_summary_and_the_chunked_read_match_the_whole_log(tmp_path: Path) -> None:
    refs = [nidmpc.EllipseReference(phase=p) for p in (0.0, 2.0, 4.0)]
    tracker = ReferenceTracker(ROBOT, refs, mode="pmpc_paper")
    starts = [[0.4, 0.0, 1.5], [0.0, 0.2, 3.0], [-0.3, -0.1, 0.0]]
    result = simulate(tracker, ROBOT, starts, LoopSettings(duration=12.0), tmp_path)
    want = _reference(read_log(tmp_path))
    assert want["ticks"] == 364 and want["robots"] == 3
    _assert_matches(result.summary, want)  # fed by TickLog during the run
    _assert_matches(summarize_log(tmp_path), want)  # the log read in chunks
    chunks = LogChunks(tmp_path, rows=7)  # chunk edges inside ticks
    accumulator = SummaryAccumulator(chunks.meta)
    for chunk in chunks:
        accumulator.add_rows(chunk.columns, chunk.controller, chunk.link)
    _assert_matches(accumulator.summary(dropped=chunks.dropped), want)


def _write(folder: Path) -> None:
    """A log of 2 robots with every link state, stale poses, NaN errors and missed deadlines."""
    states = ["ok", "stale", "busy", "pending", "LinkTimeout", "LinkClosed", "ok"]
    rng = np.random.default_rng(5)
    with TickLog(folder / "ticks.csv", ["a", "b"], meta={"period": 0.033}) as log:
        for k in [0, 1, 2, 5, 6, 7, 9, 10, 11, 12]:
            values = {c: rng.normal(size=2) for c in LOG_COLUMNS[5:-4] if c != "link"}
            values["sent"] = np.array([k % 3 != 0, True], dtype=float)
            values["stale"] = np.array([k % 3 == 0, False], dtype=float)
            values["saturated"] = np.array([k % 2, 1.0])
            values["body_error"] = np.array([np.nan if k == 12 else k, np.nan])
            link = [states[k % len(states)], states[(k + 3) % len(states)]]
            late = [0.0, np.nan, 1e-4][k % 3]
            log.write_tick(k, 0.033 * k, 0.033 * k, values, link, 1e-3 * k, late, 0.02, k == 2)


def test_link_states_nan_values_and_gaps_count_as_in_the_whole_log(tmp_path: Path) -> None:
    _write(tmp_path)
    want = _reference(read_log(tmp_path))
    assert want["missed"] == 3 and want["per_robot"][0]["link_errors"] > 0
    assert math.isnan(want["per_robot"][1]["body_error_mean"])
    _assert_matches(summarize_log(tmp_path), want)
    chunks = LogChunks(tmp_path, rows=3)
    accumulator = SummaryAccumulator()  # no run.json: the fleet from the robot column
    for chunk in chunks:
        accumulator.add_rows(chunk.columns, chunk.controller, chunk.link)
    _assert_matches(accumulator.summary(), {**want, "period": math.nan})


def test_quantiles_stay_within_their_stated_error_and_are_exact_for_one_value() -> None:
    rng = np.random.default_rng(11)
    values = np.concatenate([rng.lognormal(-1.0, 1.5, 50_000), [0.0, 0.0, np.nan, np.inf]])
    quantiles = Quantiles()
    for block in np.array_split(values, 37):
        quantiles.add(block)
    finite = values[np.isfinite(values)]
    for p in (0, 1, 50, 99, 99.9, 100):
        exact = float(np.percentile(finite, p))
        assert quantiles.percentile(p) == pytest.approx(exact, rel=QUANTILE_RELATIVE_ERROR, abs=0)
    assert quantiles.count == finite.size and quantiles.max == float(np.max(finite))
    same = Quantiles()
    for _ in range(1000):
        same.add_value(0.1)
    assert same.describe()["p50"] == same.describe()["p99"] == 0.1
    empty = Quantiles().describe()
    assert empty["count"] == 0 and math.isnan(empty["p50"])
