"""Benchmark of a fleet over MQTT in real time (not a test): the Robotarium topology on loopback.

For each fleet size (``--robots``, default 20), starts mosquitto on 127.0.0.1 (a free port), the
emulator with that many robots, one agent process per robot (``python -m
nidmpc.network.agent``) on its pty, and the tracker bridge; runs the control loop
(``nidmpc.loop.ControlLoop``, static-l ellipse tracking) on the MQTT plant at the real 0.033 s
period (time scale 1) for ``--duration`` seconds; then prints, per fleet size:

- commands: published by the loop, received by the agents, written to the boards, superseded
  (a newer one arrived within the agent's 16 ms write interval) and lost (published, never
  received), summed over the agents' own counters;
- command latency, from the loop's publication (``time.monotonic()`` stamped into the message)
  to the end of the board's write (the agent's clock: the same host), p50 / p99 / max;
- the plant's ``send`` (the network path's share of a tick: N publishes) p50 / p99 / max, the
  loop's overruns, and the ticks whose link state was not ``ok``.

``--isolate-loop`` gives the loop a core of its own: the benchmark pins itself (the loop and its
threads) to the first CPU before it starts anything, and every other process (mosquitto, the
emulator, the agents, the bridge; every thread of each) to the other CPUs once the fleet is up.
On the real Robotarium those run on other computers (the broker's, the robots' own, the
tracker's); this stands in for a host that runs the loop alone.

Run::

    PYTHONPATH=python .venv/bin/python bench/network_fleet.py --robots 20,50 --duration 60
"""

from __future__ import annotations

import argparse
import json
import math
import os
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

import nidmpc
from nidmpc.control import ReferenceTracker
from nidmpc.driver import Emulator
from nidmpc.loop import ControlLoop, LoopSettings, read_log
from nidmpc.network.client import BrokerOptions
from nidmpc.network.launch import Child, Mosquitto, start_agent, start_bridge
from nidmpc.plant.mqtt import MqttPlant


def _stats(values: Any, scale: float = 1e3) -> dict[str, float]:
    data = np.asarray(values, dtype=np.float64) * scale
    if data.size == 0:
        return {"p50": math.nan, "p99": math.nan, "max": math.nan}
    return {
        "p50": float(np.percentile(data, 50)),
        "p99": float(np.percentile(data, 99)),
        "max": float(np.max(data)),
    }


def pin(pid: int | None, cpus: set[int]) -> int:
    """Pin every thread of process ``pid`` to ``cpus`` (Linux keeps an affinity per thread);
    the number of threads pinned."""
    if pid is None:
        return 0
    done = 0
    try:
        tasks = list(Path(f"/proc/{pid}/task").iterdir())
    except FileNotFoundError:  # the process ended: its losses show in the counts
        return 0
    for task in tasks:
        try:
            os.sched_setaffinity(int(task.name), cpus)
            done += 1
        except ProcessLookupError:  # the thread ended meanwhile
            pass
    return done


