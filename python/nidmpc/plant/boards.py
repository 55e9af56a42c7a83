"""Serial boards and a tracker feed as a plant: :class:`BoardFleet` (a command sink driving N
boards in one pass) and :class:`TrackerPoses` (a pose source reading a tracker feed)."""

from __future__ import annotations

import concurrent.futures
import functools
import math
import select
import threading
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from nidmpc._types import BoolArray, FloatArray
from nidmpc.driver import Board, DriverError, Emulator, PendingReply, StillDriving, Tracker
from nidmpc.plant.base import PoseSample

__all__ = ["BoardFleet", "TrackerPoses"]


class TrackerPoses:
    """Poses of N robots from a :class:`nidmpc.driver.Tracker` feed.

    ``indices[i]`` is robot ``i``'s index in the feed's pose list (default ``0 .. N-1``).
    """

    def __init__(self, tracker: Tracker, count: int, indices: Sequence[int] | None = None) -> None:
        """Read robots ``indices`` (default the first ``count``) from ``tracker``."""
        self.tracker = tracker
        self.indices = np.asarray(list(range(count)) if indices is None else list(indices), int)
        if self.indices.shape != (count,):
            raise ValueError(f"indices {indices!r}: expected {count} entries")
        self._cache: tuple[int, float, PoseSample] | None = None

    def newest(self) -> PoseSample | None:
        """The newest frame's poses of the chosen robots (NaN rows for robots it lacks)."""
        got = self.tracker.newest()
        if got is None:
            return None
        frame, received = got
        if self._cache is not None and self._cache[0] == frame.seq and self._cache[1] == received:
            return self._cache[2]
        table = np.asarray(frame.poses, dtype=np.float64).reshape(-1, 3)
        poses = np.full((self.indices.size, 3), np.nan)
        present = self.indices < table.shape[0]
        poses[present] = table[self.indices[present]]
        wheels = None
        if frame.wheels is not None:
            wheel_table = np.asarray(frame.wheels, dtype=np.float64).reshape(-1, 2)
            wheels = np.full((self.indices.size, 2), np.nan)
            wheels[present] = wheel_table[self.indices[present]]
        sample_t = frame.raw.get("sample_t", frame.t)
        offset = float(frame.t) - float(sample_t) if isinstance(sample_t, (int, float)) else 0.0
        sample = PoseSample(poses, received, max(0.0, offset), wheels, frame.seq)
        self._cache = (frame.seq, received, sample)
        return sample


