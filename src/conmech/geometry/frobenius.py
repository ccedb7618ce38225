"""Constraint classification by the Frobenius test (Section I: holonomic iff ``ker A`` is involutive).

The distribution ``Delta_q = ker A(q)`` is integrable (the constraint holonomic) iff it is
involutive: ``A [X, Y] = 0`` for all vector fields X, Y in Delta. For X, Y in ker A,
differentiating ``A Y = 0`` along X gives the basis-free form used here::

    (A [X, Y])_i = sum_{l, j} (dA_ij/dq_l - dA_il/dq_j) Y_l X_j = -(d omega_i)(X, Y)

with ``omega_i`` the i-th row of A as a one-form. So Delta is involutive at q iff the
antisymmetrized derivative ``Omega_i = T_i - T_i^T`` (``T_i[l, j] = dA_ij/dq_l``) vanishes
on ``ker A(q) x ker A(q)`` for every row i. The test evaluates it at sample points (generic
random ones by default), with the derivative of A exact for symbolic systems and by
central differences otherwise.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..errors import ShapeError

__all__ = ["FrobeniusResult", "frobenius_test", "curvature_forms"]


@dataclass(frozen=True)
class FrobeniusResult:
    """Outcome of :func:`frobenius_test`.

    Attributes
    ----------
    involutive : bool
        True when the defect is at round-off at every sample point (holonomic).
    max_defect : float
        ``max_i max |N^T Omega_i N|`` over the points, relative to ``|A| |dA|`` scale.
    defects : ndarray (points, k)
        Per point and row.
    points : ndarray (points, n)
        The sample configurations.
    tol : float
        Threshold used.
    """

    involutive: bool
    max_defect: float
    defects: np.ndarray
    points: np.ndarray
    tol: float

    @property
    def kind(self) -> str:
        return "holonomic" if self.involutive else "nonholonomic"


def curvature_forms(dA: np.ndarray) -> np.ndarray:
    """``Omega[i, l, j] = dA[i, j, l] - dA[i, l, j]`` from ``dA[i, j, l] = dA_ij / dq_l``."""
    T = np.swapaxes(dA, 1, 2)  # T[i, l, j] = dA_ij/dq_l
    return T - np.swapaxes(T, 1, 2)


def _fd_jacobian_of_A(A_fun, q, h):
    cols = [(np.asarray(A_fun(q + h * e), float) - np.asarray(A_fun(q - h * e), float)) / (2 * h)
            for e in np.eye(q.shape[0])]
    return np.stack(cols, axis=-1)  # (k, n, n): [i, j, l]


def frobenius_test(
    A_fun: Callable[[np.ndarray], np.ndarray],
    points,
    dA_fun: Callable[[np.ndarray], np.ndarray] | None = None,
    *,
    tol: float | None = None,
    fd_step: float = 1e-6,
) -> FrobeniusResult:
    """Decide whether ``ker A(q)`` is involutive at the sample ``points``.

    Parameters
    ----------
    A_fun : callable q -> (k, n)
        Constraint rows.
    points : array_like (p, n)
        Configurations at which to test (generic points: a defect that vanishes at
        random points of an analytic system vanishes identically, with probability 1).
    dA_fun : callable q -> (k, n, n), optional
        Exact derivative ``dA[i, j, l] = dA_ij/dq_l``; central differences otherwise.
    tol : float, optional
        Relative defect above which the distribution is declared non-involutive;
        default 1e-9 with exact derivatives, 1e-6 with finite differences.
    """
    pts = np.atleast_2d(np.asarray(points, float))
    tol = tol if tol is not None else (1e-9 if dA_fun is not None else 1e-6)
    defects = []
    for q in pts:
        A = np.asarray(A_fun(q), float)
        if A.ndim != 2 or A.shape[1] != q.shape[0]:
            raise ShapeError(f"A(q) must be (k, {q.shape[0]}), got {A.shape}")
        k, n = A.shape
        dA = np.asarray(dA_fun(q), float) if dA_fun is not None else _fd_jacobian_of_A(A_fun, q, fd_step)
        if dA.shape != (k, n, n):
            raise ShapeError(f"dA(q) must be ({k}, {n}, {n}), got {dA.shape}")
        _, s, Vh = np.linalg.svd(A)
        r = int(np.sum(s > max(k, n) * np.finfo(float).eps * (s[0] if s.size else 1)))
        N = Vh[r:].T  # orthonormal basis of ker A
        Om = curvature_forms(dA)
        scale = max(1.0, float(np.abs(dA).max())) * max(1.0, float(np.abs(A).max()))
        d = np.array([np.abs(N.T @ Om[i] @ N).max(initial=0.0) for i in range(k)]) / scale
        defects.append(d)
    D = np.array(defects)
    mx = float(D.max(initial=0.0))
    return FrobeniusResult(involutive=mx <= tol, max_defect=mx, defects=D, points=pts, tol=tol)
