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

import copy
import math
from collections.abc import Sequence

import numpy as np

from .._jit.tree import flat_tool_rows, rolling_rows, surface_gap, surface_rows
from ..compile import kernel, overridden_hook
from ..errors import ShapeError
from ..geometry.se3 import quat_exp_into, quat_mul_into, quat_rot_into, quat_to_rot, so3_exp
from ..linalg import cholesky_spd
from .system import ConstrainedSystem, PlantModel, SystemTerms

__all__ = ["BodyConstraint", "RigidBody", "pose", "body_rate", "body_retract", "body_normalize", "body_dynamics",
           "body_plant_terms", "body_residual", "FLAT_ON_SPHERE", "ROLLING_ON_SPHERE", "SURFACE_CONTACT",
           "SURFACE_ROLLING"]

#: Constraint kinds of the packed rigid-body model (``BodyConstraint.packed()``): the flat finger on
#: a sphere, its rolling rows, and a surface pair's normal row and rolling rows (the kernel
#: ``surface_rows`` bound by the constraints' ``kernel_bindings()``).
FLAT_ON_SPHERE, ROLLING_ON_SPHERE, SURFACE_CONTACT, SURFACE_ROLLING = 1, 2, 3, 4
#: Rows of each kind.
KIND_ROWS = {FLAT_ON_SPHERE: 1, ROLLING_ON_SPHERE: 3, SURFACE_CONTACT: 1, SURFACE_ROLLING: 3}
_HEAD = 12  # p = (mass, g, I_b (9), nc, then per constraint (kind, np, its np parameters))


# ---------------------------------------------------------------------------------------------
# kernels: the one implementation of the body's kinematics and dynamics (the methods call them)
# ---------------------------------------------------------------------------------------------
@kernel(inline="always")
def body_rate(q, v, p, out):
    """``qdot = (R v, 1/2 quat * (0, omega))`` (7,) for ``q = (p, quat)`` and the twist ``v``."""
    R = np.empty((3, 3))
    quat_rot_into(q[3:7], R)
    for r in range(3):
        out[r] = R[r, 0] * v[0] + R[r, 1] * v[1] + R[r, 2] * v[2]
    w = np.empty(4)
    w[0], w[1], w[2], w[3] = 0.0, 0.5 * v[3], 0.5 * v[4], 0.5 * v[5]
    quat_mul_into(q[3:7], w, out[3:7])


@kernel(inline="always")
def body_normalize(q, p):
    """Renormalize the quaternion of ``q`` in place."""
    s = math.sqrt(q[3] * q[3] + q[4] * q[4] + q[5] * q[5] + q[6] * q[6])
    for i in range(3, 7):
        q[i] /= s


@kernel(inline="always")
def body_retract(q, dv, p, out):
    """``q (+) dv`` = ``(p + R dv_lin, quat * exp(dv_ang / 2))`` (first order in the translation)."""
    R = np.empty((3, 3))
    quat_rot_into(q[3:7], R)
    for r in range(3):
        out[r] = q[r] + R[r, 0] * dv[0] + R[r, 1] * dv[1] + R[r, 2] * dv[2]
    quat_exp_into(q[3:7], dv[3:6], 1.0, out[3:7])


@kernel(inline="always")
def body_dynamics(q, v, p, M, C, N):
    """``M = blockdiag(m I, I_b)``, ``C = -ad*_V (M V) = (m omega x v, omega x I_b omega)`` and
    ``N = m g R^T e_z`` (6,) from the packed body ``p``."""
    m, g = p[0], p[1]
    for i in range(6):
        for j in range(6):
            M[i, j] = 0.0
    for i in range(3):
        M[i, i] = m
        for j in range(3):
            M[3 + i, 3 + j] = p[2 + 3 * i + j]
    wx, wy, wz = v[3], v[4], v[5]
    l0 = p[2] * wx + p[3] * wy + p[4] * wz
    l1 = p[5] * wx + p[6] * wy + p[7] * wz
    l2 = p[8] * wx + p[9] * wy + p[10] * wz
    C[0] = m * (wy * v[2] - wz * v[1])
    C[1] = m * (wz * v[0] - wx * v[2])
    C[2] = m * (wx * v[1] - wy * v[0])
    C[3] = wy * l2 - wz * l1
    C[4] = wz * l0 - wx * l2
    C[5] = wx * l1 - wy * l0
    R = np.empty((3, 3))
    quat_rot_into(q[3:7], R)
    for i in range(3):
        N[i] = m * g * R[2, i]
        N[3 + i] = 0.0


