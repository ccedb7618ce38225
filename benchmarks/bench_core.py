"""Time conmech.constrained_dynamics and conmech.projections beside an explicit-inverse
numpy reference, in the same process, single and batched (B = 10,000).

Run: ``python benchmarks/bench_core.py [--quick]``. Prints a table of medians and ratios
(conmech / reference; < 1 means conmech is faster).
"""

from __future__ import annotations

import argparse
import os
import platform
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
import conmech as cm  # noqa: E402
from _timing import median_time  # noqa: E402
from conmech.simulation.simulator import plant_dynamics  # noqa: E402

SIZES = [(2, 1), (6, 1), (6, 3), (7, 6), (38, 6)]


def problem(rng, n, k, batch=()):
    X = rng.normal(size=batch + (n, n))
    M = X @ np.swapaxes(X, -1, -2) + n * np.eye(n)
    A = rng.normal(size=batch + (k, n))
    return M, rng.normal(size=batch + (n,)), A, rng.normal(size=batch + (k,)), rng.normal(size=batch + (n,))


def ref_dynamics(M, h, A, b, tau):
    Minv = np.linalg.inv(M)
    AT = np.swapaxes(A, -1, -2)
    Lam = np.linalg.inv(A @ Minv @ AT)
    lam = np.einsum("...ij,...j->...i", Lam, -b + np.einsum("...ij,...j->...i", A @ Minv, h - tau))
    qdd = np.einsum("...ij,...j->...i", Minv, tau - h + np.einsum("...ij,...j->...i", AT, lam))
    return qdd, lam


def ref_projections(M, A):
    Minv = np.linalg.inv(M)
    AT = np.swapaxes(A, -1, -2)
    Lam = np.linalg.inv(A @ Minv @ AT)
    n = M.shape[-1]
    return np.eye(n) - AT @ Lam @ A @ Minv, np.eye(n) - Minv @ AT @ Lam @ A


def main(argv=None):
    p = argparse.ArgumentParser()
    p.add_argument("--quick", action="store_true", help="fewer repetitions, B = 1000")
    args = p.parse_args(argv)
    B = 1000 if args.quick else 10_000
    mt = 0.05 if args.quick else 0.3
    rng = np.random.default_rng(0)
    print(f"# machine: {platform.machine()} {platform.processor() or ''} cpus={os.cpu_count()} "
          f"python {platform.python_version()} numpy {np.__version__}")
    print(f"{'case':34s} {'conmech':>12s} {'reference':>12s} {'ratio':>7s}")
    rows = []
    for n, k in SIZES:
        M, h, A, b, tau = problem(rng, n, k)
        r = cm.constrained_dynamics(M, h, A, b, tau)
        q2, l2 = ref_dynamics(M, h, A, b, tau)
        assert np.allclose(r.qdd, q2, rtol=1e-8, atol=1e-8)
        cases = [
            (f"dynamics      ({n:2d},{k}) single", lambda: cm.constrained_dynamics(M, h, A, b, tau),
             lambda: ref_dynamics(M, h, A, b, tau), 1),
            (f"dynamics-fast ({n:2d},{k}) single", lambda: plant_dynamics(M, h, A, b, tau),
             lambda: ref_dynamics(M, h, A, b, tau), 1),
            (f"projections   ({n:2d},{k}) single", lambda: cm.projections(M, A), lambda: ref_projections(M, A), 1),
        ]
        Mb, hb, Ab, bb, taub = problem(rng, n, k, (B,))
        cases += [
            (f"dynamics      ({n:2d},{k}) B={B}", lambda: cm.constrained_dynamics(Mb, hb, Ab, bb, taub),
             lambda: ref_dynamics(Mb, hb, Ab, bb, taub), B),
            (f"projections   ({n:2d},{k}) B={B}", lambda: cm.projections(Mb, Ab), lambda: ref_projections(Mb, Ab), B),
        ]
        for name, f, g, per in cases:
            tc = median_time(f, min_time=mt) / per
            tr = median_time(g, min_time=mt) / per
            rows.append((name, tc, tr))
            print(f"{name:34s} {tc * 1e6:10.2f}us {tr * 1e6:10.2f}us {tc / tr:7.2f}", flush=True)
    return rows


if __name__ == "__main__":
    main()
