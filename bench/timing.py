"""Median timing of one call, shared by the Python benchmarks (CasADi peers and the bindings)."""

from __future__ import annotations

import statistics
import time
from typing import Any, Callable, NamedTuple


class Timing(NamedTuple):
    cpu: float  # median thread CPU time of one call (ns): robust to time-slicing on shared hosts
    wall: float  # median wall time of one call (ns)


def median_ns(call: Callable[[], Any], reps: int, batch: int = 1, warmup: int = 5) -> Timing:
    """Median CPU and wall time of one call, over reps batches of batch calls, after warm-up."""
    for _ in range(warmup):
        call()
    cpu, wall = [], []
    for _ in range(reps):
        c0, w0 = time.thread_time_ns(), time.perf_counter_ns()
        for _ in range(batch):
            call()
        wall.append((time.perf_counter_ns() - w0) / batch)
        cpu.append((time.thread_time_ns() - c0) / batch)
    return Timing(statistics.median(cpu), statistics.median(wall))
