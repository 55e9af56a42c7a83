"""The fault matrix: every row of the failure contract (nidmpc.loop.faults.FAULTS) performed on a
real run (gritsbot-sim, ptys, the driver, ``nidmpc run`` as its own process), printed as the
Markdown table of docs/reliability.md.

    .venv/bin/python bench/fault_matrix.py [--only NAME ...] [--parallel 2] [--folder DIR]

Exit status 0 when every row kept its promise, 1 otherwise.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

from nidmpc.loop.faults import FAULTS, observed_table, run_matrix


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", action="append", help="run only this fault (repeatable)")
    parser.add_argument("--parallel", type=int, default=1, help="rows run at the same time")
    parser.add_argument("--folder", type=Path, help="keep the runs here (default: a temp dir)")
    args = parser.parse_args()
    faults = [f for f in FAULTS if not args.only or f.name in args.only or f.key in args.only]
    if not faults:
        parser.error(f"--only {args.only}: expected some of {[f.key for f in FAULTS]}")
    began = time.monotonic()
    with tempfile.TemporaryDirectory(prefix="nidmpc-faults-") as scratch:
        folder = args.folder if args.folder is not None else Path(scratch)
        outcomes = run_matrix(folder, faults, parallel=args.parallel)
    print(observed_table(outcomes), end="")
    print(
        f"\n{len(outcomes)} rows in {time.monotonic() - began:.1f} s (real); "
        f"{sum(o.kept for o in outcomes)} kept their promise",
        file=sys.stderr,
    )
    return 0 if all(o.kept for o in outcomes) else 1


if __name__ == "__main__":
    sys.exit(main())
