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

from ..compile import kernel
from ..dynamics.constrained import force_coordinates_kernel
from ..errors import ShapeError
from ..geometry.se3 import quat_rot_into, to_object
from ..linalg import default_rcond, workspace
from .constraints import SurfaceContact
from .solve import contact_state

__all__ = ["FingerRollingBasis", "SurfaceRollingBasis", "rolling_jacobian", "rolling_jdot_u", "rolling_quasi_velocity",
           "rolling_velocity_chart", "surface_rolling_chart"]


@kernel(inline="always")
def rolling_jacobian(q, bp, J):
    """``J(q) = [hat(p_f) B; B]`` (6, 2) at the body configuration ``q = (p, quat)``; ``bp = (centre
    (3), rho)``, ``p_f = (d_x, d_y, 0)`` with ``d = R^T (c - p)``."""
    R = np.empty((3, 3))
    quat_rot_into(q[3:7], R)
    e0, e1, e2 = bp[0] - q[0], bp[1] - q[1], bp[2] - q[2]
    d0 = R[0, 0] * e0 + R[1, 0] * e1 + R[2, 0] * e2
    d1 = R[0, 1] * e0 + R[1, 1] * e1 + R[2, 1] * e2
    ir = 1.0 / bp[3]
    # B = [[0, 1], [-1, 0], [0, 0]] / rho; hat(p_f) B with p_f = (d0, d1, 0)
    J[0, 0], J[0, 1] = 0.0, 0.0
    J[1, 0], J[1, 1] = 0.0, 0.0
    J[2, 0], J[2, 1] = -d0 * ir, -d1 * ir
    J[3, 0], J[3, 1] = 0.0, ir
    J[4, 0], J[4, 1] = -ir, 0.0
    J[5, 0], J[5, 1] = 0.0, 0.0


@kernel(inline="always")
def rolling_jdot_u(u, bp, out):
    """``Jdot u = [(u, 0) x (B u); 0]`` (6,)."""
    ir = 1.0 / bp[3]
    w0, w1 = u[1] * ir, -u[0] * ir  # B u (its third entry is 0)
    out[0] = 0.0
    out[1] = 0.0
    out[2] = u[0] * w1 - u[1] * w0
    out[3] = 0.0
    out[4] = 0.0
    out[5] = 0.0


@kernel(inline="always")
def rolling_quasi_velocity(J, v, u):
    """``u = argmin |J u - v|`` (m,): the least-squares coordinates of ``v`` in ``range J``
    (:func:`conmech.dynamics.constrained.force_coordinates_kernel` with ``A = J^T``)."""
    n, m = J.shape
    force_coordinates_kernel(np.ascontiguousarray(J.T), v, default_rcond(n, m), workspace(n, m), u)


@kernel
def rolling_velocity_chart(q, v, bp, phi, phidot, J, jd):
    """The rolling basis in the chart-kernel form of :func:`conmech.control.laws.hybrid_step`, for
    the velocity law (eq. 21): ``phi = phidot = u = argmin |J u - v|``, ``J``, ``Jdot u``; returns 0.
    (With ``phi_d = phidot_d = u_d``, ``phidd_d = udot_d``, ``K_p`` the velocity gain and ``K_v = 0``,
    the hybrid step is eq. 21.)"""
    rolling_jacobian(q, bp, J)
    rolling_quasi_velocity(J, v, phi)
    rolling_jdot_u(phi, bp, jd)
    for i in range(phi.shape[0]):
        phidot[i] = phi[i]
    return 0


class FingerRollingBasis:
    """``J(q)`` (6, 2) for the rolling fingertip on a sphere of radius rho at ``center``."""

    nq = 7  # it reads a rigid body's (position, quaternion)

    def __init__(self, radius: float, center=(0.0, 0.0, 0.0)):
        if not radius > 0:
            raise ValueError(f"radius must be positive, got {radius}")
        self.rho = float(radius)
        self.center = np.asarray(center, float)
        self.B = np.array([[0.0, 1.0], [-1.0, 0.0], [0.0, 0.0]]) / self.rho
        self.n, self.m = 6, 2
        self.coordinate_names = ("u_f_dot", "v_f_dot")
        self._bp = np.concatenate((self.center, [self.rho]))

    def _q(self, q):
        q = np.ascontiguousarray(q, dtype=float)
        if q.shape != (7,):
            raise ShapeError(f"q must have shape (7,), got {q.shape}")
        return q

    def contact_point(self, q) -> np.ndarray:
        """The contact point on the fingertip, ``p_f = (d_x, d_y, 0)``, ``d = R^T (c - p)``."""
        J = self.jacobian(q)
        return np.array([-J[2, 0] * self.rho, -J[2, 1] * self.rho, 0.0])

    def jacobian(self, q) -> np.ndarray:
        J = np.empty((6, 2))
        rolling_jacobian(self._q(q), self._bp, J)
        return J

    def jdot_u(self, q, u) -> np.ndarray:
        out = np.empty(6)
        rolling_jdot_u(np.ascontiguousarray(u, dtype=float), self._bp, out)
        return out

    def quasi_velocity(self, q, v, J=None) -> np.ndarray:
        """``u = argmin |J u - v|`` (the least-squares quasi-velocity; ``J = jacobian(q)`` unless given)."""
        J = self.jacobian(q) if J is None else np.ascontiguousarray(J, dtype=float)
        u = np.empty(2)
        rolling_quasi_velocity(J, np.ascontiguousarray(v, dtype=float), u)
        return u

    def chart_kernel(self):
        """``(kernel, params)``: :func:`rolling_velocity_chart` for the one-kernel controller step."""
        return rolling_velocity_chart, self._bp


