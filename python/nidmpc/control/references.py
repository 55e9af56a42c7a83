"""References of a fleet: one per robot, evaluated at once.

A reference is a :class:`nidmpc.EllipseReference` or a callable ``t -> (r, rdot)`` with arrays of
shape (2,) (m, m/s); both are called as they are (the ellipse is evaluated by the compiled code).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any, Union

import numpy as np

import nidmpc
from nidmpc._types import FloatArray

__all__ = ["Reference", "ReferenceSet"]

#: A reference: an :class:`nidmpc.EllipseReference` or a callable ``t -> (r, rdot)`` with arrays
#: of shape (2,) (m, m/s).
Reference = Union["nidmpc.EllipseReference", Callable[[float], Any]]


class ReferenceSet:
    """The references of N robots, evaluated at once."""

    def __init__(self, references: Sequence[Reference]) -> None:
        """Take one reference per robot."""
        if len(references) == 0:
            raise ValueError("references is empty: expected one per robot")
        self.references = list(references)
        for index, reference in enumerate(self.references):
            if not callable(reference):
                raise ValueError(
                    f"references[{index}] = {reference!r}: expected an "
                    "EllipseReference or a callable t -> (r, rdot)"
                )

    def __len__(self) -> int:
        return len(self.references)

    def evaluate(self, t: float) -> tuple[FloatArray, FloatArray]:
        """``(r, rdot)`` at time ``t`` (s), each shape (N, 2) (m, m/s)."""
        n = len(self.references)
        r = np.empty((n, 2))
        rdot = np.empty((n, 2))
        for index, reference in enumerate(self.references):
            value = reference(t)
            r[index] = np.asarray(value[0], dtype=np.float64).reshape(2)
            rdot[index] = np.asarray(value[1], dtype=np.float64).reshape(2)
        return r, rdot
