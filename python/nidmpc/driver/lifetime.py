"""Objects that own a resource and release it in ``close()``, usable in ``with`` statements."""

from __future__ import annotations

from types import TracebackType
from typing import TypeVar

_Self = TypeVar("_Self", bound="Closing")


class Closing:
    """Mixin: ``with obj:`` gives ``obj`` and calls ``obj.close()`` on leaving, also on errors."""

    def close(self) -> object:
        """Release the resource; subclasses implement it (idempotently; what it returns, if
        anything, is theirs to say)."""
        raise NotImplementedError

    def __enter__(self: _Self) -> _Self:
        """Return the object itself."""
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        """Close the object."""
        self.close()
