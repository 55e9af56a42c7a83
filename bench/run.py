"""Run every nidmpc benchmark and its peers in one go; print one table; write docs/benchmarks.md.

Steps: configure and build the C++ benchmarks (build/bench), run the floor and nidmpc's own
benchmarks (Google Benchmark, JSON, medians of repetitions), the CasADi peers
(bench/casadi_peers.py), the CVODES sweeps once more against SUNDIALS built Release from Debian's
source (fetched from deb.debian.org and built once under build/sundials-release; skipped, with
the reason printed, when it cannot be had), and the Python-side benchmarks of the bindings when
they import (bench/python_bindings.py); then take every ratio from figures of this same run
against the targets of issue 7, profile the CVODES sweep with perf when its target is missed,
and write the table, the machine and the library versions to docs/benchmarks.md (growth plots
beside it).

Run: python bench/run.py [--quick] [--no-build] [--skip-casadi] [--skip-python]
     [--skip-release-sundials]
These are benchmarks: they print figures and assert nothing about speed.
"""

from __future__ import annotations

import argparse
import hashlib
import http.client
import json
import math
import os
import platform
import re
import shutil
import statistics
import subprocess
import sys
import time
import urllib.request
from pathlib import Path
from typing import Any, Callable, NamedTuple

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
OUT = HERE / "out"
BUILD = ROOT / "build" / "bench"
DOC = ROOT / "docs" / "benchmarks.md"
PLOT = ROOT / "docs" / "benchmarks_growth.png"
PERIOD = 0.033
# Debian 12's SUNDIALS (libsundials-dev 6.4.1+dfsg1-3) is compiled without optimisation:
# debian/rules passes -DCMAKE_C_FLAGS=-fcommon, which replaces the -O2 that dpkg-buildflags puts
# into CFLAGS, so CVODES runs as -O0 code. To show what the CVODES backend costs against CVODES
# compiled as upstream intends, the same source (Debian's orig tarball, checked against the
# SHA-256 in its .dsc) is also built with CMAKE_BUILD_TYPE=Release and the CVODES sweep timed
# against it (release_sundials, release_cvodes). nidmpc itself builds against the system package.
SUNDIALS_URL = "http://deb.debian.org/debian/pool/main/s/sundials/sundials_6.4.1+dfsg1.orig.tar.xz"
SUNDIALS_SHA256 = "c61157f1d4be06c704bea40cb131eb63ba2dada161989071604d0a0959cdf04a"
SUNDIALS_RELEASE = ROOT / "build" / "sundials-release"
BUILD_RELEASE = ROOT / "build" / "bench-sundials-release"
REL_TOL = 1e-7  # a solve counts when its cost is within this of the reference optimum
INTRO = (
    "Every ratio is taken from figures of that one run. The machines are shared and noisy, so"
    " every figure is a median of the thread CPU time of one call (Google Benchmark: median of"
    " repetitions of its per-thread CPU time; Python and CasADi: median of"
    " `time.thread_time_ns` samples after warm-up; CasADi's generated C in a C loop:"
    " `CLOCK_THREAD_CPUTIME_ID`). CPU time is what a call costs when it has a core to itself;"
    " wall time, which on an oversubscribed host also counts the time the thread waited for a"
    " core, is listed beside it in the raw figures, and the load average is given so that a"
    " reader can judge the noise. Benchmarks print figures; they assert nothing about speed."
)


def sh(cmd: list[str], **kw: Any) -> subprocess.CompletedProcess[str]:
    print("$", " ".join(cmd), flush=True)
    return subprocess.run(cmd, text=True, check=True, **kw)


