"""Example 2 of the paper: a 2-DOF Cartesian robot whose end point moves on an ellipse.

Forward kinematics ``x = x0 + q1``, ``y = y0 + q2`` (paper); the first axis carries m1 and
the second carries both links, so ``M = diag(m1, m1 + m2)`` (paper). Constraint
``H = (x^2 + 4 y^2 - 1) / 2 = 0`` so that ``A = (x, 4 y)`` exactly as in the paper.
Gravity ``g`` acts along ``-y`` on both masses; the default ``g = 0`` (a horizontal
robot) is ours — the paper's control law has no gravity term.

Charts: the paper's ``phi = x`` on the upper half ``y > 0`` (``|x| < 1``), and an angle
chart ``x = cos s, y = sin(s) / 2`` valid around the whole ellipse (period 2 pi).
"""

from __future__ import annotations

import numpy as np
import sympy as sp

from ..dynamics.chart import SymbolicChart
from ..dynamics.symbolic import SymbolicSystem

__all__ = ["ellipse_robot", "ellipse_x_chart", "ellipse_angle_chart", "paper_force_projection"]

q1, q2 = sp.symbols("q1 q2", real=True)
q1d, q2d = sp.symbols("q1_dot q2_dot", real=True)
xs, ss = sp.symbols("x s", real=True)
m1_, m2_, x0_, y0_, g_ = sp.symbols("m1 m2 x0 y0 g", real=True)


def ellipse_robot(m1: float = 1.0, m2: float = 1.0, x0: float = 2.0, y0: float = 1.0, g: float = 0.0) -> SymbolicSystem:
    """The Cartesian robot on the ellipse ``x^2 + 4 y^2 = 1`` (Example 2; the paper's values by default).

    Parameters
    ----------
    m1, m2 : float
        Masses of the two prismatic links [kg] (``M = diag(m1, m1 + m2)``).
    x0, y0 : float
        Offsets of the end point, ``x = x0 + q1``, ``y = y0 + q2`` [m].
    g : float
        Gravity along ``-y`` [m/s^2] (0 in the paper's example).
    """
    x = x0_ + q1
    y = y0_ + q2
    return SymbolicSystem(
        [q1, q2], [q1d, q2d],
        mass_matrix=sp.diag(m1_, m1_ + m2_),
        potential=(m1_ + m2_) * g_ * q2,
        holonomic=[(x**2 + 4 * y**2 - 1) / 2],
        params={m1_: m1, m2_: m2, x0_: x0, y0_: y0, g_: g},
        name="ellipse robot",
    )


def ellipse_x_chart(x0: float = 2.0, y0: float = 1.0) -> SymbolicChart:
    """The paper's chart ``phi = x`` of the upper half of the ellipse (``y > 0``, ``|x| < 1``)."""
    return SymbolicChart(
        [xs], [xs - x0_, sp.sqrt(1 - xs**2) / 2 - y0_],
        domain=[xs > -1, xs < 1],
        q=[q1, q2], inverse=[x0_ + q1], inverse_domain=[y0_ + q2 > 0],
        params={x0_: x0, y0_: y0}, name="ellipse x-chart (y > 0)",
    )


def ellipse_angle_chart(x0: float = 2.0, y0: float = 1.0) -> SymbolicChart:
    """The angle chart ``x = cos s, y = sin(s) / 2``, valid around the whole ellipse."""
    return SymbolicChart(
        [ss], [sp.cos(ss) - x0_, sp.sin(ss) / 2 - y0_],
        q=[q1, q2], inverse=[sp.atan2(2 * (y0_ + q2), x0_ + q1)],
        inverse_domain=[(x0_ + q1) ** 2 + (y0_ + q2) ** 2 > 0],
        params={x0_: x0, y0_: y0}, period=[2 * np.pi], name="ellipse angle chart",
    )


def paper_force_projection(x: float, y: float, m1: float = 1.0, m2: float = 1.0) -> np.ndarray:
    """The paper's closed form of ``P_w`` for Example 2 (Example 2)."""
    a = 1.0 / ((m1 + m2) * x**2 + 16 * m1 * y**2)
    return a * np.array([[16 * m1 * y**2, -4 * m1 * x * y], [-4 * (m1 + m2) * x * y, (m1 + m2) * x**2]])
