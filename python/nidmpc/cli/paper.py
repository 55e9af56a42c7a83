"""``nidmpc paper`` reruns the paper's Sec. V experiment; ``nidmpc sweep`` runs the PMPC over a
grid of ``beta`` and upper bounds on ``l`` to show where the paper's trade-off appears."""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import replace

from nidmpc.analysis.metrics import (
    format_metrics_markdown,
    format_sweep_markdown,
    save_metrics,
    save_sweep,
)
from nidmpc.cli import options
from nidmpc.control.base import ControllerGroups
from nidmpc.control.tracking import ReferenceTracker, tracker_mode
from nidmpc.experiments.executor import (
    DEFAULT_SCHEDULER_TIMEOUT,
    check_scheduler,
    check_workers,
    make_executor,
)
from nidmpc.experiments.paper import (
    CONTROLLERS,
    ExperimentSettings,
    build_controller,
    experiment_metrics,
    run_experiment,
    run_sweep,
)
from nidmpc.loop.log import read_log
from nidmpc.loop.settings import Saturation
from nidmpc.profiles import preset

__all__ = ["add_paper_arguments", "add_sweep_arguments", "paper_main", "sweep_main"]


def _add_experiment_arguments(parser: argparse.ArgumentParser) -> None:
    """Options shared by ``paper`` and ``sweep``."""
    robot = parser.add_argument_group("robot")
    options.add_robot(robot)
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
        "--pose",
        type=options.triple,
        metavar="X,Y,THETA",
        default=(0.4, 0.0, math.pi / 2),
        help="start pose (m, m, rad); default 0.4,0,pi/2 (on the reference, tangent)",
    )
    options.add_plant(parser)
    options.add_tracker(parser)
    pmpc = parser.add_argument_group("PMPC start")
    pmpc.add_argument("--l0", type=float, help="first guess of l (m); default l*")
    pmpc.add_argument("--dt0", type=float, default=1.0, help="first guess of dt (s)")
    pmpc.add_argument(
        "--gamma",
        type=options.pair,
        metavar="G1,G2",
        default=(0.001, 0.01),
        help="Alg. 1 step sizes; default 0.001,0.01",
    )


def _settings_from(args: argparse.Namespace) -> ExperimentSettings:
    overrides = {
        "wheel_radius": args.wheel_radius,
        "base_length": args.base_length,
        "max_speed": args.max_speed,
        "wheel_speed_limit": args.wheel_speed_limit,
        "period": args.period,
    }
    profile = replace(preset(args.profile), **{k: v for k, v in overrides.items() if v is not None})
    return ExperimentSettings(
        profile=profile,
        duration=args.duration,
        start_pose=args.pose,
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
        backend=args.backend,
        saturation=Saturation(args.plant_saturation),
        pose_noise_std=args.noise,
        delay=args.delay,
        seed=args.seed,
        controllers=tuple(getattr(args, "controllers", None) or ("static",)),
    )


def _controllers(text: str) -> list[str]:
    names = [tracker_mode(c.strip()) for c in text.split(",") if c.strip()]
    if not names:
        raise argparse.ArgumentTypeError(f"{text!r}: expected comma-separated controller names")
    return names


def add_paper_arguments(parser: argparse.ArgumentParser) -> None:
    """Declare the options of ``nidmpc paper``."""
    _add_experiment_arguments(parser)
    parser.add_argument(
        "--controllers",
        type=_controllers,
        default=list(CONTROLLERS),
        help=f"comma-separated subset of {','.join(CONTROLLERS)}",
    )
    options.add_output(parser, "paper")


