"""Symbolic model builder: SymPy energies and constraints to a compiled ``ConstrainedSystem``.

From the kinetic energy ``K(q, v) = 1/2 v^T M(q) v`` (or ``M`` itself), the potential
``V(q)``, holonomic constraints ``H(q) = 0`` and nonholonomic rows ``A_nh(q) v = 0``::

    M = d^2 K / dv^2
    C = Mdot v - 1/2 d(v^T M v)/dq          (Christoffel symbols of the first kind times v v)
    N = dV/dq
    A = [dH/dq ; A_nh]
    b = Adot v = d(A v)/dq v

With a time symbol (``time=t``) the holonomic constraints may move, ``H(q, t) = 0`` (Remark 2:
rheonomic constraints). Then ``A v + a = 0`` with ``a = dH/dt``, and ``A qdd + b = 0`` with::

    b = d(A v + a)/dq v + d(A v + a)/dt

The time is the last entry of the parameter array (:attr:`SymbolicSystem.time_slot`): the
simulator writes each stage's time there, and :meth:`SymbolicSystem.at_time` gives the model at
another time (a copy; the model stays immutable).

All matrices are kept symbolically (``M_sym``, ``C_sym``, ...) and generated, with
common-subexpression elimination, as kernels of ``(q, v, params)`` that fill arrays
(:mod:`conmech._jit.codegen`): one ``terms`` for ``M, C, N, A, b``, one for ``H`` and one for
``V``. The same kernels serve the methods below, the simulator's compiled plant
(:meth:`SymbolicSystem.plant_model`) and, under ``conmech.backend("python")``, plain Python.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import sympy as sp

from ..errors import ShapeError
from ._codegen import TimeParameter, as_column, as_symbol_list, lambdify
from .energy import potential_rows
from .system import ConstrainedSystem, PlantModel, SystemTerms

__all__ = ["SymbolicSystem"]


class SymbolicSystem(TimeParameter, ConstrainedSystem):
    """A ``ConstrainedSystem`` generated from SymPy expressions.

    Parameters
    ----------
    q : sequence of Symbol
        Generalized coordinates (n).
    v : sequence of Symbol, optional
        Velocity symbols; created as ``<q>_dot`` when omitted.
    kinetic : Expr, optional
        Kinetic energy, homogeneous quadratic in v. Give this or ``mass_matrix``.
    mass_matrix : Matrix, optional
        ``M(q)`` (n, n).
    potential : Expr, optional
        Potential energy ``V(q)``; default 0.
    holonomic : sequence of Expr, optional
        ``H(q)`` with the constraint ``H(q) = 0``.
    nonholonomic : Matrix, optional
        Rows ``A_nh(q)`` (k_nh, n) with ``A_nh(q) v = 0``.
    params : mapping Symbol -> float, optional
        Numeric values of the model parameters (masses, lengths, gravity ...).
    time : Symbol, optional
        The time symbol of rheonomic holonomic constraints ``H(q, t)`` (the mass matrix, the
        potential and nonholonomic rows may not depend on it).
    name : str
        A label.

    Attributes
    ----------
    M_sym, C_sym, N_sym, A_sym, b_sym, H_sym, V_sym : sympy objects
        The symbolic model terms.
    """

    def __init__(
        self,
        q: Sequence[sp.Symbol],
        v: Sequence[sp.Symbol] | None = None,
        *,
        kinetic: sp.Expr | None = None,
        mass_matrix: sp.Matrix | None = None,
        potential: sp.Expr | float = 0,
        holonomic: Sequence[sp.Expr] | None = None,
        nonholonomic: sp.Matrix | None = None,
        params: Mapping[sp.Symbol, float] | None = None,
        time: sp.Symbol | None = None,
        name: str = "system",
    ):
        self.q_sym = as_symbol_list(q, "q")
        n = len(self.q_sym)
        self.v_sym = as_symbol_list(v, "v") if v is not None else [sp.Symbol(f"{s}_dot") for s in self.q_sym]
        if len(self.v_sym) != n:
            raise ShapeError(f"v must have {n} symbols, got {len(self.v_sym)}")
        self.name = name
        self.coordinate_names = tuple(str(s) for s in self.q_sym)
        params = dict(params or {})
        self.param_sym = sorted(params, key=str)
        self._p = np.array([float(params[s]) for s in self.param_sym])
        self._add_time(time, params, self.q_sym)
        self._param_names = [str(s) for s in self.param_sym]
        vv = sp.Matrix(self.v_sym)
        if (kinetic is None) == (mass_matrix is None):
            raise ValueError("give exactly one of kinetic= (an energy) or mass_matrix= (a matrix)")
        if kinetic is not None:
            M = sp.hessian(sp.sympify(kinetic), self.v_sym)
            self._check_quadratic(sp.sympify(kinetic), M)
        else:
            M = sp.Matrix(mass_matrix)
            if M.shape != (n, n):
                raise ShapeError(f"mass_matrix must be ({n}, {n}), got {M.shape}")
        self.M_sym = M
        if self.M_sym.free_symbols & set(self.v_sym):
            raise ValueError("the mass matrix depends on the velocities: kinetic must be quadratic in v")
        Mdot = sp.zeros(n, n)
        for kq, vk in zip(self.q_sym, self.v_sym):
            Mdot += sp.diff(self.M_sym, kq) * vk
        quad = (vv.T * self.M_sym * vv)[0, 0]
        self.C_sym = Mdot * vv - sp.Rational(1, 2) * sp.Matrix([sp.diff(quad, s) for s in self.q_sym])
        self.V_sym = sp.sympify(potential)
        self.N_sym = sp.Matrix([sp.diff(self.V_sym, s) for s in self.q_sym])
        self.H_sym = as_column(holonomic, "holonomic")
        Ah = self.H_sym.jacobian(self.q_sym) if self.H_sym.shape[0] else sp.zeros(0, n)
        Anh = sp.Matrix(nonholonomic) if nonholonomic is not None else sp.zeros(0, n)
        if Anh.shape[0] and Anh.shape[1] != n:
            raise ShapeError(f"nonholonomic must have {n} columns, got {Anh.shape}")
        if Anh.free_symbols & set(self.v_sym):
            raise ValueError("nonholonomic rows must depend on q only (A(q) v = 0)")
        self.A_sym = Ah.col_join(Anh) if Anh.shape[0] else Ah
        self.n = n
        self.k = self.A_sym.shape[0]
        self.n_holonomic = self.H_sym.shape[0]
        if time is not None:
            moving = [name for name, e in (("the mass matrix", self.M_sym), ("the potential", self.V_sym),
                                           ("the nonholonomic rows", Anh)) if time in e.free_symbols]
            if moving:
                raise ValueError(f"{' and '.join(moving)} depend on the time symbol {time}; only the holonomic "
                                 f"constraints may (H(q, t) = 0)")
        ah = self.H_sym.diff(time) if (time is not None and self.n_holonomic) else sp.zeros(self.n_holonomic, 1)
        self.a_sym = ah.col_join(sp.zeros(Anh.shape[0], 1)) if Anh.shape[0] else ah
        Av = self.A_sym * vv + self.a_sym
        self.b_sym = Av.jacobian(self.q_sym) * vv if self.k else sp.zeros(0, 1)
        if time is not None and self.k:
            self.b_sym = self.b_sym + Av.diff(time)

    # -- generated kernels -------------------------------------------------------------
    @property
    def _kernels(self):
        """The generated module (``terms``, ``hfun``, ``vfun``), built on first use."""
        mod = self.__dict__.get("_kernel_module")
        if mod is None:
            from .._jit.codegen import compile_fillers, filler_source

            g = [("q", self.q_sym), ("v", self.v_sym), ("p", self.param_sym)]
            terms = filler_source("terms", g, [("M", self.M_sym), ("C", self.C_sym), ("N", self.N_sym),
                                               ("A", self.A_sym), ("b", self.b_sym)])
            hfun = filler_source("hfun", [g[0], g[2]], [("H", self.H_sym if self.n_holonomic else sp.zeros(1, 1))])
            vfun = filler_source("vfun", [g[0], g[2]], [], scalar_return=self.V_sym)
            fillers = [terms, hfun, vfun]
            if self.is_rheonomic and self.k:
                fillers.append(filler_source("afun", [g[0], g[2]], [("a", self.a_sym)]))
            mod = compile_fillers("model", fillers)
            self.__dict__["_kernel_module"] = mod
        return mod

    def plant_model(self):
        """The compiled model for the simulator's RK4 kernels (see
        :class:`conmech.simulation.plants.PlantModel`)."""
        mod = self._kernels
        afun = mod.afun if (self.is_rheonomic and self.k) else None
        return PlantModel(mod.terms, mod.hfun, self._p, velocity_bias=afun, time_slot=self.time_slot)

    def _constraint_jacobian_derivative(self):
        if not hasattr(self, "_dA"):
            dA = [self.A_sym.diff(s) for s in self.q_sym]  # each (k, n): [i, j] for l
            flat = sp.Matrix([[dA[l][i, j] for l in range(self.n)] for i in range(self.k) for j in range(self.n)])
            self._dA = lambdify((self.q_sym, self.param_sym), flat, "dA")
        return lambda q: self._dA(q, self._p).reshape(self.k, self.n, self.n)

    def _check_quadratic(self, K, M):
        vv = sp.Matrix(self.v_sym)
        rest = K - sp.Rational(1, 2) * (vv.T * M * vv)[0, 0]
        f = sp.lambdify((self.q_sym, self.v_sym, self.param_sym), rest, "numpy")
        rng = np.random.default_rng(0)
        n = len(self.q_sym)
        for _ in range(3):
            val = f(rng.normal(size=n), rng.normal(size=n), self._p)
            if abs(float(val)) > 1e-9:
                raise ValueError(
                    "kinetic must be homogeneous quadratic in v (K = 1/2 v^T M v); it has other terms "
                    f"(residual {float(val):.3e} at a random point)"
                )

    # -- time (Remark 2: TimeParameter's is_rheonomic, time, at_time) --------------------------
    def _build_shared(self) -> None:
        self._kernels  # noqa: B018 - generated once, shared by every at_time copy

    def constraint_velocity_bias(self, q) -> np.ndarray:
        if not (self.is_rheonomic and self.k):
            return np.zeros(self.k)
        a = np.empty(self.k)
        self._kernels.afun(np.ascontiguousarray(q, dtype=float), self._p, a)
        return a

    # -- parameters ------------------------------------------------------------------
    @property
    def parameters(self) -> dict[str, float]:
        """Current numeric parameter values by name (not the time of moving constraints:
        :attr:`time`)."""
        out = dict(zip(self._param_names, self._p.tolist()))
        if self.is_rheonomic:
            out.pop(str(self.time_sym))
        return out

    def with_parameters(self, **values: float) -> SymbolicSystem:
        """A copy with some parameters changed (compiled functions are shared).

        Useful for model mismatch: the controller's model and the plant differ only in
        parameter values.
        """
        unknown = set(values) - set(self.parameters)
        if unknown:
            raise KeyError(f"unknown parameters {sorted(unknown)}; this model has {self._param_names}")
        new = object.__new__(type(self))
        new.__dict__.update(self.__dict__)
        p = self._p.copy()
        for name, val in values.items():
            p[self._param_names.index(name)] = float(val)
        new._p = p
        return new

    # -- ConstrainedSystem ---------------------------------------------------------------
    def mass_matrix(self, q):
        return self.terms(q, np.zeros(self.n)).M

    def coriolis(self, q, v):
        return self.terms(q, v).C

    def gravity(self, q):
        return self.terms(q, np.zeros(self.n)).N

    def constraint_jacobian(self, q):
        return self.terms(q, np.zeros(self.n)).A

    def constraint_bias(self, q, v):
        return self.terms(q, v).b

    def constraint_residual(self, q):
        if self.n_holonomic == 0:
            return super().constraint_residual(q)
        H = np.empty(self.n_holonomic)
        self._kernels.hfun(np.ascontiguousarray(q, dtype=float), self._p, H)
        return H

    def potential_energy(self, q):
        return float(self._kernels.vfun(np.ascontiguousarray(q, dtype=float), self._p))

    def potential_energies(self, Q) -> np.ndarray:
        """``V(q)`` of each row of ``Q`` (N, nq) in one compiled call (equal to :meth:`potential_energy`)."""
        Q = np.ascontiguousarray(Q, dtype=float)
        out = np.empty(Q.shape[0])
        potential_rows.specialize(potential=self._kernels.vfun)(Q, self._p, out)
        return out

    def terms(self, q, v):
        n, k = self.n, self.k
        M, C, N, A, b = np.empty((n, n)), np.empty(n), np.empty(n), np.empty((k, n)), np.empty(k)
        self._kernels.terms(np.ascontiguousarray(q, dtype=float), np.ascontiguousarray(v, dtype=float), self._p,
                            M, C, N, A, b)
        return SystemTerms(M, C, N, A, b)
