"""The peers a user would pick instead of nidmpc, on the paper's problem, in one run with it:
GRAMPC (bench/grampc_peer.cpp, compiled with GRAMPC's C sources from the directory that
NIDMPC_GRAMPC_DIR names, outside the tree) and JAX + diffrax (bench/jax_peer.py, against
bench/fleet_evaluate); their tables of ratios against the targets, and the growth curves of
nidmpc's fleet path (time against robots and against RK4 steps)."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

from harness.build import HERE, OUT, ROOT, sh
from harness.table import pyplot

PEER_BUILD = ROOT / "build" / "peers"
PEER_PLOT = ROOT / "docs" / "benchmarks_fleet_growth.png"
GRAMPC_ENV = "NIDMPC_GRAMPC_DIR"
JAX_PYTHON_ENV = "NIDMPC_JAX_PYTHON"
INCLUDES = [f"-I{ROOT / 'cpp' / 'include'}", "-I/usr/include/eigen3", f"-I{HERE}"]
CXXFLAGS = ["-O3", "-DNDEBUG", "-std=c++17", "-Wall", "-Wextra"]
SECTION = "## Peers: GRAMPC and JAX + diffrax"


def _launcher() -> list[str]:
    return ["ccache"] if shutil.which("ccache") else []


def _stale(target: Path, *sources: Path) -> bool:
    return not target.exists() or any(s.stat().st_mtime > target.stat().st_mtime for s in sources)


def build_fleet_evaluate() -> Path:
    """bench/fleet_evaluate.cpp against the header-only library, into build/peers."""
    PEER_BUILD.mkdir(parents=True, exist_ok=True)
    exe = PEER_BUILD / "fleet_evaluate"
    src = HERE / "fleet_evaluate.cpp"
    if _stale(exe, src, *sorted((ROOT / "cpp" / "include" / "nidmpc").rglob("*.hpp"))):
        sh([*_launcher(), "c++", *CXXFLAGS, *INCLUDES, str(src), "-o", str(exe)])
    return exe


def grampc_source() -> tuple[Path | None, str]:
    """GRAMPC's source tree from NIDMPC_GRAMPC_DIR, or None and why not."""
    value = os.environ.get(GRAMPC_ENV, "")
    if not value:
        return None, (
            f"GRAMPC peer skipped: {GRAMPC_ENV} is not set (point it at a GRAMPC 2.3 source tree,"
            " the directory with src/ and include/)"
        )
    root = Path(value)
    if (
        not (root / "src" / "grampc_run.c").is_file()
        or not (root / "include" / "grampc.h").is_file()
    ):
        return None, (
            f"GRAMPC peer skipped: {GRAMPC_ENV}={value} has no src/grampc_run.c and"
            " include/grampc.h"
        )
    return root, ""


def build_grampc_peer(grampc: Path) -> Path:
    """GRAMPC's src/*.c, our problem (bench/grampc_problem.c) and bench/grampc_peer.cpp, compiled
    -O3 into build/peers/grampc (GRAMPC's snapshot has no build files for this; nothing of it is
    written into the tree)."""
    out = PEER_BUILD / "grampc"
    (out / "obj").mkdir(parents=True, exist_ok=True)
    inc = f"-I{grampc / 'include'}"
    objs = []
    for c in sorted((grampc / "src").glob("*.c")):
        o = out / "obj" / (c.stem + ".o")
        if _stale(o, c):
            sh([*_launcher(), "cc", "-O3", "-DNDEBUG", "-w", inc, "-c", str(c), "-o", str(o)])
        objs.append(o)
    prob = out / "obj" / "nidmpc_grampc_problem.o"
    src = HERE / "grampc_problem.c"
    if _stale(prob, src, HERE / "grampc_problem.h"):
        flags = ["-O3", "-DNDEBUG", "-Wall", "-Wextra", inc, f"-I{HERE}"]
        sh([*_launcher(), "cc", *flags, "-c", str(src), "-o", str(prob)])
    main_o = out / "grampc_peer.o"
    headers = sorted((ROOT / "cpp" / "include" / "nidmpc").rglob("*.hpp"))
    if _stale(main_o, HERE / "grampc_peer.cpp", HERE / "grampc_problem.h", *headers):
        src = HERE / "grampc_peer.cpp"
        sh([*_launcher(), "c++", *CXXFLAGS, *INCLUDES, inc, "-c", str(src), "-o", str(main_o)])
    exe = out / "grampc_peer"
    sh(["c++", str(main_o), str(prob), *map(str, objs), "-lm", "-o", str(exe)])
    return exe


