"""Example 2 — the 2-DOF Cartesian robot on the ellipse, hybrid position/force control.

Paper's values: m1 = m2 = 1 kg, x0 = 2.0 m, y0 = 1.0 m, K_p = 3, K_I = 1, start at
x = 0.5 m, y = 0.433 m (projected exactly onto the ellipse: y = sqrt(1 - x^2)/2).
The settings live in the shipped scenario files ``ellipse*.toml`` (``conmech show ellipse``),
and every metrics.json repeats them. Ours: K_v = 2 sqrt(3) (critical damping; illegible in the
paper), the position reference ``x_d(t) = 0.3 + 0.3 sin(0.8 t)`` (stays in y > 0 and
|x| < 0.6), the force reference ``lam_d(t) = 1 + 0.5 sin(2 t)`` (constraint force
``A^T lam_d`` along the ellipse normal ``(x, 4y)``), no gravity, a 1 ms control period,
RK4 with projection stabilization.

Registered runs: ``ellipse`` (paper's setting, x-chart), ``ellipse-loop`` (three full
revolutions with the angle chart), ``ellipse-mismatch`` (plant masses +20 %, sensor noise,
K_I on and off), ``ellipse-rotating`` (the ellipse turning at 0.5 rad/s: a rheonomic constraint,
Remark 2), ``ellipse-compare`` (geometric vs Raibert–Craig vs computed torque vs Khatib's
operational-space controller under linear changes of joint coordinates q' = T q).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..control.operational_space import LinearTask
from ..dynamics.chart import LinearlyTransformedChart
from ..dynamics.system import LinearlyTransformedSystem
from ..scenario import Scenario, builtin
from ..scenario.build import Built, build, make_controller, plant_inertia_of, simulate_scenario
from .base import ExampleOutput, controller_table, declare, eq22_deviation, register
from .plotting import figure, save, semilog_violation, wrap_periodic
from .scenes import ellipse_scene

X0, Y0 = 2.0, 1.0


def hybrid_scenario(*, KI_: float | None = None, T=None, chart: str = "x") -> Built:
    """The geometric controller on the ellipse, built from the shipped ``ellipse`` scenario
    (``ellipse-loop`` for ``chart="s"``); ``KI_`` overrides the force-integral gain and ``T``
    re-expresses model, plant, chart and state in ``q' = T q``."""
    scenario = builtin("ellipse" if chart == "x" else "ellipse-loop",
                       [f"controller.ki={float(KI_)!r}"] if KI_ is not None else [])
    b = build(scenario)
    return b if T is None else transformed(scenario, b, np.asarray(T, float))


def transformed(sc: Scenario, b: Built, T, kind: str | None = None) -> Built:
    """``b`` in the joint coordinates ``q' = T q``: model, plant, chart, state and the controller
    (``kind``: another law of ``[controller]``'s gains, for the comparison)."""
    model, plant = LinearlyTransformedSystem(b.model, T), LinearlyTransformedSystem(b.plant, T)
    ch = LinearlyTransformedChart(b.chart, T)
    # the operational-space law's task: the end point, x = q + (x0, y0) = T^-1 q' + (x0, y0)
    task = LinearTask(ch.Tinv, _centre(sc))
    ctrl = make_controller(sc, model, ch, None, b.reference, b.lam_d, kind, task=task,
                           plant_inertia=plant_inertia_of(plant))
    return replace(b, model=model, plant=plant, chart=ch, controller=ctrl, q0=T @ b.q0, v0=T @ b.v0)


