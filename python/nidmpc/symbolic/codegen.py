"""C for a PMPC problem written in CasADi: its values and the derivatives the sweeps need.

One C file holds CasADi's generated functions and the table of the C ABI in
``nidmpc/c_problem.h`` (version 1) that points at thin wrappers around them.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import casadi as ca

ABI_VERSION = 1

# The functions of the C ABI and what each computes (see nidmpc/c_problem.h).
_INPUTS = {
    "dynamics": ("x", "p", "t"),
    "derivatives": ("x", "p", "t"),
    "adjoint": ("x", "p", "t", "bar_f", "bar_cost"),
    "tangent": ("x", "p", "t", "dx", "dtime"),
    "horizon_cost": ("dt",),
    "horizon_cost_derivative": ("dt",),
}


@dataclass(frozen=True)
class Expressions:
    """The problem as CasADi expressions in the symbols x (n), p (m), t and dt."""

    x: ca.SX
    p: ca.SX
    t: ca.SX
    dt: ca.SX
    dynamics: ca.SX  # (n, 1)
    running_cost: ca.SX  # (1, 1)
    horizon_cost: ca.SX  # (1, 1)


def _as_column(value: Any, what: str, rows: int, call: str) -> ca.SX:
    """value as an SX column of `rows` entries, or a ValueError naming the callable."""
    if isinstance(value, (list, tuple)):
        try:
            value = ca.vertcat(*value)
        except Exception as error:  # CasADi raises NotImplementedError or RuntimeError
            raise ValueError(f"{call} returned a sequence CasADi cannot stack: {error}") from None
    try:
        expr = ca.SX(value)
    except Exception:
        raise ValueError(
            f"{call} returned {type(value).__name__}: expected a CasADi SX expression of shape "
            f"({rows},)" + ("" if rows != 1 else " or a scalar")
        ) from None
    if expr.shape == (1, rows) and rows > 1:
        expr = expr.T
    if expr.shape != (rows, 1):
        shape = f"({rows},)" if rows > 1 else "() (a scalar)"
        raise ValueError(f"{call} returned shape {expr.shape}: expected {shape} for {what}")
    return expr


def _check_symbols(expr: ca.SX, allowed: Sequence[ca.SX], call: str, names: str) -> None:
    """A ValueError when expr depends on a symbol other than those allowed."""
    known = set()
    for sym in allowed:
        for i in range(sym.numel()):
            known.add(sym[i].name())
    free = [s.name() for s in ca.symvar(expr) if s.name() not in known]
    if free:
        raise ValueError(
            f"{call} depends on symbols {sorted(set(free))} that are not its arguments {names}"
        )


def expressions(
    state_dim: int,
    param_dim: int,
    dynamics: Callable[[ca.SX, ca.SX, ca.SX], Any],
    running_cost: Callable[[ca.SX, ca.SX, ca.SX], Any],
    horizon_cost: Callable[[ca.SX], Any],
) -> Expressions:
    """Calls the user's functions on fresh symbols and checks what they return."""
    for name, value in (("state_dim", state_dim), ("param_dim", param_dim)):
        if not isinstance(value, int) or isinstance(value, bool) or value < 1:
            raise ValueError(f"{name} = {value!r}: expected an integer >= 1")
    for name, fn in (
        ("dynamics", dynamics),
        ("running_cost", running_cost),
        ("horizon_cost", horizon_cost),
    ):
        if not callable(fn):
            raise TypeError(f"{name}: expected a callable, got {type(fn).__name__}")
    # Symbol names carry a prefix so that a user's own symbols cannot be mistaken for them.
    x = ca.SX.sym("nidmpc_x", state_dim)
    p = ca.SX.sym("nidmpc_p", param_dim)
    t = ca.SX.sym("nidmpc_t")
    dt = ca.SX.sym("nidmpc_dt")
    f = _as_column(dynamics(x, p, t), "f(x, p, t)", state_dim, "dynamics(x, p, t)")
    cost = _as_column(running_cost(x, p, t), "L(x, p, t)", 1, "running_cost(x, p, t)")
    c = _as_column(horizon_cost(dt), "C(dt)", 1, "horizon_cost(dt)")
    _check_symbols(f, (x, p, t), "dynamics(x, p, t)", "(x, p, t)")
    _check_symbols(cost, (x, p, t), "running_cost(x, p, t)", "(x, p, t)")
    _check_symbols(c, (dt,), "horizon_cost(dt)", "(dt)")
    return Expressions(x, p, t, dt, f, cost, c)


