"""Timing helper: median seconds per call over repeated batches."""

from __future__ import annotations

import statistics
import time


def median_time(fn, *, min_time: float = 0.2, repeats: int = 7) -> float:
    """Median over ``repeats`` batches of the per-call time of ``fn()`` [s]."""
    fn()
    n = 1
    while True:
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        dt = time.perf_counter() - t0
        if dt > min_time / repeats or n > 1_000_000:
            break
        n *= 2
    samples = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        samples.append((time.perf_counter() - t0) / n)
    return statistics.median(samples)