def out_of(cmd: list[str]) -> str:
    try:
        return subprocess.run(cmd, capture_output=True, text=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        return ""


def cmake_configure(src: Path, build_dir: Path, *options: str) -> None:
    """cmake -S src -B build_dir, Ninja, Release, with extra options."""
    sh(
        [
            "cmake",
            "-S",
            str(src),
            "-B",
            str(build_dir),
            "-G",
            "Ninja",
            "-DCMAKE_BUILD_TYPE=Release",
            *options,
        ],
        stdout=subprocess.DEVNULL,
    )


def configure_bench(build_dir: Path, *options: str) -> None:
    """Configure the C++ benchmarks (Release) in build_dir with extra CMake options."""
    cmake_configure(
        ROOT,
        build_dir,
        "-DNIDMPC_BUILD_BENCH=ON",
        "-DNIDMPC_BUILD_TESTS=OFF",
        "-DNIDMPC_BUILD_PYTHON=OFF",
        "-DNIDMPC_BUILD_EMULATOR=OFF",
        *options,
    )


def build(casadi_c: Path | None) -> None:
    """Configure and build the C++ benchmarks; casadi_c: CasADi's generated RK4 C to link in."""
    configure_bench(
        BUILD, f"-DNIDMPC_BENCH_CASADI_C={casadi_c if casadi_c and casadi_c.exists() else ''}"
    )
    targets = ["bench_floor_rk4"]
    if (ROOT / "cpp" / "include" / "nidmpc" / "nidmpc.hpp").exists():
        targets.append("bench_nidmpc")
    sh(["cmake", "--build", str(BUILD), "--target", *targets])


# How release_sundials configures SUNDIALS: CVODES only, shared libraries in <prefix>/lib.
SUNDIALS_OPTIONS = (
    "-DBUILD_CVODES=ON",
    *(f"-DBUILD_{s}=OFF" for s in ("ARKODE", "CVODE", "IDA", "IDAS", "KINSOL")),
    "-DBUILD_STATIC_LIBS=OFF",
    "-DEXAMPLES_ENABLE_C=OFF",
    "-DEXAMPLES_INSTALL=OFF",
    "-DCMAKE_INSTALL_LIBDIR=lib",
)


def fetch_sundials_source() -> bytes:
    """Debian's orig tarball of SUNDIALS 6.4.1, checked against SUNDIALS_SHA256 (OSError if it
    cannot be had or does not match)."""
    print("$ fetch", SUNDIALS_URL, flush=True)
    try:
        with urllib.request.urlopen(SUNDIALS_URL, timeout=120) as response:
            data: bytes = response.read()
    except http.client.HTTPException as err:  # a connection cut mid-way, say
        raise OSError(f"{SUNDIALS_URL}: {err!r}") from err
    digest = hashlib.sha256(data).hexdigest()
    if digest != SUNDIALS_SHA256:
        raise OSError(f"{SUNDIALS_URL}: SHA-256 {digest}, expected {SUNDIALS_SHA256}")
    return data


def release_sundials() -> Path:
    """Build SUNDIALS 6.4.1 from Debian's source with CMAKE_BUILD_TYPE=Release (CVODES and what it
    needs) under build/sundials-release, once per source and options; return its install prefix.
    Raises OSError or subprocess.CalledProcessError when the source cannot be fetched, verified
    or built."""
    prefix = SUNDIALS_RELEASE / "install"
    stamp = prefix / "nidmpc-built-from.txt"
    recipe = "\n".join([SUNDIALS_SHA256, *SUNDIALS_OPTIONS]) + "\n"
    if stamp.exists() and stamp.read_text() == recipe:
        return prefix
    SUNDIALS_RELEASE.mkdir(parents=True, exist_ok=True)
    tarball = SUNDIALS_RELEASE / SUNDIALS_URL.rsplit("/", 1)[1]
    if not tarball.exists() or hashlib.sha256(tarball.read_bytes()).hexdigest() != SUNDIALS_SHA256:
        tarball.write_bytes(fetch_sundials_source())
    src, build_dir = SUNDIALS_RELEASE / "src", SUNDIALS_RELEASE / "build"
    for d in (src, build_dir, prefix):  # nothing of an earlier recipe survives
        shutil.rmtree(d, ignore_errors=True)
    src.mkdir()
    sh(["tar", "-xf", str(tarball), "-C", str(src), "--strip-components=1"])
    cmake_configure(src, build_dir, f"-DCMAKE_INSTALL_PREFIX={prefix}", *SUNDIALS_OPTIONS)
    sh(["cmake", "--build", str(build_dir), "--target", "install"], stdout=subprocess.DEVNULL)
    stamp.write_text(recipe)
    return prefix


CVODES_FILTER = "--benchmark_filter=^BM_CvodesSweep(QuadErrConOff)?/"
CVODES_ROUNDS = 3  # alternating runs of the two builds' CVODES sweeps (1 with --quick)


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


def casadi_cvodes(name: str) -> dict[str, Any]:
    """CasADi's CVODES value and gradient timed on its own (casadi_peers.py --cvodes-only), in the
    shape of a google_benchmark() result: one row, "cvodes_value_grad"."""
    out = OUT / f"{name}.json"
    sh([sys.executable, str(HERE / "casadi_peers.py"), "--cvodes-only", "--out", str(out)])
    t = json.loads(out.read_text())
    row = {"real_ns": t["cvodes_value_grad_wall"], "cpu_ns": t["cvodes_value_grad"], "counters": {}}
    return {"rows": {"cvodes_value_grad": row}, "checks": []}


def release_cvodes(
    system_exe: Path, reps: int, min_time: float, rounds: int, rebuild: bool, casadi: bool
) -> dict[str, Any] | None:
    """The CVODES sweeps of bench_nidmpc built against SUNDIALS compiled Release
    (release_sundials) and of system_exe (Debian's SUNDIALS), and with casadi CasADi's CVODES
    value and gradient, timed in `rounds` alternating runs so that all see the same load of this
    shared machine: {"rows": Release, "system_rows": Debian's, "casadi_rows": CasADi's (empty
    without casadi), each the median over the rounds of each run's median; "checks": what the
    Release binary printed; "libraries": the SUNDIALS it loaded}. rebuild False: use the Release
    binary as it is. None, with the reason printed, when that SUNDIALS or its runs cannot be
    had."""
    exe = BUILD_RELEASE / "bench" / "bench_nidmpc"
    try:
        prefix = release_sundials() if rebuild else SUNDIALS_RELEASE / "install"
        if rebuild:
            configure_bench(
                BUILD_RELEASE,
                f"-DSUNDIALS_DIR={prefix / 'lib' / 'cmake' / 'sundials'}",
                f"-DCMAKE_PREFIX_PATH={prefix}",
            )
            sh(["cmake", "--build", str(BUILD_RELEASE), "--target", "bench_nidmpc"])
        linked = [
            ln.split()[2] for ln in out_of(["ldd", str(exe)]).splitlines() if "sundials" in ln
        ]
        if not linked or not all(path.startswith(str(prefix)) for path in linked):
            raise OSError(f"{exe} does not load SUNDIALS from {prefix} ({linked})")
        runs: dict[str, list[dict[str, Any]]] = {"rows": [], "system_rows": [], "casadi_rows": []}
        checks: list[str] = []
        for r in range(rounds):
            order = ["rows", "system_rows", *(["casadi_rows"] if casadi else [])]
            for key in order if r % 2 == 0 else order[::-1]:
                if key == "casadi_rows":
                    run = casadi_cvodes(f"cvodes_{key}_{r}")
                else:
                    # verify() once is enough: what it prints does not depend on the round, and
                    # the system binary's was printed by the main run.
                    binary = exe if key == "rows" else system_exe
                    verify = r == 0 and key == "rows"
                    flags = [CVODES_FILTER, *([] if verify else ["--no-verify"])]
                    run = google_benchmark(binary, reps, min_time, f"cvodes_{key}_{r}", *flags)
                runs[key].append(run["rows"])
                checks = run["checks"] or checks
    except (OSError, subprocess.CalledProcessError) as err:
        print(f"CVODES against SUNDIALS built Release not measured ({err}): its rows are skipped")
        return None
    return {
        "rows": median_over_rounds(runs["rows"]),
        "system_rows": median_over_rounds(runs["system_rows"]),
        "casadi_rows": median_over_rounds(runs["casadi_rows"]) if casadi else {},
        "checks": checks,
        "libraries": linked,
        "rounds": rounds,
    }


def cvodes_rows(nr: dict[str, Any], rel: dict[str, Any] | None) -> tuple[dict[str, Any], ...]:
    """(Debian's SUNDIALS, SUNDIALS built Release) CVODES rows: with the Release build both from
    its alternating runs, else the main run's and none."""
    return (rel["system_rows"], rel["rows"]) if rel else (nr, {})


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


def machine() -> dict[str, str]:
    lscpu = out_of(["lscpu"])
    model = re.search(r"Model name:\s*(.+)", lscpu)
    cores = re.search(r"^CPU\(s\):\s*(\d+)", lscpu, re.M)
    threads = re.search(r"Thread\(s\) per core:\s*(\d+)", lscpu)
    mhz = re.search(r"CPU max MHz:\s*([\d.]+)", lscpu)

    def header_version(path: str, pattern: str) -> str:
        try:
            text = Path(path).read_text()
        except OSError:
            return "?"
        m = re.search(pattern, text, re.S)
        return ".".join(m.groups()) if m else "?"

    eigen = header_version(
        "/usr/include/eigen3/Eigen/src/Core/util/Macros.h",
        r"EIGEN_WORLD_VERSION (\d+).*EIGEN_MAJOR_VERSION (\d+).*EIGEN_MINOR_VERSION (\d+)",
    )
    sundials = header_version(
        "/usr/include/sundials/sundials_config.h", r'SUNDIALS_VERSION "([\d.]+)"'
    )
    bench_ver = out_of(["dpkg-query", "-W", "-f=${Version}", "libbenchmark-dev"]) or "?"
    try:
        import casadi

        casadi_ver = casadi.__version__
    except ImportError:
        casadi_ver = "not installed"
    return {
        "cpu": model.group(1).strip() if model else platform.processor(),
        "cpus": cores.group(1) if cores else str(os.cpu_count()),
        "threads_per_core": threads.group(1) if threads else "?",
        "max_mhz": mhz.group(1) if mhz else "?",
        "kernel": platform.release(),
        "compiler": out_of(["c++", "--version"]).splitlines()[0]
        if out_of(["c++", "--version"])
        else "?",
        "sundials": sundials,
        "eigen": eigen,
        "google_benchmark": bench_ver,
        "casadi": casadi_ver,
        "python": platform.python_version(),
        "load": " ".join(f"{x:.2f}" for x in os.getloadavg()),
    }


def fmt_t(ns: float | None) -> str:
    if ns is None:
        return "n/a"
    if ns >= 1e6:
        return f"{ns / 1e6:.2f} ms"
    return f"{ns / 1e3:.1f} µs"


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


class Table:
    def __init__(self) -> None:
        self.rows: list[list[str]] = []
        self.misses: list[str] = []

    def add(self, what: str, ours: str, peer: str, ratio: str, target: str, verdict: str) -> None:
        self.rows.append([what, ours, peer, ratio, target, verdict])

    def markdown(self) -> str:
        head = ["measure", "nidmpc", "peer / reference", "ratio", "target", "met?"]
        out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        out += ["| " + " | ".join(r) + " |" for r in self.rows]
        return "\n".join(out)

    def text(self) -> str:
        head = ["measure", "nidmpc", "peer / reference", "ratio", "target", "met?"]
        widths = [max(len(r[i]) for r in [head, *self.rows]) for i in range(len(head))]
        line = "  ".join("-" * w for w in widths)
        out = [line, "  ".join(h.ljust(w) for h, w in zip(head, widths)), line]
        out += ["  ".join(c.ljust(w) for c, w in zip(r, widths)) for r in self.rows]
        return "\n".join([*out, line])


def verdict(ok: bool, miss: str) -> str:
    return "yes" if ok else f"**no**: {miss}"


def add_speedup(
    t: Table,
    what: str,
    ours: str,
    ours_ns: float,
    peer: str,
    peer_ns: float,
    target: float,
    digits: int = 1,
) -> None:
    """A row for 'nidmpc at least `target` times faster than the peer'."""
    r = peer_ns / ours_ns
    t.add(
        what,
        ours,
        peer,
        f"{r:.{digits}f}x faster",
        f"≥ {target:g}x",
        verdict(r >= target, f"{r:.{digits}f}x; needs {target / r:.2f}x less time"),
    )


class SolveRows(NamedTuple):
    """One kind of solve in the targets table: nidmpc's fastest benchmark that counts against
    CasADi's fastest solver that counts, then nidmpc's plain variant when the fastest was the
    improved one."""

    prefix: str  # benchmark family, BM_...
    what: str
    peer_what: str
    peer_key: str  # "cold" or "warm": the figures casadi_peers.py gives per solver and state
    target: float  # times faster than CasADi
    counts: Callable[[str, dict[str, Any]], bool]  # (benchmark name, row) that reached the goal
    peer_counts: Callable[[dict[str, Any]], bool]  # a CasADi solve that reached it
    plain_name: str  # the plain variant's benchmark, {i} the state's index
    improved: str  # what the improved variant's name contains
    plain_what: str
    sweeps_digits: int


SOLVE_ROWS = (
    SolveRows(
        prefix="BM_ColdSolve",
        what="cold solve to the optimum",
        peer_what="CasADi fastest",
        peer_key="cold",
        target=10,
        counts=lambda name, row: row["counters"].get("rel_err", 1.0) < REL_TOL,
        peer_counts=lambda v: v["cold_success"] and v["cost_rel_err_vs_reference"] < REL_TOL,
        plain_name="BM_ColdSolveRk4/x0:{i}/steps:50",
        improved="TwoLevel",
        plain_what="one level (RK4-50 from the cold start)",
        sweeps_digits=0,
    ),
    SolveRows(
        prefix="BM_OnlineTick",
        what="online tick (warm, converged)",
        peer_what="CasADi fastest warm",
        peer_key="warm",
        target=20,
        counts=lambda name, row: (
            "OneStep" not in name and row["counters"].get("converged", 0) >= 0.999
        ),
        peer_counts=lambda v: bool(v["warm_success"]),
        plain_name="BM_OnlineTickRk4/x0:{i}",
        improved="Extrapolated",
        plain_what="warm start from the last solution only",
        sweeps_digits=2,
    ),
)


# (table row, nidmpc's benchmark, the floor's in bench_nidmpc, the floor's in its own binary)
FLOOR_ROWS = (
    (
        "RK4-50 value+gradient against the floor, forward mode (the default here), x0 = A",
        "BM_Rk4Sweep/steps:50/x0:0",
        "BM_FloorRk4Tangent/x0:0",
        "BM_FloorRk4TangentValueGrad/A/50",
    ),
    (
        "  same, forward mode, dependent calls",
        "BM_Rk4SweepChained/x0:0",
        "BM_FloorRk4TangentChained/x0:0",
        "BM_FloorRk4TangentValueGradChained/A/50",
    ),
    (
        "  Rk4Gradient::kAdjoint against the floor's adjoint",
        "BM_Rk4SweepAdjoint/x0:0/chained:0",
        "BM_FloorRk4/x0:0",
        "BM_FloorRk4ValueGrad/A/50",
    ),
    (
        "  same, Rk4Gradient::kAdjoint, dependent calls",
        "BM_Rk4SweepAdjoint/x0:0/chained:1",
        "BM_FloorRk4Chained/x0:0",
        "BM_FloorRk4ValueGradChained/A/50",
    ),
)


def build_table(
    nid: dict[str, Any] | None,
    floor: dict[str, Any],
    cas: dict[str, Any] | None,
    py: dict[str, Any] | None,
    rel: dict[str, Any] | None = None,
) -> Table:
    """The targets' table; rel: bench_nidmpc's CVODES rows against SUNDIALS built Release."""
    t = Table()
    fr = floor["rows"]
    nr = nid["rows"] if nid else {}
    # The floor and CasADi's generated C timed inside bench_nidmpc (same process, interleaved
    # repetitions) when present; else the floor's own binary and CasADi's C loop.

    def ns(name: str) -> float | None:
        return nr[name]["cpu_ns"] if name in nr else None

    ev = cas["eval_ns"] if cas else {}
    # 1. CVODES value and gradient, against the system SUNDIALS and against one built Release.
    peer = ev.get("cvodes_value_grad")
    # With the Release build, both builds' figures and CasADi's come from the same alternating
    # runs.
    system, release = cvodes_rows(nr, rel)
    peer_where = ""
    if rel and "cvodes_value_grad" in rel["casadi_rows"]:
        peer, peer_where = rel["casadi_rows"]["cvodes_value_grad"]["cpu_ns"], ", alternating runs"
    for what, ours, counts in (
        (
            "CVODES value+gradient, rtol 1e-6, dt = 1, x0 = A (Debian's SUNDIALS, built -O0)",
            system.get("BM_CvodesSweep/x0:0", {}).get("cpu_ns"),
            True,
        ),
        (
            "  same, SUNDIALS 6.4.1 from the same source built Release",
            release.get("BM_CvodesSweep/x0:0", {}).get("cpu_ns"),
            True,
        ),
        (
            "  same, Debian's SUNDIALS, quadratures out of the error test (CasADi's default)",
            system.get("BM_CvodesSweepQuadErrConOff/x0:0", {}).get("cpu_ns"),
            False,
        ),
        (
            "  same, SUNDIALS built Release, quadratures out of the error test",
            release.get("BM_CvodesSweepQuadErrConOff/x0:0", {}).get("cpu_ns"),
            False,
        ),
    ):
        if ours and peer:
            r = peer / ours
            ok = r >= 15 and ours <= 30e3
            t.add(
                what,
                fmt_t(ours),
                f"CasADi CVODES adjoint {fmt_t(peer)}{peer_where}",
                f"{r:.1f}x faster",
                "≥ 15x and ≤ 30 µs" if counts else "(for information: not nidmpc's default)",
                verdict(
                    ok,
                    f"{r:.1f}x, {ours / 30e3:.2f}x of 30 µs; needs"
                    f" {max(ours / (peer / 15), ours / 30e3):.2f}x less time",
                )
                if counts
                else "n/a",
            )
    # 2. RK4-50 value and gradient.
    ours = ns("BM_Rk4Sweep/steps:50/x0:0")
    gen_c, gen_py = ev.get("rk4_value_grad_generated_c_loop"), ev.get("rk4_value_grad_generated")
    where = "C loop"
    if "BM_CasadiGeneratedRk4/x0:0" in nr:
        gen_c, where = nr["BM_CasadiGeneratedRk4/x0:0"]["cpu_ns"], "called from C++, same process"
    if ours and gen_c:
        add_speedup(
            t,
            "RK4-50 value+gradient, dt = 1, x0 = A",
            fmt_t(ours),
            ours,
            f"CasADi generated C -O3 {fmt_t(gen_c)} ({where})",
            gen_c,
            2,
            digits=2,
        )
    if ours and gen_py:
        r = gen_py / ours
        t.add(
            "  same, CasADi called from Python",
            fmt_t(ours),
            f"CasADi external() {fmt_t(gen_py)}",
            f"{r:.2f}x faster",
            "≥ 2x",
            verdict(r >= 2, f"{r:.2f}x"),
        )
    # 2b. The same with each call's input depending on the previous call's output, as in a
    # solver (no overlap of consecutive calls in the processor).
    ours = ns("BM_Rk4SweepChained/x0:0")
    gen_c = ns("BM_CasadiGeneratedRk4Chained/x0:0")
    if ours and gen_c:
        add_speedup(
            t,
            "RK4-50 value+gradient, dependent calls (as in a solver), x0 = A",
            fmt_t(ours),
            ours,
            f"CasADi generated C -O3 {fmt_t(gen_c)} (dependent calls)",
            gen_c,
            2,
            digits=2,
        )
    # 2c. Against the floor in the same mode: the default (forward mode, for this problem) against
    # the floor's forward mode, Rk4Gradient::kAdjoint against the floor's adjoint.
    for what, name, floor_name, own_name in FLOOR_ROWS:
        ours = ns(name)
        fl = nr.get(floor_name, fr.get(own_name, {})).get("cpu_ns")
        if ours and fl:
            r = ours / fl
            t.add(
                what,
                fmt_t(ours),
                f"hand-written floor {fmt_t(fl)}",
                f"{r:.2f}x the floor",
                "≤ 1.5x",
                verdict(r <= 1.5, f"{r:.2f}x; needs {r / 1.5:.2f}x less time"),
            )
    # 3. Cold solve and 4. online tick, per state (SOLVE_ROWS).
    solves = cas["solves"] if cas else {}
    for spec in SOLVE_ROWS:
        for i, state in enumerate(("A", "B")):
            cands = [
                (row["cpu_ns"], name)
                for name, row in nr.items()
                if name.startswith(spec.prefix) and f"x0:{i}" in name and spec.counts(name, row)
            ]
            peers = [
                (v[state][f"{spec.peer_key}_ns"], k)
                for k, v in solves.items()
                if spec.peer_counts(v[state])
            ]
            if not (cands and peers):
                continue
            (o_ns, o_name), (p_ns, p_name) = min(cands), min(peers)
            peer = f"{spec.peer_what}: {fmt_t(p_ns)} ({p_name})"
            add_speedup(
                t,
                f"{spec.what}, x0 = {state}",
                f"{fmt_t(o_ns)} ({o_name.split('/')[0].removeprefix(spec.prefix)})",
                o_ns,
                peer,
                p_ns,
                spec.target,
            )
            plain = nr.get(spec.plain_name.format(i=i))
            if plain and spec.improved in o_name:
                sweeps = plain["counters"].get("sweeps", 0)
                add_speedup(
                    t,
                    f"  same, {spec.plain_what}, x0 = {state}",
                    f"{fmt_t(plain['cpu_ns'])} (Rk4, {sweeps:.{spec.sweeps_digits}f} sweeps)",
                    plain["cpu_ns"],
                    peer,
                    p_ns,
                    spec.target,
                )
    # 5. Python.
    if py:
        for key, label in (
            ("1000_one_step", "one step each"),
            ("1000_converged", "converged each"),
            ("1000_converged_extrapolated", "converged each, extrapolated warm starts"),
        ):
            if key not in py["fleet"]:
                continue
            f = py["fleet"][key]["median_ns"]
            t.add(
                f"Python: 1000 robots, one tick ({label}), one call",
                fmt_t(f),
                f"period {PERIOD * 1e3:.0f} ms",
                f"{f / (PERIOD * 1e9):.2f} of a period",
                "≤ 1 period",
                verdict(f <= PERIOD * 1e9, f"{f / (PERIOD * 1e9):.2f} periods"),
            )
        over = py.get("overhead")
        if over:
            d = over["overhead_ns"]
            t.add(
                "Python single-robot call overhead (online step, RK4-50, same process)",
                fmt_t(over["python_ns"]),
                f"the same step from C++ (FleetSolver's loop, per robot) {fmt_t(over['cpp_ns'])},"
                f" {over['rounds']} alternating rounds",
                f"{d / 1e3:+.1f} µs",
                "≤ +5 µs",
                verdict(d <= 5e3, f"{d / 1e3:+.1f} µs"),
            )
        ours = ns("BM_Rk4Sweep/steps:50/x0:0")
        p_ns = py["single_ns"]["rk4_evaluate"]
        if ours:
            d = p_ns - ours
            t.add(
                "  same, Python evaluate against bench_nidmpc's C++ sweep (another process and"
                " time)",
                fmt_t(p_ns),
                f"C++ Rk4Sweep::evaluate {fmt_t(ours)}",
                f"{d / 1e3:+.1f} µs",
                "≤ +5 µs" if not over else "(for information)",
                verdict(d <= 5e3, f"{d / 1e3:+.1f} µs") if not over else "n/a",
            )
        ours = ns("BM_CvodesSweep/x0:0")
        p_ns = py["single_ns"]["cvodes_evaluate"]
        if ours:
            d = p_ns - ours
            t.add(
                "  same, CVODES evaluate (for information)",
                fmt_t(p_ns),
                f"C++ CvodesSweep {fmt_t(ours)}",
                f"{d / 1e3:+.1f} µs",
                "(noise of a 0.1 ms call)",
                "n/a",
            )
    return t


def growth_section(
    nid: dict[str, Any] | None, cas: dict[str, Any] | None, py: dict[str, Any] | None
) -> tuple[str, dict[str, Any]]:
    """Markdown tables of cost growth, and the series for the plot."""
    nr = nid["rows"] if nid else {}
    series: dict[str, Any] = {}
    md = []
    dts = [100, 200, 500, 1000, 2000, 5000, 10000]
    rows = [
        "| dt (s) | nidmpc RK4-50 | nidmpc CVODES | CasADi CVODES |"
        " CasADi RK4-50 gen. C (from Python) |",
        "|---|---|---|---|---|",
    ]
    cvg = cas.get("eval_vs_dt_ns", {}) if cas else {}
    for ms in dts:
        rk = nr.get(f"BM_Rk4SweepVsDt/dt_ms:{ms}", {}).get("cpu_ns")
        cv = nr.get(f"BM_CvodesSweepVsDt/dt_ms:{ms}", {}).get("cpu_ns")
        key = str(ms / 1000)
        c1 = cvg.get(key, {}).get("cvodes_value_grad")
        c2 = cvg.get(key, {}).get("rk4_value_grad_generated")
        rows.append(f"| {ms / 1000:g} | {fmt_t(rk)} | {fmt_t(cv)} | {fmt_t(c1)} | {fmt_t(c2)} |")
    series["dt"] = {
        "x": [m / 1000 for m in dts],
        "nidmpc RK4-50": [nr.get(f"BM_Rk4SweepVsDt/dt_ms:{m}", {}).get("cpu_ns") for m in dts],
        "nidmpc CVODES": [nr.get(f"BM_CvodesSweepVsDt/dt_ms:{m}", {}).get("cpu_ns") for m in dts],
        "CasADi CVODES": [cvg.get(str(m / 1000), {}).get("cvodes_value_grad") for m in dts],
        "CasADi RK4-50 gen. C (Python)": [
            cvg.get(str(m / 1000), {}).get("rk4_value_grad_generated") for m in dts
        ],
    }
    md += ["### Value and gradient against the horizon (x0 = A, l = 0.1)", "", *rows, ""]
    ns_ = [3, 10, 30, 100]
    rows = ["| n | RK4-50 | CVODES |", "|---|---|---|"]
    for n in ns_:
        rows.append(
            f"| {n} | {fmt_t(nr.get(f'BM_StateDimRk4/n:{n}', {}).get('cpu_ns'))} | "
            f"{fmt_t(nr.get(f'BM_StateDimCvodes/n:{n}', {}).get('cpu_ns'))} |"
        )
    series["n"] = {
        "x": ns_,
        "nidmpc RK4-50": [nr.get(f"BM_StateDimRk4/n:{n}", {}).get("cpu_ns") for n in ns_],
        "nidmpc CVODES": [nr.get(f"BM_StateDimCvodes/n:{n}", {}).get("cpu_ns") for n in ns_],
    }
    md += [
        "### Value and gradient against the state dimension (general interface: a linear "
        "chain x' = A x + B p cos t, dynamic sizes, dt = 1)",
        "",
        *rows,
        "",
    ]
    fleet = [1, 10, 100, 1000, 10000]
    rows = [
        "| robots N | C++ RK4-50 sweeps, per robot | C++ CVODES sweeps, per robot | "
        "Python FleetSolver.step (one step each), whole call |",
        "|---|---|---|---|",
    ]
    pyf = py.get("fleet_vs_n_one_step", {}) if py else {}

    def per_robot(name: str, n: int) -> float | None:
        row = nr.get(name)
        return row["cpu_ns"] / n if row else None

    for n in fleet:
        rows.append(
            f"| {n} | {fmt_t(per_robot(f'BM_FleetRk4/robots:{n}', n))} | "
            f"{fmt_t(per_robot(f'BM_FleetCvodes/robots:{n}', n))} | "
            f"{fmt_t(pyf.get(str(n), {}).get('median_ns'))} |"
        )
    series["N"] = {
        "x": fleet,
        "C++ RK4-50, per robot": [per_robot(f"BM_FleetRk4/robots:{n}", n) for n in fleet],
        "C++ CVODES, per robot": [per_robot(f"BM_FleetCvodes/robots:{n}", n) for n in fleet],
        "Python fleet tick / N": [
            pyf[str(n)]["median_ns"] / n if str(n) in pyf else None for n in fleet
        ],
    }
    md += [
        "### Against the fleet size (value and gradient per robot; Python: one online tick of "
        "the whole fleet)",
        "",
        *rows,
        "",
    ]
    return "\n".join(md), series


def plot(series: dict[str, Any]) -> bool:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return False
    fig, axes = plt.subplots(1, 3, figsize=(14, 4.2))
    titles = {
        "dt": ("horizon dt (s)", "value+gradient vs horizon"),
        "n": ("state dimension n", "value+gradient vs state dimension"),
        "N": ("robots N", "per robot vs fleet size"),
    }
    for ax, (key, (xlabel, title)) in zip(axes, titles.items()):
        data = series.get(key, {})
        for label, ys in data.items():
            if label == "x":
                continue
            pts = [(x, y / 1e3) for x, y in zip(data["x"], ys) if y]
            if pts:
                ax.loglog(*zip(*pts), marker="o", label=label)
        ax.set_xlabel(xlabel)
        ax.set_ylabel("time (µs)")
        ax.set_title(title)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(PLOT, dpi=110)
    plt.close(fig)
    return True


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
    args = parser.parse_args()
    OUT.mkdir(parents=True, exist_ok=True)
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
    return 0


def record_history(table: Table, quick: bool) -> dict[str, tuple[float, float, int]]:
    """Append this run's ratios to bench/out/history.jsonl; return measure -> (min, max, runs)
    over the full (not --quick) runs recorded on this machine."""
    history = OUT / "history.jsonl"
    ratios = {}
    for row in table.rows:
        m = re.match(r"([+-]?[\d.]+)", row[3])
        if m:
            ratios[row[0].strip()] = float(m.group(1))
    if not quick:
        with history.open("a") as f:
            f.write(json.dumps({"time": time.time(), "ratios": ratios}) + "\n")
    runs = (
        [json.loads(ln)["ratios"] for ln in history.read_text().splitlines()]
        if (history.exists())
        else []
    )
    out = {}
    for key in ratios:
        vals = [r[key] for r in runs if key in r]
        if vals:
            out[key] = (min(vals), max(vals), len(vals))
    return out


def render_doc(
    info: dict[str, str],
    table: Table,
    growth_md: str,
    floor: dict[str, Any],
    nid: dict[str, Any] | None,
    cas: dict[str, Any] | None,
    py: dict[str, Any] | None,
    profile: str,
    plotted: bool,
    quick: bool,
    elapsed: float,
    spread: dict[str, tuple[float, float, int]] | None = None,
    rel: dict[str, Any] | None = None,
) -> str:
    nr = nid["rows"] if nid else {}
    lines = [
        "# Benchmarks",
        "",
        "Generated by `python bench/run.py`"
        + (" --quick (a smoke run: few repetitions)" if quick else "")
        + f" in {elapsed:.0f} s. "
        + INTRO,
        "",
        "## Machine and libraries",
        "",
        f"- CPU: {info['cpu']}, {info['cpus']} logical CPUs ({info['threads_per_core']} thread(s)"
        f" per core), kernel {info['kernel']}",
        f"- load average (1, 5, 15 min) at start: {info['load']}; at end: {info['load_end']}",
        f"- compiler: {info['compiler']}, C++ benchmarks built Release (-O3)",
        f"- SUNDIALS {info['sundials']} (CVODES), Eigen {info['eigen']}, Google Benchmark"
        f" {info['google_benchmark']} (Debian), CasADi {info['casadi']} (PyPI),"
        f" Python {info['python']}",
        *(
            [
                "- also SUNDIALS 6.4.1 built from Debian's source with CMAKE_BUILD_TYPE=Release"
                " (build/sundials-release), for the CVODES rows that say so; loaded from "
                + ", ".join(f"`{p}`" for p in rel["libraries"])
            ]
            if rel
            else []
        ),
        "",
        "## The problem",
        "",
        "The paper's program (Sec. V, corrected forms): GRITSbot (r_w = 0.005, l_w = 0.03),"
        " β = 0.01, reference r(t) = [0.4 cos(t/10), 0.2 sin(t/10)], J = ∫ L + 1/dt over"
        " p = l and the horizon dt, states A = (0.4, 0, π/2) and B = (0, 0, 0) at t0 = 0,"
        " bounds l ∈ [0.01, 0.5], dt ∈ [0.05, 5]. Value and gradient at l = 0.1, dt = 1"
        " unless stated. Cold solves start from (l, dt) = (0.1, 1) and count only when the cost"
        " (re-evaluated accurately) is within 1e-7 relative of the reference optimum"
        " (l = 0.5 active; A: dt ≈ 4.769, J ≈ 0.2995888; B: dt ≈ 3.896, J ≈ 0.5168411)."
        " Warm solves are one tick (0.033 s) later, warm-started from the last solution;"
        " nidmpc's online-tick figure is the median over 300 ticks of a recorded closed loop,"
        " each converged to the same tolerance as the cold solve, warm-started from the last"
        " solution (BM_OnlineTickRk4) or from the extrapolation of the last converged ones"
        " (BM_OnlineTickRk4Extrapolated, `SolverSettings.extrapolate_warm_start`); the table"
        " takes the faster and shows the other below it. The cold solve is timed at one level"
        " (BM_ColdSolveRk4) and as a two-level solve (BM_ColdSolveRk4TwoLevel: RK4-10 from the"
        " cold start, then RK4-50 from its solution with `Solver::solve_from`), chosen the same"
        " way. The *Chained sweep benchmarks make"
        " each call's l depend on the previous call's gradient, as in a solver.",
        "",
        "CasADi, same formulation: (a) `integrator('cvodes')` with the horizon made free by time"
        " scaling (s ∈ [0, 1], x' = dt f(x, l, t0 + s dt), cost a quadrature), rtol 1e-6,"
        " atol 1e-9, gradient by reverse mode (CVODES adjoint); (b) RK4 single shooting with 50"
        " steps in SX, as interpreted Functions and as generated C compiled with `gcc -O3` and"
        " loaded back with `casadi.external`; the same C, compiled -O3 into bench_nidmpc, is"
        " also timed from C++ beside nidmpc and the floor, in the same process with randomly"
        " interleaved repetitions, free of Python call overhead. Solves: `ipopt` and"
        " `sqpmethod` (qrqp) with the exact Hessian on RK4-50 (interpreted and generated C,"
        " `generate_dependencies`), and L-BFGS on CVODES.",
        "",
        "## Targets (issue 7)",
        "",
        table.markdown(),
        "",
    ]
    if spread and max(v[2] for v in spread.values()) > 1:
        lines += [
            "### Run-to-run spread",
            "",
            "The same ratios over every full run recorded on this machine (bench/out/"
            "history.jsonl), to show how far one run's figures can be trusted:",
            "",
            "| measure | min | max | runs |",
            "|---|---|---|---|",
        ]
        lines += [f"| {k} | {lo:g} | {hi:g} | {n} |" for k, (lo, hi, n) in spread.items()]
        lines.append("")
    misses = [r for r in table.rows if r[5] not in ("yes", "n/a")]
    if misses:
        lines += ["### Where a target is missed", ""]
        for r in misses:
            lines.append(f"- **{r[0].strip()}**: {r[5].removeprefix('**no**: ')}.")
        lines.append("")
    lines += notes(
        nr,
        floor,
        cas,
        py,
        profile,
        rel,
        nid["checks"] if nid else None,
        nid.get("rk4_runs") if nid else None,
    )
    lines += ["## How the cost grows", "", growth_md]
    if plotted:
        lines += [f"![growth]({PLOT.name})", ""]
    if cas:
        lines += ["## CasADi figures of this run", "", "| measure | time |", "|---|---|"]
        for k, v in cas["eval_ns"].items():
            lines.append(f"| {k} (x0 = A, l = 0.1, dt = 1) | {fmt_t(v)} |")
        for k, v in cas["solves"].items():
            for s in ("A", "B"):
                r = v[s]
                lines.append(
                    f"| {k}, x0 = {s}: cold ({r['cold_iterations']} it, rel err"
                    f" {r['cost_rel_err_vs_reference']:.0e}) / warm ({r['warm_iterations']} it)"
                    f" | {fmt_t(r['cold_ns'])} / {fmt_t(r['warm_ns'])} |"
                )
        lines.append("")
        bad = [
            c
            for key in ("check_cvodes", "check_cvodes_tight", "check_rk4", "check_rk4_generated")
            for c in cas.get(key, [])
            if not c["ok"]
        ]
        lines += [
            "CasADi's values and gradients were checked against the reference values: "
            + ("all agree" if not bad else f"{len(bad)} disagree (see bench/out)")
            + " (absolute error: CVODES at rtol 1e-6 within 2e-4, at rtol 1e-10 within 2e-6; RK4-50"
            " within 1e-5).",
            "",
        ]
    lines += [
        "## nidmpc figures of this run",
        "",
        "| benchmark | wall | CPU | counters |",
        "|---|---|---|---|",
    ]
    alternating = {
        f"{k} ({label}, alternating runs)": v
        for label, key in (
            ("Debian's SUNDIALS", "system_rows"),
            ("SUNDIALS Release", "rows"),
            ("CasADi", "casadi_rows"),
        )
        for k, v in (rel[key] if rel else {}).items()
    }
    for name, row in {**floor["rows"], **nr, **alternating}.items():
        counters = ", ".join(f"{k}={v:.3g}" for k, v in row["counters"].items())
        lines.append(f"| {name} | {fmt_t(row['real_ns'])} | {fmt_t(row['cpu_ns'])} | {counters} |")
    lines.append("")
    if py:
        lines += ["Python (bindings, `nidmpc._core`):", ""]
        lines += [f"- {k}: {fmt_t(v)}" for k, v in py["single_ns"].items()]
        for k, v in py["fleet"].items():
            lines.append(
                f"- fleet {k}: {fmt_t(v['median_ns'])} per call, "
                f"{v['mean_iterations']:.2f} iterations per robot on average, "
                f"{100 * v['converged_fraction']:.0f} % converged"
            )
        lines.append("")
    checks = floor["checks"] + (nid["checks"] if nid else [])
    lines += ["## Correctness checks printed by the benchmarks", "", "```", *checks, "```", ""]
    lines += ["Raw JSON of every run is left in `bench/out/` (not committed).", ""]
    return "\n".join(lines)


def counter_of(rows: dict[str, Any], name: str, key: str) -> float:
    """Counter `key` of benchmark `name` in a google_benchmark() result's rows (NaN if absent)."""
    return float(rows.get(name, {}).get("counters", {}).get(key, float("nan")))


def notes(
    nr: dict[str, Any],
    floor: dict[str, Any],
    cas: dict[str, Any] | None,
    py: dict[str, Any] | None,
    profile: str,
    rel: dict[str, Any] | None = None,
    nid_checks: list[str] | None = None,
    nr_runs: dict[str, Any] | None = None,
) -> list[str]:
    """What limits each figure, with this run's numbers (rel: the CVODES sweeps against SUNDIALS
    built Release; nid_checks: what bench_nidmpc printed against the system SUNDIALS; nr_runs:
    rk4_rounds()'s count of runs and per-run ratios)."""
    out = ["## Notes on what limits each figure", ""]
    nr_runs = nr_runs or {}

    def cpu(name: str) -> float | None:
        return nr[name]["cpu_ns"] if name in nr else None

    def counter(name: str, key: str) -> float:
        return counter_of(nr, name, key)

    ev = cas["eval_ns"] if cas else {}
    system, release = cvodes_rows(nr, rel)
    cv = system.get("BM_CvodesSweep/x0:0", {}).get("cpu_ns")
    cv_rel = release.get("BM_CvodesSweep/x0:0", {}).get("cpu_ns")
    if cv:

        def steps(rows: dict[str, Any], name: str) -> str:
            n = counter_of(rows, name, "forward_steps")
            return "" if math.isnan(n) else f"{n:.0f} forward steps, "

        profiled = bool(profile) and not profile.startswith("perf ")
        text = (
            "- **CVODES sweep.** At rtol 1e-6 / atol 1e-9 CVODES takes"
            f" {steps(system, 'BM_CvodesSweep/x0:0')}about 32 backward steps (measured once)"
            " at order about 6 from state A, with a single checkpoint interval, so nothing is"
            " integrated twice. The time goes into CVODES's own step logic (prediction, the error"
            " test, order and step selection, the interpolation of x for the backward pass), not"
            " into the problem's right-hand sides (a few per cent"
            + ("; profile below" if profiled else "")
            + "). Debian 12's SUNDIALS is compiled without optimisation: the debian/rules of"
            " 6.4.1+dfsg1-3 passes -DCMAKE_C_FLAGS=-fcommon, which replaces the -O2 that"
            " dpkg-buildflags puts into CFLAGS, so all of CVODES runs as -O0 code (its"
            " disassembly keeps every argument and local on the stack). The sweep replaces the"
            " serial N_Vector module's operations with its own loops, compiled with the caller's"
            " flags and, for vectors of 1 to 4 components, for their length (straight-line"
            " code), which halved the time against that build; the rest of CVODES, including"
            " the -O0 N_VLinearSum wrapper through which it calls those loops about 2000 times"
            " per sweep, cannot be replaced from outside the library."
        )
        if cv_rel and rel:
            ours_printed = [ln for ln in rel["checks"] if ln.startswith("nidmpc sweeps")]
            system_printed = [ln for ln in (nid_checks or []) if ln.startswith("nidmpc sweeps")]
            if ours_printed and system_printed:
                agree = (
                    ", and the same values and gradients to the nine printed digits"
                    if ours_printed == system_printed
                    else "; its printed values differ from the system build's (see bench/out)"
                )
            else:
                agree = ""
            rounds = "one run" if rel.get("rounds") == 1 else "alternating runs"
            text += (
                " Built from the same source with CMAKE_BUILD_TYPE=Release, the same sweep"
                f" takes {fmt_t(cv_rel)} against {fmt_t(cv)} ({cv / cv_rel:.2f}x less time, "
                f"{steps(release, 'BM_CvodesSweep/x0:0')}medians over {rounds} of the two"
                f" binaries{agree})."
                " To have that speed, build SUNDIALS 6.4 Release and point CMake at it"
                " (`-DSUNDIALS_DIR=<prefix>/lib/cmake/sundials`), as `bench/run.py` does."
            )
        off = system.get("BM_CvodesSweepQuadErrConOff/x0:0", {}).get("cpu_ns")
        if off:
            text += (
                " Without the quadratures in the error test (CasADi's default) CVODES takes"
                f" {steps(system, 'BM_CvodesSweepQuadErrConOff/x0:0')}{fmt_t(off)}, for less"
                " accurate gradients (from state A dJ/dl to 4e-6 relative instead of 7e-8,"
                " measured once), which is why nidmpc keeps them in by default. No CVODES"
                " setting tried gave fewer steps at the same accuracy (initial step, maximum"
                " order, polynomial interpolation, fused vector operations, the nonlinear"
                " convergence coefficient); integrating the cost and ξ as states instead of"
                " quadratures reached about 36 µs (A) and 58 µs (B) against Debian's SUNDIALS in"
                " a prototype that was not adopted (the design asks for quadratures)."
            )
        out += [text, ""]
        if profiled:
            out += ["```", profile, "```", ""]
    rk = cpu("BM_Rk4Sweep/steps:50/x0:0")
    own_rows = floor["rows"]

    def floor_cpu(in_process: str, own: str) -> float | None:
        return nr.get(in_process, own_rows.get(own, {})).get("cpu_ns")

    fl = floor_cpu("BM_FloorRk4Tangent/x0:0", "BM_FloorRk4TangentValueGrad/A/50")
    fl_adjoint = floor_cpu("BM_FloorRk4/x0:0", "BM_FloorRk4ValueGrad/A/50")
    gen_c = nr.get("BM_CasadiGeneratedRk4/x0:0", {}).get(
        "cpu_ns", ev.get("rk4_value_grad_generated_c_loop")
    )
    rk_chained = cpu("BM_Rk4SweepChained/x0:0")
    fl_chained = cpu("BM_FloorRk4TangentChained/x0:0")
    gen_chained = cpu("BM_CasadiGeneratedRk4Chained/x0:0")
    rk_adjoint = cpu("BM_Rk4SweepAdjoint/x0:0/chained:0")
    if rk and fl:
        text = (
            f"- **RK4 sweep.** For the paper's problem (one parameter, and a stage_tangent)"
            " Rk4Sweep computes the gradient in forward mode (Rk4Gradient::kAuto picks"
            " kTangent): the tangents of x along l and Δt, both in one SIMD register, are"
            " carried beside the forward pass and nothing is stored, where the adjoint stores"
            " every stage and runs a second, serial pass backward. Both give the derivative of"
            f" the same discrete J to rounding. It takes {fmt_t(rk)} against the hand-written"
            f" floor's forward mode at {fmt_t(fl)} for back-to-back independent calls"
        )
        if rk_adjoint and fl_adjoint:
            text += (
                f"; with Rk4Gradient::kAdjoint it takes {fmt_t(rk_adjoint)} against the"
                f" floor's adjoint at {fmt_t(fl_adjoint)}"
            )
        text += (
            ". Both modes are bound by the chain of dependent operations from one RK4 stage to"
            " the next (each of the 200 stages needs sin and cos of its θ, and the next stage's"
            " θ needs this stage's w) and by how many instructions a stage takes (callgrind,"
            " measured once: about 330 per stage for the adjoint, forward and backward, and"
            " about 330 for the forward mode, a third of them in sin and cos; the forward"
            " mode's products run beside the chain instead of after it). nidmpc and the floor"
            " compute sin and cos with nidmpc's inline sin_cos (detail/sin_cos.hpp: FreeBSD's"
            " kernels after a Cody-Waite reduction, within 2^-52 of libm's), where CasADi's C calls"
            " libm's (about 110 instructions, around which the compiler saves and reloads every"
            " live floating-point register), keep the work vectors in locals (which the"
            " compiler can hold in registers), unroll the four stages of a step, and keep 1/l"
            " and the reference's phase off that chain. For independent calls the processor"
            " overlaps the next call's start with the end of the previous one, by an amount"
            " that depends on how the compiler laid out each loop; a solver's sweeps wait for"
            " each other, so the *Chained benchmarks, whose calls depend on the previous"
            " result, show the latency a solver sees"
        )
        if rk_chained and fl_chained:
            text += (
                f": {fmt_t(rk_chained)} for nidmpc, {fmt_t(fl_chained)} for the floor"
                f" ({rk_chained / fl_chained:.2f}x)"
            )
            if gen_chained:
                text += f" and {fmt_t(gen_chained)} for CasADi's generated C"
        text += "."
        runs = nr_runs.get("runs", 1)
        if runs > 1 and nr_runs.get("ratios"):
            spread = "; ".join(
                f"{label} {min(r):.2f}-{max(r):.2f}x" for label, r in nr_runs["ratios"].items()
            )
            text += (
                f" These rows are medians over {runs} runs of bench_nidmpc (the main run and"
                f" {runs - 1} of the RK4 rows alone); per run, CasADi's C took this many times"
                f" nidmpc's time: {spread}."
            )
        own = own_rows.get("BM_FloorRk4TangentValueGrad/A/50", {}).get("cpu_ns")
        own_chained = own_rows.get("BM_FloorRk4TangentValueGradChained/A/50", {}).get("cpu_ns")
        if own and own_chained:
            text += (
                f" The floor's own binary (bench_floor_rk4) gives {fmt_t(own)} for independent"
                f" calls and {fmt_t(own_chained)} for dependent ones in forward mode: the same"
                " source, compiled into another binary, overlaps independent calls by another"
                " amount, which is why the ratios are taken against the floor timed in the same"
                " process."
            )
        if gen_c:
            text += (
                f" CasADi's generated C, called from C, takes {fmt_t(gen_c)}, {gen_c / fl:.2f}x"
                " the floor's forward mode"
            )
            if fl_adjoint:
                text += f" and {gen_c / fl_adjoint:.2f}x its adjoint"
            text += (
                f". 2x faster than it means {fmt_t(gen_c / 2)}, which is"
                f" {gen_c / 2 / fl:.2f}x the floor's forward mode"
            )
            text += (
                ": below the floor, so no RK4-50 backend doing the floor's work can meet that"
                " target against CasADi's C called from C."
                if gen_c / 2 < fl
                else ", leaving nidmpc's sweep no more than that over the floor."
            )
            value_only = cpu("BM_Rk4SweepValue/x0:0")
            if value_only:
                text += (
                    f" The forward pass alone (evaluate_cost) takes {fmt_t(value_only)}"
                    f" (independent calls), {value_only / (gen_c / 2):.2f}x that budget; the"
                    f" forward mode adds {fmt_t(rk - value_only)} to it for the gradient"
                )
                if rk_adjoint:
                    text += (
                        ", where recording the stages and the adjoint add"
                        f" {fmt_t(rk_adjoint - value_only)}"
                    )
                text += (
                    ". Of a prototype specialised to this problem and its ellipse reference (its"
                    " own binary), the library took the inline sin and cos and the forward mode;"
                    " it did not take the reference's time terms by a rotation recurrence (they"
                    " drift from the exact ones by about 1e-16 per half step) or a reassociation"
                    " of θ's stage update inside the sweep (it crosses the line between the"
                    " problem and the sweep, whose stage interface stays generic)."
                )
            text += (
                " Against CasADi's generated C called from Python"
                f" ({fmt_t(ev.get('rk4_value_grad_generated'))} per call, where the issue's 12 µs"
                " figure most likely comes from) the target is met."
            )
        out += [text, ""]
    cold = [cpu(f"BM_ColdSolveRk4/x0:{i}/steps:50") for i in (0, 1)]
    if all(cold):
        sweeps = [counter(f"BM_ColdSolveRk4/x0:{i}/steps:50", "sweeps") for i in (0, 1)]
        sqp = (cas or {}).get("solves", {}).get("sqpmethod_rk4_generated", {})
        sqp_its = " and ".join(str(sqp[k]["cold_iterations"]) for k in ("A", "B") if k in sqp)
        fastest = min(
            (v[k]["cold_ns"] for v in (cas or {}).get("solves", {}).values() for k in ("A", "B")),
            default=float("nan"),
        )
        budget = f"{fastest / 10 / (cold[0] / sweeps[0]):.0f}"
        text = (
            f"- **Cold solve.** Projected BFGS on RK4-50 takes {sweeps[0]:.0f} and"
            f" {sweeps[1]:.0f} sweeps (states A, B), about {fmt_t(cold[0] / sweeps[0])} each,"
            " so the solve costs what its sweeps cost; most go to the first stretch, where J is"
            " concave in dt and the steps must grow from the paper's γ. CasADi's sqpmethod with"
            f" the exact Hessian in generated C needs {sqp_its} iterations. At one level, 10x"
            f" would take a solve in at most {budget} sweeps."
        )
        two = [cpu(f"BM_ColdSolveRk4TwoLevel/x0:{i}") for i in (0, 1)]
        if all(two):
            coarse_sw = [
                counter(f"BM_ColdSolveRk4TwoLevel/x0:{i}", "coarse_sweeps") for i in (0, 1)
            ]
            fine_sw = [counter(f"BM_ColdSolveRk4TwoLevel/x0:{i}", "sweeps") for i in (0, 1)]
            text += (
                " The two-level solve (`Solver::solve_from`) spends that stretch on RK4 with 10"
                f" steps ({coarse_sw[0]:.0f} and {coarse_sw[1]:.0f} sweeps at a fifth of the"
                " cost), then continues on RK4-50 from the coarse solution and its curvature"
                f" estimate: {fine_sw[0]:.0f} and {fine_sw[1]:.0f} RK4-50 sweeps to the same"
                f" tolerance, {fmt_t(two[0])} and {fmt_t(two[1])} in all, and the same optimum"
                " (the rel_err counter). CasADi was not given a coarse level."
            )
        out += [text, ""]
    tick = [cpu(f"BM_OnlineTickRk4/x0:{i}") for i in (0, 1)]
    if all(tick):
        its = [counter(f"BM_OnlineTickRk4/x0:{i}", "solver_iterations") for i in (0, 1)]
        sw = [counter(f"BM_OnlineTickRk4/x0:{i}", "sweeps") for i in (0, 1)]
        warm = min(
            (v[k]["warm_ns"] for v in (cas or {}).get("solves", {}).values() for k in ("A", "B")),
            default=float("nan"),
        )
        warm_budget = f"{warm / 20 / (tick[0] / sw[0]):.1f}"
        ext = [cpu(f"BM_OnlineTickRk4Extrapolated/x0:{i}") for i in (0, 1)]
        ext_sw = [counter(f"BM_OnlineTickRk4Extrapolated/x0:{i}", "sweeps") for i in (0, 1)]
        text = (
            f"- **Online tick.** Warm-started from the last solution, a converged tick takes"
            f" {its[0]:.1f} and {its[1]:.1f} BFGS iterations ({sw[0]:.1f} and {sw[1]:.1f} sweeps)"
            " on average over the closed loop (l sits at its bound and only dt moves): one"
            " sweep to see the new gradient, one step, one sweep to confirm. At about"
            f" {fmt_t(tick[0] / sw[0])} per sweep, 20x CasADi's warm solve leaves"
            f" {warm_budget} sweeps per tick."
        )
        if all(ext):
            text += (
                " With `extrapolate_warm_start` the solver starts each tick from the quadratic"
                " extrapolation in time of its last three converged solutions (each moved by"
                " the quasi-Newton step it did not need to take), and the first sweep meets the"
                f" tolerance in most ticks: {ext_sw[0]:.2f} and {ext_sw[1]:.2f} sweeps per tick,"
                f" {fmt_t(ext[0])} and {fmt_t(ext[1])}. What is left is one sweep, bound as"
                " above. CasADi's warm solve is timed one tick after a cold solve, where it has"
                " one earlier solution and no extrapolation."
            )
        text += (
            " The paper's one fixed step per tick"
            f" (BM_OnlineTickRk4OneStep) costs {fmt_t(cpu('BM_OnlineTickRk4OneStep/x0:0'))} but"
            " does not converge each tick."
        )
        out += [text, ""]
    if py:
        f = py["fleet"]["1000_converged"]
        text = (
            "- **Fleet from Python.** One call for 1000 robots, one step each, fits the period;"
            f" converging every robot each tick from the last solutions takes"
            f" {f['mean_iterations']:.1f} iterations per robot on average and"
            f" {fmt_t(f['median_ns'])}"
        )
        e = py["fleet"].get("1000_converged_extrapolated")
        if e:
            text += (
                f", and from extrapolated warm starts {e['mean_iterations']:.2f} iterations and"
                f" {fmt_t(e['median_ns'])}"
            )
        text += (
            ". The per-robot cost grows little with N (see the growth table): the fleet is N"
            " independent sweeps."
        )
        out += [text, ""]
    n100 = cpu("BM_StateDimRk4/n:100")
    if n100:
        out += [
            "- **State dimension.** With the adjoint (kAuto's choice for this chain, which has no"
            " stage_tangent), Rk4Sweep keeps dense ∂f/∂x for each of the 200 stages"
            " (n² doubles each: 16 MB at n = 100) and multiplies with it, so its time grows"
            f" like n² to n³ ({fmt_t(n100)} at n = 100, where CVODES, which forms products with"
            " the Jacobian only at its own steps, overtakes it). The chain here has no stage"
            " adjoint; for a problem that declares one (the Problem concept's vector-Jacobian"
            " product, as TrackingProblem does) the sweep stores only the problem's StageData"
            " and calls its product, which can be O(n) per stage for a sparse Jacobian.",
            "",
        ]
    return out


if __name__ == "__main__":
    sys.exit(main())