def _functions(e: Expressions) -> dict[str, ca.Function]:
    """The CasADi functions behind the ABI's entries, outputs dense and in its layout."""
    n, m = e.x.numel(), e.p.numel()
    f, cost = e.dynamics, e.running_cost
    dense = ca.densify
    bar_f = ca.SX.sym("nidmpc_bar_f", n)
    bar_cost = ca.SX.sym("nidmpc_bar_cost")
    dx_flat = ca.SX.sym("nidmpc_dx", n * (m + 1))
    dtime = ca.SX.sym("nidmpc_dtime")
    # dx is row-major (n, m + 1); CasADi reshapes column-major, so reshape the transpose.
    dx = ca.reshape(dx_flat, m + 1, n).T
    df_dp = ca.jacobian(f, e.p)
    df_dt = ca.jacobian(f, e.t)
    dl_dp = ca.jacobian(cost, e.p)
    dl_dt = ca.jacobian(cost, e.t)
    df = ca.jtimes(f, e.x, dx)  # (n, m + 1): ∂x f dx
    dl = ca.jtimes(cost, e.x, dx)  # (1, m + 1)
    df = df + ca.horzcat(df_dp, df_dt * dtime)
    dl = dl + ca.horzcat(dl_dp, dl_dt * dtime)
    weighted = ca.dot(bar_f, f) + bar_cost * cost
    dc = ca.jacobian(e.horizon_cost, e.dt)
    args = {
        "x": e.x,
        "p": e.p,
        "t": e.t,
        "dt": e.dt,
        "bar_f": bar_f,
        "bar_cost": bar_cost,
        "dx": dx_flat,
        "dtime": dtime,
    }
    outputs: dict[str, list[ca.SX]] = {
        "dynamics": [f, cost],
        "derivatives": [
            f,
            cost,
            ca.jacobian(f, e.x),
            df_dp,
            df_dt,
            ca.gradient(cost, e.x),
            dl_dp.T,
            dl_dt,
        ],
        "adjoint": [
            ca.gradient(weighted, e.x),
            ca.gradient(weighted, e.p),
            ca.gradient(weighted, e.t),
        ],
        # Row-major df: CasADi flattens column-major, so flatten the transpose.
        "tangent": [f, cost, ca.vec(df.T), dl.T],
        "horizon_cost": [e.horizon_cost],
        "horizon_cost_derivative": [dc],
    }
    return {
        name: ca.Function(
            f"nidmpc_{name}",
            [args[a] for a in _INPUTS[name]],
            [dense(o) for o in outputs[name]],
            {"cse": True},
        )
        for name, _ in outputs.items()
    }


def _wrapper(name: str, fn: ca.Function, c_args: str, inputs: list[str], outputs: list[str]) -> str:
    """A C function with the ABI's signature that calls CasADi's generated `fn`."""
    arg = ", ".join(inputs + ["0"] * (fn.sz_arg() - len(inputs)))
    res = ", ".join(outputs + ["0"] * (fn.sz_res() - len(outputs)))
    return (
        f"static void abi_{name}({c_args}) {{\n"
        f"  const casadi_real* arg[{fn.sz_arg()}] = {{{arg}}};\n"
        f"  casadi_real* res[{fn.sz_res()}] = {{{res}}};\n"
        f"  casadi_int iw[{max(fn.sz_iw(), 1)}];\n"
        f"  casadi_real w[{max(fn.sz_w(), 1)}];\n"
        f"  nidmpc_{name}(arg, res, iw, w, 0);\n"
        "}\n"
    )


def _c_double(v: float) -> str:
    if math.isinf(v):
        return "-HUGE_VAL" if v < 0 else "HUGE_VAL"
    return repr(float(v))


