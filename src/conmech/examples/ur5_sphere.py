"""Example 3 on a real arm — the UR5 of example-robot-data sliding its flat tool on a sphere.

Full arm dynamics from Pinocchio; the constraint is the flat tool plane (frame ``tool0``,
z = 0) tangent to a sphere of radius 125 mm; the controller is the unified hybrid law
(eq. 20) on the arm's joint space with the contact coordinates eta as the chart
(``dq/deta = J_a^-1 J_eta``, no inverse kinematics), beside the paper's route (eq. 30: the
end-effector law's wrench mapped by ``tau = J_a^T F``). The settings live in the shipped
scenario file ``ur5-sphere.toml`` (``conmech show ur5-sphere``) and every metrics.json repeats
them: the paper's gains (K_v = 10, K_p = 5, K_I = 0.02) and radius; ours: the sphere centre
(0.6125, 0.1, 0.192) m in the base frame, the contact along the circle of latitude 60 deg,
``v_o(t) = pi + 0.5 sin(2 pi t / 8)``, the tool centre at the contact (alpha_f = 0),
psi = pi/2, lambda_d = 2 N, an initial error (0.03, -0.03) rad, (3, -3) mm, 0.05 rad, gravity
on. Needs the 'pinocchio' extra.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..scenario import Scenario, builtin, from_settings, shipped_keys
from ..scenario.build import Built, build, make_controller, make_reference, simulate_scenario, sphere_constraint
from .base import BASELINES, ExampleOutput, baseline_kinds, controller_table, declare, eq22_deviation, register
from .plotting import figure, save
from .sphere import arm_joint_torques, eta_response, gap_panel

#: The shipped scenario of this example (``conmech/scenario/files/ur5-sphere.toml``).
SCENARIO = "ur5-sphere"

_SHIPPED = builtin(SCENARIO)
#: Values of the shipped file, for code that assembles the task by hand (tests, benchmarks): the
#: sphere's centre [m] and radius [m], the gains K_p [1/s^2], K_v [1/s], K_I [1/s] and lambda_d [N].
CENTER = _SHIPPED.array("constraints[0].center")
RHO = float(_SHIPPED["constraints[0].radius"])
KP, KV, KI = (float(_SHIPPED[f"controller.{g}"]) for g in ("kp", "kv", "ki"))
LAM_D = float(_SHIPPED["force.newtons"][0])


def sphere_of(sc: Scenario) -> tuple[np.ndarray, float]:
    """``(center (3,) [m], radius [m])`` of the scenario's flat-tool-on-sphere constraint."""
    _, center, radius = sphere_constraint(sc, ("flat-tool-on-sphere",))
    return center, radius


def lam_d_of(sc: Scenario) -> float:
    """The desired normal force lambda_d [N] of a scenario (``force.newtons``).

    Parameters
    ----------
    sc : Scenario
    """
    return float(sc.array("force.newtons")[0])


def scenario_of(metrics: dict) -> Scenario:
    """The scenario a run recorded in its metrics (:func:`conmech.scenario.from_settings`)."""
    return from_settings(metrics["settings"], metrics.get("scenario", {}).get("source", "metrics.json"))


def ur5_reference(sc: Scenario | None = None):
    """The contact-coordinate reference eta_d(t) of ``[reference]`` (default: the shipped
    ``ur5-sphere``, ``(60 deg, pi + 0.5 sin(2 pi t / 8), 0, 0, pi/2)`` [rad, rad, m, m, rad])."""
    return make_reference(sc if sc is not None else _SHIPPED, 5)


def ur5_scenario(gap_tolerance: float | None = None):
    """``(arm, chart, controller, q0, v0)`` of the shipped ``ur5-sphere`` scenario.

    Parameters
    ----------
    gap_tolerance : float, optional
        Widen the chart around the contact to this gap [m] (``task.gap_tolerance``; see
        :class:`~conmech.contact.charts.FingerOnSphereChart`), for plants with a soft contact.

    Returns
    -------
    arm : PinocchioSystem
    chart : ArmContactChart
    controller : HybridPositionForceController
    q0, v0 : ndarray (6,)
    """
    over = [f"task.gap_tolerance={float(gap_tolerance)!r}"] if gap_tolerance is not None else []
    b = build(builtin(SCENARIO, over))
    return b.model, b.chart, b.controller, b.q0, b.v0


