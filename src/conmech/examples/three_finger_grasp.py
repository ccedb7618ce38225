"""``three-finger-grasp`` — three 3-DOF fingers turn a ball they hold by frictional point contacts
that roll: object motion and internal force through the constraint-force subspace (the paper's
third class), on conmech's plant and on MuJoCo with Coulomb friction.

The model (:class:`~conmech.backends.three_finger.ThreeFingerGrasp`) is the hand of the URDF
shipped with conmech and a free ball of radius 35 mm (a free joint in MuJoCo, a free flyer in
Pinocchio and conmech's compiled tree), one MJCF description read by Pinocchio and MuJoCo. Each
fingertip rolls on the ball without slipping (:class:`~conmech.backends.pinocchio.RollingSpheres`:
3 rows at the current contact point, the tangential ones nonholonomic), as MuJoCo's ``condim 3``
contacts do while they stick. n = 15 velocity coordinates (``q`` 16), k = 9 contact rows, 9
actuators; the internal forces ``ker G`` have dimension 3 (the squeezes between the fingers).
With nonholonomic contacts no chart parametrizes the constraint set: the ball's own pose — its
centre and yaw, pitch, roll, from its configuration — is the task and the fingers' accelerations
follow from the contact rows (:class:`~conmech.control.grasp.GraspController` without a chart).
The controller tracks the ball's pose (eq. 22 on the exact model, sample by sample; K_p = 400,
K_v = 40), regulates the internal part of a 3 N squeeze along each normal with integral action,
and keeps the commanded forces inside the friction cones (mu = 0.8, margin 0.05 N). Runs:

- ``main``: the closed loop on conmech's plant (eq. 4 with the rolling rows, RK4);
- ``mujoco``: the same controller on MuJoCo (:class:`~conmech.backends.mujoco.MjcfPlant` with the
  fingertip–ball contact pairs: soft frictional contacts, elliptic cones, mu = 0.8), the contact
  forces measured from MuJoCo's generalized contact force;
- ``mujoco_mass_plus10`` and ``mujoco_mass_minus10``: MuJoCo with the ball 10 % heavier or lighter
  than the controller's model.

Reported: the contacts' gaps on conmech's plant (no holonomic rows to project on: the normal rows
hold at velocity level), the ball's position and orientation errors after the transient (``t >= 1 s``, the
reference starts moving from the grasp), the internal-force error as a fraction of its
reference, contact losses, the fingertips' slip speed, the friction-cone margins of MuJoCo's
contact forces, and how far the two plants' balls stay apart. The deviation from eq. 22 over a
run is the zero-order hold's: proportional to the control period (the fingers are light; the
tests check it). Needs the 'mujoco' extra (Pinocchio and MuJoCo).
"""

from __future__ import annotations

import numpy as np

from ..control.grasp import friction_cone_margins, grasp_matrices, split_forces
from ..scenario import Scenario
from ..scenario.build import build
from .base import ExampleOutput, declare, main_and_mujoco_runs, mass_error_runs, register, rms_after
from .plotting import figure, save
from .scenes import grasp_scene

#: The transient [s]: the reference starts moving from the grasp at rest (an initial velocity error
#: decaying at the servo's 20 rad/s).
TRANSIENT = 1.0
#: MuJoCo runs with the ball's mass off by these factors.
MASS_ERRORS = {"mujoco_mass_plus10": 1.1, "mujoco_mass_minus10": 0.9}

