"""An upright disk rolling without slipping on the plane — a classic nonholonomic system.

``q = (x, y, theta, phi)``: contact point, heading and spin angle; mass m, radius R,
inertias I_h (about the vertical) and I_s (about the axle). Rolling:
``xdot = R cos(theta) phidot``, ``ydot = R sin(theta) phidot`` (two nonholonomic rows).
An optional spring ``k/2 (x^2 + y^2/2)`` and ``c cos(theta)`` make C and N non-trivial
for tests. Velocity basis ``qdot = J u`` with ``u = (phidot, thetadot)``.
"""

from __future__ import annotations

import sympy as sp

from ..dynamics.symbolic import SymbolicSystem
from ..dynamics.velocity_basis import SymbolicVelocityBasis

__all__ = ["rolling_disk", "rolling_disk_basis"]

xs, ys, th, ph = sp.symbols("x y theta phi", real=True)
xd, yd, thd, phd = sp.symbols("x_dot y_dot theta_dot phi_dot", real=True)
m_, R_, Ih_, Is_, k_, c_ = sp.symbols("m R I_h I_s k c", real=True)


def rolling_disk(m=2.0, R=0.3, I_h=0.05, I_s=0.09, k=0.0, c=0.0) -> SymbolicSystem:
    """The rolling disk (see the module notes) as a :class:`~conmech.SymbolicSystem`.

    Parameters
    ----------
    m : float
        Mass [kg].
    R : float
        Radius [m].
    I_h, I_s : float
        Inertias about the vertical and about the axle [kg m^2].
    k : float
        Stiffness of the spring ``k/2 (x^2 + y^2/2)`` [N/m].
    c : float
        Coefficient of the potential ``c cos(theta)`` [J].
    """
    T = m_ / 2 * (xd**2 + yd**2) + Ih_ / 2 * thd**2 + Is_ / 2 * phd**2
    V = k_ / 2 * (xs**2 + ys**2 / 2) + c_ * sp.cos(th)
    Anh = sp.Matrix([[1, 0, 0, -R_ * sp.cos(th)], [0, 1, 0, -R_ * sp.sin(th)]])
    return SymbolicSystem([xs, ys, th, ph], [xd, yd, thd, phd], kinetic=T, potential=V, nonholonomic=Anh,
                          params={m_: m, R_: R, Ih_: I_h, Is_: I_s, k_: k, c_: c}, name="rolling disk")


def rolling_disk_basis(R=0.3) -> SymbolicVelocityBasis:
    J = sp.Matrix([[R_ * sp.cos(th), 0], [R_ * sp.sin(th), 0], [0, 1], [1, 0]])
    return SymbolicVelocityBasis([xs, ys, th, ph], J, params={R_: R}, names=("phi_dot", "theta_dot"))
