"""Unvalidated small-matrix kernels for the control hot path (LAPACK directly).

The public, validated versions live in :mod:`conmech.geometry` and
:mod:`conmech.dynamics`; tests check that both agree.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import lapack

from ..linalg import cholesky_spd, constraint_rank, screen_threshold


def _kernels():
    global _K
    if _K is None:
        from .. import _jit

        if _jit.enabled():
            from .._jit import kernels

            _K = kernels
        else:
            _K = False
    return _K


_K = None


def force_projection(M: np.ndarray, A: np.ndarray) -> np.ndarray:
    """``P_w = I - A^T (A M^-1 A^T)^-1 A M^-1`` for one (M, A), shape (n, n)."""
    n = M.shape[0]
    K = _kernels()
    if K:
        Pw = np.empty((n, n))
        if K.force_projection(M, A, Pw, screen_threshold(*A.shape)) == 0:
            return Pw
    L, info = lapack.dpotrf(M, lower=1, clean=1)
    if info:
        cholesky_spd(M)
    Z, _ = lapack.dpotrs(L, A.T, lower=1)  # M^-1 A^T (n, k)
    G = A @ Z
    Lg, info = lapack.dpotrf(G, lower=1, clean=1)
    d = np.abs(np.diagonal(Lg))
    if info or d.min() <= screen_threshold(*A.shape) * d.max():
        constraint_rank(A)  # raises RankDeficientError naming the rows
    X, _ = lapack.dpotrs(Lg, Z.T, lower=1)  # Lambda A M^-1 (k, n)
    return np.eye(n) - A.T @ X


def force_coordinates(A: np.ndarray, f: np.ndarray) -> np.ndarray:
    """``lam = (A A^T)^-1 A f`` for one A (k, n) of full row rank."""
    K = _kernels()
    if K:
        lam = np.empty(A.shape[0])
        if K.force_coordinates(A, f, lam, screen_threshold(*A.shape)) == 0:
            return lam
    G = A @ A.T
    Lg, info = lapack.dpotrf(G, lower=1, clean=1)
    d = np.abs(np.diagonal(Lg))
    if info or d.min() <= screen_threshold(*A.shape) * d.max():
        constraint_rank(A)
    lam, _ = lapack.dpotrs(Lg, A @ f, lower=1)
    return lam