@kernel
def basis(eta, B):
    """Placeholder: the rolling basis ``B(eta)`` (6, 2) generated from
    :func:`conmech.contact.charts.rolling_basis`."""
    raise NotImplementedError("bind with specialize(basis=...)")


@kernel
def basis_rate(eta, u, bd):
    """Placeholder: ``Bdot u`` (6,) generated from :func:`conmech.contact.charts.rolling_basis`."""
    raise NotImplementedError("bind with specialize(basis_rate=...)")


@kernel
def surface_rolling_chart(q, v, rp, phi, phidot, J, jd):
    """The rolling basis of a rigid body ``q = (p, quat)`` on a surface pair in the chart-kernel form
    of :func:`conmech.control.laws.hybrid_step` (eq. 21): ``J = B(eta(q))`` (6, 2), ``phi = phidot =
    u = argmin |J u - v|`` and ``jd = Bdot u``; ``rp`` as :data:`ROWS_PARAMS`. Returns 0, or the
    solve's status."""
    R = np.empty((3, 3))
    quat_rot_into(q[3:7], R)
    Rr, pr = np.empty((3, 3)), np.empty(3)
    to_object(rp, R, q[0:3], Rr, pr)
    alpha = rp[15:19].copy()
    eta, etad, A, b, gap = np.empty(5), np.empty(5), np.empty((4, 6)), np.empty(4), np.empty(1)
    st = contact_state(Rr, pr, v, alpha, rp[12], int(rp[13]), rp[14], eta, etad, A, b, gap)
    if st != 0:
        return st
    basis(eta, J)
    rolling_quasi_velocity(J, v, phi)
    basis_rate(eta, phi, jd)
    for i in range(phi.shape[0]):
        phidot[i] = phi[i]
    return 0


class SurfaceRollingBasis:
    """``J(q)`` (6, 2) of a rigid body's finger surface rolling without slipping or spinning on a
    fixed object surface — any two conmech surfaces (eq. 32), ``u = alpha_f'``.

    ``J = B(eta(q))`` with ``eta`` from the compiled common-normal solve (warm-started from the
    basis's data) and ``B``, ``Jdot u`` generated from :func:`conmech.contact.charts.rolling_basis`.

    Parameters
    ----------
    obj, finger, rotation, position, seed
        As :class:`conmech.contact.constraints.SurfaceContact` (``seed`` may be a full ``eta``).
    """

    nq = 7

    def __init__(self, obj, finger, *, rotation=None, position=(0.0, 0.0, 0.0), seed=None):
        self.contact = SurfaceContact(obj, finger, rotation=rotation, position=position, seed=seed)
        self.pair = self.contact.pair
        self.n, self.m = 6, 2
        self.coordinate_names = ("u_f_dot", "v_f_dot")
        self._data = None

    def create_data(self, model=None) -> np.ndarray:
        """The contact solve's warm start (4,)."""
        return self.contact.create_data()

    def with_data(self, data):
        if data is None:
            return self
        self.contact.check_data(data)
        self.kernels()  # built once on the basis, shared by its views
        view = object.__new__(type(self))
        view.__dict__.update(self.__dict__)
        view._data = data
        return view

    def kernels(self):
        """``(basis, basis_rate, eta_rate)``: kernels ``B(eta)``, ``Bdot u`` and ``E(eta)`` generated
        from :func:`conmech.contact.charts.rolling_basis`."""
        ks = self.__dict__.get("_kernels")
        if ks is None:
            from .._jit.codegen import compile_fillers, filler_source
            from .charts import rolling_basis

            B, Bd, E, eta, u = rolling_basis(self.pair)
            mod = compile_fillers("surface_rolling", [
                filler_source("basis", [("eta", eta)], [("B", B)]),
                filler_source("basis_rate", [("eta", eta), ("u", u)], [("bd", Bd)]),
                filler_source("eta_rate", [("eta", eta)], [("E", E)])])
            ks = self.__dict__["_kernels"] = (mod.basis, mod.basis_rate, mod.eta_rate)
        return ks

    def eta(self, q) -> np.ndarray:
        """The contact coordinates at ``q`` (the solve)."""
        return self.contact.contact(q, None, self._data).eta

    def jacobian(self, q) -> np.ndarray:
        J = np.empty((6, 2))
        self.kernels()[0](self.eta(q), J)
        return J

    def jdot_u(self, q, u) -> np.ndarray:
        out = np.empty(6)
        self.kernels()[1](self.eta(q), self._u(u), out)
        return out

    def eta_rate(self, q, u) -> np.ndarray:
        """``eta' = E(eta) u`` (5,) while rolling."""
        E = np.empty((5, 2))
        self.kernels()[2](self.eta(q), E)
        return E @ self._u(u)

    @staticmethod
    def _u(u) -> np.ndarray:
        u = np.ascontiguousarray(u, dtype=float)
        if u.shape != (2,):
            raise ShapeError(f"u = alpha_f' must have shape (2,), got {u.shape}")
        return u

    def chart_kernel(self):
        """``(kernel, params)``: :func:`surface_rolling_chart` for the one-kernel controller step
        (every solve starts at the seed)."""
        B, Bd, _ = self.kernels()
        return (surface_rolling_chart.specialize(obj_geometry=self.pair.obj.geometry_kernel(),
                                                 finger_geometry=self.pair.finger.geometry_kernel(), basis=B,
                                                 basis_rate=Bd), self.contact.rows_params())

    def quasi_velocity(self, q, v, J=None) -> np.ndarray:
        """``u = argmin |J u - v|`` (``J = jacobian(q)`` unless given)."""
        J = self.jacobian(q) if J is None else np.ascontiguousarray(J, dtype=float)
        u = np.empty(2)
        rolling_quasi_velocity(J, np.ascontiguousarray(v, dtype=float), u)
        return u
