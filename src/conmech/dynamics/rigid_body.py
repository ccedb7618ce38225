"""A rigid body on SE(3) with constraints acting on its body velocity (paper eq. 25).

Configuration ``q = (p, quat)`` (position in the world and unit quaternion ``(w, x, y, z)``
of the body frame; nq = 7), velocity the body twist ``V = (v, omega)`` (n = 6). With the
body inertia ``M = blockdiag(m I, I_b)`` the Euler–Poincaré equation
``M Vdot - ad*_V M V = F + G + A^T lam`` is written in conmech's form
``M Vdot + C + N = tau + A^T lam`` with

    C(V) = -ad*_V (M V) = (m omega x v, omega x I_b omega),   N(q) = -G = m g R^T e_z

(gravity ``-g e_z`` in the world). ``qdot = (R v, 1/2 quat * (0, omega))``; integration
updates the quaternion and renormalizes it (:meth:`normalize`), and position corrections
of the projection stabilization are applied by the exponential map (:meth:`retract`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..errors import ShapeError
from ..geometry.se3 import ad_star, quat_exp_update, quat_mul, quat_to_rot, so3_exp
from ..linalg import cholesky_spd
from .system import ConstrainedSystem

__all__ = ["BodyConstraint", "RigidBody", "pose"]


def pose(q) -> tuple[np.ndarray, np.ndarray]:
    """``(R, p)`` of a configuration ``q = (p, quat)``."""
    q = np.asarray(q, float)
    return quat_to_rot(q[3:7]), q[:3]


class BodyConstraint:
    """Rows ``A(q) V = 0`` on the body twist. Subclasses implement :meth:`rows` and
    :meth:`bias` (``b = Adot V``) and, for holonomic rows, :meth:`residual`."""

    size: int = 1
    holonomic: bool = True

    def rows(self, q) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def bias(self, q, V) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def residual(self, q) -> np.ndarray:
        raise TypeError(f"{type(self).__name__} is not holonomic")


class RigidBody(ConstrainedSystem):
    """A rigid body with body-velocity constraints.

    Parameters
    ----------
    mass : float
        [kg].
    inertia : array_like (3,) or (3, 3)
        Body-frame inertia about the body origin (the centre of mass) [kg m^2].
    gravity : float
        ``g`` along ``-z`` of the world [m/s^2].
    constraints : sequence of BodyConstraint
        Holonomic ones must come first.
    """

    def __init__(self, mass: float, inertia, *, gravity: float = 9.81,
                 constraints: Sequence[BodyConstraint] = ()):
        if not mass > 0:
            raise ValueError(f"mass must be positive, got {mass}")
        I = np.asarray(inertia, float)
        I = np.diag(I) if I.ndim == 1 else I
        if I.shape != (3, 3):
            raise ShapeError(f"inertia must be (3,) or (3, 3), got {I.shape}")
        cholesky_spd(I, "inertia")
        self.mass, self.inertia, self.g = float(mass), I, float(gravity)
        self._M = np.zeros((6, 6))
        self._M[:3, :3] = mass * np.eye(3)
        self._M[3:, 3:] = I
        self.constraints = tuple(constraints)
        seen_nh = False
        for c in self.constraints:
            if c.holonomic and seen_nh:
                raise ValueError("holonomic constraints must come before nonholonomic ones")
            seen_nh |= not c.holonomic
        self.n = 6
        self.k = sum(c.size for c in self.constraints)
        self.n_holonomic = sum(c.size for c in self.constraints if c.holonomic)
        self.coordinate_names = ("vx", "vy", "vz", "wx", "wy", "wz")

    @property
    def nq(self) -> int:
        return 7

    def configuration_rate(self, q, v):
        R = quat_to_rot(q[3:7])
        w = np.concatenate(([0.0], v[3:]))
        return np.concatenate((R @ v[:3], 0.5 * quat_mul(q[3:7], w)))

    def normalize(self, q):
        out = np.array(q, dtype=float)
        out[3:7] /= np.linalg.norm(out[3:7])
        return out

    def retract(self, q, dv):
        """``g exp(dv^)`` to first order in the translation: ``p + R dv_lin``,
        ``quat * exp(dv_ang / 2)``."""
        R = quat_to_rot(q[3:7])
        return np.concatenate((q[:3] + R @ dv[:3], quat_exp_update(q[3:7], dv[3:], 1.0)))

    def mass_matrix(self, q):
        return self._M.copy()

    def coriolis(self, q, v):
        return -ad_star(v, self._M @ v)

    def gravity(self, q):
        R = quat_to_rot(q[3:7])
        return np.concatenate((self.mass * self.g * R.T @ np.array([0.0, 0.0, 1.0]), np.zeros(3)))

    def constraint_jacobian(self, q):
        if not self.constraints:
            return np.zeros((0, 6))
        return np.vstack([c.rows(q) for c in self.constraints])

    def constraint_bias(self, q, v):
        if not self.constraints:
            return np.zeros(0)
        return np.concatenate([c.bias(q, v) for c in self.constraints])

    def constraint_residual(self, q):
        if self.n_holonomic == 0:
            return super().constraint_residual(q)
        return np.concatenate([c.residual(q) for c in self.constraints if c.holonomic])

    def classify_constraints(self, points=None, *, samples: int = 5, seed: int = 0, tol: float | None = None):
        """Frobenius test on the configuration manifold: the rows are carried to the
        coordinates ``q = (p, quat)`` by ``V = (R^T pdot, 2 Xi(quat)^T quatdot)`` and the
        (holonomic) unit-norm row ``quat^T quatdot`` is added, then
        :func:`conmech.geometry.frobenius.frobenius_test` runs with finite differences.
        ``points`` are configurations (normalized here); by default random poses.
        """
        from ..geometry.frobenius import frobenius_test

        rng = np.random.default_rng(seed)
        if points is None:
            points = [np.concatenate((0.05 * rng.normal(size=3), rng.normal(size=4))) for _ in range(samples)]
        pts = np.array([self.normalize(np.asarray(p, float)) for p in points])

        def A_q(q):
            qt = q[3:7]
            R = quat_to_rot(qt / np.linalg.norm(qt))
            w, x, y, z = qt
            Xi = np.array([[-x, -y, -z], [w, -z, y], [z, w, -x], [-y, x, w]])  # quatdot = Xi omega / 2
            G = np.zeros((6, 7))
            G[:3, :3] = R.T
            G[3:, 3:] = 2.0 * Xi.T
            rows = self.constraint_jacobian(q) @ G if self.k else np.zeros((0, 7))
            return np.vstack((rows, np.concatenate((np.zeros(3), qt))[None, :]))

        return frobenius_test(A_q, pts, tol=tol)

    def potential_energy(self, q):
        return self.mass * self.g * float(q[2])

    def kinetic_energy(self, q, v):
        return 0.5 * float(v @ self._M @ v)

    @staticmethod
    def configuration(R, p) -> np.ndarray:
        """``q = (p, quat)`` from a rotation matrix and a position."""
        from ..geometry.se3 import rot_to_quat

        return np.concatenate((np.asarray(p, float), rot_to_quat(R)))

    @staticmethod
    def exp_step(q, V, dt) -> np.ndarray:
        """Exact constant-twist flow ``g exp(dt V^)`` (for tests and references)."""
        R, p = pose(q)
        v, w = np.asarray(V[:3], float), np.asarray(V[3:], float)
        th = np.linalg.norm(w) * dt
        W = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]]) * dt
        if th < 1e-10:
            Vm = np.eye(3) + 0.5 * W
        else:
            Vm = np.eye(3) + (1 - np.cos(th)) / th**2 * W + (th - np.sin(th)) / th**3 * W @ W
        R2 = R @ so3_exp(w * dt)
        p2 = p + R @ (Vm @ (v * dt))
        return RigidBody.configuration(R2, p2)
