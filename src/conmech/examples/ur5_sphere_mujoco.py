"""``ur5-sphere`` with MuJoCo as the plant (issue 7): physics conmech did not write.

The controller is the one of ``ur5-sphere`` (eq. 20 on the UR5's joint space, the
Pinocchio model, the eta-chart, paper gains), unchanged. The plant is MuJoCo: the UR5
imported from the example-robot-data URDF, a thin box as the flat tool on ``tool0``, the
sphere as a geom, a frictionless soft contact (condim 1, ``solref`` (0.01 s, 1.0),
MuJoCo's default ``solimp``), Euler steps of 0.5 ms, torques applied as
``qfrc_applied``. The force sensor sees MuJoCo's contact force mapped to joint space.

Reported: position error along the sphere (distance of the contact point to its desired
point), the tool-side contact-point error, the normal-force error, contact-loss events,
the penetration depth; the Euclidean Raibert–Craig baseline on the same plant beside it;
and (``ur5-sphere-mujoco-sweep``) a robustness table over model mass error, sensor noise,
contact stiffness and control period. "After the transient" means the second half of the
run (``t >= duration / 2``). Needs the 'pinocchio' and 'mujoco' extras.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..control.baselines import RaibertCraigController
from ..control.hybrid import HybridPositionForceController
from ..simulation import ForceSensor, simulate
from .base import ExampleOutput, declare, register
from .plotting import figure, save
from .ur5_sphere import CENTER, KI, KP, KV, LAM_D, RHO, arm_on_sphere_scene, ur5_reference, ur5_scenario

#: Targets of issue 7 (after the transient): RMS normal-force error and surface position error.
FORCE_TARGET, POSITION_TARGET = 0.05 * LAM_D, 1e-3
#: The eta-chart is used within 5 mm of the sphere (normal projection; the soft contact penetrates).
GAP_TOLERANCE = 5e-3


@dataclass(frozen=True)
class Setting:
    """One plant/controller configuration of the MuJoCo runs.

    Attributes
    ----------
    name : str
    mass_scale : float
        The controller's model masses and inertias times this (the plant is the URDF's).
    noise_std : float
        Force-sensor noise per joint-space component [N·m].
    timeconst : float
        MuJoCo contact ``solref[0]`` [s]; the mass-normalised stiffness is ``1/timeconst^2``.
    period : float
        Control period [s].
    damping : float
        Joint damping in the plant, unknown to the controller [N·m·s/rad].
    gains : (Kp, Kv, KI)
        Controller gains; the paper's (5, 10, 0.02) by default (for a 0.91 kg end-effector
        model), :data:`STIFF_GAINS` for an arm with model error.
    """

    name: str = "nominal"
    mass_scale: float = 1.0
    noise_std: float = 0.0
    timeconst: float = 0.01
    period: float = 1e-3
    damping: float = 0.0
    gains: tuple = (KP, KV, KI)


#: Stiffer gains for the sweep: ``s^2 + 40 s + 400`` (double pole at -20 rad/s), force-integral time
#: constant 0.1 s.
STIFF_GAINS = (400.0, 40.0, 10.0)


def scaled_model(model, scale: float):
    """A copy of a Pinocchio model with every link's mass and rotational inertia times ``scale``."""
    import pinocchio as pin

    m = model.copy()
    for i in range(1, m.njoints):
        Y = m.inertias[i]
        m.inertias[i] = pin.Inertia(Y.mass * scale, Y.lever.copy(), Y.inertia * scale)
    return m


