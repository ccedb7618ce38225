"""Declarations of the example registry: what an example is and how it registers itself.

Each example module calls :func:`register` at import; :mod:`conmech.examples.registry` imports
the modules and runs them (so this module imports none of them).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..control.analysis import linear_error_response
from ..simulation.result import SimulationResult

__all__ = ["Example", "ExampleOutput", "register", "EXAMPLES", "declare", "COMMON_UNITS", "HEADLINE",
           "eq22_deviation", "qdd_agreement", "BASELINES", "baseline_kinds", "controller_table"]

#: Units of the figures every run's metrics have ("-": dimensionless).
COMMON_UNITS = {"simulated_time": "s", "wall_time": "s", "wall_time_total": "s", "control_period": "s",
                "real_time_factor": "-", "samples": "-", "steps": "-", "substeps": "-",
                "energy_drift_relative": "-", "energy_initial": "J"}

_ERRORS = ("final", "rms_last_half", "max")

#: The figures a run's summary leads with (``conmech run``; a sweep's default columns beside the
#: example's targets).
HEADLINE = ("simulated_time", "wall_time_total", "real_time_factor", "constraint_violation_max",
            "energy_drift_relative", "position_error_final", "position_error_rms_last_half",
            "force_error_final", "force_error_rms_last_half")


#: The baseline controllers an arm example can run beside ``[controller]`` with the same gains (its
#: file's ``baseline``): ``controller.kind`` -> (label in metrics and run names, label in figures).
BASELINES = {"raibert-craig": ("raibert_craig", "Raibert-Craig"),
             "operational-space": ("operational_space", "operational space (Khatib)")}


def baseline_kinds(sc) -> list[str]:
    """The baselines of a scenario's ``baseline`` key: one of :data:`BASELINES`, ``"both"`` or
    ``"none"`` (a :class:`~conmech.scenario.ScenarioError` names the key otherwise)."""
    value = sc.get("baseline", "none")
    if value == "both":
        return list(BASELINES)
    if value == "none":
        return []
    if value not in BASELINES:
        allowed = ", ".join(repr(b) for b in (*BASELINES, "both", "none"))
        raise sc.fail("baseline", f"= {value!r}: must be one of {allowed}")
    return [value]


def controller_table(results: dict, main_label: str) -> list[dict]:
    """One row per run (``main`` labelled ``main_label``): the RMS of the chart error's norm ``|e|``
    over the whole run and over its second half (as the run's metrics), and of the force error's
    norm ``|lam - lam_d|`` likewise.

    Returns
    -------
    list of dict
        ``controller``, ``position_error_rms``, ``position_error_rms_last_half`` (the chart's units),
        ``force_error_rms``, ``force_error_rms_last_half`` (the multipliers' units).
    """
    rows = []
    for label, r in results.items():
        half = r.t >= 0.5 * r.t[-1]
        e2 = np.sum(r.signals["e"] ** 2, axis=1)
        f2 = np.sum((r.lam - r.signals["lam_d"]) ** 2, axis=1)
        rows.append({"controller": main_label if label == "main" else label,
                     "position_error_rms": float(np.sqrt(np.mean(e2))),
                     "position_error_rms_last_half": float(np.sqrt(np.mean(e2[half]))),
                     "force_error_rms": float(np.sqrt(np.mean(f2))),
                     "force_error_rms_last_half": float(np.sqrt(np.mean(f2[half])))})
    return rows


def declare(metrics: dict[str, Any], *, constraint: str, position: str | None = None, force: str | None = None,
            velocity: str | None = None, extra: dict[str, str] | None = None,
            targets: dict[str, tuple[str, float]] | None = None) -> dict[str, Any]:
    """Add a ``units`` map and the example's ``targets`` with pass/fail to ``metrics`` (in place).

    Parameters
    ----------
    metrics : dict
        A run's metrics (``SimulationResult.metrics()`` plus the example's own).
    constraint : str
        The unit of the holonomic residual ``H`` (``constraint_violation_*``); ``A v`` gets it per s.
    position, force, velocity : str, optional
        Units of the position error (the chart's coordinates), of the multipliers ``lambda``
        (force error) and of the velocity error.
    extra : dict, optional
        Units of the example's own figures.
    targets : dict, optional
        ``{key: (op, bound)}`` with ``op`` one of ``"<="``, ``">="``: each becomes
        ``metrics["targets"][key] = {"target": "<= 1e-10", "value": v, "unit": u, "pass": bool}``;
        ``metrics["targets_passed"]`` counts them.
    """
    units = dict(COMMON_UNITS)
    units.update({"constraint_violation_max": constraint, "constraint_violation_final": constraint,
                  "velocity_violation_max": f"{constraint}/s", "velocity_violation_final": f"{constraint}/s"})
    for kind, unit in (("position_error", position), ("force_error", force), ("internal_force_error", force),
                       ("velocity_error", velocity)):
        if unit is not None:
            units.update({f"{kind}_{s}": unit for s in _ERRORS})
    units.update(extra or {})
    metrics["units"] = {k: u for k, u in units.items() if k in metrics}
    if targets:
        judged = {}
        for key, (op, bound) in targets.items():
            if op not in ("<=", ">="):
                raise ValueError(f"target op must be '<=' or '>=', got {op!r}")
            value = metrics.get(key)
            ok = value is not None and (value <= bound if op == "<=" else value >= bound)
            judged[key] = {"target": f"{op} {bound:g}", "value": value, "unit": units.get(key, ""), "pass": bool(ok)}
        metrics["targets"] = judged
        metrics["targets_passed"] = f"{sum(t['pass'] for t in judged.values())} of {len(judged)}"
    return metrics


def eq22_deviation(sc, res) -> tuple[float, float]:
    """How far a run's chart error is from the linear dynamics ``e'' + K_v e' + K_p e = 0``
    (eq. 22) started at its own ``e(0)``, ``e'(0)``, with the gains of ``sc``'s ``[controller]``.

    Returns
    -------
    max_deviation : float
        ``max |e - e_eq22|`` over the run (the chart's units).
    relative : float
        That over ``max |e(0)|``.
    """
    e, ed = res.signals["e"], res.signals["edot"]
    e_an, _ = linear_error_response(sc["controller.kp"], sc["controller.kv"], e[0], ed[0], res.t)
    dev = float(np.abs(e - e_an).max())
    return dev, dev / max(float(np.abs(e[0]).max()), 1e-300)


def rms_after(t, x, t0: float) -> float:
    """RMS over the samples with ``t >= t0`` of the norms of the rows of ``x`` (N, d)."""
    sel = np.asarray(t) >= t0
    return float(np.sqrt(np.mean(np.sum(np.asarray(x)[sel] ** 2, axis=1))))


def main_and_mujoco_runs(sc, progress: bool = False) -> tuple[Any, Any, Any, dict[str, SimulationResult]]:
    """An MJCF model's scenario run on its own plant (``main``) and, the same controller, on MuJoCo
    (``mujoco``, ``plant.kind = mujoco``): ``(built scenario, the MuJoCo scenario and its build,
    runs)``."""
    from ..scenario.build import build, simulate_scenario

    b = build(sc)
    runs = {"main": simulate_scenario(sc, b, progress=progress)}
    mj_sc = sc.with_overrides(["plant.kind=mujoco"])
    mj = build(mj_sc)
    runs["mujoco"] = simulate_scenario(mj_sc, mj, progress=progress, description=f"{sc.name} (MuJoCo)")
    return b, mj_sc, mj, runs


def mass_error_runs(sc, mj_sc, parameter: str, default: float, scales: dict[str, float],
                    progress: bool = False) -> dict[str, SimulationResult]:
    """The runs of ``mj_sc`` (an MJCF model's MuJoCo scenario) with the object's mass
    ``system.parameters.<parameter>`` (``default`` when the file omits it) times each of ``scales``
    in the plant only (``mismatch.plant_parameters``): label -> result."""
    from ..scenario import builtin, shipped_keys
    from ..scenario.build import simulate_scenario

    allowed = {**shipped_keys(builtin(sc["example"]).to_dict()), "mismatch.plant_parameters": "table"}
    mass = float(sc.table("system.parameters").get(parameter, default))
    out = {}
    for label, scale in scales.items():
        s = mj_sc.with_overrides([f"mismatch.plant_parameters={{ {parameter} = {mass * scale!r} }}"], allowed=allowed)
        out[label] = simulate_scenario(s, progress=progress, description=f"{sc.name} ({label})")
    return out


def qdd_agreement(model, plant, res, samples: int = 10) -> float:
    """Largest ``|qacc_MuJoCo - qdd_conmech| / max |qdd_conmech|`` over ``samples`` states of ``res``
    (under the torques applied there): MuJoCo's constrained accelerations of every joint, passive
    ones included, against conmech's eq. 4."""
    worst = 0.0
    for i in np.linspace(0, res.t.shape[0] - 1, samples).astype(int):
        q, v, tau = res.q[i], res.v[i], res.tau[i]
        qdd = model.forward_dynamics(q, v, tau).qdd
        worst = max(worst, float(np.abs(plant.acceleration(q, v, tau) - qdd).max() / np.abs(qdd).max()))
    return worst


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
    scene : callable, optional
        ``scene() -> conmech.viewer.Scene``: the 3-D replay of the main run
        (``conmech run NAME --viewer`` writes it as ``replay.html``).
    """

    results: dict[str, SimulationResult]
    metrics: dict[str, Any]
    scene: Callable[[], Any] | None = None


@dataclass(frozen=True)
class Example:
    """A registered example: ``run(scenario, progress) -> ExampleOutput`` reads its settings from
    its shipped scenario file (:func:`conmech.scenario.builtin`), possibly overridden."""

    name: str
    summary: str
    run: Callable[..., ExampleOutput]
    reference: str = ""
    tags: tuple[str, ...] = field(default_factory=tuple)
    replot: Callable[[dict[str, SimulationResult], dict[str, Any], Path], list[Path]] | None = None


EXAMPLES: dict[str, Example] = {}


def register(name: str, summary: str, reference: str = "", replot=None):
    """Decorator registering ``run(scenario, progress) -> ExampleOutput`` under ``name`` (the
    scenario is the example's shipped file ``conmech/scenario/files/NAME.toml`` or a user's file
    naming the example, validated, with overrides; the duration is ``scenario["duration"]``);
    ``replot(runs, metrics, out_dir) -> list of Path`` draws the figures from the saved runs
    alone: what :func:`~conmech.examples.registry.run_example` draws after a run and
    ``conmech report DIR`` redraws from the saved files."""

    def deco(fn):
        if name in EXAMPLES:
            raise ValueError(f"example {name!r} is already registered")
        EXAMPLES[name] = Example(name, summary, fn, reference, replot=replot)
        return fn

    return deco
