"""Robot presets (nidmpc.profiles): one table, looked up by name."""

from __future__ import annotations

import pytest

import nidmpc
from nidmpc.plant.sim import PlantProfile
from nidmpc.profiles import PRESETS, driver_profile, preset, robot_profile


def test_the_presets_agree_with_the_compiled_profiles() -> None:
    for name, compiled in (
        ("gritsbot", nidmpc.RobotProfile.gritsbot()),
        ("gritsbot-x", nidmpc.RobotProfile.gritsbot_x()),
    ):
        ours = robot_profile(name)
        for field in ("wheel_radius", "base_length", "max_speed", "wheel_speed_limit", "period"):
            assert getattr(ours, field) == getattr(compiled, field)
        plant = PlantProfile.named(name)
        assert plant.wheel_radius == compiled.wheel_radius
        assert driver_profile(name).l_w == compiled.base_length


def test_gternal_is_a_preset_and_unknown_names_are_refused() -> None:
    assert set(PRESETS) == {"gritsbot", "gritsbot-x", "gternal"}
    assert preset("gternal").base_length == 0.11
    assert robot_profile("gternal").max_speed == 0.2
    with pytest.raises(ValueError, match=r"gritsbot_x.*expected one of"):
        preset("gritsbot_x")
    assert nidmpc.optimal_static_l(0.99, robot_profile("gritsbot")) == pytest.approx(
        0.0778, abs=1e-4
    )
