"""The constraint factorization every algorithm of conmech is built on, and input validation.

For a metric ``W = L L^T`` (the mass matrix ``M`` unless another SPD metric is chosen) and a
constraint matrix ``A`` (k, n), everything in the paper's Section II goes through

    Y = L^{-1} A^T   (n, k),        Y P = Q R    (column-pivoted Householder QR),

with ``P`` a permutation, ``Q`` (n, k) orthonormal and ``R`` (k, k) upper triangular with a
non-increasing diagonal. The **rank** ``r`` of ``A`` is the number of leading diagonal
entries with ``|R_jj| > rcond |R_00|``, ``rcond = 10 max(n, k) eps`` unless given — a
decision on a factor whose condition number is that of ``A L^{-T}``, not its square (the Gram
matrix ``A W^{-1} A^T = Y^T Y`` is never factored). With ``Q_r`` the first ``r`` columns of
``Q`` and ``G`` (k, r) the matrix with ``Y^+ = G Q_r^T`` (``G = P R^{-1}`` at full rank; the
minimum-norm ``P [R_11 R_12]^+`` otherwise)::

    Lambda = (A W^{-1} A^T)^+ = G G^T
    W^{-1} A^T Lambda r   = L^{-T} Q_r G^T r          (the M-metric least-change step)
    P_w = I - (L Q_r)(L^{-T} Q_r)^T,   P_T = P_w^T

so no inverse is formed and ill-conditioned but independent rows (cond up to ~1e13) keep
their accuracy; numerically dependent rows are named (the pivots past ``r``).

All functions decorated with :func:`conmech.compile.kernel` are written once and run either
compiled (numba) or as plain Python (:func:`conmech.backend`). They take validated,
C-contiguous float arrays and never check them; the public functions of
:mod:`conmech.geometry` and :mod:`conmech.dynamics` validate once and call them.
"""

from __future__ import annotations

import math
import os
import threading
import warnings
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from typing import Literal

import numpy as np

from .compile import backend, kernel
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
    "as_square",
    "cholesky_spd",
    "cho_solve",
    "default_rcond",
    "OnDependent",
    "OK",
    "NOT_SPD",
    "NOT_SYMMETRIC",
    "RANK_DEFICIENT",
    "NON_FINITE",
    "NO_CONVERGENCE",
    "workspace",
    "factor_metric",
    "factor_rows",
    "factor_into",
    "gt_into",
    "g_into",
    "apply_gt",
    "apply_g",
    "least_change",
    "projector_factors",
    "projector_column",
    "force_projection_into",
    "raise_status",
    "nonfinite_terms",
    "flatten_batch",
    "lu_solve",
    "q_times",
    "qr_factor",
    "form_q",
    "reflect",
    "qt_times",
    "batch_entry",
    "report_batch",
    "check_rcond",
    "broadcast_batch",
    "split_batch",
    "batch_threads",
    "axpy_into",
    "matvec_into",
    "matmul_into",
    "max_abs",
    "quadratic_form",
    "all_finite",
]

OnDependent = Literal["raise", "min_norm"]

#: Status codes returned by the kernels (0 is success).
OK, NOT_SPD, NOT_SYMMETRIC, RANK_DEFICIENT, NON_FINITE, NO_CONVERGENCE = 0, 1, 2, 3, 4, 5

SYM_RTOL = 1e-10


@kernel
def default_rcond(n, k):
    """The rank tolerance ``10 max(n, k) eps`` relative to the largest pivot ``|R_00|``."""
    return 10.0 * max(n, k, 1) * 2.220446049250313e-16


# ---------------------------------------------------------------------------------------------
# validation (the boundary)
# ---------------------------------------------------------------------------------------------
def check_rcond(rcond, n: int, k: int) -> float:
    """The rank tolerance to use: the default ``10 max(n, k) eps`` for None, else ``rcond``
    checked to be a finite number in ``[0, 1)``."""
    if rcond is None:
        return default_rcond(n, k)
    try:
        r = float(rcond)
    except (TypeError, ValueError):
        r = float("nan")
    if not (0.0 <= r < 1.0):
        raise ValueError(f"rcond must be a finite number in [0, 1) (relative to the largest pivot), got {rcond!r}; "
                         f"omit it for the default 10 max(n, k) eps = {default_rcond(n, k):.1e}")
    return r


def broadcast_batch(**shapes) -> tuple:
    """The common batch shape of the named arguments' leading dimensions, or a
    :class:`ShapeError` naming them and their shapes."""
    try:
        return np.broadcast_shapes(*shapes.values())
    except ValueError:
        listed = ", ".join(f"{name} {shape}" for name, shape in shapes.items())
        raise ShapeError(f"the leading (batch) dimensions do not broadcast: {listed}; give one state or "
                         f"batches of equal (or broadcastable) size") from None

def _check_finite(x: np.ndarray, name: str) -> None:
    if not np.isfinite(x).all():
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


def as_square(x, name: str) -> np.ndarray:
    """:func:`as_matrix` for a square ``(..., n, n)`` matrix."""
    a = as_matrix(x, name)
    if a.shape[-1] != a.shape[-2]:
        raise ShapeError(f"{name} must be square: expected (..., n, n), got {a.shape}")
    return a


def as_vector(x, name: str, size: int) -> np.ndarray:
    """Return ``x`` as a float array of shape ``(..., size)``, validated (see :func:`as_matrix`)."""
    a = np.asarray(x, dtype=float)
    if a.ndim < 1 or a.shape[-1] != size:
        raise ShapeError(f"{name} has the wrong shape: expected (..., {size}), got {a.shape}")
    _check_finite(a, name)
    return a


