"""Paths, shell helpers and the CMake build of the C++ benchmarks; the machine's description."""

from __future__ import annotations

import os
import platform
import re
import subprocess
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent.parent  # bench/
ROOT = HERE.parent
OUT = HERE / "out"
BUILD = ROOT / "build" / "bench"
DOC = ROOT / "docs" / "benchmarks.md"
PLOT = ROOT / "docs" / "benchmarks_growth.png"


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
