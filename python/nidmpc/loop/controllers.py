"""Deprecated: the controllers moved to :mod:`nidmpc.control` (kept for one release)."""

from __future__ import annotations

from nidmpc._deprecated import moved

_MOVED = {
    "TRACKER_MODES": "nidmpc.control.tracking",
    "ReferenceTracker": "nidmpc.control.tracking",
    "ControlOutput": "nidmpc.control.base",
    "Controller": "nidmpc.control.base",
    "ControllerGroups": "nidmpc.control.base",
    "nid_points": "nidmpc.control.base",
    "nid_to_unicycle": "nidmpc.control.base",
    "Reference": "nidmpc.control.references",
    "ReferenceSet": "nidmpc.control.references",
    "GoToPose": "nidmpc.control.goto",
    "SingleIntegratorController": "nidmpc.control.single_integrator",
    "VelocityField": "nidmpc.control.single_integrator",
    "consensus": "nidmpc.control.single_integrator",
    "FloatArray": "nidmpc._types",
    "BoolArray": "nidmpc._types",
}

__getattr__ = moved(__name__, _MOVED)
