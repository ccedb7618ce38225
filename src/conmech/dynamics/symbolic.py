"""Symbolic model builder: SymPy energies and constraints to a compiled ``ConstrainedSystem``.

From the kinetic energy ``K(q, v) = 1/2 v^T M(q) v`` (or ``M`` itself), the potential
``V(q)``, holonomic constraints ``H(q) = 0`` and nonholonomic rows ``A_nh(q) v = 0``::

    M = d^2 K / dv^2
    C = Mdot v - 1/2 d(v^T M v)/dq          (Christoffel symbols of the first kind times v v)
    N = dV/dq
    A = [dH/dq ; A_nh]
    b = Adot v = d(A v)/dq v

All matrices are kept symbolically (``M_sym``, ``C_sym``, ...) and compiled with
common-subexpression elimination to numpy functions of ``(q, v, params)``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import sympy as sp

from ..errors import ShapeError
from ._codegen import Vec, as_column, as_symbol_list, lambdify
from .system import ConstrainedSystem, SystemTerms

__all__ = ["SymbolicSystem"]


class SymbolicSystem(ConstrainedSystem):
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
        self._param_names = [str(s) for s in self.param_sym]
        self._p = np.array([float(params[s]) for s in self.param_sym])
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
        Av = self.A_sym * vv
        self.b_sym = Av.jacobian(self.q_sym) * vv if self.k else sp.zeros(0, 1)
        qa, pa = self.q_sym, self.param_sym
        qva = (self.q_sym, self.v_sym, self.param_sym)
        self._M = lambdify((qa, pa), self.M_sym, "M")
        self._C = lambdify(qva, Vec(self.C_sym), "C")
        self._N = lambdify((qa, pa), Vec(self.N_sym), "N")
        self._A = lambdify((qa, pa), self.A_sym, "A")
        self._b = lambdify(qva, Vec(self.b_sym), "b")
        self._H = lambdify((qa, pa), Vec(self.H_sym), "H")
        self._V = lambdify((qa, pa), self.V_sym, "V")
        self._terms = lambdify(qva, [self.M_sym, Vec(self.C_sym), Vec(self.N_sym), self.A_sym, Vec(self.b_sym)],
                               "terms")

    # -- compiled kernels ------------------------------------------------------------
    def _jit(self):
        """Compiled (numba) model functions, built on first use; None when unavailable."""
        if "_jit_state" not in self.__dict__:
            from .. import _jit

            state = None
            if _jit.enabled():
                from .._jit.codegen import compile_filler, compile_plant, filler_source

                g = [("q", self.q_sym), ("v", self.v_sym), ("p", self.param_sym)]
                terms = filler_source("terms", g, [("M", self.M_sym), ("C", self.C_sym), ("N", self.N_sym),
                                                   ("A", self.A_sym), ("b", self.b_sym)])
                hfun = filler_source("hfun", [g[0], g[2]], [("H", self.H_sym if self.n_holonomic else
                                                             sp.zeros(1, 1))])
                mod = compile_plant(terms, hfun, self.n, self.k, self.n_holonomic)
                vfun = compile_filler("vfun", [g[0], g[2]], [], scalar_return=self.V_sym)
                state = {"terms": mod.terms, "hfun": mod.hfun, "vfun": vfun, "sample": mod.sample,
                         "advance": mod.advance}
            self.__dict__["_jit_state"] = state
        return self.__dict__["_jit_state"]

    def compiled_kernels(self):
        """The compiled model and plant kernels (dict), or None without numba."""
        return self._jit()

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

    # -- parameters ------------------------------------------------------------------
    @property
    def parameters(self) -> dict[str, float]:
        """Current numeric parameter values by name."""
        return dict(zip(self._param_names, self._p.tolist()))

    def with_parameters(self, **values: float) -> SymbolicSystem:
        """A copy with some parameters changed (compiled functions are shared).

        Useful for model mismatch: the controller's model and the plant differ only in
        parameter values.
        """
        unknown = set(values) - set(self._param_names)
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
        return self._M(q, self._p)

    def coriolis(self, q, v):
        return self._C(q, v, self._p)

    def gravity(self, q):
        return self._N(q, self._p)

    def constraint_jacobian(self, q):
        return self._A(q, self._p).reshape(self.k, self.n)

    def constraint_bias(self, q, v):
        return self._b(q, v, self._p).reshape(self.k)

    def constraint_residual(self, q):
        if self.n_holonomic == 0:
            return super().constraint_residual(q)
        return self._H(q, self._p).reshape(self.n_holonomic)

    def potential_energy(self, q):
        jit = self._jit()
        if jit is not None:
            return float(jit["vfun"](np.asarray(q, dtype=float), self._p))
        return float(self._V(q, self._p))

    def terms(self, q, v):
        jit = self._jit()
        if jit is not None:
            n, k = self.n, self.k
            M, C, N, A, b = np.empty((n, n)), np.empty(n), np.empty(n), np.empty((k, n)), np.empty(k)
            jit["terms"](np.asarray(q, dtype=float), np.asarray(v, dtype=float), self._p, M, C, N, A, b)
            return SystemTerms(M, C, N, A, b)
        M, C, N, A, b = self._terms(q, v, self._p)
        return SystemTerms(M, C, N, A.reshape(self.k, self.n), b.reshape(self.k))

    def terms_reference(self, q, v):
        """The model terms from the numpy (lambdify) code path — the reference for the
        compiled one."""
        M, C, N, A, b = self._terms(q, v, self._p)
        return SystemTerms(M, C, N, A.reshape(self.k, self.n), b.reshape(self.k))
