"""Google Benchmark runs: one executable's medians, repeated rounds, and a perf profile."""

from __future__ import annotations

import json
import shutil
import statistics
import subprocess
from pathlib import Path
from typing import Any

from harness.build import OUT, out_of, sh


def google_benchmark(
    exe: Path, reps: int, min_time: float, name: str, *extra: str
) -> dict[str, Any]:
    """Run a Google Benchmark executable (extra: more flags, such as a filter); return
    run_name -> median real/cpu ns and counters."""
    json_file = OUT / f"{name}.json"
    run = sh(
        [
            str(exe),
            *extra,
            f"--benchmark_repetitions={reps}",
            "--benchmark_report_aggregates_only",
            f"--benchmark_min_time={min_time}",
            "--benchmark_enable_random_interleaving=true",
            "--benchmark_format=json",
            f"--benchmark_out={json_file}",
            "--benchmark_out_format=json",
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    checks = [ln for ln in run.stderr.splitlines() if ln.startswith(("floor", "nidmpc"))]
    for ln in checks:
        print("  " + ln)
    data = json.loads(json_file.read_text())
    scale = {"ns": 1.0, "us": 1e3, "ms": 1e6, "s": 1e9}
    rows: dict[str, Any] = {}
    for b in data["benchmarks"]:
        if b.get("aggregate_name", "median") != "median":
            continue
        unit = scale[b.get("time_unit", "ns")]
        keys = ("real_time", "cpu_time", "iterations", "repetitions", "repetition_index", "threads")
        rows[b["run_name"]] = {
            "real_ns": b["real_time"] * unit,
            "cpu_ns": b["cpu_time"] * unit,
            "counters": {
                k: v
                for k, v in b.items()
                if isinstance(v, (int, float))
                and k not in keys
                and not k.startswith(("per_family", "family_index"))
            },
        }
    return {"rows": rows, "checks": checks, "context": data.get("context", {})}


def median_over_rounds(rounds: list[dict[str, Any]]) -> dict[str, Any]:
    """Rows present in every round, each with the median over the rounds of its median times
    (counters from the first round)."""
    names = [n for n in rounds[0] if all(n in r for r in rounds)]
    return {
        n: {
            **rounds[0][n],
            "real_ns": statistics.median(r[n]["real_ns"] for r in rounds),
            "cpu_ns": statistics.median(r[n]["cpu_ns"] for r in rounds),
        }
        for n in names
    }


RK4_FILTER = (
    "--benchmark_filter=^BM_(Rk4Sweep|Rk4SweepValue|Rk4SweepChained|Rk4SweepAdjoint"
    "|CasadiGeneratedRk4|CasadiGeneratedRk4Chained|FloorRk4|FloorRk4Chained|FloorRk4Tangent"
    "|FloorRk4TangentChained)/"
)


RK4_ROUNDS = 4  # further runs of the RK4 sweep rows alone (none with --quick)


# (table row, nidmpc's benchmark, CasADi's generated C's) whose per-run ratios the notes give
RK4_RATIOS = (
    ("independent calls", "BM_Rk4Sweep/steps:50/x0:0", "BM_CasadiGeneratedRk4/x0:0"),
    ("dependent calls", "BM_Rk4SweepChained/x0:0", "BM_CasadiGeneratedRk4Chained/x0:0"),
)


def rk4_rounds(exe: Path, nid: dict[str, Any], reps: int, min_time: float, rounds: int) -> None:
    """Run the RK4 sweep rows of bench_nidmpc `rounds` more times (each its own process) and put
    into nid["rows"] the median over all runs, the main one included, of each run's median; the
    ratio to CasADi's C is within a few per cent of the 2x target, which one run's noise can move
    either way. nid["rk4_runs"]: how many runs, and per RK4_RATIOS entry the ratio of each run."""
    runs = [dict(nid["rows"])]  # a copy: nid["rows"] is updated below
    for r in range(rounds):
        try:
            runs.append(
                google_benchmark(exe, reps, min_time, f"rk4_rows_{r}", RK4_FILTER, "--no-verify")[
                    "rows"
                ]
            )
        except (OSError, subprocess.CalledProcessError) as err:
            print(f"RK4 round {r} failed ({err}): the RK4 rows use the runs that completed")
    names = set.intersection(*(set(run) for run in runs)) if len(runs) > 1 else set()
    merged = median_over_rounds([{n: run[n] for n in names} for run in runs]) if names else {}
    nid["rows"].update(merged)
    nid["rk4_runs"] = {
        "runs": len(runs) if merged else 1,
        "ratios": {
            label: [run[peer]["cpu_ns"] / run[ours]["cpu_ns"] for run in runs]
            for label, ours, peer in RK4_RATIOS
            if all(ours in run and peer in run for run in runs)
        },
    }


def profile_cvodes(exe: Path) -> str:
    """perf profile of one CVODES sweep: share of time per library and top symbols."""
    if shutil.which("perf") is None:
        return "perf not available"
    data = OUT / "perf_cvodes.data"
    try:
        subprocess.run(
            [
                "perf",
                "record",
                "-q",
                "-o",
                str(data),
                str(exe),
                "--benchmark_filter=^BM_CvodesSweep/x0:0$",
                "--benchmark_min_time=1",
            ],
            capture_output=True,
            text=True,
            check=True,
            timeout=120,
        )
        by_dso = out_of(
            [
                "perf",
                "report",
                "-i",
                str(data),
                "--stdio",
                "--no-children",
                "--sort",
                "dso",
                "--percent-limit",
                "1",
            ]
        )
        by_sym = out_of(
            [
                "perf",
                "report",
                "-i",
                str(data),
                "--stdio",
                "--no-children",
                "--sort",
                "sym",
                "--percent-limit",
                "2.5",
            ]
        )
    except (OSError, subprocess.SubprocessError) as err:
        return f"perf failed: {err}"

    def lines(text: str, n: int) -> list[str]:
        return [ln.strip() for ln in text.splitlines() if ln.strip() and not ln.startswith("#")][:n]

    return "\n".join(["by library:", *lines(by_dso, 6), "top symbols:", *lines(by_sym, 10)])
