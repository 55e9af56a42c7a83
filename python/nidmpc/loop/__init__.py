"""The loop: the one tick every period, for N robots, in real time or as fast as it computes.

:class:`ControlLoop` runs a :class:`nidmpc.control.base.Controller` against a real-time plant
(a :class:`nidmpc.plant.base.PoseSource` and a :class:`nidmpc.plant.base.CommandSink`, usually
:class:`nidmpc.plant.boards.TrackerPoses` and :class:`nidmpc.plant.boards.BoardFleet`);
:func:`run_simulated` runs the same tick on a :class:`nidmpc.plant.sim.SimPlant`; a
:class:`Stepper` is driven step by step by a script. All three write one log schema
(:mod:`nidmpc.loop.log`) and keep the run's summary as they go
(:class:`nidmpc.loop.summary.SummaryAccumulator`); a log is read back whole with :func:`read_log`
(arrays, for plots and analysis) or in chunks with :class:`LogChunks` (:func:`summarize_log`:
memory independent of its length). See docs/loop.md.
"""

from __future__ import annotations

from nidmpc._deprecated import moved
from nidmpc.loop.clock import Deadlines, describe
from nidmpc.loop.log import (
    LOG_COLUMNS,
    LogChunks,
    LoopLog,
    TickLog,
    format_summary,
    read_log,
    summarize,
    summarize_log,
)
from nidmpc.loop.progress import Progress
from nidmpc.loop.runner import ControlLoop, run_simulated, simulate
from nidmpc.loop.settings import LoopResult, LoopSettings, Saturation
from nidmpc.loop.stepper import Stepper
from nidmpc.loop.summary import SummaryAccumulator
from nidmpc.loop.tick import tick, wheel_commands

__all__ = [
    "LOG_COLUMNS",
    "ControlLoop",
    "Deadlines",
    "LogChunks",
    "LoopLog",
    "LoopResult",
    "LoopSettings",
    "Progress",
    "Saturation",
    "Stepper",
    "SummaryAccumulator",
    "TickLog",
    "describe",
    "format_summary",
    "read_log",
    "run_simulated",
    "simulate",
    "summarize",
    "summarize_log",
    "tick",
    "wheel_commands",
]

_MOVED = {
    "BoardFleet": "nidmpc.plant.boards",
    "TrackerPoses": "nidmpc.plant.boards",
    "CommandSink": "nidmpc.plant.base",
    "PoseSample": "nidmpc.plant.base",
    "PoseSource": "nidmpc.plant.base",
    "TRACKER_MODES": "nidmpc.control.tracking",
    "Controller": "nidmpc.control.base",
    "ControllerGroups": "nidmpc.control.base",
    "ControlOutput": "nidmpc.control.base",
    "nid_points": "nidmpc.control.base",
    "nid_to_unicycle": "nidmpc.control.base",
    "GoToPose": "nidmpc.control.goto",
    "Reference": "nidmpc.control.references",
    "ReferenceSet": "nidmpc.control.references",
    "ReferenceTracker": "nidmpc.control.tracking",
    "SingleIntegratorController": "nidmpc.control.single_integrator",
    "consensus": "nidmpc.control.single_integrator",
    "save_figures": "nidmpc.analysis.plots",
}


__getattr__ = moved(
    __name__,
    _MOVED,
    values={"SATURATIONS": ("nidmpc.loop.Saturation", ("scaled", "clipped", "none"))},
)