def nonfinite_terms(M=None, A=None, name: str = "M") -> tuple[str, tuple, str] | None:
    """``(label, index, message)`` of the first non-finite entry of the metric ``M`` (called
    ``name``), then of the rows ``A``, from a model evaluation that failed inside a kernel; None when
    both are finite (or not given)."""
    for arr, label in ((M, name), (A, "A")):
        if arr is not None and not np.all(np.isfinite(arr)):
            idx = tuple(int(i) for i in np.argwhere(~np.isfinite(np.asarray(arr, float)))[0])
            what = "the constraint rows A" if label == "A" else label
            return label, idx, (f"{what} has a non-finite entry at {idx}: the model's evaluation failed there (e.g. "
                                f"a constraint's iterative solve - a contact or closest-point solve - that did not "
                                f"converge or left its surface's domain; simulate(..., compiled=False) names the "
                                f"cause)")
    return None


def raise_status(status: int, *, M=None, A=None, name: str = "M", where: str = "",
                 rcond: float | None = None) -> None:
    """Turn a kernel status into the descriptive conmech error (the error path only).

    Parameters
    ----------
    status : int
        The kernel's code.
    M : ndarray (n, n), optional
        The metric (its eigenvalues or asymmetry are reported; for dependent rows, the metric of
        the factorization that names them — None for the identity metric of force coordinates).
    A : ndarray (k, n), optional
        The constraint rows.
    name : str
        The metric's argument name.
    where : str
        A prefix locating the failure (batch entry, time).
    rcond : float, optional
        The rank tolerance the kernel used.
    """
    if status == OK:
        return
    bad = nonfinite_terms(M, A, name)  # a failed evaluation upstream (e.g. an iterative solve's NaN rows)
    if bad is not None:
        raise NonFiniteError(f"{where}{bad[2]}", name=bad[0], index=bad[1])
    if status in (NOT_SPD, NOT_SYMMETRIC):
        Ms = np.asarray(M, float)
        scale = max(float(np.max(np.abs(Ms))), np.finfo(float).tiny)
        asym = float(np.max(np.abs(Ms - Ms.T))) / scale
        lam_min = float(np.min(np.linalg.eigvalsh(0.5 * (Ms + Ms.T))))
        if status == NOT_SYMMETRIC:
            raise NotSPDError(
                f"{where}{name} is not symmetric: max|{name} - {name}^T| / max|{name}| = {asym:.3e} (smallest "
                f"eigenvalue of its symmetric part {lam_min:.6g}); a mass matrix or metric must be symmetric "
                f"positive definite", name=name, min_eigenvalue=lam_min, asymmetry=asym)
        raise NotSPDError(
            f"{where}{name} is not positive definite: its smallest eigenvalue is {lam_min:.6g}; check "
            f"masses/inertias (every body needs positive mass and inertia) or the configuration at which "
            f"{name} was evaluated", name=name, min_eigenvalue=lam_min, asymmetry=asym)
    if status == RANK_DEFICIENT:
        raise dependent_rows_error(A, M, where=where, rcond=rcond)
    if status == NON_FINITE:
        raise NonFiniteError(f"{where}a non-finite value appeared in the result; an input overflowed",
                             name="result", index=())
    raise RuntimeError(f"kernel status {status}")  # pragma: no cover


def dependent_rows_error(A, M=None, *, where: str = "", warn: bool = False, rcond: float | None = None):
    """The :class:`RankDeficientError` (or, with ``warn``, the warning's message) naming the rows
    of ``A`` that depend on the others: the pivots past the rank of the factorization in the metric
    ``M`` (the identity when None), refactored here on the error path."""
    A = np.ascontiguousarray(A, dtype=float)
    k, n = A.shape
    rc = default_rcond(n, k) if rcond is None else rcond
    ws = workspace(n, k)
    rank = factor_rows(A, rc, ws) if M is None else factor_metric(np.ascontiguousarray(M, dtype=float), A, rc, ws)
    rows = tuple(sorted(int(i) for i in ws[4][rank:k]))
    m = min(n, k)
    pivots = ", ".join(f"{abs(float(ws[3][j, j])):.3e}" for j in range(m))
    msg = (f"{where}A has dependent rows: rank {rank} < k = {k}; rows {list(rows)} depend on the others "
           f"(pivots |R_jj| of the QR of L^-1 A^T: [{pivots}], rank tolerance {rc:.1e} relative to the first). ")
    if warn:
        return msg + "Using minimum-norm multipliers; to avoid this, drop those rows"
    return RankDeficientError(msg + "Remedy: drop those rows, or pass on_dependent='min_norm' for minimum-norm "
                              "multipliers", rank=rank, k=k, dependent_rows=rows)


def warn_dependent(A, M=None, *, stacklevel: int = 3, rcond: float | None = None, note: str = "") -> None:
    """Issue the :class:`RankDeficiencyWarning` naming the dependent rows (see
    :func:`dependent_rows_error`)."""
    warnings.warn(dependent_rows_error(A, M, warn=True, rcond=rcond) + note, RankDeficiencyWarning,
                  stacklevel=stacklevel)


def check_on_dependent(on_dependent: str) -> bool:
    """Validate ``on_dependent``; True when dependent rows are allowed (minimum norm)."""
    if on_dependent not in ("raise", "min_norm"):
        raise ValueError(f"on_dependent must be 'raise' or 'min_norm', got {on_dependent!r}")
    return on_dependent == "min_norm"


