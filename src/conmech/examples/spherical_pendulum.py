"""Example 1 — the spherical pendulum, passive (tau = 0), with projection stabilization.

The settings live in the shipped scenario file ``spherical-pendulum.toml`` (``conmech show
spherical-pendulum``; metrics.json repeats them): ours, since the paper gives none — m = 1 kg,
r = 1 m, g = 9.81 m/s^2, released at mu0 = -60 deg (below the equator), nu0 = 0 with a
horizontal speed of 0.8 m/s; 1 ms steps, RK4 with projection stabilization.
Metrics add the paper's check at the final state: eq. 12 (projection route) vs eq. 14
(Christoffel symbols of the induced metric) for the induced acceleration, and eq. 13.
"""

from __future__ import annotations

import numpy as np

from .. import geometry
from ..dynamics.connection import induced_covariant_derivative
from ..dynamics.constrained import constrained_dynamics
from ..models.pendulum import spherical_chart
from ..scenario import Scenario, builtin
from ..scenario.build import build, simulate_scenario
from .base import ExampleOutput, declare, register
from .plotting import figure, save, semilog_violation
from .scenes import pendulum_scene


def initial_state(r: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The initial state of the shipped ``spherical-pendulum`` scenario.

    Parameters
    ----------
    r : float, optional
        Radius of the sphere [m]; default the file's ``system.parameters.r``.

    Returns
    -------
    q0 : ndarray (3,)
        The bob's position [m]: ``psi(task.start)`` of the spherical chart.
    v0 : ndarray (3,)
        Its velocity [m/s] (``system.v0``).
    """
    sc = builtin("spherical-pendulum")
    r = float(sc["system.parameters.r"]) if r is None else float(r)
    return spherical_chart(r).psi(sc.array("task.start")), sc.array("system.v0")


def _radius(settings: dict) -> float:
    return float(settings["system"]["parameters"].get("r", 1.0))


def _plot_pendulum(runs, metrics, out):
    res = runs["main"]
    r = _radius(metrics["settings"])
    files = []
    fig, ax = figure(1, 2, figsize=(11, 4))
    a3 = fig.add_subplot(1, 2, 1, projection="3d")
    ax[0, 0].remove()
    a3.plot(res.q[:, 0], res.q[:, 1], res.q[:, 2], lw=0.8)
    a3.set_xlabel("x [m]")
    a3.set_ylabel("y [m]")
    a3.set_zlabel("z [m]")
    for lim in (a3.set_xlim, a3.set_ylim, a3.set_zlim):  # equal scaling: the sphere's bounding cube
        lim(-r, r)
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
          reference="Liu & Li 2002, Sec. II, Example 1", replot=_plot_pendulum)
def run(sc: Scenario, progress: bool = False) -> ExampleOutput:
    """Run the passive pendulum of ``sc`` and check eqs. 12-14 at its final state.

    Parameters
    ----------
    sc : Scenario
        The ``spherical-pendulum`` scenario (shipped file or a file naming the example).
    progress : bool
        Show a progress bar.

    Returns
    -------
    ExampleOutput
    """
    b = build(sc)
    sys_, chart = b.model, b.chart
    res = simulate_scenario(sc, b, progress=progress)
    # eq. 12 vs eq. 14 at the final state
    q, v = res.q[-1], res.v[-1]
    t = sys_.terms(q, v)
    dyn = constrained_dynamics(t.M, t.C + t.N, t.A, t.b, np.zeros(sys_.n))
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
        "settings": sc.to_dict(),
        "eq12_vs_eq14_max_abs": float(np.max(np.abs(split.induced - eq14))),
        "eq13_S_max_abs_error": float(np.max(np.abs(split.curvature - S13))),
    })

    declare(metrics, constraint="m^2", extra={"eq12_vs_eq14_max_abs": "m/s^2", "eq13_S_max_abs_error": "m/s^2"},
            targets={"constraint_violation_max": ("<=", 1e-10), "energy_drift_relative": ("<=", 1e-8),
                     "eq12_vs_eq14_max_abs": ("<=", 1e-10)})
    r = _radius(metrics["settings"])
    return ExampleOutput({"main": res}, metrics, scene=lambda: pendulum_scene(
        res, r, "spherical pendulum (Example 1)"))
