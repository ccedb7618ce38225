"""``panda-cylinder`` — the Panda's flat tool held on a cylinder (a line contact, 2 rows) while the
contact line slides along a helix and the tool presses with 5 N, on conmech's plant and on MuJoCo.

The constraint is :class:`~conmech.backends.pinocchio.FlatToolOnCylinder`: the cylinder's axis
``rho`` in front of the tool face and parallel to it (two holonomic rows, compiled in the tree
kernels); its multipliers are the normal force [N] and the moment across the contact line [N m].
The chart is :class:`~conmech.backends.frame_chart.FrameTaskChart` on the cylinder's contact
coordinates (where the contact line is around the axis, the tool along the axis and across the
line, its yaw) and the Panda's third joint (its redundancy), built by the library; the controller
is the unified hybrid law (eq. 20) on the joint space. The helix: ``theta = 0.35 sin(w t)`` rad and
``axial = 0.08 sin(w t)`` m together, one back-and-forth in 6 s.

The same controller then runs with MuJoCo as the plant (``plant.kind = "mujoco"``): the Panda
from the example-robot-data URDF, a thin box as the tool on ``panda_hand_tcp``, a cylinder geom,
frictionless soft contact (condim 1, ``solref`` (0.01 s, 1.0)); MuJoCo's box–cylinder collision
gives two contacts at the ends of the contact segment, and the plant reports the multipliers that
give their wrench. Reported: eq. 22 on conmech's plant (``e'' + K_v e' + K_p e = 0`` up to the 1 ms
zero-order hold), the contact point's path error on the cylinder, the normal force and the moment,
contact losses and penetration on MuJoCo. The settings live in the shipped scenario file
``panda-cylinder.toml`` (``conmech show panda-cylinder``). Needs the 'mujoco' extra (Pinocchio and
MuJoCo).
"""

from __future__ import annotations

import numpy as np

from ..scenario import Scenario
from .base import ExampleOutput, declare, eq22_deviation, main_and_mujoco_runs, register, rms_after
from .plotting import figure, joint_torques, save, semilog_violation

#: The example's claims. conmech's plant: the contact held to round-off, the helix and the force
#: converged, eq. 22 followed to 2 % of the initial error (the zero-order hold's first-order
#: deviation at 1 ms). MuJoCo (after the transient, t >= 1 s): the contact point within 1 mm of
#: its path, the normal force within 5 % of 5 N, never a lost contact.
TARGETS = {"constraint_violation_max": ("<=", 1e-10), "contact_path_error_rms_last_half": ("<=", 1e-4),
           "normal_force_error_rms_last_half": ("<=", 0.05), "eq22_relative_deviation": ("<=", 2e-2),
           "mujoco_contact_path_error_rms_after_transient": ("<=", 1e-3),
           "mujoco_normal_force_error_rms_relative": ("<=", 0.05), "mujoco_contact_loss_events": ("<=", 0)}
#: Where MuJoCo's transient is over [s] (the start is 20 mrad and 5 mm off the path; a shorter run
#: is judged over its second half).
TRANSIENT = 1.0
UNITS = {"eq22_max_deviation": "rad, m, m, rad, rad", "eq22_relative_deviation": "-",
         "contact_path_error_rms_last_half": "m", "contact_path_error_max": "m",
         "normal_force_error_rms_last_half": "N", "moment_max_abs": "N m", "joint_torque_max_abs": "N m",
         "mujoco_contact_path_error_rms_after_transient": "m", "mujoco_normal_force_error_rms_after_transient": "N",
         "mujoco_normal_force_error_rms_relative": "-", "mujoco_contact_loss_events": "-",
         "mujoco_penetration_max": "m", "mujoco_tilt_max": "-", "mujoco_moment_max_abs_after_transient": "N m"}


def _cylinder(sc: Scenario):
    """The scenario's cylinder constraint (the first ``flat-tool-on-cylinder``)."""
    from ..backends.pinocchio import FlatToolOnCylinder

    c = next(c for c in sc["constraints"] if c["kind"] == "flat-tool-on-cylinder")
    return FlatToolOnCylinder(c["frame"], c["position"], c["axis"], c["radius"], c.get("zero"))