def run_grampc(quick: bool) -> dict[str, Any] | None:
    """Build and run the GRAMPC peer; None (with the reason printed) where GRAMPC is absent."""
    src, why = grampc_source()
    if src is None:
        print(why, flush=True)
        return None
    exe = build_grampc_peer(src)
    out = OUT / "grampc_peer.json"
    sh([str(exe), "--out", str(out), *(["--quick"] if quick else [])])
    data: dict[str, Any] = json.loads(out.read_text())
    commit = src / "COMMIT"
    data["source"] = commit.read_text().split()[0][:12] if commit.is_file() else "?"
    return data


def jax_python() -> str:
    return os.environ.get(JAX_PYTHON_ENV, sys.executable)


def run_jax(quick: bool) -> dict[str, Any] | None:
    """bench/jax_peer.py in the Python that has jax and diffrax (NIDMPC_JAX_PYTHON, else this
    one); None (with the reason printed) where they do not import."""
    py = jax_python()
    probe = subprocess.run(
        [py, "-c", "import jax, diffrax"], capture_output=True, text=True, check=False
    )
    if probe.returncode != 0:
        print(
            f"JAX peer skipped: jax and diffrax do not import in {py} (pip install '.[bench]',"
            f" or set {JAX_PYTHON_ENV} to a Python that has them)",
            flush=True,
        )
        return None
    exe = build_fleet_evaluate()
    out = OUT / "jax_peer.json"
    sh(
        [py, str(HERE / "jax_peer.py"), "--nidmpc", str(exe), "--out", str(out)]
        + (["--quick"] if quick else [])
    )
    data: dict[str, Any] = json.loads(out.read_text())
    return data


def run_growth(quick: bool) -> dict[str, Any]:
    """nidmpc's fleet path (one thread) against robots (RK4-50) and against RK4 steps (1 robot)."""
    exe = build_fleet_evaluate()
    rounds = "3" if quick else "7"
    robots = [1, 3, 10, 30, 100, 300, 1000, 3000, 10000]
    args = [a for n in robots for a in ("--robots", str(n))]
    by_robots = json.loads(
        subprocess.run(
            [str(exe), *args, "--rounds", rounds], capture_output=True, text=True, check=True
        ).stdout
    )["batches"]
    by_steps = []
    for s in [10, 20, 50, 100, 200, 500, 1000]:
        b = json.loads(
            subprocess.run(
                [str(exe), "--robots", "1", "--steps", str(s), "--rounds", rounds],
                capture_output=True,
                text=True,
                check=True,
            ).stdout
        )["batches"][0]
        by_steps.append(
            {"steps": s, "cpu_s": b["cpu_s"], "structural_cpu_s": b["structural_cpu_s"]}
        )
    growth = {"robots": by_robots, "steps": by_steps}
    (OUT / "peers_growth.json").write_text(json.dumps(growth, indent=1))
    return growth


# ---- tables -------------------------------------------------------------------------------


def _t(seconds: float) -> str:
    if seconds >= 1e-3:
        return f"{seconds * 1e3:.2f} ms"
    return f"{seconds * 1e6:.1f} µs"


def _verdict(ratio: float, target: float) -> str:
    if ratio >= target:
        return f"met ({ratio / target:.2f}x the target)"
    return f"**missed** by {target / ratio:.2f}x: needs {target / ratio:.2f}x less time"


class Rows:
    def __init__(self) -> None:
        self.rows: list[list[str]] = []

    def add(self, *cells: str) -> None:
        self.rows.append(list(cells))

    def markdown(self, head: list[str]) -> str:
        out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        out += ["| " + " | ".join(r) + " |" for r in self.rows]
        return "\n".join(out)


