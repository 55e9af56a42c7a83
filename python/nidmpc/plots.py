"""Deprecated: the figures moved to :mod:`nidmpc.analysis.plots` (kept for one release)."""

from __future__ import annotations

from nidmpc._deprecated import moved

__getattr__ = moved(
    __name__,
    {
        name: "nidmpc.analysis.plots"
        for name in (
            "plot_angular_velocity",
            "plot_parameter_and_horizon",
            "plot_path",
            "plot_sweep",
            "plot_tracking_errors",
            "plot_wheel_speeds",
            "save_all_figures",
        )
    },
)
