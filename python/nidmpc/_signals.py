"""Signal handlers that hand their work to a thread.

A Python signal handler runs in the main thread between two bytecodes, possibly while that thread
holds a lock. Inside ``threading.Event.wait`` it may hold the Event's own lock: a handler that
then calls ``set()`` on that Event waits for itself, and the process hangs (``nidmpc agent``
did, on SIGTERM while its broker was down). The handlers here only start a short thread that
does the work; the thread takes the lock once the main thread has let go of it.
"""

from __future__ import annotations

import signal
import threading
import types
from collections.abc import Callable, Iterable
from typing import Any

__all__ = ["in_thread", "install", "restore"]


def in_thread(action: Callable[[], object]) -> None:
    """Run ``action`` in a new daemon thread: what a signal handler calls in place of work that
    takes a lock."""
    threading.Thread(target=action, name="nidmpc-signal", daemon=True).start()


def install(signums: Iterable[int], action: Callable[[int], object]) -> dict[int, Any]:
    """For each of ``signums``, a handler that runs ``action(signum)`` in a new thread; the
    previous handlers, for :func:`restore`."""

    def handler(signum: int, frame: types.FrameType | None) -> None:
        in_thread(lambda: action(signum))

    return {signum: signal.signal(signum, handler) for signum in signums}


def restore(previous: dict[int, Any]) -> None:
    """Put back the handlers :func:`install` replaced."""
    for signum, handler in previous.items():
        signal.signal(signum, handler)
