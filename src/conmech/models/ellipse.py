"""Example 2 of the paper: a 2-DOF Cartesian robot whose end point moves on an ellipse.

Forward kinematics ``x = x0 + q1``, ``y = y0 + q2`` (paper); the first axis carries m1 and
the second carries both links, so ``M = diag(m1, m1 + m2)`` (paper). Constraint
``H = (x^2 + 4 y^2 - 1) / 2 = 0`` so that ``A = (x, 4 y)`` exactly as in the paper.
Gravity ``g`` acts along ``-y`` on both masses; the default ``g = 0`` (a horizontal
robot) is ours — the paper's control law has no gravity term.

Charts: the paper's ``phi = x`` on the upper half ``y > 0`` (``|x| < 1``), and an angle
chart ``x = cos s, y = sin(s) / 2`` valid around the whole ellipse (period 2 pi).

With ``omega != 0`` the ellipse turns about its centre at ``omega`` [rad/s] (Remark 2: a
rheonomic constraint): ``H(q, t) = (x'^2 + 4 y'^2 - 1) / 2`` in the ellipse's own axes
``(x', y') = R(-omega t) (x, y)``, and the angle chart becomes ``(x, y) = R(omega t) (cos s, sin(s) / 2)``.
"""

from __future__ import annotations

import numpy as np
import sympy as sp

from ..dynamics.chart import SymbolicChart
from ..dynamics.symbolic import SymbolicSystem

__all__ = ["ellipse_robot", "ellipse_x_chart", "ellipse_angle_chart", "paper_force_projection"]

q1, q2, t_ = sp.symbols("q1 q2 t", real=True)
omega_ = sp.Symbol("omega", real=True)
q1d, q2d = sp.symbols("q1_dot q2_dot", real=True)
xs, ss = sp.symbols("x s", real=True)
m1_, m2_, x0_, y0_, g_ = sp.symbols("m1 m2 x0 y0 g", real=True)


def _turned(omega: float):
    """``(c, s)`` of the rotation by ``omega t`` (1, 0 for a fixed ellipse)."""
    return (sp.cos(omega_ * t_), sp.sin(omega_ * t_)) if omega else (sp.Integer(1), sp.Integer(0))


def ellipse_robot(m1: float = 1.0, m2: float = 1.0, x0: float = 2.0, y0: float = 1.0, g: float = 0.0,
                  omega: float = 0.0) -> SymbolicSystem:
    """The Cartesian robot on the ellipse ``x^2 + 4 y^2 = 1`` (Example 2; the paper's values by default).

    Parameters
    ----------
    m1, m2 : float
        Masses of the two prismatic links [kg] (``M = diag(m1, m1 + m2)``).
    x0, y0 : float
        Offsets of the end point, ``x = x0 + q1``, ``y = y0 + q2`` [m].
    g : float
        Gravity along ``-y`` [m/s^2] (0 in the paper's example).
    omega : float
        The ellipse's rate of turn about its centre [rad/s] (0: fixed, the paper's; otherwise a
        rheonomic constraint, ``SymbolicSystem(time=t)``).
    """
    c, s = _turned(omega)
    x = x0_ + q1
    y = y0_ + q2
    xr, yr = c * x + s * y, -s * x + c * y
    params = {m1_: m1, m2_: m2, x0_: x0, y0_: y0, g_: g}
    if omega:
        params[omega_] = float(omega)
    return SymbolicSystem(
        [q1, q2], [q1d, q2d],
        mass_matrix=sp.diag(m1_, m1_ + m2_),
        potential=(m1_ + m2_) * g_ * q2,
        holonomic=[(xr**2 + 4 * yr**2 - 1) / 2],
        params=params, time=t_ if omega else None,
        name="ellipse robot" if not omega else f"ellipse robot (ellipse turning at {omega:g} rad/s)",
    )


def ellipse_x_chart(x0: float = 2.0, y0: float = 1.0) -> SymbolicChart:
    """The paper's chart ``phi = x`` of the upper half of the ellipse (``y > 0``, ``|x| < 1``)."""
    return SymbolicChart(
        [xs], [xs - x0_, sp.sqrt(1 - xs**2) / 2 - y0_],
        domain=[xs > -1, xs < 1],
        q=[q1, q2], inverse=[x0_ + q1], inverse_domain=[y0_ + q2 > 0],
        params={x0_: x0, y0_: y0}, name="ellipse x-chart (y > 0)",
    )


def ellipse_angle_chart(x0: float = 2.0, y0: float = 1.0, omega: float = 0.0) -> SymbolicChart:
    """The angle chart ``x = cos s, y = sin(s) / 2``, valid around the whole ellipse; for an ellipse
    turning at ``omega`` [rad/s], ``(x, y) = R(omega t) (cos s, sin(s) / 2)`` (a moving chart)."""
    c, s = _turned(omega)
    xe, ye = sp.cos(ss), sp.sin(ss) / 2
    x, y = x0_ + q1, y0_ + q2
    params = {x0_: x0, y0_: y0}
    if omega:
        params[omega_] = float(omega)
    return SymbolicChart(
        [ss], [c * xe - s * ye - x0_, s * xe + c * ye - y0_],
        q=[q1, q2], inverse=[sp.atan2(2 * (-s * x + c * y), c * x + s * y)],
        inverse_domain=[(x0_ + q1) ** 2 + (y0_ + q2) ** 2 > 0],
        params=params, period=[2 * np.pi], time=t_ if omega else None,
        name="ellipse angle chart" if not omega else "ellipse angle chart (turning ellipse)",
    )


def paper_force_projection(x: float, y: float, m1: float = 1.0, m2: float = 1.0) -> np.ndarray:
    """The paper's closed form of ``P_w`` for Example 2 (Example 2)."""
    a = 1.0 / ((m1 + m2) * x**2 + 16 * m1 * y**2)
    return a * np.array([[16 * m1 * y**2, -4 * m1 * x * y], [-4 * (m1 + m2) * x * y, (m1 + m2) * x**2]])