def _best(options: dict[str, float]) -> tuple[str, float]:
    return min(options.items(), key=lambda kv: kv[1])


def grampc_rows(g: dict[str, Any]) -> Rows:
    """Each measure against nidmpc's fastest path (the structural sweep TrackingFloorSweep or the
    general Rk4Sweep, each checked as GRAMPC is), then the general path alone beneath it."""
    r = Rows()
    vg = {
        "TrackingFloorSweep": g["nidmpc_structural_value_grad_s"],
        "Rk4Sweep": g["nidmpc_value_grad_s"],
    }
    how, ours = _best(vg)
    err = g["nidmpc_structural_grad_err" if how == "TrackingFloorSweep" else "nidmpc_grad_err"]
    equal = {
        k[len("grampc_value_grad_equal_") : -2]: v
        for k, v in g.items()
        if k.startswith("grampc_value_grad_equal_")
    }
    if equal:
        name, best = _best(equal)
        nhor = int(g.get(f"equal_nhor_{name}", 0))
        ratio = best / ours
        r.add(
            "value+gradient at equal gradient accuracy, x0 = A",
            f"{_t(ours)} ({how}, 50 steps, gradient error {err:.1e})",
            f"{_t(best)} ({name.replace('_', ', ')}, {nhor} points, error "
            f"{g[f'equal_grad_err_{name}']:.1e})",
            f"{ratio:.1f}x",
            "≥ 15x",
            _verdict(ratio, 15),
        )
        if how != "Rk4Sweep":
            r.add(
                "  same, nidmpc's general Rk4Sweep",
                f"{_t(vg['Rk4Sweep'])} (error {g['nidmpc_grad_err']:.1e})",
                _t(best),
                f"{best / vg['Rk4Sweep']:.1f}x",
                "≥ 15x",
                _verdict(best / vg["Rk4Sweep"], 15),
            )
    ratio = g["grampc_value_grad_s"] / ours
    r.add(
        "  same, GRAMPC tuned (erk4, 51 points: 50 steps; less accurate)",
        f"{_t(ours)} ({how})",
        f"{_t(g['grampc_value_grad_s'])} (gradient error {g['grampc_grad_err']:.1e})",
        f"{ratio:.1f}x",
        "(for information)",
        "n/a",
    )
    for x0 in "AB":
        cold = {
            "TrackingFloorSweep, two-level": g[f"cold_nidmpc_structural_two_level_s_{x0}"],
            "TrackingFloorSweep, one level": g[f"cold_nidmpc_structural_one_level_s_{x0}"],
            "Rk4Sweep, two-level": g[f"cold_nidmpc_two_level_s_{x0}"],
            "Rk4Sweep, one level": g[f"cold_nidmpc_one_level_s_{x0}"],
        }
        how, ours = _best(cold)
        general_how, general = _best({k: v for k, v in cold.items() if k.startswith("Rk4")})
        nid_err = g[
            f"cold_nidmpc_structural_rel_err_{x0}"
            if how.startswith("Tracking")
            else f"cold_nidmpc_rel_err_{x0}"
        ]
        peer = g[f"cold_grampc_s_{x0}"]
        ok = abs(g[f"cold_grampc_rel_err_{x0}"]) <= 1e-6 and nid_err <= 1e-6
        r.add(
            f"cold solve to the optimum, x0 = {x0}",
            f"{_t(ours)} ({how})",
            f"{_t(peer)} ({int(g[f'cold_grampc_iterations_{x0}'])} iterations, rel err "
            f"{g[f'cold_grampc_rel_err_{x0}']:.0e})",
            f"{peer / ours:.1f}x",
            "≥ 15x, same optimum to 1e-6",
            _verdict(peer / ours, 15) if ok else "**missed**: not at the optimum",
        )
        r.add(
            f"  same, nidmpc's general Rk4Sweep, x0 = {x0}",
            f"{_t(general)} ({general_how})",
            _t(peer),
            f"{peer / general:.1f}x",
            "≥ 15x",
            _verdict(peer / general, 15),
        )
        r.add(
            f"  same, GRAMPC's defaults, x0 = {x0}",
            _t(ours),
            f"{_t(g[f'cold_grampc_defaults_s_{x0}'])} "
            f"({int(g[f'cold_grampc_defaults_iterations_{x0}'])} iterations, rel err "
            f"{g[f'cold_grampc_defaults_rel_err_{x0}']:.0e})",
            f"{g[f'cold_grampc_defaults_s_{x0}'] / ours:.1f}x",
            "(for information)",
            "n/a",
        )
    for x0 in "AB":
        n = int(g[f"warm_ticks_{x0}"])
        warm = {
            "TrackingFloorSweep, extrapolated": (
                g[f"warm_nidmpc_structural_s_{x0}"],
                int(g[f"warm_nidmpc_structural_at_optimum_{x0}"]),
            ),
            "Rk4Sweep, extrapolated": (
                g[f"warm_nidmpc_extrapolated_s_{x0}"],
                int(g[f"warm_nidmpc_extrapolated_at_optimum_{x0}"]),
            ),
            "Rk4Sweep, last solution": (
                g[f"warm_nidmpc_s_{x0}"],
                int(g[f"warm_nidmpc_at_optimum_{x0}"]),
            ),
        }
        how, (ours, nid_ok) = min(warm.items(), key=lambda kv: kv[1][0])
        general_how, (general, general_ok) = min(
            ((k, v) for k, v in warm.items() if k.startswith("Rk4")), key=lambda kv: kv[1][0]
        )
        fixed_ok = int(g.get(f"warm_grampc_fixed_at_optimum_{x0}", 0))
        iters = int(g.get("grampc_tick_iterations", 0))
        peer = g[f"warm_grampc_fixed_s_{x0}"]
        peer_ok = fixed_ok == n
        r.add(
            f"warm closed-loop tick, x0 = {x0}",
            f"{_t(ours)} ({how}; {nid_ok}/{n} ticks at the optimum)",
            f"{_t(peer)} ({iters} iterations per tick; {fixed_ok}/{n} at the optimum)",
            f"{peer / ours:.1f}x",
            "≥ 25x, same optimum to 1e-6",
            _verdict(peer / ours, 25)
            if peer_ok and nid_ok == n
            else "**missed**: not every tick at the optimum",
        )
        r.add(
            f"  same, nidmpc's general Rk4Sweep, x0 = {x0}",
            f"{_t(general)} ({general_how}; {general_ok}/{n})",
            _t(peer),
            f"{peer / general:.1f}x",
            "≥ 25x",
            _verdict(peer / general, 25)
            if peer_ok and general_ok == n
            else "**missed**: not every tick at the optimum",
        )
        chk = g[f"warm_grampc_s_{x0}"]
        r.add(
            f"  same, GRAMPC stopped by its convergence test, x0 = {x0}",
            _t(ours),
            f"{_t(chk)} ({g[f'warm_grampc_iterations_{x0}']:.2f} iterations; "
            f"{int(g[f'warm_grampc_at_optimum_{x0}'])}/{n} at the optimum, "
            f"{int(g[f'warm_grampc_says_converged_{x0}'])} reported converged)",
            f"{chk / ours:.1f}x",
            "(for information)",
            "n/a",
        )
    return r