def build(setting: Setting, controller: str = "geometric"):
    """(plant, controller, q0, v0, chart) for a setting; controller "geometric" or "raibert-craig"."""
    from ..backends.mujoco import FlatTool, MujocoPlant, SphereObject
    from ..backends.pinocchio import FlatToolOnSphere, PinocchioSystem

    arm, chart, ctrl, q0, v0 = ur5_scenario(gap_tolerance=GAP_TOLERANCE)
    if setting.mass_scale != 1.0:
        arm = PinocchioSystem(scaled_model(arm.model, setting.mass_scale), [FlatToolOnSphere("tool0", CENTER, RHO)])
    kp, kv, ki = setting.gains
    if controller == "geometric":
        ctrl = HybridPositionForceController(arm, chart, kp, kv, ki, ur5_reference(), lam_d=[LAM_D])
    elif controller == "raibert-craig":
        ctrl = RaibertCraigController(arm, chart, kp, kv, ki, ur5_reference(), lam_d=[LAM_D])
    else:
        raise ValueError(f"controller must be 'geometric' or 'raibert-craig', got {controller!r}")
    plant = MujocoPlant("ur5", FlatTool("tool0"), SphereObject(CENTER, RHO, solref=(setting.timeconst, 1.0)),
                        timestep=5e-4, joint_damping=setting.damping)
    return plant, ctrl, q0, v0, chart


def surface_errors(chart, res):
    """Per-sample contact-point errors [m]: on the sphere (``|p_o(alpha_o) - p_o(alpha_o,d)|``)
    and on the tool (``|alpha_f - alpha_f,d|``)."""
    obj = chart.contact.pair.obj
    phi, phid = res.signals["phi"], res.signals["phi_d"]
    p = np.array([obj.point(a) for a in phi[:, :2]])
    pd = np.array([obj.point(a) for a in phid[:, :2]])
    return np.linalg.norm(p - pd, axis=1), np.linalg.norm(phi[:, 2:4] - phid[:, 2:4], axis=1)


