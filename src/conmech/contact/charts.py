"""Contact coordinates as a chart of the configuration space of a body in contact.

:class:`FingerOnSphereChart` — a rigid body with a flat fingertip (plane z = 0 of its body
frame) on a fixed sphere: ``eta = (u_o, v_o, u_f, v_f, psi)`` (sphere point, finger point,
contact angle). Sliding (one constraint, Example 3): eta is a chart of the
5-dimensional Q and ``V = J(eta) eta'`` with ``J = Ad_{g_F,Lf} S(eta)`` (S the sliding
inverse, eq. 26). ``J`` and ``Jdot eta' = sum_l dJ/deta_l eta'_l eta'`` are derived
symbolically. ``phi(q)`` recomputes eta from the pose; ``eta'`` comes from Montana's
equations.
"""

from __future__ import annotations

import numpy as np
import sympy as sp

from ..dynamics.chart import Chart, ChartState
from ..dynamics.rigid_body import RigidBody, pose
from ..errors import ChartDomainError, ShapeError
from .montana import ContactPair
from .surfaces import plane, sphere, u_, v_

__all__ = ["FingerOnSphereChart"]


def _hat(p):
    return sp.Matrix([[0, -p[2], p[1]], [p[2], 0, -p[0]], [-p[1], p[0], 0]])


