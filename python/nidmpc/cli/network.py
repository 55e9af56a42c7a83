"""The network parts of the ``nidmpc`` command: ``nidmpc agent`` and ``nidmpc run --broker``.

For the command registry: :data:`AGENT` is ``(name, help, add_arguments, handler)`` of
``nidmpc agent``. For ``nidmpc run``: :func:`add_run_arguments` declares ``--broker`` (in the
group of mutually exclusive robot sources) with ``--robot-ids`` and the broker's security and
timing options; :func:`run_over_broker` runs a built controller on the fleet over the broker.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path
from typing import Any

import nidmpc
from nidmpc.network import agent
from nidmpc.network.bridge import parse_ids

__all__ = ["AGENT", "add_run_arguments", "run_over_broker"]

AGENT: tuple[
    str, str, Callable[[argparse.ArgumentParser], None], Callable[[argparse.Namespace], int]
] = (
    "agent",
    "drive one robot's board from its MQTT command topic (the robot-side agent)",
    agent.add_arguments,
    agent.command,
)
"""``nidmpc agent --port DEV --broker HOST:PORT --id ID``."""


def _ids(text: str) -> list[str]:
    try:
        return parse_ids(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def add_run_arguments(
    sources: argparse._ActionsContainer, group: argparse._ActionsContainer
) -> None:
    """``--broker HOST:PORT`` into ``sources`` (the exclusive robot sources of ``nidmpc run``);
    ``--robot-ids``, ``--status-timeout``, ``--broker-timeout`` and the security flags into
    ``group``."""
    sources.add_argument(
        "--broker",
        metavar="HOST:PORT",
        help="drive robots over this MQTT broker (matlab_api/<id>, the tracker topic)",
    )
    group.add_argument(
        "--robot-ids",
        type=_ids,
        metavar="ID,ID,...",
        help="with --broker: the robots' ids, e.g. 3,7,12 (robot i is the i-th)",
    )
    group.add_argument(
        "--status-timeout",
        type=float,
        default=1.5,
        help="with --broker: a robot whose agent answers no status GET for this long is "
        "LinkTimeout (s, real; default 1.5)",
    )
    group.add_argument(
        "--broker-timeout",
        type=float,
        default=5.0,
        help="with --broker: end the run (exit 1) when the broker stays unreachable this long "
        "(s, real; default 5)",
    )
    group.add_argument(
        "--ready-timeout",
        type=float,
        default=10.0,
        help="with --broker: wait this long for every agent and robot before starting (s)",
    )
    agent.add_broker_arguments(group)


def run_over_broker(
    args: argparse.Namespace,
    controller: Any,
    robot: nidmpc.RobotProfile,
    settings: Any,
    folder: Path,
) -> Any:
    """Run ``controller`` (built for ``len(args.robot_ids)`` robots) with ``settings`` on the
    fleet behind ``args.broker``; the :class:`LoopResult`. Raises ValueError for bad options and
    DriverError when the fleet is not ready."""
    from nidmpc.loop import ControlLoop
    from nidmpc.plant.mqtt import MqttPlant

    if not args.robot_ids:
        raise ValueError("--broker needs --robot-ids ID,ID,... (one id per robot)")
    if controller.count != len(args.robot_ids):
        raise ValueError(
            f"--robot-ids lists {len(args.robot_ids)} robots, the controller has {controller.count}"
        )
    for name in ("status_timeout", "broker_timeout", "ready_timeout"):
        value = getattr(args, name)
        if not value > 0:
            raise ValueError(f"--{name.replace('_', '-')} {value!r}: expected a positive number")
    options = agent.broker_options(args)
    plant = MqttPlant(
        options,
        args.robot_ids,
        robot,
        status_timeout=args.status_timeout,
        broker_timeout=args.broker_timeout,
    )
    with plant:
        plant.wait_ready(args.ready_timeout)
        loop = ControlLoop(
            controller,
            robot,
            plant.poses,
            plant.commands,
            settings,
            folder,
            meta={"source": "mqtt", "broker": options.address, "robot_ids": args.robot_ids},
        )
        return loop.run()
