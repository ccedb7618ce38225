"""Charts: local coordinates ``phi`` of the constraint manifold Q (Section III.A).

A chart is a map ``q = psi(phi)`` from an open domain of R^m into Q with Jacobian
``J = dpsi/dphi`` (n, m) and ``Jdot phidot``; where it exists, the inverse ``phi(q)``.
Evaluating a chart outside its declared domain raises :class:`ChartDomainError`.
"""

from __future__ import annotations

import copy
from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from typing import Any, NamedTuple

import numpy as np
import sympy as sp

from ..compile import kernel
from ..errors import ChartDomainError, ShapeError
from ..linalg import as_matrix, as_vector, matmul_into, q_times, square_from
from ._codegen import TimeParameter, Vec, as_column, as_symbol_list, lambdify

__all__ = ["Chart", "ChartState", "SymbolicChart", "LinearlyTransformedChart"]


class ChartState(NamedTuple):
    """Chart quantities at a state ``(q, v)`` of Q (immutable).

    Attributes
    ----------
    phi : ndarray (m,)
        ``phi(q)``.
    phidot : ndarray (m,)
        ``(dphi/dq) v``.
    J : ndarray (n, m)
        ``dpsi/dphi`` at ``phi``.
    jdot_phidot : ndarray (n,)
        ``Jdot phidot``.
    """

    phi: np.ndarray
    phidot: np.ndarray
    J: np.ndarray
    jdot_phidot: np.ndarray


class Chart(ABC):
    """Local coordinates of Q.

    Attributes
    ----------
    n : int
        Ambient dimension (length of q).
    m : int
        Chart dimension (length of phi).
    """

    n: int
    m: int
    coordinate_names: tuple[str, ...]
    #: Per-coordinate period (e.g. 2 pi for an angle) or None; controllers wrap errors by it.
    period: tuple[float | None, ...] | None = None

    @abstractmethod
    def psi(self, phi) -> np.ndarray:
        """``q = psi(phi)``, shape (n,)."""

    @abstractmethod
    def jacobian(self, phi) -> np.ndarray:
        """``J = dpsi/dphi``, shape (n, m)."""

    @abstractmethod
    def jdot_phidot(self, phi, phidot) -> np.ndarray:
        """``Jdot phidot = sum_k dJ/dphi_k phidot_k phidot``, shape (n,)."""

    def inverse(self, q) -> np.ndarray:
        """``phi(q)`` for q in Q, shape (m,)."""
        raise NotImplementedError(f"{type(self).__name__} has no inverse map")

    def inverse_velocity(self, q, v) -> np.ndarray:
        """``phidot = (dphi/dq) v`` for v tangent to Q, shape (m,)."""
        raise NotImplementedError(f"{type(self).__name__} has no inverse map")

    def in_domain(self, phi) -> bool:
        """Whether ``phi`` lies in the declared domain."""
        return True

    @property
    def nq(self) -> int:
        """Length of the configuration array the chart reads (``n`` unless q lives on a group, e.g.
        7 for a rigid body's position and quaternion); controllers require their model's ``nq``."""
        return self.n

    def create_data(self, model=None) -> Any:
        """A fresh data object for this chart's warm starts and caches (see
        :meth:`conmech.ConstrainedSystem.create_data`).

        Parameters
        ----------
        model : ConstrainedSystem, optional
            The caller's view of the system (``system.with_data(...)``) evaluated at the same
            states; a chart that reads its system's kinematics shares that view's data.

        Returns
        -------
        object or None
            None for a chart that caches nothing (the default).
        """
        return None

    def with_data(self, data) -> Chart:
        """This chart evaluating with ``data`` (from :meth:`create_data`); the chart itself when
        ``data`` is None."""
        return self

    def evaluate(self, q, v) -> ChartState:
        """``phi``, ``phidot``, ``J`` and ``Jdot phidot`` at a state (one call for controllers)."""
        phi = self.inverse(q)
        phidot = self.inverse_velocity(q, v)
        return ChartState(phi, phidot, self.jacobian(phi), self.jdot_phidot(phi, phidot))

    def check_domain(self, phi) -> np.ndarray:
        """Raise :class:`ChartDomainError` when ``phi`` is outside the domain; return it."""
        return np.asarray(phi, dtype=float)

    #: True for a chart of a moving manifold ``q = psi(phi, t)`` (see :class:`SymbolicChart`).
    is_rheonomic = False
    #: The index of the time in ``chart_kernel()``'s parameters (-1: the chart does not move).
    kernel_time_slot = -1

    def at_time(self, t: float) -> Chart:
        """This chart at time ``t`` (itself unless it moves)."""
        return self

    def velocity(self, phi, phidot) -> np.ndarray:
        """``qdot = J phidot`` (plus ``psi_t`` for a moving chart), shape (n,)."""
        return self.jacobian(phi) @ np.asarray(phidot, dtype=float)


