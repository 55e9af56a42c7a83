"""The ``nidmpc`` command.

Subcommands are registered in :data:`COMMANDS` as :class:`Command` entries (name, help, a
function that adds its arguments, a handler that returns the exit status). Adding a subcommand is
adding one entry, for example::

    COMMANDS.append(Command("run", "drive robots over serial", add_run_arguments, run_main))

``nidmpc paper`` reruns the experiment of the paper's Sec. V; ``nidmpc sweep`` runs the PMPC over a
grid of ``beta`` and upper bounds on ``l`` to show where the trade-off the paper describes appears.
"""

from __future__ import annotations

import argparse
import datetime
import math
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TextIO

from nidmpc import experiment
from nidmpc.sim import PlantProfile, Saturation

__all__ = ["COMMANDS", "Command", "ProgressBar", "build_parser", "main"]


@dataclass(frozen=True)
class Command:
    """One subcommand: ``add_arguments(parser)`` declares its options, ``handler(args)`` runs it
    and returns the process exit status."""

    name: str
    help: str
    add_arguments: Callable[[argparse.ArgumentParser], None]
    handler: Callable[[argparse.Namespace], int]


class ProgressBar:
    """A plain-text progress bar (no dependency) for ``progress(run, done, total)`` callbacks.

    On a terminal it redraws one line per run; otherwise it prints a line at every tenth.
    """

    def __init__(self, stream: TextIO | None = None, width: int = 30) -> None:
        self.stream = stream if stream is not None else sys.stderr
        self.width = width
        self._tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._started: dict[str, float] = {}
        self._last_tenth: dict[str, int] = {}

    def __call__(self, name: str, done: int, total: int) -> None:
        """Report ``done`` of ``total`` ticks of run ``name``."""
        now = time.perf_counter()
        start = self._started.setdefault(name, now)
        fraction = done / total if total else 1.0
        filled = round(self.width * fraction)
        bar = "#" * filled + "." * (self.width - filled)
        line = f"{name:<28} [{bar}] {100 * fraction:5.1f} % {done}/{total} {now - start:6.1f} s"
        if self._tty:
            self.stream.write("\r" + line + ("\n" if done >= total else ""))
        else:
            tenth = int(10 * fraction)
            if tenth == self._last_tenth.get(name, -1) and done < total:
                return
            self._last_tenth[name] = tenth
            self.stream.write(line + "\n")
        self.stream.flush()


