"""Montana's contact kinematics and its inversions (Section IV; Montana 1988; Murray, Li &
Sastry 1994, ch. 5).

Contact coordinates ``eta = (alpha_o, alpha_f, psi)`` (object point, finger point, contact
angle). With ``R_psi = [[cos psi, -sin psi], [-sin psi, -cos psi]]``,
``Kt_o = R_psi K_o R_psi`` and the twist ``(v_x, v_y, v_z, w_x, w_y, w_z)`` of the finger's
material frame coinciding with the finger contact frame L_f, relative to the object, in
L_f's axes::

    alpha_f' = M_f^-1 (K_f + Kt_o)^-1 ([-w_y, w_x] - Kt_o [v_x, v_y])
    alpha_o' = M_o^-1 R_psi (K_f + Kt_o)^-1 ([-w_y, w_x] + K_f [v_x, v_y])
    psi'     = w_z + T_f M_f alpha_f' + T_o M_o alpha_o',       v_z = 0

Sliding inverse (eq. 26, with the sign that Montana's equations give), rolling inverse (eq. 32).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ..errors import ChartDomainError, ShapeError
from ..linalg import as_matrix, as_vector
from . import solve
from .surfaces import ParametricSurface

__all__ = ["ContactPair", "ContactState", "solve_error", "check_warm_start", "R_psi", "contact_frame_rotation"]

R0 = np.array([[0.0, -1.0], [1.0, 0.0]])


def R_psi(psi: float) -> np.ndarray:
    c, s = np.cos(psi), np.sin(psi)
    return np.array([[c, -s], [-s, -c]])


def contact_frame_rotation(psi: float) -> np.ndarray:
    """Orientation of L_f relative to L_o: ``[[c, -s, 0], [-s, -c, 0], [0, 0, -1]]`` (normals opposite)."""
    c, s = np.cos(psi), np.sin(psi)
    return np.array([[c, -s, 0.0], [-s, -c, 0.0], [0.0, 0.0, -1.0]])


def _split(eta):
    eta = np.asarray(eta, float)
    if eta.shape != (5,):
        raise ShapeError(f"eta = (alpha_o, alpha_f, psi) must have shape (5,), got {eta.shape}")
    return eta[:2], eta[2:4], float(eta[4])


class ContactState(NamedTuple):
    """The contact of a :class:`ContactPair` at a pose and twist (:meth:`ContactPair.contact`).

    Attributes
    ----------
    eta : ndarray (5,)
        ``(alpha_o, alpha_f, psi)``.
    eta_dot : ndarray (5,)
        Their rates along the twist (Montana's equations where the gap is 0).
    rows : ndarray (4, 6)
        On the finger's body twist: the normal row (``H' = rows[0] . V``), the rolling rows along
        the object's ``x_o`` and ``y_o`` at the contact and the spin row about the normal.
    bias : ndarray (4,)
        ``Adot V`` of the four rows.
    gap : float
        ``H``, the signed distance along the object's normal [m] (negative in penetration).
    """

    eta: np.ndarray
    eta_dot: np.ndarray
    rows: np.ndarray
    bias: np.ndarray
    gap: float


_SOLVE_ERRORS = {
    solve.NO_CONVERGENCE: "the common-normal solve did not converge (start it closer: seed=)",
    solve.WRONG_SIDE: "the normals at the solution are not opposite: the finger faces the far side of the object "
                      "(seed= on the near side)",
    solve.SINGULAR: "the contact is not isolated (K_f + R_psi K_o R_psi is singular: flat on flat, or a "
                    "cylinder's axis along a flat direction)",
    solve.NOT_FINITE: "the surfaces' geometry is not finite there",
    solve.OUT_OF_DOMAIN: "the contact point left a surface's parametrization domain (past a pole: turn the "
                         "surface's frame, rotation=, so the contact stays inside)",
}


def check_warm_start(warm, name: str) -> None:
    """Raise unless ``warm`` can hold the solve's warm start: a writable, C-contiguous float64
    array of shape (4,) with finite entries (the compiled solve writes into it)."""
    if not (isinstance(warm, np.ndarray) and warm.shape == (4,) and warm.dtype == np.float64
            and warm.flags.c_contiguous and warm.flags.writeable):
        raise ShapeError(f"{name} must be a writable float64 array of shape (4,) (from create_data()), got "
                         f"{type(warm).__name__} {getattr(warm, 'shape', '')} {getattr(warm, 'dtype', '')}")
    if not np.all(np.isfinite(warm)):
        raise ValueError(f"{name} = {warm} is not finite; make a fresh one with create_data()")


def solve_error(status: int) -> str:
    """What a status of the common-normal solve (:mod:`conmech.contact.solve`) means, with a remedy."""
    return _SOLVE_ERRORS.get(status, f"status {status}")


@dataclass(frozen=True)
class ContactPair:
    """An object surface and a finger surface in contact.

    The numpy methods are Montana's equations and their inversions in the contact coordinates
    ``eta``; :meth:`contact` finds ``eta`` from the bodies' relative pose (the compiled common-normal
    solve of :mod:`conmech.contact.solve`), for any two surfaces.
    """

    obj: ParametricSurface
    finger: ParametricSurface

    def state_kernel(self):
        """:func:`conmech.contact.solve.contact_state` specialized to the two surfaces."""
        return solve.contact_state.specialize(obj_geometry=self.obj.geometry_kernel(),
                                              finger_geometry=self.finger.geometry_kernel())

    def contact(self, R, p, V=None, *, seed=None, tol: float = solve.TOL, maxit: int = solve.MAXIT,
                rcond: float = solve.RCOND, warm: np.ndarray | None = None) -> ContactState:
        """The contact coordinates, their rates, the contact rows and the gap at a relative pose.

        Parameters
        ----------
        R : array_like (3, 3), p : array_like (3,)
            The finger body's pose in the object's frame.
        V : array_like (6,), optional
            The finger's body twist ``(v, w)`` relative to the object, in its body axes; zero if
            not given.
        seed : array_like (4,) or (5,), optional
            Start of the solve, ``(alpha_o, alpha_f)`` (a trailing ``psi`` is ignored); zeros if
            not given.
        tol : float
            Newton stops when its largest step is below it (in the surfaces' parameters).
        maxit : int
            Newton iterations at most.
        rcond : float
            A contact whose conditions' Jacobian has ``sigma_min <= rcond sigma_max`` is singular.
        warm : ndarray (4,), optional
            A warm start (a data object's), used before ``seed`` and overwritten with the solution.

        Returns
        -------
        ContactState

        Raises
        ------
        ChartDomainError
            No contact near the start, the far side, a contact that is not isolated, or a
            solution outside either surface's domain.
        """
        R = np.ascontiguousarray(as_matrix(R, "R", 3, 3))
        p = np.ascontiguousarray(as_vector(p, "p", 3))
        V = np.zeros(6) if V is None else np.ascontiguousarray(as_vector(V, "V", 6))
        if R.ndim != 2 or p.ndim != 1 or V.ndim != 1:
            raise ShapeError(f"R, p and V must be (3, 3), (3,) and (6,), got {R.shape}, {p.shape} and {V.shape}")
        if not (tol > 0 and rcond > 0 and int(maxit) >= 1):
            raise ValueError(f"tol and rcond must be positive and maxit at least 1, got tol = {tol}, rcond = {rcond}, "
                             f"maxit = {maxit}")
        if warm is not None:
            check_warm_start(warm, "warm")
            alpha = warm
        elif seed is None:
            alpha = np.zeros(4)
        else:
            sd = np.asarray(seed, float).ravel()
            if sd.shape not in ((4,), (5,)) or not np.all(np.isfinite(sd)):
                raise ShapeError(f"seed must be finite (alpha_o, alpha_f[, psi]) of length 4 or 5, got {seed!r}")
            alpha = sd[:4].copy()
        start = alpha.copy()
        eta, etad, A, b, gap = np.empty(5), np.empty(5), np.empty((4, 6)), np.empty(4), np.empty(1)
        st = self.state_kernel()(R, p, V, alpha, float(tol), int(maxit), float(rcond), eta, etad, A, b, gap)
        if st != 0:
            alpha[:] = start
            raise ChartDomainError(f"{self.obj.name} / {self.finger.name}: {solve_error(st)}; started at "
                                   f"alpha = {start}")
        return ContactState(eta, etad, A, b, float(gap[0]))

    def _forms(self, eta):
        ao, af, psi = _split(eta)
        return (self.obj.metric(ao), self.obj.curvature(ao), self.obj.torsion(ao),
                self.finger.metric(af), self.finger.curvature(af), self.finger.torsion(af), R_psi(psi))

    def rates(self, eta, twist) -> np.ndarray:
        """Montana's equations: ``eta'`` from the contact-frame twist (its v_z must be 0)."""
        Mo, Ko, To, Mf, Kf, Tf, Rp = self._forms(eta)
        tw = np.asarray(twist, float)
        vxy, w = tw[:2], tw[3:]
        Kto = Rp @ Ko @ Rp
        Kinv_rhs_f = np.linalg.solve(Kf + Kto, np.array([-w[1], w[0]]) - Kto @ vxy)
        af_dot = np.linalg.solve(Mf, Kinv_rhs_f)
        ao_dot = np.linalg.solve(Mo, Rp @ np.linalg.solve(Kf + Kto, np.array([-w[1], w[0]]) + Kf @ vxy))
        psi_dot = w[2] + (Tf @ Mf @ af_dot)[0] + (To @ Mo @ ao_dot)[0]
        return np.concatenate((ao_dot, af_dot, [psi_dot]))

    def sliding_twist(self, eta, eta_dot) -> np.ndarray:
        """Eq. 26 inverted: the contact-frame twist (with ``v_z = 0``) that produces ``eta_dot``.

        The twist::

            [v_x, v_y] = R_psi M_o ao' - M_f af'
            [w_x, w_y] = -R0 (R_psi K_o M_o ao' + K_f M_f af')
            w_z        = psi' - T_f M_f af' - T_o M_o ao'
        """
        Mo, Ko, To, Mf, Kf, Tf, Rp = self._forms(eta)
        ed = np.asarray(eta_dot, float)
        ao_d, af_d, psi_d = ed[:2], ed[2:4], ed[4]
        vxy = Rp @ Mo @ ao_d - Mf @ af_d
        wxy = -R0 @ (Rp @ Ko @ Mo @ ao_d + Kf @ Mf @ af_d)
        wz = psi_d - (Tf @ Mf @ af_d)[0] - (To @ Mo @ ao_d)[0]
        return np.array([vxy[0], vxy[1], 0.0, wxy[0], wxy[1], wz])

    def sliding_map(self, eta) -> np.ndarray:
        """The linear map ``eta' -> twist`` of :meth:`sliding_twist`, shape (6, 5)."""
        return np.column_stack([self.sliding_twist(eta, e) for e in np.eye(5)])

    def rolling_twist(self, eta, af_dot) -> np.ndarray:
        """Eq. 32: rolling without slipping or spinning (``v = 0``, ``w_z = 0``)::

            [w_x, w_y] = -R0 (K_f + Kt_o) M_f af'
        """
        Mo, Ko, To, Mf, Kf, Tf, Rp = self._forms(eta)
        wxy = -R0 @ ((Kf + Rp @ Ko @ Rp) @ Mf @ np.asarray(af_dot, float))
        return np.array([0.0, 0.0, 0.0, wxy[0], wxy[1], 0.0])

    def finger_pose(self, eta) -> tuple[np.ndarray, np.ndarray]:
        """Pose ``(R, p)`` of the finger's body frame relative to the object's frame:
        ``g_OF = g_O,Lo(alpha_o) (R(psi), 0) g_F,Lf(alpha_f)^-1``."""
        ao, af, psi = _split(eta)
        Ro, po = self.obj.frame(ao), self.obj.point(ao)
        Rf, pf = self.finger.frame(af), self.finger.point(af)
        Rc = Ro @ contact_frame_rotation(psi)
        R = Rc @ Rf.T
        return R, po - R @ pf

    def contact_to_body(self, eta) -> np.ndarray:
        """``Ad_{g_F,Lf}`` (6, 6): a twist of the material frame at L_f (in L_f axes) to the
        finger's body twist (at F's origin, in F's axes)."""
        from ..geometry.se3 import adjoint

        _, af, _ = _split(eta)
        return adjoint(self.finger.frame(af), self.finger.point(af))
