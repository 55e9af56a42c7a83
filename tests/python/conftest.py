"""Shared pytest fixtures.

``emulator`` is a factory that starts ``gritsbot-sim`` (found as nidmpc.driver.emulator finds it:
``$NIDMPC_GRITSBOT_SIM``, beside the interpreter, or on PATH) and stops every process it started
when the test ends. A test that needs the emulator is skipped only when the executable cannot be
found and ``NIDMPC_REQUIRE_EMULATOR`` is unset or empty; with it set, a missing emulator fails.
:func:`simulate` runs the loop on a simulated plant whose wheels clip like a board's.
"""

from __future__ import annotations

import os
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
import pytest

import nidmpc
from nidmpc.control.base import Controller
from nidmpc.loop import LoopResult, LoopSettings, run_simulated
from nidmpc.plant.sim import PlantProfile, Saturation, SimPlant, SimSettings

if TYPE_CHECKING:
    from nidmpc.driver.emulator import Emulator

REQUIRE_EMULATOR_VAR = "NIDMPC_REQUIRE_EMULATOR"


class EmulatorFactory(Protocol):
    """Signature of the ``emulator`` fixture: start one emulator process and return it."""

    def __call__(
        self,
        robots: int = 1,
        time_scale: float = 1.0,
        extra_args: Sequence[str] = (),
        **kwargs: Any,
    ) -> Emulator: ...


@pytest.fixture
def gritsbot_sim() -> str:
    """Path of the ``gritsbot-sim`` executable (skips, or fails if it is required, when absent)."""
    from nidmpc.driver.emulator import find_emulator

    executable = find_emulator()
    if executable is None:
        if os.environ.get(REQUIRE_EMULATOR_VAR):
            pytest.fail(f"gritsbot-sim not found and {REQUIRE_EMULATOR_VAR} is set")
        pytest.skip("gritsbot-sim not found (set NIDMPC_GRITSBOT_SIM or install nidmpc)")
    return executable


@pytest.fixture
def emulator(gritsbot_sim: str) -> Iterator[EmulatorFactory]:
    """Start ``gritsbot-sim`` with flags; every process started is stopped (and must exit 0)."""
    from nidmpc.driver.emulator import Emulator

    started: list[Emulator] = []

    def start(
        robots: int = 1,
        time_scale: float = 1.0,
        extra_args: Sequence[str] = (),
        **kwargs: Any,
    ) -> Emulator:
        emu = Emulator(robots, time_scale, extra_args, executable=gritsbot_sim, **kwargs)
        started.append(emu)
        emu.start()
        return emu

    yield start
    codes = [(emu.command, emu.stop()) for emu in reversed(started)]
    bad = [(command, code) for command, code in codes if code != 0]
    if bad:
        pytest.fail(f"gritsbot-sim did not exit 0 on SIGTERM: {bad}")


def simulate(
    controller: Controller,
    robot: nidmpc.RobotProfile,
    starts: Any,
    settings: LoopSettings,
    folder: Path,
) -> LoopResult:
    """The loop on a simulated plant started at ``starts`` whose wheels clip like a board."""
    plant = SimPlant(
        PlantProfile.of(robot, settings.period),
        np.asarray(starts, dtype=np.float64).reshape(controller.count, 3),
        SimSettings(saturation=Saturation.CLIPPED),
    )
    return run_simulated(controller, robot, plant, settings, folder)


@pytest.fixture
def mosquitto() -> Iterator[Any]:
    """A started mosquitto broker on 127.0.0.1 on a free port (nidmpc.network.launch.Mosquitto),
    stopped when the test ends. Skipped when mosquitto is not installed, unless
    ``NIDMPC_REQUIRE_EMULATOR`` is set (then it fails: ``./dev`` installs it)."""
    from nidmpc.network.launch import Mosquitto, find_mosquitto

    if find_mosquitto() is None:
        if os.environ.get(REQUIRE_EMULATOR_VAR):
            pytest.fail(f"mosquitto not found and {REQUIRE_EMULATOR_VAR} is set")
        pytest.skip("mosquitto not found (apt-get install mosquitto)")
    broker = Mosquitto().start()
    try:
        yield broker
    finally:
        broker.close()


def _hypothesis_profile() -> None:
    """The property tests' one profile: the same examples on every run, a few hundred of them, and
    a per-example deadline that is the bounded time per call those tests assert."""
    from datetime import timedelta

    from hypothesis import HealthCheck, settings

    settings.register_profile(
        "nidmpc",
        derandomize=True,
        database=None,
        max_examples=300,
        deadline=timedelta(seconds=1),
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
    )
    settings.load_profile("nidmpc")


_hypothesis_profile()
