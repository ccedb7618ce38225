"""Cost of ``on_dependent="min_norm"`` in a simulation: a spherical pendulum with its constraint
row duplicated (numerically dependent rows) against the same pendulum with one row, on the
compiled plant and on the per-stage plant, with projection and Baumgarte stabilization (one
RankDeficiencyWarning per run, silenced here).

Run: ``python benchmarks/bench_min_norm.py``.
"""

from __future__ import annotations

import warnings

import sympy as sp

import conmech as cm


def wall(system, stab, compiled, runs, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", cm.RankDeficiencyWarning)
        return min(cm.simulate(system, None, Q0, V0, 5.0, stabilization=stab, compiled=compiled, **kw)
                   .info["wall_time"] for _ in range(runs))


x, y, z = sp.symbols("x y z")
xd, yd, zd = sp.symbols("xd yd zd")
K = (xd**2 + yd**2 + zd**2) / 2
H = x**2 + y**2 + z**2 - 1
ONE = cm.SymbolicSystem([x, y, z], [xd, yd, zd], kinetic=K, potential=9.81 * z, holonomic=[H])
TWO = cm.SymbolicSystem([x, y, z], [xd, yd, zd], kinetic=K, potential=9.81 * z, holonomic=[H, 2 * H])
Q0, V0 = [0.6, 0.0, -0.8], [0.0, 1.0, 0.0]


def main():
    for stab in ("projection", "baumgarte"):
        for compiled, runs in ((None, 3), (False, 2)):
            wall(ONE, stab, compiled, 1)  # warm-up (compilation)
            wall(TWO, stab, compiled, 1, on_dependent="min_norm")
            a = wall(ONE, stab, compiled, runs)
            b = wall(TWO, stab, compiled, runs, on_dependent="min_norm")
            path = "compiled plant" if compiled is None else "per-stage plant"
            print(f"{stab:10s} {path:16s} 5 s simulated: independent rows {a:.3f} s, dependent rows with "
                  f"min_norm {b:.3f} s, ratio {b / a:.2f} (target <= 2)")


if __name__ == "__main__":
    main()
