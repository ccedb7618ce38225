"""Unvalidated small-matrix kernels for the control hot path (LAPACK directly).

The public, validated versions live in :mod:`conmech.geometry` and
:mod:`conmech.dynamics`; tests check that both agree.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import lapack

from ..linalg import cholesky_spd, constraint_rank, screen_threshold


def force_projection(M: np.ndarray, A: np.ndarray) -> np.ndarray:
    """``P_w = I - A^T (A M^-1 A^T)^-1 A M^-1`` for one (M, A), shape (n, n)."""
    n = M.shape[0]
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
    G = A @ A.T
    Lg, info = lapack.dpotrf(G, lower=1, clean=1)
    d = np.abs(np.diagonal(Lg))
    if info or d.min() <= screen_threshold(*A.shape) * d.max():
        constraint_rank(A)
    lam, _ = lapack.dpotrs(Lg, A @ f, lower=1)
    return lam
