"""Run every nidmpc benchmark and its peers in one go; print one table; write docs/benchmarks.md.

Steps: configure and build the C++ benchmarks (build/bench), run the floor and nidmpc's own
benchmarks (Google Benchmark, JSON, medians of repetitions), the CasADi peers
(bench/casadi_peers.py), the CVODES sweeps once more against SUNDIALS built Release from Debian's
source (got with `apt-get source sundials` and built once under build/sundials-release; skipped,
with the reason and how to enable it printed, when apt has no deb-src entries), and the
Python-side benchmarks of the bindings when they import (bench/python_bindings.py); then take
every ratio from figures of this same run against the targets, profile the CVODES sweep with
perf when its target is missed, and write the table, the machine and the library versions to
docs/benchmarks.md (growth plots beside it), its prose from the template bench/notes.md.in.
Then the peers a user would pick instead (bench/harness/peers.py): GRAMPC built from the source
tree NIDMPC_GRAMPC_DIR names (skipped with a message where it is not set), JAX + diffrax
(skipped where they do not import; NIDMPC_JAX_PYTHON may name another Python), and the growth
of nidmpc's fleet path; their section of docs/benchmarks.md is replaced in place.
The steps live in bench/harness (build, sundials, gbench, table, report, peers).

Run: python bench/run.py [--quick] [--no-build] [--skip-casadi] [--skip-python]
     [--skip-release-sundials] [--no-doc] [--skip-peers]
     python bench/run.py --peers [--quick] [--no-doc]   (the peers alone)
These are benchmarks: they print figures and assert nothing about speed.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

from harness import peers
from harness.build import BUILD, DOC, HERE, OUT, PLOT, ROOT, build, machine, sh
from harness.gbench import RK4_ROUNDS, google_benchmark, profile_cvodes, rk4_rounds
from harness.report import render_doc
from harness.sundials import CVODES_ROUNDS, release_cvodes
from harness.table import build_table, growth_section, plot, record_history


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repetitions (a smoke run)")
    parser.add_argument("--no-build", action="store_true")
    parser.add_argument("--skip-casadi", action="store_true")
    parser.add_argument("--skip-python", action="store_true")
    parser.add_argument("--no-doc", action="store_true", help="do not write docs/benchmarks.md")
    parser.add_argument(
        "--skip-release-sundials",
        action="store_true",
        help="do not build SUNDIALS Release from Debian's source to time CVODES against it too",
    )
    parser.add_argument("--peers", action="store_true", help="only the GRAMPC and JAX peers")
    parser.add_argument("--skip-peers", action="store_true")
    args = parser.parse_args()
    OUT.mkdir(parents=True, exist_ok=True)
    if args.peers:
        return run_peers(args.quick, not args.no_doc)
    start = time.time()
    info = machine()
    print("machine:", info)
    cas = None
    if not args.skip_casadi:
        try:
            import casadi  # noqa: F401

            cmd = [
                sys.executable,
                str(HERE / "casadi_peers.py"),
                "--out",
                str(OUT / "casadi_peers.json"),
            ]
            sh(cmd + (["--quick"] if args.quick else []))
            cas = json.loads((OUT / "casadi_peers.json").read_text())
        except ImportError:
            print("casadi is not installed (pip install '.[bench]'): peers skipped")
    if not args.no_build:
        build(HERE / "out" / "casadi_gen" / "rk4_vg.c" if cas else None)
    reps, min_time = (3, 0.05) if args.quick else (11, 0.1)
    floor = google_benchmark(BUILD / "bench" / "bench_floor_rk4", reps, min_time, "floor_rk4")
    nid_exe = BUILD / "bench" / "bench_nidmpc"
    nid = google_benchmark(nid_exe, reps, min_time, "nidmpc") if nid_exe.exists() else None
    if nid:
        rk4_rounds(nid_exe, nid, reps, min_time, 0 if args.quick else RK4_ROUNDS)
    rel = (
        None
        if args.skip_release_sundials or not nid
        else release_cvodes(
            nid_exe,
            reps,
            min_time,
            1 if args.quick else CVODES_ROUNDS,
            not args.no_build,
            bool(cas),
        )
    )

    py = None
    if not args.skip_python:
        env = dict(os.environ, PYTHONPATH=str(ROOT / "python"))
        probe = subprocess.run(
            [sys.executable, "-c", "import nidmpc; nidmpc.FleetSolver"],
            env=env,
            capture_output=True,
            text=True,
            check=False,
        )
        if probe.returncode == 0:
            sh(
                [
                    sys.executable,
                    str(HERE / "python_bindings.py"),
                    "--out",
                    str(OUT / "python_bindings.json"),
                    *(["--quick"] if args.quick else []),
                ],
                env=env,
            )
            py = json.loads((OUT / "python_bindings.json").read_text())
        else:
            print("nidmpc bindings do not import: Python benchmarks skipped\n" + probe.stderr)

    table = build_table(nid, floor, cas, py, rel)
    print()
    print(table.text())
    spread = record_history(table, args.quick)
    growth_md, series = growth_section(nid, cas, py)
    cvodes_missed = any(r[0].startswith("CVODES") and r[5] != "yes" for r in table.rows)
    profile = profile_cvodes(nid_exe) if (cvodes_missed and nid_exe.exists()) else ""
    if profile:
        print("\nperf profile of one CVODES sweep:\n" + profile)
    elapsed = time.time() - start
    info["load_end"] = " ".join(f"{x:.2f}" for x in os.getloadavg())
    print(f"\ntotal {elapsed:.0f} s")
    if not args.no_doc:
        plotted = plot(series)
        DOC.write_text(
            render_doc(
                info,
                table,
                growth_md,
                floor,
                nid,
                cas,
                py,
                profile,
                plotted,
                args.quick,
                elapsed,
                spread,
                rel,
            )
        )
        print("wrote", DOC, "and" if plotted else "", PLOT if plotted else "")
    if not args.skip_peers:
        run_peers(args.quick, not args.no_doc)
    return 0


def run_peers(quick: bool, doc: bool) -> int:
    """GRAMPC and JAX + diffrax against nidmpc, and the fleet path's growth; prints the tables
    and, with doc, replaces the peers' section of docs/benchmarks.md."""
    start = time.time()
    load = " ".join(f"{x:.2f}" for x in os.getloadavg())
    g = peers.run_grampc(quick)
    j = peers.run_jax(quick)
    growth = peers.run_growth(quick)
    plotted = peers.plot_growth(growth) if doc else False
    text = peers.section(g, j, growth, plotted, load, time.time() - start)
    print()
    print(text)
    if doc:
        old = DOC.read_text() if DOC.exists() else "# Benchmarks\n"
        DOC.write_text(peers.splice(old, text))
        print("wrote", DOC, "and" if plotted else "", peers.PEER_PLOT if plotted else "")
    return 0


if __name__ == "__main__":
    sys.exit(main())
