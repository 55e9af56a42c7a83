"""Names that moved keep working for one release, each with a DeprecationWarning."""

from __future__ import annotations

import importlib
import re

import pytest

MOVED = [
    ("nidmpc.sim", "DifferentialDriveSim", "nidmpc.plant.sim"),
    ("nidmpc.sim", "Saturation", "nidmpc.plant.sim"),
    ("nidmpc.experiment", "ExperimentSettings", "nidmpc.experiments.paper"),
    ("nidmpc.experiment", "compute_metrics", "nidmpc.analysis.metrics"),
    ("nidmpc.experiment", "run_sweep", "nidmpc.experiments.paper"),
    ("nidmpc.run_command", "add_run_arguments", "nidmpc.cli.run"),
    ("nidmpc.run_command", "run_main", "nidmpc.cli.run"),
    ("nidmpc.plots", "save_all_figures", "nidmpc.analysis.plots"),
    ("nidmpc.loop.controllers", "ReferenceTracker", "nidmpc.control.tracking"),
    ("nidmpc.loop.controllers", "ControlOutput", "nidmpc.control.base"),
    ("nidmpc.loop.controllers", "nid_points", "nidmpc.control.base"),
    ("nidmpc.loop.controllers", "consensus", "nidmpc.control.single_integrator"),
    ("nidmpc.loop.runner", "BoardFleet", "nidmpc.plant.boards"),
    ("nidmpc.loop.runner", "TrackerPoses", "nidmpc.plant.boards"),
    ("nidmpc.loop.runner", "PoseSample", "nidmpc.plant.base"),
    ("nidmpc.loop.runner", "PoseSource", "nidmpc.plant.base"),
    ("nidmpc.loop.runner", "CommandSink", "nidmpc.plant.base"),
    ("nidmpc.loop.runner", "wheel_commands", "nidmpc.loop.tick"),
    ("nidmpc.loop", "BoardFleet", "nidmpc.plant.boards"),
    ("nidmpc.loop", "TrackerPoses", "nidmpc.plant.boards"),
    ("nidmpc.loop", "ReferenceTracker", "nidmpc.control.tracking"),
    ("nidmpc.loop", "save_figures", "nidmpc.analysis.plots"),
]


@pytest.mark.parametrize(("old", "name", "new"), MOVED)
def test_a_moved_name_warns_and_is_the_new_object(old: str, name: str, new: str) -> None:
    module = importlib.import_module(old)
    expected = re.escape(f"{old}.{name} is deprecated: use {new}")
    with pytest.warns(DeprecationWarning, match=expected):
        value = getattr(module, name)
    assert value is getattr(importlib.import_module(new), name)


def test_saturation_strings_become_the_one_enum() -> None:
    import nidmpc.loop
    import nidmpc.loop.runner
    from nidmpc.loop.settings import LoopSettings, Saturation

    for module in (nidmpc.loop, nidmpc.loop.runner):
        with pytest.warns(DeprecationWarning, match="Saturation"):
            assert module.SATURATIONS == ("scaled", "clipped", "none")
    assert LoopSettings(saturation="clipped").saturation is Saturation.CLIPPED  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="saturation"):
        LoopSettings(saturation="soft")  # type: ignore[arg-type]


def test_removed_names_say_what_replaces_them() -> None:
    import nidmpc.experiment

    with pytest.raises(AttributeError, match="ReferenceTracker"):
        nidmpc.experiment.StaticController  # noqa: B018
    with pytest.raises(AttributeError, match="no attribute"):
        nidmpc.loop.runner.settings_dict  # noqa: B018


def test_the_old_simulate_runs_through_run_simulated(tmp_path: object) -> None:
    import nidmpc
    from nidmpc.control import ReferenceTracker
    from nidmpc.loop import LoopSettings, read_log, simulate

    tracker = ReferenceTracker(
        nidmpc.RobotProfile.gritsbot(), [nidmpc.EllipseReference()], mode="static"
    )
    with pytest.warns(DeprecationWarning, match="run_simulated"):
        result = simulate(
            tracker, nidmpc.RobotProfile.gritsbot(), [[0.4, 0.0, 1.57]], LoopSettings(duration=0.1),
            tmp_path,  # type: ignore[arg-type]
        )  # fmt: skip
    assert result.end == "completed" and read_log(result.folder).ticks == 4


def test_the_package_itself_imports_no_shim() -> None:
    """pytest turns warnings into errors: importing every module must not touch a shim."""
    import pkgutil

    import nidmpc

    shims = {"nidmpc.sim", "nidmpc.experiment", "nidmpc.run_command", "nidmpc.plots"}
    shims.add("nidmpc.loop.controllers")
    for info in pkgutil.walk_packages(nidmpc.__path__, "nidmpc."):
        if info.name not in shims and not info.name.endswith("__main__"):
            importlib.import_module(info.name)
