"""The four subspaces and the two projections of Section II.A (Lemmas 1–2).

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

from ..compile import kernel
from ..errors import RankDeficientError
from ..linalg import (
    OK,
    RANK_DEFICIENT,
    OnDependent,
    apply_g,
    as_matrix,
    as_square,
    broadcast_batch,
    check_on_dependent,
    check_rcond,
    cho_solve,
    cholesky_spd,
    factor_metric,
    flatten_batch,
    force_projection_into,
    report_batch,
    split_batch,
    workspace,
)

__all__ = ["Projections", "projections", "force_projection_kernel", "projections_kernel"]


@kernel
def force_projection_kernel(ws, r, Pw):
    """``P_w = I - (L Q_r)(L^{-T} Q_r)^T`` (n, n) from a factor of :func:`conmech.linalg.factor_metric`
    (:func:`conmech.linalg.force_projection_into` on the workspace)."""
    L, Y, Q, R, piv, htau, T, Q2, R2, piv2, x1, x2, z1, z2, info = ws
    force_projection_into(L, Y, htau, r, x1, x2, Pw)


@kernel
def projections_kernel(W, A, rcond, allow_dependent, ws, Pw, PT, Lam):
    """``P_w``, ``P_T = P_w^T`` and ``Lambda = G G^T`` at one configuration; returns a status
    code (the rank is left in ``ws[-1][0]``)."""
    n = W.shape[0]
    k = A.shape[0]
    r = factor_metric(W, A, rcond, ws)
    if r < 0:
        return -r
    if r < k and not allow_dependent:
        return RANK_DEFICIENT
    force_projection_kernel(ws, r, Pw)
    for i in range(n):
        for j in range(n):
            PT[i, j] = Pw[j, i]
    G = np.zeros((k, r))
    e = np.zeros(r)
    col = np.empty(k)
    for c in range(r):
        e[c] = 1.0
        apply_g(ws, r, e, col)
        e[c] = 0.0
        for i in range(k):
            G[i, c] = col[i]
    for i in range(k):
        for j in range(k):
            s = 0.0
            for c in range(r):
                s += G[i, c] * G[j, c]
            Lam[i, j] = s
    return OK


@kernel(nogil=True)
def projections_batch(W, A, rcond, allow_dependent, Pw, PT, Lam, status, ranks):
    """:func:`projections_kernel` over a batch (S, ...)."""
    S, n, _ = W.shape
    k = A.shape[1]
    ws = workspace(n, k)
    for s in range(S):
        status[s] = projections_kernel(W[s], A[s], rcond, allow_dependent, ws, Pw[s], PT[s], Lam[s])
        ranks[s] = ws[14][0]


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
    _ranks: np.ndarray | None = field(default=None, repr=False)

    @cached_property
    def _L(self):
        return cholesky_spd(self._W)

    @cached_property
    def _svd_basis(self):
        n = self._W.shape[-1]
        if self._A.shape[-2] == 0:
            return np.zeros(self._W.shape[:-2] + (n, 0)), np.broadcast_to(np.eye(n), self._W.shape).copy()
        if self._ranks is not None and np.any(self._ranks != self.rank):
            raise RankDeficientError(
                f"the batch entries have different ranks ({sorted(set(int(r) for r in self._ranks.ravel()))}), so "
                f"the subspace bases would have different sizes; compute them per entry (projections(M[i], A[i]))",
                rank=self.rank, k=self._A.shape[-2], dependent_rows=())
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
    rcond: float | None = None,
) -> Projections:
    """Projections ``P_w``, ``P_T`` and bases of the four subspaces (Section II.A, Lemmas 1–2).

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
    rcond : float, optional
        Rank tolerance relative to the largest pivot of the QR of ``L^{-1} A^T``; default
        ``10 max(n, k) eps``.

    Returns
    -------
    Projections

    Raises
    ------
    ShapeError, NonFiniteError, NotSPDError, RankDeficientError

    Notes
    -----
    ``P_w = I - (L Q_r)(L^{-T} Q_r)^T`` from ``W = L L^T`` and ``L^{-1} A^T P = Q R``; no
    inverse and no Gram matrix are formed.

    Examples
    --------
    ``P_w`` removes the constraint force (the range of ``A^T``) from a generalized force, and
    ``P_T = P_w^T`` keeps the free velocities (``ker A``):

    >>> import numpy as np, conmech as cm
    >>> M, A = np.diag([1.0, 2.0]), np.array([[1.0, 1.0]])
    >>> P = cm.projections(M, A)
    >>> (P.Pw @ A.T).round(12).ravel().tolist()
    [0.0, 0.0]
    >>> v = P.PT @ np.array([1.0, 0.0])
    >>> float(np.round(A @ v, 12)[0])
    0.0
    """
    M = as_square(M, "M")
    n = M.shape[-1]
    A = as_matrix(A, "A", cols=n)
    W = M if metric is None else as_matrix(metric, "metric", n, n)
    name = "M" if metric is None else "metric"
    allow = check_on_dependent(on_dependent)
    k = A.shape[-2]
    rc = check_rcond(rcond, n, k)
    batch = broadcast_batch(**{name: W.shape[:-2], "A": A.shape[:-2]})
    Ws, As = flatten_batch(W, 2, batch), flatten_batch(A, 2, batch)
    S = Ws.shape[0]
    Pw, PT, Lam = np.empty((S, n, n)), np.empty((S, n, n)), np.empty((S, k, k))
    status, ranks = np.empty(S, np.int64), np.empty(S, np.int64)
    split_batch(Ws.shape[0], lambda a, z: projections_batch(Ws[a:z], As[a:z], rc, allow, Pw[a:z], PT[a:z], Lam[a:z],
                                                            status[a:z], ranks[a:z]))
    r = report_batch(status, ranks, Ws, As, batch, allow, rc, name=name)
    return Projections(Pw=Pw.reshape(batch + (n, n)), PT=PT.reshape(batch + (n, n)), Lam=Lam.reshape(batch + (k, k)),
                       rank=r, _A=As.reshape(batch + (k, n)), _W=Ws.reshape(batch + (n, n)),
                       _ranks=ranks.reshape(batch) if batch else None)
