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
from . import solve
from .constraints import SurfaceContact
from .montana import ContactPair
from .surfaces import plane, sphere

__all__ = ["FingerOnSphereChart", "SurfaceContactChart", "SurfaceContactChartData", "sliding_jacobian", "ETA_NAMES"]


def _hat(p):
    return sp.Matrix([[0, -p[2], p[1]], [p[2], 0, -p[0]], [-p[1], p[0], 0]])


ETA_NAMES = ("u_o", "v_o", "u_f", "v_f", "psi")


def sliding_jacobian(pair: ContactPair, simplify: bool = False):
    """The contact-coordinate chart's ``J(eta)`` and ``Jdot(eta, eta') eta'`` for any surface pair, in SymPy.

    ``V = J(eta) eta'`` with ``J = Ad_{g_F,Lf}(alpha_f) S(eta)``: ``S`` the sliding inverse (eq. 26,
    the contact-frame twist of :meth:`ContactPair.sliding_twist`) and ``Ad`` carrying a twist at the
    finger's contact frame ``L_f = (F_f(alpha_f), c_f(alpha_f))`` to the finger's body twist.

    Returns
    -------
    J : Matrix (6, 5)
    Jdot : Matrix (6, 1)
        ``sum_l dJ/deta_l eta'_l eta'``.
    eta, etad : tuple of Symbol
    """
    eta = sp.symbols(" ".join(ETA_NAMES), real=True)
    etad = sp.symbols(" ".join(f"{n}_dot" for n in ETA_NAMES), real=True)
    uo, vo, uf, vf, psi = eta
    fo, ff = pair.obj.forms_in(uo, vo), pair.finger.forms_in(uf, vf)
    Mo, Ko, To = fo["M"], fo["K"], fo["T"]
    Mf, Kf, Tf, Ff, cf = ff["M"], ff["K"], ff["T"], ff["frame"], ff["c"]
    Rp = sp.Matrix([[sp.cos(psi), -sp.sin(psi)], [-sp.sin(psi), -sp.cos(psi)]])
    R0 = sp.Matrix([[0, -1], [1, 0]])
    cols = []
    for e in [sp.eye(5)[:, i] for i in range(5)]:
        ao, af, pd = e[0:2, 0], e[2:4, 0], e[4, 0]
        vxy = Rp * Mo * ao - Mf * af
        wxy = -R0 * (Rp * Ko * Mo * ao + Kf * Mf * af)
        wz = pd - (Tf * Mf * af)[0, 0] - (To * Mo * ao)[0, 0]
        cols.append(sp.Matrix([vxy[0], vxy[1], 0, wxy[0], wxy[1], wz]))
    S = sp.Matrix.hstack(*cols)
    Ad = sp.zeros(6, 6)
    Ad[:3, :3] = Ff
    Ad[:3, 3:] = _hat(cf) * Ff
    Ad[3:, 3:] = Ff
    J = Ad * S
    if simplify:
        J = sp.simplify(J)
    jd = sp.zeros(6, 5)
    for l in range(5):
        jd += J.diff(eta[l]) * etad[l]
    return J, jd * sp.Matrix(etad), eta, etad


