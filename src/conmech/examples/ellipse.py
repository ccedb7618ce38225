"""Example 2 — the 2-DOF Cartesian robot on the ellipse, hybrid position/force control.

Paper's values: m1 = m2 = 1 kg, x0 = 2.0 m, y0 = 1.0 m, K_p = 3, K_I = 1, start at
x = 0.5 m, y = 0.433 m (projected exactly onto the ellipse: y = sqrt(1 - x^2)/2).
Ours (stated in every metrics.json): K_v = 2 sqrt(3) (critical damping; illegible in the
paper), the position reference ``x_d(t) = 0.3 + 0.3 sin(0.8 t)`` (stays in y > 0 and
|x| < 0.6), the force reference ``lam_d(t) = 1 + 0.5 sin(2 t)`` (constraint force
``A^T lam_d`` along the ellipse normal ``(x, 4y)``), no gravity, a 1 ms control period,
RK4 with projection stabilization.

Registered runs: ``ellipse`` (paper's setting, x-chart), ``ellipse-loop`` (three full
revolutions with the angle chart), ``ellipse-mismatch`` (plant masses +20 %, sensor noise,
K_I on and off), ``ellipse-compare`` (geometric vs Raibert–Craig vs computed torque under
linear changes of joint coordinates q' = T q).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..control.analysis import linear_error_response
from ..control.baselines import ComputedTorqueController, RaibertCraigController
from ..control.hybrid import HybridPositionForceController
from ..control.reference import FunctionReference
from ..dynamics.chart import LinearlyTransformedChart
from ..dynamics.system import LinearlyTransformedSystem
from ..models.ellipse import ellipse_angle_chart, ellipse_robot, ellipse_x_chart
from ..simulation import ForceSensor, simulate
from .base import ExampleOutput, declare, register
from .plotting import figure, save, semilog_violation, wrap_periodic
from .scenes import ellipse_scene

X0, Y0 = 2.0, 1.0
M1 = M2 = 1.0
KP, KI = 3.0, 1.0
KV = 2.0 * np.sqrt(3.0)
X_START = 0.5


def start_state(x: float = X_START):
    """Initial state on the ellipse at ``x`` (upper half), at rest."""
    y = np.sqrt(1 - x**2) / 2
    return np.array([x - X0, y - Y0]), np.zeros(2)


def x_reference() -> FunctionReference:
    """``x_d(t) = 0.3 + 0.3 sin(0.8 t)`` (ours)."""
    return FunctionReference(lambda t: np.array([0.3 + 0.3 * np.sin(0.8 * t)]),
                             lambda t: np.array([0.24 * np.cos(0.8 * t)]),
                             lambda t: np.array([-0.192 * np.sin(0.8 * t)]))


def lam_reference(t: float) -> np.ndarray:
    """``lam_d(t) = 1 + 0.5 sin(2 t)`` (ours)."""
    return np.array([1.0 + 0.5 * np.sin(2.0 * t)])


def settings(**extra) -> dict:
    base = {
        "paper": {"m1": M1, "m2": M2, "x0": X0, "y0": Y0, "Kp": KP, "KI": KI, "x_start": X_START, "y_start": 0.433},
        "ours": {"Kv": KV, "x_d": "0.3 + 0.3 sin(0.8 t)", "lam_d": "1 + 0.5 sin(2 t)", "gravity": 0.0,
                 "control_period": 1e-3, "integrator": "rk4", "stabilization": "projection"},
    }
    base["ours"].update(extra)
    return base


@dataclass(frozen=True)
class EllipseScenario:
    plant: object
    model: object
    chart: object
    controller: object
    q0: np.ndarray
    v0: np.ndarray


def hybrid_scenario(*, KI_: float = KI, plant_scale: float = 1.0, T=None, x_start: float = X_START,
                    chart: str = "x") -> EllipseScenario:
    """The geometric controller on the ellipse; ``T`` re-expresses everything in q' = T q."""
    model = ellipse_robot(M1, M2, X0, Y0)
    plant = ellipse_robot(M1 * plant_scale, M2 * plant_scale, X0, Y0)
    if chart == "x":
        ch, ref = ellipse_x_chart(X0, Y0), x_reference()
    else:
        ch, ref = ellipse_angle_chart(X0, Y0), loop_reference()
    q0, v0 = start_state(x_start)
    if T is not None:
        model, plant = LinearlyTransformedSystem(model, T), LinearlyTransformedSystem(plant, T)
        ch = LinearlyTransformedChart(ch, T)
        q0, v0 = T @ q0, T @ v0
    ctrl = HybridPositionForceController(model, ch, KP, KV, KI_, ref, lam_d=lam_reference)
    return EllipseScenario(plant, model, ch, ctrl, q0, v0)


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


