"""CasADi peers on the paper's problem (Sec. V, corrected forms), timed side by side with nidmpc.

Formulation, identical to nidmpc's: state x = [x1, x2, theta], parameter l, horizon dt,
J(l, dt) = int_{t0}^{t0+dt} L(x, l, t) dt + 1/dt with the GRITSbot (r_w = 0.005, l_w = 0.03) and
beta = 0.01. The peers are

* CVODES with adjoint sensitivities: the horizon is made free by time scaling, s in [0, 1],
  x' = dt f(x, l, t0 + s dt), the cost a quadrature, rtol 1e-6, atol 1e-9;
* RK4 single shooting with 50 steps, as interpreted SX Functions and as generated C compiled
  with gcc -O3 into a shared library loaded back with casadi.external (and, for a time free of
  Python call overhead, the same generated C timed in a C loop);
* ipopt and sqpmethod solves, cold from both states and warm one tick (0.033 s) later.

Run: python bench/casadi_peers.py [--out bench/out/casadi_peers.json] [--quick]
Prints a gradient check against the reference values and the figures; writes JSON.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import platform
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Callable

import casadi as ca
import numpy as np

from timing import median_ns

HERE = Path(__file__).resolve().parent
WHEEL_RADIUS = 0.005
BASE_LENGTH = 0.03
BETA = 0.01
TICK = 0.033
RK4_STEPS = 50
RTOL = 1e-6
ATOL = 1e-9
L_BOUNDS = (0.01, 0.5)
DT_BOUNDS = (0.05, 5.0)
STATES = {"A": [0.4, 0.0, math.pi / 2], "B": [0.0, 0.0, 0.0]}
COLD_START = (0.1, 1.0)

# Independent reference values at t0 = 0: (state, l, dt) -> (J, dJ/dl, dJ/ddt).
REFERENCE = [
    ("A", 0.1, 1.0, 1.0232867, -0.424798, -0.932008),
    ("A", 0.5, 4.0, 0.3098807, -0.147119, -0.028233),
    ("B", 0.1, 1.0, 1.4171961, -3.114080, -0.728539),
    ("B", 0.5, 4.0, 0.5170232, -0.818730, +0.003460),
]
# Reference optimum from state A with the bounds above: l = 0.5 (active), dt ~ 4.769.
REFERENCE_OPTIMUM_A = 0.29959


def dynamics(x: Any, ell: Any, t: Any) -> tuple[Any, Any]:
    """Return (xdot, L) of the paper's problem for symbolic x (3), l (here ell) and t."""
    r = ca.vertcat(0.4 * ca.cos(t / 10), 0.2 * ca.sin(t / 10))
    rdot = ca.vertcat(-0.04 * ca.sin(t / 10), 0.02 * ca.cos(t / 10))
    c, s = ca.cos(x[2]), ca.sin(x[2])
    x_si = x[0:2] + ell * ca.vertcat(c, s)
    u = r - x_si + rdot
    v = c * u[0] + s * u[1]
    w = (-s * u[0] + c * u[1]) / ell
    xdot = ca.vertcat(v * c, v * s, w)
    cost = (1 - BETA) * ((BASE_LENGTH / WHEEL_RADIUS) * w) ** 2 + BETA * ell**2
    return xdot, cost


def cvodes_functions(rtol: float, atol: float) -> tuple[ca.Function, ca.Function]:
    """Return (value, value-and-gradient) Functions of (x0, t0, l, dt) through CVODES."""
    x = ca.SX.sym("x", 3)
    prm = ca.SX.sym("p", 3)  # l, dt, t0
    s = ca.SX.sym("s")
    ell, dt, t0 = prm[0], prm[1], prm[2]
    xdot, cost = dynamics(x, ell, t0 + s * dt)
    dae = {"x": x, "p": prm, "t": s, "ode": dt * xdot, "quad": dt * cost}
    opts = {"reltol": rtol, "abstol": atol}
    integ = ca.integrator("cvodes_int", "cvodes", dae, 0.0, 1.0, opts)
    x0, t0s, ls, dts = (ca.MX.sym(n, k) for n, k in (("x0", 3), ("t0", 1), ("l", 1), ("dt", 1)))
    res = integ(x0=x0, p=ca.vertcat(ls, dts, t0s))
    j = res["qf"] + 1 / dts
    grad = ca.gradient(j, ca.vertcat(ls, dts))
    value = ca.Function("cvodes_value", [x0, t0s, ls, dts], [j])
    value_grad = ca.Function("cvodes_vg", [x0, t0s, ls, dts], [j, grad])
    return value, value_grad