def rolling_basis(pair: ContactPair):
    """The velocity basis of rolling without slipping or spinning (eq. 32) for any surface pair, in
    SymPy, with ``u = alpha_f'`` (the contact point's rate on the finger)::

        V = B(eta) u,   B = Ad_{g_F,Lf}(alpha_f) [0; -R0 (K_f + R_psi K_o R_psi) M_f; 0]
        eta' = E(eta) u:  alpha_o' = M_o^-1 R_psi M_f u,  alpha_f' = u,  psi' = (T_f M_f + T_o R_psi M_f) u

    Returns
    -------
    B : Matrix (6, 2)
    Bdot_u : Matrix (6, 1)
        ``sum_l dB/deta_l (E u)_l u``.
    E : Matrix (5, 2)
    eta, u : tuple of Symbol
    """
    eta = sp.symbols(" ".join(ETA_NAMES), real=True)
    u = sp.symbols("u_f_dot v_f_dot", real=True)
    uo, vo, uf, vf, psi = eta
    fo, ff = pair.obj.forms_in(uo, vo), pair.finger.forms_in(uf, vf)
    Rp = sp.Matrix([[sp.cos(psi), -sp.sin(psi)], [-sp.sin(psi), -sp.cos(psi)]])
    R0 = sp.Matrix([[0, -1], [1, 0]])
    W = -R0 * (ff["K"] + Rp * fo["K"] * Rp) * ff["M"]
    tw = sp.zeros(6, 2)
    tw[3:5, :] = W
    Ff, cf = ff["frame"], ff["c"]
    Ad = sp.zeros(6, 6)
    Ad[:3, :3] = Ff
    Ad[:3, 3:] = _hat(cf) * Ff
    Ad[3:, 3:] = Ff
    B = Ad * tw
    Mo_inv = sp.diag(1 / fo["M"][0, 0], 1 / fo["M"][1, 1])
    E = sp.Matrix.vstack(Mo_inv * Rp * ff["M"], sp.eye(2), ff["T"] * ff["M"] + fo["T"] * Rp * ff["M"])
    ed = E * sp.Matrix(u)
    Bd = sp.zeros(6, 2)
    for l in range(5):
        Bd += B.diff(eta[l]) * ed[l]
    return B, Bd * sp.Matrix(u), E, eta, u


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
        self.coordinate_names = ETA_NAMES
        self.period = (None, 2 * np.pi, None, None, 2 * np.pi)
        self.J_sym, self.Jdot_sym, self._eta_sym, self._etad_sym = sliding_jacobian(self.pair, simplify=True)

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

    def eval_kernel(self):
        """The chart's kernel in the contact-chart form ``(R, p, V, params, eta, eta', J, Jdot eta')``
        of :mod:`conmech.backends.arm_kernels` (:func:`conmech.contact.finger_kernels.finger_chart_params`)."""
        from .finger_kernels import finger_chart_params

        return finger_chart_params.specialize(pose_chart_eval=self.kernels()[0])

    def kernel_params(self, data=None) -> np.ndarray:
        """:meth:`eval_kernel`'s parameters, a fresh array ``(centre (3), rho, gap_tol, lat_max,
        finger_r)`` (the chart keeps no data)."""
        center, rho, gap, lat, finger = self.domain_settings()
        return np.concatenate((np.asarray(center, float), [rho, gap, lat, finger]))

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


class SurfaceContactChartData:
    """The data of a :class:`SurfaceContactChart`: ``params``, the chart kernel's parameter array,
    holding the common-normal solve's warm start ``alpha`` (updated by every evaluation)."""

    __slots__ = ("params",)

    def __init__(self, params):
        self.params = params

    @property
    def alpha(self) -> np.ndarray:
        """The warm start ``(alpha_o, alpha_f)`` (a view)."""
        return self.params[16:20]