def _eq22_metrics(res, Kp=KP, Kv=KV):
    e_an, _ = linear_error_response(Kp, Kv, res.signals["e"][0], res.signals["edot"][0], res.t)
    dev = np.abs(res.signals["e"] - e_an)
    return {"eq22_max_deviation": float(dev.max()),
            "eq22_relative_deviation": float(dev.max() / max(np.abs(res.signals["e"][0]).max(), 1e-300))}


def _plot_ellipse(runs, metrics, out):
    return _fig5(runs["main"], out, "ellipse")


@register("ellipse", "Example 2: Cartesian robot on x^2+4y^2=1, geometric hybrid position/force control (Fig. 5)",
          default_duration=10.0, reference="Liu & Li 2002, Sec. IV, Example 2, Fig. 5", replot=_plot_ellipse)
def run_ellipse(duration: float = 10.0, progress: bool = False) -> ExampleOutput:
    sc = hybrid_scenario()
    res = simulate(sc.plant, sc.controller, sc.q0, sc.v0, duration, progress=progress, description="ellipse")
    metrics = res.metrics()
    metrics.update(_eq22_metrics(res))
    metrics["settings"] = settings()
    declare(metrics, constraint="m^2", position="m", force="N/m",
            extra={"eq22_max_deviation": "m", "eq22_relative_deviation": "-"}, targets=ELLIPSE_TARGETS)
    return ExampleOutput({"main": res}, metrics, scene=lambda: ellipse_scene(
        res, X0, Y0, "ellipse: hybrid position/force control (Example 2)"))


def loop_reference() -> FunctionReference:
    """``s_d(t) = pi/3 - 0.3 + (2 pi / 5) t`` — one revolution every 5 s (ours)."""
    w = 2 * np.pi / 5
    return FunctionReference(lambda t: np.array([np.pi / 3 - 0.3 + w * t]),
                             lambda t: np.array([w]), lambda t: np.array([0.0]))


def _plot_loop(runs, metrics, out):
    res = runs["main"]
    files = _fig5(res, out, "ellipse_loop", "s_d (wrapped)", "s", periodic=True)
    fig, ax = figure(1, 1, figsize=(5, 3.5))
    x, y = res.q[:, 0] + X0, res.q[:, 1] + Y0
    ax[0, 0].plot(x, y, lw=0.8)
    ax[0, 0].set_aspect("equal")
    ax[0, 0].set_xlabel("x [m]")
    ax[0, 0].set_ylabel("y [m]")
    ax[0, 0].set_title("end-point path")
    files.append(save(fig, out / "ellipse_loop_path.png"))
    return files


@register("ellipse-loop", "Example 2 extended: full revolutions of the ellipse with the angle chart",
          default_duration=15.0, reference="Liu & Li 2002, Example 2 (our extension)", replot=_plot_loop)
def run_loop(duration: float = 15.0, progress: bool = False) -> ExampleOutput:
    sc = hybrid_scenario(chart="s")
    res = simulate(sc.plant, sc.controller, sc.q0, sc.v0, duration, progress=progress, description="ellipse-loop")
    metrics = res.metrics()
    metrics.update(_eq22_metrics(res))
    metrics["revolutions"] = float((res.signals["phi_d"][-1, 0] - res.signals["phi_d"][0, 0]) / (2 * np.pi))
    metrics["settings"] = settings(chart="angle s", s_d="pi/3 - 0.3 + (2 pi/5) t")

    declare(metrics, constraint="m^2", position="rad", force="N/m",
            extra={"eq22_max_deviation": "rad", "eq22_relative_deviation": "-", "revolutions": "-"},
            targets=ELLIPSE_TARGETS)
    return ExampleOutput({"main": res}, metrics, scene=lambda: ellipse_scene(
        res, X0, Y0, "ellipse-loop: around the whole ellipse"))


MISMATCH_NOISE = 0.02  # N, per generalized force component (ours)


def mismatch_runs(duration: float, progress: bool = False):
    sensor = ForceSensor(noise_std=MISMATCH_NOISE, seed=7)
    out = {}
    for label, ki in (("ki_on", KI), ("ki_off", 0.0)):
        sc = hybrid_scenario(KI_=ki, plant_scale=1.2)
        out[label] = simulate(sc.plant, sc.controller, sc.q0, sc.v0, duration, sensor=sensor, progress=progress,
                              description=f"ellipse-mismatch {label}")
    return out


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
          default_duration=20.0, reference="Liu & Li 2002, Sec. III (integral force term)", replot=_plot_mismatch)
