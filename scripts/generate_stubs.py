"""Generate the typing stub of the compiled module nidmpc._core with pybind11-stubgen.

Usage: python scripts/generate_stubs.py OUTPUT.pyi   (the committed stub is python/nidmpc/_core.pyi)
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
from pathlib import Path


def generate() -> str:
    """Return the stub text for the nidmpc._core that this interpreter imports."""
    with tempfile.TemporaryDirectory() as tmp:
        subprocess.run(
            [
                sys.executable,
                "-m",
                "pybind11_stubgen",
                "nidmpc._core",
                "--numpy-array-use-type-var",
                "--enum-class-locations",
                "SolverMethod|CvodesMethod|SolverStatus:nidmpc._core",
                "--exit-code",
                "-o",
                tmp,
            ],
            check=True,
            capture_output=True,
            text=True,
        )
        return (Path(tmp) / "nidmpc" / "_core.pyi").read_text(encoding="utf-8")


if __name__ == "__main__":
    if len(sys.argv) != 2:
        raise SystemExit(__doc__)
    Path(sys.argv[1]).write_text(generate(), encoding="utf-8")
