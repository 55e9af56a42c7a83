"""nidmpc.check_problem: each supplied derivative against central differences, worst by name."""

from __future__ import annotations

import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np
import pytest

import nidmpc
from nidmpc.symbolic import generate_source
from nidmpc.symbolic.build import build

X0, P, DT = np.array([0.7, -0.4]), np.array([1.3, 0.6]), 0.8


def callbacks() -> dict[str, Callable[..., Any]]:
    """A time-varying problem (n = 2, m = 2) with every derivative written by hand."""
    return {
        "dynamics": lambda x, p, t: np.array(
            [p[0] * x[1] + np.sin(t) * x[0], -p[1] * x[0] + t * x[1] ** 2]
        ),
        "running_cost": lambda x, p, t: x[0] ** 2 + x[1] * p[0] + p[1] ** 2 * t,
        "horizon_cost": lambda dt: 2.0 / dt + dt,
        "df_dx": lambda x, p, t: np.array([[np.sin(t), p[0]], [-p[1], 2 * t * x[1]]]),
        "df_dp": lambda x, p, t: np.array([[x[1], 0.0], [0.0, -x[0]]]),
        "dcost_dx": lambda x, p, t: np.array([2 * x[0], p[0]]),
        "dcost_dp": lambda x, p, t: np.array([x[1], 2 * p[1] * t]),
        "horizon_cost_derivative": lambda dt: -2.0 / dt**2 + 1.0,
        "df_dt": lambda x, p, t: np.array([np.cos(t) * x[0], x[1] ** 2]),
        "dcost_dt": lambda x, p, t: p[1] ** 2,
    }


def flipped(name: str) -> dict[str, Callable[..., Any]]:
    c = callbacks()
    right = c[name]
    c[name] = lambda *args: -np.asarray(right(*args))
    return c


def test_correct_derivatives_pass() -> None:
    report = nidmpc.check_problem(nidmpc.Problem(2, 2, **callbacks()), X0, P, DT)
    assert report.ok, str(report)
    assert report.worst.error < 1e-7
    # Every derivative was checked at three points (t0, t0 + dt/2, t0 + dt), C' once.
    assert report.checked == 3 * (4 + 4 + 2 + 2 + 2 + 1) + 1
    assert set(report.per_derivative) == {
        "df_dx",
        "df_dp",
        "df_dt",
        "dcost_dx",
        "dcost_dp",
        "dcost_dt",
        "horizon_cost_derivative",
    }


@pytest.mark.parametrize(
    "name",
    [
        "df_dx",
        "df_dp",
        "df_dt",
        "dcost_dx",
        "dcost_dp",
        "dcost_dt",
        "horizon_cost_derivative",
    ],
)
def test_a_flipped_sign_is_caught_and_named(name: str) -> None:
    report = nidmpc.check_problem(nidmpc.Problem(2, 2, **flipped(name)), X0, P, DT)
    assert not report.ok
    assert re.fullmatch(rf"{name}(\[\d+(, \d+)?\])?", report.worst.name), report.worst.name
    assert report.worst.error > 0.5
    assert f"worst: {report.worst.name} = " in str(report) and "FAILED" in str(report)
    # Construction with check=True refuses it, naming the same entry.
    with pytest.raises(ValueError, match=re.escape(f"worst: {name}")):
        nidmpc.Problem(2, 2, check=(X0, P, DT), **flipped(name))


def test_check_on_construction_passes_right_derivatives() -> None:
    problem = nidmpc.Problem(2, 2, check=True, **callbacks())
    assert np.isfinite(nidmpc.Solver(problem).evaluate(X0, 0.0, P, DT).cost)


def test_missing_and_misshaped_callbacks_are_named() -> None:
    c = callbacks()
    del c["df_dp"], c["horizon_cost"]
    with pytest.raises(TypeError, match=r"missing callback\(s\) horizon_cost, df_dp") as error:
        nidmpc.Problem(2, 2, **c)
    assert "df_dp: (x (2,), p (2,), t) -> ∂f/∂p, shape (2, 2)" in str(error.value)
    with pytest.raises(TypeError, match="df_dx is a float: expected a callable"):
        nidmpc.Problem(2, 2, **{**callbacks(), "df_dx": 1.0})
    wrong = {**callbacks(), "df_dx": lambda x, p, t: np.zeros(2)}
    with pytest.raises(
        ValueError, match=r"df_dx\(x, p, t\) returned shape \(2,\): expected \(2, 2\)"
    ):
        nidmpc.Problem(2, 2, check=True, **wrong)
    # Without the check the sweep names it the same way on first use.
    with pytest.raises(ValueError, match=r"df_dx\(x, p, t\) returned shape \(2,\)"):
        nidmpc.Solver(nidmpc.Problem(2, 2, **wrong), backend="cvodes").evaluate(X0, 0.0, P, DT)
    with pytest.raises(ValueError, match=r"x0 has shape \(3,\)"):
        nidmpc.check_problem(nidmpc.Problem(2, 2, **callbacks()), np.zeros(3), P, DT)
    with pytest.raises(TypeError, match=r"expected a nidmpc\.Problem or a nidmpc\.CompiledProblem"):
        nidmpc.check_problem(nidmpc.TrackingProblem(), np.zeros(3), 0.1, 1.0)


def symbolic() -> dict[str, Any]:
    return {
        "dynamics": lambda x, p, t: [p[0] * x[1] + ca.sin(t) * x[0], -p[1] * x[0] + t * x[1] ** 2],
        "running_cost": lambda x, p, t: x[0] ** 2 + x[1] * p[0] + p[1] ** 2 * t,
        "horizon_cost": lambda dt: 2.0 / dt + dt,
    }


@pytest.fixture(scope="module")
def source() -> str:
    return generate_source(2, 2, name="checked", **symbolic())


def test_compiled_products_pass(source: str, tmp_path_factory: pytest.TempPathFactory) -> None:
    problem = nidmpc.CompiledProblem(
        str(build(source, "checked", cache=tmp_path_factory.mktemp("c")))
    )
    report = nidmpc.check_problem(problem, X0, P, DT)
    assert report.ok, str(report)
    assert {
        "adjoint bar_x",
        "adjoint bar_p",
        "adjoint bar_t",
        "tangent df",
        "tangent dcost",
    } <= set(report.per_derivative)


@pytest.mark.parametrize(
    ("call", "result", "name"),
    [
        ("nidmpc_derivatives", "res[2]", "df_dx"),
        ("nidmpc_adjoint", "res[1]", "adjoint bar_p"),
        ("nidmpc_tangent", "res[2]", "tangent df"),
        ("nidmpc_horizon_cost_derivative", "res[0]", "horizon_cost_derivative"),
    ],
)
def test_a_flipped_sign_in_compiled_code_is_caught(
    source: str, tmp_path: Path, call: str, result: str, name: str
) -> None:
    # Negate the first entry of one result of one generated function after it ran.
    line = f"  {call}(arg, res, iw, w, 0);\n"
    assert line in source
    broken = source.replace(line, f"{line}  {result}[0] = -{result}[0];\n", 1)
    problem = nidmpc.CompiledProblem(str(build(broken, "broken", cache=tmp_path)))
    report = nidmpc.check_problem(problem, X0, P, DT)
    assert not report.ok and report.worst.name.startswith(name), str(report)