def run_fleet(
    count: int, duration: float, folder: Path, others: set[int] | None = None
) -> dict[str, Any]:
    """One real-time run of ``count`` robots over MQTT; the figures of the table. ``others``:
    the CPUs every process but this one is pinned to (``None``: leave them)."""
    folder.mkdir(parents=True, exist_ok=True)
    robot = nidmpc.RobotProfile.gritsbot()
    refs = [nidmpc.EllipseReference(phase=2 * math.pi * i / count) for i in range(count)]
    ids = [str(10 + i) for i in range(count)]
    flags = ["--profile", "gritsbot"]
    for ref in refs:
        r, rdot = ref(0.0)
        heading = math.atan2(float(rdot[1]), float(rdot[0]))
        flags += ["--pose", f"{float(r[0])!r},{float(r[1])!r},{heading!r}"]
    agents: list[Child] = []
    bridge: Child | None = None
    with Mosquitto() as broker, Emulator(count, 1.0, flags, ready_timeout=30.0) as emu:
        try:
            for index, robot_id in enumerate(ids):
                agents.append(
                    start_agent(
                        emu.devices[index],
                        broker.address,
                        robot_id,
                        "--profile",
                        "gritsbot",
                        "--stats",
                        str(folder / f"agent-{robot_id}.json"),
                    )
                )
            host, port = emu.tracker_address
            bridge = start_bridge(f"{host}:{port}", broker.address, ids)
            with MqttPlant(BrokerOptions.parse(broker.address), ids, robot, stamp=True) as plant:
                plant.wait_ready(30.0)
                if others is not None:
                    pids = [broker.pid, emu.pid, bridge.process.pid if bridge else None]
                    pids += [child.process.pid for child in agents]
                    for pid in pids:
                        pin(pid, others)
                loop = ControlLoop(
                    ReferenceTracker(robot, refs, mode="static"),
                    robot,
                    plant.poses,
                    plant.commands,
                    LoopSettings(time_scale=1.0, duration=duration),
                    folder / "run",
                    warn=lambda text: None,
                )
                result = loop.run()
                time.sleep(0.3)  # the last commands reach the agents
                published = plant.commands.published
                send_times = list(plant.commands.send_times)
                send_cpu = list(plant.commands.send_cpu)
                pose_counters = plant.poses.counters.as_dict()
        finally:
            for child in agents:
                child.stop()
            if bridge is not None:
                bridge.stop()
    received = written = superseded = 0
    latencies: list[float] = []
    deliveries: list[float] = []
    agent_cpu = 0.0
    for robot_id in ids:
        stats = json.loads((folder / f"agent-{robot_id}.json").read_text())
        # The final zero commands of the loop's stop are counted too; so is "stop_all".
        received += stats["commands"]["accepted"]
        written += stats["written"]
        superseded += stats["superseded"]
        latencies += stats["latencies"]
        deliveries += stats["deliveries"]
        agent_cpu += stats["cpu_s"]
    log = read_log(folder / "run")
    summary = result.summary
    # Where each overrun came from: the tick, how late it started, its solve and the plant's
    # send on it (the loop calls send once on every tick it runs, in order).
    columns = log.columns
    ticks = np.asarray(columns["tick"])
    overrun_ticks = sorted({int(t) for t in ticks[np.asarray(columns["overrun"]) == 1]})
    run_ticks = sorted({int(t) for t in ticks})
    if len(send_times) != len(run_ticks):
        raise RuntimeError(f"{len(send_times)} sends for {len(run_ticks)} ticks: expected one each")
    send_at = dict(zip(run_ticks, zip(send_times, send_cpu, strict=True), strict=True))
    overrun_detail = []
    for tick in overrun_ticks:
        row = int(np.flatnonzero(ticks == tick)[0])
        wall, cpu = send_at.get(tick, (math.nan, math.nan))
        overrun_detail.append(
            {
                "tick": tick,
                "lateness_ms": 1e3 * float(columns["lateness"][row]),
                "solve_ms": 1e3 * float(columns["solve_time"][row]),
                "send_ms": 1e3 * wall,
                "send_cpu_ms": 1e3 * cpu,
            }
        )
    return {
        "robots": count,
        "ticks": summary["ticks"],
        "end": result.end,
        "published": published,
        "received": received,
        "written": written,
        "superseded": superseded,
        "lost": published + 2 * count - received,
        "latency_ms": _stats(latencies),
        "delivery_ms": _stats(deliveries),
        "send_ms": _stats(send_times),
        "send_cpu_ms": _stats(send_cpu),
        # CPU of the agents' run (start-up excluded) per command written, over all agents.
        "agent_cpu_ms_per_write": 1e3 * agent_cpu / max(written, 1),
        "overruns": summary["overruns"],
        "overrun_detail": overrun_detail,
        "slowest_send_tick": run_ticks[int(np.argmax(send_cpu))] if send_cpu else None,
        "link_not_ok": sum(state != "ok" for state in log.link),
        "pose_frames": pose_counters,
        "pose_age_ms": _stats(log.columns["pose_age"]),
        "jitter_ms": summary["jitter_ms"],
    }


