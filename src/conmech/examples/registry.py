"""A small registry of runnable examples (the paper's examples and their extensions).

Each example is a function ``run(duration, progress) -> ExampleOutput`` registered under
a name with :func:`register`; :func:`run_example` runs one and writes
``metrics.json``, ``timeseries.csv`` (and one CSV per extra run) and PNG figures.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from .base import EXAMPLES, Example, ExampleOutput, register

__all__ = ["Example", "ExampleOutput", "register", "get", "names", "run_example", "EXAMPLES"]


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
