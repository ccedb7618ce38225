"""Constrained forward dynamics and the projected equations (Section II.B, SPEC §3).

Euler–Lagrange with multipliers (eq. 3) ``M qdd + C + N = tau + A^T lam`` and the
differentiated constraint ``A qdd + b = 0`` give (eq. 4)::

    lam = Lambda (-b + A M^{-1} (C + N - tau)),    qdd = M^{-1} (tau - C - N + A^T lam)

with ``Lambda = (A M^{-1} A^T)^{-1}``. Here ``h = C + N``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from ..errors import NonFiniteError, NotSPDError, RankDeficientError, ShapeError
from ..geometry.projections import projections
from ..linalg import (
    ConstraintSolver,
    OnDependent,
    as_matrix,
    as_vector,
    cho_solve,
    cholesky_spd,
    constraint_rank,
)

__all__ = [
    "batched_constrained_dynamics",
    "ConstrainedDynamics",
    "constrained_dynamics",
    "ForceCoordinates",
    "constraint_force_coordinates",
    "ProjectedResiduals",
    "projected_residuals",
]


def _mv(A, x):
    return np.einsum("...ij,...j->...i", A, x)


def _mtv(A, x):
    return np.einsum("...ji,...j->...i", A, x)


@dataclass(frozen=True)
class ConstrainedDynamics:
    """Result of :func:`constrained_dynamics`.

    Attributes
    ----------
    qdd : ndarray (..., n)
        Accelerations.
    lam : ndarray (..., k)
        Lagrange multipliers (minimum-norm when rows of ``A`` are dependent).
    constraint_force : ndarray (..., n)
        ``f_c = A^T lam``.
    rank : int
        Row rank of ``A``.
    """

    qdd: np.ndarray
    lam: np.ndarray
    constraint_force: np.ndarray
    rank: int


def constrained_dynamics(
    M,
    h,
    A,
    b,
    tau,
    *,
    on_dependent: OnDependent = "raise",
    rank_tol: float | None = None,
) -> ConstrainedDynamics:
    """Constrained forward dynamics (eq. 4) by Cholesky solves.

    Parameters
    ----------
    M : array_like (..., n, n)
        Mass matrix, SPD.
    h : array_like (..., n)
        ``h = C + N``, Coriolis/centrifugal plus gravity.
    A : array_like (..., k, n)
        Constraint matrix.
    b : array_like (..., k)
        Constraint bias ``b = Adot qdot`` so that ``A qdd + b = 0``.
    tau : array_like (..., n)
        Applied generalized force.
    on_dependent : {"raise", "min_norm"}
        Dependent rows: raise, or warn and return the minimum-norm ``lam`` (the
        constraint force ``A^T lam`` and ``qdd`` are then still unique).

    Returns
    -------
    ConstrainedDynamics

    Raises
    ------
    ShapeError, NonFiniteError, NotSPDError, RankDeficientError

    Notes
    -----
    One Cholesky factorization ``M = L L^T``, one triangular solve with ``k + 1``
    right-hand sides, one Cholesky of ``G = A M^{-1} A^T = Y^T Y`` (``Y = L^{-1} A^T``).
    """
    M = as_matrix(M, "M")
    n = M.shape[-1]
    if M.shape[-2] != n:
        raise ShapeError(f"M must be square: expected (..., n, n), got {M.shape}")
    A = as_matrix(A, "A", cols=n)
    k = A.shape[-2]
    h = as_vector(h, "h", n)
    b = as_vector(b, "b", k)
    tau = as_vector(tau, "tau", n)
    L = cholesky_spd(M)
    rhs = tau - h
    batch = np.broadcast_shapes(M.shape[:-2], A.shape[:-2], h.shape[:-1], b.shape[:-1], tau.shape[:-1])
    if batch:
        rhs = np.broadcast_to(rhs, batch + (n,))
        L = np.broadcast_to(L, batch + (n, n))
        A = np.broadcast_to(A, batch + (k, n))
    qdd_free = cho_solve(L, rhs[..., None])[..., 0]
    if k == 0:
        return ConstrainedDynamics(qdd_free, np.zeros(batch + (0,)), np.zeros(batch + (n,)), 0)
    solver = ConstraintSolver.build(L, A, on_dependent, rank_tol)
    r = solver.rank
    Z = solver.WinvAT
    lam = solver.solve(-b - _mtv(Z, rhs))
    qdd = qdd_free + _mv(Z, lam)
    return ConstrainedDynamics(qdd=qdd, lam=lam, constraint_force=_mtv(A, lam), rank=r)


@dataclass(frozen=True)
class ForceCoordinates:
    """Result of :func:`constraint_force_coordinates`.

    Attributes
    ----------
    lam : ndarray (..., k)
        ``lam = (A A^T)^{-1} A f`` — the least-squares coordinates of ``f`` in ``range A^T``.
    force : ndarray (..., n)
        ``A^T lam``, the part of ``f`` in ``range A^T``.
    residual : ndarray (..., n)
        ``f - A^T lam``, the part of ``f`` outside ``range A^T`` (Euclidean-orthogonal to it).
    """

    lam: np.ndarray
    force: np.ndarray
    residual: np.ndarray


def constraint_force_coordinates(
    A, f, *, on_dependent: OnDependent = "raise", rank_tol: float | None = None
) -> ForceCoordinates:
    """Multipliers of a sensed constraint force, ``lam = (A A^T)^{-1} A f`` (SPEC §4.1).

    Parameters
    ----------
    A : array_like (..., k, n)
        Constraint matrix.
    f : array_like (..., n)
        A sensed or desired generalized force.

    Returns
    -------
    ForceCoordinates

    Notes
    -----
    Solved by a QR factorization of ``A^T`` (no normal equations); with dependent rows
    and ``on_dependent="min_norm"`` the minimum-norm least-squares solution (SVD).
    """
    A = as_matrix(A, "A")
    k, n = A.shape[-2:]
    f = as_vector(f, "f", n)
    batch = np.broadcast_shapes(A.shape[:-2], f.shape[:-1])
    A = np.broadcast_to(A, batch + (k, n))
    f = np.broadcast_to(f, batch + (n,))
    if k == 0:
        return ForceCoordinates(np.zeros(batch + (0,)), np.zeros(batch + (n,)), f.copy())
    r = constraint_rank(A, on_dependent=on_dependent, rank_tol=rank_tol)
    AT = np.swapaxes(A, -1, -2)
    if r == k:
        Q, R = np.linalg.qr(AT)
        lam = sla.solve_triangular(R, _mtv(Q, f)[..., None], lower=False, check_finite=False)[..., 0]
    else:
        U, s, Vh = np.linalg.svd(AT, full_matrices=False)
        s_inv = np.zeros_like(s)
        s_inv[..., :r] = 1.0 / s[..., :r]
        lam = _mtv(Vh, s_inv * _mtv(U, f))
    force = _mtv(A, lam)
    return ForceCoordinates(lam=lam, force=force, residual=f - force)


@dataclass(frozen=True)
class ProjectedResiduals:
    """Residuals of the two projected equations (eqs. 6 and 8).

    Attributes
    ----------
    tangential : ndarray (..., n)
        ``P_w (M qdd + C + N - tau)`` (eq. 6).
    normal : ndarray (..., n)
        ``M (I - P_T)(qdd + M^{-1} C) - (I - P_w)(tau - N) - A^T lam`` (eq. 8).
    constraint : ndarray (..., k)
        ``A qdd + b`` when ``b`` is given, else empty.
    """

    tangential: np.ndarray
    normal: np.ndarray
    constraint: np.ndarray


def projected_residuals(
    M, C, N, A, tau, qdd, lam, b=None, *, on_dependent: OnDependent = "raise"
) -> ProjectedResiduals:
    """Residuals of the tangential (eq. 6) and normal (eq. 8) projected dynamics.

    Both vanish exactly for the solution of :func:`constrained_dynamics`; they are the
    check a user runs on a trajectory or on another library's output.

    Parameters
    ----------
    M : (..., n, n), C, N, tau, qdd : (..., n), A : (..., k, n), lam : (..., k),
    b : (..., k), optional

    Returns
    -------
    ProjectedResiduals

    Notes
    -----
    ``M (I - P_T) M^{-1} C = (I - P_w) C`` is used, so no ``M^{-1}`` is formed.
    """
    P = projections(M, A, on_dependent=on_dependent)
    M = np.asarray(M, float)
    n = M.shape[-1]
    k = P.Lam.shape[-1]
    C = as_vector(C, "C", n)
    N = as_vector(N, "N", n)
    tau = as_vector(tau, "tau", n)
    qdd = as_vector(qdd, "qdd", n)
    lam = as_vector(lam, "lam", k)
    A = np.asarray(A, float)
    tangential = _mv(P.Pw, _mv(M, qdd) + C + N - tau)
    Mqdd = _mv(M, qdd)
    normal = (Mqdd - _mv(M, _mv(P.PT, qdd))) + (C - _mv(P.Pw, C)) - ((tau - N) - _mv(P.Pw, tau - N)) - _mtv(A, lam)
    if b is None:
        con = np.zeros(np.shape(lam)[:-1] + (0,))
    else:
        con = _mv(A, qdd) + as_vector(b, "b", k)
    return ProjectedResiduals(tangential=tangential, normal=normal, constraint=con)


def batched_constrained_dynamics(M, h, A, b, tau, *, with_projections: bool = True):
    """Constrained dynamics (eq. 4) and ``P_w`` for a batch of states, compiled.

    Parameters
    ----------
    M : (B, n, n), h : (B, n), A : (B, k, n), b : (B, k), tau : (B, n)
        One batch dimension; validated (shapes, finiteness, symmetry of M).
    with_projections : bool
        Also return ``P_w`` (B, n, n).

    Returns
    -------
    qdd : (B, n), lam : (B, k), Pw : (B, n, n) or None

    Notes
    -----
    Uses the numba kernel :func:`conmech._jit.batched.batched_dynamics` (an
    allocation-free loop over the batch) when numba is available, and
    :func:`constrained_dynamics` / :func:`conmech.projections` otherwise; entries the kernel
    cannot certify (M not SPD, rows not certified independent) are recomputed by the
    validating path, which raises the descriptive error.
    """
    from .. import _jit
    from ..linalg import screen_threshold

    # shapes here; finiteness, symmetry and definiteness are checked per state in the kernel,
    # and a failing state is recomputed by the validating path (which names the problem)
    M = np.ascontiguousarray(M, dtype=float)
    if M.ndim != 3 or M.shape[-1] != M.shape[-2]:
        raise ShapeError(f"M must have shape (B, n, n), got {M.shape}")
    B, n = M.shape[0], M.shape[-1]
    A = np.ascontiguousarray(A, dtype=float)
    k = A.shape[-2] if A.ndim == 3 else -1
    if A.shape != (B, k, n):
        raise ShapeError(f"A must have shape ({B}, k, {n}), got {A.shape}")
    h, b, tau = (np.ascontiguousarray(x, dtype=float) for x in (h, b, tau))
    for name, arr, shape in (("h", h, (B, n)), ("b", b, (B, k)), ("tau", tau, (B, n))):
        if arr.shape != shape:
            raise ShapeError(f"{name} must have shape {shape}, got {arr.shape}")
    if not _jit.enabled() or k == 0:
        r = constrained_dynamics(M, h, A, b, tau)
        return r.qdd, r.lam, (projections(M, A).Pw if with_projections else None)
    from .._jit.batched import batched_dynamics

    qdd, lam = np.empty((B, n)), np.empty((B, k))
    Pw = np.empty((B, n, n)) if with_projections else np.empty((1, n, n))
    status = np.empty(B, dtype=np.int64)
    batched_dynamics(M, h, A, b, tau, screen_threshold(k, n), bool(with_projections), qdd, lam, Pw, status)
    for i in np.flatnonzero(status):  # not SPD, not symmetric or not certified: the validating path decides
        try:
            r = constrained_dynamics(M[i], h[i], A[i], b[i], tau[i])
            if with_projections:
                Pw[i] = projections(M[i], A[i]).Pw
        except RankDeficientError as exc:
            raise RankDeficientError(f"batch entry {i}: {exc}", rank=exc.rank, k=exc.k,
                                     dependent_rows=exc.dependent_rows) from None
        except NotSPDError as exc:
            raise NotSPDError(f"batch entry {i}: {exc}", name=exc.name, min_eigenvalue=exc.min_eigenvalue,
                              asymmetry=exc.asymmetry) from None
        except NonFiniteError as exc:
            raise NonFiniteError(f"batch entry {i}: {exc}", name=exc.name, index=(int(i),) + exc.index) from None
        qdd[i], lam[i] = r.qdd, r.lam
    return qdd, lam, (Pw if with_projections else None)
