"""Deprecated: the figures moved to :mod:`nidmpc.analysis.plots` (kept for one release)."""

from __future__ import annotations

from nidmpc._deprecated import moved
from nidmpc.analysis import plots as _new

__getattr__ = moved(
    __name__, {name: _new.__name__ for name in _new.__all__ if name != "save_figures"}
)
