"""Contact constraints on a rigid body's twist.

:class:`FlatFingerOnSphere` — frictionless point contact between the body's flat fingertip
(the plane ``z = 0`` of the body frame, outward normal ``+z`` towards the object) and a
fixed sphere (centre c, radius rho): one holonomic row (Section IV, Example 3)::

    H(g) = e_z^T R^T (c - p) - rho = 0
    A    = [ -e_z^T , (e_z x d)^T ],     d = R^T (c - p)      (so Hdot = A V)
    b    = Adot V = (e_z x ddot) . omega,  ddot = -omega x d - v
"""

from __future__ import annotations

import numpy as np

from .._jit.tree import flat_tool_rows, rolling_rows
from ..dynamics.rigid_body import FLAT_ON_SPHERE, ROLLING_ON_SPHERE, BodyConstraint, pose
from ..errors import ShapeError

__all__ = ["FlatFingerOnSphere", "FingerRollingOnSphere", "soft_finger_cone_margin"]

_I6, _Z6 = np.eye(6), np.zeros(6)


class FlatFingerOnSphere(BodyConstraint):
    """The body's fingertip plane stays tangent to a sphere (sliding, frictionless)."""

    size = 1
    holonomic = True

    def __init__(self, center, radius: float):
        self.center = np.asarray(center, float)
        if not radius > 0:
            raise ValueError(f"radius must be positive, got {radius}")
        self.radius = float(radius)

    def _d(self, q):
        R, p = pose(q)
        return R.T @ (self.center - p)

    # the body's pose as (R, p): what an arm backend or an external engine has at hand. All three are
    # the one flat-tool kernel (conmech._jit.tree.flat_tool_rows) with J = I, a = 0 on the body twist.
    def _rows(self, R, p, V):
        A, b = np.empty((1, 6)), np.empty(1)
        H = flat_tool_rows(np.ascontiguousarray(R, dtype=float), np.ascontiguousarray(p, dtype=float), _I6, _Z6,
                           np.ascontiguousarray(V, dtype=float), _Z6[:3], self.center, self.radius, A, b)
        return A, b, H

    def residual_at(self, R, p) -> np.ndarray:
        """``H = d_z - rho`` with ``d = R^T (c - p)`` (the sphere centre in body coordinates)."""
        return np.array([self._rows(R, p, _Z6)[2]])

    def rows_at(self, R, p) -> np.ndarray:
        """Body row ``[-e_z, e_z x d]`` (1, 6) on the body twist ``(v, omega)``."""
        return self._rows(R, p, _Z6)[0]

    def bias_at(self, R, p, V) -> np.ndarray:
        """``Adot V = (e_z x ddot) . omega`` with ``ddot = -omega x d - v``."""
        return self._rows(R, p, V)[1]

    def residual(self, q):
        return self.residual_at(*pose(q))

    def packed(self):
        """``(kind, parameters)`` for the rigid body's compiled model."""
        return FLAT_ON_SPHERE, np.concatenate((self.center, [self.radius]))

    def rows(self, q):
        return self.rows_at(*pose(q))

    def bias(self, q, V):
        return self.bias_at(*pose(q), V)

    def contact_point_body(self, q) -> np.ndarray:
        """The contact point on the fingertip plane, in body coordinates ``(u, v, 0)``."""
        d = self._d(q)
        return np.array([d[0], d[1], 0.0])


class FingerRollingOnSphere(BodyConstraint):
    """Rolling without slipping or spinning of the flat fingertip on the sphere (the three
    nonholonomic rows; use it after :class:`FlatFingerOnSphere`, which gives v_z = 0).

    With the contact point ``p_f = (d_x, d_y, 0)`` on the fingertip (``d = R^T (c - p)``) the
    material point at the contact has velocity ``v + omega x p_f``; rolling requires its x
    and y components and the spin ``omega_z`` to vanish::

        A = [[1, 0, 0, 0, 0, -d_y], [0, 1, 0, 0, 0, d_x], [0, 0, 0, 0, 0, 1]]
        b = Adot V = (-omega_z ddot_y, omega_z ddot_x, 0),   ddot = -omega x d - v

    The multipliers are the tangential contact forces (along the finger's x, y) and the
    torsional moment about the normal (soft-finger contact).
    """

    size = 3
    holonomic = False

    def __init__(self, center, radius: float):
        self.center = np.asarray(center, float)
        self.radius = float(radius)

    def _d(self, q):
        R, p = pose(q)
        return R.T @ (self.center - p)

    def _rows(self, q, V):  # the one rolling-row kernel (conmech._jit.tree.rolling_rows)
        R, p = pose(q)
        A, b = np.empty((3, 6)), np.empty(3)
        rolling_rows(R, np.ascontiguousarray(p, dtype=float), np.ascontiguousarray(V, dtype=float), self.center,
                     A, b)
        return A, b

    def rows(self, q):
        return self._rows(q, _Z6)[0]

    def bias(self, q, V):
        return self._rows(q, V)[1]

    def packed(self):
        """``(kind, parameters)`` for the rigid body's compiled model."""
        return ROLLING_ON_SPHERE, np.concatenate((self.center, [self.radius]))


def soft_finger_cone_margin(lam, mu: float, gamma: float) -> np.ndarray:
    """Margin of a soft-finger contact force inside the (elliptic) friction cone.

    Parameters
    ----------
    lam : array_like (..., 4)
        ``(f_n, f_x, f_y, m_z)``: normal force (>= 0 pushes the finger off the object),
        tangential force components, torsional moment.
    mu : float
        Coulomb friction coefficient.
    gamma : float
        Torsional friction coefficient [m].

    Returns
    -------
    ndarray (...,)
        ``f_n - sqrt((f_x^2 + f_y^2) / mu^2 + m_z^2 / gamma^2)``; negative outside the cone
        (slipping or spinning would start), and ``f_n < 0`` means the contact would separate.
    """
    lam = np.asarray(lam, float)
    if lam.shape[-1] != 4:
        raise ShapeError(f"lam must be (..., 4) = (f_n, f_x, f_y, m_z), got {lam.shape}")
    if not (mu > 0 and gamma > 0):
        raise ValueError(f"mu and gamma must be positive, got {mu}, {gamma}")
    fn, fx, fy, mz = np.moveaxis(lam, -1, 0)
    return fn - np.sqrt((fx**2 + fy**2) / mu**2 + mz**2 / gamma**2)