# ---------------------------------------------------------------------------------------------
# kernels: small dense factorizations
# ---------------------------------------------------------------------------------------------
# ---------------------------------------------------------------------------------------------
# kernels: vector helpers (one compiled call each in a kernel's Python form — see Kernel.bind)
# ---------------------------------------------------------------------------------------------
@kernel(inline="always")
def axpy_into(out, x, a, y):
    """``out <- x + a y`` (vectors of one length; ``out`` may be ``x``)."""
    for i in range(x.shape[0]):
        out[i] = x[i] + a * y[i]


@kernel(inline="always")
def matvec_into(A, x, out):
    """``out <- A x`` for ``A`` (m, n), ``x`` (n,), ``out`` (m,)."""
    for i in range(A.shape[0]):
        s = 0.0
        for j in range(A.shape[1]):
            s += A[i, j] * x[j]
        out[i] = s


@kernel(inline="always")
def matmul_into(A, B, out):
    """``out <- A B`` for ``A`` (m, p), ``B`` (p, c), ``out`` (m, c) (not aliasing ``A`` or ``B``)."""
    for i in range(A.shape[0]):
        for c in range(B.shape[1]):
            s = 0.0
            for a in range(A.shape[1]):
                s += A[i, a] * B[a, c]
            out[i, c] = s


@kernel(inline="always")
def max_abs(x):
    """``max_i |x_i|`` (0 for an empty vector)."""
    m = 0.0
    for i in range(x.shape[0]):
        m = max(m, abs(x[i]))
    return m


@kernel(inline="always")
def quadratic_form(M, x):
    """``x^T M x`` for ``M`` (n, n)."""
    q = 0.0
    for i in range(x.shape[0]):
        s = 0.0
        for j in range(x.shape[0]):
            s += M[i, j] * x[j]
        q += x[i] * s
    return q


@kernel(inline="always")
def all_finite(x):
    """Whether every entry of the array ``x`` (any shape) is finite."""
    for v in x.ravel():
        if not np.isfinite(v):
            return False
    return True


@kernel(inline="always")
def symmetric_enough(M):
    """True when ``max|M - M^T| <= 1e-10 max|M|``."""
    n = M.shape[0]
    mmax, asym = 0.0, 0.0
    for i in range(n):
        for j in range(i + 1):
            mmax = max(mmax, abs(M[i, j]), abs(M[j, i]))
            asym = max(asym, abs(M[i, j] - M[j, i]))
    return asym <= 1e-10 * mmax


@kernel(inline="always")
def cholesky(M, L):
    """Lower Cholesky factor of ``M`` (n, n) into ``L``; False if ``M`` is not positive definite."""
    n = M.shape[0]
    for j in range(n):
        s = M[j, j]
        for p in range(j):
            s -= L[j, p] * L[j, p]
        if not s > 0.0:
            return False
        d = math.sqrt(s)
        L[j, j] = d
        dinv = 1.0 / d
        for i in range(j + 1, n):
            s = M[i, j]
            for p in range(j):
                s -= L[i, p] * L[j, p]
            L[i, j] = s * dinv
        for i in range(j):
            L[i, j] = 0.0
    return True


@kernel(inline="always")
def lower_solve(L, x):
    """In place: ``x <- L^{-1} x`` for a vector ``x`` (n,)."""
    n = x.shape[0]
    for i in range(n):
        dinv = 1.0 / L[i, i]  # off the dependency chain of the substitution
        s = x[i]
        for p in range(i):
            s -= L[i, p] * x[p]
        x[i] = s * dinv


@kernel(inline="always")
def lower_t_solve(L, x):
    """In place: ``x <- L^{-T} x`` for a vector ``x`` (n,)."""
    n = x.shape[0]
    for i in range(n - 1, -1, -1):
        dinv = 1.0 / L[i, i]
        s = x[i]
        for p in range(i + 1, n):
            s -= L[p, i] * x[p]
        x[i] = s * dinv


@kernel
def lower_mul(L, x, out):
    """``out <- L x`` for lower-triangular ``L``."""
    n = x.shape[0]
    for i in range(n):
        s = 0.0
        for p in range(i + 1):
            s += L[i, p] * x[p]
        out[i] = s


@kernel(inline="always")
def qt_times(Q, r, y, out):
    """``out[:r] <- Q[:, :r]^T y`` (the coordinates of ``y`` in ``range Q_r``)."""
    n = Q.shape[0]
    for j in range(r):
        s = 0.0
        for i in range(n):
            s += Q[i, j] * y[i]
        out[j] = s


@kernel(inline="always")
def copy_into(src, dst):
    """``dst <- src`` (1-D, one length; a loop: a slice assignment would compile numba's
    broadcast-error formatting into the kernel)."""
    for i in range(src.shape[0]):
        dst[i] = src[i]


@kernel(inline="always")
def copy_into2(src, dst):
    """``dst <- src`` (2-D, one shape), as :func:`copy_into`."""
    for i in range(src.shape[0]):
        for j in range(src.shape[1]):
            dst[i, j] = src[i, j]


@kernel(inline="always")
def square_from(p, off, n):
    """The (n, n) matrix stored row-major in ``p[off:off + n * n]`` (a copy: a ``reshape`` of the
    slice would compile numba's shape-error formatting into every kernel that uses it)."""
    out = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            out[i, j] = p[off + n * i + j]
    return out


