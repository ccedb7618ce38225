"""A small registry of runnable examples (the paper's examples and their extensions).

Each example is a function ``run(duration, progress) -> ExampleOutput`` registered under
a name with :func:`register`; :func:`run_example` runs one and writes
``metrics.json``, ``timeseries.csv`` (and one CSV per extra run) and the PNG figures its
registered ``replot`` draws.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from ..simulation import projecting_initial_states
from ..simulation.result import SimulationResult, jsonable
from .base import EXAMPLES, Example, ExampleOutput, register

__all__ = ["Example", "ExampleOutput", "register", "get", "names", "run_example", "EXAMPLES", "OPTIONAL",
           "MissingExtraError", "missing_extra", "check_output_dir", "report"]


#: Examples that need an optional extra: name -> (the pip extra, the modules it provides).
OPTIONAL: dict[str, tuple[str, tuple[str, ...]]] = {
    "ur5-sphere": ("pinocchio", ("pinocchio",)),
    "ur5-plane-wipe": ("pinocchio", ("pinocchio",)),
    "ur5-sphere-mujoco": ("mujoco", ("pinocchio", "mujoco")),
    "panda-cylinder": ("mujoco", ("pinocchio", "mujoco")),
    "delta-robot": ("mujoco", ("pinocchio", "mujoco")),
    "dual-arm-box": ("mujoco", ("pinocchio", "mujoco")),
    "three-finger-grasp": ("mujoco", ("pinocchio", "mujoco")),
}


class MissingExtraError(ImportError):
    """An example needs an optional extra that is not installed (the message says which and how)."""


def names() -> list[str]:
    """Every example name — registered ones in registration order, then those whose optional extra
    is missing (:func:`get` says how to install it)."""
    _load()
    return list(EXAMPLES) + [n for n in OPTIONAL if n not in EXAMPLES]


def missing_extra(name: str) -> str | None:
    """The install command an example still needs, or None when it can run here."""
    _load()
    if name in EXAMPLES or name not in OPTIONAL:
        return None
    return f"pip install 'conmech[{OPTIONAL[name][0]}]'"


def get(name: str) -> Example:
    """The example called ``name``.

    Raises
    ------
    MissingExtraError
        If it needs an optional extra that is not installed.
    KeyError
        If there is no such example (the message lists the known ones).
    """
    _load()
    if name in EXAMPLES:
        return EXAMPLES[name]
    if name in OPTIONAL:
        extra, modules = OPTIONAL[name]
        raise MissingExtraError(f"example {name!r} needs the {extra!r} extra ({', '.join(modules)}): "
                                f"{missing_extra(name)}")
    raise KeyError(f"unknown example {name!r}; known: {', '.join(names())}")


def _load():
    # importing the modules registers their examples
    from . import closed_chains, ellipse, sphere, spherical_pendulum, surface_rolling  # noqa: F401

    try:  # needs the 'pinocchio' extra
        import pinocchio  # noqa: F401
    except ImportError:
        return
    from . import ur5_plane, ur5_sphere  # noqa: F401

    try:  # needs the 'mujoco' extra as well
        import mujoco  # noqa: F401
    except ImportError:
        return
    from . import delta_robot, dual_arm_box, panda_cylinder, three_finger_grasp, ur5_sphere_mujoco  # noqa: F401


def check_output_dir(out: str | Path, *, force: bool = False) -> Path:
    """Validate an output folder before anything runs (nothing is lost on a bad path).

    Parameters
    ----------
    out : path
        The folder; created when missing.
    force : bool
        Accept a folder that already holds files (files this run writes are replaced; others stay).

    Raises
    ------
    FileExistsError
        If ``out`` is a file, or a non-empty folder without ``force``.
    PermissionError
        If the folder cannot be written.
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise FileExistsError(f"--out {str(out)!r} is a file, not a folder; choose a folder path")
    if out.is_dir() and any(out.iterdir()) and not force:
        raise FileExistsError(f"--out {str(out)!r} is not empty; choose a new folder or pass --force to write "
                              f"into it")
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".conmech-write-test"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise PermissionError(f"--out {str(out)!r} cannot be written ({exc.strerror or exc}); choose a writable "
                              f"folder") from None
    return out


def report(out: str | Path) -> list[Path]:
    """Redraw the figures of a run saved by :func:`run_example` (``conmech report DIR``) from its
    ``metrics.json`` and timeseries files alone; returns the figure files.

    Raises
    ------
    FileNotFoundError
        If ``out`` holds no ``metrics.json`` or a timeseries file it names.
    ValueError
        If the example cannot redraw its figures from saved runs.
    """
    out = Path(out)
    meta_path = out / "metrics.json"
    if not meta_path.is_file():
        raise FileNotFoundError(f"{str(out)!r} holds no metrics.json: give a folder written by `conmech run`")
    metrics = json.loads(meta_path.read_text())
    name = metrics.get("example")
    replot = _replot_of(name)
    if replot is None:
        raise ValueError(f"example {name!r} cannot redraw its figures from the saved files")
    runs = {}
    for label, fname in metrics.get("runs", {"main": "timeseries.csv"}).items():
        path = out / fname
        if not path.is_file():
            raise FileNotFoundError(f"{str(path)!r} is missing: metrics.json names it as the {label!r} run")
        runs[label] = SimulationResult.load(path, metrics.get("signal_shapes", {}).get(label))
    import matplotlib

    matplotlib.use("Agg")
    return list(replot(runs, metrics, out))


