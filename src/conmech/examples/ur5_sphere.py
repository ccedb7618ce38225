"""Example 3 on a real arm — the UR5 of example-robot-data sliding its flat tool on a sphere.

Full arm dynamics from Pinocchio; the constraint is the flat tool plane (frame ``tool0``,
z = 0) tangent to a sphere of radius 125 mm; the controller is the unified hybrid law
(eq. 20) on the arm's joint space with the contact coordinates eta as the chart
(``dq/deta = J_a^-1 J_eta``, no inverse kinematics). Paper's gains (K_v = 10, K_p = 5,
K_I = 0.02). Ours (stated in metrics.json): sphere centre (0.6125, 0.1, 0.192) m in the base
frame; the contact oscillates along the circle of latitude 60 deg,
``v_o(t) = pi + 0.5 sin(2 pi t / 8)``, tool centre at the contact (alpha_f = 0),
psi = pi/2; lambda_d = 2 N; initial error (0.03, -0.03) rad, (3, -3) mm, 0.05 rad; gravity on.
Needs the 'pinocchio' extra.
"""

from __future__ import annotations

import functools

import numpy as np

from ..control.analysis import linear_error_response
from ..control.hybrid import HybridPositionForceController
from ..control.reference import FunctionReference
from ..simulation import Projection, simulate
from .base import ExampleOutput, declare, register
from .plotting import figure, save
from .sphere import arm_joint_torques, eta_response, gap_panel

CENTER, RHO = np.array([0.6125, 0.1, 0.192]), 0.125
KV, KP, KI, LAM_D = 10.0, 5.0, 0.02, 2.0
LAT, PSI, AMP, PERIOD = np.deg2rad(60.0), np.pi / 2, 0.5, 8.0
Q_SEED = np.array([0.0, -1.2, 1.5, -1.9, -1.57, 0.0])
OFFSET = np.array([0.03, -0.03, 0.003, -0.003, 0.05])


def ur5_reference() -> FunctionReference:
    w = 2 * np.pi / PERIOD
    return FunctionReference(lambda t: np.array([LAT, np.pi + AMP * np.sin(w * t), 0.0, 0.0, PSI]),
                             lambda t: np.array([0.0, AMP * w * np.cos(w * t), 0.0, 0.0, 0.0]),
                             lambda t: np.array([0.0, -AMP * w * w * np.sin(w * t), 0.0, 0.0, 0.0]))


@functools.lru_cache(maxsize=4)
def _contact_chart(gap_tolerance: float | None):
    """The sphere's contact chart (built once per process: its symbolic maps take a second)."""
    from ..contact.charts import FingerOnSphereChart

    return FingerOnSphereChart(RHO, center=CENTER, gap_tolerance=gap_tolerance)


def ur5_scenario(gap_tolerance: float | None = None):
    """(arm, chart, controller, q0, v0) of the UR5 task; ``gap_tolerance`` widens the chart
    around the contact (see :class:`~conmech.contact.charts.FingerOnSphereChart`) for plants
    with a soft contact."""
    from ..backends.arm_chart import ArmContactChart
    from ..backends.pinocchio import FlatToolOnSphere, PinocchioSystem, load_example_robot
    model = load_example_robot("ur5")
    arm = PinocchioSystem(model, [FlatToolOnSphere("tool0", CENTER, RHO)])
    chart = ArmContactChart(model, "tool0", _contact_chart(gap_tolerance), system=arm, seed=Q_SEED)
    ref = ur5_reference()
    q0 = chart.psi(ref(0.0).pos + OFFSET)
    ctrl = HybridPositionForceController(arm, chart, KP, KV, KI, ref, lam_d=[LAM_D])
    return arm, chart, ctrl, q0, np.zeros(6)


def eq30_torques(chart, res) -> tuple[np.ndarray, np.ndarray]:
    """The paper's route (eq. 30) along a logged run: the end-effector law of Example 3
    (the 0.91 kg end-effector model with the same gains and references) gives a wrench F at
    the tool, mapped by ``tau = J_a^T F``. It ignores the arm's own dynamics, which is what
    the comparison with the joint-space law (eq. 20) shows.

    Returns
    -------
    tau30 : ndarray (N, 6)
    cond : ndarray (N,)
        ``cond(J_a)`` at each sample (the chart's singularity measure).
    """
    from ..contact.constraints import FlatFingerOnSphere
    from ..control.interface import Measurement
    from ..dynamics.rigid_body import RigidBody
    from .sphere import INERTIA, MASS

    ee = RigidBody(MASS, INERTIA, gravity=9.81, constraints=[FlatFingerOnSphere(CENTER, RHO)])
    law = HybridPositionForceController(ee, chart.contact, KP, KV, KI, ur5_reference(), lam_d=[LAM_D])
    Js = np.empty((res.t.shape[0], 6, 6))
    F = np.empty((res.t.shape[0], 6))
    cond = np.empty(res.t.shape[0])
    for i, (t, q, v) in enumerate(zip(res.t, res.q, res.v)):
        q7, Js[i], _, cond[i] = chart.tool_kinematics(q, v)
        f = ee.constraint_jacobian(q7).T @ res.lam[i]  # the contact wrench on the tool
        F[i] = law(t, q7, Js[i] @ v, Measurement(t, f))
    return arm_joint_torques(Js, F), cond


