"""The Robotarium simulator, imported in place of ``rps.robotarium``: rps 2.1's ``Robotarium``
(:mod:`nidmpc.robotarium.robotarium21`, the default) and classic rps's
(:mod:`nidmpc.robotarium.classic`), which ``Robotarium(..., rps_version="0.0.0")`` returns."""

from __future__ import annotations

from nidmpc.robotarium.classic import PLANTS, ClassicRobotarium, RunSummary
from nidmpc.robotarium.robotarium21 import Robotarium

__all__ = ["PLANTS", "ClassicRobotarium", "Robotarium", "RunSummary"]