def eq30_torques(sc: Scenario, built: Built, res) -> tuple[np.ndarray, np.ndarray]:
    """The paper's route (eq. 30) along a logged run: the end-effector law of Example 3 (the
    end-effector model of ``[eq30]``, the gains and references of the scenario) gives a wrench F
    at the tool, mapped by ``tau = J_a^T F``. It ignores the arm's own dynamics, which is what
    the comparison with the joint-space law (eq. 20) shows.

    Parameters
    ----------
    sc : Scenario
        The run's scenario.
    built : Built
        What :func:`~conmech.scenario.build.build` made of it (the chart, reference, lambda_d).
    res : SimulationResult
        The run.

    Returns
    -------
    tau30 : ndarray (N, 6)
    cond : ndarray (N,)
        ``cond(J_a)`` at each sample (the chart's singularity measure).
    """
    from ..contact.constraints import FlatFingerOnSphere
    from ..control.interface import Measurement
    from ..dynamics.rigid_body import RigidBody

    chart = built.chart
    center, rho = sphere_of(sc)
    ee = RigidBody(float(sc["eq30.mass"]), sc.array("eq30.inertia"), gravity=float(sc["eq30.gravity"]),
                   constraints=[FlatFingerOnSphere(center, rho)])
    law = make_controller(sc, ee, chart.contact, None, built.reference, built.lam_d, kind="hybrid", metric="model")
    Js = np.empty((res.t.shape[0], 6, 6))
    F = np.empty((res.t.shape[0], 6))
    cond = np.empty(res.t.shape[0])
    for i, (t, q, v) in enumerate(zip(res.t, res.q, res.v)):
        q7, Js[i], _, cond[i] = chart.tool_kinematics(q, v)
        f = ee.constraint_jacobian(q7).T @ res.lam[i]  # the contact wrench on the tool
        F[i] = law(t, q7, Js[i] @ v, Measurement(t, f))
    return arm_joint_torques(Js, F), cond


def tool_points(model, qs, frame: str = "tool0") -> np.ndarray:
    """World positions (F, 3) [m] of ``frame`` over configurations ``qs`` (Pinocchio).

    Parameters
    ----------
    model : pinocchio.Model
    qs : array_like (F, nq)
    frame : str
    """
    import pinocchio as pin

    data, fid = model.createData(), model.getFrameId(frame)
    out = np.empty((len(qs), 3))
    for i, q in enumerate(qs):
        pin.framesForwardKinematics(model, data, q)
        out[i] = data.oMf[fid].translation
    return out


def arm_on_sphere_scene(sc: Scenario, res, model, title: str, bodies: list | None = None):
    """The replay of an arm whose tool slides on the scenario's sphere: the arm (its URDF visual
    meshes, or ``bodies``), the sphere, the contact path so far, and the measured and desired
    normal forces on the sphere [N] at the tool point.

    Parameters
    ----------
    sc : Scenario
        The run's scenario (the robot, the constraint's frame and sphere).
    res : SimulationResult
    model : pinocchio.Model
        The arm's kinematics.
    title : str
    bodies : list of conmech.viewer.Body, optional
        The arm's bodies (default: its URDF visual meshes at the logged joint angles).

    Returns
    -------
    conmech.viewer.Scene
    """
    from ..backends.pinocchio import load_example_robot_visual
    from ..viewer import Arrow, Scene, Trace, frame_indices, pinocchio_bodies, sphere_body

    center, rho = sphere_of(sc)
    idx = frame_indices(res.t)
    qs = res.q[idx]
    P = tool_points(model, qs, sc["constraints[0].frame"])
    n = (P - center) / np.linalg.norm(P - center, axis=1, keepdims=True)  # outward normal
    if bodies is None:
        bodies = pinocchio_bodies(model, qs, load_example_robot_visual(sc["system.robot"]))
    return Scene(times=res.t[idx], bodies=bodies + [sphere_body("sphere", center, rho)],
                 arrows=[Arrow("desired", "desired normal force lambda_d (on the sphere)", P,
                               -n * res.signals["lam_d"][idx, :1], 0x2CA02C, width=2.2, opacity=0.4),
                         Arrow("measured", "measured normal force lambda (on the sphere)", P,
                               -n * res.lam[idx, :1], 0xD62728)],
                 traces=[Trace("contact path", P + 0.002 * n)], title=title)


