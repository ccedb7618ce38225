"""Example 1 — the spherical pendulum, passive (tau = 0), with projection stabilization.

Settings (ours): m = 1 kg, r = 1 m, g = 9.81 m/s^2, released at mu0 = -60 deg (below the
equator), nu0 = 0 with a horizontal speed of 0.8 m/s; control period 1 ms, RK4.
Metrics add the paper's check at the final state: eq. 12 (projection route) vs eq. 14
(Christoffel symbols of the induced metric) for the induced acceleration, and eq. 13.
"""

from __future__ import annotations

import numpy as np

from .. import geometry
from ..dynamics.connection import induced_covariant_derivative
from ..models.pendulum import spherical_chart, spherical_pendulum
from ..simulation import simulate
from .base import ExampleOutput, declare, register
from .plotting import figure, save, semilog_violation
from .scenes import pendulum_scene

M_, R_, G_ = 1.0, 1.0, 9.81
MU0, NU0, SPEED0 = np.deg2rad(-60.0), 0.0, 0.8


def initial_state(r: float = R_):
    q0 = r * np.array([np.cos(MU0) * np.cos(NU0), np.cos(MU0) * np.sin(NU0), np.sin(MU0)])
    v0 = np.array([0.0, SPEED0, 0.0])
    return q0, v0


def _plot_pendulum(runs, metrics, out):
    res = runs["main"]
    files = []
    fig, ax = figure(1, 2, figsize=(11, 4))
    a3 = fig.add_subplot(1, 2, 1, projection="3d")
    ax[0, 0].remove()
    a3.plot(res.q[:, 0], res.q[:, 1], res.q[:, 2], lw=0.8)
    a3.set_xlabel("x [m]")
    a3.set_ylabel("y [m]")
    a3.set_zlabel("z [m]")
    for lim in (a3.set_xlim, a3.set_ylim, a3.set_zlim):  # equal scaling: the sphere's bounding cube
        lim(-R_, R_)
    a3.set_box_aspect((1, 1, 1))
    a3.set_title("trajectory on the sphere")
    a = ax[0, 1]
    # H = (x^2 + y^2 + z^2 - r^2) / 2 [m^2]; the energy drift is relative [-]
    semilog_violation(a, res.t, res.constraint_violation, "|H(q)| [m^2]")
    if res.energy is not None:
        semilog_violation(a, res.t, (res.energy - res.energy[0]) / abs(res.energy[0]), "|E - E0| / |E0| [-]")
        a.set_ylabel("|H| [m^2], energy drift [-] (see legend)")
    else:
        a.set_ylabel("|H| [m^2]")
    a.legend()
    a.set_title("constraint violation and energy drift")
    files.append(save(fig, out / "trajectory_and_drift.png"))
    return files


@register("spherical-pendulum", "Example 1: passive spherical pendulum, projection-stabilized RK4 at 1 ms",
          default_duration=10.0, reference="Liu & Li 2002, Sec. II, Example 1", replot=_plot_pendulum)
def run(duration: float = 10.0, progress: bool = False, stabilization: str = "projection") -> ExampleOutput:
    sys_ = spherical_pendulum(M_, R_, G_)
    chart = spherical_chart(R_)
    q0, v0 = initial_state()
    res = simulate(sys_, None, q0, v0, duration, stabilization=stabilization, progress=progress,
                   description="spherical-pendulum")
    # eq. 12 vs eq. 14 at the final state
    q, v = res.q[-1], res.v[-1]
    t = sys_.terms(q, v)
    from ..dynamics.constrained import constrained_dynamics

    dyn = constrained_dynamics(t.M, t.C + t.N, t.A, t.b, np.zeros(3))
    split = geometry.levi_civita_split(t.M, t.C, t.A, dyn.qdd)
    phi = chart.inverse(q)
    phidot = chart.inverse_velocity(q, v)
    J = chart.jacobian(phi)
    phidd = np.linalg.lstsq(J, dyn.qdd - chart.jdot_phidot(phi, phidot), rcond=None)[0]
    eq14 = J @ induced_covariant_derivative(sys_, chart, phi, phidot, phidd)
    mu, _ = phi
    S13 = -(phidot[0] ** 2 + np.cos(mu) ** 2 * phidot[1] ** 2) * q
    metrics = res.metrics()
    metrics.update({
        "settings": {"m": M_, "r": R_, "g": G_, "mu0_deg": -60.0, "speed0": SPEED0, "source": "ours"},
        "eq12_vs_eq14_max_abs": float(np.max(np.abs(split.induced - eq14))),
        "eq13_S_max_abs_error": float(np.max(np.abs(split.curvature - S13))),
    })

    declare(metrics, constraint="m^2", extra={"eq12_vs_eq14_max_abs": "m/s^2", "eq13_S_max_abs_error": "m/s^2"},
            targets={"constraint_violation_max": ("<=", 1e-10), "energy_drift_relative": ("<=", 1e-8),
                     "eq12_vs_eq14_max_abs": ("<=", 1e-10)})
    return ExampleOutput({"main": res}, metrics, scene=lambda: pendulum_scene(
        res, R_, "spherical pendulum (Example 1)"))
