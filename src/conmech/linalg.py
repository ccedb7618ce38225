"""Validated, batched linear algebra shared by the geometric and dynamic routines.

Everything here accepts leading batch dimensions (``(..., n, n)`` matrices and
``(..., n)`` vectors). Solves go through Cholesky factors or an SVD; no explicit inverse
is ever formed. Rank decisions are made by an SVD of ``A`` with a tolerance scaled to the
matrix (as :func:`numpy.linalg.matrix_rank`), never by whether a Cholesky succeeds; the
dependent rows are named by a column-pivoted QR of ``A^T``.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from functools import lru_cache
from typing import Literal

import numpy as np
import scipy.linalg as sla
from scipy.linalg import lapack

from .errors import (
    NonFiniteError,
    NotSPDError,
    RankDeficiencyWarning,
    RankDeficientError,
    ShapeError,
)

__all__ = [
    "as_matrix",
    "as_vector",
    "cholesky_spd",
    "cho_solve",
    "constraint_rank",
    "dependent_rows",
    "ConstraintSolver",
    "OnDependent",
]

OnDependent = Literal["raise", "min_norm"]

_SYM_RTOL = 1e-10


def _check_finite(x: np.ndarray, name: str) -> None:
    if not np.all(np.isfinite(x)):
        idx = np.argwhere(~np.isfinite(x))[0]
        index = tuple(int(i) for i in idx)
        raise NonFiniteError(
            f"{name} contains a non-finite value {float(x[tuple(idx)])!r} at index {index}; "
            f"check the state or model that produced it", name=name, index=index,
        )


def as_matrix(x, name: str, rows: int | None = None, cols: int | None = None) -> np.ndarray:
    """Return ``x`` as a float array of shape ``(..., rows, cols)``, validated.

    Parameters
    ----------
    x : array_like
        The matrix or stack of matrices.
    name : str
        Argument name used in error messages.
    rows, cols : int or None
        Required trailing sizes; ``None`` accepts any.

    Raises
    ------
    ShapeError
        If ``x`` has fewer than two dimensions or the wrong trailing sizes.
    NonFiniteError
        If ``x`` holds NaN or inf.
    """
    a = np.asarray(x, dtype=float)
    if a.ndim < 2:
        raise ShapeError(
            f"{name} must be a matrix of shape (..., {rows or 'r'}, {cols or 'c'}); got shape {a.shape}"
        )
    if (rows is not None and a.shape[-2] != rows) or (cols is not None and a.shape[-1] != cols):
        raise ShapeError(
            f"{name} has the wrong shape: expected (..., {rows if rows is not None else 'r'}, "
            f"{cols if cols is not None else 'c'}), got {a.shape}"
        )
    _check_finite(a, name)
    return a


def as_vector(x, name: str, size: int) -> np.ndarray:
    """Return ``x`` as a float array of shape ``(..., size)``, validated (see :func:`as_matrix`)."""
    a = np.asarray(x, dtype=float)
    if a.ndim < 1 or a.shape[-1] != size:
        raise ShapeError(f"{name} has the wrong shape: expected (..., {size}), got {a.shape}")
    _check_finite(a, name)
    return a


def cholesky_spd(M: np.ndarray, name: str = "M") -> np.ndarray:
    """Lower Cholesky factor of a (batch of) symmetric positive-definite matrices.

    Raises
    ------
    NotSPDError
        If ``M`` is not symmetric to a relative 1e-10, or not positive definite; the
        message names the argument and its smallest eigenvalue.
    """
    scale = max(float(np.max(np.abs(M))), np.finfo(float).tiny)
    asym = float(np.max(np.abs(M - np.swapaxes(M, -1, -2)))) / scale
    if asym > _SYM_RTOL:
        lam_min = float(np.min(np.linalg.eigvalsh(0.5 * (M + np.swapaxes(M, -1, -2)))))
        raise NotSPDError(
            f"{name} is not symmetric: max|{name} - {name}^T| / max|{name}| = {asym:.3e} "
            f"(smallest eigenvalue of its symmetric part {lam_min:.6g}); a mass matrix or "
            f"metric must be symmetric positive definite",
            name=name,
            min_eigenvalue=lam_min,
            asymmetry=asym,
        )
    if M.ndim == 2:
        L, info = lapack.dpotrf(M, lower=1, clean=1)
        if info:
            L = None
    else:
        try:
            L = np.linalg.cholesky(M)
        except np.linalg.LinAlgError:
            L = None
    if L is None:
        lam_min = float(np.min(np.linalg.eigvalsh(M)))
        raise NotSPDError(
            f"{name} is not positive definite: its smallest eigenvalue is {lam_min:.6g}; "
            f"check masses/inertias (every body needs positive mass and inertia) or the "
            f"configuration at which {name} was evaluated",
            name=name,
            min_eigenvalue=lam_min,
            asymmetry=asym,
        )
    return L


def tri_solve(L: np.ndarray, B: np.ndarray, trans: bool = False) -> np.ndarray:
    """Solve ``L X = B`` (or ``L^T X = B``) for lower-triangular ``L`` (batched)."""
    if L.ndim == 2:
        X, info = lapack.dtrtrs(L, B, lower=1, trans=1 if trans else 0)
        return X
    return np.linalg.solve(np.swapaxes(L, -1, -2) if trans else L, B)


def cho_solve(L: np.ndarray, B: np.ndarray) -> np.ndarray:
    """Solve ``(L L^T) X = B`` for a (batch of) lower Cholesky factors ``L``."""
    if L.ndim == 2 and B.ndim <= 2:
        X, _ = lapack.dpotrs(L, B, lower=1)
        return X
    batch = np.broadcast_shapes(L.shape[:-2], B.shape[:-2])
    L = np.broadcast_to(L, batch + L.shape[-2:])
    B = np.broadcast_to(B, batch + B.shape[-2:])
    return tri_solve(L, tri_solve(L, B), trans=True)


@lru_cache(maxsize=256)
def screen_threshold(k: int, n: int) -> float:
    """Certification bound for full row rank from a Cholesky factor of ``Y^T Y``.

    For ``G = Y^T Y`` with Cholesky diagonal ``d`` (the diagonal of the R factor of Y),
    ``prod d = prod sigma`` and ``d_max >= sigma_max / sqrt(k)``, so
    ``d_min / d_max <= sqrt(k) (sigma_min / sigma_max)^(1/k)``. A ratio above
    ``sqrt(k) tol^(1/k)`` with ``tol = 100 max(k, n) eps`` therefore proves that Y has
    numerical full column rank; below it, the rank is decided by an SVD.
    """
    return float(np.sqrt(k) * (100.0 * max(k, n) * np.finfo(float).eps) ** (1.0 / k))


def dependent_rows(A: np.ndarray, rank: int) -> tuple[int, ...]:
    """Rows of a single ``A`` (k, n) that depend on the others, by pivoted QR of ``A^T``.

    The first ``rank`` pivots of the column-pivoted QR of ``A^T`` select an independent
    subset of rows; the remaining pivots are reported as dependent.
    """
    _, _, piv = sla.qr(A.T, mode="economic", pivoting=True)
    return tuple(sorted(int(i) for i in piv[rank:]))


def constraint_rank(
    A: np.ndarray,
    *,
    on_dependent: OnDependent = "raise",
    rank_tol: float | None = None,
    name: str = "A",
) -> int:
    """Numerical row rank of ``A`` (shape ``(..., k, n)``), the same for every batch entry.

    Parameters
    ----------
    A : ndarray
        Constraint matrix or stack of them.
    on_dependent : {"raise", "min_norm"}
        What to do with dependent rows: raise :class:`RankDeficientError`, or warn with
        :class:`RankDeficiencyWarning` and let the caller use minimum-norm multipliers.
    rank_tol : float, optional
        Absolute singular-value threshold; default ``max(k, n) * eps * sigma_max``.

    Returns
    -------
    int
        The rank (minimum over the batch).
    """
    k, n = A.shape[-2:]
    if k == 0:
        return 0
    sv = np.linalg.svd(A, compute_uv=False)
    smax = sv[..., :1]
    tol = rank_tol if rank_tol is not None else max(k, n) * np.finfo(float).eps * smax
    ranks = np.sum(sv > tol, axis=-1)
    r = int(np.min(ranks))
    if r < k:
        # locate the first offending batch entry to report its rows
        flat = A.reshape(-1, k, n)
        bad = int(np.argmin(np.asarray(ranks).reshape(-1)))
        rows = dependent_rows(flat[bad], r)
        where = "" if A.ndim == 2 else f" (batch entry {tuple(int(i) for i in np.unravel_index(bad, A.shape[:-2]))})"
        msg = (
            f"{name} has dependent rows{where}: rank {r} < k = {k}; rows {list(rows)} depend on "
            f"the others (singular values {np.array2string(np.linalg.svd(flat[bad], compute_uv=False), precision=3)}). "
            f"Remedy: drop those rows, or pass on_dependent='min_norm' for minimum-norm multipliers"
        )
        if on_dependent == "raise":
            raise RankDeficientError(msg, rank=r, k=k, dependent_rows=rows)
        if on_dependent != "min_norm":
            raise ValueError(f"on_dependent must be 'raise' or 'min_norm', got {on_dependent!r}")
        warnings.warn(msg.replace("Remedy: drop", "Using minimum-norm multipliers; to avoid this, drop"),
                      RankDeficiencyWarning, stacklevel=3)
    return r


@dataclass(frozen=True)
class ConstraintSolver:
    """Factorization of the constraint-space inverse inertia ``G = A W^{-1} A^T``.

    Built from ``L`` (Cholesky factor of the metric ``W``) and ``A``; applies
    ``Lambda = G^{-1}`` by a Cholesky solve when ``A`` has full row rank and by the
    SVD pseudo-inverse (minimum-norm solution) when it does not. Full rank is certified
    from the Cholesky diagonal of ``G`` (see :func:`screen_threshold`); where it cannot
    be certified, or when ``rank_tol`` is given, the rank is decided by an SVD of ``A``
    (:func:`constraint_rank`), which raises or warns on dependent rows.

    Attributes
    ----------
    L : ndarray (..., n, n)
        Lower Cholesky factor of the metric.
    WinvAT : ndarray (..., n, k)
        ``W^{-1} A^T``.
    rank : int
        Row rank of ``A``.
    """

    L: np.ndarray
    WinvAT: np.ndarray
    rank: int
    _factor: tuple

    @classmethod
    def build(cls, L: np.ndarray, A: np.ndarray, on_dependent: OnDependent = "raise",
              rank_tol: float | None = None) -> ConstraintSolver:
        k, n = A.shape[-2:]
        if L.shape[:-2] != A.shape[:-2]:
            batch = np.broadcast_shapes(L.shape[:-2], A.shape[:-2])
            L = np.broadcast_to(L, batch + (n, n))
            A = np.broadcast_to(A, batch + (k, n))
        AT = np.swapaxes(A, -1, -2)
        Y = tri_solve(L, AT)
        WinvAT = tri_solve(L, Y, trans=True)  # W^{-1} A^T = L^{-T} L^{-1} A^T
        G = np.swapaxes(Y, -1, -2) @ Y
        Lg = None
        if L.ndim == 2:
            Lg, info = lapack.dpotrf(G, lower=1, clean=1)
            if info:
                Lg = None
        else:
            try:
                Lg = np.linalg.cholesky(G)
            except np.linalg.LinAlgError:
                Lg = None
        certified = False
        if Lg is not None and rank_tol is None:
            d = np.abs(np.diagonal(Lg, axis1=-2, axis2=-1))
            certified = bool(np.all(d.min(-1) > screen_threshold(k, n) * d.max(-1)))
        rank = k if certified else constraint_rank(A, on_dependent=on_dependent, rank_tol=rank_tol)
        if rank == k and Lg is not None:
            factor = ("chol", Lg)
        elif rank == k:  # full rank by SVD but G's Cholesky failed (extreme conditioning)
            factor = ("solve", G)
        else:
            # Y = U S V^T (n x k); G = V S^2 V^T; pinv(G) = V_r S_r^{-2} V_r^T
            _, sv, Vt = np.linalg.svd(Y, full_matrices=False)
            V = np.swapaxes(Vt, -1, -2)[..., :rank]
            factor = ("pinv", V, sv[..., :rank])
        return cls(L=L, WinvAT=WinvAT, rank=rank, _factor=factor)

    def solve(self, r: np.ndarray) -> np.ndarray:
        """Apply ``Lambda = G^{-1}`` to ``r`` of shape (..., k) or (..., k, p)."""
        vec = r.ndim == self.WinvAT.ndim - 1
        R = r[..., None] if vec else r
        kind = self._factor[0]
        if kind == "chol":
            out = cho_solve(self._factor[1], R)
        elif kind == "solve":
            out = np.linalg.solve(self._factor[1], R)
        else:
            _, V, s = self._factor
            out = V @ ((np.swapaxes(V, -1, -2) @ R) / (s**2)[..., None])
        return out[..., 0] if vec else out