def jax_rows(j: dict[str, Any]) -> Rows:
    """Wall time against wall time (what a caller waits, both under the same load) decides the
    target; CPU time against CPU time (JAX's over all its threads) beside it."""
    r = Rows()
    for n, row in j["batches"].items():
        kind = "scan" if row["scan"] <= row["diffrax"] else "diffrax"
        wall = row[kind] / row["nidmpc_wall"]
        cpu = row[kind + "_cpu"] / row["nidmpc_cpu"]
        target = n == "1000"
        r.add(
            f"{n} robot{'' if n == '1' else 's'}, value+gradient each",
            f"{_t(row['nidmpc_wall'])} wall, {_t(row['nidmpc_cpu'])} CPU (Rk4Sweep, one thread)",
            f"scan {_t(row['scan'])} wall, {_t(row['scan_cpu'])} CPU; diffrax"
            f" {_t(row['diffrax'])} wall, {_t(row['diffrax_cpu'])} CPU",
            f"{wall:.1f}x wall, {cpu:.1f}x CPU ({kind})",
            "≥ 40x" if target else "(for information)",
            _verdict(wall, 40) if target else "n/a",
            f"{row['max_rel_diff']:.0e}",
        )
        if "nidmpc_structural_cpu" in row:
            s = row["nidmpc_structural_cpu"]
            cpu_s = row[kind + "_cpu"] / s
            r.add(
                f"  same, nidmpc's TrackingFloorSweep, {n} robot{'' if n == '1' else 's'}",
                f"{_t(s)} CPU (one thread)",
                f"{_t(row[kind + '_cpu'])} CPU ({kind})",
                f"{cpu_s:.1f}x CPU",
                "(for information)",
                "n/a",
                "(another discretisation)",
            )
        if "nidmpc_lanes_cpu" in row:
            s = row["nidmpc_lanes_cpu"]
            r.add(
                f"  same, TrackingFloorSweep in SIMD lanes (4 robots per call), {n}"
                f" robot{'' if n == '1' else 's'}",
                f"{_t(s)} CPU (one thread)",
                f"{_t(row[kind + '_cpu'])} CPU ({kind})",
                f"{row[kind + '_cpu'] / s:.1f}x CPU",
                "(for information)",
                "n/a",
                "(another discretisation)",
            )
    return r


