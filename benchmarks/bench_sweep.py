"""Sweep throughput on Dask: one and two local workers, and Dask's overhead per run against a plain loop.

    python benchmarks/bench_sweep.py [RUNS] [DURATION] [ROUNDS]   # default 16 runs of ellipse, 5 s each, 3 rounds

The runs are the ellipse example with RUNS values of K_p (each a full run: build, simulate, metrics).
Two LocalClusters (1 and 2 worker processes, configured as the sweep's own local cluster: one thread
per worker, no statistical profiler) are started and their workers warmed (one full run each: the
compiled kernels load from the cache); then, in each round, one after the other:

1. a plain loop calling ``run_example`` in this process (numpy may use two BLAS threads here);
2. ``conmech.sweep`` of the same runs on the 1-worker cluster, then on the 2-worker one (by its
   address), writing the folder as ``conmech sweep`` does.

Reported per round: the wall times, the runs' own wall and CPU (thread) time, and the sweep's time
outside the runs (scheduling, transfer, the table) per run; and the same runs as plain loops in one
single-threaded child process (the overhead's yardstick: a worker is one too) against two at once
(no Dask: the machine's own ceiling for two workers).
This machine's speed moves by 2x within minutes, so the rounds interleave them and the summary
gives the median and the range.
"""

from __future__ import annotations

import logging
import os
import statistics
import sys
import tempfile
import time

import numpy as np


def main(n_runs: int = 16, duration: float = 5.0, rounds: int = 3) -> dict:
    import dask
    from distributed import LocalCluster

    from conmech.examples import run_example
    from conmech.sweep import sweep

    kps = np.round(np.linspace(5.0, 80.0, n_runs), 6)
    grid = ["controller.kp=" + ",".join(f"{k:g}" for k in kps)]
    run_example("ellipse", duration=duration, plot=False)  # compile (or load the cache) once here
    clusters = {}
    with dask.config.set({"distributed.worker.profile.enabled": False}):  # as conmech.sweep's local cluster
        for workers in (1, 2):
            t0 = time.perf_counter()
            clusters[workers] = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                             dashboard_address=":0", silence_logs=logging.ERROR)
            start = time.perf_counter() - t0
            with tempfile.TemporaryDirectory() as tmp:
                t0 = time.perf_counter()
                sweep("ellipse", [f"controller.kp={','.join(str(i + 1) for i in range(workers))}"], duration=duration,
                      scheduler=clusters[workers].scheduler_address, plot=False, out=f"{tmp}/warm")
            print(f"{workers}-worker cluster: start {start:.1f} s, warm-up (one run per worker) "
                  f"{time.perf_counter() - t0:.1f} s", flush=True)
    rows = []
    try:
        for k in range(rounds):
            r = {}
            t0, c0 = time.perf_counter(), time.process_time()
            for kp in kps:
                run_example("ellipse", duration=duration, plot=False, overrides=[f"controller.kp={kp:g}"])
            r["plain"], r["plain_cpu"] = time.perf_counter() - t0, time.process_time() - c0
            for workers in (1, 2):
                with tempfile.TemporaryDirectory() as tmp:
                    t0 = time.perf_counter()
                    res = sweep("ellipse", grid, duration=duration, scheduler=clusters[workers].scheduler_address,
                                plot=False, out=f"{tmp}/timed")
                    r[f"dask{workers}"] = time.perf_counter() - t0
                assert not res.failed, res.failed[:1]
                r[f"dask{workers}_runs"] = sum(x["wall_time"] for x in res.rows)
                r[f"dask{workers}_cpu"] = sum(x["cpu_time"] for x in res.rows)
                r[f"dask{workers}_used"] = len({x["worker"] for x in res.rows})
            # the machine's own ceiling: the runs in one child process, then split over two at once
            r["child1"], r["child1_cpu"] = _children([kps], duration)
            r["child2"], r["child2_cpu"] = _children([kps[0::2], kps[1::2]], duration)
            r["cpu_ratio"] = r["dask1_cpu"] / r["child1_cpu"]  # the runs' own CPU: in a worker / in a child
            r["ceiling"] = r["child1"] / r["child2"]
            r["outside_ms"] = 1e3 * (r["dask1"] - r["dask1_runs"]) / n_runs
            r["overhead"] = r["dask1"] / r["child1"] - 1.0  # both single-threaded, one process each
            r["overhead_inproc"] = r["dask1"] / r["plain"] - 1.0
            r["speedup"] = r["dask1"] / r["dask2"]
            rows.append(r)
            print(f"round {k + 1}: plain loop {r['plain']:.2f} s (CPU {r['plain_cpu']:.2f} s); "
                  f"1 worker {r['dask1']:.2f} s "
                  f"(runs {r['dask1_runs']:.2f} s, CPU {r['dask1_cpu']:.2f} s); 2 workers {r['dask2']:.2f} s "
                  f"({r['dask2_used']} used; runs {r['dask2_runs']:.2f} s, CPU {r['dask2_cpu']:.2f} s); outside the "
                  f"runs {r['outside_ms']:.1f} ms per run; 1 worker / one child process {1 + r['overhead']:.3f} "
                  f"(/ the loop here {1 + r['overhead_inproc']:.3f}; the runs' CPU time in the worker / in the "
                  f"child {r['cpu_ratio']:.3f}); "
                  f"2 workers: {r['speedup']:.2f}x; two plain processes (no Dask) against one: {r['ceiling']:.2f}x",
                  flush=True)
    finally:
        for c in clusters.values():
            c.close()

    def rng(key, fmt="{:.3g}"):
        v = [r[key] for r in rows]
        return f"median {fmt.format(statistics.median(v))} (range {fmt.format(min(v))} - {fmt.format(max(v))})"

    print(f"{n_runs} runs of {duration:g} s simulated, {rounds} rounds, {os.cpu_count()} cores:")
    share = statistics.median(r["outside_ms"] / 1e3 / (r["plain"] / n_runs) for r in rows)
    print(f"  Dask's time outside the runs: {rng('outside_ms')} ms per run ({100 * share:.1f} % of a plain run)")
    print(f"  1 worker against the plain loop in one child process: {rng('overhead', '{:+.1%}')} (target <= 5 %)")
    print(f"  1 worker against the plain loop in this process (2 BLAS threads): {rng('overhead_inproc', '{:+.1%}')}")
    print(f"  the runs' CPU time in a worker against in a plain child process: {rng('cpu_ratio', '{:.3f}')}")
    print(f"  2 workers against 1: {rng('speedup', '{:.2f}x')} the throughput (target >= 1.7x for >= 16 runs)")
    print(f"  two plain processes against one (no Dask, the machine's ceiling): {rng('ceiling', '{:.2f}x')}")
    return {"rounds": rows}