@kernel(inline="always")
def q_times(Q, r, z, out):
    """``out <- Q[:, :r] z[:r]`` (n,)."""
    n = Q.shape[0]
    for i in range(n):
        s = 0.0
        for j in range(r):
            s += Q[i, j] * z[j]
        out[i] = s


@kernel
def qr_pivoted(Y, Q, R, piv, htau, rcond, force_rank):
    """Householder QR with column pivoting, ``Y[:, piv] = Q R``; returns the numerical rank.

    Parameters
    ----------
    Y : (n, c)
        Destroyed (holds the reflectors).
    Q : (n, c)
        Receives the thin orthonormal factor (columns past ``min(n, c)`` are zero).
    R : (c, c)
        Receives the upper-triangular factor (``|R_jj|`` non-increasing).
    piv : int (c,)
        Receives the column permutation.
    htau : (c,)
        Workspace (reflector scalings).
    rcond : float
        Rank = number of leading ``|R_jj| > rcond |R_00|``.
    force_rank : int
        If >= 0, the rank to report instead.
    """
    r = qr_factor(Y, R, piv, htau, rcond, force_rank)
    form_q(Y, htau, Q)
    return r


@kernel(inline="always")
def qr_factor(Y, R, piv, htau, rcond, force_rank):
    """:func:`qr_pivoted` without forming ``Q``: the reflectors stay in ``Y`` and ``htau``
    (``H_j = I - htau[j] v_j v_j^T``, ``v_j`` in ``Y[j:, j]``; apply them with :func:`reflect`).

    Parameters
    ----------
    Y : (n, c)
        Destroyed (holds the reflectors).
    R : (c, c)
        Receives the upper-triangular factor (``|R_jj|`` non-increasing).
    piv : int (c,)
        Receives the column permutation.
    htau : (c,)
        Receives the reflector scalings.
    rcond : float
        Rank = number of leading ``|R_jj| > rcond |R_00|``.
    force_rank : int
        If >= 0, the rank to report instead.
    """
    n, c = Y.shape
    m = min(n, c)
    for j in range(c):
        piv[j] = j
        htau[j] = 0.0
        for i in range(c):
            R[i, j] = 0.0
    for j in range(m):
        best, p = -1.0, j
        for col in range(j, c):
            s = 0.0
            for i in range(j, n):
                s += Y[i, col] * Y[i, col]
            if s > best:
                best, p = s, col
        if p != j:
            for i in range(n):
                Y[i, j], Y[i, p] = Y[i, p], Y[i, j]
            piv[j], piv[p] = piv[p], piv[j]
        x0 = Y[j, j]
        tail = 0.0
        for i in range(j + 1, n):
            tail += Y[i, j] * Y[i, j]
        alpha = math.sqrt(x0 * x0 + tail)
        if alpha == 0.0:
            R[j, j] = 0.0
            continue
        beta = -alpha if x0 >= 0.0 else alpha
        v0 = x0 - beta
        vtv = v0 * v0 + tail
        Y[j, j] = v0
        R[j, j] = beta
        if vtv > 0.0:
            htau[j] = 2.0 / vtv
            for col in range(j + 1, c):
                s = 0.0
                for i in range(j, n):
                    s += Y[i, j] * Y[i, col]
                s *= htau[j]
                for i in range(j, n):
                    Y[i, col] -= s * Y[i, j]
    for j in range(m):  # R's strict upper part (rows < j were swapped with their columns in Y)
        for col in range(j + 1, c):
            R[j, col] = Y[j, col]
    if force_rank >= 0:
        return force_rank
    r = 0
    if m > 0:
        r00 = abs(R[0, 0])
        for j in range(m):
            if r00 > 0.0 and abs(R[j, j]) > rcond * r00:
                r += 1
            else:
                break
    return r


@kernel(inline="always")
def form_q(Y, htau, Q):
    """The thin factor ``Q = H_0 ... H_{m-1} [I; 0]`` (n, c) from the reflectors that
    :func:`qr_factor` left in ``Y`` and ``htau`` (columns past ``m = min(n, c)`` are zero)."""
    n, c = Y.shape
    m = min(n, c)
    for i in range(n):
        for col in range(c):
            Q[i, col] = 1.0 if (i == col and col < m) else 0.0
    for j in range(m - 1, -1, -1):
        if htau[j] == 0.0:
            continue
        for col in range(j, m):
            s = 0.0
            for i in range(j, n):
                s += Y[i, j] * Q[i, col]
            s *= htau[j]
            for i in range(j, n):
                Q[i, col] -= s * Y[i, j]


@kernel(inline="always")
def reflect(Y, htau, r, x, transpose):
    """In place, ``x <- H_{r-1} ... H_0 x`` (``transpose``) or ``x <- H_0 ... H_{r-1} x``, with the
    first ``r`` reflectors of :func:`qr_factor` — no ``Q`` is formed. With ``Q_r = H_0 ... H_{r-1}
    [I; 0]``: after the first, ``x[:r]`` are the coordinates of ``x`` in ``range Q_r``; the second
    is ``Q_r x[:r]`` when ``x[r:]`` is zero, and for ``x = e_c``, ``c >= r``, a unit vector
    orthogonal to ``range Q_r`` (how :func:`conmech.control.grasp.internal_force_basis` builds a
    basis of the complement)."""
    n = x.shape[0]
    for t in range(r):
        j = t if transpose else r - 1 - t
        tj = htau[j]
        if tj == 0.0:
            continue
        s = 0.0
        for i in range(j, n):
            s += Y[i, j] * x[i]
        s *= tj
        for i in range(j, n):
            x[i] -= s * Y[i, j]