def run_mismatch(duration: float = 20.0, progress: bool = False) -> ExampleOutput:
    runs = mismatch_runs(duration, progress)
    metrics = {label: r.metrics() for label, r in runs.items()}
    on, off = metrics["ki_on"]["force_error_rms_last_half"], metrics["ki_off"]["force_error_rms_last_half"]
    metrics["force_error_rms_last_half_ki_on"] = on
    metrics["force_error_rms_last_half_ki_off"] = off
    metrics["force_error_reduction_factor"] = off / on
    metrics["settings"] = settings(plant_mass_scale=1.2, sensor_noise_std=MISMATCH_NOISE, sensor_seed=7)

    main = next(iter(runs.values()))
    for label in runs:
        declare(metrics[label], constraint="m^2", position="m", force="N/m")
    declare(metrics, constraint="m^2", extra={"force_error_rms_last_half_ki_on": "N/m",
                                              "force_error_rms_last_half_ki_off": "N/m",
                                              "force_error_reduction_factor": "-"},
            targets={"force_error_reduction_factor": (">=", 1.5), "force_error_rms_last_half_ki_on": ("<=", 5e-3)})
    return ExampleOutput(runs, metrics, scene=lambda: ellipse_scene(
        main, X0, Y0, f"{main.info.get('description', 'ellipse')} (first run)"))


#: Linear changes of joint coordinates used by the comparison (ours).
TRANSFORMS = {"identity": np.eye(2), "scale": np.diag([1.0, 3.0]), "shear": np.array([[1.0, 0.8], [0.0, 1.0]])}


def comparison_runs(duration: float, progress: bool = False):
    runs = {}
    for tname, T in TRANSFORMS.items():
        sc = hybrid_scenario(T=T)
        runs[f"geometric_{tname}"] = simulate(sc.plant, sc.controller, sc.q0, sc.v0, duration, progress=progress)
        rc = RaibertCraigController(sc.model, sc.chart, KP, KV, KI, x_reference(), lam_d=lam_reference)
        runs[f"raibert_craig_{tname}"] = simulate(sc.plant, rc, sc.q0, sc.v0, duration, progress=progress)
        ct = ComputedTorqueController(sc.model, sc.chart, KP, KV, x_reference(), lam_d=lam_reference)
        runs[f"computed_torque_{tname}"] = simulate(sc.plant, ct, sc.q0, sc.v0, duration, progress=progress)
    return runs


def comparison_table(runs) -> list[dict]:
    rows = []
    for label, r in runs.items():
        m = r.metrics()
        ctrl, tname = label.rsplit("_", 1)
        rows.append({"controller": ctrl, "coordinates": tname,
                     "position_error_rms": float(np.sqrt(np.mean(r.signals["e"] ** 2))),
                     "force_error_rms": float(np.sqrt(np.mean((r.lam - r.signals["lam_d"]) ** 2))),
                     "position_error_final": m["position_error_final"], "force_error_final": m["force_error_final"]})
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


@register("ellipse-compare", "Example 2: geometric vs Raibert-Craig vs computed torque under q' = T q",
          default_duration=10.0, reference="Liu & Li 2002, Sec. I and III (coordinate invariance)",
          replot=_plot_compare)
def run_compare(duration: float = 10.0, progress: bool = False) -> ExampleOutput:
    runs = comparison_runs(duration, progress)
    rows = comparison_table(runs)
    print(f"{'controller':18s} {'coords':9s} {'pos err RMS':>12s} {'force err RMS':>14s}")
    for r in rows:
        print(f"{r['controller']:18s} {r['coordinates']:9s} {r['position_error_rms']:12.4e} "
              f"{r['force_error_rms']:14.4e}")
    metrics = {"table": rows, "transforms": {k: v.tolist() for k, v in TRANSFORMS.items()},
               "settings": settings(baseline_gains="joint-space Kp, Kv as above; KI = 1")}
    for ctrl in ("geometric", "raibert_craig", "computed_torque"):
        pe = [r["position_error_rms"] for r in rows if r["controller"] == ctrl]
        fe = [r["force_error_rms"] for r in rows if r["controller"] == ctrl]
        metrics[f"{ctrl}_position_rms_spread"] = float(max(pe) - min(pe))
        metrics[f"{ctrl}_force_rms_spread"] = float(max(fe) - min(fe))

    main = next(iter(runs.values()))
    declare(metrics, constraint="m^2", extra={f"{c}_{q}_rms_spread": u for c in ("geometric", "raibert_craig",
                                                                               "computed_torque")
                                              for q, u in (("position", "m"), ("force", "N/m"))},
            targets={"geometric_position_rms_spread": ("<=", 1e-10), "geometric_force_rms_spread": ("<=", 1e-10)})
    return ExampleOutput(runs, metrics, scene=lambda: ellipse_scene(
        main, X0, Y0, f"{main.info.get('description', 'ellipse')} (first run)"))