class BoardFleet:
    """The boards of N robots, driven in one pass per tick.

    Each tick writes every board's command on the calling thread, one after the other, then
    reads the replies there as they come until the tick's deadline; a reply still owed then is
    read by the board's worker thread (one per board). The round trips overlap and a board
    that stops answering holds up only itself: while its previous command is unanswered, its
    new commands are not queued behind it (the link state is ``busy``) and the others go on. A
    ``wheels`` write becomes ``motor`` on a board without the extensions (:class:`Board` does it).
    """

    def __init__(self, boards: Sequence[Board]) -> None:
        """Drive ``boards`` (robot ``i`` is ``boards[i]``); :meth:`close` closes them."""
        if not boards:
            raise ValueError("boards is empty: expected one per robot")
        self.boards = list(boards)
        self._pool = concurrent.futures.ThreadPoolExecutor(
            max_workers=len(self.boards), thread_name_prefix="nidmpc-board"
        )
        self._inflight: list[concurrent.futures.Future[None] | None] = [None] * len(self.boards)
        self._lock = threading.Lock()
        self._errors: list[str] = [""] * len(self.boards)
        self._unreported: list[str] = [""] * len(self.boards)
        self.error_counts = [0] * len(self.boards)
        self.writes = (math.nan, math.nan)
        """Monotonic times of the first and the last write of the last :meth:`send` made at once
        on the calling thread (NaN if there was none)."""

    @classmethod
    def open(
        cls,
        ports: Sequence[str],
        *,
        profile: Any = None,
        timeout: float = 0.1,
        baudrate: int = 500000,
        providers: Sequence[Callable[[], str] | None] | None = None,
    ) -> BoardFleet:
        """Open a board on every port (``profile`` a :class:`nidmpc.driver.Profile` for the
        ``motor`` fallback; ``providers`` port providers for reopening)."""
        boards: list[Board] = []
        try:
            for index, port in enumerate(ports):
                kwargs: dict[str, Any] = {"timeout": timeout}
                if profile is not None:
                    kwargs["profile"] = profile
                if providers is not None and providers[index] is not None:
                    kwargs["port_provider"] = providers[index]
                boards.append(Board(port, baudrate, **kwargs))
        except BaseException:
            for board in boards:
                board.close()
            raise
        return cls(boards)

    @classmethod
    def from_emulator(
        cls, emulator: Emulator, *, profile: Any = None, timeout: float = 0.1
    ) -> BoardFleet:
        """A board on every robot of a running emulator, following reopened links."""
        providers = [emulator.device_provider(i) for i in range(emulator.robots)]
        return cls.open(emulator.devices, profile=profile, timeout=timeout, providers=providers)

    def __len__(self) -> int:
        return len(self.boards)

    def prepare(self, timeout: float = 6.0) -> None:
        """Wait for every board to answer (a board is silent for seconds after power-up or a
        reset), probe its extensions and stop it, in parallel; raise DriverError naming the
        boards that do not answer within ``timeout`` (s, real)."""

        def hello(board: Board) -> None:
            board.prepare(boot_timeout=timeout)

        futures = [self._pool.submit(hello, board) for board in self.boards]
        concurrent.futures.wait(futures, timeout=timeout + 1.0)
        failed = []
        for index, future in enumerate(futures):
            if not future.done():
                failed.append(f"robot {index} ({self.boards[index].port}): no answer")
            elif future.exception() is not None:
                failed.append(f"robot {index} ({self.boards[index].port}): {future.exception()}")
        if failed:
            raise DriverError("boards not ready: " + "; ".join(failed))

    def _record(self, index: int, future: concurrent.futures.Future[None]) -> None:
        error = future.exception()
        if error is not None:
            self._failed(index, error)

    def _failed(self, index: int, error: BaseException) -> None:
        with self._lock:
            self._errors[index] = f"{type(error).__name__}: {error}"
            self._unreported[index] = type(error).__name__
            self.error_counts[index] += 1

    def send(self, wheels: FloatArray, mask: BoolArray, deadline: float) -> list[str]:
        """See :meth:`CommandSink.send`.

        The commands are written in one pass on the calling thread (:meth:`Board.start_wheels`),
        so the last board's write follows the first by the writes alone; then the same thread
        reads the replies as they arrive, all boards at once, until ``deadline``, and leaves a
        reply still incomplete then to the board's worker. A board that cannot be written at once
        (its link reopening, its extensions not probed yet) gets its whole transaction on its
        worker. :attr:`writes` keeps the monotonic times of the first and the last write made at
        once.
        """
        count = len(self.boards)
        states = ["stale"] * count
        table = np.asarray(wheels, dtype=np.float64).reshape(count, 2).tolist()
        started: list[tuple[int, PendingReply]] = []
        later: list[int] = []
        first = last = math.nan
        for index in range(count):
            if not mask[index]:
                continue
            previous = self._inflight[index]
            if previous is not None and not previous.done():
                states[index] = "busy"
                continue
            left, right = table[index]
            try:
                pending = self.boards[index].start_wheels(left, right)
            except (DriverError, ValueError) as failure:
                self._failed(index, failure)
                states[index] = type(failure).__name__
                self._inflight[index] = None
                continue
            if pending is None:
                later.append(index)
                continue
            last = time.monotonic()
            if not started:
                first = last
            started.append((index, pending))
        self.writes = (first, last)
        submitted: dict[int, concurrent.futures.Future[None]] = {}
        for index in later:
            left, right = table[index]
            submitted[index] = self._pool.submit(self.boards[index].set_wheels, left, right)
        # The replies are read here, all boards at once, until the deadline; a reply still
        # incomplete then is left to the board's worker (the link state says "pending").
        for index, pending in self._read_replies(started, deadline):
            submitted[index] = self._pool.submit(pending.wait)
        for index, pending in started:
            if index not in submitted:  # read here (one handed on is its worker's to report)
                self._inflight[index] = None
                if pending.error is not None:
                    self._failed(index, pending.error)
                    states[index] = type(pending.error).__name__
                else:
                    states[index] = "ok"
        for index, future in submitted.items():
            future.add_done_callback(functools.partial(self._record, index))
            self._inflight[index] = future
        if submitted:
            remaining = max(0.0, deadline - time.monotonic())
            concurrent.futures.wait(list(submitted.values()), timeout=remaining)
        for index, future in submitted.items():
            if not future.done():
                states[index] = "pending"
                continue
            error = future.exception()
            states[index] = "ok" if error is None else type(error).__name__
        # A command that failed after its own tick was over is reported in this tick's state.
        with self._lock:
            for index in range(count):
                if self._unreported[index]:
                    states[index] = self._unreported[index]
                    self._unreported[index] = ""
        return states

    @staticmethod
    def _read_replies(
        started: list[tuple[int, PendingReply]], deadline: float
    ) -> list[tuple[int, PendingReply]]:
        """Read the replies of ``started`` as they arrive, on this thread, until all are
        :attr:`~PendingReply.done` or ``deadline`` (monotonic) has passed; return the others
        (and those whose port has no descriptor to wait on)."""
        left: list[tuple[int, PendingReply]] = []
        waiting: dict[int, tuple[int, PendingReply]] = {}
        poller = select.poll()
        for item in started:
            fileno = item[1].fileno
            if fileno is None or fileno in waiting:
                left.append(item)
                continue
            waiting[fileno] = item
            poller.register(fileno, select.POLLIN)
        while waiting:
            now = time.monotonic()
            # Wake for the fleet's deadline, or for the first reply due before it (a board
            # whose own timeout is shorter), whichever comes first.
            wake = min(deadline, min(item[1].deadline for item in waiting.values()))
            if now >= deadline:
                break
            events = poller.poll(max(0.0, wake - now) * 1e3)
            now = time.monotonic()
            due = [fd for fd, item in waiting.items() if item[1].deadline < now]
            for fileno in dict.fromkeys([*(fd for fd, _ in events), *due]):
                item = waiting[fileno]
                done = item[1].poll()
                if done or item[1].deadline < now:  # past due and not done: the worker's
                    del waiting[fileno]
                    poller.unregister(fileno)
                    if not done:
                        left.append(item)
        return left + list(waiting.values())

    def last_error(self, index: int) -> str:
        """The last error text of robot ``index``."""
        with self._lock:
            return self._errors[index]

    def stop_all(self, timeout: float = 1.5) -> list[str]:
        """Send stop to every board at once (queued behind an unanswered command), retrying once
        within ``timeout``; ``""`` or the error text per robot. A board whose wheels still turn
        after an acknowledged stop (:class:`~nidmpc.driver.StillDriving`) is not written to
        again: more writes would only feed its watchdog, which stops it 0.5 s after the last."""
        end = time.monotonic() + timeout
        results = [""] * len(self.boards)
        todo = list(range(len(self.boards)))
        for _attempt in range(2):
            try:
                futures = {i: self._pool.submit(self.boards[i].stop) for i in todo}
            except RuntimeError:
                # At interpreter exit the worker pool is already shut down (concurrent.futures
                # refuses new work before atexit handlers run): stop the boards one by one.
                return self._stop_in_turn(todo, results, timeout)
            concurrent.futures.wait(
                list(futures.values()), timeout=max(0.0, end - time.monotonic())
            )
            todo = []
            for index, future in futures.items():
                if not future.done():
                    results[index] = f"no answer to stop within {timeout:g} s"
                    continue
                error = future.exception()
                results[index] = "" if error is None else f"{type(error).__name__}: {error}"
                if error is not None and not isinstance(error, StillDriving):
                    todo.append(index)
            if not todo or time.monotonic() >= end:
                break
        return results

    def _stop_in_turn(self, todo: list[int], results: list[str], timeout: float) -> list[str]:
        """Stop the boards ``todo`` one after the other on this thread, each retried once and
        given ``timeout`` per attempt."""
        for index in todo:
            for _attempt in range(2):
                try:
                    self.boards[index].stop(timeout=timeout)
                    results[index] = ""
                    break
                except DriverError as error:
                    results[index] = f"{type(error).__name__}: {error}"
                    if isinstance(error, StillDriving):
                        break
        return results

    def close(self) -> None:
        """Close every board and the workers (without sending anything more)."""
        self._pool.shutdown(wait=False, cancel_futures=True)
        for board in self.boards:
            board.close()
