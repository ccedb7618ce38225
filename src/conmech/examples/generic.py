"""The runner of a scenario of your own (a TOML file without ``example = ...``).

:func:`run_generic` builds the scenario (:func:`conmech.scenario.build.build`), simulates it and
reports the standard metrics (:meth:`~conmech.simulation.SimulationResult.metrics`) with the units
of ``[output.units]`` and the pass/fail of ``[targets]``; :func:`replot_generic` draws the task
response, the errors, the force and the constraint residuals, and the joint torques.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from ..scenario import Scenario
from ..scenario.build import build, simulate_scenario
from .base import ExampleOutput, declare
from .plotting import figure, save, semilog_violation, wrap_periodic

__all__ = ["run_generic", "replot_generic", "parse_targets"]

_TARGET = re.compile(r"^\s*(<=|>=)\s*([-+0-9.eE]+|inf)\s*$")


def parse_targets(sc: Scenario) -> dict[str, tuple[str, float]]:
    """``[targets] metric = "<= 1e-3"`` -> ``{metric: ("<=", 1e-3)}``."""
    out = {}
    for key, text in sc.table("targets").items():
        m = _TARGET.match(str(text))
        if not m:
            raise sc.fail(f"targets.{key}", f"= {text!r}: write \"<= BOUND\" or \">= BOUND\", e.g. \"<= 1e-3\"")
        out[key] = (m.group(1), float(m.group(2)))
    return out


def run_generic(sc: Scenario, progress: bool = False) -> ExampleOutput:
    """Build, simulate and summarize a scenario of your own.

    Parameters
    ----------
    sc : Scenario
        A validated scenario without ``example``.
    progress : bool
        Show a progress bar.

    Returns
    -------
    ExampleOutput
        One run (``main``), its metrics with ``units`` and ``targets``, and the settings as run.
    """
    b = build(sc)
    res = simulate_scenario(sc, b, progress=progress)
    metrics = res.metrics()
    metrics["settings"] = sc.to_dict()
    metrics["name"] = sc.name
    if b.force_conversion:
        metrics["force_conversion"] = b.force_conversion
    units = sc.table("output.units")
    targets = parse_targets(sc)
    unknown = [k for k in targets if k not in metrics]
    if unknown:
        raise sc.fail(f"targets.{unknown[0]}", f"is not a metric of this run; metrics: "
                                               f"{', '.join(k for k, v in metrics.items() if isinstance(v, float))}")
    declare(metrics, constraint=units.get("constraint", "model units"), position=units.get("position"),
            force=units.get("force"), velocity=units.get("velocity"), targets=targets or None)
    return ExampleOutput({"main": res}, metrics)


def replot_generic(runs, metrics, out: Path) -> list[Path]:
    """The figures of a generic run: ``scenario_response.png`` (chart coordinates and reference,
    errors, force and desired force, constraint residuals) and ``scenario_torques.png``."""
    res = runs["main"]
    units = metrics.get("settings", {}).get("output", {}).get("units", {})
    pos_u, force_u = units.get("position", "chart units"), units.get("force", "multiplier units")
    con_u = units.get("constraint", "model units")
    name = metrics.get("name", "scenario")
    t = res.t
    fig, ax = figure(2, 2, figsize=(12, 7))
    sig = res.signals
    if "phi" in sig:
        phi, phi_d = wrap_periodic(sig["phi"]), wrap_periodic(sig["phi_d"]) if "phi_d" in sig else None
        for i in range(phi.shape[1]):
            line, = ax[0, 0].plot(t, phi[:, i], label=f"phi[{i}]")
            if phi_d is not None:
                ax[0, 0].plot(t, phi_d[:, i], ":", color=line.get_color(), lw=1.0)
        ax[0, 0].set_title(f"{name}: task coordinates (dotted: reference)")
        ax[0, 0].set_ylabel(f"phi [{pos_u}]")
        ax[0, 0].legend(fontsize=7)
    elif "u" in sig:
        for i in range(sig["u"].shape[1]):
            ax[0, 0].plot(t, sig["u"][:, i], label=f"u[{i}]")
        ax[0, 0].set_title(f"{name}: task velocity")
        ax[0, 0].set_ylabel(f"u [{units.get('velocity', 'model units')}]")
        ax[0, 0].legend(fontsize=7)
    else:
        for i in range(res.q.shape[1]):
            ax[0, 0].plot(t, res.q[:, i], label=f"q[{i}]")
        ax[0, 0].set_title(f"{name}: configuration")
        ax[0, 0].set_ylabel("q [model units]")
        ax[0, 0].legend(fontsize=7)
    err = sig.get("e", sig.get("e_u"))
    if err is not None:
        for i in range(err.shape[1]):
            ax[0, 1].plot(t, err[:, i], label=f"e[{i}]")
        ax[0, 1].set_title("task error (position, or velocity for a velocity task)")
        ax[0, 1].set_ylabel(f"e [{pos_u if 'e' in sig else units.get('velocity', 'model units')}]")
        ax[0, 1].legend(fontsize=7)
    else:
        ax[0, 1].plot(t, res.v, lw=0.8)
        ax[0, 1].set_title("velocity")
        ax[0, 1].set_ylabel("v [model units]")
    if res.lam is not None and res.lam.size:
        for i in range(res.lam.shape[1]):
            line, = ax[1, 0].plot(t, res.lam[:, i], label=f"lambda[{i}]")
            if "lam_d" in sig:
                ax[1, 0].plot(t, sig["lam_d"][:, i], ":", color=line.get_color(), lw=1.0)
        ax[1, 0].legend(fontsize=7)
    ax[1, 0].set_title("constraint force (dotted: desired)")
    ax[1, 0].set_ylabel(f"lambda [{force_u}]")
    semilog_violation(ax[1, 1], t, res.constraint_violation, "|H(q)|")
    semilog_violation(ax[1, 1], t, res.velocity_violation, "|A v|")
    ax[1, 1].set_title("constraint residuals")
    ax[1, 1].set_ylabel(f"|H| [{con_u}], |A v| [{con_u}/s]")
    ax[1, 1].legend(fontsize=7)
    for a in ax.ravel():
        a.set_xlabel("t [s]")
    files = [save(fig, Path(out) / "scenario_response.png")]
    if res.tau is not None and np.any(res.tau):
        fig, ax = figure(1, 1, figsize=(8, 3.5))
        for i in range(res.tau.shape[1]):
            ax[0, 0].plot(t, res.tau[:, i], label=f"tau[{i}]", lw=0.9)
        ax[0, 0].set_xlabel("t [s]")
        ax[0, 0].set_ylabel(f"tau [{units.get('torque', 'N or N m')}]")
        ax[0, 0].set_title(f"{name}: generalized forces applied")
        ax[0, 0].legend(fontsize=7, ncol=2)
        files.append(save(fig, Path(out) / "scenario_torques.png"))
    return files