class SurfaceContactChart(Chart):
    """Contact coordinates ``eta = (alpha_o, alpha_f, psi)`` of a rigid body whose finger surface
    slides on a fixed object surface — any two conmech surfaces (Section IV, eq. 26).

    The chart is ``q = psi(eta)``: the finger's pose ``g_OF = g_O,Lo(alpha_o) (R(psi), 0)
    g_F,Lf(alpha_f)^-1`` placed in the world, with ``V = J(eta) eta'`` (``J`` from
    :func:`sliding_jacobian`, generated and compiled). Its inverse is the compiled common-normal solve
    (:mod:`conmech.contact.solve`), warm-started from the chart's data, and ``eta'`` comes from the
    same solve's implicit-function rates — Montana's equations. :meth:`evaluate` is one kernel,
    :func:`conmech.contact.solve.surface_chart_eval`, which :class:`conmech.backends.arm_chart.ArmContactChart`
    also runs for an arm's tool.

    Parameters
    ----------
    obj, finger : ParametricSurface
        The object surface (in the object's frame) and the finger surface (in the body frame,
        its outward normal towards the object).
    rotation : array_like (3, 3), optional
        The object frame's orientation in the world (identity).
    position : array_like (3,)
        Its origin in the world [m].
    seed : array_like (5,)
        Contact coordinates near where the chart is used: where the solve starts without data.
    gap_tolerance : float
        Largest accepted ``|H|`` [m] at a pose given to :meth:`inverse` / :meth:`evaluate` (the
        chart is one of the contact manifold; a larger value accepts a soft plant's penetration).
    tol, maxit, rcond
        The solve's settings (:meth:`conmech.contact.montana.ContactPair.contact`).
    """

    nq = 7

    def __init__(self, obj, finger, *, rotation=None, position=(0.0, 0.0, 0.0), seed=(0.0, 0.0, 0.0, 0.0, 0.0),
                 gap_tolerance: float = 1e-7, tol: float = solve.TOL, maxit: int = solve.MAXIT,
                 rcond: float = solve.RCOND):
        self._contact = SurfaceContact(obj, finger, rotation=rotation, position=position, seed=seed)
        self.pair = self._contact.pair
        self.rotation, self.position = self._contact.rotation, self._contact.position
        self.seed = np.asarray(seed, float).copy()
        if self.seed.shape != (5,):
            raise ShapeError(f"seed must be eta = (alpha_o, alpha_f, psi) (5,), got {self.seed.shape}")
        self.seed.flags.writeable = False
        for name, val in (("gap_tolerance", gap_tolerance), ("tol", tol), ("rcond", rcond), ("maxit", maxit)):
            if not val > 0:
                raise ValueError(f"{name} must be positive, got {val}")
        self.gap_tolerance = float(gap_tolerance)
        self._params = np.concatenate((self.rotation.ravel(), self.position,
                                       [self.gap_tolerance, float(tol), float(int(maxit)), float(rcond)],
                                       self.seed[:4], [0.0]))
        self._params.flags.writeable = False
        self.n, self.m = 6, 5
        self.coordinate_names = ETA_NAMES
        self.period = (*obj.period, *finger.period, 2 * np.pi)  # errors wrap in the periodic coordinates
        self._data = None

    def create_data(self, model=None) -> SurfaceContactChartData:
        params = self.kernel_params()
        params[20] = 1.0  # keep each solution as the next warm start
        return SurfaceContactChartData(params)

    def with_data(self, data):
        if data is None:
            return self
        if not isinstance(data, SurfaceContactChartData) or data.params.shape != self._params.shape:
            raise TypeError("data must come from this chart's create_data()")
        self.eval_kernel()  # built once on the chart, shared by its views
        view = object.__new__(type(self))
        view.__dict__.update(self.__dict__)
        view._data = data
        return view

    def kernel_params(self, data: SurfaceContactChartData | None = None) -> np.ndarray:
        """:meth:`eval_kernel`'s parameters (:data:`conmech.contact.solve.CHART_PARAMS`): ``data``'s own
        array (the kernel keeps its warm start there), else a fresh one that starts every solve at
        the seed."""
        return data.params if data is not None else self._params.copy()

    def chart_kernel(self):
        """``(kernel, params)`` for :func:`conmech.control.laws.hybrid_step`: the chart on a rigid
        body's configuration and twist (:func:`conmech.contact.solve.body_surface_chart`); every solve
        starts at the seed, so a controller's runs repeat exactly."""
        Jk, jdk = self.kernels()
        return (solve.body_surface_chart.specialize(obj_geometry=self.pair.obj.geometry_kernel(),
                                              finger_geometry=self.pair.finger.geometry_kernel(),
                                              chart_jacobian=Jk, chart_jdot=jdk), self.kernel_params())

    def kernels(self):
        """``(chart_jacobian, chart_jdot)``: kernels generated from :func:`sliding_jacobian`."""
        ks = self.__dict__.get("_kernels")
        if ks is None:
            from .._jit.codegen import compile_fillers, filler_source

            J, jd, eta, etad = sliding_jacobian(self.pair)
            mod = compile_fillers("surface_chart", [filler_source("chart_jacobian", [("eta", eta)], [("J", J)]),
                                                    filler_source("chart_jdot", [("eta", eta), ("etad", etad)],
                                                                  [("jd", jd)])])
            ks = self.__dict__["_kernels"] = (mod.chart_jacobian, mod.chart_jdot)
        return ks

    def eval_kernel(self):
        """:func:`conmech.contact.solve.surface_chart_eval` specialized to the surfaces and the chart's
        generated ``J``, ``Jdot eta'``: ``(R, p, V, params, eta, eta', J, Jdot eta') -> status``."""
        k = self.__dict__.get("_eval_kernel")
        if k is None:
            Jk, jdk = self.kernels()
            k = self.__dict__["_eval_kernel"] = solve.surface_chart_eval.specialize(
                obj_geometry=self.pair.obj.geometry_kernel(), finger_geometry=self.pair.finger.geometry_kernel(),
                chart_jacobian=Jk, chart_jdot=jdk)
        return k

    # -- domain -------------------------------------------------------------------
    def in_domain(self, eta) -> bool:
        eta = np.asarray(eta, float)
        return bool(eta.shape == (5,) and np.all(np.isfinite(eta)) and self.pair.obj.in_domain(eta[:2])
                    and self.pair.finger.in_domain(eta[2:4]))

    def check_domain(self, eta):
        eta = np.asarray(eta, dtype=float)
        if eta.shape != (5,):
            raise ShapeError(f"eta must have shape (5,), got {eta.shape}")
        if not self.in_domain(eta):
            o, f = self.pair.obj, self.pair.finger
            raise ChartDomainError(f"eta = {eta} is outside the surfaces' domains ({o.name}: {o.domain_sym}; "
                                   f"{f.name}: {f.domain_sym})")
        return eta

    def domain_error(self, status: int, R, p) -> ChartDomainError:
        """The :class:`ChartDomainError` for a status of :func:`conmech.contact.solve.surface_chart_eval`
        at the world pose ``(R, p)``."""
        if status == solve.GAP_EXCEEDED:
            Rr = self.rotation.T @ np.asarray(R, float)
            pr = self.rotation.T @ (np.asarray(p, float) - self.position)
            start = self.kernel_params(self._data)[16:20]
            try:
                gap = f"{self.pair.contact(Rr, pr, seed=start).gap:.6g} m"
            except ChartDomainError:
                gap = "beyond the solve's reach"
            return ChartDomainError(f"the finger is not on the {self.pair.obj.name}: gap H = {gap} exceeds "
                                    f"gap_tolerance = {self.gap_tolerance:.3g} m")
        from .montana import solve_error

        return ChartDomainError(f"{self.pair.obj.name} / {self.pair.finger.name}: {solve_error(status)}")

    # -- maps ---------------------------------------------------------------------
    def psi(self, eta) -> np.ndarray:
        """The body configuration ``q = (p, quat)`` in the world for contact coordinates eta."""
        R, p = self.pair.finger_pose(self.check_domain(eta))
        return RigidBody.configuration(self.rotation @ R, self.rotation @ p + self.position)

    def jacobian(self, eta) -> np.ndarray:
        J = np.empty((6, 5))
        self.kernels()[0](np.ascontiguousarray(self.check_domain(eta)), J)
        return J

    def jdot_phidot(self, eta, eta_dot) -> np.ndarray:
        ed = np.ascontiguousarray(eta_dot, dtype=float)
        if ed.shape != (5,):
            raise ShapeError(f"eta_dot must have shape (5,), got {ed.shape}")
        jd = np.empty(6)
        self.kernels()[1](np.ascontiguousarray(self.check_domain(eta)), ed, jd)
        return jd

    def inverse(self, q) -> np.ndarray:
        """eta recomputed from the pose by the common-normal solve (``|H| <= gap_tolerance``)."""
        return self.evaluate(q, np.zeros(6)).phi

    def inverse_velocity(self, q, v) -> np.ndarray:
        return self.evaluate(q, v).phidot

    def evaluate(self, q, v) -> ChartState:
        """eta, eta' (from the body twist v), J and ``Jdot eta'`` at a pose on the contact (one
        kernel, :meth:`eval_kernel`).

        Raises
        ------
        ChartDomainError
            Off the contact (gap beyond tolerance), no isolated contact near the start, or a
            contact point outside a surface's domain.
        """
        q = np.asarray(q, float)
        v = np.ascontiguousarray(v, dtype=float)
        if q.shape != (7,) or v.shape != (6,):
            raise ShapeError(f"q must have shape (7,) and v (6,), got {q.shape} and {v.shape}")
        R, p = pose(q)
        R, p = np.ascontiguousarray(R), np.ascontiguousarray(p)
        eta, etad, J, jd = np.empty(5), np.empty(5), np.empty((6, 5)), np.empty(6)
        st = self.eval_kernel()(R, p, v, self.kernel_params(self._data), eta, etad, J, jd)
        if st != 0:  # the kernel refuses a solution outside the surfaces' domains itself
            raise self.domain_error(st, R, p)
        return ChartState(eta, etad, J, jd)