def tool_points(model, qs, frame: str = "tool0") -> np.ndarray:
    """World positions (F, 3) of ``frame`` over configurations ``qs`` (F, nq) (Pinocchio)."""
    import pinocchio as pin

    data, fid = model.createData(), model.getFrameId(frame)
    out = np.empty((len(qs), 3))
    for i, q in enumerate(qs):
        pin.framesForwardKinematics(model, data, q)
        out[i] = data.oMf[fid].translation
    return out


def arm_on_sphere_scene(res, model, title: str, bodies=None):
    """The replay of an arm whose tool slides on the sphere: the arm (its URDF visual meshes,
    or ``bodies``), the sphere, the contact path so far, and the measured and desired normal
    forces on the sphere [N] at the tool point."""
    from ..backends.pinocchio import load_example_robot_visual
    from ..viewer import Arrow, Scene, Trace, frame_indices, pinocchio_bodies, sphere_body

    idx = frame_indices(res.t)
    qs = res.q[idx]
    P = tool_points(model, qs)
    n = (P - CENTER) / np.linalg.norm(P - CENTER, axis=1, keepdims=True)  # outward normal
    if bodies is None:
        bodies = pinocchio_bodies(model, qs, load_example_robot_visual("ur5"))
    return Scene(times=res.t[idx], bodies=bodies + [sphere_body("sphere", CENTER, RHO)],
                 arrows=[Arrow("desired", "desired normal force lambda_d (on the sphere)", P,
                               -n * res.signals["lam_d"][idx, :1], 0x2CA02C, width=2.2, opacity=0.4),
                         Arrow("measured", "measured normal force lambda (on the sphere)", P,
                               -n * res.lam[idx, :1], 0xD62728)],
                 traces=[Trace("contact path", P + 0.002 * n)], title=title)


def _plot_ur5(runs, metrics, out):
    res = runs["main"]
    chart = ur5_scenario()[1]
    tau30, _ = eq30_torques(chart, res)
    files = []
    t = res.t
    fig, ax = figure(1, 3, figsize=(16, 3.8))
    eta_response(ax[0, 0], ax[0, 1], res, chart, "eta (dotted: eta_d)", "tracking error",
                 "e = eta - eta_d [rad, m] (see legend)")
    ax[0, 2].plot(t, res.lam[:, 0], label="lambda")
    ax[0, 2].plot(t, res.signals["lam_d"][:, 0], "--", label="lambda_d")
    ax[0, 2].set_title("normal force [N]")
    ax[0, 2].set_ylabel("lambda [N]")
    for a in ax[0]:
        a.legend(fontsize=7)
        a.set_xlabel("t [s]")
    files.append(save(fig, out / "ur5_sphere_response.png"))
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
    return files


@register("ur5-sphere", "Example 3 on the UR5 (Pinocchio dynamics): flat tool sliding on a sphere, joint torques",
          default_duration=10.0, reference="Liu & Li 2002, Example 3 carried onto a UR5", replot=_plot_ur5)
def run_ur5(duration: float = 10.0, progress: bool = False) -> ExampleOutput:
    arm, chart, ctrl, q0, v0 = ur5_scenario()
    # projection to 1e-12 m (a picometre) instead of the default 1e-14: most RK4 periods then need no
    # Gauss-Newton step (the residual after a 1 ms step is already ~1e-14 m here)
    res = simulate(arm, ctrl, q0, v0, duration, stabilization=Projection(tol=1e-12), progress=progress,
                   description="ur5-sphere")
    e, ed = res.signals["e"], res.signals["edot"]
    e_an, _ = linear_error_response(KP, KV, e[0], ed[0], res.t)
    tau30, conds = eq30_torques(chart, res)
    metrics = res.metrics()
    metrics["eq30_vs_eq20_torque_rms"] = float(np.sqrt(np.mean((tau30 - res.tau) ** 2)))
    metrics["eq20_torque_rms"] = float(np.sqrt(np.mean(res.tau ** 2)))
    metrics["eq22_max_deviation"] = float(np.max(np.abs(e - e_an)))
    metrics["arm_jacobian_condition_max"] = float(np.max(conds))
    metrics["joint_torque_max_abs"] = np.abs(res.tau).max(axis=0).tolist()
    metrics["settings"] = {"paper": {"Kv": KV, "Kp": KP, "KI": KI, "rho": RHO},
                           "ours": {"robot": "UR5 (example-robot-data), frame tool0", "center": CENTER.tolist(),
                                    "projection_tol_m": 1e-12,
                                    "latitude_deg": 60.0, "v_o": "pi + 0.5 sin(2 pi t / 8)", "psi": PSI,
                                    "lambda_d": LAM_D, "offset": OFFSET.tolist()}}

    declare(metrics, constraint="m", position="rad, m", force="N",
            extra={"eq30_vs_eq20_torque_rms": "N m", "eq20_torque_rms": "N m", "eq22_max_deviation": "rad, m",
                   "arm_jacobian_condition_max": "-", "joint_torque_max_abs": "N m"},
            targets={"constraint_violation_max": ("<=", 1e-10), "position_error_final": ("<=", 5e-3),
                     "force_error_final": ("<=", 1e-3), "eq22_max_deviation": ("<=", 1e-3)})
    return ExampleOutput({"main": res}, metrics, scene=lambda: arm_on_sphere_scene(
        res, arm.model, "ur5-sphere: hybrid position/force control"))