class SymbolicChart(TimeParameter, Chart):
    """A chart given by SymPy expressions, compiled to numpy.

    Parameters
    ----------
    phi : sequence of Symbol
        Chart coordinates (m).
    psi : sequence of Expr
        ``q = psi(phi)`` (n expressions in phi and parameters).
    domain : sequence of Relational, optional
        Strict inequalities in phi (and parameters) that define the open domain, e.g.
        ``[phi[0] > -1, phi[0] < 1]``.
    q : sequence of Symbol, optional
        Ambient coordinate symbols; needed for ``inverse``.
    inverse : sequence of Expr, optional
        ``phi(q)`` as expressions in q (m expressions).
    inverse_domain : sequence of Relational, optional
        Inequalities in q on which ``inverse`` is valid (e.g. ``y > 0``).
    params : mapping Symbol -> float, optional
        Numeric values of parameters appearing in the expressions.
    period : sequence of float or None, optional
        Period of each coordinate (``2*pi`` for an angle, ``None`` otherwise).
    time : Symbol, optional
        The time symbol of a chart of a moving manifold, ``q = psi(phi, t)`` (Remark 2). Then
        ``qdot = J phidot + psi_t`` and ``qdd = J phidd + Jdot phidot`` with
        ``Jdot phidot = (dJ/dphi phidot) phidot + 2 J_t phidot + psi_tt`` (what the controllers'
        feed-forward needs), and ``phidot = phi_q qdot + phi_t``; the time is the last parameter
        (:meth:`at_time`).
    name : str
        A label used in error messages.

    Attributes
    ----------
    J_sym : sympy.Matrix
        The symbolic Jacobian ``dpsi/dphi``.
    """

    def __init__(
        self,
        phi: Sequence[sp.Symbol],
        psi: Sequence[sp.Expr],
        *,
        domain: Sequence[sp.Basic] = (),
        q: Sequence[sp.Symbol] | None = None,
        inverse: Sequence[sp.Expr] | None = None,
        inverse_domain: Sequence[sp.Basic] = (),
        params: Mapping[sp.Symbol, float] | None = None,
        period: Sequence[float | None] | None = None,
        time: sp.Symbol | None = None,
        name: str = "chart",
    ):
        self.phi_sym = as_symbol_list(phi, "phi")
        self.psi_sym = as_column(psi, "psi")
        self.m = len(self.phi_sym)
        self.n = self.psi_sym.shape[0]
        self.name = name
        self.coordinate_names = tuple(str(s) for s in self.phi_sym)
        if period is not None and len(period) != self.m:
            raise ShapeError(f"period must have {self.m} entries (None for non-periodic), got {len(period)}")
        self.period = tuple(period) if period is not None else None
        params = dict(params or {})
        self.param_sym = sorted(params, key=str)
        self._p = np.array([float(params[s]) for s in self.param_sym])
        self._add_time(time, params, self.phi_sym)
        pd = [sp.Symbol(f"_{s}_dot") for s in self.phi_sym]
        self.J_sym = self.psi_sym.jacobian(self.phi_sym)
        Jdot = sp.Matrix(self.n, self.m, lambda i, j: sum(
            sp.diff(self.J_sym[i, j], self.phi_sym[l]) * pd[l] for l in range(self.m)))
        self.Jdot_phidot_sym = Jdot * sp.Matrix(pd)
        self._psi_t = None
        if time is not None:  # a moving manifold: the time terms of qdot and qdd
            self.Jdot_phidot_sym = (self.Jdot_phidot_sym + 2 * self.J_sym.diff(time) * sp.Matrix(pd)
                                    + self.psi_sym.diff(time, 2))
            self._psi_t = lambdify((self.phi_sym, self.param_sym), Vec(self.psi_sym.diff(time)), "psi_t")
        args = (self.phi_sym, self.param_sym)
        self._psi = lambdify(args, Vec(self.psi_sym), "psi")
        self._J = lambdify(args, self.J_sym, "J")
        self._jd = lambdify((self.phi_sym, pd, self.param_sym), Vec(self.Jdot_phidot_sym), "jdot_phidot")
        self.domain_sym = list(domain)
        self._dom = _margins((self.phi_sym, self.param_sym), self.domain_sym, "domain")
        self.q_sym = as_symbol_list(q, "q") if q is not None else None
        self.inverse_sym = as_column(inverse, "inverse") if inverse is not None else None
        if self.inverse_sym is not None:
            if self.q_sym is None:
                raise ValueError("inverse given without the q symbols it is written in; pass q=")
            if self.inverse_sym.shape[0] != self.m:
                raise ShapeError(f"inverse must have {self.m} expressions, got {self.inverse_sym.shape[0]}")
            qd = [sp.Symbol(f"_{s}_dot") for s in self.q_sym]
            dphi = self.inverse_sym.jacobian(self.q_sym)
            self._phidot_sym = dphi * sp.Matrix(qd)
            if time is not None:
                self._phidot_sym = self._phidot_sym + self.inverse_sym.diff(time)
            self._inv = lambdify((self.q_sym, self.param_sym), Vec(self.inverse_sym), "inverse")
            self._invv = lambdify((self.q_sym, qd, self.param_sym), Vec(self._phidot_sym), "inverse_velocity")
            self.inverse_domain_sym = list(inverse_domain)
            self._idom = _margins((self.q_sym, self.param_sym), self.inverse_domain_sym, "inverse_domain")
            self._qd_sym, self._pd_sym, self._dphi_sym = qd, pd, dphi

    def _phi(self, phi):
        phi = np.asarray(phi, dtype=float)
        if phi.shape != (self.m,):
            raise ShapeError(f"phi has the wrong shape: expected ({self.m},), got {phi.shape}")
        return phi

    def in_domain(self, phi) -> bool:
        phi = self._phi(phi)
        return self._dom is None or bool(np.all(self._dom(phi, self._p) > 0))

    def check_domain(self, phi) -> np.ndarray:
        """Raise :class:`ChartDomainError` outside the domain; return ``phi`` as an array."""
        phi = self._phi(phi)
        if self._dom is not None and not np.all(self._dom(phi, self._p) > 0):
            as_vector(phi, "phi", self.m)  # NonFiniteError for NaN/inf
            g = self._dom(phi, self._p)
            bad = [str(r) for r, gi in zip(self.domain_sym, g) if not gi > 0]
            raise ChartDomainError(
                f"{self.name}: phi = {np.array2string(phi, precision=6)} is outside the chart's "
                f"domain (violates {', '.join(bad)}); switch to a chart that covers this region of Q"
            )
        if self._dom is None and not np.all(np.isfinite(phi)):
            as_vector(phi, "phi", self.m)
        return phi

    def psi(self, phi):
        return self._psi(self.check_domain(phi), self._p)

    def jacobian(self, phi):
        return self._J(self.check_domain(phi), self._p)

    def jdot_phidot(self, phi, phidot):
        phi = self.check_domain(phi)
        phidot = as_vector(phidot, "phidot", self.m)
        return self._jd(phi, phidot, self._p)

    def _check_q(self, q):
        if self.inverse_sym is None:
            raise NotImplementedError(f"{self.name} was built without an inverse map")
        q = as_vector(q, "q", self.n)
        if self._idom is not None:
            g = self._idom(q, self._p)
            if not np.all(g > 0):
                bad = [str(r) for r, gi in zip(self.inverse_domain_sym, g) if not gi > 0]
                raise ChartDomainError(
                    f"{self.name}: q = {np.array2string(q, precision=6)} is outside the domain of the "
                    f"inverse map (violates {', '.join(bad)}); switch to a chart that covers this region of Q"
                )
        return q

    def evaluate(self, q, v) -> ChartState:
        """``phi(q)``, ``phidot``, ``J`` and ``Jdot phidot`` at ``(q, v)`` in one generated kernel
        (every domain margin evaluated with them).

        Raises
        ------
        ChartDomainError
            Outside the inverse map's domain or the chart's domain (the message names the
            violated inequality).
        """
        ck = self.chart_kernel()
        if ck is None:
            raise NotImplementedError(f"{self.name} was built without an inverse map")
        kern, cp = ck
        q = np.ascontiguousarray(as_vector(q, "q", self.n))
        v = np.ascontiguousarray(as_vector(v, "v", self.n))
        if q.shape != (self.n,) or v.shape != (self.n,):
            raise ShapeError(f"q and v must have shape ({self.n},), got {q.shape} and {v.shape}")
        phi, phidot = np.empty(self.m), np.empty(self.m)
        J, jd = np.empty((self.n, self.m)), np.empty(self.n)
        if kern(q, v, cp, phi, phidot, J, jd) == 0:
            return ChartState(phi, phidot, J, jd)
        self._check_q(q)  # the error path: name the violated inequality
        self.check_domain(phi)
        raise ChartDomainError(f"{self.name}: the chart is not defined at q = {np.array2string(q, precision=6)}")

    def chart_kernel(self):
        """``(kernel, params)``: :func:`symbolic_chart` specialized to the generated fill, in the
        chart-kernel form of :func:`conmech.control.laws.chart_kernel` (None without an inverse)."""
        if self.inverse_sym is None:
            return None
        fill, n_margins, has_margins = self._kernel()
        if "_chart_kernel" not in self.__dict__:
            self.__dict__["_chart_kernel"] = (symbolic_chart.specialize(chart_fill=fill),
                                              np.concatenate(([n_margins, float(has_margins)], self._p)))
        return self.__dict__["_chart_kernel"]

    def _kernel(self):
        """The generated evaluate kernel: phi, phidot, J, Jdot phidot and every domain margin as
        functions of (q, v); built on first use."""
        if self.inverse_sym is None:
            raise NotImplementedError(f"{self.name} was built without an inverse map")
        if "_kernel_state" not in self.__dict__:
            from .._jit.codegen import compile_filler

            to_q = dict(zip(self.phi_sym, list(self.inverse_sym)))
            phidot_q = self._phidot_sym
            to_q.update(dict(zip(self._pd_sym, list(phidot_q))))
            margins = [e.xreplace(to_q) for e in domain_margins(self.domain_sym, "domain")]
            margins += domain_margins(self.inverse_domain_sym, "inverse_domain")
            has_margins = bool(margins)  # NaN in phi propagates into the margins
            margins = margins or [sp.Integer(1)]
            outs = [("phi", self.inverse_sym), ("phidot", phidot_q), ("J", self.J_sym.xreplace(to_q)),
                    ("jd", self.Jdot_phidot_sym.xreplace(to_q)), ("g", sp.Matrix(margins))]
            fill = compile_filler("chart_evaluate", [("q", self.q_sym), ("v", self._qd_sym),
                                                     ("p", self.param_sym)], outs)
            self.__dict__["_kernel_state"] = (fill, len(margins), has_margins)
        return self.__dict__["_kernel_state"]

    _time_caches = ("_chart_kernel",)  # its parameters hold the time

    def _build_shared(self) -> None:
        if self.inverse_sym is not None:
            self._kernel()  # generated once, shared by every at_time copy

    @property
    def kernel_time_slot(self) -> int:
        """The index of the time in :meth:`chart_kernel`'s parameters (-1: none)."""
        return 2 + self.time_slot if self.is_rheonomic else -1

    def velocity(self, phi, phidot) -> np.ndarray:
        """``qdot = J phidot + psi_t`` (n,)."""
        qd = self.jacobian(phi) @ as_vector(phidot, "phidot", self.m)
        return qd + self._psi_t(self.check_domain(phi), self._p) if self._psi_t is not None else qd

    def inverse(self, q):
        q = self._check_q(q)
        phi = self._inv(q, self._p)
        self.check_domain(phi)
        return phi

    def inverse_velocity(self, q, v):
        q = self._check_q(q)
        return self._invv(q, as_vector(v, "v", self.n), self._p)