def rk4_cost(x0: Any, t0: Any, ell: Any, dt: Any, steps: int) -> Any:
    """Return the RK4 single-shooting cost q_N + 1/dt, with the quadrature as a fourth state."""
    h = dt / steps
    x, q = x0, 0
    for k in range(steps):
        t = t0 + k * h
        k1, q1 = dynamics(x, ell, t)
        k2, q2 = dynamics(x + h / 2 * k1, ell, t + h / 2)
        k3, q3 = dynamics(x + h / 2 * k2, ell, t + h / 2)
        k4, q4 = dynamics(x + h * k3, ell, t + h)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        q = q + h / 6 * (q1 + 2 * q2 + 2 * q3 + q4)
    return q + 1 / dt


def rk4_functions(steps: int) -> tuple[ca.Function, ca.Function]:
    """Return (value, value-and-gradient) SX Functions of (x0, t0, l, dt) for RK4 shooting."""
    x0, t0, ell, dt = ca.SX.sym("x0", 3), ca.SX.sym("t0"), ca.SX.sym("l"), ca.SX.sym("dt")
    j = rk4_cost(x0, t0, ell, dt, steps)
    grad = ca.gradient(j, ca.vertcat(ell, dt))
    value = ca.Function("rk4_value", [x0, t0, ell, dt], [j])
    value_grad = ca.Function("rk4_vg", [x0, t0, ell, dt], [j, grad])
    return value, value_grad


def nlp_of(value: ca.Function) -> dict[str, Any]:
    """Return the NLP min_{l, dt} J(x0, t0, l, dt) with (x0, t0) as its parameter."""
    z = ca.MX.sym("z", 2)
    par = ca.MX.sym("par", 4)
    return {"x": z, "p": par, "f": value(par[0:3], par[3], z[0], z[1])}


def nlp_of_sx(steps: int) -> dict[str, Any]:
    """Return the RK4 NLP built in SX (exact Hessian cheap, code generation possible)."""
    z = ca.SX.sym("z", 2)
    par = ca.SX.sym("par", 4)
    return {"x": z, "p": par, "f": rk4_cost(par[0:3], par[3], z[0], z[1], steps)}


IPOPT_QUIET = {"print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes"}
IPOPT_WARM = {
    "ipopt.warm_start_init_point": "yes",
    "ipopt.warm_start_bound_push": 1e-9,
    "ipopt.warm_start_mult_bound_push": 1e-9,
    "ipopt.mu_init": 1e-6,
}
SQP_QUIET = {
    "print_time": False,
    "print_header": False,
    "print_iteration": False,
    "print_status": False,
    "qpsol": "qrqp",
    "qpsol_options": {"print_iter": False, "print_header": False, "print_info": False},
}


def compile_shared(c_file: Path, so_file: Path) -> None:
    subprocess.run(
        ["gcc", "-O3", "-fPIC", "-shared", str(c_file), "-o", str(so_file), "-lm"], check=True
    )


NLP_FUNCTIONS = (
    "nlp_f",
    "nlp_g",
    "nlp_grad_f",
    "nlp_jac_g",
    "nlp_hess_l",
    "nlp_jac_fg",
    "nlp_grad",
)


