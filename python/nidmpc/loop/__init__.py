"""The control loop: N robots on serial boards, poses from a tracker, one tick every period.

See DESIGN.md ("The control loop") and docs/loop.md. :class:`ControlLoop` runs a
:class:`Controller` (the paper's :class:`ReferenceTracker` with PMPC or a static ``l``,
:class:`GoToPose`, or any single-integrator law through :class:`SingleIntegratorController`)
against a :class:`PoseSource` and a :class:`CommandSink` (usually :class:`TrackerPoses` and
:class:`BoardFleet`); :func:`simulate` runs the same in-process. Logs are read back with
:func:`read_log`, summarised with :func:`summarize` and drawn with :func:`save_figures`.
"""

from __future__ import annotations

from nidmpc.loop.clock import Deadlines, Timing, describe
from nidmpc.loop.controllers import (
    TRACKER_MODES,
    Controller,
    ControllerGroups,
    ControlOutput,
    GoToPose,
    Reference,
    ReferenceSet,
    ReferenceTracker,
    SingleIntegratorController,
    consensus,
    nid_points,
    nid_to_unicycle,
)
from nidmpc.loop.log import (
    LOG_COLUMNS,
    LoopLog,
    TickLog,
    format_summary,
    read_log,
    save_figures,
    summarize,
)
from nidmpc.loop.runner import (
    SATURATIONS,
    BoardFleet,
    CommandSink,
    ControlLoop,
    LoopResult,
    LoopSettings,
    PoseSample,
    PoseSource,
    ProgressLine,
    TrackerPoses,
    simulate,
    wheel_commands,
)

__all__ = [
    "LOG_COLUMNS",
    "SATURATIONS",
    "TRACKER_MODES",
    "BoardFleet",
    "CommandSink",
    "ControlLoop",
    "ControlOutput",
    "Controller",
    "ControllerGroups",
    "Deadlines",
    "GoToPose",
    "LoopLog",
    "LoopResult",
    "LoopSettings",
    "PoseSample",
    "PoseSource",
    "ProgressLine",
    "Reference",
    "ReferenceSet",
    "ReferenceTracker",
    "SingleIntegratorController",
    "TickLog",
    "Timing",
    "TrackerPoses",
    "consensus",
    "describe",
    "format_summary",
    "nid_points",
    "nid_to_unicycle",
    "read_log",
    "save_figures",
    "simulate",
    "summarize",
    "wheel_commands",
]
