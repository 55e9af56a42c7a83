"""Every runnable block of README.md and docs/*.md runs as written.

A block is runnable when the line just before its opening fence is the HTML comment
``<!-- runnable -->`` (invisible when the Markdown is rendered). ``sh`` blocks run in bash,
``python`` blocks in this interpreter; each runs in a fresh temporary folder that holds a link to
every top-level entry of the repository (so ``examples/...`` and ``.venv/bin/python`` resolve and
outputs stay out of the checkout), with this interpreter's ``bin`` folder first on ``PATH`` (so
``nidmpc`` is the installed command). Keep runnable blocks fast: seconds, not minutes.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
MARKER = "<!-- runnable -->"
FENCE = re.compile(r"^```(\w+)\s*$")


def runnable_blocks() -> list[tuple[str, str, str]]:
    """``(where, language, code)`` of every block marked runnable."""
    found: list[tuple[str, str, str]] = []
    for path in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]:
        lines = path.read_text(encoding="utf-8").splitlines()
        for index, line in enumerate(lines):
            match = FENCE.match(line)
            if not match or index == 0 or lines[index - 1].strip() != MARKER:
                continue
            end = next(k for k in range(index + 1, len(lines)) if lines[k].startswith("```"))
            where = f"{path.relative_to(ROOT)}:{index + 1}"
            found.append((where, match.group(1), "\n".join(lines[index + 1 : end]) + "\n"))
    return found


BLOCKS = runnable_blocks()


def test_the_docs_have_runnable_blocks() -> None:
    places = {where.split(":")[0] for where, _, _ in BLOCKS}
    assert {"README.md", "docs/loop.md", "docs/paper-reproduction.md"} <= places
    assert all(language in ("sh", "python") for _, language, _ in BLOCKS)


@pytest.mark.timeout(300)
@pytest.mark.parametrize(("where", "language", "code"), BLOCKS, ids=[b[0] for b in BLOCKS])
def test_a_runnable_block_runs_as_written(
    where: str, language: str, code: str, tmp_path: Path
) -> None:
    for entry in ROOT.iterdir():
        if entry.name not in (".git", "build", "out"):
            (tmp_path / entry.name).symlink_to(entry)
    env = dict(os.environ)
    env["PATH"] = str(Path(sys.executable).parent) + os.pathsep + env.get("PATH", "")
    env["MPLBACKEND"] = "Agg"
    command = ["bash", "-euo", "pipefail", "-c", code] if language == "sh" else [sys.executable]
    done = subprocess.run(
        command,
        input=None if language == "sh" else code,
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=280,
        check=False,
    )
    assert done.returncode == 0, f"{where} failed:\n{done.stdout}\n{done.stderr}"