def contact_metrics(chart, res) -> dict:
    """Tracking, force, contact-loss and penetration figures of a MuJoCo run."""
    N = res.t.shape[0]
    half = slice(N // 2, None)
    es, ef = surface_errors(chart, res)
    fe = res.lam[:, 0] - res.signals["lam_d"][:, 0]
    contact = (res.signals["plant_contacts"] > 0) & (res.lam[:, 0] > 0)
    losses = int(np.sum(contact[:-1] & ~contact[1:]))
    gap = res.signals["plant_residual"][:, 0]
    rms = lambda x: float(np.sqrt(np.mean(x ** 2)))  # noqa: E731
    return {
        "surface_position_error_rms_after_transient": rms(es[half]),
        "surface_position_error_final": float(es[-1]),
        "surface_position_error_max": float(es.max()),
        "tool_point_error_rms_after_transient": rms(ef[half]),
        "normal_force_error_rms_after_transient": rms(fe[half]),
        "normal_force_error_max_after_transient": float(np.abs(fe[half]).max()),
        "normal_force_error_rms_relative": rms(fe[half]) / LAM_D,
        "contact_loss_events": losses,
        "time_without_contact": float(np.sum(~contact[1:]) * res.info["control_period"]),
        "penetration_max": float(max(0.0, -gap.min())),
        "penetration_mean_after_transient": float(np.mean(np.maximum(-gap[half], 0.0))),
        "separation_max": float(max(0.0, gap.max())),
        "thresholds": {"normal_force_error_rms": FORCE_TARGET, "surface_position_error_rms": POSITION_TARGET},
        "force_target_met": rms(fe[half]) <= FORCE_TARGET,
        "position_target_met": rms(es[half]) <= POSITION_TARGET,
    }


def run_setting(setting: Setting, duration: float, controller: str = "geometric", progress: bool = False,
                with_plant: bool = False):
    """One run: ``(result, contact metrics, chart)`` (and the MuJoCo plant when ``with_plant``)."""
    plant, ctrl, q0, v0, chart = build(setting, controller)
    sensor = ForceSensor(noise_std=setting.noise_std, seed=7) if setting.noise_std else None
    res = simulate(plant, ctrl, q0, v0, duration, control_period=setting.period, sensor=sensor, progress=progress,
                   description=f"{controller} / {setting.name}")
    if with_plant:
        return res, contact_metrics(chart, res), chart, plant
    return res, contact_metrics(chart, res), chart


MUJOCO_UNITS = {"normal_force_error_rms_after_transient": "N", "normal_force_error_max_after_transient": "N",
                "normal_force_error_rms_relative": "-", "penetration_max": "m", "penetration_mean_after_transient": "m",
                "surface_position_error_final": "m", "surface_position_error_max": "m",
                "surface_position_error_rms_after_transient": "m", "tool_point_error_rms_after_transient": "m",
                "separation_max": "m", "time_without_contact": "s", "contact_loss_events": "-"}


def mujoco_scene(res, plant, title: str):
    """The replay of a MuJoCo run: MuJoCo's own geoms (the tool box, the sphere) moved by its
    kinematics, and the arm's URDF visual meshes (MuJoCo's model of the arm has inertias but no
    visual geoms) at the logged joint angles; forces and path as in ``ur5-sphere``."""
    from ..backends.pinocchio import load_example_robot, load_example_robot_visual
    from ..viewer import frame_indices, mujoco_bodies, pinocchio_bodies

    model = load_example_robot("ur5")
    qs = res.q[frame_indices(res.t)]
    arm = pinocchio_bodies(model, qs, load_example_robot_visual("ur5"))
    sc = arm_on_sphere_scene(res, model, title, bodies=arm + mujoco_bodies(plant.model, qs, opacity={"object": 0.55}))
    sc.bodies[:] = [b for b in sc.bodies if b.name != "sphere"]  # MuJoCo's own sphere geom is drawn
    return sc


def _plot_mujoco(runs, metrics, out):
    res, res_rc = runs["main"], runs["raibert_craig"]
    chart = ur5_scenario(gap_tolerance=GAP_TOLERANCE)[1]
    e_geo, e_rc = surface_errors(chart, res)[0], surface_errors(chart, res_rc)[0]
    t = res.t
    fig, ax = figure(2, 2, figsize=(13, 7))
    ax[0, 0].semilogy(t, np.maximum(e_geo, 1e-9), label="geometric (eq. 20)")
    ax[0, 0].semilogy(t, np.maximum(e_rc, 1e-9), label="Raibert-Craig")
    ax[0, 0].axhline(POSITION_TARGET, color="k", ls=":", lw=0.8, label="1 mm")
    ax[0, 0].set_title("contact-point error on the sphere [m]")
    ax[0, 0].set_ylabel("|p_o - p_o,d| [m]")
    for r, label in ((res, "geometric"), (res_rc, "Raibert-Craig")):  # from t_1 (t_0 is under zero torque)
        ax[0, 1].semilogy(t[1:], np.maximum(np.abs(r.lam[1:, 0] - r.signals["lam_d"][1:, 0]), 1e-9), label=label)
    ax[0, 1].axhline(FORCE_TARGET, color="k", ls=":", lw=0.8, label="5 % of lambda_d")
    ax[0, 1].set_title("|normal force - lambda_d| (MuJoCo contact force) [N]")
    ax[0, 1].set_ylabel("|lambda - lambda_d| [N]")
    ax[1, 0].plot(t, 1e6 * np.maximum(-res.signals["plant_residual"][:, 0], 0), label="geometric")
    ax[1, 0].plot(t, 1e6 * np.maximum(-res_rc.signals["plant_residual"][:, 0], 0), label="Raibert-Craig")
    ax[1, 0].set_title("penetration depth [um]")
    ax[1, 0].set_ylabel("penetration [um]")
    for j in range(6):
        ax[1, 1].plot(t, res.tau[:, j], label=f"tau{j + 1}")
    ax[1, 1].set_title("joint torques, geometric [N m]")
    ax[1, 1].set_ylabel("tau [N m]")
    for a in ax.ravel():
        a.legend(fontsize=7)
        a.set_xlabel("t [s]")
    return [save(fig, out / "ur5_sphere_mujoco.png")]


@register("ur5-sphere-mujoco", "ur5-sphere with MuJoCo as the plant (soft contact), beside Raibert-Craig",
          default_duration=10.0, reference="issue 7: Example 3 on a UR5 against an independent engine",
          replot=_plot_mujoco)
def run_mujoco(duration: float = 10.0, progress: bool = False) -> ExampleOutput:
    nominal = Setting()
    res, m_geo, chart, plant = run_setting(nominal, duration, "geometric", progress, with_plant=True)
    res_rc, m_rc, _ = run_setting(nominal, duration, "raibert-craig", progress)
    metrics = res.metrics()
    metrics.update(m_geo)
    metrics["raibert_craig"] = {**{k: v for k, v in res_rc.metrics().items() if k != "controller"}, **m_rc}
    metrics["plant"] = res.info["plant"]
    metrics["settings"] = {"paper": {"Kv": KV, "Kp": KP, "KI": KI, "rho": RHO},
                           "ours": {"lambda_d": LAM_D, "after_transient": "t >= duration / 2",
                                    "setting": nominal.__dict__}}
    declare(metrics["raibert_craig"], constraint="m", position="rad, m", force="N", extra=MUJOCO_UNITS)
    declare(metrics, constraint="m", position="rad, m", force="N", extra=MUJOCO_UNITS,
            targets={"normal_force_error_rms_after_transient": ("<=", FORCE_TARGET),
                     "surface_position_error_rms_after_transient": ("<=", POSITION_TARGET),
                     "contact_loss_events": ("<=", 0)})
    return ExampleOutput({"main": res, "raibert_craig": res_rc}, metrics, scene=lambda: mujoco_scene(
        res, plant, "ur5-sphere-mujoco: the MuJoCo plant (geometric controller)"))


def sweep_settings() -> list[Setting]:
    """The robustness sweep: one factor at a time around the nominal setting, with the paper's
    gains and again (the factors where they fail) with :data:`STIFF_GAINS`."""
    s = Setting()
    paper = [s] + [replace(s, name=f"mass {100 * (f - 1):+.0f}%", mass_scale=f) for f in (0.8, 0.95, 1.05, 1.2)]
    paper += [replace(s, name="noise 0.05 Nm", noise_std=0.05), replace(s, name="noise 0.2 Nm", noise_std=0.2),
              replace(s, name="stiffness x0.25 (tc 20 ms)", timeconst=0.02),
              replace(s, name="stiffness x2.5 (tc 6.3 ms)", timeconst=0.0063),
              replace(s, name="period 2 ms", period=2e-3), replace(s, name="period 4 ms", period=4e-3),
              replace(s, name="joint damping 0.5", damping=0.5)]
    st = replace(s, name="stiff gains", gains=STIFF_GAINS)
    stiff = [st] + [replace(st, name=f"stiff gains, mass {100 * (f - 1):+.0f}%", mass_scale=f) for f in (0.8, 1.1, 1.2)]
    stiff += [replace(st, name="stiff gains, noise 0.2 Nm", noise_std=0.2),
              replace(st, name="stiff gains, period 4 ms", period=4e-3),
              replace(st, name="stiff gains, joint damping 0.5", damping=0.5)]
    return paper + stiff


SWEEP_COLUMNS = ("normal_force_error_rms_after_transient", "surface_position_error_rms_after_transient",
                 "contact_loss_events", "penetration_max")


def _plot_sweep(runs, metrics, out):
    rows = metrics["rows"]
    (out / "sweep.md").write_text(metrics["table"] + "\n")
    names = [s.name for s in sweep_settings()]
    fig, ax = figure(1, 2, figsize=(14, 4.5))
    x = np.arange(len(names))
    for j, key in enumerate(SWEEP_COLUMNS[:2]):
        failed_label = "failed run"
        for off, ctrl in ((-0.2, "geometric"), (0.2, "raibert-craig")):
            sel = [r for r in rows if r["controller"] == ctrl]
            vals = [r[key] for r in sel]
            ax[0, j].bar(x + off, vals, width=0.4, label=ctrl)
            bad = [i for i, r in enumerate(sel) if r["failed"]]
            if bad:  # a failed run has no bar: mark it where the bar would stand
                ax[0, j].plot(x[bad] + off, np.full(len(bad), FORCE_TARGET if j == 0 else POSITION_TARGET), "rx",
                              ms=8, mew=2, label=failed_label)
                failed_label = None
        ax[0, j].set_yscale("log")
        ax[0, j].set_xticks(x, names, rotation=40, ha="right", fontsize=7)
        ax[0, j].axhline(FORCE_TARGET if j == 0 else POSITION_TARGET, color="k", ls=":", lw=0.8)
        ax[0, j].set_title(key.replace("_", " "))
        ax[0, j].set_ylabel("RMS normal-force error [N]" if j == 0 else "RMS surface position error [m]")
        ax[0, j].legend(fontsize=7)
    return [save(fig, out / "ur5_sphere_mujoco_sweep.png"), out / "sweep.md"]


@register("ur5-sphere-mujoco-sweep", "robustness of ur5-sphere-mujoco: mass error, noise, stiffness, period",
          default_duration=10.0, reference="issue 7, item 4", replot=_plot_sweep)
def run_sweep(duration: float = 10.0, progress: bool = False) -> ExampleOutput:
    rows, first = [], []
    for s in sweep_settings():
        for ctrl in ("geometric", "raibert-craig"):
            try:
                r, m, _, plant = run_setting(s, duration, ctrl, progress, with_plant=True)
                if not first:
                    first[:] = (r, plant, f"{ctrl} / {s.name}")
                row = {"setting": s.name, "controller": ctrl, **{c: m[c] for c in SWEEP_COLUMNS}, "failed": ""}
            except Exception as exc:  # a setting where the loop breaks down is a result, not a crash
                when = " ".join(getattr(exc, "__notes__", []))
                row = {"setting": s.name, "controller": ctrl, **{c: float("nan") for c in SWEEP_COLUMNS},
                       "failed": f"{when}: {type(exc).__name__}: {exc}"[:220]}
            rows.append(row)
    metrics = {"rows": rows, "duration": duration, "after_transient": "t >= duration / 2",
               "settings": [s.__dict__ for s in sweep_settings()],
               "thresholds": {"normal_force_error_rms": FORCE_TARGET, "surface_position_error_rms": POSITION_TARGET}}
    metrics["table"] = sweep_table(rows)
    metrics["runs_total"] = len(rows)
    metrics["runs_failed"] = sum(1 for r in rows if r["failed"])

    return ExampleOutput({}, metrics, scene=(lambda: mujoco_scene(first[0], first[1], f"ur5-sphere-mujoco-sweep: the "
                                                                f"first run ({first[2]})")) if first else None)


def sweep_table(rows) -> str:
    """A Markdown table of the sweep (failed runs marked **failed** with the reason), and a
    count of the failures below it."""
    lines = ["| setting | controller | RMS force error [N] | RMS surface error [mm] | contact losses "
             "| max penetration [um] |", "|---|---|---|---|---|---|"]
    for r in rows:
        if r["failed"]:
            lines.append(f"| {r['setting']} | {r['controller']} | **failed**: {r['failed']} | | | |")
            continue
        lines.append(f"| {r['setting']} | {r['controller']} | {r['normal_force_error_rms_after_transient']:.3g} | "
                     f"{1e3 * r['surface_position_error_rms_after_transient']:.3g} | {r['contact_loss_events']} | "
                     f"{1e6 * r['penetration_max']:.3g} |")
    failed = sum(1 for r in rows if r["failed"])
    lines.append("")
    lines.append(f"{failed} of {len(rows)} runs failed." if failed else f"All {len(rows)} runs completed.")
    return "\n".join(lines)
