"""The ``nidmpc`` command.

Subcommands are registered in :data:`COMMANDS` as :class:`Command` entries (name, help, a
function that adds its arguments, a handler that returns the exit status). Adding a subcommand is
adding one entry. ``nidmpc paper`` reruns the experiment of the paper's Sec. V, ``nidmpc sweep``
runs the PMPC over a grid of ``beta`` and bounds on ``l`` (:mod:`nidmpc.cli.paper`), and
``nidmpc run`` runs the loop on emulated or real boards, over an MQTT broker, or in-process
(:mod:`nidmpc.cli.run`), and ``nidmpc agent`` drives one robot's board from its MQTT command
topic (:mod:`nidmpc.network.agent`).
"""

from __future__ import annotations

import argparse
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from nidmpc.cli.network import AGENT
from nidmpc.cli.paper import add_paper_arguments, add_sweep_arguments, paper_main, sweep_main
from nidmpc.cli.run import add_run_arguments, run_main

__all__ = ["COMMANDS", "Command", "build_parser", "main"]


@dataclass(frozen=True)
class Command:
    """One subcommand: ``add_arguments(parser)`` declares its options, ``handler(args)`` runs it
    and returns the process exit status."""

    name: str
    help: str
    add_arguments: Callable[[argparse.ArgumentParser], None]
    handler: Callable[[argparse.Namespace], int]


COMMANDS: list[Command] = [
    Command(
        "paper",
        "rerun the paper's Sec. V experiment (static NID vs PMPC)",
        add_paper_arguments,
        paper_main,
    ),
    Command(
        "sweep",
        "sweep beta and the bound on l to show where the paper's trade-off appears",
        add_sweep_arguments,
        sweep_main,
    ),
    Command(
        "run",
        "run the control loop on emulated or real boards, or in-process",
        add_run_arguments,
        run_main,
    ),
    Command(*AGENT),
]
"""The registered subcommands, in help order."""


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
