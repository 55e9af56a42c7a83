"""Where a sweep's runs go (nidmpc.experiments.executor): a process pool and a Dask cluster give
the sequential sweep's rows and logs bit for bit; bad workers and schedulers get clear errors."""

from __future__ import annotations

import io
import socket
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from nidmpc.experiments.executor import SequentialExecutor, make_executor
from nidmpc.experiments.paper import ExperimentSettings, run_sweep
from nidmpc.loop.log import REAL_TIME_COLUMNS, read_log

BASE = ExperimentSettings(duration=2.0)
BETAS = [0.01, 0.95]
L_UPPERS = [0.5, 0.2]
FOLDERS = [f"beta={b:g}_l_upper={u:g}" for u in L_UPPERS for b in BETAS]
NO_DASK = "dask.distributed is not installed (pip install '.[cluster]')"
REAL_TIME = set(REAL_TIME_COLUMNS)


def _table(rows: list[dict[str, float]]) -> np.ndarray:
    return np.array([[row[key] for key in sorted(row)] for row in rows])


def _same_sweep(
    rows: list[dict[str, float]], folder: Path, sequential: tuple[list[dict[str, float]], Path]
) -> None:
    """``rows`` and every run's log under ``folder`` equal the sequential sweep's, bit for bit
    (NaN where it has NaN); the timing columns of the logs are real time and left out."""
    expected_rows, expected_folder = sequential
    assert [sorted(row) for row in rows] == [sorted(row) for row in expected_rows]
    assert np.array_equal(_table(rows), _table(expected_rows), equal_nan=True)
    for name in FOLDERS:
        got, expected = read_log(folder / name).robot(0), read_log(expected_folder / name).robot(0)
        assert got.keys() == expected.keys()
        for column in expected.keys() - REAL_TIME:
            assert np.array_equal(got[column], expected[column], equal_nan=True), (name, column)


@pytest.fixture(scope="module")
def sequential(tmp_path_factory: pytest.TempPathFactory) -> tuple[list[dict[str, float]], Path]:
    folder = tmp_path_factory.mktemp("sequential")
    return run_sweep(BASE, BETAS, L_UPPERS, folder), folder


def test_a_process_pool_gives_the_sequential_sweep(
    tmp_path: Path, sequential: tuple[list[dict[str, float]], Path]
) -> None:
    stream = io.StringIO()
    with make_executor(workers=2) as executor:
        rows = run_sweep(BASE, BETAS, L_UPPERS, tmp_path, progress=stream, executor=executor)
    _same_sweep(rows, tmp_path, sequential)
    # The runs' own progress displays stay in the workers; one line per run comes back, in order.
    assert stream.getvalue().splitlines() == [
        f"sweep: run {i + 1}/4 done ({name})" for i, name in enumerate(FOLDERS)
    ]
    # beta = 0.01 pins l at its bound, beta = 0.95 does not: the runs really differ.
    assert rows[0]["l_at_upper_fraction"] > 0.9 > rows[1]["l_at_upper_fraction"]


@pytest.fixture(scope="module")
def cluster() -> Iterator[str]:
    """A two-worker Dask LocalCluster of processes on 127.0.0.1; its scheduler's address."""
    distributed = pytest.importorskip("distributed", reason=NO_DASK)
    with distributed.LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        scheduler_port=0,
        dashboard_address=None,
    ) as local:
        yield str(local.scheduler_address)


def test_a_dask_cluster_gives_the_sequential_sweep(
    tmp_path: Path, cluster: str, sequential: tuple[list[dict[str, float]], Path]
) -> None:
    assert cluster.startswith("tcp://127.0.0.1:")
    with make_executor(scheduler=cluster) as executor:
        rows = run_sweep(BASE, BETAS, L_UPPERS, tmp_path, executor=executor)
    _same_sweep(rows, tmp_path, sequential)


def test_a_failing_run_raises_its_error_and_stops_the_sweep(tmp_path: Path, cluster: str) -> None:
    short = ExperimentSettings(duration=0.5)
    for where in ("here", "cluster"):
        (tmp_path / where).mkdir()
        (tmp_path / where / FOLDERS[0]).write_text("not a folder")  # the first run cannot write
    with pytest.raises(OSError, match=FOLDERS[0]):
        run_sweep(short, BETAS, L_UPPERS, tmp_path / "here")
    # In this process the runs after the failed one never start.
    assert sorted(p.name for p in (tmp_path / "here").iterdir()) == [FOLDERS[0]]
    with make_executor(scheduler=cluster) as executor, pytest.raises(OSError, match=FOLDERS[0]):
        run_sweep(short, BETAS, L_UPPERS, tmp_path / "cluster", executor=executor)


def test_the_sequential_executor_keeps_a_tasks_error_in_its_future() -> None:
    with SequentialExecutor() as executor:
        future = executor.submit(int, "x")
        assert future.done()
        with pytest.raises(ValueError, match="invalid literal"):
            future.result()
        assert executor.submit(int, "7").result() == 7
    with pytest.raises(RuntimeError, match="after shutdown"):
        executor.submit(int, "7")


@pytest.mark.parametrize(
    ("workers", "scheduler", "match"),
    [
        (0, None, r"workers = 0: expected a whole number of processes >= 1"),
        (-2, None, r"workers = -2"),
        (1.5, None, r"workers = 1.5"),
        (True, None, r"workers = True"),
        (1, "127.0.0.1:8786", r"scheduler '127.0.0.1:8786': expected .* tcp://HOST:PORT"),
        (1, "tcp://127.0.0.1", r"scheduler 'tcp://127.0.0.1'"),
        (1, "tcp://127.0.0.1:99999", r"port 1..65535"),
        (1, "http://127.0.0.1:8786", r"scheduler 'http://"),
        (2, "tcp://127.0.0.1:8786", r"workers = 2 with scheduler tcp://127.0.0.1:8786"),
    ],
)
def test_bad_workers_and_schedulers_are_refused(
    workers: object, scheduler: str | None, match: str
) -> None:
    with pytest.raises(ValueError, match=match):
        make_executor(workers, scheduler)  # type: ignore[arg-type]


def test_a_bad_timeout_is_refused() -> None:
    for timeout in (0.0, -1.0, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="timeout"):
            make_executor(timeout=timeout)


def _closed_port() -> int:
    """A port on 127.0.0.1 that nothing listens on (bound, then released)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


def test_a_scheduler_that_does_not_answer_is_named_after_the_timeout() -> None:
    pytest.importorskip("distributed", reason=NO_DASK)
    address = f"tcp://127.0.0.1:{_closed_port()}"
    start = time.monotonic()
    with pytest.raises(ConnectionError, match=rf"scheduler {address}: no Dask scheduler .* 1 s"):
        make_executor(scheduler=address, timeout=1.0)
    assert time.monotonic() - start < 20.0  # gave up instead of hanging


def test_without_dask_a_scheduler_asks_for_the_cluster_extra(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setitem(sys.modules, "distributed", None)
    with pytest.raises(ImportError, match=r"needs dask.distributed .*nidmpc\[cluster\]"):
        make_executor(scheduler="tcp://127.0.0.1:8786")
