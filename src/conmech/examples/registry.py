"""A small registry of runnable examples (the paper's examples and their extensions).

Each example is a function ``run(duration, progress) -> ExampleOutput`` registered under
a name with :func:`register`; :func:`run_example` runs one and writes
``metrics.json``, ``timeseries.csv`` (and one CSV per extra run) and PNG figures.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..simulation.result import SimulationResult

__all__ = ["Example", "ExampleOutput", "register", "get", "names", "run_example", "EXAMPLES"]


@dataclass(frozen=True)
class ExampleOutput:
    """What an example run produces.

    Attributes
    ----------
    results : dict of str -> SimulationResult
        The runs; the first is the main one (written as ``timeseries.csv``), the others
        as ``timeseries_<label>.csv``.
    metrics : dict
        JSON-serializable summary (settings stated as the paper's or ours).
    plot : callable, optional
        ``plot(out_dir) -> list of Path`` writing the figures.
    """

    results: dict[str, SimulationResult]
    metrics: dict[str, Any]
    plot: Callable[[Path], list[Path]] | None = None


@dataclass(frozen=True)
class Example:
    """A registered example."""

    name: str
    summary: str
    run: Callable[..., ExampleOutput]
    default_duration: float
    reference: str = ""
    tags: tuple[str, ...] = field(default_factory=tuple)


EXAMPLES: dict[str, Example] = {}


def register(name: str, summary: str, default_duration: float, reference: str = ""):
    """Decorator registering ``run(duration, progress) -> ExampleOutput`` under ``name``."""

    def deco(fn):
        if name in EXAMPLES:
            raise ValueError(f"example {name!r} is already registered")
        EXAMPLES[name] = Example(name, summary, fn, default_duration, reference)
        return fn

    return deco


def names() -> list[str]:
    """Registered example names, in registration order."""
    _load()
    return list(EXAMPLES)


def get(name: str) -> Example:
    """The example called ``name``; ``KeyError`` lists the known ones."""
    _load()
    try:
        return EXAMPLES[name]
    except KeyError:
        raise KeyError(f"unknown example {name!r}; known: {', '.join(EXAMPLES)}") from None


def _load():
    # importing the modules registers their examples
    from . import closed_chains, ellipse, sphere, spherical_pendulum  # noqa: F401

    try:  # needs the 'pinocchio' extra
        import pinocchio  # noqa: F401
    except ImportError:
        return
    from . import ur5_sphere  # noqa: F401

    try:  # needs the 'mujoco' extra as well
        import mujoco  # noqa: F401
    except ImportError:
        return
    from . import ur5_sphere_mujoco  # noqa: F401


def _jsonable(x):
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    if isinstance(x, (np.floating, np.integer, np.bool_)):
        return x.item()
    return x


def run_example(
    name: str,
    out: str | Path | None = None,
    duration: float | None = None,
    plot: bool = True,
    progress: bool = False,
) -> ExampleOutput:
    """Run example ``name``; with ``out``, write metrics, CSV and (unless ``plot=False``) figures.

    Parameters
    ----------
    name : str
        A registered example (see :func:`names`).
    out : path, optional
        Output folder (created).
    duration : float, optional
        Simulated time [s]; the example's default when omitted.
    """
    ex = get(name)
    if duration is not None and not (duration > 0 and np.isfinite(duration)):
        raise ValueError(f"duration must be a positive number of seconds, got {duration}")
    wall0 = time.perf_counter()
    output = ex.run(duration=duration if duration is not None else ex.default_duration, progress=progress)
    wall = time.perf_counter() - wall0
    metrics = dict(output.metrics)
    metrics.setdefault("example", name)
    metrics["wall_time_total"] = wall
    output = ExampleOutput(output.results, metrics, output.plot)
    if out is not None:
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        files = []
        for i, (label, res) in enumerate(output.results.items()):
            fname = "timeseries.csv" if i == 0 else f"timeseries_{label}.csv"
            files.append(str(res.to_csv(out / fname).name))
        if plot and output.plot is not None:
            import matplotlib

            matplotlib.use("Agg")
            files += [str(p.name) for p in output.plot(out)]
        metrics["files"] = files + ["metrics.json"]
        (out / "metrics.json").write_text(json.dumps(_jsonable(metrics), indent=2, sort_keys=True) + "\n")
    return output
