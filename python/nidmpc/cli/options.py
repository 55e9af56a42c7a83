"""Option groups shared by the commands, with one syntax everywhere.

Pairs and triples are comma-separated (``--l-bounds LO,HI``, ``--dt-bounds LO,HI``,
``--pose X,Y,THETA``, ``--noise SX,SY,STHETA``); a robot is a preset name (``--profile NAME``,
one of :data:`nidmpc.profiles.PRESETS`); ``--saturation`` is always the loop's own (before it
sends) and ``--plant-saturation`` a simulated plant's.
"""

from __future__ import annotations

import argparse
import datetime
import math
import sys
from pathlib import Path
from typing import TextIO

from nidmpc.loop.settings import Saturation
from nidmpc.profiles import PRESETS

__all__ = [
    "add_output",
    "add_plant",
    "add_robot",
    "add_tracker",
    "floats",
    "output_folder",
    "pair",
    "progress_stream",
    "triple",
]


def floats(text: str) -> list[float]:
    """Comma-separated finite numbers."""
    try:
        values = [float(item) for item in text.split(",") if item.strip()]
    except ValueError:
        values = []
    if not values or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"{text!r}: expected comma-separated numbers")
    return values


def pair(text: str) -> tuple[float, float]:
    """``LO,HI``: two numbers."""
    try:
        values = floats(text)
    except argparse.ArgumentTypeError:
        values = []
    if len(values) != 2:
        raise argparse.ArgumentTypeError(f"{text!r}: expected two numbers LO,HI")
    return values[0], values[1]


def triple(text: str) -> tuple[float, float, float]:
    """``X,Y,THETA`` (or any three numbers)."""
    try:
        values = floats(text)
    except argparse.ArgumentTypeError:
        values = []
    if len(values) != 3:
        raise argparse.ArgumentTypeError(f"{text!r}: expected three numbers X,Y,THETA")
    return values[0], values[1], values[2]


def add_robot(
    parser: argparse.ArgumentParser | argparse._ArgumentGroup,
    default: str | None = "gritsbot",
    default_text: str | None = None,
) -> None:
    """``--profile NAME``; ``default`` None leaves the choice to the command (``default_text``
    says what it picks)."""
    parser.add_argument(
        "--profile",
        choices=sorted(PRESETS),
        default=default,
        help=f"robot preset; default {default_text or default}",
    )


def add_tracker(parser: argparse.ArgumentParser) -> None:
    """The tracker's and PMPC's options: ``--alpha``, ``--beta``, ``--l-bounds``,
    ``--dt-bounds``, ``--steps-per-tick``, ``--backend``."""
    group = parser.add_argument_group("PMPC")
    group.add_argument("--alpha", type=float, default=0.99, help="static selection's alpha")
    group.add_argument("--beta", type=float, default=0.01, help="PMPC cost weight beta")
    group.add_argument(
        "--l-bounds", type=pair, default=(0.01, 0.5), metavar="LO,HI", help="bounds on l (m)"
    )
    group.add_argument(
        "--dt-bounds", type=pair, default=(0.05, 5.0), metavar="LO,HI", help="bounds on dt (s)"
    )
    group.add_argument(
        "--steps-per-tick",
        type=int,
        default=1,
        help="Alg. 1 steps per tick of pmpc_paper (default 1, the paper)",
    )
    group.add_argument(
        "--backend",
        choices=("rk4", "cvodes", "floor"),
        default="rk4",
        help="forward/adjoint sweeps (floor: the paper's ellipse only)",
    )


def add_plant(parser: argparse.ArgumentParser) -> None:
    """A simulated plant's options: ``--plant-saturation``, ``--noise``, ``--delay``, ``--seed``."""
    group = parser.add_argument_group("simulated plant")
    group.add_argument(
        "--plant-saturation",
        choices=[s.value for s in Saturation],
        default="clipped",
        help="the plant's own wheel saturation (default clipped, as a board and the Robotarium)",
    )
    group.add_argument(
        "--noise",
        type=triple,
        default=(0.0, 0.0, 0.0),
        metavar="SX,SY,STHETA",
        help="pose noise std (m, m, rad); default none",
    )
    group.add_argument("--delay", type=float, default=0.0, help="actuation delay (s); default 0")
    group.add_argument("--seed", type=int, default=0, help="noise seed of every robot")


def add_output(parser: argparse.ArgumentParser, command: str) -> None:
    """``--output DIR``, ``--no-figures``, ``--quiet``."""
    parser.add_argument(
        "--output", type=Path, help=f"output folder (default nidmpc-{command}-<date>-<time>)"
    )
    parser.add_argument(
        "--overwrite",
        action="store_true",
        help="write into an --output folder that is not empty (its files of a run are replaced)",
    )
    parser.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    parser.add_argument("--quiet", action="store_true", help="no progress display")


def output_folder(args: argparse.Namespace, command: str) -> Path:
    """``--output``, or ``nidmpc-<command>-<date>-<time>``.

    An existing ``--output`` folder that is not empty is refused (ValueError) unless
    ``--overwrite`` is given, so a run is never written over another by mistake.
    """
    if args.output is not None:
        folder = Path(args.output)
        if folder.is_dir() and any(folder.iterdir()) and not getattr(args, "overwrite", False):
            raise ValueError(
                f"--output {folder}: the folder exists and is not empty; pass --overwrite to "
                "write over it, or choose another folder"
            )
        return folder
    stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
    return Path(f"nidmpc-{command}-{stamp}")


def progress_stream(args: argparse.Namespace) -> TextIO | None:
    """Where the progress display goes: standard error, or nowhere with ``--quiet``."""
    return None if args.quiet else sys.stderr