def _fig5(res, out, name, reference_label="x_d", chart_label="x", periodic=False):
    files = []
    t = res.t
    fig, ax = figure(1, 2, figsize=(11, 3.6))
    period = "all" if periodic else None
    unit = "rad" if periodic else "m"  # the angle chart s, or the paper's x-chart
    ax[0, 0].plot(t, wrap_periodic(res.signals["phi"], period)[:, 0], label=chart_label)
    ax[0, 0].plot(t, wrap_periodic(res.signals["phi_d"], period)[:, 0], "--", label=reference_label)
    ax[0, 0].set_xlabel("t [s]")
    ax[0, 0].set_ylabel(f"{chart_label} [{unit}]")
    ax[0, 0].set_title("position response")
    ax[0, 0].legend()
    ax[0, 1].plot(t, res.lam[:, 0], label="lambda")
    ax[0, 1].plot(t, res.signals["lam_d"][:, 0], "--", label="lambda_d")
    ax[0, 1].set_xlabel("t [s]")
    ax[0, 1].set_ylabel("lambda [N/m]")
    ax[0, 1].set_title("force response")
    ax[0, 1].legend()
    files.append(save(fig, out / f"{name}_fig5_responses.png"))
    fig, ax = figure(1, 3, figsize=(14, 3.4))
    ax[0, 0].plot(t, res.signals["e"][:, 0], label=f"e [{unit}]")
    ax[0, 0].plot(t, res.signals["edot"][:, 0], label=f"edot [{unit}/s]")
    ax[0, 0].set_title("position error")
    ax[0, 0].legend()
    ax[0, 0].set_xlabel("t [s]")
    ax[0, 0].set_ylabel(f"e, edot [{unit}, {unit}/s] (see legend)")
    ax[0, 1].plot(t, res.lam[:, 0] - res.signals["lam_d"][:, 0])
    ax[0, 1].set_title("force error lambda - lambda_d")
    ax[0, 1].set_xlabel("t [s]")
    ax[0, 1].set_ylabel("lambda - lambda_d [N/m]")
    # H = (x^2 + 4 y^2 - 1) / 2 [m^2]; A v = x xdot + 4 y ydot [m^2/s]
    semilog_violation(ax[0, 2], t, res.constraint_violation, "|H(q)| [m^2]")
    semilog_violation(ax[0, 2], t, res.velocity_violation, "|A v| [m^2/s]")
    ax[0, 2].legend()
    ax[0, 2].set_ylabel("|H| [m^2], |A v| [m^2/s]")
    ax[0, 2].set_title("constraint violation")
    files.append(save(fig, out / f"{name}_errors.png"))
    return files


#: The paper's claims for Example 2, as checks of a run (1 ms zero-order hold): the constraint
#: held to round-off, position and force converged, the error dynamics linear (eq. 22). The
#: multiplier lambda is in N/m: it scales the row A = (x, 4y) [m], and A^T lambda is the force [N].
ELLIPSE_TARGETS = {"constraint_violation_max": ("<=", 1e-10), "position_error_final": ("<=", 1e-3),
                   "force_error_final": ("<=", 1e-2), "eq22_relative_deviation": ("<=", 1e-2)}


def _eq22_metrics(res, sc: Scenario):
    dev, rel = eq22_deviation(sc, res)
    return {"eq22_max_deviation": dev, "eq22_relative_deviation": rel}


def _eq22_run(sc: Scenario, progress: bool, unit: str, extra_metrics, extra_units: dict, targets: dict,
              title: str | None) -> ExampleOutput:
    """One run of an ellipse scenario with the run's metrics, eq. 22's deviation, ``extra_metrics(res)``
    (a dict, or None) and ``targets``; the replay titled ``title`` (None: no replay)."""
    res = simulate_scenario(sc, progress=progress)
    metrics = res.metrics()
    metrics.update(_eq22_metrics(res, sc))
    if extra_metrics is not None:
        metrics.update(extra_metrics(res))
    metrics["settings"] = sc.to_dict()
    declare(metrics, constraint="m^2", position=unit, force="N/m",
            extra={"eq22_max_deviation": unit, "eq22_relative_deviation": "-", **extra_units}, targets=targets)
    scene = None if title is None else (lambda: ellipse_scene(res, *_centre(sc), title))
    return ExampleOutput({"main": res}, metrics, scene=scene)


def _centre(sc: Scenario) -> tuple[float, float]:
    return sc.get("system.parameters.x0", X0), sc.get("system.parameters.y0", Y0)


def _plot_ellipse(runs, metrics, out):
    return _fig5(runs["main"], out, "ellipse")


@register("ellipse", "Example 2: Cartesian robot on x^2+4y^2=1, geometric hybrid position/force control (Fig. 5)",
          reference="Liu & Li 2002, Sec. IV, Example 2, Fig. 5", replot=_plot_ellipse)
def run_ellipse(sc: Scenario, progress: bool = False) -> ExampleOutput:
    return _eq22_run(sc, progress, "m", None, {}, ELLIPSE_TARGETS, "ellipse: hybrid position/force control (Example 2)")


def _plot_loop(runs, metrics, out):
    res = runs["main"]
    x0, y0 = metrics["settings"]["system"]["parameters"]["x0"], metrics["settings"]["system"]["parameters"]["y0"]
    files = _fig5(res, out, "ellipse_loop", "s_d (wrapped)", "s", periodic=True)
    fig, ax = figure(1, 1, figsize=(5, 3.5))
    x, y = res.q[:, 0] + x0, res.q[:, 1] + y0
    ax[0, 0].plot(x, y, lw=0.8)
    ax[0, 0].set_aspect("equal")
    ax[0, 0].set_xlabel("x [m]")
    ax[0, 0].set_ylabel("y [m]")
    ax[0, 0].set_title("end-point path")
    files.append(save(fig, out / "ellipse_loop_path.png"))
    return files


@register("ellipse-loop", "Example 2 extended: full revolutions of the ellipse with the angle chart",
          reference="Liu & Li 2002, Example 2 (our extension)", replot=_plot_loop)
