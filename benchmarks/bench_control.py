"""Per-step cost of the hybrid controller and the real-time factor of `conmech run ellipse`.

Run: ``python benchmarks/bench_control.py``. The run is 10 s simulated at a 1 ms control
period (RK4, projection stabilization), timed in-process (model build excluded and
reported separately).
"""

from __future__ import annotations

import os
import platform
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
from _timing import median_time
from conmech.examples import ellipse as ex
from conmech.examples import run_example
from conmech.simulation import Measurement
from conmech.simulation.simulator import plant_dynamics


def main():
    print(f"# machine: {platform.machine()} cpus={os.cpu_count()} python {platform.python_version()} "
          f"numpy {np.__version__}")
    sc = ex.hybrid_scenario()
    q = sc.q0
    v = sc.chart.jacobian(sc.chart.inverse(q)) @ np.array([0.2])
    meas = Measurement(0.0, np.array([0.3, 0.4]))
    ctrl = sc.controller
    t_ctrl = median_time(lambda: ctrl.step(0.5, q, v, meas))
    tm = sc.plant.terms(q, v)
    t_terms = median_time(lambda: sc.plant.terms(q, v))
    t_dyn = median_time(lambda: plant_dynamics(tm.M, tm.C + tm.N, tm.A, tm.b, np.zeros(2)))
    print(f"hybrid controller step (ellipse)        {t_ctrl * 1e6:8.2f} us")
    print(f"plant terms (M, C, N, A, b)             {t_terms * 1e6:8.2f} us")
    print(f"plant constrained dynamics (LAPACK)     {t_dyn * 1e6:8.2f} us")
    walls = []
    for _ in range(3):
        t0 = time.perf_counter()
        out = run_example("ellipse", duration=10.0)
        walls.append((time.perf_counter() - t0, out.metrics["wall_time"]))
    total, sim = min(walls, key=lambda w: w[1])
    print(f"conmech run ellipse, 10 s at 1 ms: simulate {sim:.3f} s (real-time factor {10.0 / sim:.1f}x); "
          f"with model build {total:.3f} s ({10.0 / total:.1f}x)")


if __name__ == "__main__":
    main()
