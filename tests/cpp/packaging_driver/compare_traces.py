"""Compares the controller's trace of a cross build with the native one, tick by tick.

Every float is printed in hexadecimal (%a), so equality is bit equality. armhf (VFP, no fused
multiply-add) must match the native x86-64 build bit for bit; aarch64, where GCC contracts
a * b + c into fused multiply-adds, within the relative tolerance below. Integers (the sweeps
of each tick, the counts) must be equal. Prints the largest difference seen.
"""

import argparse
import math
import re
import sys

# Largest relative difference |a - b| / max(|a|, |b|, 1e-300) allowed per target (aarch64: 2.2e-15
# measured over the 90 ticks with Debian 12's GCC 12; the margin is for other compilers).
TOLERANCE = {"arm-linux-gnueabihf": 0.0, "aarch64-linux-gnu": 1e-12}
TOKEN = re.compile(r"-?0x[0-9a-f.]+p[+-]?\d+|-?\d+|[A-Za-z_:,]+")


def tokens(path: str) -> list[list[str]]:
    with open(path) as f:
        return [TOKEN.findall(line) for line in f if line.strip()]


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("native")
    parser.add_argument("cross")
    parser.add_argument("--triple", required=True)
    args = parser.parse_args()
    tolerance = TOLERANCE[args.triple]
    native, cross = tokens(args.native), tokens(args.cross)
    if len(native) != len(cross):
        print(f"{len(native)} native lines against {len(cross)} cross lines")
        return 1
    worst, where, floats, identical = 0.0, "", 0, 0
    for line, (a, b) in enumerate(zip(native, cross), 1):
        if len(a) != len(b):
            print(f"line {line}: {a} against {b}")
            return 1
        for x, y in zip(a, b):
            if "0x" not in x:
                if x != y:
                    print(f"line {line}: {x!r} against {y!r} in {a}")
                    return 1
                continue
            u, v = float.fromhex(x), float.fromhex(y)
            floats += 1
            identical += u == v
            diff = abs(u - v) / max(abs(u), abs(v), 1e-300)
            if not math.isfinite(diff) or diff > worst:
                worst, where = diff, f"line {line}: {u!r} against {v!r}"
    print(
        f"{args.triple}: {len(native)} lines, {identical} of {floats} floats bit-identical, "
        f"largest relative difference {worst:.3g} ({where or 'none'}); tolerance {tolerance:g}"
    )
    return 0 if worst <= tolerance else 1


if __name__ == "__main__":
    sys.exit(main())
