"""Validation of the column-major arrays of the Robotarium API (rps: one column per robot).

``rps`` accepts anything and misbehaves quietly: integer pose arrays are updated in place with
truncation, transposed arrays broadcast, NaN propagates. Every public entry point of
:mod:`nidmpc.robotarium` passes its arrays through these checks instead, which raise
:class:`ValueError` naming the argument, what it got and what was expected.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]

__all__ = ["FloatArray", "as_columns", "as_positive", "require_same_count"]


def as_columns(name: str, value: ArrayLike, rows: int, what: str) -> FloatArray:
    """``value`` as a float64 array of shape ``(rows, N)``, finite, or :class:`ValueError`.

    ``what`` says what each row holds, for the message (``"x, y, theta (m, m, rad)"``).
    The result is always a new array: callers may keep it without aliasing the caller's data.
    """
    array = np.asarray(value)
    if array.dtype == np.bool_ or not (
        np.issubdtype(array.dtype, np.floating) or np.issubdtype(array.dtype, np.integer)
    ):
        raise ValueError(f"{name} has dtype {array.dtype}: expected a real numeric array")
    if array.ndim != 2 or array.shape[0] != rows:
        hint = ""
        if array.ndim == 2 and array.shape[1] == rows:
            hint = (
                f"; it looks like one row per robot (N, {rows}) - the Robotarium API uses one "
                f"column per robot, pass {name}.T"
            )
        elif array.ndim == 1 and array.shape[0] == rows:
            hint = f"; for one robot pass a ({rows}, 1) column, e.g. {name}.reshape({rows}, 1)"
        raise ValueError(
            f"{name} has shape {array.shape}: expected ({rows}, N), rows {what}, "
            f"one column per robot{hint}"
        )
    result = np.array(array, dtype=np.float64, copy=True)
    if not np.all(np.isfinite(result)):
        bad = sorted({int(c) for c in np.argwhere(~np.isfinite(result))[:, 1]})
        raise ValueError(f"{name} has non-finite entries (NaN or inf) in columns {bad}")
    return result


def require_same_count(name_a: str, a: FloatArray, name_b: str, b: FloatArray) -> None:
    """Raise :class:`ValueError` unless ``a`` and ``b`` have the same number of columns."""
    if a.shape[1] != b.shape[1]:
        raise ValueError(
            f"{name_a} has {a.shape[1]} columns but {name_b} has {b.shape[1]}: expected one "
            "column per robot in both"
        )


def as_positive(name: str, value: float) -> float:
    """``value`` as a float if it is finite and > 0, else :class:`ValueError`."""
    number = float(value)
    if not (np.isfinite(number) and number > 0.0):
        raise ValueError(f"{name} = {value!r}: expected a finite number > 0")
    return number
