"""Parametric surfaces with their Gauss frame and the metric, curvature and torsion forms.

For an orthogonal parametrization ``c(u, v)`` (``c_u . c_v = 0``; Section IV, Murray, Li &
Sastry 1994, ch. 5)::

    x = c_u / |c_u|,  y = c_v / |c_v|,  z = x x y                (Gauss frame, z outward)
    M = diag(|c_u|, |c_v|)
    K = [x^T; y^T] [z_u / |c_u|, z_v / |c_v|]                   (curvature form, 2 x 2)
    T = y^T [x_u / |c_u|, x_v / |c_v|]                          (torsion form, 1 x 2)

All are derived symbolically from the SymPy map and compiled: :meth:`ParametricSurface.geometry_kernel`
is one generated kernel filling ``c``, ``[x y z]``, ``diag M``, ``K`` and ``T`` at a point, which the
contact solves of :mod:`conmech.contact.solve` call. Every first derivative of the point and the
frame follows from these forms (``D_i = d/d alpha_i / |c_i|``, ``e_0 = x``, ``e_1 = y``)::

    dc/d alpha_i = |c_i| e_i
    D_i x = T_i y - K_0i z,   D_i y = -T_i x - K_1i z,   D_i z = K_0i x + K_1i y
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import sympy as sp

from ..dynamics._codegen import Vec, lambdify
from ..dynamics.chart import domain_margins
from ..errors import ChartDomainError, ShapeError

__all__ = ["ParametricSurface", "plane", "sphere", "spheroid", "cylinder", "torus"]

u_, v_ = sp.symbols("u v", real=True)


class ParametricSurface:
    """A surface ``c(u, v)`` with derived geometry.

    Parameters
    ----------
    c : sequence of 3 Expr in (u, v)
    u, v : Symbol
    lengths : (Expr, Expr), optional
        ``|c_u|`` and ``|c_v|`` in closed form (avoids ``Abs`` from ``sqrt(x^2)``); checked
        numerically against the derivatives.
    domain : sequence of Relational in (u, v), optional
        Where the parametrization is regular.
    params : mapping of Symbol to float, optional
        Values of the parameters in ``c``.
    name : str
    period : (float or None, float or None)
        The period of ``u`` and of ``v`` (e.g. ``2 pi`` for a longitude), None where ``c`` is not
        periodic: contact charts wrap those coordinates.
    """

    def __init__(self, c: Sequence[sp.Expr], u: sp.Symbol = u_, v: sp.Symbol = v_, *,
                 lengths: tuple[sp.Expr, sp.Expr] | None = None, domain: Sequence[sp.Basic] = (),
                 params: Mapping[sp.Symbol, float] | None = None, name: str = "surface",
                 period: tuple[float | None, float | None] = (None, None)):
        self.name = name
        if len(period) != 2 or any(p is not None and not p > 0 for p in period):
            raise ValueError(f"{name}: period must be two positive numbers or None, got {period!r}")
        self.period = tuple(None if p is None else float(p) for p in period)
        self.u, self.v = u, v
        self.c_sym = sp.Matrix(list(c))
        if self.c_sym.shape != (3, 1):
            raise ShapeError(f"c must have 3 components, got {self.c_sym.shape}")
        cu, cv = self.c_sym.diff(u), self.c_sym.diff(v)
        dot = sp.simplify(cu.dot(cv))
        if dot != 0:
            raise ValueError(f"{name}: the parametrization must be orthogonal (c_u . c_v = {dot}); "
                             f"reparametrize along lines of curvature")
        if lengths is None:
            lu, lv = sp.sqrt(sp.simplify(cu.dot(cu))), sp.sqrt(sp.simplify(cv.dot(cv)))
        else:
            lu, lv = (sp.sympify(e) for e in lengths)
        x = cu / lu
        y = cv / lv
        z = x.cross(y)
        self.frame_sym = sp.simplify(sp.Matrix.hstack(x, y, z))
        self.M_sym = sp.diag(lu, lv)
        zu, zv = z.diff(u) / lu, z.diff(v) / lv
        xu, xv = x.diff(u) / lu, x.diff(v) / lv
        self.K_sym = sp.simplify(sp.Matrix([[x.dot(zu), x.dot(zv)], [y.dot(zu), y.dot(zv)]]))
        self.T_sym = sp.simplify(sp.Matrix([[y.dot(xu), y.dot(xv)]]))
        params = dict(params or {})
        self.param_sym = sorted(params, key=str)
        self._p = np.array([float(params[s]) for s in self.param_sym])
        args = ([u, v], self.param_sym)
        self._c = lambdify(args, Vec(self.c_sym), "c")
        self._frame = lambdify(args, self.frame_sym, "frame")
        self._M = lambdify(args, self.M_sym, "M")
        self._K = lambdify(args, self.K_sym, "K")
        self._T = lambdify(args, self.T_sym, "T")
        self._lens = lambdify(args, [sp.sqrt(cu.dot(cu)), sp.sqrt(cv.dot(cv))], "lengths")
        self.domain_sym = list(domain)
        self._dom = [sp.lambdify(args, r, "numpy") for r in self.domain_sym]
        if lengths is not None:
            a = np.array([0.123, -0.456])
            got = np.diag(self.metric(a))
            ref = np.array(self._lens(a, self._p), dtype=float).ravel()
            if not np.allclose(got, ref, rtol=1e-12):
                raise ValueError(f"{name}: lengths {got} disagree with |c_u|, |c_v| = {ref}")

    def geometry_kernel(self):
        """The compiled geometry of the surface at a point, generated from the SymPy map.

        Returns
        -------
        Kernel
            ``geometry(alpha, c, F, m, K, T)`` filling, at ``alpha`` (2,): the point ``c`` (3,),
            the Gauss frame ``F = [x y z]`` (3, 3), ``m = (|c_u|, |c_v|)`` (2,), the curvature form
            ``K`` (2, 2) and the torsion form ``T`` (2,); it returns the domain margin, the smallest
            ``greater side - lesser side`` of the ``domain`` relations (``inf`` without any):
            ``alpha`` is inside the domain when it is positive.
        """
        k = self.__dict__.get("_geometry_kernel")
        if k is None:
            from .._jit.codegen import compile_filler

            f = self.forms_in(self.u, self.v)
            outs = [("c", f["c"]), ("F", f["frame"]), ("m", sp.Matrix([f["M"][0, 0], f["M"][1, 1]])), ("K", f["K"]),
                    ("T", f["T"].T)]
            margins = domain_margins(self.domain_sym, "domain")
            sub = dict(zip(self.param_sym, (sp.Float(float(x)) for x in self._p)))
            margin = sp.Min(*[m.xreplace(sub) for m in margins]) if margins else sp.oo
            k = compile_filler("surface_geometry", [("alpha", [self.u, self.v])], outs, scalar_return=margin)
            self.__dict__["_geometry_kernel"] = k
        return k

    def forms_in(self, u: sp.Symbol, v: sp.Symbol) -> dict[str, sp.Matrix]:
        """The point ``c`` (3, 1), ``frame`` (3, 3), ``M``, ``K`` (2, 2) and ``T`` (1, 2) as SymPy
        matrices in the symbols ``(u, v)``, with the parameters' values substituted."""
        sub = {self.u: u, self.v: v, **dict(zip(self.param_sym, (sp.Float(float(x)) for x in self._p)))}
        return {name: sp.Matrix(m).xreplace(sub) for name, m in
                (("c", self.c_sym), ("frame", self.frame_sym), ("M", self.M_sym), ("K", self.K_sym),
                 ("T", self.T_sym))}

    def in_domain(self, alpha) -> bool:
        """Whether ``alpha`` (2,) lies where the parametrization is regular (the ``domain``; the
        margin of :meth:`geometry_kernel`)."""
        a = np.ascontiguousarray(alpha, dtype=float)
        if a.shape != (2,) or not np.all(np.isfinite(a)):
            return False
        return bool(self.geometry_kernel()(a, np.empty(3), np.empty((3, 3)), np.empty(2), np.empty((2, 2)),
                                           np.empty(2)) > 0.0)

    def _alpha(self, alpha):
        a = np.asarray(alpha, float)
        if a.shape != (2,):
            raise ShapeError(f"alpha must have shape (2,), got {a.shape}")
        for f, r in zip(self._dom, self.domain_sym):
            if not bool(f(a, self._p)):
                raise ChartDomainError(f"{self.name}: alpha = {a} is outside the parametrization's domain ({r})")
        return a

    def point(self, alpha) -> np.ndarray:
        """``c(alpha)``, shape (3,)."""
        return self._c(self._alpha(alpha), self._p)

    def frame(self, alpha) -> np.ndarray:
        """Gauss frame ``[x y z]`` as columns, shape (3, 3)."""
        return self._frame(self._alpha(alpha), self._p)

    def metric(self, alpha) -> np.ndarray:
        """``M = diag(|c_u|, |c_v|)``."""
        return self._M(self._alpha(alpha), self._p)

    def curvature(self, alpha) -> np.ndarray:
        """Curvature form K (2, 2)."""
        return self._K(self._alpha(alpha), self._p)

    def torsion(self, alpha) -> np.ndarray:
        """Torsion form T (1, 2)."""
        return self._T(self._alpha(alpha), self._p)


