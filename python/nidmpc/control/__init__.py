"""Controllers: pure maps from poses ``(N, 3)``, time and an active mask to a ControlOutput.

No I/O and no clock here: :mod:`nidmpc.loop` paces, sends and logs.
"""

from __future__ import annotations

from nidmpc.control.base import (
    Controller,
    ControllerGroups,
    ControlOutput,
    nid_points,
    nid_to_unicycle,
)
from nidmpc.control.goto import GoToPose
from nidmpc.control.references import Reference, ReferenceSet
from nidmpc.control.single_integrator import SingleIntegratorController, VelocityField, consensus
from nidmpc.control.tracking import TRACKER_MODES, ReferenceTracker

__all__ = [
    "TRACKER_MODES",
    "ControlOutput",
    "Controller",
    "ControllerGroups",
    "GoToPose",
    "Reference",
    "ReferenceSet",
    "ReferenceTracker",
    "SingleIntegratorController",
    "VelocityField",
    "consensus",
    "nid_points",
    "nid_to_unicycle",
]