@kernel
def svd_jacobi(A, U, s, V):
    """Thin SVD ``A = U diag(s) V^T`` of ``A`` (n, c), ``n >= c``, by one-sided Jacobi rotations
    (Hestenes): columns of ``U = A V`` are rotated pairwise until mutually orthogonal, so no
    Gram matrix is formed and small singular values keep their relative accuracy.

    Parameters
    ----------
    A : (n, c)
        Not modified.
    U : (n, c)
        Receives the left singular vectors (a zero column for a zero singular value).
    s : (c,)
        Receives the singular values, non-increasing.
    V : (c, c)
        Receives the right singular vectors (orthogonal).

    Returns
    -------
    int
        Number of sweeps, or -1 when 60 sweeps did not converge (or ``n < c``).

    Notes
    -----
    The rotations run on ``A / max|A_ij|`` (no overflow or underflow for entries near the
    limits of floating point); ``s`` is scaled back.
    """
    n, c = A.shape
    if n < c:
        return -1
    scale = 0.0
    for i in range(n):
        for j in range(c):
            scale = max(scale, abs(A[i, j]))
    if not (scale > 0.0 and scale < np.inf):  # zero (all s = 0) or non-finite: scale by one
        scale = 1.0
    for i in range(n):
        for j in range(c):
            U[i, j] = A[i, j] / scale  # the rotations run on entries of magnitude <= 1
    for i in range(c):
        for j in range(c):
            V[i, j] = 1.0 if i == j else 0.0
    # columns p, q count as orthogonal when |u_p . u_q| <= n eps |u_p| |u_q|: the rounding of the
    # n-term dot product itself (a bound of eps alone can stall, the computed gamma hovering at it)
    tol = n * 2.220446049250313e-16
    sweeps = -1
    for sweep in range(60):
        rotated = False
        for p in range(c - 1):
            for q in range(p + 1, c):
                alpha = 0.0
                beta = 0.0
                gamma = 0.0
                for i in range(n):
                    alpha += U[i, p] * U[i, p]
                    beta += U[i, q] * U[i, q]
                    gamma += U[i, p] * U[i, q]
                if gamma == 0.0 or abs(gamma) <= tol * math.sqrt(alpha * beta):
                    continue
                rotated = True
                zeta = (beta - alpha) / (2.0 * gamma)
                t = (1.0 if zeta >= 0.0 else -1.0) / (abs(zeta) + math.sqrt(1.0 + zeta * zeta))
                cs = 1.0 / math.sqrt(1.0 + t * t)
                sn = cs * t
                for i in range(n):
                    up, uq = U[i, p], U[i, q]
                    U[i, p] = cs * up - sn * uq
                    U[i, q] = sn * up + cs * uq
                for i in range(c):
                    vp, vq = V[i, p], V[i, q]
                    V[i, p] = cs * vp - sn * vq
                    V[i, q] = sn * vp + cs * vq
        if not rotated:
            sweeps = sweep
            break
    for j in range(c):
        t = 0.0
        for i in range(n):
            t += U[i, j] * U[i, j]
        s[j] = math.sqrt(t)
    for j in range(c):  # order by s, non-increasing; unscale
        best = j
        for col in range(j + 1, c):
            if s[col] > s[best]:
                best = col
        if best != j:
            s[j], s[best] = s[best], s[j]
            for i in range(n):
                U[i, j], U[i, best] = U[i, best], U[i, j]
            for i in range(c):
                V[i, j], V[i, best] = V[i, best], V[i, j]
        if s[j] > 0.0:
            for i in range(n):
                U[i, j] /= s[j]
    for j in range(c):
        s[j] *= scale
    return sweeps


@kernel
def workspace(n, k):
    """Scratch arrays for one constraint factorization of size (n, k) (see :func:`factor_metric`):
    ``(L, Y, Q, R, piv, htau, T, Q2, R2, piv2, x1, x2, z1, z2, info)``."""
    return (np.empty((n, n)), np.empty((n, k)), np.empty((n, k)), np.empty((k, k)), np.zeros(k, np.int64),
            np.empty(k), np.empty((k, k)), np.empty((k, k)), np.empty((k, k)), np.zeros(k, np.int64),
            np.empty(n), np.empty(n), np.empty(k), np.empty(k), np.zeros(2, np.int64))


@kernel(inline="always")
def _finish_factor(Y, Q, R, piv, htau, T, Q2, R2, piv2, z1, info, rcond, want_q):
    """QR of ``Y`` (``Q`` formed when ``want_q``, else only the reflectors) and, for dependent
    rows, the QR of ``[R_11 R_12]^T`` that gives the minimum-norm solutions; returns the rank
    (or ``-NON_FINITE`` for an overflowing input)."""
    n, k = Y.shape
    r = qr_factor(Y, R, piv, htau, rcond, -1)
    if want_q:
        form_q(Y, htau, Q)
    info[0] = r
    if k > 0 and not np.isfinite(R[0, 0]):
        return -NON_FINITE
    if r < k and r > 0:
        # T = [R_11 R_12]^T (k, r): T P2 = Q2 R2 (full column rank r)
        for i in range(k):
            for c in range(r):
                T[i, c] = R[c, i]
        qr_pivoted(T[:, :r], Q2[:, :r], R2[:r, :r], piv2[:r], z1[:r], 0.0, r)
    return r