def generated_nlp_libraries(nlp: dict[str, Any], gen_dir: Path) -> dict[str, str]:
    """Generate the NLP functions of ipopt and of sqpmethod as C, compile them -O3; return the
    library to hand to nlpsol per plugin.

    The exact-Hessian RK4-50 derivative code is a few MB and takes gcc -O3 many minutes (20 on a
    loaded 2-core host), so each plugin's derivative library is cached under gen_dir by the hash
    of its source and rebuilt only when the source changes (both compile in parallel). The
    oracle `nlp` itself is small: it goes into a second library, rebuilt every run and linked to
    the first, so that one dlopen finds every symbol nlpsol asks for.
    """
    libraries, jobs = {}, []
    for plugin, base in (("ipopt", IPOPT_QUIET), ("sqpmethod", SQP_QUIET)):
        solver = ca.nlpsol(f"gen_{plugin}", plugin, nlp, base)
        cg = ca.CodeGenerator(f"nlp_rk4_{plugin}.c", {"with_header": False})
        for name in NLP_FUNCTIONS:
            if solver.has_function(name):
                cg.add(solver.get_function(name))
        source = cg.dump()
        digest = hashlib.sha256(source.encode()).hexdigest()[:16]
        so_file = gen_dir / f"nlp_rk4_{plugin}_{digest}.so"
        oracle_c = gen_dir / f"nlp_rk4_{plugin}_{digest}_oracle.c"
        oracle_cg = ca.CodeGenerator(oracle_c.name, {"with_header": False})
        oracle_cg.add(solver.oracle())
        oracle_c.write_text(oracle_cg.dump())
        libraries[plugin] = (so_file, oracle_c)
        if so_file.exists():
            continue
        c_file = so_file.with_suffix(".c")
        c_file.write_text(source)
        print(
            f"  compiling {c_file.name} ({len(source) / 1e6:.1f} MB) with gcc -O3 (cached "
            "after this run) ...",
            flush=True,
        )
        tmp = so_file.with_suffix(".tmp.so")
        cmd = ["gcc", "-O3", "-fPIC", "-shared", str(c_file), "-o", str(tmp), "-lm"]
        jobs.append((subprocess.Popen(cmd), tmp, so_file))
    start = time.perf_counter()
    for proc, tmp, so_file in jobs:
        if proc.wait() != 0:
            raise RuntimeError(f"gcc failed on {so_file.with_suffix('.c')}")
        tmp.rename(so_file)
    if jobs:
        print(f"  compiled in {time.perf_counter() - start:.0f} s", flush=True)
    out = {}
    for plugin, (so_file, oracle_c) in libraries.items():
        oracle_so = oracle_c.with_suffix(".so")
        subprocess.run(
            [
                "gcc",
                "-O3",
                "-fPIC",
                "-shared",
                str(oracle_c),
                "-o",
                str(oracle_so),
                f"-L{so_file.parent}",
                "-Wl,--no-as-needed",
                f"-l:{so_file.name}",
                f"-Wl,-rpath,{so_file.parent}",
                "-lm",
            ],
            check=True,
        )
        out[plugin] = str(oracle_so)
    return out


C_LOOP = r"""
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
typedef long long int casadi_int;
int rk4_vg(const double** arg, double** res, casadi_int* iw, double* w, int mem);
int rk4_vg_work(casadi_int* sz_arg, casadi_int* sz_res, casadi_int* sz_iw, casadi_int* sz_w);
static double now(clockid_t id) {
  struct timespec ts; clock_gettime(id, &ts); return ts.tv_sec + 1e-9 * ts.tv_nsec;
}
static int cmp(const void* a, const void* b) {
  double x = *(const double*)a, y = *(const double*)b; return (x > y) - (x < y);
}
int main(int argc, char** argv) {
  int reps = argc > 1 ? atoi(argv[1]) : 200, batch = argc > 2 ? atoi(argv[2]) : 200;
  double x0[3] = {0.4, 0.0, 1.5707963267948966}, t0 = 0.0, l = 0.1, dt = 1.0, j, g[2];
  casadi_int sz_arg, sz_res, sz_iw, sz_w;
  rk4_vg_work(&sz_arg, &sz_res, &sz_iw, &sz_w);
  const double** arg = calloc(sz_arg + 4, sizeof(double*));
  double** res = calloc(sz_res + 2, sizeof(double*));
  arg[0] = x0; arg[1] = &t0; arg[2] = &l; arg[3] = &dt;
  res[0] = &j; res[1] = g;
  casadi_int* iw = malloc(sizeof(casadi_int) * (sz_iw + 1));
  double* w = malloc(sizeof(double) * (sz_w + 1));
  double* cpu = malloc(sizeof(double) * reps);
  double* wall = malloc(sizeof(double) * reps);
  double sink = 0.0;
  for (int i = 0; i < 1000; ++i) rk4_vg(arg, res, iw, w, 0);
  for (int r = 0; r < reps; ++r) {
    double c0 = now(CLOCK_THREAD_CPUTIME_ID), w0 = now(CLOCK_MONOTONIC);
    for (int i = 0; i < batch; ++i) { l = 0.1 + 1e-12 * i; rk4_vg(arg, res, iw, w, 0); sink += j; }
    wall[r] = (now(CLOCK_MONOTONIC) - w0) / batch;
    cpu[r] = (now(CLOCK_THREAD_CPUTIME_ID) - c0) / batch;
  }
  qsort(cpu, reps, sizeof(double), cmp);
  qsort(wall, reps, sizeof(double), cmp);
  l = 0.1;
  rk4_vg(arg, res, iw, w, 0);
  printf("%.6e %.6e %.10f %.8f %.8f %g\n", cpu[reps / 2], wall[reps / 2], j, g[0], g[1],
         sink * 0.0);
  return 0;
}
"""


