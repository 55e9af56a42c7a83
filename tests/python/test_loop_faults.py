"""The failure contract (nidmpc.loop.faults): every row performed on a real run (gritsbot-sim,
ptys, ``nidmpc run`` as its own process) keeps its promise, and docs/reliability.md states the
contract and the matrix's table for exactly these rows."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from nidmpc.loop.faults import FAULTS, run_matrix
from nidmpc.loop.faults import promise_table as contract

DOC = Path(__file__).resolve().parents[2] / "docs" / "reliability.md"


def _between(name: str) -> str:
    text = DOC.read_text(encoding="utf-8")
    match = re.search(f"<!-- {name}:begin -->\n(.*?)<!-- {name}:end -->", text, re.DOTALL)
    assert match, f"docs/reliability.md has no {name} markers"
    return match.group(1)


def _rows(table: str) -> list[list[str]]:
    lines = [line for line in table.splitlines() if line.startswith("| ")][2:]
    return [[cell.strip() for cell in re.split(r"(?<!\\)\|", line)[1:-1]] for line in lines]


@pytest.mark.timeout(240)
def test_every_fault_keeps_its_promise_on_a_real_run(gritsbot_sim: str, tmp_path: Path) -> None:
    outcomes = run_matrix(tmp_path, FAULTS, executable=gritsbot_sim, parallel=2)
    broken = {o.fault.name: o.broken for o in outcomes if not o.kept}
    assert not broken, broken
    for outcome in outcomes:
        fault = outcome.fault
        assert outcome.exit_code == fault.exit_code, fault.name
        if fault.within is not None:  # measured on the emulator's true wheels
            assert outcome.stop_after is not None and outcome.stop_after <= fault.within
        assert outcome.rest_at_end or not fault.moves, fault.name


def test_the_doc_states_the_contract_of_the_code() -> None:
    assert _between("fault-contract") == contract()


def test_the_docs_matrix_table_has_every_row_of_the_contract_kept() -> None:
    rows = _rows(_between("fault-matrix"))
    assert [row[0] for row in rows] == [fault.name for fault in FAULTS]
    for row, fault in zip(rows, FAULTS):
        assert row[2] == ("killed (-9)" if fault.exit_code == -9 else str(fault.exit_code))
        assert row[-1] == "kept", row
