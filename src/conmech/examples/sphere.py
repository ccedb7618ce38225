"""Example 3 — a 6-DOF end-effector sliding on a sphere with frictionless point contact.

Paper's values: m = 0.91 kg, I_x = I_y = 0.0025, I_z = 0.005 kg m^2, sphere radius 125 mm,
K_v = 10 I, K_p = 5 I (5 x 5), K_I = 0.02, gravity on. Ours (stated in metrics.json): the
sphere at the world origin; a flat fingertip (plane z = 0 of the end-effector frame, disc
radius 50 mm); the task: slide along the horizontal circle of latitude 30 deg, one
revolution every 8 s, keeping the contact at the tool centre (alpha_f = 0) and the contact
angle psi = 0, pressing with lambda_d = 2 N (the sphere's normal force on the tool);
initial error (0.05, -0.05) rad on the sphere, (5, -5) mm on the fingertip, 0.1 rad in psi,
at rest; 1 ms control period, RK4 with projection stabilization.
The controller is conmech's unified hybrid position/force law (eqs. 18–20) on the chart
eta with J from the sliding inverse of Montana's equations (eq. 26).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..contact.charts import FingerOnSphereChart
from ..contact.constraints import FlatFingerOnSphere
from ..control.analysis import linear_error_response
from ..control.hybrid import HybridPositionForceController
from ..control.reference import FunctionReference
from ..dynamics.rigid_body import RigidBody, pose
from ..simulation import simulate
from .base import ExampleOutput, declare, register
from .plotting import chart_response, figure, save, semilog_violation
from .scenes import body_on_sphere_scene

MASS, INERTIA, RHO = 0.91, (0.0025, 0.0025, 0.005), 0.125
KV, KP, KI = 10.0, 5.0, 0.02
LATITUDE, PERIOD, LAM_D = np.deg2rad(30.0), 8.0, 2.0
ETA_OFFSET = np.array([0.05, -0.05, 0.005, -0.005, 0.1])


def sliding_reference() -> FunctionReference:
    w = 2 * np.pi / PERIOD
    return FunctionReference(lambda t: np.array([LATITUDE, w * t, 0.0, 0.0, 0.0]),
                             lambda t: np.array([0.0, w, 0.0, 0.0, 0.0]),
                             lambda t: np.zeros(5))


def sliding_scenario():
    body = RigidBody(MASS, INERTIA, gravity=9.81, constraints=[FlatFingerOnSphere(np.zeros(3), RHO)])
    chart = FingerOnSphereChart(RHO)
    ref = sliding_reference()
    ctrl = HybridPositionForceController(body, chart, KP, KV, KI, ref, lam_d=[LAM_D])
    q0 = chart.psi(ref(0.0).pos + ETA_OFFSET)
    return body, chart, ctrl, q0, np.zeros(6)


#: Units of the contact coordinates eta = (u_o, v_o, u_f, v_f, psi): latitude and longitude of
#: the contact on the sphere [rad], the contact point on the flat fingertip [m], the contact angle [rad].
ETA_UNITS = ("rad", "rad", "m", "m", "rad")
#: y label of a panel of all five eta components (their units are in the legend).
ETA_YLABEL = "eta components [rad, m] (see legend)"


def eta_response(ax_pos, ax_err, res, chart, pos_title: str, err_title: str, err_ylabel: str) -> None:
    """The contact coordinates eta with eta_d dotted, and the tracking error, labelled with units
    (the sliding examples' first figure)."""
    chart_response(ax_pos, ax_err, res, eta_labels(chart.coordinate_names), chart.period)
    ax_pos.set_title(pos_title)
    ax_err.set_title(err_title)
    ax_pos.set_ylabel(ETA_YLABEL)
    ax_err.set_ylabel(err_ylabel)


def gap_panel(ax, res) -> None:
    """The flat tool's constraint violation ``|H(q)|`` (the tool-plane gap [m]) on a log scale."""
    semilog_violation(ax, res.t, res.constraint_violation, "|H(q)|")
    ax.legend()
    ax.set_ylabel("|H| (tool-plane gap) [m]")
    ax.set_title("constraint violation")


def eta_labels(names) -> list[str]:
    """Legend labels ``"u_o [rad]"``, ... of the eta components (for figures)."""
    return [f"{nm} [{u}]" for nm, u in zip(names, ETA_UNITS)]


def equal_3d_axes(ax, center, half_width):
    """Equal scaling of a 3-D axes: the cube of ``half_width`` about ``center`` [m], box aspect 1:1:1."""
    c = np.asarray(center, float)
    ax.set_xlim(c[0] - half_width, c[0] + half_width)
    ax.set_ylim(c[1] - half_width, c[1] + half_width)
    ax.set_zlim(c[2] - half_width, c[2] + half_width)
    ax.set_box_aspect((1, 1, 1))


def arm_joint_torques(J_s, wrench) -> np.ndarray:
    """Eq. 30: joint torques ``tau = J_s^T F`` of an arm whose (body) Jacobian maps joint
    rates to the end-effector twist, ``V = J_s qdot``; ``F`` is the end-effector wrench.

    Parameters
    ----------
    J_s : array_like (6, n_joints) or (N, 6, n_joints)
    wrench : array_like (6,) or (N, 6)
    """
    J = np.asarray(J_s, float)
    F = np.asarray(wrench, float)
    if J.shape[-2] != 6 or F.shape[-1] != 6:
        raise ValueError(f"J_s must be (..., 6, n) and the wrench (..., 6); got {J.shape} and {F.shape}")
    return np.einsum("...ji,...j->...i", J, F)


def _plot_sliding(runs, metrics, out):
    res = runs["main"]
    chart = FingerOnSphereChart(RHO)
    files = []
    t = res.t
    fig, ax = figure(1, 2, figsize=(12, 3.8))
    eta_response(ax[0, 0], ax[0, 1], res, chart, "position response eta (dotted: eta_d)",
                 "tracking error e = eta - eta_d", "e components [rad, m] (see legend)")
    for a in ax[0]:
        a.legend(fontsize=7)
        a.set_xlabel("t [s]")
    files.append(save(fig, out / "sphere_sliding_fig8_position.png"))
    fig, ax = figure(1, 2, figsize=(12, 4.2))
    ax[0, 0].remove()
    a3 = fig.add_subplot(1, 2, 1, projection="3d")
    uu, vv = np.meshgrid(np.linspace(-np.pi / 2, np.pi / 2, 20), np.linspace(-np.pi, np.pi, 30))
    a3.plot_wireframe(RHO * np.cos(uu) * np.cos(vv), -RHO * np.cos(uu) * np.sin(vv), RHO * np.sin(uu),
                      lw=0.3, color="0.7")
    pts = np.array([chart.pair.obj.point(phi[:2]) for phi in res.signals["phi"][::20]])
    a3.plot(pts[:, 0], pts[:, 1], pts[:, 2], "r", lw=1.5)
    a3.set_xlabel("x [m]")
    a3.set_ylabel("y [m]")
    a3.set_zlabel("z [m]")
    equal_3d_axes(a3, np.zeros(3), RHO)
    a3.set_title("contact path on the sphere")
    ax[0, 1].plot(t, res.lam[:, 0], label="lambda")
    ax[0, 1].plot(t, res.signals["lam_d"][:, 0], "--", label="lambda_d")
    ax[0, 1].set_title("force response (normal force) [N]")
    ax[0, 1].legend()
    ax[0, 1].set_xlabel("t [s]")
    ax[0, 1].set_ylabel("lambda [N]")
    files.append(save(fig, out / "sphere_sliding_fig9_trajectory_force.png"))
    fig, ax = figure(1, 1, figsize=(6, 3.2))
    gap_panel(ax[0, 0], res)
    files.append(save(fig, out / "sphere_sliding_constraint.png"))
    return files


@register("sphere-sliding", "Example 3: end-effector sliding on a sphere, hybrid position/force control (Figs. 8-9)",
          default_duration=10.0, reference="Liu & Li 2002, Sec. IV, Example 3, Figs. 8-9", replot=_plot_sliding)
def run_sliding(duration: float = 10.0, progress: bool = False) -> ExampleOutput:
    body, chart, ctrl, q0, v0 = sliding_scenario()
    res = simulate(body, ctrl, q0, v0, duration, progress=progress, description="sphere-sliding")
    e, ed = res.signals["e"], res.signals["edot"]
    e_an, _ = linear_error_response(KP, KV, e[0], ed[0], res.t)
    metrics = res.metrics()
    metrics["eq22_max_deviation"] = float(np.max(np.abs(e - e_an)))
    R_dev = [abs(np.linalg.det(pose(q)[0]) - 1) for q in res.q[::100]]
    metrics["rotation_det_error_max"] = float(np.max(R_dev))
    metrics["settings"] = {
        "paper": {"mass": MASS, "inertia": INERTIA, "rho": RHO, "Kv": KV, "Kp": KP, "KI": KI, "gravity": 9.81},
        "ours": {"latitude_deg": 30.0, "period_s": PERIOD, "lambda_d": LAM_D, "eta_offset": ETA_OFFSET.tolist(),
                 "finger": "flat disc, radius 0.05 m", "control_period": 1e-3}}

    declare(metrics, constraint="m", position="rad, m", force="N",
            extra={"eq22_max_deviation": "rad, m", "rotation_det_error_max": "-"},
            targets={"constraint_violation_max": ("<=", 1e-10), "position_error_final": ("<=", 5e-3),
                     "force_error_final": ("<=", 1e-3), "eq22_max_deviation": ("<=", 1e-3)})
    return ExampleOutput({"main": res}, metrics, scene=lambda: body_on_sphere_scene(
        res, RHO, "sphere-sliding: hybrid position/force control"))



# -- Example 4: rolling ------------------------------------------------------------------
MU, GAMMA = 0.5, 0.01  # friction and torsional coefficients (ours)
KP_ROLL, KI_ROLL = 5.0, 0.02  # velocity gain (ours, as K_p of Example 3) and the paper's K_I
PATH_R, PATH_T = 0.02, 4.0  # contact path on the fingertip: circle of 20 mm, 4 s (ours)


def rolling_reference() -> FunctionReference:
    """``u_d = alpha_f'_d`` for the fingertip path ``alpha_f(t) = r (cos w t - 1, sin w t)``."""
    w = 2 * np.pi / PATH_T
    return FunctionReference(lambda t: PATH_R * w * np.array([-np.sin(w * t), np.cos(w * t)]),
                             lambda t: -PATH_R * w * w * np.array([np.cos(w * t), np.sin(w * t)]),
                             lambda t: PATH_R * w**3 * np.array([np.sin(w * t), -np.cos(w * t)]))


def rolling_lam_d(t: float) -> np.ndarray:
    """Desired (f_n, f_x, f_y, m_z): 2 N pressing, a tangential 0.4 sin(t) N, no torsion (ours)."""
    return np.array([LAM_D, 0.4 * np.sin(t), 0.0, 0.0])


def rolling_scenario():
    from ..contact.bases import FingerRollingBasis
    from ..contact.constraints import FingerRollingOnSphere
    from ..control.velocity_force import HybridVelocityForceController

    c = np.zeros(3)
    body = RigidBody(MASS, INERTIA, gravity=9.81,
                     constraints=[FlatFingerOnSphere(c, RHO), FingerRollingOnSphere(c, RHO)])
    basis = FingerRollingBasis(RHO, c)
    chart = FingerOnSphereChart(RHO, c)
    ctrl = HybridVelocityForceController(body, basis, KP_ROLL, KI_ROLL, rolling_reference(), lam_d=rolling_lam_d)
    q0 = chart.psi(np.array([LATITUDE, 0.0, 0.0, 0.0, 0.0]))
    u0 = rolling_reference()(0.0).pos + np.array([0.005, -0.005])  # initial velocity error (ours)
    return body, basis, chart, ctrl, q0, basis.jacobian(q0) @ u0


def _plot_rolling(runs, metrics, out):
    res = runs["main"]
    eta, af_d, margin, eu = (res.signals[k] for k in ("eta", "alpha_f_d", "cone_margin", "e_u"))
    files = []
    t = res.t
    fig, ax = figure(1, 2, figsize=(12, 3.8))
    for i, nm in enumerate(eta_labels(("u_o", "v_o", "u_f", "v_f", "psi"))):
        ax[0, 0].plot(t, eta[:, i], label=nm)
    ax[0, 0].set_title("contact coordinates eta")
    ax[0, 0].legend(fontsize=7)
    ax[0, 0].set_ylabel(ETA_YLABEL)
    # u = alpha_f' = (u_f', v_f'): the rate of the contact point on the fingertip
    for i, nm in enumerate(("u_f_dot", "v_f_dot")):
        ax[0, 1].plot(t, eu[:, i], label=nm)
    ax[0, 1].set_title("velocity error u - u_d")
    ax[0, 1].set_ylabel("u - u_d [m/s]")
    ax[0, 1].legend(fontsize=7)
    for a in ax[0]:
        a.set_xlabel("t [s]")
    files.append(save(fig, out / "sphere_rolling_fig12_coordinates.png"))
    fig, ax = figure(1, 2, figsize=(11, 4))
    ax[0, 0].plot(eta[:, 2] * 1e3, eta[:, 3] * 1e3, label="alpha_f")
    ax[0, 0].plot(af_d[:, 0] * 1e3, af_d[:, 1] * 1e3, "--", label="alpha_f,d")
    ax[0, 0].legend()
    ax[0, 0].set_aspect("equal")
    ax[0, 0].set_xlabel("u_f [mm]")
    ax[0, 0].set_ylabel("v_f [mm]")
    ax[0, 0].set_title("contact path on the fingertip [mm]")
    for i, nm in enumerate(("f_n [N]", "f_x [N]", "f_y [N]", "m_z [N m]")):
        ax[0, 1].plot(t, res.lam[:, i], label=nm)
        ax[0, 1].plot(t, res.signals["lam_d"][:, i], "k:", lw=0.8)
    ax[0, 1].plot(t, margin, "--", label="cone margin [N]")
    ax[0, 1].set_title("contact forces (dotted: desired)")
    ax[0, 1].legend(fontsize=7)
    ax[0, 1].set_xlabel("t [s]")
    ax[0, 1].set_ylabel("lambda components [N, N m] (see legend)")
    files.append(save(fig, out / "sphere_rolling_fig13_14_path_forces.png"))
    return files


@register("sphere-rolling", "Example 4: end-effector rolling on a sphere, hybrid velocity/force control (Figs. 12-14)",
          default_duration=8.0, reference="Liu & Li 2002, Sec. IV, Example 4, Figs. 12-14", replot=_plot_rolling)
def run_rolling(duration: float = 8.0, progress: bool = False) -> ExampleOutput:
    from ..contact.constraints import soft_finger_cone_margin
    from ..control.analysis import first_order_error_response

    body, basis, chart, ctrl, q0, v0 = rolling_scenario()
    res = simulate(body, ctrl, q0, v0, duration, progress=progress, description="sphere-rolling")
    eu = res.signals["e_u"]
    dev = float(np.max(np.abs(eu - first_order_error_response(KP_ROLL, eu[0], res.t))))
    eta = np.array([chart.inverse(q) for q in res.q])
    w = 2 * np.pi / PATH_T
    af_d = eta[0, 2:4] + PATH_R * np.column_stack((np.cos(w * res.t) - 1, np.sin(w * res.t)))
    margin = soft_finger_cone_margin(res.lam, MU, GAMMA)
    # the contact coordinates (recomputed from the pose), the desired fingertip path and the
    # cone margin go into the CSV beside the controller's signals
    res = replace(res, signals=dict(res.signals, eta=eta, alpha_f_d=af_d, alpha_f_err=eta[:, 2:4] - af_d,
                                    cone_margin=margin))
    outside = res.t[margin < 0]
    metrics = res.metrics()
    metrics.update({
        "velocity_error_dynamics_max_deviation": dev,
        "friction_cone_margin_min": float(margin.min()),
        "friction_cone_left_at": [float(outside[0])] if outside.size else [],
        "friction_cone_time_outside": float(outside.size * (res.t[1] - res.t[0])) if outside.size else 0.0,
        "settings": {"paper": {"mass": MASS, "inertia": INERTIA, "rho": RHO, "KI": KI_ROLL},
                     "ours": {"Kp": KP_ROLL, "mu": MU, "gamma": GAMMA, "path": "alpha_f circle r=0.02 m, 4 s",
                              "lambda_d": "(2, 0.4 sin t, 0, 0)", "u0_error": [0.005, -0.005],
                              "latitude_deg": 30.0}},
    })

    declare(metrics, constraint="m", velocity="m/s", force="N, N m",
            extra={"velocity_error_dynamics_max_deviation": "m/s", "friction_cone_margin_min": "N",
                   "friction_cone_time_outside": "s"},
            targets={"constraint_violation_max": ("<=", 1e-10), "velocity_error_final": ("<=", 1e-3),
                     "force_error_final": ("<=", 1e-3), "friction_cone_margin_min": (">=", 0.0)})
    return ExampleOutput({"main": res}, metrics, scene=lambda: body_on_sphere_scene(
        res, RHO, "sphere-rolling: hybrid velocity/force control"))