def warm_limit(g: dict[str, Any]) -> str:
    """What bounds the warm-tick ratio, from this run's figures: each solver's tick in units of
    its own value+gradient."""
    nid_vg = min(g["nidmpc_structural_value_grad_s"], g["nidmpc_value_grad_s"])
    peer_vg = g["grampc_value_grad_s"]
    nid_tick = min(g["warm_nidmpc_structural_s_A"], g["warm_nidmpc_structural_s_B"])
    peer_tick = min(g["warm_grampc_fixed_s_A"], g["warm_grampc_fixed_s_B"])
    return (
        "- **Warm tick.** nidmpc's tick (extrapolated warm start) is one sweep almost every"
        f" tick: {nid_tick / nid_vg:.2f} of its value+gradient; GRAMPC's is"
        f" {peer_tick / peer_vg:.2f} of its own (the iterations and the closing forward pass and"
        f" cost). Its value+gradient on 51 points takes {peer_vg / nid_vg:.1f}x nidmpc's, so the"
        f" tick ratio is about {peer_vg / nid_vg:.1f} × {peer_tick / peer_vg:.2f} /"
        f" {nid_tick / nid_vg:.2f}. With one sweep per tick already, 25x needs nidmpc's sweep"
        f" itself {25 / (peer_tick / nid_tick):.2f}x faster against GRAMPC's; what bounds a"
        " sweep (the chain of dependent operations from one RK4 stage to the next, through sin"
        " and cos of θ) is in the notes on the RK4 sweep above."
    )


def jax_limit(j: dict[str, Any]) -> str:
    row = j["batches"].get("1000")
    if not row:
        return ""
    kind = "scan" if row["scan"] <= row["diffrax"] else "diffrax"
    per_stage = row[kind + "_cpu"] / 1000 / (4 * 50)
    nid_stage = row["nidmpc_cpu"] / 1000 / (4 * 50)
    return (
        "What limits the JAX ratio: per robot and RK4 stage, JAX's compiled value and gradient"
        f" costs {per_stage * 1e9:.0f} ns of CPU at 1000 robots ({kind}) against nidmpc's"
        f" {nid_stage * 1e9:.0f} ns (not profiled further here; the likely cause is that `vmap`"
        " makes each stage a few dozen array operations over the batch, each a pass over"
        " memory, and reverse mode stores and re-reads every stage, where nidmpc keeps a"
        " robot's sweep in registers in forward mode). nidmpc's figure is one thread;"
        " FleetSolver spreads robots over a thread pool."
    )