@kernel
def body_plant_terms(q, v, p, M, C, N, A, b):
    """The simulator's model kernel of a packed rigid body: :func:`body_dynamics` and the rows
    and biases of its constraints (``FLAT_ON_SPHERE``: :func:`conmech._jit.tree.flat_tool_rows`
    with the body twist, ``ROLLING_ON_SPHERE``: :func:`conmech._jit.tree.rolling_rows`,
    ``SURFACE_CONTACT`` / ``SURFACE_ROLLING``: rows 0 / 1-3 of ``surface_rows``)."""
    body_dynamics(q, v, p, M, C, N)
    R = np.empty((3, 3))
    quat_rot_into(q[3:7], R)
    I6 = np.eye(6)
    z6 = np.zeros(6)
    A4, b4 = np.empty((4, 6)), np.empty(4)
    row = 0
    o = _HEAD
    last = -1  # the offset of the last surface pair solved: its normal and rolling rows share one solve
    for _ in range(int(p[11])):
        kind, npar = int(p[o]), int(p[o + 1])
        par = p[o + 2:o + 2 + npar]
        if kind == FLAT_ON_SPHERE:
            flat_tool_rows(R, q[0:3], I6, z6, v, z6[:3], z6[3:], par[0:3], par[3], A[row:row + 1], b[row:row + 1])
            row += 1
        elif kind == ROLLING_ON_SPHERE:
            rolling_rows(R, q[0:3], v, par[0:3], A[row:row + 3], b[row:row + 3])
            row += 3
        else:
            same = last >= 0 and int(p[last + 1]) == npar
            if same:
                for i in range(npar):
                    if p[last + 2 + i] != par[i]:
                        same = False
                        break
            if not same:
                surface_rows(R, q[0:3], v, par, A4, b4)
                last = o
            first, size = (0, 1) if kind == SURFACE_CONTACT else (1, 3)
            for i in range(size):
                b[row + i] = b4[first + i]
                for j in range(6):
                    A[row + i, j] = A4[first + i, j]
            row += size
        o += 2 + npar
    return 0


@kernel
def body_residual(q, p, H):
    """The holonomic residuals of the packed body's constraints (``d_z - rho`` of each
    ``FLAT_ON_SPHERE``, the gap of each ``SURFACE_CONTACT``)."""
    R = np.empty((3, 3))
    quat_rot_into(q[3:7], R)
    I6 = np.eye(6)
    z6 = np.zeros(6)
    A = np.empty((1, 6))
    b = np.empty(1)
    row = 0
    o = _HEAD
    for _ in range(int(p[11])):
        kind, npar = int(p[o]), int(p[o + 1])
        par = p[o + 2:o + 2 + npar]
        if kind == FLAT_ON_SPHERE:
            H[row] = flat_tool_rows(R, q[0:3], I6, z6, z6, z6[:3], z6[3:], par[0:3], par[3], A, b)
            row += 1
        elif kind == SURFACE_CONTACT:
            H[row] = surface_gap(R, q[0:3], par)
            row += 1
        o += 2 + npar


def pose(q) -> tuple[np.ndarray, np.ndarray]:
    """``(R, p)`` of a configuration ``q = (p, quat)``."""
    q = np.asarray(q, float)
    return quat_to_rot(q[3:7]), q[:3]


class BodyConstraint:
    """Rows ``A(q) V = 0`` on the body twist. Subclasses implement :meth:`rows` and
    :meth:`bias` (``b = Adot V``) and, for holonomic rows, :meth:`residual`.

    A constraint with a warm start (a contact solve) returns it from :meth:`create_data`; the
    body then passes it as the last argument of ``rows``, ``bias`` and ``residual`` (see
    :meth:`RigidBody.create_data`)."""

    size: int = 1
    holonomic: bool = True

    def create_data(self):
        """This constraint's warm start or cache (None: it keeps nothing)."""
        return None

    def check_data(self, data) -> None:
        """Raise unless ``data`` is of :meth:`create_data`'s kind (here: None)."""
        if data is not None:
            raise TypeError(f"{type(self).__name__} keeps no data; got {type(data).__name__}")

    def rows(self, q) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def bias(self, q, V) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def residual(self, q) -> np.ndarray:
        raise TypeError(f"{type(self).__name__} is not holonomic")


