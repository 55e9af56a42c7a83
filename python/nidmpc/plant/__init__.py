"""Plants: where poses come from and wheel speeds go (protocols, in-process simulation, rps's
forward Euler, boards)."""

from __future__ import annotations

from nidmpc.plant.base import (
    CommandSink,
    Plant,
    PlantPair,
    PoseSample,
    PoseSource,
    SteppedPlant,
)
from nidmpc.plant.boards import BoardFleet, TrackerPoses
from nidmpc.plant.euler import EulerPlant
from nidmpc.plant.sim import DifferentialDriveSim, PlantProfile, Saturation, SimPlant, SimSettings

__all__ = [
    "BoardFleet",
    "CommandSink",
    "DifferentialDriveSim",
    "EulerPlant",
    "Plant",
    "PlantPair",
    "PlantProfile",
    "PoseSample",
    "PoseSource",
    "Saturation",
    "SimPlant",
    "SimSettings",
    "SteppedPlant",
    "TrackerPoses",
]