def plane() -> ParametricSurface:
    """The flat fingertip ``c = (u, v, 0)``: M = I, K = 0, T = 0."""
    return ParametricSurface([u_, v_, sp.Integer(0)], lengths=(1, 1), name="plane")


def sphere(rho: float) -> ParametricSurface:
    """``c = (rho cos u cos v, -rho cos u sin v, rho sin u)`` (Section IV, outward z), ``|u| < pi/2``."""
    r = sp.Float(rho)
    return ParametricSurface([r * sp.cos(u_) * sp.cos(v_), -r * sp.cos(u_) * sp.sin(v_), r * sp.sin(u_)],
                             lengths=(r, r * sp.cos(u_)), domain=[u_ > -sp.pi / 2, u_ < sp.pi / 2],
                             name=f"sphere(rho={rho})", period=(None, 2 * np.pi))


def spheroid(a: float, c: float) -> ParametricSurface:
    """Ellipsoid of revolution with semi-axes (a, a, c) (orthogonal in these coordinates)."""
    A, Cc = sp.Float(a), sp.Float(c)
    return ParametricSurface([A * sp.cos(u_) * sp.cos(v_), -A * sp.cos(u_) * sp.sin(v_), Cc * sp.sin(u_)],
                             lengths=(sp.sqrt(A**2 * sp.sin(u_) ** 2 + Cc**2 * sp.cos(u_) ** 2), A * sp.cos(u_)),
                             domain=[u_ > -sp.pi / 2, u_ < sp.pi / 2], name=f"spheroid(a={a}, c={c})",
                             period=(None, 2 * np.pi))


def cylinder(r: float) -> ParametricSurface:
    """Cylinder of radius r about the z axis: ``c = (r cos u, r sin u, v)`` (outward z)."""
    R = sp.Float(r)
    return ParametricSurface([R * sp.cos(u_), R * sp.sin(u_), v_], lengths=(R, 1), name=f"cylinder(r={r})",
                             period=(2 * np.pi, None))


def torus(R: float, r: float) -> ParametricSurface:
    """Torus with centre-line radius R and tube radius r (outward z)."""
    Rr, rr = sp.Float(R), sp.Float(r)
    rad = Rr + rr * sp.cos(v_)
    return ParametricSurface([rad * sp.cos(u_), rad * sp.sin(u_), rr * sp.sin(v_)], lengths=(rad, rr),
                             name=f"torus(R={R}, r={r})", period=(2 * np.pi, 2 * np.pi))
