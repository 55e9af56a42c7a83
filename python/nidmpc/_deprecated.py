"""Module ``__getattr__`` for names that moved, kept for one release with a DeprecationWarning."""

from __future__ import annotations

import importlib
import warnings
from collections.abc import Callable, Mapping
from typing import Any

__all__ = ["moved"]


def moved(
    old: str,
    names: Mapping[str, str],
    gone: Mapping[str, str] | None = None,
    values: Mapping[str, tuple[str, Any]] | None = None,
) -> Callable[[str], Any]:
    """A module ``__getattr__`` for module ``old``: ``names[name]`` is the module ``name`` now
    lives in (the name may differ: ``"module:new_name"``); ``gone[name]`` says what replaces a
    name that was removed (an AttributeError saying so); ``values[name]`` is ``(what replaces
    it, the old value)`` for a name whose value is kept as it was."""

    def __getattr__(name: str) -> Any:
        if values and name in values:
            instead, value = values[name]
            warnings.warn(
                f"{old}.{name} is deprecated: use {instead}", DeprecationWarning, stacklevel=2
            )
            return value
        if name in names:
            target, _, new = names[name].partition(":")
            new = new or name
            warnings.warn(
                f"{old}.{name} is deprecated: use {target}.{new}", DeprecationWarning, stacklevel=2
            )
            return getattr(importlib.import_module(target), new)
        if gone and name in gone:
            raise AttributeError(f"{old}.{name} was removed: {gone[name]}")
        raise AttributeError(f"module {old!r} has no attribute {name!r}")

    return __getattr__
