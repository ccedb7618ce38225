"""``dual-arm-box`` — two UR5 arms rigidly holding a 2 kg box carry it along a 3-D path while
squeezing it with 30 N: object motion and internal force through the constraint-force subspace
(the paper's third class), on conmech's plant and on MuJoCo.

The model is one MJCF description (:func:`conmech.backends.dual_arm.dual_arm_box_mjcf`): Pinocchio
reads its tree and conmech its two ``<weld>`` equalities as grasps
(:class:`~conmech.backends.pinocchio.LoopWeld`, 6 rows each), MuJoCo reads the whole file (its
welds nearly hard: impedance 0.9999). The box floats: a free joint in MuJoCo, a free flyer in
Pinocchio and in conmech's compiled tree (``q`` 19 entries, its quaternion, ``v`` 18). n = 18
velocity coordinates, k = 12 weld rows, m = 6 degrees of freedom (the box's pose: the chart of
:class:`~conmech.backends.frame_chart.FrameTaskChart` on its centre and its yaw, pitch and roll
from the nominal pose), 12 actuators; the internal forces ``ker G`` have dimension 6. The controller is
:class:`~conmech.control.grasp.GraspController`: the box's pose error obeys eq. 22 on the exact
model and the internal part of the contact forces is regulated to the 30 N squeeze (integral
action on the measured internal force). Runs:

- ``main``: the closed loop on conmech's plant (eq. 4 with the welds, RK4, projection);
- ``mujoco``: the same controller on MuJoCo (:class:`~conmech.backends.mujoco.MjcfPlant`), the
  multipliers measured from MuJoCo's generalized weld force;
- ``mujoco_mass_plus10`` and ``mujoco_mass_minus10``: MuJoCo with the box 10 % heavier or
  lighter than the controller's model.

Reported: the box's pose error and its deviation from eq. 22, the internal-force error (from the
plant's own multipliers on conmech's plant, from MuJoCo's weld forces on MuJoCo), the work of the
internal forces on the box (``G lam_int``, zero), MuJoCo's accelerations against eq. 4, the weld
gaps, the hands' forces and the arms' torques. Needs the 'mujoco' extra (Pinocchio and MuJoCo).
"""

from __future__ import annotations

import numpy as np

from ..control.grasp import grasp_matrices, split_forces
from ..scenario import Scenario
from .base import (
    ExampleOutput,
    declare,
    eq22_deviation,
    main_and_mujoco_runs,
    mass_error_runs,
    qdd_agreement,
    register,
    rms_after,
)
from .plotting import figure, save, semilog_violation
from .scenes import grasp_scene

#: The example's claims: the welds held to round-off on conmech's plant; there the box's error
#: follows eq. 22 up to the zero-order hold (2 % of its initial value at a 1 ms period,
#: proportional to the period) and the plant's internal
#: force stays within 1 % of the 30 N squeeze after the transient; on MuJoCo within 5 %; the
#: logged internal forces do no work on the box (``G E E^T lam = 0``: a check of the factorization, not a
#: measurement); MuJoCo's accelerations equal eq. 4 up to its weld softness.
TARGETS = {"constraint_violation_max": ("<=", 1e-10), "eq22_relative_deviation": ("<=", 2e-2),
           "position_error_final": ("<=", 1e-4), "internal_force_error_rms_after_transient": ("<=", 0.3),
           "mujoco_internal_force_error_rms_after_transient": ("<=", 1.5),
           "mujoco_position_error_rms_last_half": ("<=", 1e-3), "internal_force_work_max": ("<=", 1e-10),
           "mujoco_qdd_relative_difference_max": ("<=", 1e-2)}

#: What counts as the transient [s]: the pose servo's (10 rad/s, critically damped) and the force
#: integral's settling from the start at rest, 1 cm off the path.
TRANSIENT = 1.0

#: The box's mass errors of the extra MuJoCo runs (plant / model).
MASS_ERRORS = {"mujoco_mass_plus10": 1.1, "mujoco_mass_minus10": 0.9}


def _internal(model, res, lam) -> np.ndarray:
    """The internal part ``E E^T lam`` (N, k) of multipliers ``lam`` (N, k) along a run."""
    obj = model.object_coordinates
    out = np.empty_like(lam)
    for i in range(res.t.shape[0]):
        g = grasp_matrices(model.constraint_jacobian(res.q[i]), obj)
        out[i] = split_forces(g, lam[i])[1]
    return out


