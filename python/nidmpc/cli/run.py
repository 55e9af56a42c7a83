"""``nidmpc run``: the control loop on emulated or real boards, or in-process.

Sources (one of them):

- ``--emulate N``: start ``gritsbot-sim`` with N robots (``--time-scale K`` makes it K times
  faster; the loop's period follows), drive them over their ptys, take poses from its tracker;
- ``--port DEV`` (repeat per robot) with ``--tracker HOST:PORT``: real boards (or an emulator that
  is already running; give its ``--time-scale``);
- ``--simulate N``: the same run in-process on a :class:`nidmpc.plant.sim.SimPlant`, as fast as
  it computes (:func:`nidmpc.loop.run_simulated`, the loop ``nidmpc paper`` runs on);
- ``--from-log DIR``: no run; the summary and the figures of a logged run (also a killed one).

``--controller`` picks what every robot runs; ``--compare static,pmpc_paper`` gives robot ``i``
the ``i mod k``-th of ``k`` controllers and the same reference and start pose to each group, so
one invocation races static ``l*`` against the PMPC through the whole stack::

    nidmpc run --emulate 2 --compare static,pmpc_paper --time-scale 4 --duration 63 --output run

writes ``run.json``, ``ticks.csv``, ``summary.json``, ``metrics.md`` and the figures of the paper
experiment into ``--output``.
"""

from __future__ import annotations

import argparse
import importlib
import math
import shlex
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

import nidmpc
from nidmpc.analysis.metrics import (
    PaperMetrics,
    format_metrics_markdown,
    largest_l,
    paper_metrics_log,
)
from nidmpc.cli import network, options
from nidmpc.control.base import Controller, ControllerGroups
from nidmpc.control.goto import GoToPose
from nidmpc.control.single_integrator import SingleIntegratorController, consensus
from nidmpc.control.tracking import TRACKER_MODES, ReferenceTracker, tracker_mode
from nidmpc.driver.emulator import BOARDS
from nidmpc.loop.log import LogChunks, format_summary, open_output, read_log
from nidmpc.loop.runner import ControlLoop, run_simulated
from nidmpc.loop.settings import LoopResult, LoopSettings, Saturation
from nidmpc.loop.summary import SummaryAccumulator
from nidmpc.plant.boards import BoardFleet, TrackerPoses
from nidmpc.plant.sim import PlantProfile, SimPlant, SimSettings
from nidmpc.profiles import driver_profile, robot_profile

__all__ = ["CONTROLLER_NAMES", "add_run_arguments", "build_controller", "run_main"]

CONTROLLER_NAMES = (*TRACKER_MODES, "goto", "consensus")
"""Built-in controller names; ``MODULE:FUNCTION`` names a single-integrator velocity field."""


def _name(text: str) -> str:
    name = text.strip()
    return tracker_mode(name) if name == "pmpc" else name


def _address(text: str) -> tuple[str, int]:
    host, _, port = text.rpartition(":")
    if not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise argparse.ArgumentTypeError(f"{text!r}: expected HOST:PORT")
    return host, int(port)


def _names(text: str) -> list[str]:
    names = [_name(n) for n in text.split(",") if n.strip()]
    if not names:
        raise argparse.ArgumentTypeError(f"{text!r}: expected comma-separated controller names")
    return names