def _floats(text: str) -> list[float]:
    try:
        return [float(item) for item in text.split(",") if item.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected comma-separated numbers") from None


def _add_experiment_arguments(parser: argparse.ArgumentParser) -> None:
    """Options shared by ``paper`` and ``sweep``."""
    robot = parser.add_argument_group("robot")
    robot.add_argument(
        "--profile",
        choices=("gritsbot", "gritsbot_x"),
        default="gritsbot",
        help="robot preset (default: gritsbot, the paper's)",
    )
    robot.add_argument("--wheel-radius", type=float, help="override r_w (m)")
    robot.add_argument("--base-length", type=float, help="override l_w (m)")
    robot.add_argument("--max-speed", type=float, help="override v_bar (m/s)")
    robot.add_argument("--wheel-speed-limit", type=float, help="override the wheel limit (rad/s)")
    robot.add_argument("--period", type=float, help="override the control period (s)")
    run = parser.add_argument_group("run")
    run.add_argument(
        "--duration",
        type=float,
        default=63.0,
        help="simulated time (s); default 63, one lap of the ellipse",
    )
    run.add_argument(
        "--start-pose",
        type=float,
        nargs=3,
        metavar=("X", "Y", "THETA"),
        default=(0.4, 0.0, math.pi / 2),
        help="start pose (m, m, rad); default 0.4 0 pi/2 (on the reference, tangent)",
    )
    run.add_argument(
        "--saturation",
        choices=[s.value for s in Saturation],
        default="clipped",
        help="wheel saturation of the plant (default clipped, as the Robotarium)",
    )
    run.add_argument(
        "--noise",
        type=float,
        nargs=3,
        metavar=("SX", "SY", "STHETA"),
        default=(0.0, 0.0, 0.0),
        help="pose noise std (m, m, rad); default none",
    )
    run.add_argument("--delay", type=float, default=0.0, help="actuation delay (s); default 0")
    run.add_argument("--seed", type=int, default=0, help="noise seed")
    pmpc = parser.add_argument_group("PMPC")
    pmpc.add_argument("--alpha", type=float, default=0.99, help="static selection's alpha")
    pmpc.add_argument("--beta", type=float, default=0.01, help="PMPC cost weight beta")
    pmpc.add_argument(
        "--l-bounds",
        type=float,
        nargs=2,
        metavar=("LO", "HI"),
        default=(0.01, 0.5),
        help="bounds on l (m); default 0.01 0.5",
    )
    pmpc.add_argument(
        "--dt-bounds",
        type=float,
        nargs=2,
        metavar=("LO", "HI"),
        default=(0.05, 5.0),
        help="bounds on dt (s); default 0.05 5",
    )
    pmpc.add_argument("--l0", type=float, help="Alg. 1 first guess of l (m); default l*")
    pmpc.add_argument("--dt0", type=float, default=1.0, help="Alg. 1 first guess of dt (s)")
    pmpc.add_argument(
        "--gamma",
        type=float,
        nargs=2,
        metavar=("G1", "G2"),
        default=(0.001, 0.01),
        help="Alg. 1 step sizes; default 0.001 0.01",
    )
    pmpc.add_argument(
        "--steps-per-tick",
        type=int,
        default=1,
        help="gradient steps per tick of pmpc_paper (default 1, the paper)",
    )
    pmpc.add_argument(
        "--solver",
        choices=("projected_bfgs", "gradient_descent"),
        default="projected_bfgs",
        help="method of pmpc_converged",
    )
    pmpc.add_argument(
        "--backend", choices=("rk4", "cvodes"), default="rk4", help="forward/adjoint sweep backend"
    )
    parser.add_argument(
        "--output", type=Path, help="output folder (default: nidmpc-<command>-<date>-<time>)"
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def _settings_from(args: argparse.Namespace) -> experiment.ExperimentSettings:
    profile = experiment.profile_by_name(args.profile)
    overrides = {
        "wheel_radius": args.wheel_radius,
        "base_length": args.base_length,
        "max_speed": args.max_speed,
        "wheel_speed_limit": args.wheel_speed_limit,
        "period": args.period,
    }
    profile = replace(profile, **{k: v for k, v in overrides.items() if v is not None})
    return experiment.ExperimentSettings(
        profile=PlantProfile.of(profile),
        duration=args.duration,
        start_pose=(args.start_pose[0], args.start_pose[1], args.start_pose[2]),
        alpha=args.alpha,
        beta=args.beta,
        l_lower=args.l_bounds[0],
        l_upper=args.l_bounds[1],
        dt_lower=args.dt_bounds[0],
        dt_upper=args.dt_bounds[1],
        l0=args.l0,
        dt0=args.dt0,
        gamma_p=args.gamma[0],
        gamma_dt=args.gamma[1],
        steps_per_tick=args.steps_per_tick,
        converged_method=args.solver,
        backend=args.backend,
        saturation=Saturation(args.saturation),
        pose_noise_std=(args.noise[0], args.noise[1], args.noise[2]),
        delay=args.delay,
        seed=args.seed,
        controllers=tuple(getattr(args, "controllers", None) or ("static",)),
    )


def _output_folder(args: argparse.Namespace, command: str) -> Path:
    if args.output is not None:
        return Path(args.output)
    stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
    return Path(f"nidmpc-{command}-{stamp}")


def _add_paper_arguments(parser: argparse.ArgumentParser) -> None:
    _add_experiment_arguments(parser)
    controllers = experiment.CONTROLLERS
    parser.add_argument(
        "--controllers",
        type=lambda s: [c for c in s.split(",") if c],
        default=list(controllers),
        help=f"comma-separated subset of {','.join(controllers)}",
    )
    parser.add_argument("--no-figures", action="store_true", help="skip the PNG figures")


def _paper(args: argparse.Namespace) -> int:
    from nidmpc import plots

    try:
        settings = _settings_from(args)
    except ValueError as error:
        print(f"nidmpc paper: {error}", file=sys.stderr)
        return 2
    folder = _output_folder(args, "paper")
    progress = None if args.quiet else ProgressBar()
    print(
        f"nidmpc paper: {settings.ticks} ticks of {settings.profile.period} s, "
        f"static l* = {settings.static_l:.4f} m, beta = {settings.beta}, "
        f"l in [{settings.l_lower}, {settings.l_upper}] m, "
        f"dt in [{settings.dt_lower}, {settings.dt_upper}] s, "
        f"saturation {settings.saturation.value}"
    )
    records = experiment.run_experiment(settings, progress)
    metrics = {
        name: experiment.compute_metrics(record, settings.track, settings.l_upper)
        for name, record in records.items()
    }
    experiment.save_settings(settings, folder)
    experiment.save_metrics(metrics, folder)
    experiment.save_runs(records, folder)
    if not args.no_figures:
        plots.save_all_figures(
            {name: record.columns for name, record in records.items()},
            folder,
            settings.profile.wheel_speed_limit,
            settings.static_l,
            (settings.l_lower, settings.l_upper),
            (settings.dt_lower, settings.dt_upper),
        )
    for name, record in records.items():
        if record.info:
            details = ", ".join(f"{k} = {v}" for k, v in record.info.items())
            solver = "Alg. 1" if name == "pmpc_paper" else "projected BFGS"
            print(f"{name}: first tick ({solver} to termination): {details}")
    print(experiment.format_metrics_markdown(metrics))
    print(f"output: {folder.resolve()}")
    return 0


def _add_sweep_arguments(parser: argparse.ArgumentParser) -> None:
    _add_experiment_arguments(parser)
    parser.add_argument(
        "--betas",
        type=_floats,
        default=[0.01, 0.5, 0.9, 0.95, 0.97, 0.99, 0.999],
        help="comma-separated beta values",
    )
    parser.add_argument(
        "--l-uppers",
        type=_floats,
        default=[0.5, 0.2, 0.1],
        help="comma-separated upper bounds on l (m)",
    )
    parser.add_argument(
        "--controller",
        choices=("pmpc_converged", "pmpc_paper"),
        default="pmpc_converged",
        help="which PMPC to sweep",
    )


def _sweep(args: argparse.Namespace) -> int:
    from nidmpc import plots

    try:
        settings = _settings_from(args)
    except ValueError as error:
        print(f"nidmpc sweep: {error}", file=sys.stderr)
        return 2
    folder = _output_folder(args, "sweep")
    progress = None if args.quiet else ProgressBar()
    try:
        rows = experiment.run_sweep(settings, args.betas, args.l_uppers, args.controller, progress)
    except ValueError as error:
        print(f"nidmpc sweep: {error}", file=sys.stderr)
        return 2
    experiment.save_settings(settings, folder)
    experiment.save_sweep(rows, folder)
    plots.plot_sweep(rows, folder / "sweep.png", settings.static_l)
    print(experiment.format_sweep_markdown(rows))
    print(f"output: {folder.resolve()}")
    return 0


COMMANDS: list[Command] = [
    Command(
        "paper",
        "rerun the paper's Sec. V experiment (static NID vs PMPC)",
        _add_paper_arguments,
        _paper,
    ),
    Command(
        "sweep",
        "sweep beta and the bound on l to show where the paper's trade-off appears",
        _add_sweep_arguments,
        _sweep,
    ),
]
"""The registered subcommands, in help order."""
COMMANDS.append(
    Command(
        "run",
        "run the control loop on emulated or real boards, or in-process",
        lambda parser: __import__("nidmpc.run_command").run_command.add_run_arguments(parser),
        lambda args: __import__("nidmpc.run_command").run_command.run_main(args),
    )
)


def build_parser(commands: Sequence[Command] | None = None) -> argparse.ArgumentParser:
    """The argument parser with one subparser per registered command."""
    parser = argparse.ArgumentParser(
        prog="nidmpc", description="Parametric MPC for the NID of differential-drive robots."
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for command in COMMANDS if commands is None else commands:
        child = sub.add_parser(command.name, help=command.help, description=command.help)
        command.add_arguments(child)
        child.set_defaults(handler=command.handler)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``nidmpc`` command; returns the exit status."""
    args = build_parser().parse_args(argv)
    handler: Callable[[argparse.Namespace], int] = args.handler
    return handler(args)


if __name__ == "__main__":
    sys.exit(main())
