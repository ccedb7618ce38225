"""``ur5-plane-wipe`` — the UR5's flat tool held on a table (a 3-row planar contact) while it
traces a figure-eight and presses with 10 N.

The constraint is :class:`~conmech.backends.pinocchio.PlanarContact` (the tool's height above the
table and its z axis along the normal: three holonomic rows, compiled in the tree kernels); the
chart is :class:`~conmech.backends.frame_chart.FrameTaskChart` on the task coordinates (tool x, y
and the last wrist joint), built by the library; the controller is the unified hybrid law
(eq. 20) on the joint space. The settings live in the shipped scenario file
``ur5-plane-wipe.toml`` (``conmech show ur5-plane-wipe``). Reported: the error dynamics of eq. 22
(``e'' + K_v e' + K_p e = 0`` on the exact model, up to the 1 ms zero-order hold), the tool's
path error on the table, the pressing force and the tilting moments, the joint torques. Needs the
'pinocchio' extra.
"""

from __future__ import annotations

import numpy as np

from ..scenario import Scenario
from ..scenario.build import build, simulate_scenario
from .base import ExampleOutput, declare, eq22_deviation, register
from .plotting import figure, joint_torques, save, semilog_violation

#: The example's claims: the contact held to round-off, the task and force converged, eq. 22
#: followed to 2 % of the initial error (the zero-order hold's first-order deviation at 1 ms).
TARGETS = {"constraint_violation_max": ("<=", 1e-10), "tool_path_error_rms_last_half": ("<=", 1e-4),
           "normal_force_error_rms_last_half": ("<=", 0.05), "eq22_relative_deviation": ("<=", 2e-2)}


def _metrics(sc: Scenario, res) -> dict:
    e = res.signals["e"]
    dev, rel = eq22_deviation(sc, res)
    half = slice(res.t.shape[0] // 2, None)
    path = np.linalg.norm(e[:, :2], axis=1)
    fn = res.lam[:, 0] - res.signals["lam_d"][:, 0]
    return {"eq22_max_deviation": dev, "eq22_relative_deviation": rel,
            "tool_path_error_rms_last_half": float(np.sqrt(np.mean(path[half] ** 2))),
            "tool_path_error_max": float(path.max()),
            "normal_force_error_rms_last_half": float(np.sqrt(np.mean(fn[half] ** 2))),
            "tilt_moment_max_abs": float(np.abs(res.lam[:, 1:]).max()),
            "joint_torque_max_abs": np.abs(res.tau).max(axis=0).tolist()}


def _plot(runs, metrics, out):
    res = runs["main"]
    t = res.t
    phi, phid = res.signals["phi"], res.signals["phi_d"]
    files = []
    fig, ax = figure(1, 3, figsize=(16, 4))
    ax[0, 0].plot(phid[:, 0], phid[:, 1], "k:", lw=1.0, label="desired")
    ax[0, 0].plot(phi[:, 0], phi[:, 1], lw=1.0, label="tool0")
    ax[0, 0].set_aspect("equal")
    ax[0, 0].set_xlabel("x [m]")
    ax[0, 0].set_ylabel("y [m]")
    ax[0, 0].set_title("tool path on the table")
    ax[0, 0].legend(fontsize=7)
    for i, nm in enumerate(("e_x [m]", "e_y [m]", "e_q5 [rad]")):
        ax[0, 1].plot(t, res.signals["e"][:, i], label=nm)
    ax[0, 1].set_xlabel("t [s]")
    ax[0, 1].set_ylabel("e [m, m, rad] (see legend)")
    ax[0, 1].set_title("task error (eq. 22)")
    ax[0, 1].legend(fontsize=7)
    ax[0, 2].plot(t, res.lam[:, 0], label="normal force [N]")
    ax[0, 2].plot(t, res.signals["lam_d"][:, 0], "k:", lw=0.8, label="desired [N]")
    ax[0, 2].plot(t, res.lam[:, 1], label="moment about x_tool [N m]")
    ax[0, 2].plot(t, res.lam[:, 2], label="moment about y_tool [N m]")
    ax[0, 2].set_xlabel("t [s]")
    ax[0, 2].set_ylabel("lambda [N, N m] (see legend)")
    ax[0, 2].set_title("contact force and moments")
    ax[0, 2].legend(fontsize=7)
    files.append(save(fig, out / "ur5_plane_wipe_response.png"))
    fig, ax = figure(1, 2, figsize=(12, 3.6))
    joint_torques(ax[0, 0], res)
    semilog_violation(ax[0, 1], t, res.constraint_violation, "|H(q)|")
    ax[0, 1].set_ylabel("|H| [m, -] (height, direction cosines)")
    ax[0, 1].set_title("contact held")
    ax[0, 1].legend(fontsize=7)
    files.append(save(fig, out / "ur5_plane_wipe_torques.png"))
    return files


def _scene(sc: Scenario, res, model):
    from ..backends.pinocchio import load_example_robot_visual
    from ..viewer import Arrow, Scene, Trace, box_body, frame_indices, pinocchio_bodies, pose
    from .ur5_sphere import tool_points

    idx = frame_indices(res.t)
    qs = res.q[idx]
    P = tool_points(model, qs, sc["constraints[0].frame"])
    n = sc.array("constraints[0].normal")
    n = n / np.linalg.norm(n)
    h = float(sc["constraints[0].offset"])
    table = box_body("table", (0.6, 0.6, 0.02), pose(p=np.array([0.55, 0.11, h - 0.01])), color=0xC8B08A)
    bodies = pinocchio_bodies(model, qs, load_example_robot_visual(sc["system.robot"]))
    return Scene(times=res.t[idx], bodies=bodies + [table],
                 arrows=[Arrow("desired", "desired normal force (on the table)", P,
                               -n * res.signals["lam_d"][idx, :1], 0x2CA02C, width=2.2, opacity=0.4),
                         Arrow("measured", "measured normal force (on the table)", P, -n * res.lam[idx, :1],
                               0xD62728)],
                 traces=[Trace("tool path", P + 0.002 * n)], title="ur5-plane-wipe: hybrid position/force control")


@register("ur5-plane-wipe", "UR5 flat tool on a table (3-row plane contact) tracing a figure-eight while pressing 10 N",
          reference="eq. 20 on an arm with a plane contact and a library-built chart (our example)", replot=_plot)
def run(sc: Scenario, progress: bool = False) -> ExampleOutput:
    """Run the wiping task of ``sc`` and check eq. 22, the path, the force and the contact.

    Parameters
    ----------
    sc : Scenario
        The ``ur5-plane-wipe`` scenario (shipped file or a file naming the example).
    progress : bool
        Show a progress bar.

    Returns
    -------
    ExampleOutput
    """
    b = build(sc)
    res = simulate_scenario(sc, b, progress=progress)
    metrics = res.metrics()
    metrics.update(_metrics(sc, res))
    metrics["settings"] = sc.to_dict()
    declare(metrics, constraint="m, -", position="m, m, rad", force="N, N m, N m",
            extra={"eq22_max_deviation": "m, m, rad", "eq22_relative_deviation": "-",
                   "tool_path_error_rms_last_half": "m", "tool_path_error_max": "m",
                   "normal_force_error_rms_last_half": "N", "tilt_moment_max_abs": "N m",
                   "joint_torque_max_abs": "N m"}, targets=TARGETS)
    return ExampleOutput({"main": res}, metrics, scene=lambda: _scene(sc, res, b.model.model))
