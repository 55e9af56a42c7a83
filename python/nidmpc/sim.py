"""Deprecated: the in-process plant moved to :mod:`nidmpc.plant.sim` (kept for one release)."""

from __future__ import annotations

from nidmpc._deprecated import moved

__getattr__ = moved(
    __name__,
    {
        name: "nidmpc.plant.sim"
        for name in (
            "ActuationSample",
            "DifferentialDriveSim",
            "PlantProfile",
            "ProfileLike",
            "Saturation",
            "SimSettings",
            "arc_step",
            "clip_wheels",
            "rk4_step",
            "scale_wheels",
            "unicycle_from_wheels",
            "wheels_from_unicycle",
        )
    },
)
