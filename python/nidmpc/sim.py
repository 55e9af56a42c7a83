"""Deprecated: the in-process plant moved to :mod:`nidmpc.plant.sim` (kept for one release)."""

from __future__ import annotations

from nidmpc._deprecated import moved
from nidmpc.plant import sim as _new

__getattr__ = moved(__name__, {name: _new.__name__ for name in _new.__all__})
