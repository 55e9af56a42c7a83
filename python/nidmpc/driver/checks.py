"""Argument checks shared by the driver's classes: each names the argument and what it got."""

from __future__ import annotations

import math

__all__ = ["count", "non_negative", "positive"]


def _finite_number(value: object) -> bool:
    return not isinstance(value, bool) and isinstance(value, (int, float)) and math.isfinite(value)


def positive(name: str, value: object, unit: str = "") -> float:
    """``value`` as a float if it is a finite number > 0, else a ValueError naming ``name``
    (``unit``, e.g. ``" of seconds"``, completes "must be a positive number")."""
    if not _finite_number(value) or value <= 0:  # type: ignore[operator]
        raise ValueError(f"{name} must be a positive number{unit}, got {value!r}")
    return float(value)  # type: ignore[arg-type]


def non_negative(name: str, value: object, unit: str = "") -> float:
    """``value`` as a float if it is a finite number >= 0, else a ValueError naming ``name``."""
    if not _finite_number(value) or value < 0:  # type: ignore[operator]
        raise ValueError(f"{name} must be a non-negative number{unit}, got {value!r}")
    return float(value)  # type: ignore[arg-type]


def count(name: str, value: object) -> int:
    """``value`` if it is an int >= 0 (not a bool), else a ValueError naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise ValueError(f"{name} must be a non-negative integer, got {value!r}")
    return value
