"""Batched projections + constrained dynamics, B = 10,000 states of (n, k) = (6, 3), one core
(issue 6 target: <= 600 ns per state), beside the stacked explicit-inverse numpy reference.

Run: ``python benchmarks/bench_batched.py``.
"""

from __future__ import annotations

import os
import platform
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
import conmech as cm
from _timing import median_time
from bench_core import problem, ref_dynamics, ref_projections


def main():
    print(f"# machine: {platform.machine()} cpus={os.cpu_count()} python {platform.python_version()} "
          f"numpy {np.__version__}")
    B = 10_000
    rng = np.random.default_rng(0)
    for n, k in ((6, 3), (7, 6), (2, 1)):
        M, h, A, b, tau = problem(rng, n, k, (B,))
        cm.batched_constrained_dynamics(M, h, A, b, tau)  # compile / warm up
        t_c = median_time(lambda: cm.batched_constrained_dynamics(M, h, A, b, tau), min_time=1.0) / B
        t_r = median_time(lambda: (ref_dynamics(M, h, A, b, tau), ref_projections(M, A)), min_time=1.0) / B
        print(f"projections + dynamics ({n},{k}) B={B}: conmech {t_c * 1e9:7.0f} ns/state, "
              f"numpy reference {t_r * 1e9:7.0f} ns/state, ratio {t_c / t_r:.2f}")


if __name__ == "__main__":
    main()
