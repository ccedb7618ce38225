"""Examples 3 and 4 — a 6-DOF end-effector sliding (3) and rolling (4) on a sphere.

The settings live in the shipped scenario files ``sphere-sliding.toml`` and
``sphere-rolling.toml`` (``conmech show sphere-sliding``; metrics.json repeats them), with the
paper's values and ours marked. Paper's values: m = 0.91 kg, I_x = I_y = 0.0025,
I_z = 0.005 kg m^2, sphere radius 125 mm, K_v = 10 I, K_p = 5 I (5 x 5), K_I = 0.02, gravity on.

``sphere-sliding`` (Example 3, frictionless point contact of a flat fingertip): ours, the sphere
at the world origin; the fingertip is the plane z = 0 of the end-effector frame (a disc of radius
50 mm); the task slides along the circle of latitude 30 deg, one revolution every 8 s, keeping
the contact at the tool centre (alpha_f = 0) and the contact angle psi = 0, pressing with
lambda_d = 2 N; initial error (0.05, -0.05) rad on the sphere, (5, -5) mm on the fingertip,
0.1 rad in psi, at rest; 1 ms control period, RK4 with projection stabilization. The controller
is conmech's unified hybrid position/force law (eqs. 18–20) on the chart eta with J from the
sliding inverse of Montana's equations (eq. 26).

``sphere-rolling`` (Example 4, rolling without slipping or spinning): the hybrid velocity/force
law (eq. 21) on the rolling basis u = alpha_f'; ours, the velocity gain K_p = 5, the fingertip
path alpha_f(t) = r (cos w t - 1, sin w t) (r = 20 mm, 4 s), the desired forces
(f_n, f_x, f_y, m_z) = (2, 0.4 sin t, 0, 0) and the friction cone of the margin check
(``[contact]``: mu = 0.5, gamma = 0.01 m).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..contact.charts import FingerOnSphereChart
from ..dynamics.rigid_body import pose
from ..scenario import Scenario, builtin, from_settings
from ..scenario.build import Built, build, simulate_scenario, sphere_constraint
from .base import ExampleOutput, declare, eq22_deviation, register
from .plotting import chart_response, figure, save, semilog_violation
from .scenes import body_on_sphere_scene

_BODY = builtin("sphere-sliding").table("system.parameters")
#: The paper's end-effector body (Example 3): mass [kg] and principal inertias [kg m^2], as the
#: shipped ``sphere-sliding`` file gives them (``ur5-sphere`` compares its arm with this body).
MASS, INERTIA = float(_BODY["mass"]), tuple(float(x) for x in _BODY["inertia"])


def sliding_scenario() -> Built:
    """The sliding run (Example 3), built from the shipped ``sphere-sliding`` scenario: the body,
    its contact chart, the hybrid controller and the initial state (``task.offset`` off eta_d(0))."""
    return build(builtin("sphere-sliding"))


def sphere_geometry(settings: dict) -> tuple[np.ndarray, float]:
    """``(center (3,) [m], radius [m])`` of the sphere of a run, from its settings (the scenario
    as run, ``metrics["settings"]``)."""
    _, center, radius = sphere_constraint(from_settings(settings))
    return center, radius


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
    center, rho = sphere_geometry(metrics["settings"])
    chart = FingerOnSphereChart(rho, center)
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
    a3.plot_wireframe(center[0] + rho * np.cos(uu) * np.cos(vv), center[1] - rho * np.cos(uu) * np.sin(vv),
                      center[2] + rho * np.sin(uu), lw=0.3, color="0.7")
    pts = center + np.array([chart.pair.obj.point(phi[:2]) for phi in res.signals["phi"][::20]])
    a3.plot(pts[:, 0], pts[:, 1], pts[:, 2], "r", lw=1.5)
    a3.set_xlabel("x [m]")
    a3.set_ylabel("y [m]")
    a3.set_zlabel("z [m]")
    equal_3d_axes(a3, center, rho)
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
          reference="Liu & Li 2002, Sec. IV, Example 3, Figs. 8-9", replot=_plot_sliding)
def run_sliding(sc: Scenario, progress: bool = False) -> ExampleOutput:
    """Run the sliding task of ``sc`` (Example 3) and check the error dynamics of eq. 22.

    Parameters
    ----------
    sc : Scenario
        The ``sphere-sliding`` scenario (shipped file or a file naming the example).
    progress : bool
        Show a progress bar.

    Returns
    -------
    ExampleOutput
    """
    res = simulate_scenario(sc, progress=progress)
    metrics = res.metrics()
    metrics["eq22_max_deviation"] = eq22_deviation(sc, res)[0]
    R_dev = [abs(np.linalg.det(pose(q)[0]) - 1) for q in res.q[::100]]
    metrics["rotation_det_error_max"] = float(np.max(R_dev))
    metrics["settings"] = sc.to_dict()

    declare(metrics, constraint="m", position="rad, m", force="N",
            extra={"eq22_max_deviation": "rad, m", "rotation_det_error_max": "-"},
            targets={"constraint_violation_max": ("<=", 1e-10), "position_error_final": ("<=", 5e-3),
                     "force_error_final": ("<=", 1e-3), "eq22_max_deviation": ("<=", 1e-3)})
    _, _, rho = sphere_constraint(sc)
    return ExampleOutput({"main": res}, metrics, scene=lambda: body_on_sphere_scene(
        res, rho, "sphere-sliding: hybrid position/force control"))


# -- Example 4: rolling ------------------------------------------------------------------
def rolling_scenario() -> Built:
    """The rolling run (Example 4), built from the shipped ``sphere-rolling`` scenario: the body
    with its sliding and rolling rows, the contact chart, the rolling basis, the velocity/force
    controller and the initial state (``u(0) = u_d(0) + task.velocity_offset``)."""
    return build(builtin("sphere-rolling"))


def reference_integral(ref, t) -> np.ndarray:
    """The integral ``int_0^t r(s) ds`` of a reference along a time grid.

    For the rolling task ``r = u_d = alpha_f'_d``, so ``alpha_f(0)`` plus this is the desired
    contact path on the fingertip ``alpha_f,d(t)``.

    Parameters
    ----------
    ref : Reference
        In closed form for a :class:`~conmech.control.reference.HarmonicReference`, else by the
        trapezoidal rule over ``t``.
    t : array_like (N,)
        Times [s], starting at 0.

    Returns
    -------
    ndarray (N, m)
    """
    if hasattr(ref, "integral"):  # HarmonicReference: closed form
        return ref.integral(t)
    t = np.asarray(t, float)[:, None]
    u = np.array([ref(float(s)).pos for s in t[:, 0]])
    steps = (u[1:] + u[:-1]) / 2 * np.diff(t[:, 0])[:, None]
    return np.vstack((np.zeros((1, u.shape[1])), np.cumsum(steps, axis=0)))


def rolling_run(sc: Scenario, progress: bool = False):
    """The rolling examples' run: build, simulate, and the metrics of eq. 21's first-order velocity
    error dynamics and of the soft-finger friction cone of ``[contact]`` (``mu``, ``gamma``); eta
    is recomputed from the pose at every sample (the contact chart's inverse, warm-started).

    Returns
    -------
    (Built, SimulationResult, dict)
        The scenario built, the run (with ``eta``, ``alpha_f_d``, ``alpha_f_err`` and
        ``cone_margin`` among its signals) and its declared metrics.
    """
    from ..contact.constraints import soft_finger_cone_margin
    from ..control.analysis import first_order_error_response

    b = build(sc)
    res = simulate_scenario(sc, b, progress=progress)
    eu = res.signals["e_u"]
    dev = float(np.max(np.abs(eu - first_order_error_response(sc["controller.kp"], eu[0], res.t))))
    chart = b.chart.with_data(b.chart.create_data())
    eta = np.array([chart.inverse(q) for q in res.q])
    af_d = eta[0, 2:4] + reference_integral(b.reference, res.t)
    margin = soft_finger_cone_margin(res.lam, float(sc["contact.mu"]), float(sc["contact.gamma"]))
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
        "settings": sc.to_dict(),
    })

    declare(metrics, constraint="m", velocity="m/s", force="N, N m",
            extra={"velocity_error_dynamics_max_deviation": "m/s", "friction_cone_margin_min": "N",
                   "friction_cone_time_outside": "s"},
            targets={"constraint_violation_max": ("<=", 1e-10), "velocity_error_final": ("<=", 1e-3),
                     "force_error_final": ("<=", 1e-3), "friction_cone_margin_min": (">=", 0.0)})
    return b, res, metrics


def plot_rolling(runs, metrics, out, prefix: str = "sphere_rolling") -> list:
    """The rolling examples' figures: eta and the velocity error (``{prefix}_fig12_coordinates.png``),
    the fingertip path and the contact forces with the cone margin (``{prefix}_fig13_14_path_forces.png``)."""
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
    files.append(save(fig, out / f"{prefix}_fig12_coordinates.png"))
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
    files.append(save(fig, out / f"{prefix}_fig13_14_path_forces.png"))
    return files


@register("sphere-rolling", "Example 4: end-effector rolling on a sphere, hybrid velocity/force control (Figs. 12-14)",
          reference="Liu & Li 2002, Sec. IV, Example 4, Figs. 12-14", replot=plot_rolling)
def run_rolling(sc: Scenario, progress: bool = False) -> ExampleOutput:
    """Run the rolling task of ``sc`` (Example 4): the first-order velocity error dynamics and
    the soft-finger friction cone of ``[contact]`` (mu, gamma).

    Parameters
    ----------
    sc : Scenario
        The ``sphere-rolling`` scenario (shipped file or a file naming the example).
    progress : bool
        Show a progress bar.

    Returns
    -------
    ExampleOutput
    """
    _, res, metrics = rolling_run(sc, progress)
    _, _, rho = sphere_constraint(sc)
    return ExampleOutput({"main": res}, metrics, scene=lambda: body_on_sphere_scene(
        res, rho, "sphere-rolling: hybrid velocity/force control"))