def _response_figure(res, chart, eta_title: str, path):
    """The eta response, its tracking error and the normal force of an arm-on-sphere run."""
    fig, ax = figure(1, 3, figsize=(16, 3.8))
    eta_response(ax[0, 0], ax[0, 1], res, chart, eta_title, "tracking error", "e = eta - eta_d [rad, m] (see legend)")
    ax[0, 2].plot(res.t, res.lam[:, 0], label="lambda")
    ax[0, 2].plot(res.t, res.signals["lam_d"][:, 0], "--", label="lambda_d")
    ax[0, 2].set_title("normal force [N]")
    ax[0, 2].set_ylabel("lambda [N]")
    for a in ax[0]:
        a.legend(fontsize=7)
        a.set_xlabel("t [s]")
    return save(fig, path)


def _plot_ur5(runs, metrics, out):
    res = runs["main"]
    sc = scenario_of(metrics)
    b = build(sc)
    chart = b.chart
    tau30, _ = eq30_torques(sc, b, res)
    files = []
    t = res.t
    files.append(_response_figure(res, chart, "eta (dotted: eta_d)", out / "ur5_sphere_response.png"))
    fig, ax = figure(1, 2, figsize=(12, 3.6))
    for j in range(6):
        ln = ax[0, 0].plot(t, res.tau[:, j], label=f"tau{j + 1}")
        ax[0, 0].plot(t, tau30[:, j], ":", color=ln[0].get_color(), lw=0.9)
    ax[0, 0].set_title("joint torques: eq. 20 on the arm (solid), eq. 30 J^T F (dotted) [N m]")
    ax[0, 0].legend(fontsize=7, ncol=3)
    ax[0, 0].set_xlabel("t [s]")
    ax[0, 0].set_ylabel("tau [N m]")
    gap_panel(ax[0, 1], res)
    files.append(save(fig, out / "ur5_sphere_torques.png"))
    if len(runs) > 1:
        names = {"main": "geometric (eq. 20)", **dict(BASELINES.values())}
        fig, ax = figure(1, 2, figsize=(12, 3.6))
        for label, r in runs.items():
            e = np.linalg.norm(r.signals["e"], axis=1)
            ax[0, 0].semilogy(r.t, np.maximum(e, 1e-12), label=names[label], lw=0.9)
            ax[0, 1].semilogy(r.t[1:], np.maximum(np.abs(r.lam[1:, 0] - r.signals["lam_d"][1:, 0]), 1e-12),
                              label=names[label], lw=0.9)
        ax[0, 0].set_title("chart error |eta - eta_d| (rad and m mixed)")
        ax[0, 0].set_ylabel("|e| [rad, m]")
        ax[0, 1].set_title("normal-force error |lambda - lambda_d| [N]")
        ax[0, 1].set_ylabel("|lambda - lambda_d| [N]")
        for a in ax[0]:
            a.legend(fontsize=7)
            a.set_xlabel("t [s]")
        files.append(save(fig, out / "ur5_sphere_controllers.png"))
    return files


@register("ur5-sphere", "Example 3 on the UR5 (Pinocchio dynamics): flat tool sliding on a sphere, joint torques",
          reference="Liu & Li 2002, Example 3 carried onto a UR5", replot=_plot_ur5)
def run_ur5(sc: Scenario, progress: bool = False) -> ExampleOutput:
    b = build(sc)
    res = simulate_scenario(sc, b, progress=progress, description="ur5-sphere")
    results = {"main": res}
    for kind in baseline_kinds(sc):
        key = BASELINES[kind][0]
        bb = replace(b, controller=make_controller(sc, b.model, b.chart, b.basis, b.reference, b.lam_d, kind))
        results[key] = simulate_scenario(sc, bb, progress=progress, description=kind)
    tau30, conds = eq30_torques(sc, b, res)
    metrics = res.metrics()
    metrics["eq30_vs_eq20_torque_rms"] = float(np.sqrt(np.mean((tau30 - res.tau) ** 2)))
    metrics["eq20_torque_rms"] = float(np.sqrt(np.mean(res.tau ** 2)))
    metrics["eq22_max_deviation"] = eq22_deviation(sc, res)[0]
    metrics["arm_jacobian_condition_max"] = float(np.max(conds))
    metrics["joint_torque_max_abs"] = np.abs(res.tau).max(axis=0).tolist()
    metrics["settings"] = sc.to_dict()
    if len(results) > 1:
        metrics["comparison"] = controller_table(results, "geometric")
        for key in list(results)[1:]:
            metrics[key] = {k: v for k, v in results[key].metrics().items() if k != "controller"}
            declare(metrics[key], constraint="m", position="rad, m", force="N")

    declare(metrics, constraint="m", position="rad, m", force="N",
            extra={"eq30_vs_eq20_torque_rms": "N m", "eq20_torque_rms": "N m", "eq22_max_deviation": "rad, m",
                   "arm_jacobian_condition_max": "-", "joint_torque_max_abs": "N m"},
            targets={"constraint_violation_max": ("<=", 1e-10), "position_error_final": ("<=", 5e-3),
                     "force_error_final": ("<=", 1e-3), "eq22_max_deviation": ("<=", 1e-3)})
    return ExampleOutput(results, metrics, scene=lambda: arm_on_sphere_scene(
        sc, res, b.plant.model, "ur5-sphere: hybrid position/force control"))


