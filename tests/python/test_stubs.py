"""The committed typing stub python/nidmpc/_core.pyi matches the built module."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.timeout(120)
def test_committed_stub_matches_the_built_module() -> None:
    if importlib.util.find_spec("pybind11_stubgen") is None:
        pytest.skip("pybind11-stubgen is not installed (it is in the dev extra)")
    sys.path.insert(0, str(ROOT / "scripts"))
    try:
        from generate_stubs import generate
    finally:
        sys.path.pop(0)
    committed = (ROOT / "python" / "nidmpc" / "_core.pyi").read_text(encoding="utf-8")
    assert generate() == committed, "regenerate with `make stubs` and commit the result"
