"""Every example's speed beside ``pinocchio.constraintDynamics``, in one process.

For each registered example (10 s simulated unless ``--duration``; warm kernel cache: each
example is run once for 0.2 s first), the wall time of its simulation loops per control period
is divided by one ``pinocchio.constraintDynamics`` call (UR5, one 3-D contact) timed just before
and just after the example, so that the machine's speed cancels. Printed per example:

- ``per period`` [µs] and ``/cD``: the loop's wall time per control period, and that over one
  ``constraintDynamics`` call (the mean of the two timings around the example);
- ``RT``: the real-time factor, simulated time over the loops' wall time;
- the breakdown of the loop (``info["timing"]`` of :func:`conmech.simulate`): ``loop``, the
  periods run inside the compiled closed loop (plant, sensor, controller and logging in one call
  per chunk, :mod:`conmech.simulation.closed_loop`); for the periods run one by one, the plant
  (samples, RK4 with stabilization, the sensor), the controller, the logging; and the rest
  (Python between them, set-up);
- ``compiled``: whether the plant ran its compiled kernels (or why not), and ``loop`` where the
  whole closed loop did.

Examples with several runs (comparisons) count all their runs (the robustness sweep is a sweep
file, timed by ``bench_sweep.py``). Run: ``python benchmarks/run_all.py [--duration 10]
[--only NAME ...]``.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys

sys.path.insert(0, os.path.dirname(__file__))
from bench_core import pinocchio_yardstick  # noqa: E402


def run_one(name: str, duration: float):
    """Run an example; returns (simulated s, loop wall s, periods, timing dict, compiled note)."""
    from conmech.examples.registry import get
    from conmech.scenario import builtin

    ex = get(name)
    ex.run(builtin(name, [f"duration={min(0.2, duration)!r}"]), progress=False)  # warm: loads (or compiles) kernels
    out = ex.run(builtin(name, [f"duration={float(duration)!r}"]), progress=False)
    sim = wall = 0.0
    periods = 0
    timing = {"compiled_loop_s": 0.0, "plant_s": 0.0, "controller_s": 0.0, "logging_s": 0.0, "other_s": 0.0}
    compiled = set()
    for res in out.results.values():
        info = res.info
        sim += float(res.t[-1] - res.t[0])
        wall += info["wall_time"]
        periods += int(info["steps"])
        for key in timing:
            timing[key] += info.get("timing", {}).get(key, 0.0)
        compiled.add(("yes" + ("; loop" if info.get("compiled_loop") else "")) if info.get("compiled")
                     else info.get("compiled_path", "engine") or "no")
    return sim, wall, periods, timing, "; ".join(sorted(compiled))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=10.0, help="simulated time per example [s]")
    ap.add_argument("--only", nargs="*", default=None, help="example names")
    args = ap.parse_args(argv)
    from conmech.examples.registry import names

    todo = args.only or names()
    timer = (lambda: pinocchio_yardstick(0.3)) if pinocchio_yardstick(0.01) is not None else None
    print(f"# machine: {platform.machine()} cpus={os.cpu_count()} python {platform.python_version()}; "
          f"{args.duration:g} s simulated per example, warm cache")
    print(f"{'example':24s} {'per period':>11s} {'/cD':>6s} {'RT':>6s}   {'loop':>6s} {'plant':>6s} {'ctrl':>6s} "
          f"{'log':>6s} "
          f"{'other':>6s}  {'cD':>7s}  compiled")
    for name in todo:
        before = timer() if timer else float("nan")
        sim, wall, periods, timing, compiled = run_one(name, args.duration)
        after = timer() if timer else float("nan")
        cd = 0.5 * (before + after)
        per = wall / max(periods, 1)
        split = "  ".join(f"{100 * timing[k] / wall:5.1f}%" for k in ("compiled_loop_s", "plant_s", "controller_s",
                                                                        "logging_s", "other_s"))
        print(f"{name:24s} {per * 1e6:9.1f}us {per / cd:6.1f} {sim / wall:6.1f}   {split}  {cd * 1e6:5.2f}us  "
              f"{compiled}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
