"""Robotarium front end: run ``rps`` scripts on nidmpc, with an adaptive NID by PMPC.

rps 2.1 scripts swap the package of their imports: ``rps.robotarium`` ->
``nidmpc.robotarium.robotarium``, ``rps.robotarium_abc`` -> ``nidmpc.robotarium.robotarium_abc``,
``rps.utilities.{transformations,controllers,misc}`` ->
``nidmpc.robotarium.utilities.{...}``. ``Robotarium`` is rps 2.1's; ``Robotarium(...,
rps_version="0.0.0")`` (:class:`ClassicRobotarium`) is classic rps's, and the names of this
package besides ``Robotarium`` keep classic rps's semantics (``w`` clipped at pi).
``create_pmpc_si_to_uni_mapping`` returns the same pair of functions as
``create_si_to_uni_mapping`` but chooses each robot's projection distance online.
See ``docs/robotarium.md``.
"""

from __future__ import annotations

from nidmpc.robotarium.misc import (
    at_pose,
    at_position,
    create_si_position_controller,
    generate_initial_conditions,
)
from nidmpc.robotarium.robotarium import ClassicRobotarium, Robotarium, RunSummary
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
    "ClassicRobotarium",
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
