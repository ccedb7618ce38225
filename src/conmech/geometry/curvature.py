"""Riemannian reading of the constrained dynamics (Section II.C, SPEC §3).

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

from ..errors import ShapeError
from ..linalg import (
    ConstraintSolver,
    OnDependent,
    as_matrix,
    as_vector,
    cho_solve,
    cholesky_spd,
)

__all__ = ["second_fundamental_form", "levi_civita_split", "ConnectionSplit"]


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
    rank_tol: float | None = None,
    tangency_rtol: float = 1e-8,
) -> np.ndarray:
    """Second fundamental form ``S(v, v) = M^{-1} A^T Lambda (A M^{-1} C - b)`` (SPEC §3).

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
    L = cholesky_spd(M)
    if k == 0:
        return np.zeros(np.broadcast_shapes(M.shape[:-1], C.shape))
    solver = ConstraintSolver.build(L, A, on_dependent, rank_tol)
    Z = solver.WinvAT
    rhs = np.einsum("...nk,...n->...k", Z, C) - b
    return np.einsum("...nk,...k->...n", Z, solver.solve(rhs))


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
    M, C, A, qdd, *, on_dependent: OnDependent = "raise", rank_tol: float | None = None
) -> ConnectionSplit:
    """Split ``nabla_v v = qdd + M^{-1} C`` into induced part and second fundamental form.

    This is the "projection route" of eq. 12: ``nablabar_v v = P_T(qdd + M^{-1} C)`` and
    ``S(v, v) = (I - P_T)(qdd + M^{-1} C)``.

    Parameters
    ----------
    M : (..., n, n), C : (..., n), A : (..., k, n), qdd : (..., n)

    Returns
    -------
    ConnectionSplit
    """
    M, A, n, k = _prepare(M, A)
    C = as_vector(C, "C", n)
    qdd = as_vector(qdd, "qdd", n)
    L = cholesky_spd(M)
    nabla = qdd + cho_solve(L, C[..., None])[..., 0]
    if k == 0:
        return ConnectionSplit(nabla, nabla.copy(), np.zeros_like(nabla))
    solver = ConstraintSolver.build(L, A, on_dependent, rank_tol)
    normal = np.einsum(
        "...nk,...k->...n", solver.WinvAT, solver.solve(np.einsum("...kn,...n->...k", A, nabla))
    )
    return ConnectionSplit(nabla=nabla, induced=nabla - normal, curvature=normal)