@kernel
def chart_fill(q, v, p, phi, phidot, J, jd, g):
    """Placeholder: a symbolic chart's generated fill (``specialize(chart_fill=...)``)."""
    raise NotImplementedError("bind with specialize(chart_fill=...)")


@kernel
def symbolic_chart(q, v, cp, phi, phidot, J, jd):
    """A generated chart evaluation with its domain test: ``cp = (number of margins, has margins,
    parameters...)``; returns 0 when every margin is positive (and phi finite), else 1."""
    nm = int(cp[0])
    g = np.empty(nm)
    chart_fill(q, v, cp[2:], phi, phidot, J, jd, g)
    for i in range(nm):
        if not g[i] > 0.0:
            return 1
    if cp[1] == 0.0:
        for i in range(phi.shape[0]):
            if not np.isfinite(phi[i]):
                return 1
    return 0


def _margins(args, relations, name):
    """Compile strict/non-strict inequalities to one function returning margins that are
    positive inside (``a < b`` -> ``b - a``; ``a <= b`` -> ``b - a + tiny``)."""
    if not relations:
        return None
    return lambdify(args, Vec(sp.Matrix(domain_margins(relations, name))), name)


def domain_margins(relations, name: str) -> list:
    """The margins ``greater side - lesser side`` (SymPy) of domain inequalities: all positive
    exactly inside the domain (a non-strict boundary counts as inside).

    Raises
    ------
    TypeError
        For an entry that is not an inequality.
    """
    exprs = []
    for r in relations:
        if not isinstance(r, sp.core.relational.Relational) or isinstance(r, (sp.Eq, sp.Ne)):
            raise TypeError(f"{name} entries must be inequalities (<, >, <=, >=), got {r!r}")
        gap = r.gts - r.lts  # greater side minus lesser side
        if isinstance(r, (sp.GreaterThan, sp.LessThan)):  # non-strict: the boundary is inside
            gap = gap + sp.Float(1e-300)
        exprs.append(gap)
    return exprs