def check_gradients(value_grad: ca.Function, label: str, tol: float) -> list[dict[str, Any]]:
    """Print and return the comparison of value_grad against the reference values.

    The error is absolute: the reference carries J to 7 decimals and the gradients to 6, and
    agrees with tight integrations to about 1e-6, so tol is at least 2e-6; looser settings (an
    rtol of 1e-6, RK4-50) get the tolerance their own accuracy warrants.
    """
    rows = []
    for state, ell, dt, j_ref, gl_ref, gdt_ref in REFERENCE:
        j, g = value_grad(STATES[state], 0.0, ell, dt)
        j, gl, gdt = float(j), float(g[0]), float(g[1])
        err = max(abs(a - b) for a, b in ((j, j_ref), (gl, gl_ref), (gdt, gdt_ref)))
        ok = err <= tol
        print(
            f"  {label:13s} x0={state} l={ell} dt={dt}: J={j:.7f} (ref {j_ref:.7f}) "
            f"dJ/dl={gl:.6f} (ref {gl_ref:.6f}) dJ/ddt={gdt:.6f} (ref {gdt_ref:.6f}) "
            f"max abs err {err:.1e} {'OK' if ok else 'MISMATCH'} (tol {tol:.0e})"
        )
        rows.append(
            {
                "state": state,
                "l": ell,
                "dt": dt,
                "J": j,
                "dJ_dl": gl,
                "dJ_ddt": gdt,
                "max_abs_err": err,
                "tol": tol,
                "ok": ok,
            }
        )
    return rows


def advance(x0: list[float], t0: float, ell: float, span: float, steps: int = 200) -> list[float]:
    """Simulate the closed loop (the NID controller with constant l) for span seconds by RK4."""
    x, t = ca.SX.sym("x", 3), ca.SX.sym("t")
    f = ca.Function("f", [x, t], [dynamics(x, ell, t)[0]])
    h = span / steps
    xk = ca.DM(x0)
    for k in range(steps):
        tk = t0 + k * h
        k1 = f(xk, tk)
        k2 = f(xk + h / 2 * k1, tk + h / 2)
        k3 = f(xk + h / 2 * k2, tk + h / 2)
        k4 = f(xk + h * k3, tk + h)
        xk = xk + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return [float(v) for v in xk.full().ravel()]