def add_run_arguments(parser: argparse.ArgumentParser) -> None:
    """Declare the options of ``nidmpc run``."""
    source = parser.add_argument_group("robots (choose one)")
    exclusive = source.add_mutually_exclusive_group(required=True)
    exclusive.add_argument(
        "--emulate", type=int, metavar="N", help="start gritsbot-sim with N emulated robots"
    )
    exclusive.add_argument(
        "--port", action="append", metavar="DEV", help="a real board's serial port, per robot"
    )
    exclusive.add_argument(
        "--simulate", type=int, metavar="N", help="the same run in-process (a simulated plant)"
    )
    exclusive.add_argument(
        "--from-log",
        type=Path,
        metavar="DIR",
        help="no run: summary and figures of the log in DIR (ticks.csv)",
    )
    network.add_run_arguments(
        exclusive, parser.add_argument_group("robots over MQTT (with --broker)")
    )
    source.add_argument("--tracker", type=_address, help="tracker feed HOST:PORT (with --port)")
    source.add_argument(
        "--tracker-ids",
        type=lambda s: [int(i) for i in s.split(",")],
        help="each robot's index in the tracker feed (default 0,1,...)",
    )
    source.add_argument(
        "--time-scale",
        type=float,
        default=1.0,
        help="plant runs K times faster than real time (the emulator's factor); default 1",
    )
    options.add_robot(
        source,
        default=None,
        default_text="gritsbot-x on real boards (--port, --broker), the --board's robot with "
        "--emulate --board, else gritsbot (the paper's robot)",
    )
    source.add_argument(
        "--board",
        choices=BOARDS,
        help="emulated board firmware (with --emulate); default gritsbot-x",
    )
    source.add_argument("--baudrate", type=int, default=500000, help="serial baud rate")
    source.add_argument(
        "--board-timeout", type=float, default=0.1, help="per-request reply timeout (s, real)"
    )
    source.add_argument(
        "--emulator-args",
        default="",
        help="extra gritsbot-sim flags, e.g. '--stop-answering-after 1:5 --tracker-noise 0.001,0'",
    )
    control = parser.add_argument_group("controller")
    control.add_argument(
        "--controller",
        type=_name,
        default="pmpc_paper",
        help=f"{'|'.join(CONTROLLER_NAMES)} or MODULE:FUNCTION (points (N,2) -> velocities "
        "(N,2)); default pmpc_paper",
    )
    control.add_argument(
        "--compare",
        type=_names,
        help="controllers to race, e.g. static,pmpc_paper: robot i runs the (i mod k)-th",
    )
    control.add_argument(
        "--ellipse",
        type=options.triple,
        default=(0.4, 0.2, 0.1),
        metavar="A,B,OMEGA",
        help="reference ellipse (m, m, rad/s); default the paper's 0.4,0.2,0.1; robots spread "
        "over phases",
    )
    control.add_argument(
        "--pose",
        type=options.triple,
        action="append",
        metavar="X,Y,THETA",
        help="start pose per robot (emulated or simulated); default on the reference, tangent",
    )
    control.add_argument(
        "--goal",
        type=options.triple,
        action="append",
        metavar="X,Y,THETA",
        help="goal per robot (goto)",
    )
    options.add_tracker(parser)
    loop = parser.add_argument_group("loop")
    loop.add_argument("--duration", type=float, default=63.0, help="run time (s, emulated)")
    loop.add_argument("--period", type=float, default=0.033, help="control period (s, emulated)")
    loop.add_argument(
        "--saturation",
        choices=[s.value for s in Saturation],
        default="scaled",
        help="the loop's wheel saturation before it sends (default scaled: direction-preserving)",
    )
    loop.add_argument(
        "--max-pose-age",
        type=float,
        default=0.1,
        help="a pose older than this (s, emulated) is stale: the robot is skipped",
    )
    loop.add_argument("--fsync", action="store_true", help="force every tick to disk")
    options.add_plant(parser)
    options.add_output(parser, "run")


def _assignment(args: argparse.Namespace, count: int) -> list[str]:
    names: list[str] = args.compare if args.compare else [args.controller]
    return [names[i % len(names)] for i in range(count)]


