"""Per-step cost of the hybrid controller and the real-time factor of `conmech run ellipse`.

Run: ``python benchmarks/bench_control.py``. The run is 10 s simulated at a 1 ms control
period (RK4, projection stabilization), timed in-process after a warm-up run (so numba
compilation is excluded; it is cached on disk anyway). The script re-runs itself with
``CONMECH_BACKEND=python`` to time the same source run as plain Python.
"""

from __future__ import annotations

import os
import platform
import subprocess
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
import conmech as cm
from _timing import median_time
from conmech.control.interface import Measurement
from conmech.examples import ellipse as ex
from conmech.examples import run_example


def measure(label):
    sc = ex.hybrid_scenario()
    q = sc.q0
    v = sc.chart.jacobian(sc.chart.inverse(q)) @ np.array([0.2])
    meas = Measurement(0.0, np.array([0.3, 0.4]))
    ctrl = sc.controller
    t_ctrl = median_time(lambda: ctrl.step(0.5, q, v, meas))
    tm = sc.plant.terms(q, v)
    t_terms = median_time(lambda: sc.plant.terms(q, v))
    t_dyn = median_time(lambda: cm.constrained_dynamics(tm.M, tm.C + tm.N, tm.A, tm.b, np.zeros(2)))
    run_example("ellipse", duration=0.5)  # warm-up (compilation, caches)
    dur = 10.0 if cm.backend() == "numba" else 1.0  # plain Python: a shorter run, same per-period cost
    sims = sorted(run_example("ellipse", duration=dur).metrics["wall_time"] * 10.0 / dur for _ in range(3))
    print(f"[{label}] hybrid controller step (ellipse)     {t_ctrl * 1e6:8.2f} us")
    print(f"[{label}] plant terms (M, C, N, A, b)          {t_terms * 1e6:8.2f} us")
    print(f"[{label}] plant constrained dynamics          {t_dyn * 1e6:8.2f} us")
    print(f"[{label}] conmech run ellipse, 10 s at 1 ms: simulate {sims[1]:.3f} s median of 3 "
          f"(real-time factor {10.0 / sims[1]:.1f}x; best {10.0 / sims[0]:.1f}x)")


def main():
    if os.environ.get("CONMECH_BENCH_CHILD"):
        measure(cm.backend())
        return
    print(f"# machine: {platform.machine()} cpus={os.cpu_count()} python {platform.python_version()} "
          f"numpy {np.__version__}")
    for backend in ("numba", "python"):
        env = dict(os.environ, CONMECH_BENCH_CHILD="1", CONMECH_BACKEND=backend)
        subprocess.run([sys.executable, __file__], env=env, check=True)


if __name__ == "__main__":
    main()
