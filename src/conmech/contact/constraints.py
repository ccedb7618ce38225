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
from ..compile import overridden_hook
from ..dynamics.rigid_body import (
    FLAT_ON_SPHERE,
    ROLLING_ON_SPHERE,
    SURFACE_CONTACT,
    SURFACE_ROLLING,
    BodyConstraint,
    pose,
)
from ..errors import ShapeError
from ..geometry.se3 import quat_to_rot
from ..linalg import as_matrix, as_vector
from .montana import ContactPair, ContactState, check_warm_start
from .solve import MAXIT, RCOND, TOL, surface_body_gap, surface_body_gap_warm, surface_body_rows, surface_body_rows_warm
from .surfaces import ParametricSurface

__all__ = ["FlatFingerOnSphere", "FingerRollingOnSphere", "SurfaceContact", "SurfaceRolling",
           "soft_finger_cone_margin"]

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
                           np.ascontiguousarray(V, dtype=float), _Z6[:3], _Z6[3:], self.center, self.radius, A, b)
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


class SurfaceContact(BodyConstraint):
    """A finger surface on the body sliding on a fixed object surface — any two conmech surfaces
    (frictionless contact, eq. 26): one holonomic row.

    ``H(g)`` is the signed gap along the object's normal at the common-normal points (the
    compiled solve of :mod:`conmech.contact.solve`), and the row is ``[n_b^T, (c_f x n_b)^T]``
    on the body twist (``n_b`` the object's normal in body axes, ``c_f`` the finger's contact
    point), so ``H' = A V``; ``b = Adot V`` includes the contact point's motion on both
    surfaces.

    Parameters
    ----------
    obj, finger : ParametricSurface
        The object's surface (in the object's frame) and the finger's (in the body frame, its
        outward normal towards the object).
    rotation : array_like (3, 3), optional
        The object frame's orientation in the world (identity).
    position : array_like (3,)
        Its origin in the world [m].
    seed : array_like (4,) or (5,), optional
        Where the contact solve starts without a warm start: ``(alpha_o, alpha_f[, psi])``
        near the contact (zeros).

    Notes
    -----
    The solve starts from the data's warm start (:meth:`create_data`, the last solution) when
    the body evaluates with one, from ``seed`` otherwise.
    """

    size = 1
    holonomic = True
    _rows_slice = slice(0, 1)

    def __init__(self, obj: ParametricSurface, finger: ParametricSurface, *, rotation=None,
                 position=(0.0, 0.0, 0.0), seed=None):
        self.pair = ContactPair(obj, finger)
        self.rotation = np.eye(3) if rotation is None else as_matrix(rotation, "rotation", 3, 3).copy()
        if self.rotation.ndim != 2 or not np.allclose(self.rotation.T @ self.rotation, np.eye(3), atol=1e-9) \
                or np.linalg.det(self.rotation) <= 0:
            raise ValueError(f"rotation must be a rotation matrix, got {rotation!r}")
        self.position = as_vector(position, "position", 3).copy()
        if self.position.shape != (3,):
            raise ShapeError(f"position must have shape (3,), got {self.position.shape}")
        sd = np.zeros(4) if seed is None else np.asarray(seed, float)
        if sd.shape not in ((4,), (5,)) or not np.all(np.isfinite(sd)):
            raise ShapeError(f"seed must be finite (alpha_o, alpha_f[, psi]) of shape (4,) or (5,), got {seed!r}")
        self.seed = sd[:4].copy()
        for a in (self.rotation, self.position, self.seed):
            a.flags.writeable = False

    def create_data(self) -> np.ndarray:
        """The warm start of the contact solve, ``alpha`` (4,), overwritten by every solve."""
        return self.seed.copy()

    def check_data(self, data) -> None:
        """Raise unless ``data`` is a warm start of :meth:`create_data`'s kind."""
        check_warm_start(data, "data")

    kind = SURFACE_CONTACT

    def rows_params(self) -> np.ndarray:
        """The parameters of :func:`conmech.contact.solve.surface_body_rows`
        (:data:`~conmech.contact.solve.ROWS_PARAMS`: the object's placement, the solve's settings
        and its start, the seed)."""
        return np.concatenate((self.rotation.ravel(), self.position, [TOL, float(MAXIT), RCOND], self.seed))

    def packed(self):
        """``(kind, parameters)`` for the rigid body's compiled model (every solve there starts at the
        seed); None for a subclass that overrides how the contact is found (it runs per call)."""
        if overridden_hook(self, "packed", ("contact", "contact_at", "relative_pose", "rows_params")):
            return None
        return self.kind, self.rows_params()

    def kernel_bindings(self, warm: bool = False) -> dict:
        """The kernels a compiled model (the rigid body's, or conmech's tree for an arm's
        :class:`~conmech.backends.pinocchio.SurfaceOnSurface`) binds for this kind: ``surface_rows`` and
        ``surface_gap``, the contact rows and the gap of this surface pair — with ``warm``, the forms
        that keep each solution in the parameters as the next solve's start (the simulator's own
        copy of them)."""
        geo = {"obj_geometry": self.pair.obj.geometry_kernel(), "finger_geometry": self.pair.finger.geometry_kernel()}
        rows, gap = (surface_body_rows_warm, surface_body_gap_warm) if warm else (surface_body_rows, surface_body_gap)
        return {"surface_rows": rows.specialize(**geo), "surface_gap": gap.specialize(**geo)}

    def relative_pose(self, q) -> tuple[np.ndarray, np.ndarray]:
        """The body's pose ``(R, p)`` in the object's frame for ``q = (p, quat)``."""
        q = as_vector(q, "q", 7)
        return self.rotation.T @ quat_to_rot(q[3:7]), self.rotation.T @ (q[:3] - self.position)

    def contact(self, q, V=None, data=None) -> ContactState:
        """The :class:`~conmech.contact.montana.ContactState` at ``q`` (and the body twist ``V``)."""
        R, p = self.relative_pose(q)
        return self.pair.contact(R, p, V, seed=self.seed, warm=data)

    def contact_at(self, R, p, V=None, data=None) -> ContactState:
        """The same for the finger's world pose ``(R, p)`` (an arm's frame placement)."""
        return self.pair.contact(self.rotation.T @ np.asarray(R, float),
                                 self.rotation.T @ (np.asarray(p, float) - self.position), V, seed=self.seed,
                                 warm=data)

    def residual(self, q, data=None):
        if not self.holonomic:
            raise TypeError(f"{type(self).__name__} is not holonomic")
        return np.array([self.contact(q, None, data).gap])

    def rows(self, q, data=None):
        return self.contact(q, None, data).rows[self._rows_slice].copy()

    def bias(self, q, V, data=None):
        return self.contact(q, V, data).bias[self._rows_slice].copy()


class SurfaceRolling(SurfaceContact):
    """Rolling without slipping or spinning of the finger surface on the object surface (eq. 32):
    the three nonholonomic rows — the contact point's velocity along the object's tangents
    ``x_o``, ``y_o`` and the spin about the normal — after a :class:`SurfaceContact` of the same
    surfaces (which holds ``v_z``). The multipliers are the tangential contact forces [N] and
    the torsional moment [N m]. Parameters as :class:`SurfaceContact`."""

    size = 3
    holonomic = False
    _rows_slice = slice(1, 4)
    kind = SURFACE_ROLLING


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
