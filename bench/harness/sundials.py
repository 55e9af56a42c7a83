"""SUNDIALS built Release from Debian's source (apt-get source), and the CVODES sweeps timed
against it and against Debian's own build in alternating rounds.

Debian 12's SUNDIALS (libsundials-dev 6.4.1+dfsg1-3) is compiled without optimisation:
debian/rules passes -DCMAKE_C_FLAGS=-fcommon, which replaces the -O2 that dpkg-buildflags puts
into CFLAGS, so CVODES runs as -O0 code. To show what the CVODES backend costs against CVODES
compiled as upstream intends, the same source (Debian's, fetched by apt from the configured
deb-src entries) is also built with CMAKE_BUILD_TYPE=Release and the CVODES sweep timed against
it. nidmpc itself builds against the system package.
"""

from __future__ import annotations

import hashlib
import json
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

from harness.build import HERE, OUT, ROOT, cmake_configure, configure_bench, out_of, sh
from harness.gbench import google_benchmark, median_over_rounds

SUNDIALS_RELEASE = ROOT / "build" / "sundials-release"
BUILD_RELEASE = ROOT / "build" / "bench-sundials-release"


# How release_sundials configures SUNDIALS: CVODES only, shared libraries in <prefix>/lib.
SUNDIALS_OPTIONS = (
    "-DBUILD_CVODES=ON",
    *(f"-DBUILD_{s}=OFF" for s in ("ARKODE", "CVODE", "IDA", "IDAS", "KINSOL")),
    "-DBUILD_STATIC_LIBS=OFF",
    "-DEXAMPLES_ENABLE_C=OFF",
    "-DEXAMPLES_INSTALL=OFF",
    "-DCMAKE_INSTALL_LIBDIR=lib",
)


class SourceUnavailable(OSError):
    """Debian's source of SUNDIALS cannot be had here (the message says how to enable it)."""


ENABLE_DEB_SRC = (
    "to enable these rows, add a deb-src entry for bookworm to apt (a file in"
    " /etc/apt/sources.list.d with 'Types: deb-src', the URIs of the system's deb entry,"
    " 'Suites: bookworm', 'Components: main'), then run apt-get update"
)


def debian_source(dest: Path) -> Path:
    """Debian's orig tarball of SUNDIALS in dest, through `apt-get source --download-only
    sundials` (apt checks every file against the signed Sources index of the configured deb-src
    entries). Raises SourceUnavailable, saying how to enable it, when apt has no source lists."""
    if shutil.which("apt-get") is None:
        raise SourceUnavailable("apt-get not found: Debian's source of SUNDIALS cannot be had")
    probe = subprocess.run(
        ["apt-get", "source", "--print-uris", "sundials"],
        capture_output=True,
        text=True,
        check=False,
    )
    if probe.returncode != 0:
        reason = probe.stderr.strip().splitlines()[-1] if probe.stderr.strip() else "failed"
        if "deb-src" in probe.stderr:
            raise SourceUnavailable(f"apt has no deb-src entries ({reason}); {ENABLE_DEB_SRC}")
        raise SourceUnavailable(f"apt-get source sundials: {reason}")
    dest.mkdir(parents=True, exist_ok=True)
    found = sorted(dest.glob("sundials_*.orig.tar.*"))
    if not found:
        sh(["apt-get", "source", "--download-only", "sundials"], cwd=dest)
        found = sorted(dest.glob("sundials_*.orig.tar.*"))
    if not found:
        raise SourceUnavailable(f"apt-get source sundials left no orig tarball in {dest}")
    return found[-1]


def source_version(tarball: Path) -> str:
    """'6.4.1+dfsg1' from sundials_6.4.1+dfsg1.orig.tar.xz."""
    return tarball.name.removeprefix("sundials_").split(".orig.")[0]


def release_sundials() -> tuple[Path, str]:
    """Build SUNDIALS from Debian's source (debian_source) with CMAKE_BUILD_TYPE=Release (CVODES
    and what it needs) under build/sundials-release, once per source and options; return its
    install prefix and the source's version. Raises OSError (SourceUnavailable when apt has no
    source lists) or subprocess.CalledProcessError when the source cannot be had or built."""
    prefix = SUNDIALS_RELEASE / "install"
    stamp = prefix / "nidmpc-built-from.txt"
    tarball = debian_source(SUNDIALS_RELEASE / "debian")
    digest = hashlib.sha256(tarball.read_bytes()).hexdigest()
    recipe = "\n".join([tarball.name, digest, *SUNDIALS_OPTIONS]) + "\n"
    if stamp.exists() and stamp.read_text() == recipe:
        return prefix, source_version(tarball)
    src, build_dir = SUNDIALS_RELEASE / "src", SUNDIALS_RELEASE / "build"
    for d in (src, build_dir, prefix):  # nothing of an earlier recipe survives
        shutil.rmtree(d, ignore_errors=True)
    src.mkdir(parents=True)
    sh(["tar", "-xf", str(tarball), "-C", str(src), "--strip-components=1"])
    cmake_configure(src, build_dir, f"-DCMAKE_INSTALL_PREFIX={prefix}", *SUNDIALS_OPTIONS)
    sh(["cmake", "--build", str(build_dir), "--target", "install"], stdout=subprocess.DEVNULL)
    stamp.write_text(recipe)
    return prefix, source_version(tarball)


CVODES_FILTER = "--benchmark_filter=^BM_CvodesSweep(QuadErrConOff)?/"


CVODES_ROUNDS = 3  # alternating runs of the two builds' CVODES sweeps (1 with --quick)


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
        if rebuild:
            prefix, version = release_sundials()
        else:
            prefix, version = SUNDIALS_RELEASE / "install", "?"
            stamp = prefix / "nidmpc-built-from.txt"
            if stamp.exists():
                version = source_version(Path(stamp.read_text().splitlines()[0]))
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
        "version": version,
        "rounds": rounds,
    }


def cvodes_rows(nr: dict[str, Any], rel: dict[str, Any] | None) -> tuple[dict[str, Any], ...]:
    """(Debian's SUNDIALS, SUNDIALS built Release) CVODES rows: with the Release build both from
    its alternating runs, else the main run's and none."""
    return (rel["system_rows"], rel["rows"]) if rel else (nr, {})