#: The example's claims: on conmech's plant the contacts stay closed (|gap| <= 1 um: the normal rows
#: are held at velocity level); on MuJoCo the ball is never dropped (no contact lost, also with its mass
#: off by 10 %), the internal force's RMS error after the transient is within 5 % of its reference,
#: every contact force stays inside its friction cone; the ball tracks within 1 mm and 10 mrad RMS
#: after the transient on both plants (within 5 mm with the mass error: the pose servo has no
#: integral), and the two plants' balls stay within 1 mm and 10 mrad of each other.
TARGETS = {"contact_gap_max": ("<=", 1e-6), "mujoco_internal_force_error_relative": ("<=", 0.05),
           "mujoco_contact_loss_events": ("<=", 0),
           "mujoco_cone_margin_min": (">=", 0.0),
           "position_error_rms_after_transient": ("<=", 1e-3), "orientation_error_rms_after_transient": ("<=", 1e-2),
           "mujoco_position_error_rms_after_transient": ("<=", 1e-3),
           "mujoco_orientation_error_rms_after_transient": ("<=", 1e-2),
           "plants_position_difference_max": ("<=", 1e-3), "plants_orientation_difference_max": ("<=", 1e-2),
           **{f"{label}_contact_loss_events": ("<=", 0) for label in MASS_ERRORS},
           **{f"{label}_position_error_rms_after_transient": ("<=", 5e-3) for label in MASS_ERRORS}}

UNITS = {"contact_gap_max": "m", "position_error_rms_after_transient": "m",
         "orientation_error_rms_after_transient": "rad",
         "internal_force_error_relative": "-", "commanded_cone_margin_min": "N", "squeeze_max": "-",
         "mujoco_position_error_rms_after_transient": "m", "mujoco_orientation_error_rms_after_transient": "rad",
         "mujoco_internal_force_error_relative": "-", "mujoco_internal_force_error_rms_after_transient": "N",
         "mujoco_contact_loss_events": "-", "mujoco_slip_speed_max": "m/s", "mujoco_cone_margin_min": "N",
         "mujoco_normal_force_range": "N", "plants_position_difference_max": "m",
         "plants_orientation_difference_max": "rad", "finger_torque_max_abs": "N m",
         **{f"{label}_position_error_rms_after_transient": "m" for label in MASS_ERRORS},
         **{f"{label}_orientation_error_rms_after_transient": "rad" for label in MASS_ERRORS},
         **{f"{label}_internal_force_error_relative": "-" for label in MASS_ERRORS},
         **{f"{label}_contact_loss_events": "-" for label in MASS_ERRORS}}


def _transient_end(t) -> float:
    """Where the transient ends [s]: :data:`TRANSIENT` (the second half of a shorter run)."""
    return min(TRANSIENT, 0.5 * float(t[-1]))


def _rms_after(t, x) -> float:
    """RMS after the transient of the norms of the rows of ``x``."""
    return rms_after(t, x, _transient_end(t))


def _loss_events(contacts) -> int:
    """How many times the count of touching contacts drops below all three."""
    touching = np.asarray(contacts) >= 9
    return int(np.sum(touching[:-1] & ~touching[1:]))


def _relative_internal_error(res) -> float:
    """RMS internal-force error after the transient over the RMS of its reference."""
    return _rms_after(res.t, res.signals["lam_int_error"]) / _rms_after(res.t, res.signals["lam_int_d"])