def solve_figures(
    name: str,
    make_solver: Callable[[bool], ca.Function],
    reps: int,
    j_star: dict[str, float],
    accurate: ca.Function,
) -> dict[str, Any]:
    """Time cold solves from both states and a warm solve one tick later.

    The cost a solve reached is re-evaluated by `accurate` (CVODES at tight tolerances) at the
    (l, dt) it returned, so that RK4's discretisation error is not counted against it.
    """
    cold_solver = make_solver(False)
    warm_solver = make_solver(True)
    lbx, ubx = [L_BOUNDS[0], DT_BOUNDS[0]], [L_BOUNDS[1], DT_BOUNDS[1]]
    out: dict[str, Any] = {}
    for state, x0 in STATES.items():
        par = [*x0, 0.0]
        sol = cold_solver(x0=list(COLD_START), p=par, lbx=lbx, ubx=ubx)
        stats = cold_solver.stats()
        z = [float(v) for v in sol["x"].full().ravel()]
        cost = float(sol["f"])
        cost_accurate = float(accurate(x0, 0.0, z[0], z[1]))
        cold = median_ns(
            lambda s=cold_solver, p=par: s(x0=list(COLD_START), p=p, lbx=lbx, ubx=ubx),
            reps,
            warmup=2,
        )
        # One tick later: the robot moved under l*, the clock advanced; warm start from there.
        x1 = advance(x0, 0.0, z[0], TICK)
        par1 = [*x1, TICK]
        warm_args = {"x0": sol["x"], "lam_x0": sol["lam_x"], "p": par1, "lbx": lbx, "ubx": ubx}
        wsol = warm_solver(**warm_args)
        wstats = warm_solver.stats()
        warm = median_ns(lambda s=warm_solver, a=warm_args: s(**a), reps, warmup=2)
        cold_ns, warm_ns = cold.cpu, warm.cpu
        out[state] = {
            "cold_ns": cold_ns,
            "cold_wall_ns": cold.wall,
            "cold_iterations": int(stats.get("iter_count", -1)),
            "cold_success": bool(stats.get("success", False)),
            "l": z[0],
            "dt": z[1],
            "cost": cost,
            "cost_accurate": cost_accurate,
            "cost_rel_err_vs_reference": abs(cost_accurate - j_star[state]) / j_star[state],
            "warm_ns": warm_ns,
            "warm_wall_ns": warm.wall,
            "warm_iterations": int(wstats.get("iter_count", -1)),
            "warm_success": bool(wstats.get("success", False)),
            "warm_l": float(wsol["x"][0]),
            "warm_dt": float(wsol["x"][1]),
            "warm_cost": float(wsol["f"]),
        }
        print(
            f"  {name:28s} x0={state}: cold {cold_ns / 1e6:8.3f} ms "
            f"({out[state]['cold_iterations']} it) l={z[0]:.6f} dt={z[1]:.6f} J={cost:.9f} "
            f"(accurate {cost_accurate:.9f}, rel err "
            f"{out[state]['cost_rel_err_vs_reference']:.1e}); warm {warm_ns / 1e6:8.3f} ms "
            f"({out[state]['warm_iterations']} it)"
        )
    return out


def reference_optimum() -> tuple[dict[str, float], ca.Function]:
    """Return the continuous optimum cost from each state (CVODES at rtol 1e-11, tight ipopt)
    and that tight CVODES value Function."""
    value, _ = cvodes_functions(1e-11, 1e-13)
    solver = ca.nlpsol(
        "ref",
        "ipopt",
        nlp_of(value),
        {
            **IPOPT_QUIET,
            "ipopt.tol": 1e-12,
            "ipopt.bound_relax_factor": 0.0,
            "ipopt.hessian_approximation": "limited-memory",
        },
    )
    out = {}
    for state, x0 in STATES.items():
        sol = solver(
            x0=list(COLD_START),
            p=[*x0, 0.0],
            lbx=[L_BOUNDS[0], DT_BOUNDS[0]],
            ubx=[L_BOUNDS[1], DT_BOUNDS[1]],
        )
        z = sol["x"].full().ravel()
        out[state] = float(sol["f"])
        print(f"  reference optimum x0={state}: l={z[0]:.9f} dt={z[1]:.9f} J={out[state]:.10f}")
    return out, value