def main() -> None:
    """Run every fleet size and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=60.0, help="seconds per fleet size")
    parser.add_argument("--robots", type=lambda s: [int(n) for n in s.split(",")], default=[20])
    parser.add_argument("--json", type=Path, help="also write the figures here")
    parser.add_argument(
        "--isolate-loop",
        action="store_true",
        help="the loop on the first CPU alone, every other process on the others",
    )
    args = parser.parse_args()
    others: set[int] | None = None
    if args.isolate_loop:
        cpus = sorted(os.sched_getaffinity(0))
        if len(cpus) < 2:
            parser.error(f"--isolate-loop needs two CPUs or more: this process may use {cpus}")
        os.sched_setaffinity(0, {cpus[0]})  # before any thread: they all inherit it
        others = set(cpus[1:])
    rows = []
    with tempfile.TemporaryDirectory() as scratch:
        for count in args.robots:
            row = run_fleet(count, args.duration, Path(scratch) / str(count), others)
            rows.append(row)
            print(f"done: {count} robots, {row['ticks']} ticks ({row['end']})", flush=True)
    if args.json:
        args.json.write_text(json.dumps(rows, indent=2) + "\n", encoding="utf-8")

    def triple(stats: dict[str, float]) -> str:
        return f"{stats['p50']:.2f} / {stats['p99']:.2f} / {stats['max']:.2f}"

    print()
    print(
        f"fleet over MQTT (mosquitto, agents, bridge on loopback), real time, 0.033 s period, "
        f"{args.duration:g} s per fleet; times in ms, p50 / p99 / max"
        + ("; the loop alone on one CPU, the rest on the others" if others else "")
    )
    print()
    print(
        "| robots | ticks | published | received | written | superseded | lost | "
        "publish-to-board-write latency | of it: delivery to the agent | plant send | pose age | "
        "overruns | link not ok |"
    )
    print("| ---: " * 13 + "|")
    cpu_rows = []
    for r in rows:
        print(
            f"| {r['robots']} | {r['ticks']} | {r['published']} | {r['received']} | "
            f"{r['written']} | {r['superseded']} | {r['lost']} | {triple(r['latency_ms'])} | "
            f"{triple(r['delivery_ms'])} | "
            f"{triple(r['send_ms'])} | {triple(r['pose_age_ms'])} | {r['overruns']} | "
            f"{r['link_not_ok']} |"
        )
        cpu_rows.append(
            f"| {r['robots']} | {triple(r['send_cpu_ms'])} | {r['agent_cpu_ms_per_write']:.2f} |"
        )
    for r in rows:
        detail = r["overrun_detail"]
        for o in detail[:10]:
            print(
                f"{r['robots']} robots, overrun on tick {o['tick']}: started "
                f"{o['lateness_ms']:.2f} ms late, solve {o['solve_ms']:.2f} ms, plant send "
                f"{o['send_ms']:.2f} ms ({o['send_cpu_ms']:.2f} ms CPU)"
            )
        if detail:
            cpu = [o["send_cpu_ms"] for o in detail if math.isfinite(o["send_cpu_ms"])]
            print(
                f"{r['robots']} robots, {len(detail)} overruns (first 10 above): the plant's "
                f"send took at most {max(cpu, default=math.nan):.2f} ms of CPU on them, the "
                f"solve at most {max(o['solve_ms'] for o in detail):.2f} ms, the latest start "
                f"{max(o['lateness_ms'] for o in detail):.2f} ms"
            )
        slowest = r["slowest_send_tick"]
        print(f"{r['robots']} robots: the plant's slowest send (CPU) on tick {slowest}")
    print()
    print("CPU time (independent of the machine's load), ms:")
    print()
    print("| robots | plant send CPU per tick | agent CPU per board write |")
    print("| ---: | ---: | ---: |")
    for line in cpu_rows:
        print(line)


if __name__ == "__main__":
    main()
