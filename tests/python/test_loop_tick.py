"""The one tick (nidmpc.loop.tick): wheel commands and saturation."""

from __future__ import annotations

import numpy as np
import pytest

import nidmpc
from nidmpc.control import (
    ControlOutput,
)
from nidmpc.loop import (
    wheel_commands,
)

ROBOT = nidmpc.RobotProfile.gritsbot()


@pytest.mark.timeout(10)
def test_direction_preserving_saturation_keeps_curvature_and_nan_means_stop() -> None:
    out = ControlOutput.blank(3)
    out.v[:] = [0.5, 0.01, np.nan]
    out.w[:] = [2.0, 0.1, 1.0]
    commanded, sent, saturated, finite = wheel_commands(out, ROBOT, "scaled")
    assert saturated.tolist() == [True, False, False]
    assert np.max(np.abs(sent[0])) == pytest.approx(ROBOT.wheel_speed_limit)
    assert sent[0, 1] / sent[0, 0] == pytest.approx(commanded[0, 1] / commanded[0, 0])
    assert finite.tolist() == [True, True, False] and sent[2].tolist() == [0.0, 0.0]
    _, clipped, _, _ = wheel_commands(out, ROBOT, "clipped")
    assert clipped[0].tolist() == pytest.approx([ROBOT.wheel_speed_limit] * 2)
