"""``ur5-sphere`` with MuJoCo as the plant (issue 7): physics conmech did not write.

The controller is the one of ``ur5-sphere`` (eq. 20 on the UR5's joint space, the
Pinocchio model, the eta-chart, paper gains), unchanged. The plant is MuJoCo: the UR5
imported from the example-robot-data URDF, a thin box as the flat tool on ``tool0``, the
sphere as a geom, a frictionless soft contact (condim 1, ``solref`` (0.01 s, 1.0),
MuJoCo's default ``solimp``), Euler steps of 0.5 ms, torques applied as
``qfrc_applied``. The force sensor sees MuJoCo's contact force mapped to joint space.
The settings live in the shipped scenario files ``ur5-sphere-mujoco.toml`` and
``ur5-sphere-mujoco-sweep.toml`` (``conmech show ur5-sphere-mujoco``); every metrics.json
repeats them.

Reported: position error along the sphere (distance of the contact point to its desired
point), the tool-side contact-point error, the normal-force error, contact-loss events,
the penetration depth; the Euclidean Raibert–Craig baseline (same gains) on the same plant
beside it; and (``ur5-sphere-mujoco-sweep``) a robustness table over model mass error,
sensor noise, contact stiffness, control period and joint damping, each row the sweep's
scenario with overrides (its ``[sweep]`` section). "After the transient" means the second
half of the run (``t >= duration / 2``). Needs the 'pinocchio' and 'mujoco' extras.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..scenario import Scenario, builtin
from ..scenario.build import build, make_controller, simulate_scenario
from .base import ExampleOutput, declare, register
from .plotting import figure, save
from .ur5_sphere import arm_on_sphere_scene, lam_d_of, scenario_of

#: Targets of issue 7 (after the transient): the RMS normal-force error as a fraction of
#: lambda_d, and the RMS surface position error [m].
FORCE_TARGET_RELATIVE, POSITION_TARGET = 0.05, 1e-3

#: The controllers compared: "geometric" (``[controller]``, eq. 20) and the baseline.
CONTROLLERS = ("geometric", "raibert-craig")


@dataclass(frozen=True)
class Setting:
    """One plant/controller configuration of the MuJoCo runs: a name and the overrides of the
    base scenario (``ur5-sphere-mujoco`` unless a run is given another).

    Attributes
    ----------
    name : str
        The sweep's row name.
    overrides : tuple of str
        ``key=value`` overrides (:meth:`~conmech.scenario.Scenario.with_overrides`), e.g.
        ``("mismatch.model_mass_scale=0.8",)``; empty for the nominal setting.
    """

    name: str = "nominal"
    overrides: tuple[str, ...] = ()


def force_target(lam_d: float) -> float:
    """The RMS normal-force error target [N]: 5 % of lambda_d.

    Parameters
    ----------
    lam_d : float
        The desired normal force [N].
    """
    return FORCE_TARGET_RELATIVE * lam_d


def run_case(sc: Scenario, controller: str = "geometric", progress: bool = False, description: str | None = None):
    """One MuJoCo run of a scenario: ``(result, contact metrics, chart, plant)``.

    Parameters
    ----------
    sc : Scenario
        A MuJoCo-plant scenario (``ur5-sphere-mujoco`` or a sweep row).
    controller : {"geometric", "raibert-craig"}
        ``[controller]`` (eq. 20), or the Raibert–Craig baseline with the same gains.
    progress : bool
        Show a progress bar.
    description : str, optional
        The progress bar's label.

    Returns
    -------
    result : SimulationResult
    metrics : dict
        :func:`contact_metrics` of the run.
    chart : ArmContactChart
    plant : MujocoPlant
    """
    if controller not in CONTROLLERS:
        raise ValueError(f"controller must be 'geometric' or 'raibert-craig', got {controller!r}")
    b = build(sc)
    if controller == "raibert-craig":
        b = replace(b, controller=make_controller(sc, b.model, b.chart, b.basis, b.reference, b.lam_d,
                                                  kind="raibert-craig"))
    res = simulate_scenario(sc, b, progress=progress, description=description)
    return res, contact_metrics(b.chart, res, lam_d_of(sc)), b.chart, b.plant


def run_setting(setting: Setting, duration: float, controller: str = "geometric", progress: bool = False,
                with_plant: bool = False, scenario: Scenario | None = None):
    """One run of a setting: ``(result, contact metrics, chart)``, and the MuJoCo plant when
    ``with_plant``.

    Parameters
    ----------
    setting : Setting
        Its overrides apply to ``scenario``.
    duration : float
        Simulated time [s].
    controller : {"geometric", "raibert-craig"}
    progress : bool
    with_plant : bool
    scenario : Scenario, optional
        The base scenario (default: the shipped ``ur5-sphere-mujoco``).
    """
    base = scenario if scenario is not None else builtin("ur5-sphere-mujoco")
    sc = base.with_overrides([*setting.overrides, f"duration={float(duration)!r}"])
    res, m, chart, plant = run_case(sc, controller, progress, description=f"{controller} / {setting.name}")
    return (res, m, chart, plant) if with_plant else (res, m, chart)


def surface_errors(chart, res) -> tuple[np.ndarray, np.ndarray]:
    """Per-sample contact-point errors [m]: on the sphere (``|p_o(alpha_o) - p_o(alpha_o,d)|``)
    and on the tool (``|alpha_f - alpha_f,d|``).

    Parameters
    ----------
    chart : ArmContactChart
        The run's chart (its sphere parametrizes the contact point).
    res : SimulationResult
    """
    obj = chart.contact.pair.obj
    phi, phid = res.signals["phi"], res.signals["phi_d"]
    p = np.array([obj.point(a) for a in phi[:, :2]])
    pd = np.array([obj.point(a) for a in phid[:, :2]])
    return np.linalg.norm(p - pd, axis=1), np.linalg.norm(phi[:, 2:4] - phid[:, 2:4], axis=1)


def contact_metrics(chart, res, lam_d: float) -> dict:
    """Tracking, force, contact-loss and penetration figures of a MuJoCo run.

    Parameters
    ----------
    chart : ArmContactChart
    res : SimulationResult
    lam_d : float
        The desired normal force [N] (the force target is 5 % of it).
    """
    N = res.t.shape[0]
    half = slice(N // 2, None)
    es, ef = surface_errors(chart, res)
    fe = res.lam[:, 0] - res.signals["lam_d"][:, 0]
    contact = (res.signals["plant_contacts"] > 0) & (res.lam[:, 0] > 0)
    losses = int(np.sum(contact[:-1] & ~contact[1:]))
    gap = res.signals["plant_residual"][:, 0]
    rms = lambda x: float(np.sqrt(np.mean(x ** 2)))  # noqa: E731
    f_target = force_target(lam_d)
    return {
        "surface_position_error_rms_after_transient": rms(es[half]),
        "surface_position_error_final": float(es[-1]),
        "surface_position_error_max": float(es.max()),
        "tool_point_error_rms_after_transient": rms(ef[half]),
        "normal_force_error_rms_after_transient": rms(fe[half]),
        "normal_force_error_max_after_transient": float(np.abs(fe[half]).max()),
        "normal_force_error_rms_relative": rms(fe[half]) / lam_d,
        "contact_loss_events": losses,
        "time_without_contact": float(np.sum(~contact[1:]) * res.info["control_period"]),
        "penetration_max": float(max(0.0, -gap.min())),
        "penetration_mean_after_transient": float(np.mean(np.maximum(-gap[half], 0.0))),
        "separation_max": float(max(0.0, gap.max())),
        "thresholds": {"normal_force_error_rms": f_target, "surface_position_error_rms": POSITION_TARGET},
        "force_target_met": rms(fe[half]) <= f_target,
        "position_target_met": rms(es[half]) <= POSITION_TARGET,
    }


MUJOCO_UNITS = {"normal_force_error_rms_after_transient": "N", "normal_force_error_max_after_transient": "N",
                "normal_force_error_rms_relative": "-", "penetration_max": "m", "penetration_mean_after_transient": "m",
                "surface_position_error_final": "m", "surface_position_error_max": "m",
                "surface_position_error_rms_after_transient": "m", "tool_point_error_rms_after_transient": "m",
                "separation_max": "m", "time_without_contact": "s", "contact_loss_events": "-"}


def mujoco_scene(sc: Scenario, res, plant, title: str):
    """The replay of a MuJoCo run: MuJoCo's own geoms (the tool box, the sphere) moved by its
    kinematics, and the arm's URDF visual meshes (MuJoCo's model of the arm has inertias but no
    visual geoms) at the logged joint angles; forces and path as in ``ur5-sphere``.

    Parameters
    ----------
    sc : Scenario
        The run's scenario.
    res : SimulationResult
    plant : MujocoPlant
    title : str
    """
    from ..backends.pinocchio import load_example_robot, load_example_robot_visual
    from ..viewer import frame_indices, mujoco_bodies, pinocchio_bodies

    robot = sc["system.robot"]
    model = load_example_robot(robot)
    qs = res.q[frame_indices(res.t)]
    arm = pinocchio_bodies(model, qs, load_example_robot_visual(robot))
    scene = arm_on_sphere_scene(sc, res, model, title,
                                bodies=arm + mujoco_bodies(plant.model, qs, opacity={"object": 0.55}))
    scene.bodies[:] = [b for b in scene.bodies if b.name != "sphere"]  # MuJoCo's own sphere geom is drawn
    return scene


def _plot_mujoco(runs, metrics, out):
    res, res_rc = runs["main"], runs["raibert_craig"]
    chart = build(scenario_of(metrics)).chart
    f_target, p_target = (metrics["thresholds"][k] for k in ("normal_force_error_rms", "surface_position_error_rms"))
    e_geo, e_rc = surface_errors(chart, res)[0], surface_errors(chart, res_rc)[0]
    t = res.t
    fig, ax = figure(2, 2, figsize=(13, 7))
    ax[0, 0].semilogy(t, np.maximum(e_geo, 1e-9), label="geometric (eq. 20)")
    ax[0, 0].semilogy(t, np.maximum(e_rc, 1e-9), label="Raibert-Craig")
    ax[0, 0].axhline(p_target, color="k", ls=":", lw=0.8, label=f"{1e3 * p_target:g} mm")
    ax[0, 0].set_title("contact-point error on the sphere [m]")
    ax[0, 0].set_ylabel("|p_o - p_o,d| [m]")
    for r, label in ((res, "geometric"), (res_rc, "Raibert-Craig")):  # from t_1 (t_0 is under zero torque)
        ax[0, 1].semilogy(t[1:], np.maximum(np.abs(r.lam[1:, 0] - r.signals["lam_d"][1:, 0]), 1e-9), label=label)
    ax[0, 1].axhline(f_target, color="k", ls=":", lw=0.8, label=f"{100 * FORCE_TARGET_RELATIVE:g} % of lambda_d")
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
          reference="issue 7: Example 3 on a UR5 against an independent engine",
          replot=_plot_mujoco)
def run_mujoco(sc: Scenario, progress: bool = False) -> ExampleOutput:
    nominal = Setting().name
    res, m_geo, _, plant = run_case(sc, "geometric", progress, description=f"geometric / {nominal}")
    res_rc, m_rc, _, _ = run_case(sc, "raibert-craig", progress, description=f"raibert-craig / {nominal}")
    f_target = force_target(lam_d_of(sc))
    metrics = res.metrics()
    metrics.update(m_geo)
    metrics["raibert_craig"] = {**{k: v for k, v in res_rc.metrics().items() if k != "controller"}, **m_rc}
    metrics["plant"] = res.info["plant"]
    metrics["settings"] = sc.to_dict()
    declare(metrics["raibert_craig"], constraint="m", position="rad, m", force="N", extra=MUJOCO_UNITS)
    declare(metrics, constraint="m", position="rad, m", force="N", extra=MUJOCO_UNITS,
            targets={"normal_force_error_rms_after_transient": ("<=", f_target),
                     "surface_position_error_rms_after_transient": ("<=", POSITION_TARGET),
                     "contact_loss_events": ("<=", 0)})
    return ExampleOutput({"main": res, "raibert_craig": res_rc}, metrics, scene=lambda: mujoco_scene(
        sc, res, plant, "ur5-sphere-mujoco: the MuJoCo plant (geometric controller)"))


def _mass(f: float) -> str:
    return f"mass {100 * (f - 1):+.0f}%"


def sweep_settings(sc: Scenario | None = None) -> list[Setting]:
    """The robustness sweep of ``[sweep]``: one factor at a time around the nominal scenario
    with its gains, and again (the factors where they fail) with ``stiff_gains``.

    Parameters
    ----------
    sc : Scenario, optional
        The sweep's scenario (default: the shipped ``ur5-sphere-mujoco-sweep``).

    Returns
    -------
    list of Setting
        ``nominal``, then ``mass -20%``, ``noise 0.05 Nm``, ``stiffness x0.25 (tc 20 ms)``,
        ``period 2 ms``, ``joint damping 0.5``, ... and the ``stiff gains`` rows.
    """
    sc = sc if sc is not None else builtin("ur5-sphere-mujoco-sweep")
    tc0, ratio = (float(x) for x in sc["plant.solref"])
    sw = sc.table("sweep")

    def factors(prefix: str, name: str) -> list[Setting]:
        out = [Setting(f"{name}{_mass(f)}", (f"mismatch.model_mass_scale={float(f)!r}",))
               for f in sw.get(f"{prefix}mass_scales", [])]
        out += [Setting(f"{name}noise {n:g} Nm", (f"sensor.noise={float(n)!r}",)) for n in sw.get(f"{prefix}noise", [])]
        out += [Setting(f"{name}stiffness x{(tc0 / tc) ** 2:.2g} (tc {1e3 * tc:.2g} ms)",
                        (f"plant.solref=[{float(tc)!r}, {ratio!r}]",)) for tc in sw.get(f"{prefix}timeconsts", [])]
        out += [Setting(f"{name}period {1e3 * p:g} ms", (f"control.period={float(p)!r}",))
                for p in sw.get(f"{prefix}periods", [])]
        out += [Setting(f"{name}joint damping {d:g}", (f"plant.joint_damping={float(d)!r}",))
                for d in sw.get(f"{prefix}joint_damping", [])]
        return out

    paper = [Setting()] + factors("", "")
    kp, kv, ki = (float(g) for g in sw["stiff_gains"])
    gains = (f"controller.kp={kp!r}", f"controller.kv={kv!r}", f"controller.ki={ki!r}")
    stiff = [Setting("stiff gains", gains)]
    stiff += [Setting(s.name, gains + s.overrides) for s in factors("stiff_", "stiff gains, ")]
    return paper + stiff


SWEEP_COLUMNS = ("normal_force_error_rms_after_transient", "surface_position_error_rms_after_transient",
                 "contact_loss_events", "penetration_max")


def _plot_sweep(runs, metrics, out):
    rows = metrics["rows"]
    (out / "sweep.md").write_text(metrics["table"] + "\n")
    names = list(dict.fromkeys(r["setting"] for r in rows))
    f_target, p_target = (metrics["thresholds"][k] for k in ("normal_force_error_rms", "surface_position_error_rms"))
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
                ax[0, j].plot(x[bad] + off, np.full(len(bad), f_target if j == 0 else p_target), "rx",
                              ms=8, mew=2, label=failed_label)
                failed_label = None
        ax[0, j].set_yscale("log")
        ax[0, j].set_xticks(x, names, rotation=40, ha="right", fontsize=7)
        ax[0, j].axhline(f_target if j == 0 else p_target, color="k", ls=":", lw=0.8)
        ax[0, j].set_title(key.replace("_", " "))
        ax[0, j].set_ylabel("RMS normal-force error [N]" if j == 0 else "RMS surface position error [m]")
        ax[0, j].legend(fontsize=7)
    return [save(fig, out / "ur5_sphere_mujoco_sweep.png"), out / "sweep.md"]


@register("ur5-sphere-mujoco-sweep", "robustness of ur5-sphere-mujoco: mass error, noise, stiffness, period",
          reference="issue 7, item 4", replot=_plot_sweep)
def run_sweep(sc: Scenario, progress: bool = False) -> ExampleOutput:
    rows, first = [], []
    settings = sweep_settings(sc)
    for s in settings:
        for ctrl in CONTROLLERS:
            try:
                r, m, _, plant = run_case(sc.with_overrides(s.overrides), ctrl, progress,
                                          description=f"{ctrl} / {s.name}")
                if not first:
                    first[:] = (r, plant, f"{ctrl} / {s.name}")
                row = {"setting": s.name, "controller": ctrl, **{c: m[c] for c in SWEEP_COLUMNS}, "failed": ""}
            except Exception as exc:  # a setting where the loop breaks down is a result, not a crash
                when = " ".join(getattr(exc, "__notes__", []))
                row = {"setting": s.name, "controller": ctrl, **{c: float("nan") for c in SWEEP_COLUMNS},
                       "failed": f"{when}: {type(exc).__name__}: {exc}"[:220]}
            rows.append(row)
    duration = float(sc["duration"])
    metrics = {"rows": rows, "duration": duration, "after_transient": "t >= duration / 2",
               "settings": sc.to_dict(), "sweep_settings": [{"name": s.name, "overrides": list(s.overrides)}
                                                            for s in settings],
               "thresholds": {"normal_force_error_rms": force_target(lam_d_of(sc)),
                              "surface_position_error_rms": POSITION_TARGET}}
    metrics["table"] = sweep_table(rows)
    metrics["runs_total"] = len(rows)
    metrics["runs_failed"] = sum(1 for r in rows if r["failed"])

    return ExampleOutput({}, metrics, scene=(lambda: mujoco_scene(sc, first[0], first[1], f"ur5-sphere-mujoco-sweep: "
                                                                  f"the first run ({first[2]})")) if first else None)


def sweep_table(rows: list[dict]) -> str:
    """A Markdown table of the sweep (failed runs marked **failed** with the reason), and a
    count of the failures below it.

    Parameters
    ----------
    rows : list of dict
        The sweep's rows (``metrics["rows"]``).
    """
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