@kernel(inline="always")
def factor_into(W, A, rcond, want_q, L, Y, Q, R, piv, htau, T, Q2, R2, piv2, z1, info):
    """:func:`factor_metric` on explicit arrays (the hot paths unpack a workspace once: passing
    tuples of arrays between compiled functions costs a reference count per array); ``Q`` is
    formed only when ``want_q`` (else :func:`reflect` applies it from ``Y`` and ``htau``)."""
    n, k = Y.shape
    if not symmetric_enough(W):
        return -NOT_SYMMETRIC
    if not cholesky(W, L):
        return -NOT_SPD
    for i in range(n):  # Y = L^-1 A^T, row by row (the k columns are independent chains)
        dinv = 1.0 / L[i, i]
        for c in range(k):
            s = A[c, i]
            for p in range(i):
                s -= L[i, p] * Y[p, c]
            Y[i, c] = s * dinv
    return _finish_factor(Y, Q, R, piv, htau, T, Q2, R2, piv2, z1, info, rcond, want_q)


@kernel
def factor_metric(W, A, rcond, ws):
    """Factor ``W = L L^T`` and ``L^{-1} A^T P = Q R`` into ``ws`` (from :func:`workspace`).

    Returns the rank ``r`` of ``A`` (>= 0), or ``-NOT_SPD`` / ``-NOT_SYMMETRIC`` / ``-NON_FINITE``
    (an overflowing input).
    """
    L, Y, Q, R, piv, htau, T, Q2, R2, piv2, x1, x2, z1, z2, info = ws
    return factor_into(W, A, rcond, True, L, Y, Q, R, piv, htau, T, Q2, R2, piv2, z1, info)


@kernel
def factor_rows(A, rcond, ws):
    """The factorization of :func:`factor_metric` with the identity metric (``Y = A^T``):
    for least-squares coordinates of a force in ``range A^T``. Returns the rank."""
    L, Y, Q, R, piv, htau, T, Q2, R2, piv2, x1, x2, z1, z2, info = ws
    n, k = Y.shape
    for i in range(n):
        for j in range(n):
            L[i, j] = 1.0 if i == j else 0.0
        for c in range(k):
            Y[i, c] = A[c, i]
    return _finish_factor(Y, Q, R, piv, htau, T, Q2, R2, piv2, z1, info, rcond, True)


@kernel(inline="always")
def gt_into(R, piv, Q2, R2, piv2, z1, z2, r, b, out):
    """``out[:r] <- G^T b`` for ``b`` (k,): ``R^{-T} P^T b`` at full rank, the minimum-norm
    ``P2 R2^{-1} Q2^T P^T b`` otherwise (``z1``, ``z2`` (k,) scratch)."""
    k = R.shape[0]
    if r == k:
        for i in range(k):
            s = b[piv[i]]
            for p in range(i):
                s -= R[p, i] * out[p]
            out[i] = s / R[i, i]
        return
    for i in range(k):
        z2[i] = b[piv[i]]
    for i in range(r):  # d = Q2^T P^T b
        s = 0.0
        for p in range(k):
            s += Q2[p, i] * z2[p]
        z1[i] = s
    for i in range(r - 1, -1, -1):  # e = R2^-1 d
        s = z1[i]
        for p in range(i + 1, r):
            s -= R2[i, p] * z1[p]
        z1[i] = s / R2[i, i]
    for i in range(r):
        out[piv2[i]] = z1[i]


@kernel(inline="always")
def g_into(R, piv, Q2, R2, piv2, z1, z2, r, z, out):
    """``out <- G z`` (k,) for ``z`` (r,): ``P R^{-1} z`` at full rank, the minimum-norm
    ``P Q2 R2^{-T} P2^T z`` otherwise (``z1``, ``z2`` (k,) scratch)."""
    k = R.shape[0]
    if r == k:
        for i in range(k - 1, -1, -1):
            s = z[i]
            for p in range(i + 1, k):
                s -= R[i, p] * z2[p]
            z2[i] = s / R[i, i]
        for i in range(k):
            out[piv[i]] = z2[i]
        return
    for i in range(r):  # t = R2^-T P2^T z
        s = z[piv2[i]]
        for p in range(i):
            s -= R2[p, i] * z1[p]
        z1[i] = s / R2[i, i]
    for i in range(k):
        s = 0.0
        for p in range(r):
            s += Q2[i, p] * z1[p]
        z2[i] = s
    for i in range(k):
        out[piv[i]] = z2[i]


@kernel
def apply_gt(ws, r, b, out):
    """:func:`gt_into` on a workspace."""
    L, Y, Q, R, piv, htau, T, Q2, R2, piv2, x1, x2, z1, z2, info = ws
    gt_into(R, piv, Q2, R2, piv2, z1, z2, r, b, out)


@kernel
def apply_g(ws, r, z, out):
    """:func:`g_into` on a workspace."""
    L, Y, Q, R, piv, htau, T, Q2, R2, piv2, x1, x2, z1, z2, info = ws
    g_into(R, piv, Q2, R2, piv2, z1, z2, r, z, out)