def plot_growth(growth: dict[str, Any]) -> bool:
    plt = pyplot()
    if plt is None:
        return False
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    panels = [
        (
            "robots",
            1e3,
            "robots",
            "value+gradient of every robot (ms, one thread)",
            "nidmpc fleet path, RK4-50",
        ),
        ("steps", 1e6, "RK4 steps", "value+gradient (µs)", "nidmpc, one robot"),
    ]
    for ax, (key, scale, xlabel, ylabel, title) in zip(axes, panels, strict=True):
        rows = growth[key]
        xs = [row[key] for row in rows]
        ax.loglog(xs, [row["cpu_s"] * scale for row in rows], marker="o", label="Rk4Sweep")
        ax.loglog(
            xs,
            [row["structural_cpu_s"] * scale for row in rows],
            marker="s",
            label="TrackingFloorSweep",
        )
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.set_title(title)
    for ax in axes:
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(PEER_PLOT, dpi=110)
    plt.close(fig)
    return True


def section(
    g: dict[str, Any] | None,
    j: dict[str, Any] | None,
    growth: dict[str, Any] | None,
    plotted: bool,
    load: str,
    elapsed: float,
) -> str:
    """The peers' part of docs/benchmarks.md."""
    out = [
        SECTION,
        "",
        f"Generated by `python bench/run.py --peers` in {elapsed:.0f} s (load average at the"
        f" start: {load}). The machine was shared with other work while it ran, so the absolute"
        " times are inflated and noisy; every ratio is taken from figures of this one run, timed"
        " in one process (GRAMPC) or between the rounds of the same script (JAX), with randomly"
        " ordered interleaved rounds. GRAMPC and nidmpc times are the CPU time of one thread; the"
        " JAX table gives wall and CPU time on both sides (JAX's CPU time summed over the"
        " threads XLA runs on every core) and judges its target by wall time.",
        "",
        f"Run: `{GRAMPC_ENV}=<GRAMPC source tree> {JAX_PYTHON_ENV}=<a Python with jax and"
        " diffrax> python bench/run.py --peers` (either peer is skipped, with a message, where"
        " its variable is not set or does not work).",
        "",
    ]
    if g is None:
        out += [
            f"GRAMPC was not measured in this run: set `{GRAMPC_ENV}` to a GRAMPC 2.3 source tree.",
            "",
        ]
    else:
        out += [
            f"### GRAMPC 2.3 (source {g['source']}), OptimParam `l`, OptimTime `dt`",
            "",
            "bench/grampc_peer.cpp with our problem bench/grampc_problem.c (its derivatives by"
            " hand, sin and cos from libm), GRAMPC's C sources compiled -O3 from"
            f" `{GRAMPC_ENV}` into build/peers (never into the tree). One dummy control that"
            " nothing depends on (OptimControl off), no constraints, bounds l ∈ [0.01, 0.5],"
            " dt ∈ [0.05, 5], ShiftControl off (the horizon is re-optimised, not shortened)."
            f" Tuned: {g['grampc_tuned']}. Every cold solve and every warm tick of both solvers"
            " is checked against the true optimum (nidmpc converged to 1e-10, costs re-evaluated"
            " by RK4-4000), and a figure counts only where the solver reached it to 1e-6. The"
            " warm ticks replay nidmpc's recorded closed loop (300 ticks of 0.033 s), each"
            " warm-started from the solver's last solution.",
            "",
            grampc_rows(g).markdown(["measure", "nidmpc", "GRAMPC", "ratio", "target", "met?"]),
            "",
            "What limits GRAMPC here:",
            "",
            f"- **Gradient accuracy.** GRAMPC integrates dH/dp over its grid by the trapezoidal"
            f" rule whatever the integrator (erk4, ruku45) or the cost's rule (simpson), so its"
            f" gradient is second-order in the grid: {g['grampc_grad_err']:.1e} relative on 51"
            f" points against nidmpc's RK4-50 {g['nidmpc_grad_err']:.1e} (the discrete adjoint's"
            " exact gradient of a fourth-order J; both against RK4-4000, the worst of four"
            " points). Matching it takes the grid sizes in the first row; on 301 points, for"
            " example, ruku45's gradient is still "
            + (
                f"{g['grad_err_ruku45_trapezoidal_301']:.1e}"
                if "grad_err_ruku45_trapezoidal_301" in g
                else "n/a"
            )
            + " off.",
            "- **Convergence test.** GRAMPC stops on the relative change of the iterates, not on"
            " the gradient. At every ConvergenceGradientRelTol tried, the first warm tick after a"
            " converged cold solve takes one iteration that hardly moves and is reported"
            " converged, 1e-5 relative above the optimum (the sweep of tolerances:"
            + "; ".join(
                f" {k[len('tune_missed_') :]}: {int(v)} missed"
                for k, v in g.items()
                if k.startswith("tune_missed_")
            )
            + f"). So the warm row runs a fixed {int(g.get('grampc_tick_iterations', 0))}"
            " iterations per tick with the test off: the fewest at which every tick of both"
            " loops ends at the optimum.",
            warm_limit(g),
            "",
        ]
    if j is None:
        out += [
            "JAX + diffrax were not measured in this run (`pip install '.[bench]'`, or"
            f" `{JAX_PYTHON_ENV}` naming a Python that has them).",
            "",
        ]
    else:
        out += [
            f"### JAX {j['jax']} + diffrax {j['diffrax']}, `jit(vmap(value_and_grad))`, CPU",
            "",
            "bench/jax_peer.py: J by RK4-50 on the time-scaled system, written as a hand"
            " `lax.scan` RK4 (*scan*) and as diffrax's `diffeqsolve` with the classic RK4 tableau"
            " (diffrax has no RK4 solver of its own) and a constant step (*diffrax*), float64,"
            f" value and gradient in (l, dt) for every robot of the batch, XLA on all {j['cpus']}"
            " cores. nidmpc: bench/fleet_evaluate, one Rk4Sweep per robot on one thread (the path"
            " of FleetSolver's per-robot sweeps). Same poses on both sides; the last column is"
            " the largest relative difference between the sums of J and of the gradients.",
            "",
            jax_rows(j).markdown(
                ["batch", "nidmpc", "JAX", "ratio (best JAX)", "target", "met?", "sums agree"]
            ),
            "",
            jax_limit(j),
            "",
        ]
    if growth:
        rb = {b["robots"]: b["cpu_s"] for b in growth["robots"]}
        sb = {b["robots"]: b["structural_cpu_s"] for b in growth["robots"]}
        per = ", ".join(
            f"{n}: {rb[n] / n * 1e6:.2f} / {sb[n] / n * 1e6:.2f} µs" for n in sorted(rb)
        )
        steps = ", ".join(
            f"{s['steps']}: {s['cpu_s'] * 1e6:.1f} / {s['structural_cpu_s'] * 1e6:.1f} µs"
            for s in growth["steps"]
        )
        out += [
            "### Growth of nidmpc's fleet path",
            "",
            "bench/fleet_evaluate, one thread, value and gradient, Rk4Sweep / TrackingFloorSweep."
            f" Per robot against the batch size (50 steps): {per}. One robot against RK4 steps:"
            f" {steps}. From 10 to 10 000 robots the per-robot time grows"
            f" {rb[max(rb)] / max(rb) / (rb[10] / 10):.2f}x (Rk4Sweep) and"
            f" {sb[max(sb)] / max(sb) / (sb[10] / 10):.2f}x (TrackingFloorSweep): every robot has"
            " its own sweep, nothing is shared, so the work grows linearly and only the memory"
            " of many sweeps (caches shared with the machine's other work) adds to it; time"
            " against steps is linear too.",
            "",
        ]
        if plotted:
            out += [f"![growth]({PEER_PLOT.name})", ""]
    return "\n".join(out).rstrip() + "\n"


def splice(doc: str, new: str) -> str:
    """doc with its peers section replaced by new (appended when it has none)."""
    m = re.search(rf"^{re.escape(SECTION)}\n.*?(?=^## |\Z)", doc, re.M | re.S)
    if m:
        return doc[: m.start()] + new + ("\n" if m.end() < len(doc) else "") + doc[m.end() :]
    return doc.rstrip() + "\n\n" + new
