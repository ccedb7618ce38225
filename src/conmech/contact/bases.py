"""Velocity bases of rolling contacts (``V = J(q) u``, range J = ker A(q)).

:class:`FingerRollingBasis` — the flat fingertip rolling on a sphere without slipping or
spinning, with ``u = alpha_f'`` (the contact point's velocity on the fingertip). From
eq. 32 with ``K_f = 0``, ``M_f = I`` and ``R_psi K_o R_psi = I / rho`` the angular velocity
is ``omega = B u`` with constant ``B = (1/rho) [[0, 1], [-1, 0], [0, 0]]``, and the
material point at the contact is at rest: ``v = -omega x p_f = hat(p_f) omega``::

    J(q) = [hat(p_f) B; B],   Jdot u = [(u, 0) x (B u); 0]     (p_f' = (u, 0))
"""

from __future__ import annotations

import numpy as np

from ..dynamics.rigid_body import pose
from ..geometry.se3 import cross3, hat

__all__ = ["FingerRollingBasis"]


class FingerRollingBasis:
    """``J(q)`` (6, 2) for the rolling fingertip on a sphere of radius rho at ``center``."""

    def __init__(self, radius: float, center=(0.0, 0.0, 0.0)):
        self.rho = float(radius)
        self.center = np.asarray(center, float)
        self.B = np.array([[0.0, 1.0], [-1.0, 0.0], [0.0, 0.0]]) / self.rho
        self.n, self.m = 6, 2
        self.coordinate_names = ("u_f_dot", "v_f_dot")

    def contact_point(self, q) -> np.ndarray:
        R, p = pose(q)
        d = R.T @ (self.center - p)
        return np.array([d[0], d[1], 0.0])

    def jacobian(self, q) -> np.ndarray:
        return np.vstack((hat(self.contact_point(q)) @ self.B, self.B))

    def jdot_u(self, q, u) -> np.ndarray:
        u = np.asarray(u, float)
        return np.concatenate((cross3(np.array([u[0], u[1], 0.0]), self.B @ u), np.zeros(3)))

    def quasi_velocity(self, q, v, J=None) -> np.ndarray:
        J = self.jacobian(q) if J is None else J
        return np.linalg.lstsq(J, np.asarray(v, float), rcond=None)[0]
