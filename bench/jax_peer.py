"""JAX and diffrax against nidmpc: value and gradient of the paper's problem for batches of robots.

J(l, Δt; x0) = ∫ L dt + c / Δt by RK4 with 50 steps, written twice in JAX: a hand-written
`lax.scan` RK4 and diffrax's `RK4` solver with a constant step, both on the time-scaled system
(s in [0, 1], x' = Δt f(x, l, t0 + s Δt), the cost a fourth state), which has the same stages as
nidmpc's RK4-50 (diffrax has no classic RK4 solver: it is given as its Butcher tableau, an
`AbstractERK`). Each is `jit(vmap(value_and_grad))` over the robots' poses, in float64 on the
CPU (XLA uses every core). nidmpc's side is bench/fleet_evaluate (one Rk4Sweep per robot, one
thread), run between this script's rounds so that both are timed in the same run; the sums of J
and of the gradients over the batch are compared, so both compute the same numbers.

Run: python bench/jax_peer.py --nidmpc EXE [--quick] [--out FILE]
Needs jax and diffrax (the `bench` extra). Prints figures; asserts nothing about speed.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from typing import Any

BATCHES = (1, 1000, 10000)
STEPS = 50
# The paper's problem (nidmpc's TrackingProblem defaults for the GRITSbot, beta = 0.01).
BETA = 0.01
GAIN = 1.0
HORIZON_WEIGHT = 1.0
WHEEL_WEIGHT = (1.0 - BETA) * (0.03 / 0.005) ** 2
A, B, OMEGA = 0.4, 0.2, 0.1


def poses(n: int) -> Any:
    """The poses bench/fleet_evaluate.cpp uses: (0.5 sin 0.7i, 0.5 cos 1.3i, wrap(0.37 i))."""
    import numpy as np

    i = np.arange(n, dtype=np.float64)
    th = np.fmod(0.37 * i + np.pi, 2.0 * np.pi) - np.pi
    return np.stack([0.5 * np.sin(0.7 * i), 0.5 * np.cos(1.3 * i), th], axis=1)


def make_cost(kind: str) -> Any:
    import jax
    import jax.numpy as jnp

    def field(t: Any, z: Any, l: Any) -> Any:
        x, y, th = z[0], z[1], z[2]
        c, s = jnp.cos(th), jnp.sin(th)
        ca, sa = jnp.cos(OMEGA * t), jnp.sin(OMEGA * t)
        e1 = GAIN * (A * ca - x) - A * OMEGA * sa
        e2 = GAIN * (B * sa - y) + B * OMEGA * ca
        v = c * e1 + s * e2 - GAIN * l
        w = (-s * e1 + c * e2) / l
        return jnp.stack([v * c, v * s, w, WHEEL_WEIGHT * w * w + BETA * l * l])

    if kind == "scan":

        def cost(l: Any, dt: Any, x0: Any) -> Any:
            h = dt / STEPS

            def step(z: Any, k: Any) -> tuple[Any, None]:
                t = k * h
                k1 = field(t, z, l)
                k2 = field(t + h / 2, z + h / 2 * k1, l)
                k3 = field(t + h / 2, z + h / 2 * k2, l)
                k4 = field(t + h, z + h * k3, l)
                return z + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4), None

            z0 = jnp.concatenate([x0, jnp.zeros(1)])
            z, _ = jax.lax.scan(step, z0, jnp.arange(STEPS, dtype=jnp.float64))
            return z[3] + HORIZON_WEIGHT / dt

    else:
        import diffrax
        import numpy as np

        class RK4(diffrax.AbstractERK):  # type: ignore[misc]
            """The classic RK4 (diffrax ships no such solver): its Butcher tableau."""

            tableau = diffrax.ButcherTableau(
                c=np.array([0.5, 0.5, 1.0]),
                b_sol=np.array([1 / 6, 1 / 3, 1 / 3, 1 / 6]),
                b_error=np.zeros(4),
                a_lower=(np.array([0.5]), np.array([0.0, 0.5]), np.array([0.0, 0.0, 1.0])),
            )
            interpolation_cls = diffrax.ThirdOrderHermitePolynomialInterpolation.from_k

            def order(self, terms: Any) -> int:
                return 4

        def cost(l: Any, dt: Any, x0: Any) -> Any:
            term = diffrax.ODETerm(lambda s, z, args: args[1] * field(s * args[1], z, args[0]))
            sol = diffrax.diffeqsolve(
                term,
                RK4(),
                t0=0.0,
                t1=1.0,
                dt0=1.0 / STEPS,
                y0=jnp.concatenate([x0, jnp.zeros(1)]),
                args=(l, dt),
                stepsize_controller=diffrax.ConstantStepSize(),
                saveat=diffrax.SaveAt(t1=True),
                max_steps=STEPS,
            )
            return sol.ys[0, 3] + HORIZON_WEIGHT / dt

    grad = jax.value_and_grad(cost, argnums=(0, 1))
    return jax.jit(jax.vmap(grad))


def time_jax(fn: Any, n: int, calls: int) -> tuple[float, float, tuple[float, float, float]]:
    """Wall and process CPU seconds per call of fn on n robots, and the sums of J and gradient."""
    import jax.numpy as jnp

    x0 = jnp.asarray(poses(n))
    ls = jnp.full(n, 0.1)
    dts = jnp.full(n, 1.0)
    out = fn(ls, dts, x0)
    out[0].block_until_ready()
    w0, c0 = time.perf_counter(), time.process_time()
    for _ in range(calls):
        out = fn(ls, dts, x0)
        out[0].block_until_ready()
    wall = (time.perf_counter() - w0) / calls
    cpu = (time.process_time() - c0) / calls
    j, (gl, gdt) = out
    return wall, cpu, (float(j.sum()), float(gl.sum()), float(gdt.sum()))


def median(v: list[float]) -> float:
    s = sorted(v)
    m = len(s) // 2
    return s[m] if len(s) % 2 else 0.5 * (s[m - 1] + s[m])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--nidmpc", required=True, help="bench/fleet_evaluate, built")
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--out")
    args = parser.parse_args()
    try:
        import diffrax
        import jax
    except ImportError as e:
        print(f"JAX peer skipped: {e} (pip install '.[bench]')")
        return 0
    jax.config.update("jax_enable_x64", True)
    rounds = 3 if args.quick else 7
    fns = {"scan": make_cost("scan"), "diffrax": make_cost("diffrax")}
    res: dict[str, Any] = {
        "jax": jax.__version__,
        "diffrax": diffrax.__version__,
        "cpus": os.cpu_count(),
        "batches": {},
    }
    for n in BATCHES:
        calls = max(1, 2000 // n)
        per: dict[str, list[float]] = {"scan": [], "diffrax": [], "scan_cpu": [], "diffrax_cpu": []}
        nid_cpu: list[float] = []
        nid_wall: list[float] = []
        nid_structural: list[float] = []
        nid_lanes: list[float] = []
        sums: dict[str, Any] = {}
        for _ in range(rounds):
            for kind, fn in fns.items():
                wall, cpu, sums[kind] = time_jax(fn, n, calls)
                per[kind].append(wall)
                per[kind + "_cpu"].append(cpu)
            run = subprocess.run(
                [args.nidmpc, "--robots", str(n), "--rounds", "3"],
                capture_output=True,
                text=True,
                check=True,
            )
            b = json.loads(run.stdout)["batches"][0]
            nid_cpu.append(b["cpu_s"])
            nid_wall.append(b["wall_s"])
            nid_structural.append(b["structural_cpu_s"])
            nid_lanes.append(b["lanes_cpu_s"])
            sums["nidmpc"] = (b["sum_J"], b["sum_dJ_dl"], b["sum_dJ_ddt"])
        row = {k: median(v) for k, v in per.items()}
        row["nidmpc_cpu"] = median(nid_cpu)
        row["nidmpc_wall"] = median(nid_wall)
        row["nidmpc_structural_cpu"] = median(nid_structural)
        row["nidmpc_lanes_cpu"] = median(nid_lanes)
        ref = sums["nidmpc"]
        row["max_rel_diff"] = max(
            abs(a - r) / max(abs(r), 1e-300)
            for kind in ("scan", "diffrax")
            for a, r in zip(sums[kind], ref)
        )
        res["batches"][str(n)] = row
        print(
            f"{n:6d} robots: jax scan {row['scan'] * 1e3:9.3f} ms, diffrax "
            f"{row['diffrax'] * 1e3:9.3f} ms (wall; CPU {row['scan_cpu'] * 1e3:.3f}, "
            f"{row['diffrax_cpu'] * 1e3:.3f} ms) | nidmpc one thread "
            f"{row['nidmpc_cpu'] * 1e3:9.3f} ms CPU, {row['nidmpc_wall'] * 1e3:.3f} ms wall, "
            f"structural {row['nidmpc_structural_cpu'] * 1e3:.3f} ms, in lanes"
            f" {row['nidmpc_lanes_cpu'] * 1e3:.3f} ms | "
            f"sums agree to {row['max_rel_diff']:.1e}",
            flush=True,
        )
    text = json.dumps(res, indent=1)
    if args.out:
        with open(args.out, "w") as f:
            f.write(text)
    else:
        print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