def _kernel_form(c):
    """``c.packed()`` when the rows, bias and residual in use are those of the class that defines
    ``packed`` (a subclass overriding any of them runs through its Python methods); else None."""
    if not hasattr(c, "packed") or overridden_hook(c, "packed", ("rows", "bias", "residual")):
        return None
    return c.packed()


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

    #: Contact rows are unit normals and tangents at the contact point: multipliers are forces [N]
    #: and moments [N m].
    constraint_rows_in_newtons = True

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
        packs = [_kernel_form(c) for c in self.constraints]
        # every constraint has a kernel form, of the rows its kind writes
        self._compiled = all(pk is not None and KIND_ROWS.get(int(pk[0])) == c.size
                             for pk, c in zip(packs, self.constraints))
        # the kernels the packed kinds need (a surface pair's rows): one binding per name; the
        # simulator's keep warm starts in its own copy of the parameters
        self._bindings: dict = {}
        self._warm_bindings: dict = {}
        for c in self.constraints if self._compiled else ():
            if not hasattr(c, "kernel_bindings"):
                continue
            for name, k in c.kernel_bindings().items():
                if self._bindings.setdefault(name, k) is not k:
                    self._compiled = False  # two different surface pairs: the per-call path
            self._warm_bindings.update(c.kernel_bindings(warm=True))
        head = np.concatenate(([self.mass, self.g], I.ravel(), [len(packs) if self._compiled else 0]))
        body = [np.concatenate(([kind, len(par)], np.asarray(par, float))) for kind, par in packs] \
            if self._compiled else []
        self._p = np.concatenate([head, *body])
        self._p.flags.writeable = False
        self._M = self._dynamics(np.array([0.0, 0, 0, 1, 0, 0, 0]), np.zeros(6))[0]  # constant: body_dynamics's M

    def plant_model(self) -> PlantModel | None:
        """The compiled model (:func:`body_plant_terms`, :func:`body_residual` and the SE(3)
        kernels :func:`body_rate`, :func:`body_retract`, :func:`body_normalize`) when every
        constraint offers a kernel form (``packed()``: :class:`~conmech.contact.FlatFingerOnSphere`,
        :class:`~conmech.contact.FingerRollingOnSphere`); None otherwise."""
        if not self._compiled:
            return None
        terms, residual = body_plant_terms, body_residual
        if not self._bindings:
            return PlantModel(terms, residual, self._p, rate=body_rate, retract=body_retract, normalize=body_normalize)
        b, w = self._bindings, self._warm_bindings
        return PlantModel(terms.specialize(**b), residual.specialize(**b), self._p, rate=body_rate,
                          retract=body_retract, normalize=body_normalize, warm_terms=terms.specialize(**w),
                          warm_residual=residual.specialize(**w))

    @property
    def nq(self) -> int:
        return 7

    def configuration_rate(self, q, v):
        out = np.empty(7)
        body_rate(np.ascontiguousarray(q, dtype=float), np.ascontiguousarray(v, dtype=float), self._p, out)
        return out

    def normalize(self, q):
        out = np.array(q, dtype=float)
        body_normalize(out, self._p)
        return out

    def retract(self, q, dv):
        """``g exp(dv^)`` to first order in the translation: ``p + R dv_lin``,
        ``quat * exp(dv_ang / 2)``."""
        out = np.empty(7)
        body_retract(np.ascontiguousarray(q, dtype=float), np.ascontiguousarray(dv, dtype=float), self._p, out)
        return out

    def _dynamics(self, q, v):
        M, C, N = np.empty((6, 6)), np.empty(6), np.empty(6)
        body_dynamics(np.ascontiguousarray(q, dtype=float), np.ascontiguousarray(v, dtype=float), self._p, M, C, N)
        return M, C, N

    def mass_matrix(self, q):
        return self._M.copy()

    def coriolis(self, q, v):
        return self._dynamics(q, v)[1]

    def gravity(self, q):
        return self._dynamics(q, np.zeros(6))[2]

    def terms(self, q, v):
        M, C, N = self._dynamics(q, v)
        return SystemTerms(M, C, N, self.constraint_jacobian(q), self.constraint_bias(q, v))

    def create_data(self):
        """The constraints' warm starts (a tuple, one entry per constraint; None when none keeps one)."""
        data = tuple(c.create_data() for c in self.constraints)
        return data if any(d is not None for d in data) else None

    def with_data(self, data):
        if data is None:
            return self
        if not isinstance(data, tuple) or len(data) != len(self.constraints):
            raise TypeError("data must come from this body's create_data()")
        for c, d in zip(self.constraints, data):
            c.check_data(d)
        view = copy.copy(self)
        view._cdata = data
        return view

    _cdata: tuple | None = None

    def _each(self, method: str, *args, holonomic_only: bool = False):
        data = self._cdata
        out = []
        for i, c in enumerate(self.constraints):
            if holonomic_only and not c.holonomic:
                continue
            d = None if data is None else data[i]
            out.append(getattr(c, method)(*args) if d is None else getattr(c, method)(*args, d))
        return out

    def constraint_jacobian(self, q):
        if not self.constraints:
            return np.zeros((0, 6))
        return np.vstack(self._each("rows", q))

    def constraint_bias(self, q, v):
        if not self.constraints:
            return np.zeros(0)
        return np.concatenate(self._each("bias", q, v))

    def constraint_residual(self, q):
        if self.n_holonomic == 0:
            return super().constraint_residual(q)
        return np.concatenate(self._each("residual", q, holonomic_only=True))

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
