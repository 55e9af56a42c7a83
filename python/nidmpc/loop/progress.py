"""One progress display for every front end: a bar, the tick count and a status text.

On a terminal it is redrawn in place at most every ``interval`` real seconds; on a file or pipe
it prints one line per ten intervals.
"""

from __future__ import annotations

import math
import time
from typing import TextIO

__all__ = ["Progress"]


class Progress:
    """``update(done, text)`` shows ``[####....] done/total text``; :meth:`finish` ends the line."""

    def __init__(self, stream: TextIO, total: int, interval: float = 0.5, width: int = 20) -> None:
        """Report to ``stream`` for ``total`` steps."""
        self.stream = stream
        self.total = max(1, int(total))
        self._tty = bool(getattr(stream, "isatty", lambda: False)())
        self.interval = interval if self._tty else 10 * interval
        self.width = width
        self._last = -math.inf

    def update(self, done: int, text: str = "", *, force: bool = False) -> None:
        """Show ``done`` of the total with ``text`` if ``interval`` has passed (or ``force``)."""
        now = time.monotonic()
        if not force and done < self.total and now - self._last < self.interval:
            return
        self._last = now
        filled = round(self.width * min(done, self.total) / self.total)
        line = f"[{'#' * filled}{'.' * (self.width - filled)}] {done}/{self.total} {text}".rstrip()
        if self._tty:
            self.stream.write("\r\x1b[2K" + line)
        else:
            self.stream.write(line + "\n")
        self.stream.flush()

    def finish(self) -> None:
        """End the line on a terminal."""
        if self._tty:
            self.stream.write("\n")
            self.stream.flush()