def run_example(
    name,
    out: str | Path | None = None,
    duration: float | None = None,
    plot: bool | None = None,
    progress: bool = False,
    force: bool = False,
    viewer: bool | None = None,
    fmt: str | None = None,
    every: int | None = None,
    project_initial: bool = False,
    overrides=(),
) -> ExampleOutput:
    """Run an example or a scenario file; with ``out``, write metrics, timeseries and figures.

    Parameters
    ----------
    name : str or Scenario
        A built-in example (see :func:`names`; its shipped scenario file is used), a ``.toml``
        scenario file, or a :class:`~conmech.scenario.Scenario`.
    out : path, optional
        Output folder (created). It also receives ``scenario.toml``: the scenario as run, with the
        overrides applied.
    duration : float, optional
        Simulated time [s] (an override of the scenario's ``duration``).
    plot : bool, optional
        Write the figures (default: the scenario's ``output.plot``, else True).
    progress : bool
        Show progress bars for long runs.
    force : bool
        Write into an output folder that already holds files (see :func:`check_output_dir`).
    viewer : bool, optional
        Also write ``replay.html``, the 3-D replay of the main run (:mod:`conmech.viewer`; needs
        the ``viewer`` extra, checked before the run). Default: ``output.viewer``, else False.
    fmt : {"csv", "npz"}, optional
        The timeseries files: CSV (one column per scalar) or NPZ (exact, with ``info``); both read
        back with :meth:`~conmech.simulation.SimulationResult.load`. Default: ``output.format``.
    every : int, optional
        Write every ``every``-th sample (and the last); the metrics and figures use every sample.
    project_initial : bool
        Project an initial state off the constraints instead of refusing it, in every
        simulation of the example (:func:`~conmech.simulation.projecting_initial_states`); the
        change is in each run's ``info["initial_projection"]``.
    overrides : sequence of str
        Dotted ``key=value`` overrides of the scenario (``conmech run NAME --set KEY=VALUE``).
    """
    from ..scenario import Scenario, resolve

    if duration is not None and not (duration > 0 and np.isfinite(duration)):
        raise ValueError(f"duration must be a positive number of seconds, got {duration}")
    over = list(overrides) + ([f"duration={float(duration)!r}"] if duration is not None else [])
    if isinstance(name, Scenario):
        sc = name.with_overrides(over) if over else name
    else:
        from ..scenario import builtin_sweep_names

        if not str(name).endswith(".toml") and str(name) not in builtin_sweep_names():
            get(name)  # an unknown name or a missing extra fails first, with its message
        sc = resolve(str(name), over)
    ex = get(sc.example) if sc.example is not None else None
    fmt = fmt if fmt is not None else sc.get("output.format", "csv")
    every = every if every is not None else sc.get("output.every", 1)
    plot = plot if plot is not None else sc.get("output.plot", True)
    viewer = viewer if viewer is not None else sc.get("output.viewer", False)
    if fmt not in ("csv", "npz"):
        raise ValueError(f"format must be 'csv' or 'npz', got {fmt!r}")
    if int(every) != every or every < 1:
        raise ValueError(f"--every must be a positive integer, got {every!r}")
    if viewer:
        from ..viewer import meshcat_geometry

        meshcat_geometry()  # a missing extra fails before the simulation
    if out is not None:
        out = check_output_dir(out, force=force)
    wall0 = time.perf_counter()
    with projecting_initial_states(project_initial or bool(sc.get("simulation.project_initial", False))):
        if ex is not None:
            output = ex.run(sc, progress=progress)
        else:
            from .generic import run_generic

            output = run_generic(sc, progress=progress)
    wall = time.perf_counter() - wall0
    metrics = dict(output.metrics)
    metrics.setdefault("example", sc.example)
    metrics["scenario"] = {"name": sc.name, "source": sc.source, "overrides": list(sc.overrides)}
    metrics["wall_time_total"] = wall
    metrics.setdefault("units", {})["wall_time_total"] = "s"
    output = ExampleOutput(output.results, metrics, output.scene)
    if out is not None:
        (out / "scenario.toml").write_text(sc.portable_toml())
        files, runs = ["scenario.toml"], {}
        for i, (label, res) in enumerate(output.results.items()):
            fname = (f"timeseries.{fmt}" if i == 0 else f"timeseries_{label}.{fmt}")
            r = res.decimate(every) if every > 1 else res
            files.append(str((r.to_csv if fmt == "csv" else r.to_npz)(out / fname).name))
            runs[label] = fname
        metrics["runs"] = runs
        metrics["signal_shapes"] = {label: res.signal_shapes() for label, res in output.results.items()}
        if every > 1:
            metrics["timeseries_every"] = int(every)
        replot = _replot_of(sc.example)
        if plot and replot is not None:
            import matplotlib

            matplotlib.use("Agg")
            files += [str(p.name) for p in replot(output.results, metrics, out)]
        if viewer:
            if output.scene is None:
                raise ValueError(f"{sc.name!r} has no 3-D replay")
            from ..viewer import write_replay

            info = write_replay(output.scene(), out / "replay.html")
            files.append(info.path.name)
            metrics["replay"] = {"file": info.path.name, "size_bytes": info.bytes, "frames": info.frames,
                                 "frames_per_second": info.fps}
        metrics["files"] = files + ["metrics.json"]
        (out / "metrics.json").write_text(json.dumps(jsonable(metrics), indent=2, sort_keys=True) + "\n")
    return output


def _replot_of(example: str | None):
    """The figure function of an example, or of the generic runner (``example`` None)."""
    if example is None:
        from .generic import replot_generic

        return replot_generic
    return get(example).replot