_CHILD = """
import sys, time
from conmech.examples import run_example
kps, duration = [float(x) for x in sys.argv[1].split(",")], float(sys.argv[2])
run_example("ellipse", duration=duration, plot=False)
print("ready", flush=True)
sys.stdin.readline()
cpu = 0.0
for kp in kps:
    c0 = time.thread_time()
    run_example("ellipse", duration=duration, plot=False, overrides=[f"controller.kp={kp:g}"])
    cpu += time.thread_time() - c0
print(cpu, flush=True)
"""


def _children(groups, duration: float) -> tuple[float, float]:
    """Wall time of plain loops in child processes (one thread each, as a worker), all started at once
    after each has compiled (loaded) its kernels, and the runs' CPU time summed over the children."""
    import subprocess

    env = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    procs = [subprocess.Popen([sys.executable, "-c", _CHILD, ",".join(f"{k:g}" for k in g), str(duration)],
                              stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=env) for g in groups]
    for p in procs:
        assert p.stdout.readline().strip() == "ready"
    t0 = time.perf_counter()
    for p in procs:
        p.stdin.write("go\n")
        p.stdin.flush()
    cpu = sum(float(p.stdout.readline()) for p in procs)
    for p in procs:
        p.wait()
    return time.perf_counter() - t0, cpu


if __name__ == "__main__":
    args = sys.argv[1:]
    main(int(args[0]) if args else 16, float(args[1]) if len(args) > 1 else 5.0, int(args[2]) if len(args) > 2 else 3)