def generate(
    e: Expressions, name: str, parameter_lower_bound: Sequence[float] | None = None
) -> str:
    """The whole C source of one problem: CasADi's functions, the wrappers and the table."""
    n, m = e.x.numel(), e.p.numel()
    functions = _functions(e)
    gen = ca.CodeGenerator(f"{name}.c", {"with_header": False, "casadi_real": "double"})
    for fn in functions.values():
        gen.add(fn)
    # The wrappers pass every argument and result, so CasADi's tests for absent ones go: they
    # branch on every load and store, and GCC duplicates code along those branches.
    body = re.sub(r"arg\[(\d+)\]\? arg\[\1\]\[(\d+)\] : 0", r"arg[\1][\2]", gen.dump())
    body = re.sub(r"if \(res\[(\d+)\]!=0\) res\[\1\]", r"res[\1]", body)
    w = functions
    wrappers = [
        _wrapper(
            "dynamics",
            w["dynamics"],
            "const double* x, const double* p, double t, double* f, double* cost",
            ["x", "p", "&t"],
            ["f", "cost"],
        ),
        _wrapper(
            "derivatives",
            w["derivatives"],
            "const double* x, const double* p, double t, double* f, double* cost, "
            "double* df_dx, double* df_dp, double* df_dt, double* dcost_dx, double* dcost_dp, "
            "double* dcost_dt",
            ["x", "p", "&t"],
            ["f", "cost", "df_dx", "df_dp", "df_dt", "dcost_dx", "dcost_dp", "dcost_dt"],
        ),
        _wrapper(
            "adjoint",
            w["adjoint"],
            "const double* x, const double* p, double t, const double* bar_f, double bar_cost, "
            "double* bar_x, double* bar_p, double* bar_t",
            ["x", "p", "&t", "bar_f", "&bar_cost"],
            ["bar_x", "bar_p", "bar_t"],
        ),
        _wrapper(
            "tangent",
            w["tangent"],
            "const double* x, const double* p, double t, const double* dx, double dtime, "
            "double* f, double* cost, double* df, double* dcost",
            ["x", "p", "&t", "dx", "&dtime"],
            ["f", "cost", "df", "dcost"],
        ),
    ]
    for which in ("horizon_cost", "horizon_cost_derivative"):
        fn = w[which]
        wrappers.append(
            f"static double abi_{which}(double dt) {{\n"
            "  double out = 0.0;\n"
            f"  const casadi_real* arg[{fn.sz_arg()}] = {{&dt}};\n"
            f"  casadi_real* res[{fn.sz_res()}] = {{&out}};\n"
            f"  casadi_int iw[{max(fn.sz_iw(), 1)}];\n"
            f"  casadi_real w[{max(fn.sz_w(), 1)}];\n"
            f"  nidmpc_{which}(arg, res, iw, w, 0);\n"
            "  return out;\n"
            "}\n"
        )
    if parameter_lower_bound is None:
        lower_decl, lower_ref = "", "0"
    else:
        values = ", ".join(_c_double(v) for v in parameter_lower_bound)
        lower_decl = f"static const double parameter_lower_bound[{m}] = {{{values}}};\n"
        lower_ref = "parameter_lower_bound"
    table = (
        f"{lower_decl}"
        "static const nidmpc_problem_v1 table = {\n"
        f"  NIDMPC_PROBLEM_ABI_VERSION, sizeof(nidmpc_problem_v1), {n}, {m}, {_c_string(name)},\n"
        "  abi_dynamics, abi_derivatives, abi_adjoint, abi_tangent, abi_horizon_cost,\n"
        f"  abi_horizon_cost_derivative, {lower_ref}}};\n\n"
        '__attribute__((visibility("default")))\n'
        "const nidmpc_problem_v1* nidmpc_get_problem_v1(void) {\n"
        "  return &table;\n"
        "}\n"
    )
    return (
        f"/* nidmpc problem '{name}' (n = {n}, m = {m}), C ABI version {ABI_VERSION}.\n"
        " * Generated by nidmpc.symbolic from CasADi expressions; do not edit. */\n"
        "#include <math.h>\n"
        '#include "nidmpc/c_problem.h"\n\n'
        "/* Everything but the entry point is hidden, so that calls between the functions are\n"
        " * direct (and inlined) rather than through the procedure linkage table. */\n"
        "#pragma GCC visibility push(hidden)\n"
        f"{body}\n" + "\n".join(wrappers) + "\n#pragma GCC visibility pop\n\n" + table
    )


def _c_string(text: str) -> str:
    escaped = text.replace("\\", "\\\\").replace('"', '\\"')
    return f'"{escaped}"'