def contact_kinematics(model, res) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per sample and contact: the slip speed (the tangential velocity of the fingertip's material
    point at the contact relative to the ball's) [m/s], the normal force on the ball [N] and the
    friction-cone margin ``mu f_n - |f_t|`` [N] of the run's contact forces (``res.lam``: the force
    on each fingertip), each (N, 3)."""
    N = res.t.shape[0]
    slip, normal, margin = np.empty((N, 3)), np.empty((N, 3)), np.empty((N, 3))
    for i in range(N):
        nrm = model.contact_normals(res.q[i])  # inward, on the ball
        rel = (model.constraint_jacobian(res.q[i]) @ res.v[i]).reshape(3, 3)
        slip[i] = np.linalg.norm(rel - np.einsum("ij,ij->i", rel, nrm)[:, None] * nrm, axis=1)
        f = -np.nan_to_num(res.lam[i].reshape(3, 3))  # on the ball
        normal[i] = np.einsum("ij,ij->i", f, nrm)
        margin[i] = friction_cone_margins(f, nrm, model.geometry.mu)
    return slip, normal, margin


def contact_gaps(model, res, every: int = 50) -> np.ndarray:
    """The gaps ``d - r_tip - r_ball`` (M, 3) [m] of the rolling contacts at every ``every``-th
    sample of a run (negative: penetration)."""
    rows = []
    for i in range(0, res.t.shape[0], every):
        data = model.frame_placements(res.q[i])
        rows.append([c.gap(data) for c in model.constraints])
    return np.array(rows)


def _metrics(model, runs: dict) -> dict:
    res, mj = runs["main"], runs["mujoco"]
    out: dict = {"contact_gap_max": float(np.abs(contact_gaps(model, res)).max())}
    for prefix, r in (("", res), ("mujoco_", mj)):
        e = r.signals["e"]
        out[f"{prefix}position_error_rms_after_transient"] = _rms_after(r.t, e[:, :3])
        out[f"{prefix}orientation_error_rms_after_transient"] = _rms_after(r.t, e[:, 3:])
        out[f"{prefix}internal_force_error_relative"] = _relative_internal_error(r)
    out["commanded_cone_margin_min"] = float(res.signals["cone_margin"].min())
    out["squeeze_max"] = float(max(r.signals["squeeze"].max() for r in runs.values()))
    out["mujoco_internal_force_error_rms_after_transient"] = _rms_after(mj.t, mj.signals["lam_int_error"])
    out["mujoco_contact_loss_events"] = _loss_events(mj.signals["plant_contacts"])
    sel = mj.t >= _transient_end(mj.t)
    slip, normal, margin = contact_kinematics(model, mj)
    out["mujoco_slip_speed_max"] = float(slip[sel].max())
    out["mujoco_cone_margin_min"] = float(margin[1:].min())  # the first sample: before MuJoCo's contacts act
    out["mujoco_normal_force_range"] = [float(normal[1:].min()), float(normal[1:].max())]
    diff = np.abs(mj.signals["phi"] - res.signals["phi"])
    out["plants_position_difference_max"] = float(diff[:, :3].max())
    out["plants_orientation_difference_max"] = float(diff[:, 3:].max())
    out["finger_torque_max_abs"] = float(np.abs(res.tau[:, model.actuated]).max())
    for label in MASS_ERRORS:
        r = runs[label]
        out[f"{label}_position_error_rms_after_transient"] = _rms_after(r.t, r.signals["e"][:, :3])
        out[f"{label}_orientation_error_rms_after_transient"] = _rms_after(r.t, r.signals["e"][:, 3:])
        out[f"{label}_internal_force_error_relative"] = _relative_internal_error(r)
        out[f"{label}_contact_loss_events"] = _loss_events(r.signals["plant_contacts"])
    # the internal forces the logged measurement holds do no work on the ball (a check of the split)
    g = grasp_matrices(model.constraint_jacobian(mj.q[-1]), model.object_coordinates)
    out["internal_force_work_check"] = float(np.abs(g.G @ split_forces(g, mj.signals["lam_int"][-1])[1]).max())
    return out


def _plot(runs, metrics, out):
    sc = _scenario_of(metrics)
    model = build(sc).model
    res, mj = runs["main"], runs["mujoco"]
    files = []
    fig, ax = figure(1, 3, figsize=(16, 4.0))
    for label, r in runs.items():
        lw = 1.0 if label in ("main", "mujoco") else 0.7
        name = "conmech plant" if label == "main" else label
        ax[0, 0].semilogy(r.t, np.maximum(1e3 * np.linalg.norm(r.signals["e"][:, :3], axis=1), 1e-9), lw=lw,
                          label=name)
        ax[0, 1].semilogy(r.t, np.maximum(1e3 * np.linalg.norm(r.signals["e"][:, 3:], axis=1), 1e-9), lw=lw,
                          label=name)
        ax[0, 2].semilogy(r.t, np.maximum(np.linalg.norm(r.signals["lam_int_error"], axis=1), 1e-9), lw=lw,
                          label=name)
    ax[0, 0].set_title("ball position error")
    ax[0, 0].set_ylabel("|e_x| [mm]")
    ax[0, 1].set_title("ball orientation error (yaw, pitch, roll)")
    ax[0, 1].set_ylabel("|e_R| [mrad]")
    ref = float(np.sqrt(np.mean(np.sum(res.signals["lam_int_d"] ** 2, axis=1))))
    ax[0, 2].axhline(0.05 * ref, color="k", lw=0.6, ls=":", label="5 % of the reference")
    ax[0, 2].set_title("internal-force error (measured)")
    ax[0, 2].set_ylabel("|lam_int - lam_int,d| [N]")
    for a in ax[0]:
        a.set_xlabel("t [s]")
        a.legend(fontsize=7)
    files.append(save(fig, out / "three_finger_grasp_tracking.png"))
    fig, ax = figure(1, 3, figsize=(16, 3.8))
    slip, normal, margin = contact_kinematics(model, mj)
    normal_main = contact_kinematics(model, res)[1]
    for i in range(3):
        ln = ax[0, 0].plot(mj.t[1:], normal[1:, i], label=f"finger {i + 1}, MuJoCo")
        ax[0, 0].plot(res.t[1:], normal_main[1:, i], ":", color=ln[0].get_color(),
                      label=f"finger {i + 1}, conmech plant")
        ax[0, 1].plot(mj.t[1:], margin[1:, i], label=f"finger {i + 1}")
        ax[0, 2].semilogy(mj.t[1:], np.maximum(1e3 * slip[1:, i], 1e-9), label=f"finger {i + 1}")
    ax[0, 0].set_title("normal force on the ball")
    ax[0, 0].set_ylabel("f_n [N]")
    ax[0, 1].axhline(0.0, color="k", lw=0.6)
    ax[0, 1].set_title("friction-cone margin of MuJoCo's forces (mu = 0.8)")
    ax[0, 1].set_ylabel("mu f_n - |f_t| [N]")
    ax[0, 2].set_title("slip speed at the contacts (MuJoCo)")
    ax[0, 2].set_ylabel("|v_t| [mm/s]")
    for a in ax[0]:
        a.set_xlabel("t [s]")
        a.legend(fontsize=6)
    files.append(save(fig, out / "three_finger_grasp_contacts.png"))
    return files


def _scenario_of(metrics: dict) -> Scenario:
    from ..scenario import from_settings

    return from_settings(metrics["settings"], metrics.get("scenario", {}).get("source", "metrics.json"))


@register("three-finger-grasp", "Three 3-DOF fingers turning a ball held by rolling frictional point contacts, "
          "vs MuJoCo", reference="the paper's third class (Section II): a multifingered hand, our example",
          replot=_plot)
def run(sc: Scenario, progress: bool = False) -> ExampleOutput:
    """Run the hand of ``sc`` on conmech's plant and on MuJoCo, and on MuJoCo with the ball's mass
    off by ±10 %.

    Parameters
    ----------
    sc : Scenario
        The ``three-finger-grasp`` scenario (shipped file or a file naming the example).
    progress : bool
        Show a progress bar.

    Returns
    -------
    ExampleOutput
    """
    b, mj_sc, _, runs = main_and_mujoco_runs(sc, progress)
    runs.update(mass_error_runs(sc, mj_sc, "ball_mass", 0.1, MASS_ERRORS, progress))
    metrics = runs["main"].metrics()
    metrics.update(_metrics(b.model, runs))
    metrics["settings"] = sc.to_dict()
    declare(metrics, constraint="m", position="m, rad", force="N",
            extra={**UNITS, "internal_force_work_check": "N"}, targets=TARGETS)
    contacts = [(f"finger {i + 1}", 3 * i, lambda data, c=c: c.contact_point(data)[0])
                for i, c in enumerate(b.model.constraints)]
    return ExampleOutput(runs, metrics, scene=lambda: grasp_scene(
        runs["mujoco"], b.model, "three-finger-grasp on MuJoCo", contacts=contacts, object_frame="ball",
        opacity={"ball_geom": 0.55}, extra_bodies=_hand_links))


def _hand_links(qs) -> list:
    """The URDF's visual cylinders (palm and finger links) at the fingers' joint angles ``qs[:, :9]``."""
    import pinocchio as pin

    from ..backends.three_finger import HAND_URDF
    from ..viewer import pinocchio_bodies

    hand, _, visual = pin.buildModelsFromUrdf(str(HAND_URDF))
    return pinocchio_bodies(hand, np.asarray(qs)[:, :hand.nq], visual)