#: The MuJoCo run of ``ur5-moving-sphere`` (the plant of ``ur5-sphere-mujoco``, the sphere a driven
#: body of :class:`conmech.backends.mujoco.SphereObject`, turning at the constraint's ``spin``): its step
#: [s], contact ``solref`` [s, -] and the chart's gap tolerance on the soft contact [m].
MOVING_MUJOCO = {"plant.timestep": 5e-4, "plant.solref": [0.01, 1.0], "task.gap_tolerance": 2e-3}


def moving_mujoco_scenario(sc: Scenario, settings: dict | None = None) -> Scenario:
    """``ur5-moving-sphere``'s scenario with MuJoCo as the plant (:data:`MOVING_MUJOCO`, updated
    with ``settings``)."""
    allowed = {**shipped_keys(sc.to_dict()), "plant.kind": "str", "plant.timestep": "float",
               "plant.solref": "vector", "plant.sphere_spin": "float"}
    chosen = {**MOVING_MUJOCO, **(settings or {})}
    return sc.with_overrides(["plant.kind=mujoco"] + [f"{k}={v!r}" for k, v in chosen.items()], allowed=allowed)


def _chart_difference(chart, a, b) -> np.ndarray:
    """``|a - b|`` per sample (N,) of chart coordinates (N, m), periodic ones wrapped."""
    d = np.asarray(a, float) - np.asarray(b, float)
    for i, per in enumerate(chart.period or ()):
        if per is not None:
            d[:, i] = (d[:, i] + 0.5 * per) % per - 0.5 * per
    return np.abs(d).max(axis=1)


def _plot_moving(runs, metrics, out):
    res = runs["main"]
    sc = scenario_of(metrics)
    b = build(sc)
    files = [_response_figure(res, b.chart, "eta on the moving sphere (dotted: eta_d)",
                              out / "ur5_moving_sphere_response.png")]
    if "mujoco" in runs:
        mj = runs["mujoco"]
        fig, ax = figure(1, 3, figsize=(16, 3.8))
        ax[0, 0].plot(res.t, res.lam[:, 0], label="conmech's plant")
        ax[0, 0].plot(mj.t, mj.lam[:, 0], label="MuJoCo")
        ax[0, 0].plot(res.t, res.signals["lam_d"][:, 0], "--", label="lambda_d")
        ax[0, 0].set_title("normal force on the moving sphere")
        ax[0, 0].set_ylabel("lambda [N]")
        ax[0, 1].semilogy(mj.t, np.maximum(_chart_difference(b.chart, mj.signals["phi"], res.signals["phi"]),
                                           1e-12))
        ax[0, 1].set_title("MuJoCo minus conmech's plant: max |eta difference|")
        ax[0, 1].set_ylabel("[rad, m]")
        ax[0, 2].plot(mj.t, 1e6 * np.maximum(-mj.signals["plant_residual"][:, 0], 0.0))
        ax[0, 2].set_title("MuJoCo: penetration of the soft contact")
        ax[0, 2].set_ylabel("depth [um]")
        for a in ax[0]:
            a.set_xlabel("t [s]")
        ax[0, 0].legend(fontsize=7)
        files.append(save(fig, out / "ur5_moving_sphere_mujoco.png"))
    fig, ax = figure(1, 1, figsize=(6, 4))
    tool = tool_points(b.model.model, res.q)
    centre = np.array([b.chart.at_time(t).contact.center for t in res.t])  # (its trajectory, sway included)
    ax[0, 0].plot(tool[:, 1], tool[:, 0], label="tool point")
    ax[0, 0].plot(centre[:, 1], centre[:, 0], "--", label="sphere centre")
    ax[0, 0].set_xlabel("y [m]")
    ax[0, 0].set_ylabel("x [m]")
    ax[0, 0].set_aspect("equal")
    ax[0, 0].set_title("top view (base frame)")
    ax[0, 0].legend(fontsize=7)
    files.append(save(fig, out / "ur5_moving_sphere_paths.png"))
    return files


