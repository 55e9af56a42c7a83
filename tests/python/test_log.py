"""The loop's log (nidmpc.loop.log): written tick by tick, read back after a crash."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import nidmpc
from conftest import simulate
from nidmpc.control import (
    ReferenceTracker,
)
from nidmpc.loop import (
    LoopSettings,
    TickLog,
    read_log,
)
from nidmpc.loop.log import LOG_COLUMNS, LogChunks

ROBOT = nidmpc.RobotProfile.gritsbot()


@pytest.mark.timeout(10)
def test_log_reader_drops_a_truncated_line_and_an_incomplete_tick(tmp_path: Path) -> None:
    tracker = ReferenceTracker(ROBOT, [nidmpc.EllipseReference()] * 2, mode="static")
    simulate(tracker, ROBOT, [[0.4, 0.0, 1.5]] * 2, LoopSettings(duration=0.33), tmp_path)
    path = tmp_path / "ticks.csv"
    text = path.read_text()
    lines = text.splitlines(keepends=True)
    assert len(lines) == 1 + 2 * 10
    path.write_text("".join(lines[:-1]) + lines[-1][:40])  # half of the last tick's last row
    log = read_log(tmp_path)
    assert log.ticks == 9 and log.dropped == 2
    assert log.per_tick("tick").tolist() == list(range(9))


@pytest.mark.timeout(20)
def test_chunks_of_any_size_hold_the_whole_log_and_drop_the_same_rows(tmp_path: Path) -> None:
    tracker = ReferenceTracker(ROBOT, [nidmpc.EllipseReference()] * 3, mode="static")
    simulate(tracker, ROBOT, [[0.4, 0.0, 1.5]] * 3, LoopSettings(duration=0.66), tmp_path)
    path = tmp_path / "ticks.csv"
    lines = path.read_text().splitlines(keepends=True)
    lines.insert(7, "not,a,row\n")  # a row that does not parse
    path.write_text("".join(lines[:-1]))  # the last tick lacks its last row
    whole = read_log(tmp_path)
    assert whole.ticks == 19 and whole.dropped == 1 + 2
    for rows in (1, 2, 5, 64, 10_000):
        chunks = LogChunks(tmp_path, rows=rows)
        parts = list(chunks)
        assert max(part.rows for part in parts) < rows + 3  # whole ticks, bounded
        assert all(part.rows % 3 == 0 for part in parts)
        assert chunks.dropped == whole.dropped and chunks.robots == 3
        for name, values in whole.columns.items():
            joined = np.concatenate([p.columns[name] for p in parts])
            assert np.array_equal(joined, values, equal_nan=True)
        assert [s for p in parts for s in p.link] == whole.link


def test_a_quoted_controller_name_is_read_back(tmp_path: Path) -> None:
    values = {c: np.zeros(1) for c in LOG_COLUMNS[5:-4] if c != "link"}
    with TickLog(tmp_path / "ticks.csv", ['pmpc, "fast"']) as log:
        for k in range(3):
            log.write_tick(k, 0.033 * k, 0.0, values, ["ok"], 0.0, 0.0, 0.0, False)
    log_read = read_log(tmp_path)
    assert log_read.ticks == 3 and log_read.controller == ['pmpc, "fast"'] * 3


@pytest.mark.timeout(20)
def test_a_long_log_is_read_thinned_to_at_most_max_ticks_whole_ticks(tmp_path: Path) -> None:
    tracker = ReferenceTracker(ROBOT, [nidmpc.EllipseReference()] * 3, mode="static")
    simulate(tracker, ROBOT, [[0.4, 0.0, 1.5]] * 3, LoopSettings(duration=3.3), tmp_path)
    whole = read_log(tmp_path)
    assert whole.ticks == 100
    assert read_log(tmp_path, max_ticks=100).columns.keys() == whole.columns.keys()
    assert np.array_equal(read_log(tmp_path, max_ticks=100).columns["t"], whole.columns["t"])
    thin = read_log(tmp_path, max_ticks=30)  # every 4th tick: 25 of them (every 2nd: 50 > 30)
    keep = np.remainder(whole.columns["tick"], 4) == 0
    assert thin.ticks == 25 and thin.rows == 75
    for name, values in whole.columns.items():
        assert np.array_equal(thin.columns[name], values[keep], equal_nan=True), name
    assert thin.link == [s for s, k in zip(whole.link, keep, strict=True) if k]
    with pytest.raises(ValueError, match="max_ticks must be a positive integer"):
        read_log(tmp_path, max_ticks=0)


@pytest.mark.timeout(10)
def test_a_log_of_an_earlier_version_reads_with_its_stage_columns_nan(tmp_path: Path) -> None:
    tracker = ReferenceTracker(ROBOT, [nidmpc.EllipseReference()] * 2, mode="static")
    simulate(tracker, ROBOT, [[0.4, 0.0, 1.5]] * 2, LoopSettings(duration=0.33), tmp_path)
    path = tmp_path / "ticks.csv"
    stages = ("pose_read", "wheel_map", "send", "ack")
    assert LOG_COLUMNS[-len(stages) :] == stages
    simulated = read_log(tmp_path)
    for name in stages:  # no latency on a simulated plant
        assert np.all(np.isnan(simulated.columns[name])), name
    header, *rows = path.read_text().splitlines()
    # Stage values as a real-time run writes them, then the same log as an earlier version's.
    timed = [",".join([*row.split(",")[: -len(stages)], "0.001,0.002,0.003,0.004"]) for row in rows]
    path.write_text("\n".join([header, *timed]) + "\n")
    now = read_log(tmp_path)
    assert now.per_tick("send").tolist() == [0.003] * now.ticks
    earlier = [",".join(line.split(",")[: -len(stages)]) for line in [header, *timed]]
    path.write_text("\n".join(earlier) + "\n")
    log = read_log(tmp_path)
    assert log.ticks == now.ticks == 10 and log.dropped == 0
    for name in stages:
        assert np.all(np.isnan(log.columns[name])), name
    for name in ("x", "theta_true", "latency", "overrun"):
        assert np.array_equal(log.columns[name], now.columns[name]), name
    path.write_text("tick,t,oops\n")
    with pytest.raises(ValueError, match="is not the loop log's"):
        read_log(tmp_path)


def test_the_logs_numbers_are_pythons_repr_to_the_character() -> None:
    from nidmpc._core import float_rows_text

    rng = np.random.default_rng(3)
    special = [0.0, -0.0, 1.0, -1.0, 0.1, 1e-4, 1e-5, 9.9999e-5, 1e15, 1e16, 9999999999999998.0]
    special += [1e16 - 2.0, 123456789012345678.0, 5e-324, 2.2250738585072014e-308]
    special += [1.7976931348623157e308, -1.5e-300, 0.5, 2.5, 1234.5e-10]
    special += [np.inf, -np.inf, np.nan, -np.nan, 0.033, 1 / 3, 2 / 3, 100.0, 1e22, 1e-7, 123.456]
    bits = rng.integers(0, 2**64, 200_000, dtype=np.uint64, endpoint=False).view(np.float64)
    values = np.concatenate(
        (
            np.array(special),
            bits,
            rng.uniform(-10, 10, 100_000),
            rng.standard_normal(50_000) * 10.0 ** rng.integers(-12, 18, 50_000),
            np.round(rng.uniform(-1e6, 1e6, 50_000), rng.integers(0, 6)),
        )
    )
    table = values[: values.size // 8 * 8].reshape(-1, 8)
    expected = [",".join(map(repr, row)) for row in table.tolist()]
    assert float_rows_text(table) == expected
    assert float_rows_text(np.zeros((2, 0))) == ["", ""]
    assert float_rows_text(np.array([[1, 2]])) == ["1.0,2.0"]
    with pytest.raises(ValueError, match=r"expected a 2-D array .* got shape \(3,\)"):
        float_rows_text(np.zeros(3))
    with pytest.raises(ValueError, match="values: expected real numbers"):
        float_rows_text([["a"]])