def _references(args: argparse.Namespace, count: int) -> list[nidmpc.EllipseReference]:
    a, b, omega = args.ellipse
    group = len(args.compare) if args.compare else 1
    slots = math.ceil(count / group)
    return [
        nidmpc.EllipseReference(a=a, b=b, omega=omega, phase=2 * math.pi * (i // group) / slots)
        for i in range(count)
    ]


def _start_poses(
    args: argparse.Namespace, count: int, names: Sequence[str]
) -> np.ndarray[Any, Any]:
    if args.pose:
        poses = list(args.pose)
        if len(poses) != count:
            raise ValueError(f"{len(poses)} --pose given for {count} robots: give one per robot")
        return np.asarray(poses, dtype=np.float64)
    starts = np.zeros((count, 3))
    refs = _references(args, count)
    for i, (name, ref) in enumerate(zip(names, refs)):
        if name in TRACKER_MODES:
            r, rdot = ref(0.0)
            starts[i] = (r[0], r[1], math.atan2(rdot[1], rdot[0]))
        elif name == "goto":
            starts[i] = (0.3 * i, 0.0, 0.0)
        else:
            angle = 2 * math.pi * i / count
            starts[i] = (0.4 * math.cos(angle), 0.4 * math.sin(angle), angle + math.pi / 2)
    return starts


def _goals(args: argparse.Namespace, count: int) -> np.ndarray[Any, Any]:
    if args.goal:
        goals = list(args.goal)
        if len(goals) != count:
            raise ValueError(f"{len(goals)} --goal given for {count} robots: give one per robot")
        return np.asarray(goals, dtype=np.float64)
    return np.array([(0.3 * i, 0.3, math.pi / 2) for i in range(count)], dtype=np.float64)


def build_controller(
    args: argparse.Namespace, count: int, robot: nidmpc.RobotProfile
) -> Controller:
    """The controller of every robot from the command line (a group when robots differ)."""
    names = _assignment(args, count)
    refs = _references(args, count)
    goals = _goals(args, count)
    parts: list[tuple[Controller, list[int]]] = []
    for name in dict.fromkeys(names):
        rows = [i for i, n in enumerate(names) if n == name]
        controller: Controller
        if name in TRACKER_MODES:
            controller = ReferenceTracker(
                robot,
                [refs[i] for i in rows],
                mode=name,
                beta=args.beta,
                alpha=args.alpha,
                l_bounds=args.l_bounds,
                dt_bounds=args.dt_bounds,
                steps_per_tick=args.steps_per_tick,
                backend=args.backend,
            )
        elif name == "goto":
            controller = GoToPose(robot, goals[rows])
        elif name == "consensus":
            controller = SingleIntegratorController(robot, len(rows), consensus, alpha=args.alpha)
        elif ":" in name:
            module, _, function = name.partition(":")
            try:
                field = getattr(importlib.import_module(module), function)
            except (ImportError, AttributeError) as error:
                raise ValueError(f"controller {name!r}: {error}") from error
            controller = SingleIntegratorController(
                robot, len(rows), field, alpha=args.alpha, name=function
            )
        else:
            raise ValueError(
                f"controller {name!r}: expected one of {list(CONTROLLER_NAMES)} or MODULE:FUNCTION"
            )
        parts.append((controller, rows))
    if len(parts) == 1:
        return parts[0][0]
    return ControllerGroups(parts)


def _settings(args: argparse.Namespace, time_scale: float) -> LoopSettings:
    return LoopSettings(
        period=args.period,
        time_scale=time_scale,
        duration=args.duration,
        saturation=args.saturation,
        max_pose_age=args.max_pose_age,
        fsync=args.fsync,
        progress=None if args.quiet else sys.stderr,
    )


def paper_metrics_table(log_folder: Path) -> str | None:
    """The paper experiment's metrics table for the robots of a log that tracked the paper's
    ellipse (phase 0, centred), or None if none did. The log is read in chunks."""
    runs = paper_metrics_log(log_folder)
    return format_metrics_markdown(runs) if runs else None


def _report(
    log_folder: Path,
    out: Path,
    figures: bool,
    extra: dict[str, Any] | None,
    summary: dict[str, Any] | None = None,
) -> None:
    """Print the summary (``summary``: the run's own, else the log's, read in chunks), the
    paper metrics and, with ``figures``, draw the figures (they need the whole log in memory)."""
    chunks = LogChunks(log_folder)
    metrics = PaperMetrics(chunks.meta)
    if metrics.needs_upper:
        metrics = PaperMetrics(chunks.meta, largest_l(log_folder, metrics.chosen))
    accumulator = SummaryAccumulator(chunks.meta) if summary is None else None
    if accumulator is not None or metrics.chosen:  # one pass for both
        for chunk in chunks:
            metrics.add(chunk)
            if accumulator is not None:
                accumulator.add_rows(chunk.columns, chunk.controller, chunk.link)
    if accumulator is not None:
        summary = accumulator.summary(dropped=chunks.dropped, extra=extra)
    print(format_summary(summary or {}))
    runs = metrics.metrics()
    table = format_metrics_markdown(runs) if runs else None
    out.mkdir(parents=True, exist_ok=True)
    if table is not None:
        with open_output(out / "metrics.md") as file:
            file.write(table)
        print(table)
    if figures:
        from nidmpc.analysis.plots import FIGURE_TICKS, save_figures

        written = save_figures(read_log(log_folder, max_ticks=FIGURE_TICKS), out)
        print(f"figures: {', '.join(p.name for p in written)}")
    print(f"output: {out.resolve()}")


#: Exit status of a run that completed but degraded: some robot was not driven as planned (its
#: link failed at some tick: a timeout, a closed link or a bad reply; it was sent no command for
#: :data:`IDLE_DEGRADED` s in a row; its controller had no input for it) or its stop was not
#: confirmed.
EXIT_DEGRADED = 3

#: A robot sent no command for this long in a row (s, emulated: a stale pose, a busy or failed
#: link) was left long enough for its board's watchdog to stop it: the run is degraded. Shorter
#: gaps (a late tracker frame, a slow reply) are counted in the log and the summary only.
IDLE_DEGRADED = 0.5


def degradations(result: LoopResult) -> list[str]:
    """What degraded a run, one line per robot affected (empty for a clean run)."""
    found: list[str] = []
    per_robot = result.summary.get("per_robot", [])
    failures = result.summary.get("controller_errors") or []
    texts = result.summary.get("link_error_text") or []
    longest = result.summary.get("idle_longest") or []
    for index, robot in enumerate(per_robot):
        errors = int(robot.get("link_errors", 0))
        stale = int(robot.get("stale", 0))
        gap = float(longest[index]) if index < len(longest) else 0.0
        no_input = int(robot.get("no_input", 0))
        stop = result.stops[index] if index < len(result.stops) else ""
        what = []
        if errors:
            last = texts[index] if index < len(texts) and texts[index] else ""
            what += [f"{errors} ticks with a link error" + (f" (last: {last})" if last else "")]
        if gap >= IDLE_DEGRADED:
            what += [f"no command for {gap:.2f} s in a row"]
            what += [f"{stale} ticks with a stale pose"] if stale else []
        if no_input:
            why = failures[index] if index < len(failures) and failures[index] else ""
            what += [f"{no_input} ticks without controller input (stopped)"]
            what += [f"last failure: {why}"] if why else []
        what += [f"stop not confirmed ({stop})"] if stop else []
        if what:
            found.append(f"robot {index}: " + ", ".join(what))
    return found


def _exit_code(result: LoopResult) -> int:
    if result.end == "completed":
        degraded = degradations(result)
        for line in degraded:
            print(f"nidmpc run: degraded: {line}", file=sys.stderr)
        return EXIT_DEGRADED if degraded else 0
    if result.end == "SIGINT":
        return 130
    if result.end == "SIGTERM":
        return 143
    return 0 if result.end == "stopped" else 1


def _run_emulated(args: argparse.Namespace, folder: Path) -> LoopResult:
    from nidmpc.driver import Emulator

    count = int(args.emulate)
    robot = robot_profile(args.profile)
    controller = build_controller(args, count, robot)
    starts = _start_poses(args, count, controller.robot_names())
    flags = ["--profile", args.profile]
    for pose in starts.tolist():
        flags += ["--pose", ",".join(repr(float(v)) for v in pose)]
    flags += shlex.split(args.emulator_args)
    with Emulator(count, args.time_scale, flags, board=args.board) as emulator:
        fleet = BoardFleet.from_emulator(
            emulator, profile=driver_profile(args.profile), timeout=args.board_timeout
        )
        try:
            fleet.prepare()
            with emulator.tracker() as tracker:
                loop = ControlLoop(
                    controller,
                    robot,
                    TrackerPoses(tracker, count, args.tracker_ids),
                    fleet,
                    _settings(args, emulator.time_scale),
                    folder,
                    meta={"source": "emulator", "emulator": emulator.command},
                )
                return loop.run()
        finally:
            fleet.close()


def _run_boards(args: argparse.Namespace, folder: Path) -> LoopResult:
    from nidmpc.driver import Tracker

    if args.tracker is None:
        raise ValueError("--port needs --tracker HOST:PORT for the poses")
    ports: list[str] = args.port
    robot = robot_profile(args.profile)
    controller = build_controller(args, len(ports), robot)
    fleet = BoardFleet.open(
        ports,
        profile=driver_profile(args.profile),
        timeout=args.board_timeout,
        baudrate=args.baudrate,
    )
    try:
        fleet.prepare()
        with Tracker(*args.tracker) as tracker:
            loop = ControlLoop(
                controller,
                robot,
                TrackerPoses(tracker, len(ports), args.tracker_ids),
                fleet,
                _settings(args, args.time_scale),
                folder,
                meta={"source": "boards", "ports": ports, "tracker": list(args.tracker)},
            )
            return loop.run()
    finally:
        fleet.close()


def _run_broker(args: argparse.Namespace, folder: Path) -> LoopResult:
    robot = robot_profile(args.profile)
    controller = build_controller(args, len(args.robot_ids or ()) or 1, robot)
    result: LoopResult = network.run_over_broker(
        args, controller, robot, _settings(args, args.time_scale), folder
    )
    return result


def _run_simulated(args: argparse.Namespace, folder: Path) -> LoopResult:
    count = int(args.simulate)
    robot = robot_profile(args.profile)
    controller = build_controller(args, count, robot)
    starts = _start_poses(args, count, controller.robot_names())
    settings = _settings(args, 1.0)
    plant = SimPlant(
        PlantProfile.of(robot, settings.period),
        starts,
        SimSettings(
            saturation=Saturation(args.plant_saturation),
            pose_noise_std=args.noise,
            delay=args.delay,
            seed=args.seed,
        ),
    )
    return run_simulated(controller, robot, plant, settings, folder)


def _profile(args: argparse.Namespace) -> str:
    """The robot preset: as given, else the one of the robots in use. The paper's GRITSbot is
    refused on serial ports: its firmware speaks its own Wi-Fi protocol, not this serial one
    (over a broker, the agents' boards decide; emulated ones may carry any preset)."""
    if args.board is not None and args.emulate is None:
        raise ValueError("--board chooses the emulated firmware: it goes with --emulate")
    if args.profile is None:
        if args.port is not None or args.broker is not None:
            return "gritsbot-x"
        if args.board is not None:
            return "gternal" if args.board == "gternal" else "gritsbot-x"
        return "gritsbot"
    if args.port is not None and args.profile == "gritsbot":
        raise ValueError(
            "--profile gritsbot is the paper's original robot; its firmware speaks its own "
            "Wi-Fi protocol, not the JSON serial protocol: use gritsbot-x or gternal"
        )
    profile: str = args.profile
    return profile


def run_main(args: argparse.Namespace) -> int:
    """Run ``nidmpc run``; returns the exit status (0 completed cleanly, 3 completed but degraded,
    130/143 after SIGINT/SIGTERM, 1 on a tracker, board or log error that ended the run, 2 on a
    bad option; docs/reliability.md)."""
    from nidmpc.driver import DriverError

    try:
        if args.from_log is not None:
            out = Path(args.output) if args.output is not None else Path(args.from_log)
            _report(Path(args.from_log), out, not args.no_figures, None)
            return 0
        for name, count in (("--emulate", args.emulate), ("--simulate", args.simulate)):
            if count is not None and not 1 <= count <= 64:
                raise ValueError(f"{name} {count}: expected 1..64 robots")
        args.profile = _profile(args)
        folder = options.output_folder(args, "run")
        if args.emulate is not None:
            result = _run_emulated(args, folder)
        elif args.simulate is not None:
            result = _run_simulated(args, folder)
        elif args.broker is not None:
            result = _run_broker(args, folder)
        else:
            result = _run_boards(args, folder)
    except ValueError as error:
        print(f"nidmpc run: {error}", file=sys.stderr)
        return 2
    except (DriverError, nidmpc.IntegrationError, OSError) as error:
        print(f"nidmpc run: {type(error).__name__}: {error}", file=sys.stderr)
        return 1
    _report(folder, folder, not args.no_figures, None, result.summary)
    return _exit_code(result)