@kernel
def base_chart(q, v, cp, phi, phidot, J, jd):
    """Placeholder: the base chart's kernel (``specialize(base_chart=...)``)."""
    raise NotImplementedError("bind with specialize(base_chart=...)")


@kernel
def transformed_chart(q, v, cp, phi, phidot, J, jd):
    """A :class:`LinearlyTransformedChart` from its base chart's kernel: the base at
    ``(T^-1 q', T^-1 v')``, then ``J' = T J``, ``(Jdot phidot)' = T Jdot phidot``;
    ``cp = (n, T (n*n), T^-1 (n*n), base parameters)``."""
    n = v.shape[0]
    T = square_from(cp, 1, n)
    Ti = square_from(cp, 1 + n * n, n)
    qb, vb = np.empty(n), np.empty(n)
    q_times(Ti, n, q, qb)
    q_times(Ti, n, v, vb)
    Jb, jdb = np.empty(J.shape), np.empty(n)
    st = base_chart(qb, vb, cp[1 + 2 * n * n:], phi, phidot, Jb, jdb)
    q_times(T, n, jdb, jd)
    matmul_into(T, Jb, J)
    return st


class LinearlyTransformedChart(Chart):
    """A chart of the system in coordinates ``q' = T q``: ``psi' = T psi``, ``J' = T J``.

    Parameters
    ----------
    base : Chart
        The chart in the original coordinates.
    T : array_like (n, n)
        Constant invertible matrix of ``q' = T q``.
    """

    def __init__(self, base: Chart, T):
        if base.is_rheonomic:
            raise ValueError("LinearlyTransformedChart of a moving chart (psi(phi, t)) is not supported")
        T = as_matrix(T, "T", base.n, base.n)
        self.base, self.T = base, T
        self.Tinv = np.linalg.solve(T, np.eye(base.n))
        self.n, self.m = base.n, base.m
        self.coordinate_names = base.coordinate_names
        self.period = base.period

    def create_data(self, model=None):
        # the base chart reads the untransformed system (a LinearlyTransformedSystem's base)
        return self.base.create_data(getattr(model, "base", model))

    def with_data(self, data):
        base = self.base.with_data(data)
        if base is self.base:
            return self
        view = copy.copy(self)
        view.base = base
        return view

    def psi(self, phi):
        return self.T @ self.base.psi(phi)

    def jacobian(self, phi):
        return self.T @ self.base.jacobian(phi)

    def jdot_phidot(self, phi, phidot):
        return self.T @ self.base.jdot_phidot(phi, phidot)

    def inverse(self, q):
        return self.base.inverse(self.Tinv @ np.asarray(q, float))

    def inverse_velocity(self, q, v):
        return self.base.inverse_velocity(self.Tinv @ np.asarray(q, float), self.Tinv @ np.asarray(v, float))

    def evaluate(self, q, v):
        st = self.base.evaluate(self.Tinv @ np.asarray(q, float), self.Tinv @ np.asarray(v, float))
        return ChartState(st.phi, st.phidot, self.T @ st.J, self.T @ st.jdot_phidot)

    def chart_kernel(self):
        """``(kernel, params)``: :func:`transformed_chart` over the base chart's kernel (None when the
        base has none)."""
        ck = self.base.chart_kernel() if hasattr(self.base, "chart_kernel") else None
        if ck is None:
            return None
        if "_ck" not in self.__dict__:
            cp = np.concatenate(([float(self.n)], self.T.ravel(), self.Tinv.ravel(), ck[1]))
            self.__dict__["_ck"] = (transformed_chart.specialize(base_chart=ck[0]), cp)
        return self.__dict__["_ck"]

    def in_domain(self, phi):
        return self.base.in_domain(phi)

    def check_domain(self, phi):
        self.base.check_domain(phi)
