"""The table of targets, the growth section and its plot, and the run-to-run history."""

from __future__ import annotations

import json
import re
import time
from typing import Any, Callable, NamedTuple

from harness.build import OUT, PLOT
from harness.sundials import cvodes_rows

PERIOD = 0.033
REL_TOL = 1e-7  # a solve counts when its cost is within this of the reference optimum


def fmt_t(ns: float | None) -> str:
    if ns is None:
        return "n/a"
    if ns >= 1e6:
        return f"{ns / 1e6:.2f} ms"
    return f"{ns / 1e3:.1f} µs"


def counter_of(rows: dict[str, Any], name: str, key: str) -> float:
    """Counter `key` of benchmark `name` in a google_benchmark() result's rows (NaN if absent)."""
    return float(rows.get(name, {}).get("counters", {}).get(key, float("nan")))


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
        for n, target_ms in ((1000, 4.0), (10000, 33.0)):
            for threads in (1, 2):
                r = py.get("fleet_threads", {}).get(f"{n}_threads_{threads}")
                if r is None:
                    continue
                f = r.get("median_critical_ns", r["median_wall_ns"])
                t.add(
                    f"Python: {n} robots, one converged tick, threads={threads}, one call"
                    " (critical path)",
                    fmt_t(f),
                    f"target {target_ms:g} ms",
                    f"{f / (target_ms * 1e6):.2f} of the target",
                    f"≤ {target_ms:g} ms",
                    verdict(f <= target_ms * 1e6, f"{f / (target_ms * 1e6):.1f}x the target"),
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


def pyplot() -> Any:
    """matplotlib.pyplot on the Agg backend, or None where matplotlib is not installed."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return None
    return plt


def plot(series: dict[str, Any]) -> bool:
    plt = pyplot()
    if plt is None:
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
