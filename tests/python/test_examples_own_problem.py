"""examples/own_problem: three systems solved symbolically by a default Solver reach optima found
independently (in closed form, or by CasADi's IPOPT on the same RK4 discretisation)."""

from __future__ import annotations

import sys
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

import nidmpc

EXAMPLES = Path(__file__).resolve().parents[2] / "examples" / "own_problem"


@pytest.fixture(scope="module")
def examples() -> dict[str, ModuleType]:
    sys.path.insert(0, str(EXAMPLES))
    try:
        import double_integrator
        import unicycle_circle
        import vehicle
    finally:
        sys.path.remove(str(EXAMPLES))
    return {"double_integrator": double_integrator, "unicycle": unicycle_circle, "vehicle": vehicle}


@pytest.fixture(scope="module")
def cache(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("own-problem-cache")


def test_double_integrator_reaches_its_analytic_optimum(
    examples: dict[str, ModuleType], cache: Path
) -> None:
    ex = examples["double_integrator"]
    result = nidmpc.Solver(ex.problem(cache)).solve(ex.X0, 0.0, ex.P0, ex.DT0)
    p, dt, cost = ex.analytic_optimum()
    assert result.converged
    np.testing.assert_allclose(result.p, p, atol=1e-6)
    assert result.dt == pytest.approx(dt, abs=1e-6)
    assert result.cost == pytest.approx(cost, abs=1e-6)


@pytest.mark.parametrize("name", ["unicycle", "vehicle"])
def test_example_reaches_the_ipopt_optimum(
    examples: dict[str, ModuleType], cache: Path, name: str
) -> None:
    ex = examples[name]
    result = nidmpc.Solver(ex.problem(cache)).solve(ex.X0, 0.0, ex.P0, ex.DT0)
    p, dt, cost = ex.reference_optimum()
    assert result.converged
    np.testing.assert_allclose(result.p, p, atol=1e-6)
    assert result.dt == pytest.approx(dt, abs=1e-6)
    assert result.cost == pytest.approx(cost, abs=1e-6)


def test_example_derivatives_pass_the_check(examples: dict[str, ModuleType], cache: Path) -> None:
    for ex in examples.values():
        report = nidmpc.check_problem(ex.problem(cache), ex.X0, ex.P0, ex.DT0)
        assert report.ok, f"{ex.__name__}: {report}"