@kernel
def least_change(ws, r, rhs, x):
    """In place: ``x <- x - W^{-1} A^T Lambda rhs`` (= ``x - L^{-T} Q_r G^T rhs``): the
    W-metric least-change step onto ``A dx = rhs`` (Gauss–Newton, velocity projection)."""
    L, Y, Q, R, piv, htau, T, Q2, R2, piv2, x1, x2, z1, z2, info = ws
    n = L.shape[0]
    if r == 0:
        return
    w = np.empty(r)
    gt_into(R, piv, Q2, R2, piv2, z1, z2, r, rhs, w)
    q_times(Q, r, w, x1)
    lower_t_solve(L, x1)
    for i in range(n):
        x[i] -= x1[i]


@kernel
def projector_factors(ws, r, U, V):
    """``U = L Q_r`` and ``V = L^{-T} Q_r`` (n, r), so ``P_w = I - U V^T`` and ``P_T = I - V U^T``."""
    L, Y, Q, R, piv, htau, T, Q2, R2, piv2, x1, x2, z1, z2, info = ws
    n = L.shape[0]
    for c in range(r):
        projector_column(L, Y, htau, r, c, x1, x2)
        for i in range(n):
            U[i, c] = x2[i]
            V[i, c] = x1[i]


@kernel(inline="always")
def projector_column(L, Y, htau, r, c, x1, x2):
    """Column ``c < r`` of both projector factors: ``x2 <- L q_c`` and ``x1 <- L^{-T} q_c``, with
    ``q_c`` the ``c``-th column of ``Q_r`` applied from the reflectors in ``Y`` and ``htau``
    (whether or not ``Q`` was formed)."""
    n = L.shape[0]
    for i in range(n):
        x1[i] = 1.0 if i == c else 0.0
    reflect(Y, htau, r, x1, False)
    for i in range(n):  # x2 = L x1 (lower triangular)
        s = 0.0
        for p in range(i + 1):
            s += L[i, p] * x1[p]
        x2[i] = s
    lower_t_solve(L, x1)


@kernel(inline="always")
def force_projection_into(L, Y, htau, r, x1, x2, Pw):
    """``P_w = I - (L Q_r)(L^{-T} Q_r)^T`` (n, n) from the factors in explicit arrays, one rank-one
    update per column of ``Q_r`` (no allocation; ``x1``, ``x2`` (n,) scratch)."""
    n = Pw.shape[0]
    for i in range(n):
        for j in range(n):
            Pw[i, j] = 1.0 if i == j else 0.0
    for c in range(r):
        projector_column(L, Y, htau, r, c, x1, x2)
        for i in range(n):
            u = x2[i]
            for j in range(n):
                Pw[i, j] -= u * x1[j]


@kernel
def cho_solve_batch(Ls, B, out):
    """``out[s] = (L_s L_s^T)^{-1} B[s]`` for a batch of factors (S, n, n) and right-hand sides
    (S, n, p)."""
    S, n, p = B.shape
    x = np.empty(n)
    for s in range(S):
        for c in range(p):
            for i in range(n):
                x[i] = B[s, i, c]
            lower_solve(Ls[s], x)
            lower_t_solve(Ls[s], x)
            for i in range(n):
                out[s, i, c] = x[i]


@kernel
def cholesky_batch(Ms, Ls, status):
    """Cholesky factors of a batch (S, n, n); ``status[s]`` is OK, NOT_SYMMETRIC or NOT_SPD."""
    for s in range(Ms.shape[0]):
        if not symmetric_enough(Ms[s]):
            status[s] = NOT_SYMMETRIC
        elif not cholesky(Ms[s], Ls[s]):
            status[s] = NOT_SPD
        else:
            status[s] = OK


_POOLS: dict[int, ThreadPoolExecutor] = {}  # by size; never shut down (a thread may be submitting)
_POOL_LOCK = threading.Lock()
if hasattr(os, "register_at_fork"):  # a forked child has the pools but not their threads
    os.register_at_fork(after_in_child=_POOLS.clear)