def _metrics(sc: Scenario, model, runs: dict, mj_plant) -> dict:
    res, mj = runs["main"], runs["mujoco"]
    lam_d = res.signals["lam_int_d"]
    true_int = _internal(model, res, res.lam)  # the plant's own multipliers: no sensor in between
    work = max(float(np.abs(grasp_matrices(model.constraint_jacobian(q), model.object_coordinates).G @ li).max())
               for q, li in zip(res.q[::50], res.signals["lam_int"][::50]))
    act = model.actuated
    mjm = mj.metrics()
    dev, rel = eq22_deviation(sc, res)
    out = {"eq22_max_deviation": dev, "eq22_relative_deviation": rel,
           "internal_force_error_rms_after_transient": rms_after(res.t, true_int - lam_d, TRANSIENT),
           "internal_force_work_max": work,
           "internal_force_dimension": int(res.signals["internal_dim"][0]),
           "squeeze_force_mean_after_transient": float(-np.mean(true_int[res.t >= TRANSIENT, 0])),
           "mujoco_position_error_rms_last_half": mjm["position_error_rms_last_half"],
           "mujoco_position_error_final": mjm["position_error_final"],
           "mujoco_internal_force_error_rms_after_transient": rms_after(mj.t, mj.signals["lam_int_error"], TRANSIENT),
           "mujoco_squeeze_force_mean_after_transient": float(-np.mean(mj.signals["lam_int"][mj.t >= TRANSIENT, 0])),
           "plants_box_difference_max": float(np.abs(mj.signals["phi"] - res.signals["phi"]).max()),
           "mujoco_weld_residual_max": float(np.abs(mj.signals["plant_residual"]).max()),
           "mujoco_qdd_relative_difference_max": qdd_agreement(model, mj_plant, res),
           "hand_force_max": [float(np.linalg.norm(res.lam[:, 6 * i:6 * i + 3], axis=1).max()) for i in range(2)],
           "arm_torque_max_abs": np.abs(res.tau[:, act]).max(axis=0).tolist(),
           "passive_torque_max_abs": float(np.abs(res.tau[:, ~act]).max())}
    for label in MASS_ERRORS:
        r = runs[label]
        out[f"{label}_position_error_rms_last_half"] = r.metrics()["position_error_rms_last_half"]
        out[f"{label}_internal_force_error_rms_after_transient"] = rms_after(r.t, r.signals["lam_int_error"],
                                                                              TRANSIENT)
    return out


UNITS = {"eq22_max_deviation": "m, rad", "eq22_relative_deviation": "-",
         "internal_force_error_rms_after_transient": "N, N m",
         "internal_force_work_max": "N, N m", "internal_force_dimension": "-",
         "squeeze_force_mean_after_transient": "N", "mujoco_position_error_rms_last_half": "m, rad",
         "mujoco_position_error_final": "m, rad", "mujoco_internal_force_error_rms_after_transient": "N, N m",
         "mujoco_squeeze_force_mean_after_transient": "N", "plants_box_difference_max": "m, rad",
         "mujoco_weld_residual_max": "m, rad", "mujoco_qdd_relative_difference_max": "-", "hand_force_max": "N",
         "arm_torque_max_abs": "N m", "passive_torque_max_abs": "N m",
         **{f"{label}_position_error_rms_last_half": "m, rad" for label in MASS_ERRORS},
         **{f"{label}_internal_force_error_rms_after_transient": "N, N m" for label in MASS_ERRORS}}


