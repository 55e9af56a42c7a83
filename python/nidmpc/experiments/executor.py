"""Where the runs of a sweep go: in this process, a process pool, or a Dask cluster.

:func:`make_executor` returns a :class:`concurrent.futures.Executor`:

- ``workers=1`` (the default) and no scheduler: :class:`SequentialExecutor`, each task run in this
  process when it is submitted;
- ``workers=N > 1``: a :class:`concurrent.futures.ProcessPoolExecutor` of ``N`` processes started
  with ``spawn`` (not ``fork``: a forked child would inherit the solver's threads and locks in
  whatever state they were);
- ``scheduler="tcp://HOST:PORT"``: the executor of a ``dask.distributed`` client connected to that
  scheduler (the ``cluster`` extra: ``pip install 'nidmpc[cluster]'``); its workers must import
  the same nidmpc and see the output folder (a shared file system).

A task is a top-level function with plain, picklable arguments. The caller gathers the futures
in the order it submitted them, so the result does not depend on which worker ran what or when:
every run is deterministic (its noise comes from its settings' seed), and the results are the
sequential run's, bit for bit.
"""

from __future__ import annotations

import multiprocessing
import re
from collections.abc import Callable
from concurrent.futures import Executor, Future, ProcessPoolExecutor
from typing import Any, TypeVar

__all__ = [
    "DEFAULT_SCHEDULER_TIMEOUT",
    "SequentialExecutor",
    "check_scheduler",
    "check_workers",
    "make_executor",
]

T = TypeVar("T")

DEFAULT_SCHEDULER_TIMEOUT = 10.0
"""Seconds :func:`make_executor` waits for a Dask scheduler before giving up."""

_ADDRESS = re.compile(r"^(tcp|tls)://(\[[0-9A-Fa-f:.]+\]|[^\s:/\[\]]+):([0-9]{1,5})$")


class SequentialExecutor(Executor):
    """Runs each task in this process when it is submitted; its future is already done.

    An exception of the task is kept in its future, as a pool would keep it."""

    def __init__(self) -> None:
        self._shutdown = False

    def submit(self, fn: Callable[..., T], /, *args: Any, **kwargs: Any) -> Future[T]:
        if self._shutdown:
            raise RuntimeError("cannot submit a task after shutdown")
        future: Future[T] = Future()
        future.set_running_or_notify_cancel()
        try:
            future.set_result(fn(*args, **kwargs))
        except Exception as error:
            future.set_exception(error)
        return future

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        self._shutdown = True


class _DaskExecutor(Executor):
    """A ``distributed.Client``'s executor that closes its client on shutdown."""

    def __init__(self, client: Any) -> None:
        self._client = client
        self._executor: Executor = client.get_executor(pure=False)

    def submit(self, fn: Callable[..., T], /, *args: Any, **kwargs: Any) -> Future[T]:
        return self._executor.submit(fn, *args, **kwargs)

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        try:
            self._executor.shutdown(wait=wait and not cancel_futures)
        finally:
            self._client.close()


def check_workers(workers: object) -> int:
    """``workers`` as a positive int; ValueError naming it otherwise."""
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers = {workers!r}: expected a whole number of processes >= 1")
    return workers


def check_scheduler(address: str) -> str:
    """``address`` if it reads ``tcp://HOST:PORT`` (or ``tls://``); ValueError naming it if not."""
    match = _ADDRESS.match(address)
    if match is None or not 1 <= int(match.group(3)) <= 65535:
        raise ValueError(
            f"scheduler {address!r}: expected the address of a Dask scheduler, tcp://HOST:PORT "
            "(port 1..65535)"
        )
    return address


def make_executor(
    workers: int = 1,
    scheduler: str | None = None,
    *,
    timeout: float = DEFAULT_SCHEDULER_TIMEOUT,
) -> Executor:
    """The executor for ``workers`` processes on this machine, or for the Dask scheduler at
    ``scheduler`` (then ``workers`` must stay 1: the cluster has its own workers).

    Raises ValueError for bad arguments, ImportError when ``scheduler`` is given and
    ``dask.distributed`` is not installed, and ConnectionError naming the address when the
    scheduler does not answer within ``timeout`` seconds. Shut the executor down when done
    (``with make_executor(...) as executor:``)."""
    check_workers(workers)
    if not (timeout > 0.0 and timeout < float("inf")):
        raise ValueError(f"timeout = {timeout!r}: expected a positive number of seconds")
    if scheduler is None:
        if workers == 1:
            return SequentialExecutor()
        return ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"))
    check_scheduler(scheduler)
    if workers != 1:
        raise ValueError(
            f"workers = {workers} with scheduler {scheduler}: the cluster's workers run the "
            "tasks; give one or the other"
        )
    try:
        from distributed import Client
    except ImportError as error:
        raise ImportError(
            f"scheduler {scheduler}: running on a Dask cluster needs dask.distributed "
            f"(pip install 'nidmpc[cluster]'): {error}"
        ) from error
    try:
        client = Client(scheduler, timeout=timeout, set_as_default=False)
    except (OSError, TimeoutError) as error:
        raise ConnectionError(
            f"scheduler {scheduler}: no Dask scheduler answered within {timeout:g} s ({error})"
        ) from error
    return _DaskExecutor(client)
