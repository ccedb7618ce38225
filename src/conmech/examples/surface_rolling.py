"""Example 4 on a non-spherical object: a flat fingertip rolling without slipping or spinning on a
spheroid (``spheroid-rolling``), under the hybrid velocity/force controller (eq. 21).

Everything below the scenario file is conmech's general surface-pair contact — the body's normal,
rolling and spin rows with their biases (:class:`~conmech.contact.constraints.SurfaceContact`,
:class:`~conmech.contact.constraints.SurfaceRolling`), the contact coordinates eta as a chart whose
inverse is the compiled common-normal solve (:class:`~conmech.contact.charts.SurfaceContactChart`)
and the rolling velocity basis ``u = alpha_f'``
(:class:`~conmech.contact.bases.SurfaceRollingBasis`) — so a different surface in the file
(``surface = "torus"``, a spherical fingertip with ``finger_surface = "sphere"``) runs the same
way. The settings are those of ``sphere-rolling`` (Example 4) with the sphere replaced by a
spheroid of semi-axes (150, 150, 100) mm.
"""

from __future__ import annotations

import numpy as np

from ..scenario import Scenario, from_settings
from ..scenario.build import surface_pair
from .base import ExampleOutput, register
from .plotting import figure, save
from .sphere import equal_3d_axes, plot_rolling, rolling_run


def _plot(runs, metrics, out):
    files = plot_rolling(runs, metrics, out, prefix="spheroid_rolling")
    res = runs["main"]
    obj, _, position, _, rot = surface_pair(from_settings(metrics["settings"]))
    eta = res.signals["eta"]
    fig, ax = figure(1, 2, figsize=(12, 4.4))
    ax[0, 0].remove()
    a3 = fig.add_subplot(1, 2, 1, projection="3d")
    uu, vv = np.meshgrid(np.linspace(-np.pi / 2 + 0.05, np.pi / 2 - 0.05, 16), np.linspace(-np.pi, np.pi, 28))
    P = np.array([[obj.point((u, v)) for u, v in zip(ru, rv)] for ru, rv in zip(uu, vv)]) @ rot.T + position
    a3.plot_wireframe(P[..., 0], P[..., 1], P[..., 2], lw=0.3, color="0.7")
    path = np.array([obj.point(e[:2]) for e in eta[::10]]) @ rot.T + position
    a3.plot(path[:, 0], path[:, 1], path[:, 2], "r", lw=1.5, label="contact point")
    a3.set_xlabel("x [m]")
    a3.set_ylabel("y [m]")
    a3.set_zlabel("z [m]")
    equal_3d_axes(a3, position, float(np.abs(P - position).max()))
    a3.set_title(f"contact path on the {obj.name}")
    a3.legend(fontsize=7)
    t = res.t
    ax[0, 1].semilogy(t, np.maximum(np.abs(res.signals["e_u"]).max(axis=1), 1e-16), label="|u - u_d| (max)")
    ax[0, 1].semilogy(t, np.maximum(res.constraint_violation, 1e-18), label="|H| [m]")
    ax[0, 1].set_xlabel("t [s]")
    ax[0, 1].set_ylabel("|u - u_d| [m/s], |H| [m]")
    ax[0, 1].set_title("velocity error and the contact gap")
    ax[0, 1].legend(fontsize=7)
    files.append(save(fig, out / "spheroid_rolling_path_on_object.png"))
    return files


@register("spheroid-rolling", "Example 4 on a spheroid: a flat fingertip rolling on a non-spherical object, "
          "hybrid velocity/force control", reference="Liu & Li 2002, Sec. IV, Example 4 (Figs. 12-14), on a spheroid",
          replot=_plot)
def run_spheroid_rolling(sc: Scenario, progress: bool = False) -> ExampleOutput:
    """Run the rolling task of ``sc`` on its surface pair and check eq. 21's first-order velocity
    error dynamics, the contact and the soft-finger friction cone.

    Parameters
    ----------
    sc : Scenario
        The ``spheroid-rolling`` scenario (shipped file or a file naming the example).
    progress : bool
        Show a progress bar.

    Returns
    -------
    ExampleOutput
    """
    _, res, metrics = rolling_run(sc, progress)
    return ExampleOutput({"main": res}, metrics)
