"""Instructions executed per tick of the on-robot controller (examples/embedded), per target.

Not a test: prints figures for docs/embedded.md. Time under qemu is not the board's, so the
targets are measured in executed instructions, counted without any plugin (Debian's qemu-user
ships none): qemu runs one guest instruction per translation block (-singlestep) and logs every
block it executes (-d exec,nochain) into a pipe, and the count is split at each call of the
controller's nidmpc_tick_begin. Natively, valgrind's callgrind counts the same (a dump before
each call of nidmpc_tick_begin). Prints the first tick, the median, the worst tick and the mean.

    .venv/bin/python bench/tick_instructions.py --native build/embedded/controller \\
        --aarch64 build/embedded-aarch64/controller --armhf build/embedded-armhf/controller
"""

from __future__ import annotations

import argparse
import os
import re
import statistics
import subprocess
import tempfile
import threading
from pathlib import Path

QEMU = {
    "aarch64": ("qemu-aarch64", "/usr/aarch64-linux-gnu"),
    "armhf": ("qemu-arm", "/usr/arm-linux-gnueabihf"),
}
TRACE = re.compile(r"^Trace \S+ \S+ \[[0-9a-f]+/([0-9a-f]+)/")


def qemu_ticks(binary: str, target: str, ticks: int) -> list[int]:
    """Instructions of each tick 1..ticks under qemu, from the exec log of a singlestep run."""
    qemu, sysroot = QEMU[target]
    # qemu-user loads a program at the same address every run: find the marker first.
    probe = subprocess.run(
        [qemu, "-L", sysroot, binary, "0", "--print-marker"],
        capture_output=True,
        text=True,
        check=True,
    )
    marker = int(probe.stderr.split()[1], 16) & ~1  # armhf: without the Thumb bit
    counts: list[int] = []
    with tempfile.TemporaryDirectory() as tmp:
        fifo = Path(tmp) / "exec.log"
        os.mkfifo(fifo)

        def read() -> None:
            current = -1
            with open(fifo) as log:
                for line in log:
                    m = TRACE.match(line)
                    if not m:
                        continue
                    if int(m.group(1), 16) == marker:
                        if current >= 0:
                            counts.append(current)
                        current = 0
                    elif current >= 0:
                        current += 1

        reader = threading.Thread(target=read)
        reader.start()  # qemu opens the pipe only once a reader has
        proc = subprocess.run(
            [
                qemu,
                "-L",
                sysroot,
                "-singlestep",
                "-d",
                "exec,nochain",
                "-D",
                str(fifo),
                binary,
                str(ticks),
            ],
            stdout=subprocess.DEVNULL,
            check=False,
        )
        reader.join()
        if proc.returncode != 0:
            raise SystemExit(f"{binary} under {qemu} exited with {proc.returncode}")
    return counts[:ticks]


def callgrind_ticks(binary: str, ticks: int) -> list[int]:
    """Instructions of each tick 1..ticks natively, from callgrind dumps at nidmpc_tick_begin."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "cg.out"
        subprocess.run(
            [
                "valgrind",
                "--tool=callgrind",
                f"--callgrind-out-file={out}",
                "--dump-before=nidmpc_tick_begin",
                binary,
                str(ticks),
            ],
            check=True,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        parts = sorted(Path(tmp).glob("cg.out.*"), key=lambda p: int(p.name.split(".")[-1]))
        totals = []
        for part in parts:
            text = part.read_text()
            m = re.search(r"^(?:totals|summary): (\d+)", text, re.M)
            totals.append(int(m.group(1)) if m else 0)
    # Dump i (1-based) ends just before tick i's marker: dump k + 1 is tick k.
    return totals[1 : ticks + 1]


def describe(name: str, counts: list[int]) -> str:
    worst = max(range(len(counts)), key=counts.__getitem__)
    return (
        f"{name:8s} ticks {len(counts):3d}  first {counts[0]:9,d}  median "
        f"{int(statistics.median(counts)):9,d}  worst {counts[worst]:9,d} (tick {worst + 1})  "
        f"mean {int(statistics.fmean(counts)):9,d}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--native")
    parser.add_argument("--aarch64")
    parser.add_argument("--armhf")
    parser.add_argument("--ticks", type=int, default=90)
    args = parser.parse_args()
    if args.native:
        print(describe("x86-64", callgrind_ticks(args.native, args.ticks)))
    for target in ("aarch64", "armhf"):
        if getattr(args, target):
            print(describe(target, qemu_ticks(getattr(args, target), target, args.ticks)))


if __name__ == "__main__":
    main()
