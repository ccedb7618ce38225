"""The four subspaces and the two projections of Section II.A (SPEC §2).

At a configuration q with metric ``W`` (the mass matrix ``M`` unless another SPD metric
is chosen, Remark 3) and constraint matrix ``A`` (k, n):

- ``T_qQ = ker A`` (free velocities),
- ``T*_qQ⊥ = range A^T`` (constraint forces),
- ``T_qQ⊥ = W^{-1} range A^T`` (the W-orthogonal complement of ``T_qQ``),
- ``T*_qQ = W T_qQ`` (covectors that annihilate ``T_qQ⊥``),

and with ``Lambda = (A W^{-1} A^T)^{-1}``::

    P_w = I - A^T Lambda A W^{-1}     (forces, T*E -> T*Q, kernel T*Q⊥)
    P_T = I - W^{-1} A^T Lambda A     (velocities, TE -> TQ, kernel TQ⊥)
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from ..errors import ShapeError
from ..linalg import (
    ConstraintSolver,
    OnDependent,
    as_matrix,
    cho_solve,
    cholesky_spd,
)

__all__ = ["Projections", "projections"]


@dataclass(frozen=True)
class Projections:
    """Projections and subspace bases at one configuration (or a batch of them).

    Attributes
    ----------
    Pw : ndarray (..., n, n)
        Force projection ``P_w = I - A^T Lambda A W^{-1}`` onto ``T*Q`` along ``range A^T``.
    PT : ndarray (..., n, n)
        Velocity projection ``P_T = I - W^{-1} A^T Lambda A`` onto ``ker A``; ``P_T = P_w^T``.
    Lam : ndarray (..., k, k)
        Constraint-space inertia ``Lambda = (A W^{-1} A^T)^{-1}`` (pseudo-inverse when the
        rows of ``A`` are dependent).
    rank : int
        Row rank of ``A`` (r).
    tangent : ndarray (..., n, m)
        Orthonormal basis of ``T_qQ = ker A`` (m = n - r); computed on first access
        (an SVD of ``A``), like the other bases.
    tangent_perp : ndarray (..., n, r)
        Basis of ``T_qQ⊥ = W^{-1} range A^T``.
    cotangent : ndarray (..., n, m)
        Basis of ``T*_qQ = W ker A``.
    cotangent_perp : ndarray (..., n, r)
        Orthonormal basis of ``T*_qQ⊥ = range A^T``.
    """

    Pw: np.ndarray
    PT: np.ndarray
    Lam: np.ndarray
    rank: int
    _A: np.ndarray = field(repr=False)
    _W: np.ndarray = field(repr=False)
    _L: np.ndarray = field(repr=False)

    @cached_property
    def _svd_basis(self):
        n = self._W.shape[-1]
        if self._A.shape[-2] == 0:
            return np.zeros(self._W.shape[:-2] + (n, 0)), np.broadcast_to(np.eye(n), self._W.shape).copy()
        _, _, Vh = np.linalg.svd(self._A, full_matrices=True)
        V = np.swapaxes(Vh, -1, -2)
        return V[..., : self.rank], V[..., self.rank:]

    @cached_property
    def tangent(self) -> np.ndarray:
        return self._svd_basis[1]

    @cached_property
    def cotangent_perp(self) -> np.ndarray:
        return self._svd_basis[0]

    @cached_property
    def tangent_perp(self) -> np.ndarray:
        return cho_solve(self._L, self.cotangent_perp)

    @cached_property
    def cotangent(self) -> np.ndarray:
        return self._W @ self.tangent

    @property
    def m(self) -> int:
        """Dimension of the free-velocity space ``ker A``."""
        return self._W.shape[-1] - self.rank


def projections(
    M,
    A,
    metric=None,
    *,
    on_dependent: OnDependent = "raise",
    rank_tol: float | None = None,
) -> Projections:
    """Projections ``P_w``, ``P_T`` and bases of the four subspaces (SPEC §2, Lemma 1–2).

    Parameters
    ----------
    M : array_like (..., n, n)
        Mass matrix, symmetric positive definite.
    A : array_like (..., k, n)
        Constraint matrix, ``A(q) v = 0``.
    metric : array_like (..., n, n), optional
        Another SPD metric to use in place of ``M`` (Remark 3 of the paper).
    on_dependent : {"raise", "min_norm"}
        Dependent rows of ``A``: raise :class:`~conmech.errors.RankDeficientError`, or
        warn and use the pseudo-inverse of ``A W^{-1} A^T`` (the projections are still the
        exact ones onto ``ker A``).
    rank_tol : float, optional
        Singular-value threshold for the rank decision.

    Returns
    -------
    Projections

    Raises
    ------
    ShapeError, NonFiniteError, NotSPDError, RankDeficientError
    """
    M = as_matrix(M, "M")
    n = M.shape[-1]
    if M.shape[-2] != n:
        raise ShapeError(f"M must be square: expected (..., n, n), got {M.shape}")
    A = as_matrix(A, "A", cols=n)
    W = M if metric is None else as_matrix(metric, "metric", n, n)
    name = "M" if metric is None else "metric"
    L = cholesky_spd(W, name)
    k = A.shape[-2]
    batch = np.broadcast_shapes(W.shape[:-2], A.shape[:-2])
    if batch:
        W = np.broadcast_to(W, batch + (n, n))
        L = np.broadcast_to(L, batch + (n, n))
        A = np.broadcast_to(A, batch + (k, n))
    eye = np.broadcast_to(np.eye(n), batch + (n, n))
    if k == 0:
        return Projections(eye.copy(), eye.copy(), np.zeros(batch + (0, 0)), 0, A, W, L)
    solver = ConstraintSolver.build(L, A, on_dependent, rank_tol)
    r = solver.rank
    Z = solver.WinvAT  # W^{-1} A^T, (..., n, k)
    AT = np.swapaxes(A, -1, -2)
    Pw = eye - AT @ solver.solve(np.swapaxes(Z, -1, -2))
    PT = eye - Z @ solver.solve(A)
    Lam = solver.solve(np.broadcast_to(np.eye(k), batch + (k, k)))
    return Projections(Pw=Pw, PT=PT, Lam=Lam, rank=r, _A=A, _W=W, _L=L)
