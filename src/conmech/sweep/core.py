"""Parameter and robustness sweeps: the plan, one run, the executors and the results table.

A sweep is the product of a scenario's overrides — named *cases* (a set of ``key=value``
overrides each: one factor at a time, say), a *grid* of keys and values (every combination),
and *seeds* — each combination one full run of the scenario (:func:`conmech.examples.run_example`)
on a worker. Results stream into one table, a row per run: the grid values, the case, the seed,
the overrides, the run's scalar metrics, ``status`` (``ok``/``failed``), the failure reason and
the wall time. A run is identified by a hash of the scenario it runs (base file plus overrides),
so a sweep re-run into the same folder skips the runs already finished.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import socket
import sys
import time
import tomllib
import uuid
import warnings
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from itertools import product
from pathlib import Path
from typing import Any

from ..errors import ConmechError
from ..scenario import Scenario, ScenarioError, dump_toml, loads, resolve
from ..scenario.schema import parse_override

__all__ = ["Axis", "SweepRun", "SweepPlan", "SweepResult", "SweepError", "parse_grid", "plan", "run_one", "sweep",
           "failed_row", "execute", "read_rows", "SCHEDULERS"]

#: Executors besides a scheduler address: ``"local"`` (a ``dask.distributed`` LocalCluster, one
#: worker process per core) and ``"serial"`` (a plain loop in this process, no Dask).
SCHEDULERS = ("local", "serial")

#: Row columns that are not metrics.
ID_COLUMNS = ("run_id", "index", "case", "seed", "overrides", "status", "error", "wall_time", "cpu_time", "worker",
              "warnings")

_SKIP_METRICS = {"units", "targets", "settings", "scenario", "thresholds", "plant", "runs", "files", "signal_shapes",
                 "replay", "info"}


class SweepError(ConmechError, ValueError):
    """A sweep that cannot run as asked: a bad grid, an output folder that is not a sweep's, a
    missing extra (the message says what to change)."""


def _missing(what: str) -> SweepError:
    return SweepError(f"{what} needs the 'sweep' extra: pip install 'conmech[sweep]'")


# -- the plan ----------------------------------------------------------------------------------
@dataclass(frozen=True)
class Axis:
    """One grid axis: a scenario key and the values it takes.

    Attributes
    ----------
    key : str
        Dotted scenario key, e.g. ``"controller.kp"``.
    values : tuple
        TOML values (numbers, strings, booleans, lists).
    """

    key: str
    values: tuple

    def override(self, value) -> str:
        """``key=value`` with the value written as TOML.

        Returns
        -------
        str
        """
        return f"{self.key}={_toml_value(value)}"

    def cell(self, value):
        """The value as its table column holds it: the value itself when every value of the axis is
        a number (or every one a string, or a boolean), else its TOML text — one type per column."""
        kinds = {_kind(v) for v in self.values}
        return value if len(kinds) == 1 and kinds != {"other"} else _toml_value(value)


def _kind(v) -> str:
    if isinstance(v, bool):
        return "bool"
    if isinstance(v, (int, float)):
        return "number"
    return "str" if isinstance(v, str) else "other"


def _toml_value(value) -> str:
    return dump_toml({"v": value}).split("=", 1)[1].strip()


def _number(text: str, spec: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise SweepError(f"--grid {spec!r}: {text!r} is not a number (write START:STOP:COUNT, e.g. 0.8:1.2:5)") \
            from None


def parse_grid(spec: str) -> Axis:
    """One ``--grid`` axis from its text.

    Parameters
    ----------
    spec : str
        ``KEY=V1,V2,...`` (each value TOML: ``5``, ``0.5``, ``true``, ``"text"`` or a bare word),
        ``KEY=START:STOP:COUNT`` (``COUNT`` evenly spaced numbers, both ends included), or
        ``KEY=[V1, V2, ...]`` (a TOML array: values that are themselves lists).

    Returns
    -------
    Axis

    Raises
    ------
    SweepError
        If the text is none of these, or an axis has no value.

    Examples
    --------
    >>> parse_grid("controller.kp=5,20,80").values
    (5, 20, 80)
    >>> parse_grid("mismatch.model_mass_scale=0.8:1.2:5").values
    (0.8, 0.9, 1.0, 1.1, 1.2)
    >>> parse_grid("sensor.delay_steps=0:4:3").values
    (0, 2, 4)
    >>> parse_grid("plant.solref=[[0.01, 1.0], [0.02, 1.0]]").values
    ([0.01, 1.0], [0.02, 1.0])
    """
    if "=" not in spec:
        raise SweepError(f"--grid {spec!r}: write KEY=V1,V2,... or KEY=START:STOP:COUNT, e.g. controller.kp=5,20,80")
    key, raw = (s.strip() for s in spec.split("=", 1))
    parse_override(f"{key}=0")  # the key's syntax (the value is checked per run, against the schema)
    if raw.startswith("["):
        try:
            values = tomllib.loads(f"v = {raw}")["v"]
        except tomllib.TOMLDecodeError as exc:
            raise SweepError(f"--grid {spec!r}: {raw!r} is not a TOML array ({exc})") from None
    elif ":" in raw and not raw.startswith('"'):
        parts = raw.split(":")
        if len(parts) != 3:
            raise SweepError(f"--grid {spec!r}: write START:STOP:COUNT, e.g. 0.8:1.2:5")
        start, stop, count = (_number(p, spec) for p in parts)
        if count != int(count) or count < 2:
            raise SweepError(f"--grid {spec!r}: COUNT must be an integer >= 2, got {parts[2]!r}")
        n = int(count)
        values = [float(f"{start + (stop - start) * i / (n - 1):.12g}") for i in range(n)]
        if all(v == int(v) for v in values) and all(p.strip().lstrip("+-").isdigit() for p in parts[:2]):
            values = [int(v) for v in values]  # 0:4:5 -> 0, 1, 2, 3, 4 (an integer key takes them)
    else:
        values = [parse_override(f"{key}={v}")[1] for v in raw.split(",") if v.strip()]
    if not values:
        raise SweepError(f"--grid {spec!r}: no values")
    return Axis(key, tuple(values))


@dataclass(frozen=True)
class SweepRun:
    """One run of a sweep (picklable: what a worker receives).

    Attributes
    ----------
    run_id : str
        Hash of the scenario it runs (12 hex digits): equal runs have equal ids.
    index : int
        Its place in the plan.
    case : str
        The case's name (``""`` when the sweep has no cases).
    point : tuple of (str, value)
        The grid values, as the table's columns hold them (:meth:`Axis.cell`).
    seed : int or None
        The seed (None when the sweep has no seeds).
    overrides : tuple of str
        Every override this run applies to the base scenario (case, grid, seed).
    scenario : Scenario
        The base scenario (without its ``[sweep]`` section).
    save_dir : str or None
        Where the run writes its full output (metrics, timeseries, figures), if anywhere.
    plot : bool
        Whether a saved run draws its figures.
    timeout : float or None
        The run's wall-clock budget [s] (:func:`conmech.simulation.wall_time_limit`).
    """

    run_id: str
    index: int
    case: str
    point: tuple[tuple[str, Any], ...]
    seed: int | None
    overrides: tuple[str, ...]
    scenario: Scenario = field(repr=False)
    save_dir: str | None = None
    plot: bool = False
    timeout: float | None = None


@dataclass(frozen=True)
class SweepPlan:
    """A validated sweep: the base scenario, its axes and every run.

    Attributes
    ----------
    scenario : Scenario
        The base scenario (the common overrides applied, ``[sweep]`` removed).
    axes : tuple of Axis
        The grid.
    cases : tuple of (str, tuple of str)
        Named override sets (``(("", ()),)`` when there are none).
    seeds : tuple of int
        The seeds (empty: one run per point, the scenario's own seeds).
    seed_keys : tuple of str
        The keys each seed is written to (``seed``, and ``sensor.seed`` where the file sets it).
    metrics : tuple of str
        The headline metrics of the summary and the figures (empty: chosen from the results).
    runs : tuple of SweepRun
    """

    scenario: Scenario
    axes: tuple[Axis, ...]
    cases: tuple[tuple[str, tuple[str, ...]], ...]
    seeds: tuple[int, ...]
    seed_keys: tuple[str, ...]
    metrics: tuple[str, ...]
    runs: tuple[SweepRun, ...]

    @property
    def parameters(self) -> list[str]:
        """The columns that vary: ``case`` (when there are several) and each grid key."""
        return (["case"] if len(self.cases) > 1 else []) + [a.key for a in self.axes]

    def describe(self) -> dict:
        """The plan as JSON-ready data (``sweep.json``)."""
        return {"scenario": self.scenario.name, "source": self.scenario.source,
                "grid": {a.key: list(a.values) for a in self.axes},
                "cases": [{"name": n, "set": list(s)} for n, s in self.cases],
                "seeds": list(self.seeds), "seed_keys": list(self.seed_keys), "metrics": list(self.metrics),
                "runs": [{"run_id": r.run_id, "index": r.index, "case": r.case, "seed": r.seed,
                          "overrides": list(r.overrides)} for r in self.runs]}


def _without_sweep(sc: Scenario) -> Scenario:
    data = sc.to_dict()
    if "sweep" not in data:
        return sc
    del data["sweep"]
    return loads(dump_toml(data), source=sc.source, base_dir=sc.base_dir)


def _normalised(x):
    if isinstance(x, Mapping):
        return {k: _normalised(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_normalised(v) for v in x]
    return float(x) if isinstance(x, int) and not isinstance(x, bool) else x


def _run_id(sc: Scenario) -> str:
    """A hash of the scenario a run runs: its tables (numbers as floats: 5 and 5.0 are one point) and
    the contents of the files it names (a model's ``file.py``, a URDF), so that editing one re-runs."""
    h = hashlib.sha256(json.dumps(_normalised(sc.to_dict()), sort_keys=True, default=str).encode())
    for section, key in (("system", "urdf"), ("system", "model"), ("task", "chart"), ("reference", "function")):
        val = sc.get(f"{section}.{key}")
        if not isinstance(val, str):
            continue
        path = val if key == "urdf" else val.rpartition(":")[0]
        if key != "urdf" and not path.endswith(".py"):
            continue
        f = Path(path) if Path(path).is_absolute() else sc.base_dir / path
        if f.is_file():
            h.update(f.read_bytes())
    return h.hexdigest()[:12]


def plan(
    scenario: str | Scenario,
    grid: Iterable[str | Axis] = (),
    *,
    cases: Sequence[tuple[str, Sequence[str]]] | None = None,
    seeds: int | None = None,
    seed_start: int | None = None,
    overrides: Sequence[str] = (),
    duration: float | None = None,
    metrics: Sequence[str] | None = None,
    save_dir: str | Path | None = None,
    plot: bool = False,
    timeout: float | None = None,
) -> SweepPlan:
    """Validate a sweep and list its runs (nothing runs).

    The file's ``[sweep]`` section gives the defaults (``grid``, ``cases``, ``seeds``,
    ``seed_start``, ``metrics``); an axis given here replaces the file's axis of the same key.
    Every run's scenario is validated here, so a bad key or value fails before the first run.

    Parameters
    ----------
    scenario : str or Scenario
        A built-in example or sweep name, a ``.toml`` file, or a Scenario.
    grid : iterable of str or Axis
        Axes (``"controller.kp=5,20,80"``, see :func:`parse_grid`).
    cases : sequence of (name, overrides), optional
        Named override sets; the grid runs for each.
    seeds : int, optional
        Runs per point, with ``seed`` (and ``sensor.seed`` where the file sets it) = ``seed_start + i``.
    seed_start : int, optional
        The first seed (default 0).
    overrides : sequence of str
        ``key=value`` overrides common to every run (``--set``).
    duration : float, optional
        Simulated time of every run [s].
    metrics : sequence of str, optional
        Headline metrics (default: the file's ``sweep.metrics``, else the example's targets).
    save_dir : path, optional
        Each run writes its full output into ``save_dir/RUN_ID``.
    plot : bool
        Saved runs also draw their figures.
    timeout : float, optional
        Each run's wall-clock budget [s]: past it the run stops and is a failed row
        (``SimulationTimeout``); checked once per control period.

    Returns
    -------
    SweepPlan

    Raises
    ------
    SweepError, ScenarioError
        A bad axis, case, seed count, key or value (naming it).
    """
    for name, arg in (("grid", grid), ("overrides", overrides), ("metrics", metrics), ("cases", cases)):
        if isinstance(arg, str):
            raise SweepError(f"{name} must be a list, got the string {arg!r}: write [{arg!r}]")
    for c in cases or ():
        if isinstance(c, str) or len(c) != 2 or isinstance(c[1], str):
            raise SweepError(f"each case must be (name, [overrides]), got {c!r}")
    common = list(overrides) + ([f"duration={float(duration)!r}"] if duration is not None else [])
    if duration is not None and not (duration > 0 and math.isfinite(duration)):
        raise SweepError(f"duration must be a positive number of seconds, got {duration}")
    if timeout is not None and not (timeout > 0 and math.isfinite(timeout)):
        raise SweepError(f"--timeout must be a positive number of seconds (each run's wall-clock budget), got "
                         f"{timeout}")
    base = scenario.with_overrides(common) if isinstance(scenario, Scenario) else resolve(str(scenario), common)
    if base.example is not None:
        from ..examples.registry import get

        get(base.example)  # a missing extra fails here, not in every run
    spec = base.table("sweep")
    axes: dict[str, Axis] = {}
    for a in [*spec.get("grid", []), *grid]:
        ax = a if isinstance(a, Axis) else parse_grid(a)
        axes[ax.key] = ax
    if cases is None:
        cases = [(c.get("name", f"case {i}"), tuple(c.get("set", ()))) for i, c in enumerate(spec.get("cases", []))]
    cases = tuple((str(n), tuple(s)) for n, s in cases) or (("", ()),)
    names = [n for n, _ in cases]
    if len(set(names)) != len(names):
        raise SweepError(f"case names must differ; repeated: {sorted({n for n in names if names.count(n) > 1})}")
    seeds = seeds if seeds is not None else spec.get("seeds")
    if seeds is not None and (int(seeds) != seeds or seeds < 1):
        raise SweepError(f"seeds must be a positive integer, got {seeds!r}")
    start = int(seed_start if seed_start is not None else spec.get("seed_start", 0))
    if start < 0:
        raise SweepError(f"seed_start must be >= 0, got {start}")
    seed_list = tuple(range(start, start + int(seeds))) if seeds is not None else ()
    clash = [k for k in axes if k in ID_COLUMNS or k in seed_keys_of(base)]
    if clash:
        raise SweepError(f"--grid {clash[0]}=...: the seeds are given with --seeds N and --seed-start S (seeds= and "
                         f"seed_start= in Python), not as a grid axis" if clash[0] in ("seed", "sensor.seed") else
                         f"--grid {clash[0]}=...: {clash[0]!r} is a column of the table; it cannot be a grid key")
    seed_keys = seed_keys_of(base)
    varied = {parse_override(o)[0] for _, c in cases for o in c} | set(axes)
    if len(seed_list) > 1 and not _draws_random(base, varied):
        warnings.warn(f"{base.name}: the seeds change nothing here (no task.offset_spread, no sensor.noise): each "
                      f"point's {len(seed_list)} seeds repeat one run", UserWarning, stacklevel=2)
    base = _without_sweep(base)
    runs = []
    for (case, case_set), point, seed in product(cases, product(*[[(a.key, v) for v in a.values]
                                                                    for a in axes.values()]),
                                                 seed_list or (None,)):
        over = list(case_set) + [axes[k].override(v) for k, v in point]
        if seed is not None:
            over += [f"{k}={seed}" for k in seed_keys]
        try:
            sc = base.with_overrides(over)
        except ScenarioError as exc:
            where = f"case {case!r}: " if case else ""
            axis = next((axes[k] for k, _ in point if exc.key == k), None)
            if axis is not None:  # say which --grid gave the value
                text = str(exc).replace(f"--set {axis.key}=", f"--grid {axis.key}=", 1)
                raise ScenarioError(f"{where}{text}", key=exc.key, line=exc.line) from None
            raise ScenarioError(f"{where}{exc}", key=exc.key, line=exc.line) from None
        rid = _run_id(sc)
        cells = tuple((k, axes[k].cell(v)) for k, v in point)
        runs.append(SweepRun(rid, len(runs), case, cells, seed, tuple(over), base,
                             str((Path(save_dir) / rid).resolve()) if save_dir is not None else None, plot,
                             None if timeout is None else float(timeout)))
    ids = [r.run_id for r in runs]
    if len(set(ids)) != len(ids):
        raise SweepError("two runs of the sweep are the same scenario (a grid value repeated, or a case equal to "
                         "another): remove the duplicate")
    heads = tuple(metrics if metrics is not None else spec.get("metrics", ()))
    return SweepPlan(base, tuple(axes.values()), cases, seed_list, seed_keys, heads, tuple(runs))


def seed_keys_of(sc: Scenario) -> tuple[str, ...]:
    """The keys a sweep's seed is written to: ``seed``, and ``sensor.seed`` where the file sets it."""
    return ("seed",) + (("sensor.seed",) if "sensor.seed" in sc else ())


def _draws_random(sc: Scenario, varied: set[str]) -> bool:
    """Whether a run of ``sc`` (with the ``varied`` keys set by cases or the grid) draws from its seed."""
    random = {"sensor.noise", "task.offset_spread"}
    return bool(random & varied) or "task.offset_spread" in sc or float(sc.get("sensor.noise", 0.0) or 0.0) > 0 \
        or ":" in str(sc.get("system.model", ""))  # a model of your own (module:function) may draw from `seed`


# -- one run -----------------------------------------------------------------------------------
def _scalars(metrics: Mapping, prefix: str = "") -> dict[str, Any]:
    out = {}
    for k, v in metrics.items():
        if k in _SKIP_METRICS or k in ID_COLUMNS:
            continue
        if isinstance(v, (bool, int, float)):
            out[prefix + k] = v if isinstance(v, bool) else (float(v) if isinstance(v, float) else int(v))
        elif isinstance(v, str) and k in ("controller", "example", "integrator", "stabilization"):
            out[prefix + k] = v
        elif isinstance(v, Mapping) and not prefix:
            out.update(_scalars(v, f"{k}."))
    for k, t in metrics.get("targets", {}).items() if not prefix else ():
        if isinstance(t, Mapping) and "pass" in t:
            out[f"target.{k}"] = bool(t["pass"])
    return out


def _units(metrics: Mapping, prefix: str = "") -> dict[str, str]:
    out = {prefix + k: u for k, u in metrics.get("units", {}).items()}
    for k, v in metrics.items():
        if isinstance(v, Mapping) and "units" in v and not prefix:
            out.update(_units(v, f"{k}."))
    return out


def _base_row(run: SweepRun) -> dict[str, Any]:
    # ``_grid``: the grid columns (not a table column: a re-run with another plan relabels the row)
    return {"run_id": run.run_id, "index": run.index, "case": run.case, "seed": run.seed,
            "overrides": "; ".join(run.overrides), **dict(run.point), "_grid": [k for k, _ in run.point]}


def failed_row(run: SweepRun, reason: str, wall: float = float("nan")) -> dict[str, Any]:
    """The row of a run that did not finish (its reason, one line)."""
    return {**_base_row(run), "status": "failed", "error": reason.splitlines()[0][:500] if reason else "failed",
            "wall_time": wall, "cpu_time": float("nan"), "worker": "", "warnings": ""}


def run_one(run: SweepRun) -> dict[str, Any]:
    """Run one sweep run and return its row (never raises for a failing run: the row says why).

    Parameters
    ----------
    run : SweepRun

    Returns
    -------
    dict
        The identifying columns (:data:`ID_COLUMNS`, the grid keys), the run's scalar metrics
        (nested ones as ``label.key``; ``target.KEY`` pass/fail), and ``units`` (metric -> unit).
    """
    from ..examples.registry import run_example
    from ..simulation import wall_time_limit

    t0, c0 = time.perf_counter(), time.thread_time()
    worker = f"{socket.gethostname()}:{os.getpid()}"
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            with wall_time_limit(run.timeout):
                out = run_example(run.scenario, out=run.save_dir, plot=run.plot, force=True, overrides=run.overrides)
        except Exception as exc:  # a run that breaks down is a result, not the sweep's end
            notes = " ".join(getattr(exc, "__notes__", []))
            text = str(exc.args[0]) if isinstance(exc, KeyError) and exc.args else str(exc)
            row = failed_row(run, f"{type(exc).__name__}: {text.strip()}" + (f" ({notes})" if notes else ""),
                             time.perf_counter() - t0)
            row["worker"], row["cpu_time"] = worker, time.thread_time() - c0
            return row
    kinds = sorted({w.category.__name__ for w in caught})
    return {**_base_row(run), "status": "ok", "error": "", "wall_time": time.perf_counter() - t0,
            "cpu_time": time.thread_time() - c0, "worker": worker,
            "warnings": f"{len(caught)} ({', '.join(kinds)}): {str(caught[0].message)[:200]}" if caught else "",
            **_scalars(out.metrics), "units": _units(out.metrics)}


# -- executors ---------------------------------------------------------------------------------
def execute(runs: Sequence[SweepRun], on_row: Callable[[dict], None], *, scheduler: str | None = None,
            workers: int | None = None, progress: bool = False, description: str = "sweep") -> dict[str, Any]:
    """Run ``runs`` and hand each row to ``on_row`` as it arrives (in completion order).

    Parameters
    ----------
    runs : sequence of SweepRun
    on_row : callable
        Called in this process with each row.
    scheduler : str, optional
        ``"local"`` (default: a ``dask.distributed`` LocalCluster of ``workers`` processes, one
        thread each), ``"serial"`` (a plain loop here, no Dask), or a scheduler address
        (``tcp://HOST:PORT``) of a running cluster.
    workers : int, optional
        Worker processes of the local cluster (default: one per core).
    progress : bool
        A progress bar (runs done, failures) on stderr.
    description : str
        The progress bar's label.

    Returns
    -------
    dict
        ``executor`` (what ran it), ``workers``, ``startup_s`` (cluster start), ``wall_s``.
    """
    from tqdm.auto import tqdm

    scheduler = _check_scheduler(scheduler)
    _check_workers(workers)
    t0 = time.perf_counter()
    bar = tqdm(total=len(runs), desc=description, unit="run", disable=not progress, file=sys.stderr,
               mininterval=0.5 if sys.stderr.isatty() else 10.0)
    failed = 0

    def take(row):
        nonlocal failed
        failed += row["status"] != "ok"
        on_row(row)
        bar.update(1)
        bar.set_postfix(failed=failed, refresh=False)

    try:
        if scheduler == "serial":
            info = {"executor": "serial (this process)", "workers": 1, "startup_s": 0.0}
            for r in runs:
                take(run_one(r))
        else:
            info = _execute_dask(runs, take, scheduler, workers)
    finally:
        bar.close()
    info["wall_s"] = time.perf_counter() - t0
    return info


def _check_workers(workers) -> None:
    if workers is not None and (isinstance(workers, bool) or int(workers) != workers or workers < 1):
        raise SweepError(f"--workers must be a positive integer (worker processes of the local cluster), got "
                         f"{workers!r}")


def _check_scheduler(scheduler: str | None) -> str:
    scheduler = scheduler or "local"
    if scheduler not in SCHEDULERS and not str(scheduler).startswith(("tcp://", "tls://", "ws://", "wss://",
                                                                       "inproc://", "ucx://")):
        raise SweepError(f"scheduler must be 'local', 'serial' or an address such as tcp://HOST:8786, got "
                         f"{scheduler!r}")
    return scheduler


def _execute_dask(runs, take, scheduler, workers) -> dict[str, Any]:
    try:
        import logging

        from distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise _missing("a sweep on Dask (scheduler 'local' or an address; 'serial' runs without it)") from None
    t0 = time.perf_counter()
    cluster = None
    if scheduler == "local":
        import dask

        n = int(workers) if workers is not None else (os.cpu_count() or 1)
        # the workers' statistical profiler (a stack sample every 10 ms) slowed the runs' Python by
        # up to a third: off for the local cluster (for workers of your own: docs/sweeps.md)
        try:
            with dask.config.set({"distributed.worker.profile.enabled": False}):
                cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0",
                                       silence_logs=logging.ERROR)
        except RuntimeError as exc:
            if "bootstrapping" in str(exc) or "Nanny failed to start" in str(exc):
                raise SweepError("the local cluster's worker processes could not start: a script that calls sweep() "
                                 "must do so under `if __name__ == \"__main__\":` (worker processes re-import it)") \
                    from None
            raise
        client = Client(cluster)
        what = f"dask LocalCluster ({n} worker processes)"
    else:
        try:
            client = Client(scheduler, timeout="20s")
        except OSError as exc:
            raise SweepError(f"cannot reach the Dask scheduler at {scheduler} ({exc}); start one with `dask "
                             f"scheduler` and workers with `dask worker {scheduler}`") from None
        try:
            client.wait_for_workers(1, timeout=60)
        except TimeoutError:
            client.close()
            raise SweepError(f"the Dask scheduler at {scheduler} has no workers after 60 s; start some with `dask "
                             f"worker {scheduler}`") from None
        n = len(client.scheduler_info().get("workers", {}))
        what = f"dask scheduler {scheduler} ({n} workers)"
    startup = time.perf_counter() - t0
    futures = {}
    token = uuid.uuid4().hex[:8]  # two sweeps of the same runs on one scheduler keep apart
    try:
        for r in runs:
            futures[client.submit(run_one, r, key=f"conmech-run-{r.run_id}-{token}", pure=False, retries=0)] = r
        for fut in as_completed(list(futures)):
            r = futures.pop(fut)
            try:
                row = fut.result()
            except Exception as exc:  # the worker died (a crash in compiled code, memory): a failed run
                row = failed_row(r, f"worker lost: {type(exc).__name__}: {exc}")
            take(row)
    finally:
        if futures:
            client.cancel(list(futures))
        client.close()
        if cluster is not None:
            cluster.close()
    return {"executor": what, "workers": n, "startup_s": startup}


# -- the results table -------------------------------------------------------------------------
def read_rows(path: str | Path) -> list[dict]:
    """The rows of a sweep folder's ``rows.jsonl`` (the last row of each run id wins).

    Parameters
    ----------
    path : path
        The ``rows.jsonl`` file; a missing file has no rows, a line cut short by a crash is skipped
        (that run runs again).

    Returns
    -------
    list of dict
        One row per run id, in the order the runs first finished.
    """
    path = Path(path)
    rows: dict[str, dict] = {}
    if path.is_file():
        for line in path.read_text().splitlines():
            if line.strip():
                try:
                    row = json.loads(line)
                except json.JSONDecodeError:  # a line cut short by a crash: that run runs again
                    continue
                rows[row["run_id"]] = row
    return list(rows.values())


@dataclass
class SweepResult:
    """What a sweep produced.

    Attributes
    ----------
    plan : SweepPlan
    rows : list of dict
        One per run of the plan, in plan order (runs finished before and skipped included).
    units : dict
        Metric -> unit.
    out : Path or None
        The folder written.
    info : dict
        ``executor``, ``workers``, ``startup_s``, ``wall_s``, ``skipped`` (runs already done).
    files : list of str
        The files written into ``out``.
    """

    plan: SweepPlan
    rows: list[dict]
    units: dict[str, str]
    out: Path | None
    info: dict
    files: list[str] = field(default_factory=list)

    @property
    def failed(self) -> list[dict]:
        """The rows of the runs that failed."""
        return [r for r in self.rows if r.get("status") != "ok"]

    def table(self):
        """The rows as a :class:`pandas.DataFrame` (needs the 'sweep' extra)."""
        try:
            import pandas as pd
        except ImportError:
            raise _missing("the results table") from None
        cols = list(ID_COLUMNS[:4]) + [p for p in self.plan.parameters if p != "case"] + list(ID_COLUMNS[4:])
        df = pd.DataFrame([{k: v for k, v in r.items() if k not in ("units", "_grid")} for r in self.rows])
        rest = [c for c in df.columns if c not in cols]
        return df[[c for c in cols if c in df.columns] + rest]

    def headline(self) -> list[str]:
        """The headline metrics: the plan's, else the targets', else the standard errors."""
        from ..examples.base import HEADLINE

        have = {k for r in self.rows if r.get("status") == "ok" for k in r}
        if self.plan.metrics:
            return [m for m in self.plan.metrics if m in have] or list(self.plan.metrics)
        targets = sorted({k[len("target."):] for k in have if k.startswith("target.")})
        if targets:
            return [t for t in targets if t in have]
        return [k for k in HEADLINE if k in have and k not in ("simulated_time", "wall_time_total")]

    def summary(self) -> list[str]:
        """Lines for the terminal: counts, where the table is, each headline metric's range, and
        the failures' reasons."""
        import numpy as np

        n, bad = len(self.rows), self.failed
        lines = [f"{n - len(bad)} of {n} runs completed, {len(bad)} failed"
                 + (f" ({self.info.get('skipped', 0)} finished before, skipped)" if self.info.get("skipped") else "")
                 + f"; {self.info.get('executor', '')}, {self.info.get('wall_s', 0.0):.1f} s"]
        for m in self.headline():
            vals = np.array([r[m] for r in self.rows if r.get("status") == "ok" and isinstance(r.get(m), (int, float))
                             and not isinstance(r.get(m), bool)], float)
            fin = vals[np.isfinite(vals)]
            unit = self.units.get(m, "")
            unit = f" {unit}" if unit and unit != "-" else ""
            odd = f" ({vals.size - fin.size} not finite)" if fin.size < vals.size else ""
            if fin.size:
                lines.append(f"  {m:44s} min {fin.min():.4g}  median {np.median(fin):.4g}  max {fin.max():.4g}"
                             f"{unit}{odd}")
            elif vals.size:
                lines.append(f"  {m:44s} no finite value{odd}")
        from .figures import failure_groups

        for same in failure_groups(bad)[:5]:
            lines.append(f"  failed x{len(same)}: {same[0][:160]}")
        return lines


def _check_out(out: Path, force: bool) -> None:
    if out.exists() and not out.is_dir():
        raise SweepError(f"--out {str(out)!r} is a file, not a folder; choose a folder path")
    if out.is_dir() and any(out.iterdir()) and not (out / "sweep.json").is_file() and not force:
        raise SweepError(f"--out {str(out)!r} holds files but no sweep.json (it is not a sweep's folder); choose a "
                         f"new folder or pass --force")
    try:
        out.mkdir(parents=True, exist_ok=True)
        (out / ".conmech-write-test").write_text("")
        (out / ".conmech-write-test").unlink()
    except OSError as exc:
        raise SweepError(f"--out {str(out)!r} cannot be written ({exc.strerror or exc}); choose a writable folder") \
            from None


def sweep(
    scenario: str | Scenario,
    grid: Iterable[str | Axis] = (),
    *,
    out: str | Path | None = None,
    cases: Sequence[tuple[str, Sequence[str]]] | None = None,
    seeds: int | None = None,
    seed_start: int | None = None,
    overrides: Sequence[str] = (),
    duration: float | None = None,
    metrics: Sequence[str] | None = None,
    scheduler: str | None = None,
    workers: int | None = None,
    save_runs: bool = False,
    plot: bool = True,
    retry_failed: bool = False,
    force: bool = False,
    progress: bool = False,
    timeout: float | None = None,
) -> SweepResult:
    """Run a sweep: every combination of cases, grid values and seeds, each a full run.

    Parameters
    ----------
    scenario, grid, cases, seeds, seed_start, overrides, duration, metrics
        The sweep (see :func:`plan`).
    out : path, optional
        The folder: ``rows.jsonl`` (a row per finished run, appended as runs finish),
        ``table.csv`` and ``table.parquet`` (rewritten as rows arrive and at the end),
        ``summary.md`` (each point's metrics over its seeds), ``sweep.json`` (the plan and the
        executor), ``scenario.toml`` (the base scenario), the figures, and with ``save_runs``
        each run's own folder under ``runs/``. A sweep re-run into it skips the runs already
        finished.
    scheduler : str, optional
        ``"local"`` (default), ``"serial"`` or a Dask scheduler address (:func:`execute`).
    workers : int, optional
        Local cluster size (default one per core).
    save_runs : bool
        Keep each run's metrics, timeseries and (with ``plot``) figures in ``out/runs/RUN_ID``.
    plot : bool
        Draw the summary figures (and the saved runs' figures).
    retry_failed : bool
        Run again the runs that failed before (default: a failed run counts as finished).
    force : bool
        Write into a folder that holds files but is not a sweep's.
    progress : bool
        Show a progress bar.
    timeout : float, optional
        Each run's wall-clock budget [s] (see :func:`plan`); a run past it is a failed row.

    Returns
    -------
    SweepResult

    Examples
    --------
    >>> res = sweep("ellipse", ["controller.kp=25,100"], duration=0.2, scheduler="serial", plot=False)
    >>> [(r["controller.kp"], r["status"]) for r in res.rows]
    [(25, 'ok'), (100, 'ok')]
    """
    _check_scheduler(scheduler)
    _check_workers(workers)
    out = Path(out) if out is not None else None
    p = plan(scenario, grid, cases=cases, seeds=seeds, seed_start=seed_start, overrides=overrides,
             duration=duration, metrics=metrics, save_dir=(out / "runs") if out is not None and save_runs else None,
             plot=plot, timeout=timeout)  # every bad input fails here, before anything is written
    if out is not None:
        _check_out(out, force)
    done: dict[str, dict] = {}
    if out is not None:
        mine = {r.run_id: r for r in p.runs}
        for old in read_rows(out / "rows.jsonl"):
            run = mine.get(old["run_id"])
            if run is not None and (old.get("status") == "ok" or not retry_failed):
                # the stored results, labelled as this plan labels the run (its case, its grid columns)
                stale = set(ID_COLUMNS[:5]) | set(old.get("_grid", ())) | {a.key for a in p.axes}
                keep = {k: v for k, v in old.items() if k not in stale}
                done[run.run_id] = {**_base_row(run), **keep}
    todo = [r for r in p.runs if r.run_id not in done]
    rows = dict(done)
    writer = _Writer(out, p) if out is not None else None
    if writer is not None:
        writer.start()

    def on_row(row):
        rows[row["run_id"]] = row
        if writer is not None:
            writer.add(row, rows)

    info = {"executor": "nothing to run", "workers": 0, "startup_s": 0.0, "wall_s": 0.0}
    try:
        if todo:
            info = execute(todo, on_row, scheduler=scheduler, workers=workers, progress=progress,
                           description=p.scenario.name)
    finally:
        info["skipped"] = len(done)
        ordered = [rows[r.run_id] for r in p.runs if r.run_id in rows]
        units = {}
        for r in ordered:
            units.update(r.get("units", {}))
        result = SweepResult(p, ordered, units, out, info)
        if writer is not None:
            result.files = writer.finish(result, plot=plot and len(ordered) == len(p.runs))
    have = {k for r in result.rows if r.get("status") == "ok" for k in r}
    missing = [m for m in p.metrics if m not in have]
    if missing and any(r.get("status") == "ok" for r in result.rows):
        numeric = sorted(k for k in have if k not in ID_COLUMNS and k not in ("units", "_grid")
                         and not k.startswith("target."))
        warnings.warn(f"no run reported the metric(s) {', '.join(missing)}; the runs' metrics: {', '.join(numeric)}",
                      UserWarning, stacklevel=2)
    return result


class _Writer:
    """Streams the rows of a sweep into its folder."""

    def __init__(self, out: Path, p: SweepPlan, every_s: float = 15.0):
        self.out, self.plan, self.every_s, self.last = out, p, every_s, 0.0

    def start(self) -> None:
        self.out.mkdir(parents=True, exist_ok=True)
        (self.out / "scenario.toml").write_text(self.plan.scenario.portable_toml())
        self._manifest({})

    def _manifest(self, info: dict) -> None:
        from .. import __version__

        data = {"conmech": __version__, "python": sys.version.split()[0], **self.plan.describe(), "executor": info}
        (self.out / "sweep.json").write_text(json.dumps(data, indent=2, default=str) + "\n")

    def add(self, row: dict, rows: Mapping[str, dict]) -> None:
        with open(self.out / "rows.jsonl", "a") as f:  # the record a re-run reads: written first
            f.write(json.dumps(_json_safe(row), default=_json_default, allow_nan=False) + "\n")
        if time.perf_counter() - self.last > self.every_s:
            self._tables([rows[r.run_id] for r in self.plan.runs if r.run_id in rows])

    def _tables(self, rows: list[dict]) -> list[str]:
        """Rewrite table.csv and table.parquet; a failure warns (once) and the sweep goes on."""
        self.last = time.perf_counter()
        files = []
        try:
            df = SweepResult(self.plan, rows, {}, self.out, {}).table()
            df.to_csv(self.out / "table.csv", index=False)
            files.append("table.csv")
            mixed = [c for c in df.columns if df[c].dtype == object and len({type(v) for v in df[c].dropna()}) > 1]
            df = df.astype({c: str for c in mixed})  # one type per Parquet column
            df.to_parquet(self.out / "table.parquet", index=False)
            files.append("table.parquet")
        except Exception as exc:  # a full disk or a missing engine must not stop the runs
            if not getattr(self, "warned", False):
                self.warned = True
                warnings.warn(f"could not write the tables into {self.out} ({type(exc).__name__}: {exc}); rows.jsonl "
                              f"keeps every row", UserWarning, stacklevel=2)
        return files

    def finish(self, result: SweepResult, plot: bool) -> list[str]:
        files = ["rows.jsonl", "scenario.toml", "sweep.json"]
        self._manifest(result.info)
        if result.rows:
            files += self._tables(result.rows)
            from .figures import summary_table, write_figures

            try:  # the rows are safe in rows.jsonl: a figure that fails must not hide the sweep's outcome
                (self.out / "summary.md").write_text(summary_table(result) + "\n")
                files.append("summary.md")
                if plot:
                    files += [p.name for p in write_figures(result, self.out)]
            except Exception as exc:
                warnings.warn(f"could not write the summary or the figures ({type(exc).__name__}: {exc}); re-run the "
                              f"sweep into {self.out} to redraw them", UserWarning, stacklevel=2)
        return files


def _json_safe(x):
    """NaN and infinities as null (standard JSON)."""
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, Mapping):
        return {k: _json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_json_safe(v) for v in x]
    return x


def _json_default(x):
    try:
        import numpy as np

        if isinstance(x, np.generic):
            return x.item()
        if isinstance(x, np.ndarray):
            return x.tolist()
    except ImportError:  # pragma: no cover
        pass
    return str(x)
