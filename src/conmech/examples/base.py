"""Declarations of the example registry: what an example is and how it registers itself.

Each example module calls :func:`register` at import; :mod:`conmech.examples.registry` imports
the modules and runs them (so this module imports none of them).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..simulation.result import SimulationResult

__all__ = ["Example", "ExampleOutput", "register", "EXAMPLES"]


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
    scene : callable, optional
        ``scene() -> conmech.viewer.Scene``: the 3-D replay of the main run
        (``conmech run NAME --viewer`` writes it as ``replay.html``).
    """

    results: dict[str, SimulationResult]
    metrics: dict[str, Any]
    plot: Callable[[Path], list[Path]] | None = None
    scene: Callable[[], Any] | None = None


@dataclass(frozen=True)
class Example:
    """A registered example."""

    name: str
    summary: str
    run: Callable[..., ExampleOutput]
    default_duration: float
    reference: str = ""
    tags: tuple[str, ...] = field(default_factory=tuple)
    replot: Callable[[dict[str, SimulationResult], dict[str, Any], Path], list[Path]] | None = None


EXAMPLES: dict[str, Example] = {}


def register(name: str, summary: str, default_duration: float, reference: str = "", replot=None):
    """Decorator registering ``run(duration, progress) -> ExampleOutput`` under ``name``;
    ``replot(runs, metrics, out_dir) -> list of Path`` draws the figures from the saved runs
    alone (what ``conmech report DIR`` calls; the run's ``plot`` should be the same drawing)."""

    def deco(fn):
        if name in EXAMPLES:
            raise ValueError(f"example {name!r} is already registered")
        EXAMPLES[name] = Example(name, summary, fn, default_duration, reference, replot=replot)
        return fn

    return deco