class FingerOnSphereChart(Chart):
    """Contact coordinates of a flat fingertip sliding on a sphere.

    Parameters
    ----------
    radius : float
        Sphere radius rho [m].
    center : array_like (3,)
        Sphere centre in the world [m] (the sphere's frame is parallel to the world's).
    finger_radius : float
        Radius of the fingertip disc: the chart's domain is ``|alpha_f| < finger_radius``.
    latitude_margin : float
        Domain ``|u_o| < pi/2 - margin`` (the sphere coordinates are singular at the poles).
    gap_tolerance : float, optional
        Largest accepted ``|H|`` [m] of a pose given to :meth:`inverse`/:meth:`evaluate`
        (H the tool plane's signed distance to the sphere); default ``1e-6 rho`` (the
        contact is assumed). A larger value extends the chart to a tube around the contact
        manifold by the normal projection: eta of a pose off the surface is eta of the pose
        moved along the tool normal onto the sphere (for plants with soft contact).
    """

    nq = 7  # it reads a rigid body's (position, quaternion)

    def __init__(self, radius: float, center=(0.0, 0.0, 0.0), *, finger_radius: float = 0.05,
                 latitude_margin: float = 0.05, gap_tolerance: float | None = None):
        self.rho = float(radius)
        self.gap_tolerance = 1e-6 * self.rho if gap_tolerance is None else float(gap_tolerance)
        if not self.gap_tolerance > 0:
            raise ValueError(f"gap_tolerance must be positive, got {gap_tolerance}")
        self.center = np.asarray(center, float)
        self.finger_radius = float(finger_radius)
        self.latitude_margin = float(latitude_margin)
        self.pair = ContactPair(sphere(self.rho), plane())
        self.n, self.m = 6, 5
        self.coordinate_names = ("u_o", "v_o", "u_f", "v_f", "psi")
        self.period = (None, 2 * np.pi, None, None, 2 * np.pi)
        eta = sp.symbols("u_o v_o u_f v_f psi", real=True)
        etad = sp.symbols("u_o_dot v_o_dot u_f_dot v_f_dot psi_dot", real=True)
        uo, vo, uf, vf, psi = eta
        sph = self.pair.obj
        Mo = sph.M_sym.xreplace({u_: uo, v_: vo})
        Ko = sph.K_sym.xreplace({u_: uo, v_: vo})
        To = sph.T_sym.xreplace({u_: uo, v_: vo})
        Rp = sp.Matrix([[sp.cos(psi), -sp.sin(psi)], [-sp.sin(psi), -sp.cos(psi)]])
        R0 = sp.Matrix([[0, -1], [1, 0]])
        cols = []
        for e in [sp.eye(5)[:, i] for i in range(5)]:
            ao, af, pd = e[0:2, 0], e[2:4, 0], e[4, 0]
            vxy = Rp * Mo * ao - af
            wxy = -R0 * (Rp * Ko * Mo * ao)
            wz = pd - (To * Mo * ao)[0, 0]
            cols.append(sp.Matrix([vxy[0], vxy[1], 0, wxy[0], wxy[1], wz]))
        S = sp.Matrix.hstack(*cols)
        pf = sp.Matrix([uf, vf, 0])
        Ad = sp.zeros(6, 6)
        Ad[:3, :3] = sp.eye(3)
        Ad[:3, 3:] = _hat(pf)
        Ad[3:, 3:] = sp.eye(3)
        self.J_sym = sp.simplify(Ad * S)
        jd = sp.zeros(6, 5)
        for l in range(5):
            jd += self.J_sym.diff(eta[l]) * etad[l]
        self.Jdot_sym = jd * sp.Matrix(etad)
        self._eta_sym, self._etad_sym = eta, etad

    def kernels(self):
        """``(chart_eval, chart_jacobian, chart_jdot)``: kernels generated from the SymPy
        expressions (the sphere's Gauss frame, ``J(eta)``, ``Jdot(eta, eta') eta'``) and
        :func:`conmech.contact.finger_kernels.finger_chart_eval` specialized to them."""
        ks = self.__dict__.get("_kernels")
        if ks is None:
            from .._jit.codegen import compile_fillers, filler_source
            from .finger_kernels import finger_chart_eval

            obj = self.pair.obj
            mod = compile_fillers("finger_chart", [
                filler_source("sphere_frame", [("ao", [obj.u, obj.v])], [("F", obj.frame_sym)]),
                filler_source("chart_jacobian", [("eta", self._eta_sym)], [("J", self.J_sym)]),
                filler_source("chart_jdot", [("eta", self._eta_sym), ("etad", self._etad_sym)],
                              [("jd", self.Jdot_sym)])])
            ev = finger_chart_eval.specialize(sphere_frame=mod.sphere_frame, chart_jacobian=mod.chart_jacobian,
                                              chart_jdot=mod.chart_jdot)
            ks = self.__dict__["_kernels"] = (ev, mod.chart_jacobian, mod.chart_jdot)
        return ks

    def chart_kernel(self):
        """``(kernel, params)`` for :func:`conmech.control.laws.hybrid_step`: the chart on a rigid
        body's configuration and twist (:func:`conmech.contact.finger_kernels.body_chart`)."""
        from .finger_kernels import body_chart

        center, rho, gap, lat, finger = self.domain_settings()
        return (body_chart.specialize(pose_chart_eval=self.kernels()[0]),
                np.concatenate((np.asarray(center, float), [rho, gap, lat, finger])))

    def domain_settings(self):
        """``(center, rho, gap_tolerance, lat_max, finger_radius)`` as the kernels take them."""
        return self.center, self.rho, self.gap_tolerance, np.pi / 2 - self.latitude_margin, self.finger_radius

    # -- domain -------------------------------------------------------------------
    def in_domain(self, eta) -> bool:
        eta = np.asarray(eta, float)
        return bool(abs(eta[0]) < np.pi / 2 - self.latitude_margin and np.hypot(eta[2], eta[3]) < self.finger_radius)

    def check_domain(self, eta):
        eta = np.asarray(eta, dtype=float)
        if eta.shape != (5,):
            raise ShapeError(f"eta must have shape (5,), got {eta.shape}")
        if not np.all(np.isfinite(eta)):
            raise ChartDomainError(f"eta = {eta} is not finite")
        if abs(eta[0]) >= np.pi / 2 - self.latitude_margin:
            raise ChartDomainError(f"contact latitude u_o = {eta[0]:.4f} is at a pole of the sphere coordinates "
                                   f"(|u_o| must stay below pi/2 - {self.latitude_margin}); rotate the sphere frame")
        if np.hypot(eta[2], eta[3]) >= self.finger_radius:
            raise ChartDomainError(f"the contact point alpha_f = {eta[2:4]} left the fingertip disc "
                                   f"(radius {self.finger_radius} m)")
        return eta

    # -- maps ---------------------------------------------------------------------
    def psi(self, eta) -> np.ndarray:
        """The body configuration ``q = (p, quat)`` in the world for contact coordinates eta."""
        eta = self.check_domain(eta)
        R, p = self.pair.finger_pose(eta)
        return RigidBody.configuration(R, self.center + p)

    def jacobian(self, eta) -> np.ndarray:
        J = np.empty((6, 5))
        self.kernels()[1](np.ascontiguousarray(self.check_domain(eta)), J)
        return J

    def jdot_phidot(self, eta, eta_dot) -> np.ndarray:
        jd = np.empty(6)
        self.kernels()[2](np.ascontiguousarray(self.check_domain(eta)),
                                  np.ascontiguousarray(eta_dot, dtype=float), jd)
        return jd

    def inverse(self, q) -> np.ndarray:
        """eta recomputed from the pose: the contact normal is ``-z`` of the tool, the contact
        point the foot of the sphere centre on the tool plane (``|H| <= gap_tolerance``)."""
        return self.evaluate(q, np.zeros(6)).phi

    def inverse_velocity(self, q, V) -> np.ndarray:
        return self.evaluate(q, V).phidot

    def domain_error(self, status: int, R, p) -> ChartDomainError:
        """The :class:`ChartDomainError` for a status of
        :func:`conmech.contact.finger_kernels.finger_chart_eval` at the pose ``(R, p)``."""
        d = -np.asarray(R).T @ (np.asarray(p) - self.center)
        if status == 1:
            return ChartDomainError(f"the fingertip is not on the sphere: gap H = {d[2] - self.rho:.6g} m exceeds "
                                    f"gap_tolerance = {self.gap_tolerance:.3g} m (raise gap_tolerance for a soft "
                                    f"contact)")
        if status == 2:
            u = float(np.arcsin(np.clip(-np.asarray(R)[2, 2], -1.0, 1.0)))
            return ChartDomainError(f"contact latitude u_o = {u:.4f} is at a pole of the sphere coordinates "
                                    f"(|u_o| must stay below pi/2 - {self.latitude_margin}); rotate the sphere frame")
        if status == 3:
            return ChartDomainError(f"the contact point alpha_f = {d[:2]} left the fingertip disc "
                                    f"(radius {self.finger_radius} m)")
        return ChartDomainError("the contact chart's rates are not finite at this pose (a singular contact map)")

    def evaluate(self, q, v) -> ChartState:
        """eta, eta' (from the body twist v), J and ``Jdot eta'`` — one kernel
        (:func:`conmech.contact.finger_kernels.finger_chart_eval`).

        Raises
        ------
        ChartDomainError
            Off the sphere (gap beyond tolerance), at a pole, or off the fingertip disc.
        """
        q = np.asarray(q, float)
        v = np.asarray(v, float)
        if q.shape != (7,) or v.shape != (6,):
            raise ShapeError(f"q must have shape (7,) and v (6,), got {q.shape} and {v.shape}")
        R, p = pose(q)
        R, p = np.ascontiguousarray(R), np.ascontiguousarray(p)
        eta, etad, J, jd = np.empty(5), np.empty(5), np.empty((6, 5)), np.empty(6)
        st = self.kernels()[0](R, p, v, *self.domain_settings(), eta, etad, J, jd)
        if st != 0:
            raise self.domain_error(st, R, p)
        return ChartState(eta, etad, J, jd)
