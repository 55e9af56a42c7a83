"""PMPC problems written as CasADi expressions, compiled to C and solved at compiled speed.

    import casadi as ca
    import nidmpc
    from nidmpc.symbolic import compile_problem

    problem = compile_problem(
        2, 1,
        dynamics=lambda x, p, t: [x[1], -p[0] * x[0]],
        running_cost=lambda x, p, t: x[0] ** 2 + 0.1 * p[0] ** 2,
        horizon_cost=lambda dt: 1 / dt,
    )
    result = nidmpc.Solver(problem).solve([1.0, 0.0], 0.0, [1.0], 1.0)

The functions receive CasADi SX symbols (x of shape (n,), p (m,), scalar t and dt) and return
expressions (a list is stacked). nidmpc generates C for f, L, C and the exact derivatives the
sweeps use (full Jacobians, the vector-Jacobian product of the RK4 adjoint, the Jacobian-vector
products of its forward mode, the time derivatives and C'), compiles it once with the system C
compiler into a shared object cached under a hash of the code, and loads it as a
``nidmpc.CompiledProblem`` through the C ABI of ``nidmpc/c_problem.h``: no sweep calls Python.
Needs CasADi (``pip install nidmpc[symbolic]``) and a C compiler (``cc``, or ``$CC``).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from typing import Any

from nidmpc._core import CompiledProblem
from nidmpc.symbolic.build import CACHE_ENV, cache_dir

__all__ = ["CACHE_ENV", "cache_dir", "compile_problem", "generate_source"]


def _casadi() -> Any:
    try:
        import casadi
    except ImportError:  # pragma: no cover - the symbolic extra is installed in the tests
        raise ImportError(
            "nidmpc.symbolic needs CasADi: pip install 'nidmpc[symbolic]' (or casadi)"
        ) from None
    return casadi


def generate_source(
    state_dim: int,
    param_dim: int,
    *,
    dynamics: Callable[[Any, Any, Any], Any],
    running_cost: Callable[[Any, Any, Any], Any],
    horizon_cost: Callable[[Any], Any],
    parameter_lower_bound: Sequence[float] | None = None,
    name: str = "problem",
) -> str:
    """The C source compile_problem compiles (for reading, or to build it yourself)."""
    _casadi()
    from nidmpc.symbolic import codegen

    lower = _lower_bound(parameter_lower_bound, param_dim)
    e = codegen.expressions(state_dim, param_dim, dynamics, running_cost, horizon_cost)
    return codegen.generate(e, name, lower)


def compile_problem(
    state_dim: int,
    param_dim: int,
    *,
    dynamics: Callable[[Any, Any, Any], Any],
    running_cost: Callable[[Any, Any, Any], Any],
    horizon_cost: Callable[[Any], Any],
    parameter_lower_bound: Sequence[float] | None = None,
    name: str = "problem",
    cache: str | os.PathLike[str] | None = None,
    compiler: str | None = None,
) -> CompiledProblem:
    """A compiled problem from f = dynamics(x, p, t) (n,), L = running_cost(x, p, t) and
    C = horizon_cost(dt), as CasADi expressions.

    parameter_lower_bound (m,): the edge of p's domain (the solver never steps below it; -inf
    for none). cache: the cache directory (default ``$NIDMPC_CACHE_DIR``, else
    ``$XDG_CACHE_HOME/nidmpc`` or ``~/.cache/nidmpc``). compiler: the C compiler command
    (default ``$CC``, else ``cc``). Raises ValueError naming the function whose result has the
    wrong shape or depends on another symbol, RuntimeError when compiling fails.
    """
    from nidmpc.symbolic.build import build

    source = generate_source(
        state_dim,
        param_dim,
        dynamics=dynamics,
        running_cost=running_cost,
        horizon_cost=horizon_cost,
        parameter_lower_bound=parameter_lower_bound,
        name=name,
    )
    path = build(source, name, cache=cache, compiler_command=compiler)
    return CompiledProblem(str(path))


def _lower_bound(bound: Sequence[float] | None, m: int) -> list[float] | None:
    if bound is None:
        return None
    values = [float(v) for v in bound]
    if len(values) != m:
        raise ValueError(
            f"parameter_lower_bound has {len(values)} entries: expected param_dim = {m}"
        )
    if any(v != v for v in values):
        raise ValueError(f"parameter_lower_bound = {values}: expected no NaN")
    return values