def _plot(runs, metrics, out):
    res, mj = runs["main"], runs["mujoco"]
    files = []
    fig, ax = figure(1, 3, figsize=(16, 4.4))
    ax[0, 0].remove()
    a3 = fig.add_subplot(1, 3, 1, projection="3d")
    for r, label, style in ((res, "conmech plant", "-"), (mj, "MuJoCo", "--")):
        p = r.signals["phi"]
        a3.plot(p[:, 0], p[:, 1], p[:, 2], style, lw=1.0, label=label)
    pd = res.signals["phi_d"]
    a3.plot(pd[:, 0], pd[:, 1], pd[:, 2], "k:", lw=0.8, label="desired")
    half = 0.6 * float(np.ptp(pd[:, :3], axis=0).max())
    for setter in (a3.set_xlim, a3.set_ylim, a3.set_zlim):
        setter(-half, half)
    a3.set_box_aspect((1, 1, 1))
    a3.set_xlabel("x [m]")
    a3.set_ylabel("y [m]")
    a3.set_zlabel("z [m]")
    a3.set_title("box centre (from its nominal pose)")
    a3.legend(fontsize=7)
    for r, label, style in ((res, "conmech", "-"), (mj, "MuJoCo", "--")):
        ax[0, 1].semilogy(r.t, np.maximum(np.linalg.norm(r.signals["e"][:, :3], axis=1), 1e-12), style,
                          label=f"position [m], {label}")
        ax[0, 1].semilogy(r.t, np.maximum(np.linalg.norm(r.signals["e"][:, 3:], axis=1), 1e-12), style, lw=0.8,
                          label=f"orientation [rad], {label}")
    ax[0, 1].set_xlabel("t [s]")
    ax[0, 1].set_ylabel("|e| [m] or [rad]")
    ax[0, 1].set_title("box pose error")
    ax[0, 1].legend(fontsize=7)
    for label, r in runs.items():
        ax[0, 2].semilogy(r.t, np.maximum(np.linalg.norm(r.signals["lam_int_error"], axis=1), 1e-9),
                          lw=1.0 if label in ("main", "mujoco") else 0.7, label=label)
    ax[0, 2].axhline(1.5, color="k", lw=0.6, ls=":", label="5 % of 30 N")
    ax[0, 2].set_xlabel("t [s]")
    ax[0, 2].set_ylabel("|lam_int - lam_int,d| [N, N m]")
    ax[0, 2].set_title("internal-force error (measured)")
    ax[0, 2].legend(fontsize=7)
    files.append(save(fig, out / "dual_arm_box_tracking.png"))
    fig, ax = figure(1, 3, figsize=(16, 3.8))
    for label, r in runs.items():
        ax[0, 0].plot(r.t, -r.signals["lam_int"][:, 0], lw=1.0 if label in ("main", "mujoco") else 0.7, label=label)
    ax[0, 0].plot(res.t, -res.signals["lam_int_d"][:, 0], "k:", lw=0.8, label="desired")
    ax[0, 0].set_ylim(25.0, 35.0)
    ax[0, 0].set_xlabel("t [s]")
    ax[0, 0].set_ylabel("squeeze [N]")
    ax[0, 0].set_title("left hand's internal force on the box, along x")
    ax[0, 0].legend(fontsize=7)
    for i, hand in enumerate(("left", "right")):
        ax[0, 1].plot(res.t, np.linalg.norm(res.lam[:, 6 * i:6 * i + 3], axis=1), label=f"{hand} hand, force [N]")
        ax[0, 1].plot(res.t, np.linalg.norm(res.lam[:, 6 * i + 3:6 * i + 6], axis=1), lw=0.8,
                      label=f"{hand} hand, torque [N m]")
    ax[0, 1].set_xlabel("t [s]")
    ax[0, 1].set_ylabel("|lambda| [N] or [N m]")
    ax[0, 1].set_title("grasp wrenches (conmech plant)")
    ax[0, 1].legend(fontsize=7)
    semilog_violation(ax[0, 2], res.t, res.constraint_violation, "conmech |H(q)|")
    semilog_violation(ax[0, 2], mj.t, np.abs(mj.signals["plant_residual"]).max(axis=1), "MuJoCo weld error")
    ax[0, 2].set_ylabel("weld error [m, rad]")
    ax[0, 2].set_title("grasps held")
    ax[0, 2].legend(fontsize=7)
    files.append(save(fig, out / "dual_arm_box_forces.png"))
    return files


@register("dual-arm-box", "Two UR5s carrying a 2 kg box along a 3-D path while squeezing it with 30 N, vs MuJoCo",
          reference="the paper's third class (Section II): object motion and internal force, our example",
          replot=_plot)
def run(sc: Scenario, progress: bool = False) -> ExampleOutput:
    """Run the dual-arm scene of ``sc`` on conmech's plant and on MuJoCo, and on MuJoCo with the
    box's mass off by ±10 %.

    Parameters
    ----------
    sc : Scenario
        The ``dual-arm-box`` scenario (shipped file or a file naming the example).
    progress : bool
        Show a progress bar.

    Returns
    -------
    ExampleOutput
    """
    b, mj_sc, mj, runs = main_and_mujoco_runs(sc, progress)
    runs.update(mass_error_runs(sc, mj_sc, "box_mass", 2.0, MASS_ERRORS, progress))
    metrics = runs["main"].metrics()
    metrics.update(_metrics(sc, b.model, runs, mj.plant))
    metrics["settings"] = sc.to_dict()
    declare(metrics, constraint="m, rad", position="m, rad", force="N", extra=UNITS, targets=TARGETS)
    hands = [(f"{side} hand", 6 * i, lambda data, f=b.model.model.getFrameId(f"{side}_tool0"): data.oMf[f].translation)
             for i, side in enumerate(("left", "right"))]
    return ExampleOutput(runs, metrics, scene=lambda: grasp_scene(
        runs["main"], b.model, "dual-arm-box on conmech's plant", contacts=hands, object_frame="box",
        opacity={"box_geom": 0.55}, extra_bodies=lambda qs: _arm_links(b.model, qs)))


def _arm_links(model, qs) -> list:
    """The two UR5s with the visual meshes of example-robot-data's URDF (the MJCF scene carries
    none) at the logged joint angles ``qs[:, :12]``, each placed at its base (the frames
    ``left_base_link`` and ``right_base_link``)."""
    import dataclasses

    import pinocchio as pin

    from ..backends.pinocchio import load_example_robot, load_example_robot_visual
    from ..viewer import pinocchio_bodies

    ur5, visual = load_example_robot("ur5"), load_example_robot_visual("ur5")
    data = model.model.createData()
    pin.framesForwardKinematics(model.model, data, model.posture)
    bodies = []
    for i, side in enumerate(("left", "right")):
        base = data.oMf[model.model.getFrameId(f"{side}_base_link")].homogeneous  # fixed: the arm's mount
        for body in pinocchio_bodies(ur5, np.asarray(qs)[:, 6 * i:6 * i + 6], visual):
            bodies.append(dataclasses.replace(body, name=f"{side}_{body.name}", poses=base @ body.poses))
    return bodies