def run_loop(sc: Scenario, progress: bool = False) -> ExampleOutput:
    def revolutions(res):
        return {"revolutions": float((res.signals["phi_d"][-1, 0] - res.signals["phi_d"][0, 0]) / (2 * np.pi))}

    return _eq22_run(sc, progress, "rad", revolutions, {"revolutions": "-"}, ELLIPSE_TARGETS,
                     "ellipse-loop: around the whole ellipse")


def _plot_rotating(runs, metrics, out):
    res = runs["main"]
    par = metrics["settings"]["system"]["parameters"]
    x0, y0, omega = par["x0"], par["y0"], par["omega"]
    files = _fig5(res, out, "ellipse_rotating", "s_d (wrapped)", "s", periodic=True)
    fig, ax = figure(1, 2, figsize=(10, 4))
    x, y = res.q[:, 0] + x0, res.q[:, 1] + y0
    c, s = np.cos(omega * res.t), np.sin(omega * res.t)
    ax[0, 0].plot(x, y, lw=0.8)
    ax[0, 0].set_title("end-point path in the world")
    ax[0, 1].plot(c * x + s * y, -s * x + c * y, lw=0.8)
    ax[0, 1].set_title("in the turning ellipse's axes (x', y')")
    for a, lx, ly in ((ax[0, 0], "x", "y"), (ax[0, 1], "x'", "y'")):
        a.set_aspect("equal")
        a.set_xlabel(f"{lx} [m]")
        a.set_ylabel(f"{ly} [m]")
    files.append(save(fig, out / "ellipse_rotating_path.png"))
    return files


@register("ellipse-rotating", "Remark 2: Example 2 on an ellipse turning at 0.5 rad/s (a rheonomic constraint)",
          reference="Liu & Li 2002, Remark 2 (rheonomic constraints), on Example 2", replot=_plot_rotating)
def run_rotating(sc: Scenario, progress: bool = False) -> ExampleOutput:
    """Remark 2 on Example 2 (``ellipse-rotating``): the Cartesian robot on the ellipse
    ``x'^2 + 4 y'^2 = 1`` while the ellipse turns about its centre at ``omega`` (ours: 0.5 rad/s),
    ``(x', y') = R(-omega t) (x, y)`` — a rheonomic constraint ``H(q, t) = 0``. The chart is the
    angle chart moving with the ellipse; eq. 20 takes model and chart at each sample's time, and
    the closed loop is eq. 22 (checked). The settings are in ``ellipse-rotating.toml``
    (``conmech show ellipse-rotating``).
    """
    # no replay: the 3-D scene draws a fixed ellipse
    return _eq22_run(sc, progress, "rad", None, {}, {**ELLIPSE_TARGETS, "velocity_violation_max": ("<=", 1e-9)}, None)


def mismatch_runs(sc: Scenario, progress: bool = False) -> dict:
    """The mismatch scenario as given (K_I on) and with ``controller.ki = 0`` (K_I off)."""
    return {label: simulate_scenario(s, progress=progress, description=f"ellipse-mismatch {label}")
            for label, s in (("ki_on", sc), ("ki_off", sc.with_overrides(["controller.ki=0.0"])))}


def _plot_mismatch(runs, metrics, out):
    fig, ax = figure(1, 2, figsize=(11, 3.6))
    for label, r in runs.items():
        ax[0, 0].plot(r.t, r.lam[:, 0] - r.signals["lam_d"][:, 0], label=label, lw=0.8)
        ax[0, 1].plot(r.t, r.signals["e"][:, 0], label=label, lw=0.8)
    ax[0, 0].set_title("force error lambda - lambda_d (plant +20 % mass, noisy sensor)")
    ax[0, 1].set_title("position error")
    ax[0, 0].set_ylabel("lambda - lambda_d [N/m]")
    ax[0, 1].set_ylabel("e = x - x_d [m]")
    for a in ax[0]:
        a.legend()
        a.set_xlabel("t [s]")
    return [save(fig, out / "ellipse_mismatch.png")]


@register("ellipse-mismatch", "Example 2 with plant masses +20 %, force-sensor noise, 1 ms loop: K_I on vs off",
          reference="Liu & Li 2002, Sec. III (integral force term)", replot=_plot_mismatch)
def run_mismatch(sc: Scenario, progress: bool = False) -> ExampleOutput:
    runs = mismatch_runs(sc, progress)
    metrics = {label: r.metrics() for label, r in runs.items()}
    on, off = metrics["ki_on"]["force_error_rms_last_half"], metrics["ki_off"]["force_error_rms_last_half"]
    metrics["force_error_rms_last_half_ki_on"] = on
    metrics["force_error_rms_last_half_ki_off"] = off
    metrics["force_error_reduction_factor"] = off / on
    metrics["settings"] = sc.to_dict()

    main = next(iter(runs.values()))
    for label in runs:
        declare(metrics[label], constraint="m^2", position="m", force="N/m")
    declare(metrics, constraint="m^2", extra={"force_error_rms_last_half_ki_on": "N/m",
                                              "force_error_rms_last_half_ki_off": "N/m",
                                              "force_error_reduction_factor": "-"},
            targets={"force_error_reduction_factor": (">=", 1.5), "force_error_rms_last_half_ki_on": ("<=", 5e-3)})
    return ExampleOutput(runs, metrics, scene=lambda: ellipse_scene(
        main, *_centre(sc), f"{main.info.get('description', 'ellipse')} (first run)"))


