"""Velocity bases for nonholonomic systems: ``qdot = J(q) u`` with ``range J = ker A(q)``.

The hybrid velocity/force controller (eq. 21) works in the quasi-velocities u; it needs
``J(q)`` (n, m), ``Jdot u = sum_l dJ/dq_l (J u)_l u`` and the map back ``u = J^+ v``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import sympy as sp

from ..errors import ShapeError
from ..linalg import as_vector
from ._codegen import Vec, as_symbol_list, lambdify

__all__ = ["SymbolicVelocityBasis"]


class SymbolicVelocityBasis:
    """``J(q)`` given symbolically; ``Jdot u`` derived.

    Parameters
    ----------
    q : sequence of Symbol
        Configuration symbols (n).
    J : Matrix (n, m)
        Columns spanning ``ker A(q)``.
    params : mapping Symbol -> float, optional
    names : sequence of str, optional
        Names of the quasi-velocities.
    """

    def __init__(self, q: Sequence[sp.Symbol], J: sp.Matrix, *, params: Mapping[sp.Symbol, float] | None = None,
                 names: Sequence[str] | None = None):
        self.q_sym = as_symbol_list(q, "q")
        self.J_sym = sp.Matrix(J)
        self.n, self.m = self.J_sym.shape
        if self.n != len(self.q_sym):
            raise ShapeError(f"J must have {len(self.q_sym)} rows, got {self.n}")
        params = dict(params or {})
        self.param_sym = sorted(params, key=str)
        self._p = np.array([float(params[s]) for s in self.param_sym])
        u = [sp.Symbol(f"_u{i}") for i in range(self.m)]
        qd = self.J_sym * sp.Matrix(u)
        Jdot = sp.zeros(self.n, self.m)
        for l, s in enumerate(self.q_sym):
            Jdot += self.J_sym.diff(s) * qd[l]
        self.Jdot_u_sym = Jdot * sp.Matrix(u)
        self._J = lambdify((self.q_sym, self.param_sym), self.J_sym, "J")
        self._jdu = lambdify((self.q_sym, u, self.param_sym), Vec(self.Jdot_u_sym), "Jdot_u")
        self.coordinate_names = tuple(names) if names is not None else tuple(f"u{i}" for i in range(self.m))

    def jacobian(self, q) -> np.ndarray:
        """``J(q)``, shape (n, m)."""
        return self._J(as_vector(q, "q", self.n), self._p)

    def jdot_u(self, q, u) -> np.ndarray:
        """``Jdot u``, shape (n,)."""
        return self._jdu(as_vector(q, "q", self.n), as_vector(u, "u", self.m), self._p)

    def quasi_velocity(self, q, v, J=None) -> np.ndarray:
        """``u = (J^T J)^{-1} J^T v`` (exact for v in range J), shape (m,)."""
        J = self.jacobian(q) if J is None else J
        return np.linalg.lstsq(J, as_vector(v, "v", self.n), rcond=None)[0]
