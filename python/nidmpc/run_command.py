"""Deprecated: ``nidmpc run`` moved to :mod:`nidmpc.cli.run` (kept for one release)."""

from __future__ import annotations

from nidmpc._deprecated import moved

__getattr__ = moved(
    __name__,
    {
        name: "nidmpc.cli.run"
        for name in ("CONTROLLER_NAMES", "add_run_arguments", "build_controller", "run_main")
    }
    | {"paper_metrics": "nidmpc.cli.run:paper_metrics_table"},
)