def time_one_call(fn: ca.Function, reps: int, batch: int) -> Any:
    """Median CPU and wall time of one call of a value(-and-gradient) Function at the point every
    benchmark uses (x0 = A, t0 = 0, l = 0.1, dt = 1)."""
    args_in = (ca.DM(STATES["A"]), 0.0, 0.1, 1.0)
    return median_ns(lambda: fn(*args_in), reps, batch)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=HERE / "out" / "casadi_peers.json")
    parser.add_argument("--quick", action="store_true", help="fewer repetitions")
    parser.add_argument(
        "--cvodes-only",
        action="store_true",
        help="time only the CVODES value and gradient (bench/run.py runs it between nidmpc's"
        " CVODES runs) and write {cvodes_value_grad, cvodes_value_grad_wall} in ns to --out",
    )
    args = parser.parse_args()
    sys.stdout.reconfigure(line_buffering=True)  # type: ignore[attr-defined]
    scale = 0.2 if args.quick else 1.0
    reps_fast, reps_slow, reps_solve = (max(5, int(n * scale)) for n in (200, 100, 30))
    if args.cvodes_only:
        timing = time_one_call(cvodes_functions(RTOL, ATOL)[1], reps_slow, 5)
        args.out.write_text(
            json.dumps({"cvodes_value_grad": timing.cpu, "cvodes_value_grad_wall": timing.wall})
        )
        print(f"  cvodes_value_grad {timing.cpu / 1e3:.2f} us CPU, {timing.wall / 1e3:.2f} us wall")
        return 0
    gen_dir = HERE / "out" / "casadi_gen"
    gen_dir.mkdir(parents=True, exist_ok=True)
    figures: dict[str, Any] = {
        "casadi_version": ca.__version__,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "gcc": subprocess.run(
            ["gcc", "--version"], capture_output=True, text=True, check=True
        ).stdout.splitlines()[0],
        "settings": {
            "rtol": RTOL,
            "atol": ATOL,
            "rk4_steps": RK4_STEPS,
            "tick": TICK,
            "cold_start": COLD_START,
            "l_bounds": L_BOUNDS,
            "dt_bounds": DT_BOUNDS,
        },
    }
    x0a = STATES["A"]

    print("CasADi", ca.__version__, "- gradient check against the reference values:")
    cv_value, cv_vg = cvodes_functions(RTOL, ATOL)
    rk_value, rk_vg = rk4_functions(RK4_STEPS)
    # rtol 1e-6 bounds the local error; the global error of an adjoint gradient is some 10 to 100
    # times larger, so the benchmarked setting is checked at 2e-4 and a tight setting at 2e-6.
    figures["check_cvodes"] = check_gradients(cv_vg, "cvodes 1e-6", 2e-4)
    figures["check_cvodes_tight"] = check_gradients(
        cvodes_functions(1e-10, 1e-12)[1], "cvodes 1e-10", 2e-6
    )
    figures["check_rk4"] = check_gradients(rk_vg, "rk4-50", 1e-5)

    # Generated C of the RK4 value-and-gradient, compiled -O3 and loaded back.
    c_file = gen_dir / "rk4_vg.c"
    cg = ca.CodeGenerator("rk4_vg.c", {"with_header": False})
    cg.add(rk_vg)
    so_file = gen_dir / "rk4_vg.so"
    source = cg.dump()
    if not c_file.exists() or c_file.read_text() != source or not so_file.exists():
        c_file.write_text(source)  # unchanged source keeps its mtime: no rebuild downstream
        compile_shared(c_file, so_file)
    rk_vg_ext = ca.external("rk4_vg", str(so_file))
    figures["check_rk4_generated"] = check_gradients(rk_vg_ext, "rk4-50 gen C", 1e-5)

    # The same generated C timed in a C loop, free of Python call overhead.
    loop_c = gen_dir / "rk4_vg_loop.c"
    loop_c.write_text(C_LOOP)
    loop_exe = gen_dir / "rk4_vg_loop"
    subprocess.run(["gcc", "-O3", str(loop_c), str(c_file), "-o", str(loop_exe), "-lm"], check=True)

    print("Value and gradient, one call (median):")
    evals = {
        "cvodes_value": (cv_value, reps_slow, 5),
        "cvodes_value_grad": (cv_vg, reps_slow, 5),
        "rk4_value_interpreted": (rk_value, reps_fast, 20),
        "rk4_value_grad_interpreted": (rk_vg, reps_fast, 20),
        "rk4_value_grad_generated": (rk_vg_ext, reps_fast, 50),
    }
    t_eval: dict[str, float] = {}
    t_wall: dict[str, float] = {}
    for key, (fn, reps, batch) in evals.items():
        timing = time_one_call(fn, reps, batch)
        t_eval[key], t_wall[key] = timing
        print(f"  {key:34s} {timing.cpu / 1e3:10.2f} us CPU, {timing.wall / 1e3:10.2f} us wall")
    run = subprocess.run(
        [str(loop_exe), str(reps_fast), "500"], capture_output=True, text=True, check=True
    )
    sec, sec_wall, j_c, gl_c, gdt_c = (float(v) for v in run.stdout.split()[:5])
    t_eval["rk4_value_grad_generated_c_loop"] = sec * 1e9
    t_wall["rk4_value_grad_generated_c_loop"] = sec_wall * 1e9
    print(
        f"  {'rk4_value_grad_generated_c_loop':34s} {sec * 1e6:10.2f} us CPU, "
        f"{sec_wall * 1e6:10.2f} us wall (J={j_c:.7f}, dJ/dl={gl_c:.6f}, dJ/ddt={gdt_c:.6f})"
    )
    figures["eval_ns"] = t_eval
    figures["eval_wall_ns"] = t_wall

    # Cost of the CVODES adjoint against the horizon.
    growth = {}
    for dt in (0.1, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0):
        growth[str(dt)] = {
            "cvodes_value_grad": median_ns(
                lambda d=dt: cv_vg(x0a, 0.0, 0.1, d), reps_slow // 2, 2
            ).cpu,
            "rk4_value_grad_generated": median_ns(
                lambda d=dt: rk_vg_ext(x0a, 0.0, 0.1, d), reps_fast // 2, 20
            ).cpu,
        }
    figures["eval_vs_dt_ns"] = growth
    us = {k: round(v["cvodes_value_grad"] / 1e3, 1) for k, v in growth.items()}
    print("  cvodes value and gradient vs horizon dt (us):", us)

    print("Reference optimum (continuous, tight tolerances):")
    j_star, accurate = reference_optimum()
    figures["reference_optimum"] = j_star
    figures["reference_optimum_A_given"] = REFERENCE_OPTIMUM_A

    # NLP solvers. RK4 in SX (exact Hessian), interpreted and generated; CVODES with L-BFGS.
    rk_nlp = nlp_of_sx(RK4_STEPS)
    gen_solvers = generated_nlp_libraries(rk_nlp, gen_dir)

    def maker(plugin: str, nlp: Any, extra: dict[str, Any]) -> Callable[[bool], ca.Function]:
        base = IPOPT_QUIET if plugin == "ipopt" else SQP_QUIET
        warm_extra = IPOPT_WARM if plugin == "ipopt" else {}
        return lambda warm: ca.nlpsol(
            "s", plugin, nlp, {**base, **extra, **(warm_extra if warm else {})}
        )

    lbfgs = {
        "ipopt": {"ipopt.hessian_approximation": "limited-memory"},
        "sqpmethod": {"hessian_approximation": "limited-memory"},
    }
    configs = {
        "ipopt_rk4_interpreted": maker("ipopt", rk_nlp, {}),
        "sqpmethod_rk4_interpreted": maker("sqpmethod", rk_nlp, {}),
        "ipopt_rk4_generated": maker("ipopt", gen_solvers["ipopt"], {}),
        "sqpmethod_rk4_generated": maker("sqpmethod", gen_solvers["sqpmethod"], {}),
        "ipopt_cvodes": maker("ipopt", nlp_of(cv_value), lbfgs["ipopt"]),
        "sqpmethod_cvodes": maker("sqpmethod", nlp_of(cv_value), lbfgs["sqpmethod"]),
    }
    print("Solves (median; cold from (l, dt) = (0.1, 1); warm one tick later):")
    solves = {}
    for key, make in configs.items():
        reps = reps_solve if "cvodes" not in key else max(5, reps_solve // 3)
        solves[key] = solve_figures(key, make, reps, j_star, accurate)
    figures["solves"] = solves

    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(figures, indent=2))
    print("wrote", args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
