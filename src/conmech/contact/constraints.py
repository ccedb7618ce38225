"""Contact constraints on a rigid body's twist.

:class:`FlatFingerOnSphere` — frictionless point contact between the body's flat fingertip
(the plane ``z = 0`` of the body frame, outward normal ``+z`` towards the object) and a
fixed sphere (centre c, radius rho): one holonomic row (SPEC §5, Example 3)::

    H(g) = e_z^T R^T (c - p) - rho = 0
    A    = [ -e_z^T , (e_z x d)^T ],     d = R^T (c - p)      (so Hdot = A V)
    b    = Adot V = (e_z x ddot) . omega,  ddot = -omega x d - v
"""

from __future__ import annotations

import numpy as np

from ..dynamics.rigid_body import BodyConstraint, pose

__all__ = ["FlatFingerOnSphere"]

_EZ = np.array([0.0, 0.0, 1.0])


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

    def residual(self, q):
        return np.array([self._d(q)[2] - self.radius])

    def rows(self, q):
        d = self._d(q)
        return np.concatenate((-_EZ, np.cross(_EZ, d)))[None, :]

    def bias(self, q, V):
        d = self._d(q)
        v, w = V[:3], V[3:]
        ddot = -np.cross(w, d) - v
        return np.array([np.cross(_EZ, ddot) @ w])

    def contact_point_body(self, q) -> np.ndarray:
        """The contact point on the fingertip plane, in body coordinates ``(u, v, 0)``."""
        d = self._d(q)
        return np.array([d[0], d[1], 0.0])