def paper_main(args: argparse.Namespace) -> int:
    """Run ``nidmpc paper``; returns the exit status."""
    from nidmpc.analysis.plots import FIGURE_TICKS, save_figures

    try:
        settings = _settings_from(args)
        controller = build_controller(settings)
    except ValueError as error:
        print(f"nidmpc paper: {error}", file=sys.stderr)
        return 2
    folder = options.output_folder(args, "paper")
    print(
        f"nidmpc paper: {settings.ticks} ticks of {settings.profile.period} s, "
        f"static l* = {settings.static_l:.4f} m, beta = {settings.beta}, "
        f"l in [{settings.l_lower}, {settings.l_upper}] m, "
        f"dt in [{settings.dt_lower}, {settings.dt_upper}] s, "
        f"plant saturation {settings.saturation.value}"
    )
    run_experiment(settings, folder, options.progress_stream(args), controller=controller)
    metrics = experiment_metrics(folder)
    save_metrics(metrics, folder)
    if not args.no_figures:
        save_figures(read_log(folder, max_ticks=FIGURE_TICKS), folder)
    parts = (
        [part for part, _ in controller.parts]
        if isinstance(controller, ControllerGroups)
        else [controller]
    )
    for part in parts:
        if isinstance(part, ReferenceTracker) and part.initial is not None:
            first = part.initial
            print(
                f"{part.name}: first tick converged to l = {float(first.l[0]):.6g} m, "
                f"dt = {float(first.dt[0]):.6g} s"
            )
    print(format_metrics_markdown(metrics))
    print(f"output: {folder.resolve()}")
    return 0


def add_sweep_arguments(parser: argparse.ArgumentParser) -> None:
    """Declare the options of ``nidmpc sweep``."""
    _add_experiment_arguments(parser)
    parser.add_argument(
        "--betas",
        type=options.floats,
        default=[0.01, 0.5, 0.9, 0.95, 0.97, 0.99, 0.999],
        help="comma-separated beta values",
    )
    parser.add_argument(
        "--l-uppers",
        type=options.floats,
        default=[0.5, 0.2, 0.1],
        help="comma-separated upper bounds on l (m)",
    )
    parser.add_argument(
        "--controller",
        type=tracker_mode,
        choices=("pmpc_converged", "pmpc_paper"),
        default="pmpc_converged",
        help="which PMPC to sweep",
    )
    where = parser.add_argument_group("where the runs go (one task per run)")
    where.add_argument(
        "--workers",
        type=_workers,
        default=1,
        metavar="N",
        help="run the sweep on N processes of this machine; default 1 (in this process)",
    )
    where.add_argument(
        "--scheduler",
        type=_scheduler,
        metavar="tcp://HOST:PORT",
        help="run the sweep on the Dask cluster of this scheduler (the cluster extra); its "
        "workers must see the output folder",
    )
    where.add_argument(
        "--scheduler-timeout",
        type=float,
        default=DEFAULT_SCHEDULER_TIMEOUT,
        metavar="S",
        help=f"give up on --scheduler after S seconds; default {DEFAULT_SCHEDULER_TIMEOUT:g}",
    )
    options.add_output(parser, "sweep")


def _workers(text: str) -> int:
    try:
        return check_workers(int(text))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{text!r}: expected a whole number of processes >= 1"
        ) from None


def _scheduler(text: str) -> str:
    try:
        return check_scheduler(text)
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def sweep_main(args: argparse.Namespace) -> int:
    """Run ``nidmpc sweep``; returns the exit status."""
    from nidmpc.analysis.plots import plot_sweep

    try:
        folder = options.output_folder(args, "sweep")
        settings = _settings_from(args)
        with make_executor(
            args.workers, args.scheduler, timeout=args.scheduler_timeout
        ) as executor:
            rows = run_sweep(
                settings,
                args.betas,
                args.l_uppers,
                folder,
                args.controller,
                options.progress_stream(args),
                executor=executor,
            )
    except (ValueError, ImportError, ConnectionError) as error:
        print(f"nidmpc sweep: {error}", file=sys.stderr)
        return 2
    save_sweep(rows, folder)
    if not args.no_figures:
        plot_sweep(rows, folder / "sweep.png", settings.static_l)
    print(format_sweep_markdown(rows))
    print(f"output: {folder.resolve()}")
    return 0