def batch_threads() -> int:
    """Threads a batch kernel uses: ``CONMECH_NUM_THREADS``, else the CPUs this process may run on.

    Raises
    ------
    ValueError
        If ``CONMECH_NUM_THREADS`` is not a positive integer.
    """
    env = os.environ.get("CONMECH_NUM_THREADS")
    if env:
        try:
            n = int(env)
        except ValueError:
            n = 0
        if n < 1:
            raise ValueError(f"CONMECH_NUM_THREADS must be a positive integer, got {env!r}")
        return n
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def split_batch(B: int, call: Callable[[int, int], None], *, min_chunk: int = 2048) -> None:
    """Run ``call(start, stop)`` over ``[0, B)``: in one piece for a small batch or one thread,
    else in contiguous pieces on a thread pool.

    Parameters
    ----------
    B : int
        The batch size.
    call : callable
        ``call(start, stop)`` runs a batch kernel compiled with ``nogil=True`` on views
        ``x[start:stop]`` of its arrays. Each state is independent, so the result does not depend
        on the split.
    min_chunk : int
        The smallest piece worth a thread; at most :func:`batch_threads` pieces. Under the
        ``"python"`` backend it is one piece (Python holds the GIL).
    """
    nt = min(batch_threads(), B // min_chunk) if backend() == "numba" else 1
    if nt <= 1:
        call(0, B)
        return
    with _POOL_LOCK:
        pool = _POOLS.get(nt)
        if pool is None:
            pool = _POOLS[nt] = ThreadPoolExecutor(max_workers=nt, thread_name_prefix=f"conmech-batch{nt}")
    cuts = [B * i // nt for i in range(nt + 1)]
    futures = [pool.submit(call, a, z) for a, z in zip(cuts[:-1], cuts[1:])]
    for f in futures:
        f.result()


def flatten_batch(x: np.ndarray, trailing: int, batch: tuple) -> np.ndarray:
    """``x`` broadcast to ``batch`` and reshaped to ``(S, *trailing_shape)``, C-contiguous."""
    tail = x.shape[x.ndim - trailing:]
    size = int(np.prod(batch, dtype=np.int64))
    return np.ascontiguousarray(np.broadcast_to(x, batch + tail).reshape((size,) + tail))


def cholesky_spd(M: np.ndarray, name: str = "M") -> np.ndarray:
    """Lower Cholesky factor of a (batch of) symmetric positive-definite matrices.

    Parameters
    ----------
    M : ndarray (..., n, n)
        Validated (finite, square).
    name : str
        Argument name for the error.

    Raises
    ------
    NotSPDError
        If ``M`` is not symmetric to a relative 1e-10, or not positive definite; the
        message names the argument and its smallest eigenvalue.
    """
    M = np.asarray(M, float)
    batch = M.shape[:-2]
    Ms = flatten_batch(M, 2, batch)
    Ls = np.empty_like(Ms)
    st = np.empty(Ms.shape[0], np.int64)
    cholesky_batch(Ms, Ls, st)
    bad = np.flatnonzero(st)
    if bad.size:
        i = int(bad[0])
        where = f"batch entry {np.unravel_index(i, batch)}: " if batch else ""
        raise_status(int(st[i]), M=Ms[i], name=name, where=where)
    return Ls.reshape(M.shape)


def cho_solve(L: np.ndarray, B: np.ndarray) -> np.ndarray:
    """Solve ``(L L^T) X = B`` for (a batch of) lower Cholesky factors ``L`` (..., n, n) and
    ``B`` (..., n, p), or ``B`` (n,) with a single ``L``."""
    B = np.asarray(B, float)
    if B.ndim == 1:
        return cho_solve(L, B[:, None])[:, 0]
    batch = np.broadcast_shapes(L.shape[:-2], B.shape[:-2])
    Ls, Bs = flatten_batch(L, 2, batch), flatten_batch(np.asarray(B, float), 2, batch)
    out = np.empty_like(Bs)
    cho_solve_batch(Ls, Bs, out)
    return out.reshape(batch + B.shape[-2:])


@kernel
def lu_solve(A, B):
    """Solve ``A X = B`` in place for small dense A (n, n) and B (n, m) by Gaussian elimination
    with partial pivoting: A is destroyed, B becomes X. Returns False when a pivot is exactly
    zero (singular A). For the few-by-few solves of the per-step kernels, where LAPACK's call
    overhead dominates."""
    n = A.shape[0]
    m = B.shape[1]
    for c in range(n):
        p = c
        big = abs(A[c, c])
        for r in range(c + 1, n):
            if abs(A[r, c]) > big:
                big = abs(A[r, c])
                p = r
        if big == 0.0:
            return False
        if p != c:
            for j in range(n):
                A[c, j], A[p, j] = A[p, j], A[c, j]
            for j in range(m):
                B[c, j], B[p, j] = B[p, j], B[c, j]
        inv = 1.0 / A[c, c]
        for r in range(c + 1, n):
            f = A[r, c] * inv
            if f != 0.0:
                for j in range(c + 1, n):
                    A[r, j] -= f * A[c, j]
                for j in range(m):
                    B[r, j] -= f * B[c, j]
    for c in range(n - 1, -1, -1):
        inv = 1.0 / A[c, c]
        for j in range(m):
            s = B[c, j]
            for r in range(c + 1, n):
                s -= A[c, r] * B[r, j]
            B[c, j] = s * inv
    return True


def batch_entry(batch: tuple, i: int) -> str:
    """``"batch entry 3: "`` (or a multi-index) for error messages; empty when unbatched."""
    if not batch:
        return ""
    if len(batch) == 1:
        return f"batch entry {i}: "
    return f"batch entry {tuple(int(j) for j in np.unravel_index(i, batch))}: "


def report_batch(status, ranks, Ms, As, batch, allow: bool, rcond: float, *, name: str = "M",
                 stacklevel: int = 4) -> int:
    """After a batch kernel: raise the descriptive error for the first failed entry, warn once
    (:class:`RankDeficiencyWarning`) for dependent rows under ``min_norm``; return the smallest rank."""
    k = As.shape[-2]
    bad = np.flatnonzero(status)
    if bad.size:
        i = int(bad[0])
        raise_status(int(status[i]), M=Ms[i], A=As[i], name=name, where=batch_entry(batch, i), rcond=rcond)
    r = int(ranks.min()) if ranks.size else k
    if allow and r < k:
        i = int(np.argmin(ranks))
        warn_dependent(As[i], Ms[i], stacklevel=stacklevel, rcond=rcond)
    return r


@kernel
def matvec_t_into(A, x, out):
    """``out = A^T x`` for ``A`` (k, n), ``x`` (k,), ``out`` (n,) (e.g. the constraint force
    ``A^T lam``), summed in row order."""
    k, n = A.shape
    for j in range(n):
        out[j] = 0.0
    for i in range(k):
        xi = x[i]
        for j in range(n):
            out[j] += A[i, j] * xi


@kernel
def norm2(x):
    """The Euclidean norm ``sqrt(sum x_i^2)`` of a vector, summed in order."""
    s = 0.0
    for i in range(x.shape[0]):
        s += x[i] * x[i]
    return np.sqrt(s)
