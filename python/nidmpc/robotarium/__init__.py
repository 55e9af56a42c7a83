"""Robotarium front end: run ``rps``-style scripts on nidmpc, with an adaptive NID by PMPC.

``from nidmpc.robotarium import Robotarium, create_si_to_uni_mapping`` in place of the
Robotarium Python simulator's imports; ``create_pmpc_si_to_uni_mapping`` returns the same pair of
functions as ``create_si_to_uni_mapping`` but chooses each robot's projection distance online.
See ``docs/robotarium.md``.
"""

from __future__ import annotations

from nidmpc.robotarium.misc import (
    at_pose,
    at_position,
    create_si_position_controller,
    generate_initial_conditions,
)
from nidmpc.robotarium.robotarium import Robotarium, RunSummary
from nidmpc.robotarium.transformations import (
    PmpcMapping,
    PmpcSettings,
    PmpcSiToUniDynamics,
    PmpcUniToSiStates,
    create_pmpc_si_to_uni_mapping,
    create_si_to_uni_dynamics,
    create_si_to_uni_dynamics_with_backwards_motion,
    create_si_to_uni_mapping,
    create_uni_to_si_dynamics,
    create_uni_to_si_mapping,
)

__all__ = [
    "PmpcMapping",
    "PmpcSettings",
    "PmpcSiToUniDynamics",
    "PmpcUniToSiStates",
    "Robotarium",
    "RunSummary",
    "at_pose",
    "at_position",
    "create_pmpc_si_to_uni_mapping",
    "create_si_position_controller",
    "create_si_to_uni_dynamics",
    "create_si_to_uni_dynamics_with_backwards_motion",
    "create_si_to_uni_mapping",
    "create_uni_to_si_dynamics",
    "create_uni_to_si_mapping",
    "generate_initial_conditions",
]