#: The controllers of the comparison: run label -> [controller] kind.
COMPARED = {"geometric": "hybrid", "raibert_craig": "raibert-craig", "computed_torque": "computed-torque",
            "operational_space": "operational-space"}


def comparison_runs(sc: Scenario, progress: bool = False) -> dict:
    """Every law of :data:`COMPARED` in every coordinate system of ``compare.transforms``."""
    b = build(sc)
    runs = {}
    for tname, T in sc.table("compare.transforms").items():
        for label, kind in COMPARED.items():
            bt = transformed(sc, b, np.asarray(T, float), kind)
            runs[f"{label}_{tname}"] = simulate_scenario(sc, bt, progress=progress, description=f"{label} {tname}")
    return runs


def comparison_table(runs) -> list[dict]:
    """One row per run of :func:`comparison_runs`: :func:`conmech.examples.base.controller_table`'s RMS
    errors (the chart and the force are one-dimensional here) and the final errors."""
    rows = []
    for row, (label, r) in zip(controller_table(runs, "main"), runs.items(), strict=True):
        m = r.metrics()
        ctrl, tname = label.rsplit("_", 1)
        rows.append({"controller": ctrl, "coordinates": tname, "position_error_rms": row["position_error_rms"],
                     "force_error_rms": row["force_error_rms"], "position_error_final": m["position_error_final"],
                     "force_error_final": m["force_error_final"]})
    return rows


def _plot_compare(runs, metrics, out):
    fig, ax = figure(1, 2, figsize=(12, 3.8))
    for label, r in runs.items():
        if label.startswith("computed"):
            continue
        ls = "-" if label.startswith("geometric") else "--"
        ax[0, 0].plot(r.t, r.signals["e"][:, 0], ls, lw=0.9, label=label)
        ax[0, 1].plot(r.t, r.lam[:, 0] - r.signals["lam_d"][:, 0], ls, lw=0.9, label=label)
    ax[0, 0].set_title("position error e = x - x_d")
    ax[0, 1].set_title("force error lambda - lambda_d")
    ax[0, 0].set_ylabel("e = x - x_d [m]")
    ax[0, 1].set_ylabel("lambda - lambda_d [N/m]")
    for a in ax[0]:
        a.set_xlabel("t [s]")
        a.legend(fontsize=7)
    return [save(fig, out / "ellipse_compare.png")]


@register("ellipse-compare", "Example 2: geometric vs Raibert-Craig vs computed torque vs operational space under "
                             "q' = T q",
          reference="Liu & Li 2002, Sec. I and III (coordinate invariance)",
          replot=_plot_compare)
def run_compare(sc: Scenario, progress: bool = False) -> ExampleOutput:
    runs = comparison_runs(sc, progress)
    rows = comparison_table(runs)
    print(f"{'controller':18s} {'coords':9s} {'pos err RMS':>12s} {'force err RMS':>14s}")
    for r in rows:
        print(f"{r['controller']:18s} {r['coordinates']:9s} {r['position_error_rms']:12.4e} "
              f"{r['force_error_rms']:14.4e}")
    metrics = {"table": rows, "settings": sc.to_dict()}
    for ctrl in COMPARED:
        pe = [r["position_error_rms"] for r in rows if r["controller"] == ctrl]
        fe = [r["force_error_rms"] for r in rows if r["controller"] == ctrl]
        metrics[f"{ctrl}_position_rms_spread"] = float(max(pe) - min(pe))
        metrics[f"{ctrl}_force_rms_spread"] = float(max(fe) - min(fe))

    main = next(iter(runs.values()))
    declare(metrics, constraint="m^2", extra={f"{c}_{q}_rms_spread": u for c in COMPARED
                                              for q, u in (("position", "m"), ("force", "N/m"))},
            targets={"geometric_position_rms_spread": ("<=", 1e-10), "geometric_force_rms_spread": ("<=", 1e-10),
                     "operational_space_position_rms_spread": ("<=", 1e-10),
                     "operational_space_force_rms_spread": ("<=", 1e-10)})
    return ExampleOutput(runs, metrics, scene=lambda: ellipse_scene(
        main, *_centre(sc), f"{main.info.get('description', 'ellipse')} (first run)"))
