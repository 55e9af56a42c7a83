"""Deprecated: the paper's experiment moved to :mod:`nidmpc.experiments.paper` and its metrics to
:mod:`nidmpc.analysis.metrics` (kept for one release)."""

from __future__ import annotations

from nidmpc._deprecated import moved

_PAPER = "nidmpc.experiments.paper"
_METRICS = "nidmpc.analysis.metrics"

__getattr__ = moved(
    __name__,
    {
        "CONTROLLERS": _PAPER,
        "ExperimentSettings": _PAPER,
        "run_experiment": _PAPER,
        "run_sweep": _PAPER,
        "METRICS": _METRICS,
        "SWEEP_COLUMNS": _METRICS,
        "TRADEOFF_MARGIN": _METRICS,
        "compute_metrics": _METRICS,
        "format_metrics_markdown": _METRICS,
        "format_sweep_markdown": _METRICS,
        "save_metrics": _METRICS,
        "save_sweep": _METRICS,
        "sharp_mask": _METRICS,
        "profile_by_name": "nidmpc.profiles:preset",
        "optimal_static_l": "nidmpc:optimal_static_l",
    },
    {
        "EllipseTrack": "use nidmpc.EllipseReference",
        "Decision": "controllers are nidmpc.control.base.Controller, outputs ControlOutput",
        "Controller": "use nidmpc.control.base.Controller",
        "StaticController": "use nidmpc.control.tracking.ReferenceTracker(mode='static')",
        "PmpcController": "use nidmpc.control.tracking.ReferenceTracker(mode='pmpc_paper')",
        "make_controller": "use nidmpc.experiments.paper.build_controller",
        "nid_control": "use nidmpc.control.base.nid_to_unicycle",
        "run_controller": "use nidmpc.experiments.paper.run_experiment",
        "RunRecord": "runs are loop logs: nidmpc.loop.log.read_log",
        "COLUMNS": "runs are loop logs: nidmpc.loop.log.LOG_COLUMNS",
        "save_runs": "nidmpc.experiments.paper.run_experiment writes the loop's files",
    },
)