@register("ur5-moving-sphere", "Remark 2 on the UR5: the flat tool slides on a sphere moving at 10 cm/s",
          reference="Liu & Li 2002, Remark 2 (rheonomic constraints), on Example 3 carried onto a UR5",
          replot=_plot_moving)
def run_moving(sc: Scenario, progress: bool = False) -> ExampleOutput:
    """Remark 2 on the UR5 (``ur5-moving-sphere``): the flat tool (frame ``tool0``) slides on a
    sphere of radius 125 mm whose centre moves at a constant velocity (ours: 10 cm/s along the
    base y axis from (0.6125, -0.05, 0.192) m) and which turns at 0.5 rad/s about the vertical
    through its centre, a rheonomic constraint
    (:class:`conmech.backends.pinocchio.MovingFlatToolOnSphere`; the turn leaves a frictionless
    flat tool's constraint as it is). The chart is the eta-chart of the moving, turning sphere
    (``ArmContactChart(velocity=, spin=)``: eta on the material sphere, so the tool's path rides
    with the surface); the controller is eq. 20 with the paper's
    gains, taking model and chart at each sample's time, pressing 2 N; conmech's compiled plant
    (the moving sphere in the tree). Reported: the constraint residuals ``|H|`` and ``|A v + a|``, the
    deviation from eq. 22, the force error. The settings are in ``ur5-moving-sphere.toml``
    (``conmech show ur5-moving-sphere``).

    The same controller then runs on MuJoCo (run ``mujoco``, :data:`MOVING_MUJOCO`): the plant of
    ``ur5-sphere-mujoco`` (frictionless soft contact), the sphere a driven body travelling at the
    same velocity and turning at the same 0.5 rad/s about the vertical. Reported beside: its normal-force
    error after the transient (``t >= duration / 2``; target 5 % of lambda_d), contact losses,
    penetration, and how far its contact coordinates stay from those on conmech's plant. Needs the
    'pinocchio' and 'mujoco' extras.
    """
    res = simulate_scenario(sc, progress=progress, description="ur5-moving-sphere")
    mj_sc = moving_mujoco_scenario(sc)
    mj_b = build(mj_sc)
    mj = simulate_scenario(mj_sc, mj_b, progress=progress, description="ur5-moving-sphere (MuJoCo)")
    metrics = res.metrics()
    metrics["eq22_max_deviation"], metrics["eq22_relative_deviation"] = eq22_deviation(sc, res)
    half = mj.t >= 0.5 * float(sc["duration"])
    fe = mj.lam[:, 0] - mj.signals["lam_d"][:, 0]
    contact = (mj.signals["plant_contacts"] > 0) & (mj.lam[:, 0] > 0)
    gap = mj.signals["plant_residual"][:, 0]
    metrics.update({
        "mujoco_force_error_rms_after_transient": float(np.sqrt(np.mean(fe[half] ** 2))),
        "mujoco_contact_loss_events": int(np.sum(contact[:-1] & ~contact[1:])),
        "mujoco_penetration_max": float(max(0.0, -gap.min())),
        "plants_eta_difference_max": float(_chart_difference(mj_b.chart, mj.signals["phi"],
                                                             res.signals["phi"]).max()),
        "mujoco_real_time_factor": mj.metrics()["real_time_factor"]})
    metrics["settings"] = sc.to_dict()
    declare(metrics, constraint="m", position="rad, m", force="N",
            extra={"eq22_max_deviation": "rad, m", "eq22_relative_deviation": "-",
                   "mujoco_force_error_rms_after_transient": "N", "mujoco_contact_loss_events": "-",
                   "mujoco_penetration_max": "m", "plants_eta_difference_max": "rad, m",
                   "mujoco_real_time_factor": "-"},
            targets={"constraint_violation_max": ("<=", 1e-10), "velocity_violation_max": ("<=", 1e-9),
                     "eq22_relative_deviation": ("<=", 2e-2),
                     "mujoco_force_error_rms_after_transient": ("<=", 0.05 * lam_d_of(sc)),
                     "mujoco_contact_loss_events": ("<=", 0), "plants_eta_difference_max": ("<=", 1e-3)})
    return ExampleOutput({"main": res, "mujoco": mj}, metrics)  # no replay yet: the scene's sphere is fixed

