"""Robot presets: one table, looked up by name (``gritsbot``, ``gritsbot-x``, ``gternal``).

Each :class:`Preset` holds the numbers of one robot: wheel radius ``r_w`` (m), base length
``l_w`` (m), maximum forward speed ``v_bar`` (m/s), wheel-speed limit (rad/s) and control period
(s). :func:`robot_profile` turns a preset into the solver's :class:`nidmpc.RobotProfile`,
:func:`driver_profile` into the board driver's wheel geometry; the in-process plant reads the same
numbers (:class:`nidmpc.plant.sim.PlantProfile`).
"""

from __future__ import annotations

from dataclasses import dataclass

from nidmpc._core import RobotProfile
from nidmpc.driver.board import Profile

__all__ = ["PRESETS", "Preset", "driver_profile", "preset", "robot_profile"]


@dataclass(frozen=True)
class Preset:
    """One robot's numbers, named as :class:`nidmpc.RobotProfile` names them."""

    name: str
    wheel_radius: float
    """r_w (m)."""
    base_length: float
    """l_w, the distance between the wheels (m)."""
    max_speed: float
    """v_bar, the largest forward speed (m/s)."""
    wheel_speed_limit: float
    """Largest wheel speed (rad/s)."""
    period: float = 0.033
    """Control period (s), the Robotarium's."""

    def robot(self) -> RobotProfile:
        """The solver's :class:`nidmpc.RobotProfile` of these numbers (validated there)."""
        return RobotProfile(
            wheel_radius=self.wheel_radius,
            base_length=self.base_length,
            max_speed=self.max_speed,
            wheel_speed_limit=self.wheel_speed_limit,
            period=self.period,
        )


PRESETS: dict[str, Preset] = {
    preset.name: preset
    for preset in (
        Preset("gritsbot", 0.005, 0.03, 0.1, 20.0),
        Preset("gritsbot-x", 0.016, 0.105, 0.2, 12.5),
        Preset("gternal", 0.016, 0.11, 0.2, 12.5),
    )
}
"""The presets by name: the paper's GRITSbot (Sec. V), the GRITSbot X and the GTernal."""


def preset(name: str) -> Preset:
    """The preset called ``name``; ValueError naming the known ones otherwise."""
    try:
        return PRESETS[name]
    except KeyError:
        raise ValueError(f"profile = {name!r}: expected one of {sorted(PRESETS)}") from None


def robot_profile(name: str) -> RobotProfile:
    """The solver's :class:`nidmpc.RobotProfile` of preset ``name``."""
    return preset(name).robot()


def driver_profile(name: str) -> Profile:
    """The board driver's wheel geometry (for its ``motor`` fallback) of preset ``name``."""
    p = preset(name)
    return Profile(p.name, r_w=p.wheel_radius, l_w=p.base_length)
