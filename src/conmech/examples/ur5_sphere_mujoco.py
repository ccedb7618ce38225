"""``ur5-sphere`` with MuJoCo as the plant (issue 7): physics conmech did not write.

The controller is the one of ``ur5-sphere`` (eq. 20 on the UR5's joint space, the
Pinocchio model, the eta-chart, paper gains), unchanged. The plant is MuJoCo: the UR5
imported from the example-robot-data URDF, a thin box as the flat tool on ``tool0``, the
sphere as a geom, a frictionless soft contact (condim 1, ``solref`` (0.01 s, 1.0),
MuJoCo's default ``solimp``), Euler steps of 0.5 ms, torques applied as
``qfrc_applied``. The force sensor sees MuJoCo's contact force mapped to joint space.
The settings live in the shipped scenario file ``ur5-sphere-mujoco.toml``
(``conmech show ur5-sphere-mujoco``); every metrics.json repeats them.

Reported: position error along the sphere (distance of the contact point to its desired
point), the tool-side contact-point error, the normal-force error, contact-loss events,
the penetration depth; the Euclidean Raibert–Craig baseline and Khatib's operational-space
controller (same gains) on the same plant beside it (the file's ``baseline``: ``"both"``, one of
them, or ``"none"`` for ``[controller]`` alone). The robustness
sweep over model mass error, sensor noise, contact stiffness, control period and joint
damping, with seeds, is the shipped sweep file ``ur5-sphere-mujoco-sweep``
(``conmech sweep ur5-sphere-mujoco-sweep``, :mod:`conmech.sweep`). "After the transient"
means the second half of the run (``t >= duration / 2``). Needs the 'pinocchio' and 'mujoco'
extras.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..scenario import Scenario
from ..scenario.build import build, make_controller, simulate_scenario
from .base import BASELINES, ExampleOutput, baseline_kinds, declare, register
from .plotting import figure, save
from .ur5_sphere import arm_on_sphere_scene, lam_d_of, scenario_of

#: Targets of issue 7 (after the transient): the RMS normal-force error as a fraction of
#: lambda_d, and the RMS surface position error [m].
FORCE_TARGET_RELATIVE, POSITION_TARGET = 0.05, 1e-3



def force_target(lam_d: float) -> float:
    """The RMS normal-force error target [N]: 5 % of lambda_d.

    Parameters
    ----------
    lam_d : float
        The desired normal force [N].
    """
    return FORCE_TARGET_RELATIVE * lam_d


def run_case(sc: Scenario, controller: str | None = None, progress: bool = False, description: str | None = None):
    """One MuJoCo run of a scenario: ``(result, contact metrics, chart, plant)``.

    Parameters
    ----------
    sc : Scenario
        A MuJoCo-plant scenario (``ur5-sphere-mujoco`` with overrides, say).
    controller : {None, "raibert-craig", "operational-space"}
        None: the scenario's ``[controller]`` (eq. 20 in the shipped file); a baseline of
        :data:`conmech.examples.base.BASELINES` with the same gains.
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
    if controller is not None and controller not in BASELINES:
        raise ValueError(f"controller must be None ([controller]) or one of {', '.join(map(repr, BASELINES))}, got "
                         f"{controller!r}")
    b = build(sc)
    if controller is not None:
        b = replace(b, controller=make_controller(sc, b.model, b.chart, b.basis, b.reference, b.lam_d,
                                                  kind=controller))
    res = simulate_scenario(sc, b, progress=progress, description=description)
    return res, contact_metrics(b.chart, res, lam_d_of(sc)), b.chart, b.plant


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
    main = metrics.get("settings", {}).get("controller", {}).get("kind", "hybrid")
    label = {"hybrid": "geometric (eq. 20)"}.get(main, main)
    pairs = [(runs["main"], label)] + [(runs[key], name) for key, name in BASELINES.values() if key in runs]
    res = runs["main"]
    chart = build(scenario_of(metrics)).chart
    f_target, p_target = (metrics["thresholds"][k] for k in ("normal_force_error_rms", "surface_position_error_rms"))
    t = res.t
    fig, ax = figure(2, 2, figsize=(13, 7))
    for r, name in pairs:
        ax[0, 0].semilogy(t, np.maximum(surface_errors(chart, r)[0], 1e-9), label=name)
        # the force error from t_1 (t_0 is under zero torque)
        ax[0, 1].semilogy(t[1:], np.maximum(np.abs(r.lam[1:, 0] - r.signals["lam_d"][1:, 0]), 1e-9), label=name)
        ax[1, 0].plot(t, 1e6 * np.maximum(-r.signals["plant_residual"][:, 0], 0), label=name)
    ax[0, 0].axhline(p_target, color="k", ls=":", lw=0.8, label=f"{1e3 * p_target:g} mm")
    ax[0, 0].set_title("contact-point error on the sphere [m]")
    ax[0, 0].set_ylabel("|p_o - p_o,d| [m]")
    ax[0, 1].axhline(f_target, color="k", ls=":", lw=0.8, label=f"{100 * FORCE_TARGET_RELATIVE:g} % of lambda_d")
    ax[0, 1].set_title("|normal force - lambda_d| (MuJoCo contact force) [N]")
    ax[0, 1].set_ylabel("|lambda - lambda_d| [N]")
    ax[1, 0].set_title("penetration depth [um]")
    ax[1, 0].set_ylabel("penetration [um]")
    for j in range(6):
        ax[1, 1].plot(t, res.tau[:, j], label=f"tau{j + 1}")
    ax[1, 1].set_title(f"joint torques, {pairs[0][1]} [N m]")
    ax[1, 1].set_ylabel("tau [N m]")
    for a in ax.ravel():
        a.legend(fontsize=7)
        a.set_xlabel("t [s]")
    return [save(fig, out / "ur5_sphere_mujoco.png")]


@register("ur5-sphere-mujoco",
          "ur5-sphere with MuJoCo as the plant (soft contact), beside Raibert-Craig and Khatib's OSC",
          reference="issue 7: Example 3 on a UR5 against an independent engine",
          replot=_plot_mujoco)
def run_mujoco(sc: Scenario, progress: bool = False) -> ExampleOutput:
    baselines = baseline_kinds(sc)
    kind = sc.get("controller.kind", "hybrid")
    res, m_main, _, plant = run_case(sc, None, progress, description=kind)
    f_target = force_target(lam_d_of(sc))
    metrics = res.metrics()
    metrics.update(m_main)
    results = {"main": res}
    for baseline in baselines:
        key = BASELINES[baseline][0]
        res_b, m_b, _, _ = run_case(sc, baseline, progress, description=baseline)
        metrics[key] = {**{k: v for k, v in res_b.metrics().items() if k != "controller"}, **m_b}
        declare(metrics[key], constraint="m", position="rad, m", force="N", extra=MUJOCO_UNITS)
        results[key] = res_b
    metrics["plant"] = res.info["plant"]
    metrics["settings"] = sc.to_dict()
    declare(metrics, constraint="m", position="rad, m", force="N", extra=MUJOCO_UNITS,
            targets={"normal_force_error_rms_after_transient": ("<=", f_target),
                     "surface_position_error_rms_after_transient": ("<=", POSITION_TARGET),
                     "contact_loss_events": ("<=", 0)})
    return ExampleOutput(results, metrics, scene=lambda: mujoco_scene(
        sc, res, plant, f"{sc.name}: the MuJoCo plant ({kind} controller)"))
