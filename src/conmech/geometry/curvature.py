"""Riemannian reading of the constrained dynamics (Section II.C, eqs. 9–13).

With ``nabla`` the Levi-Civita connection of the metric ``M``, ``nabla_v v = qdd + M^{-1} C``
in coordinates. For ``v`` tangent to ``Q`` it splits M-orthogonally as
``nabla_v v = nablabar_v v + S(v, v)`` with ``nablabar_v v = P_T nabla_v v`` (the induced
connection) and ``S(v, v) = (I - P_T) nabla_v v`` (the second fundamental form), and, using
``A qdd = -b``, ::

    S(v, v) = M^{-1} A^T Lambda (A M^{-1} C - b)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..compile import kernel
from ..errors import ShapeError
from ..linalg import (
    OK,
    RANK_DEFICIENT,
    OnDependent,
    apply_gt,
    as_matrix,
    as_vector,
    broadcast_batch,
    check_on_dependent,
    check_rcond,
    factor_metric,
    flatten_batch,
    lower_solve,
    lower_t_solve,
    q_times,
    qt_times,
    report_batch,
    workspace,
)

__all__ = ["second_fundamental_form", "levi_civita_split", "ConnectionSplit"]


@kernel
def curvature_kernel(M, x, A, b, mode, rcond, allow_dependent, ws, out, nabla):
    """``mode`` 0: ``out = S(v, v) = M^{-1} A^T Lambda (A M^{-1} x - b)`` with ``x = C``
    (``= L^{-T} Q_r (Q_r^T L^{-1} C - G^T b)``); ``mode`` 1: ``nabla = x + M^{-1} C`` is given
    as ``x = qdd`` and ``b = C`` (length n), and ``out = (I - P_T) nabla = L^{-T} Q_r Q_r^T L^T nabla``.
    Returns a status code."""
    L, Y, Q, R, piv, htau, T, Q2, R2, piv2, x1, x2, z1, z2, info = ws
    n = M.shape[0]
    k = A.shape[0]
    r = factor_metric(M, A, rcond, ws)
    if r < 0:
        return -r
    if r < k and not allow_dependent:
        return RANK_DEFICIENT
    y = np.empty(n)
    z = np.empty(r)
    if mode == 0:
        for i in range(n):
            y[i] = x[i]
        lower_solve(L, y)
        apply_gt(ws, r, b, z)
        c = np.empty(r)
        qt_times(Q, r, y, c)
        for j in range(r):
            z[j] = c[j] - z[j]
    else:
        for i in range(n):  # nabla = qdd + L^-T L^-1 C
            y[i] = b[i]
        lower_solve(L, y)
        lower_t_solve(L, y)
        for i in range(n):
            nabla[i] = x[i] + y[i]
        for i in range(n):  # y = L^T nabla
            s = 0.0
            for p in range(i, n):
                s += L[p, i] * nabla[p]
            y[i] = s
        qt_times(Q, r, y, z)
    q_times(Q, r, z, out)
    lower_t_solve(L, out)
    return OK


@kernel
def curvature_batch(M, x, A, b, mode, rcond, allow_dependent, out, nabla, status, ranks):
    """:func:`curvature_kernel` over a batch (S, ...)."""
    S, n, _ = M.shape
    k = A.shape[1]
    ws = workspace(n, k)
    for s in range(S):
        status[s] = curvature_kernel(M[s], x[s], A[s], b[s], mode, rcond, allow_dependent, ws, out[s], nabla[s])
        ranks[s] = ws[14][0]


def _run(M, x, A, b, mode, on_dependent, rcond):
    n, k = M.shape[-1], A.shape[-2]
    allow = check_on_dependent(on_dependent)
    rc = check_rcond(rcond, n, k)
    batch = broadcast_batch(M=M.shape[:-2], A=A.shape[:-2], x=x.shape[:-1], b=b.shape[:-1])
    Ms, As = flatten_batch(M, 2, batch), flatten_batch(A, 2, batch)
    xs, bs = flatten_batch(x, 1, batch), flatten_batch(b, 1, batch)
    S = Ms.shape[0]
    out, nabla = np.empty((S, n)), np.empty((S, n))
    status, ranks = np.empty(S, np.int64), np.empty(S, np.int64)
    curvature_batch(Ms, xs, As, bs, mode, rc, allow, out, nabla, status, ranks)
    report_batch(status, ranks, Ms, As, batch, allow, rc, stacklevel=5)
    return out.reshape(batch + (n,)), nabla.reshape(batch + (n,))


def _prepare(M, A, name_M="M"):
    M = as_matrix(M, name_M)
    n = M.shape[-1]
    if M.shape[-2] != n:
        raise ShapeError(f"{name_M} must be square: expected (..., n, n), got {M.shape}")
    A = as_matrix(A, "A", cols=n)
    return M, A, n, A.shape[-2]


def second_fundamental_form(
    M,
    C,
    A,
    b,
    v=None,
    *,
    on_dependent: OnDependent = "raise",
    rcond: float | None = None,
    tangency_rtol: float = 1e-8,
) -> np.ndarray:
    """Second fundamental form ``S(v, v) = M^{-1} A^T Lambda (A M^{-1} C - b)`` (eq. 13).

    Parameters
    ----------
    M : array_like (..., n, n)
        Mass matrix (SPD).
    C : array_like (..., n)
        Coriolis/centrifugal vector ``C(q, v)``.
    A : array_like (..., k, n)
        Constraint matrix.
    b : array_like (..., k)
        Constraint bias ``b = Adot v``.
    v : array_like (..., n), optional
        The velocity; when given it is checked to be tangent (``|A v| <= tangency_rtol
        * |A| |v|``), since the formula holds only for ``v in ker A``.
    on_dependent : {"raise", "min_norm"}
        Dependent rows of ``A``: raise, or warn and use the pseudo-inverse of ``Lambda``.
    rcond : float, optional
        Rank tolerance relative to the largest pivot (default ``10 max(n, k) eps``).
    tangency_rtol : float
        Relative tolerance of the tangency check of ``v``.

    Returns
    -------
    ndarray (..., n)
        ``S(v, v)``, a vector in ``T_qQ⊥``; ``M S(v, v)`` is the centrifugal force due to
        the curvature of ``Q``.
    """
    M, A, n, k = _prepare(M, A)
    C = as_vector(C, "C", n)
    b = as_vector(b, "b", k)
    if v is not None:
        v = as_vector(v, "v", n)
        Av = np.linalg.norm(np.einsum("...ij,...j->...i", A, v), axis=-1)
        scale = np.linalg.norm(A, axis=(-2, -1)) * np.linalg.norm(v, axis=-1)
        if np.any(Av > tangency_rtol * np.maximum(scale, np.finfo(float).tiny)):
            raise ValueError(
                f"v is not tangent to Q: |A v| = {float(np.max(Av)):.3e}; S(v, v) is defined for "
                f"v in ker A — project v with P_T first"
            )
    return _run(M, C, A, b, 0, on_dependent, rcond)[0]


@dataclass(frozen=True)
class ConnectionSplit:
    """The M-orthogonal split of the Levi-Civita acceleration (eqs. 10–11).

    Attributes
    ----------
    nabla : ndarray (..., n)
        ``nabla_v v = qdd + M^{-1} C``.
    induced : ndarray (..., n)
        ``nablabar_v v = P_T nabla_v v`` (tangent to Q).
    curvature : ndarray (..., n)
        ``S(v, v) = (I - P_T) nabla_v v`` (in ``T_qQ⊥``).
    """

    nabla: np.ndarray
    induced: np.ndarray
    curvature: np.ndarray


def levi_civita_split(
    M, C, A, qdd, *, on_dependent: OnDependent = "raise", rcond: float | None = None
) -> ConnectionSplit:
    """Split ``nabla_v v = qdd + M^{-1} C`` into induced part and second fundamental form.

    This is the "projection route" of eq. 12: ``nablabar_v v = P_T(qdd + M^{-1} C)`` and
    ``S(v, v) = (I - P_T)(qdd + M^{-1} C)``.

    Parameters
    ----------
    M : (..., n, n), C : (..., n), A : (..., k, n), qdd : (..., n)
    on_dependent : {"raise", "min_norm"}
        Dependent rows of ``A``: raise, or warn and use the pseudo-inverse.
    rcond : float, optional
        Rank tolerance relative to the largest pivot (default ``10 max(n, k) eps``).

    Returns
    -------
    ConnectionSplit
    """
    M, A, n, k = _prepare(M, A)
    C = as_vector(C, "C", n)
    qdd = as_vector(qdd, "qdd", n)
    normal, nabla = _run(M, qdd, A, C, 1, on_dependent, rcond)
    return ConnectionSplit(nabla=nabla, induced=nabla - normal, curvature=normal)