def contact_points(con, theta, axial) -> np.ndarray:
    """Points of the cylinder at the contact coordinates ``(theta, axial)`` (N,) each: the points
    of the contact line at the tool origin's place along the axis (N, 3) [m].

    Parameters
    ----------
    con : FlatToolOnCylinder
    theta, axial : array_like (N,)
        [rad], [m].
    """
    c, a, e1 = con.cylinder[:3], con.cylinder[3:6], con.cylinder[6:9]
    e2 = np.cross(a, e1)
    th, ax = np.asarray(theta, float)[:, None], np.asarray(axial, float)[:, None]
    return c + con.radius * (np.cos(th) * e1 + np.sin(th) * e2) + ax * a


def path_error(con, res) -> np.ndarray:
    """Per sample, the distance [m] between the contact point and its desired point on the cylinder."""
    phi, phid = res.signals["phi"], res.signals["phi_d"]
    return np.linalg.norm(contact_points(con, phi[:, 0], phi[:, 1]) - contact_points(con, phid[:, 0], phid[:, 1]),
                          axis=1)


def _metrics(sc: Scenario, runs) -> dict:
    con = _cylinder(sc)
    res, mj = runs["main"], runs["mujoco"]
    dev, rel = eq22_deviation(sc, res)
    half = slice(res.t.shape[0] // 2, None)
    path = path_error(con, res)
    fn = res.lam[:, 0] - res.signals["lam_d"][:, 0]
    out = {"eq22_max_deviation": dev, "eq22_relative_deviation": rel,
           "contact_path_error_rms_last_half": float(np.sqrt(np.mean(path[half] ** 2))),
           "contact_path_error_max": float(path.max()),
           "normal_force_error_rms_last_half": float(np.sqrt(np.mean(fn[half] ** 2))),
           "moment_max_abs": float(np.abs(res.lam[:, 1]).max()),
           "joint_torque_max_abs": np.abs(res.tau).max(axis=0).tolist()}
    t0 = min(TRANSIENT, 0.5 * float(mj.t[-1]))  # (a short run: its second half)
    after = mj.t >= t0
    fe = mj.lam[:, 0] - mj.signals["lam_d"][:, 0]
    lam_d = float(np.abs(mj.signals["lam_d"][-1, 0]))
    touching = (mj.signals["plant_contacts"] > 0) & (mj.lam[:, 0] > 0)
    gap = mj.signals["plant_residual"]
    out.update({
        "mujoco_contact_path_error_rms_after_transient": rms_after(mj.t, path_error(con, mj)[:, None], t0),
        "mujoco_normal_force_error_rms_after_transient": rms_after(mj.t, fe[:, None], t0),
        "mujoco_normal_force_error_rms_relative": rms_after(mj.t, fe[:, None], t0) / lam_d,
        "mujoco_contact_loss_events": int(np.sum(touching[:-1] & ~touching[1:])),
        "mujoco_penetration_max": float(max(0.0, -gap[:, 0].min())),
        "mujoco_tilt_max": float(np.abs(gap[:, 1]).max()),
        "mujoco_moment_max_abs_after_transient": float(np.abs(mj.lam[after, 1]).max())})
    return out


def _plot(runs, metrics, out):
    from ..scenario import from_settings

    sc = from_settings(metrics["settings"], metrics.get("scenario", {}).get("source", "metrics.json"))
    con = _cylinder(sc)
    pairs = [(runs["main"], "conmech plant"), (runs["mujoco"], "MuJoCo")]
    res = runs["main"]
    files = []
    fig, ax = figure(1, 3, figsize=(16, 4))
    phid = res.signals["phi_d"]
    ax[0, 0].plot(1e3 * phid[:, 1], 1e3 * con.radius * phid[:, 0], "k:", lw=1.0, label="desired (helix)")
    for r, name in pairs:
        ax[0, 0].plot(1e3 * r.signals["phi"][:, 1], 1e3 * con.radius * r.signals["phi"][:, 0], lw=1.0, label=name)
        ax[0, 1].semilogy(r.t, np.maximum(path_error(con, r), 1e-12), lw=1.0, label=name)
        ax[0, 2].plot(r.t[1:], r.lam[1:, 0], lw=1.0, label=f"normal force, {name} [N]")
    ax[0, 0].set_xlabel("along the axis [mm]")
    ax[0, 0].set_ylabel("around the axis, rho theta [mm]")
    ax[0, 0].set_title("contact path on the unrolled cylinder")
    ax[0, 1].axhline(1e-3, color="k", ls=":", lw=0.8, label="1 mm (MuJoCo target)")
    ax[0, 1].set_xlabel("t [s]")
    ax[0, 1].set_ylabel("|p_c - p_c,d| [m]")
    ax[0, 1].set_title("contact-point error on the cylinder")
    ax[0, 2].plot(res.t, res.signals["lam_d"][:, 0], "k:", lw=0.8, label="desired [N]")
    ax[0, 2].set_xlabel("t [s]")
    ax[0, 2].set_ylabel("lambda_1 [N]")
    ax[0, 2].set_title("normal force (t > 0)")
    for a in ax[0]:
        a.legend(fontsize=7)
    files.append(save(fig, out / "panda_cylinder_response.png"))
    fig, ax = figure(1, 3, figsize=(16, 3.6))
    joint_torques(ax[0, 0], res, "joint torques (conmech plant)")
    for r, name in pairs:
        ax[0, 1].plot(r.t[1:], r.lam[1:, 1], lw=0.9, label=name)
    ax[0, 1].set_xlabel("t [s]")
    ax[0, 1].set_ylabel("lambda_2 [N m]")
    ax[0, 1].set_title("moment across the contact line (desired 0)")
    ax[0, 1].legend(fontsize=7)
    semilog_violation(ax[0, 2], res.t, res.constraint_violation, "|H(q)|, conmech plant")
    mj = runs["mujoco"]
    ax[0, 2].semilogy(mj.t, np.maximum(np.abs(mj.signals["plant_residual"][:, 0]), 1e-16), lw=0.8,
                      label="|H_1| (gap), MuJoCo")
    ax[0, 2].set_ylabel("|H| [m, -] (gap, tilt)")
    ax[0, 2].set_title("contact held")
    ax[0, 2].legend(fontsize=7)
    files.append(save(fig, out / "panda_cylinder_forces.png"))
    return files


def _scene(sc: Scenario, res, model):
    from ..backends.pinocchio import load_example_robot_visual
    from ..viewer import Arrow, Body, Scene, Shape, Trace, frame_indices, meshcat_geometry, pinocchio_bodies, pose

    con = _cylinder(sc)
    idx = frame_indices(res.t)
    phi = res.signals["phi"][idx]
    P = contact_points(con, phi[:, 0], phi[:, 1])
    a, e1 = con.cylinder[3:6], con.cylinder[6:9]
    normal = P - (con.cylinder[:3] + np.outer((P - con.cylinder[:3]) @ a, a))
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    R = np.column_stack((e1, a, np.cross(e1, a)))  # meshcat's cylinder lies along its y axis
    length = 2.0 * float(sc.get("plant.half_length", 0.3))  # as MuJoCo's (conmech's cylinder is infinite)
    cylinder = Body("cylinder", (Shape(meshcat_geometry().Cylinder(length, con.radius), 0xE8C07A, 0.55),),
                    pose(R, con.cylinder[:3]))
    bodies = pinocchio_bodies(model, res.q[idx], load_example_robot_visual(sc["system.robot"]))
    return Scene(times=res.t[idx], bodies=bodies + [cylinder],
                 arrows=[Arrow("desired", "desired normal force (on the cylinder)", P,
                               -normal * res.signals["lam_d"][idx, :1], 0x2CA02C, width=2.2, opacity=0.4),
                         Arrow("measured", "measured normal force (on the cylinder)", P, -normal * res.lam[idx, :1],
                               0xD62728)],
                 traces=[Trace("contact path", P + 0.002 * normal)],
                 title="panda-cylinder: hybrid position/force control on a line contact")


@register("panda-cylinder", "Panda flat tool on a cylinder (2-row line contact) sliding along a helix while "
          "pressing 5 N, on conmech's plant and MuJoCo",
          reference="eq. 20 on a redundant arm with a line contact and a library-built chart (our example)",
          replot=_plot)
def run(sc: Scenario, progress: bool = False) -> ExampleOutput:
    """Run the helix of ``sc`` on conmech's plant and on MuJoCo; check eq. 22, the path, the force
    and the contact.

    Parameters
    ----------
    sc : Scenario
        The ``panda-cylinder`` scenario (shipped file or a file naming the example).
    progress : bool
        Show a progress bar.

    Returns
    -------
    ExampleOutput
    """
    b, _, _, runs = main_and_mujoco_runs(sc, progress)
    metrics = runs["main"].metrics()
    metrics.update(_metrics(sc, runs))
    metrics["plant_mujoco"] = runs["mujoco"].info["plant"]
    metrics["settings"] = sc.to_dict()
    declare(metrics, constraint="m, -", position="rad, m, m, rad, rad", force="N, N m", extra=UNITS,
            targets=TARGETS)
    return ExampleOutput(runs, metrics, scene=lambda: _scene(sc, runs["main"], b.model.model))
