"""Constrained forward dynamics and the projected equations (Section II.B).

Euler–Lagrange with multipliers (eq. 3) ``M qdd + C + N = tau + A^T lam`` and the
differentiated constraint ``A qdd + b = 0`` give (eq. 4)::

    lam = Lambda (-b + A M^{-1} (C + N - tau)),    qdd = M^{-1} (tau - C - N + A^T lam)

with ``Lambda = (A M^{-1} A^T)^{-1}``. Here ``h = C + N``. With the factorization of
:mod:`conmech.linalg` (``M = L L^T``, ``L^{-1} A^T P = Q R``, ``Y^+ = G Q_r^T``) and
``y = L^{-1} (tau - h)``, ``z = -G^T b - Q_r^T y``::

    qdd = L^{-T} (y + Q_r z),        lam = G z

— no Gram matrix, no inverse; with dependent rows ``lam`` is the minimum-norm solution and
``qdd``, ``A^T lam`` are unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..compile import kernel
from ..errors import NonFiniteError, ShapeError
from ..geometry.projections import projections
from ..linalg import (
    NON_FINITE,
    OK,
    RANK_DEFICIENT,
    OnDependent,
    all_finite,
    apply_g,
    as_matrix,
    as_square,
    as_vector,
    batch_entry,
    broadcast_batch,
    check_on_dependent,
    check_rcond,
    factor_into,
    factor_rows,
    flatten_batch,
    force_projection_into,
    g_into,
    gt_into,
    lower_solve,
    lower_t_solve,
    matvec_t_into,
    qt_times,
    raise_status,
    reflect,
    report_batch,
    split_batch,
    warn_dependent,
    workspace,
)

__all__ = [
    "batched_constrained_dynamics",
    "BatchedDynamics",
    "ConstrainedDynamics",
    "constrained_dynamics",
    "ForceCoordinates",
    "constraint_force_coordinates",
    "row_force_scale",
    "newtons_from_lambda",
    "lambda_from_newtons",
    "ProjectedResiduals",
    "projected_residuals",
    "constrained_accel",
    "force_coordinates_kernel",
]


def _mv(A, x):
    return np.einsum("...ij,...j->...i", A, x)


def _mtv(A, x):
    return np.einsum("...ji,...j->...i", A, x)


# ---------------------------------------------------------------------------------------------
# kernels
# ---------------------------------------------------------------------------------------------
@kernel
def constrained_accel(M, h, A, b, tau, rcond, allow_dependent, ws, qdd, lam):
    """Eq. 4 for one state: fills ``qdd`` (n,) and ``lam`` (k,); returns a status code
    (:data:`conmech.linalg.OK`, ``NOT_SPD``, ``NOT_SYMMETRIC``, ``RANK_DEFICIENT`` when rows are
    dependent and ``allow_dependent`` is False, ``NON_FINITE``); the rank is left in ``ws[-1][0]``.
    (A call of :func:`accel_into`, which loops over a batch inline.)"""
    L, Y, Q, R, piv, htau, T, Q2, R2, piv2, x1, x2, z1, z2, info = ws
    return accel_into(M, h, A, b, tau, rcond, allow_dependent, L, Y, Q, R, piv, htau, T, Q2, R2, piv2, x1, x2, z1,
                      z2, info, qdd, lam)


@kernel(inline="always")
def accel_into(M, h, A, b, tau, rcond, allow_dependent, L, Y, Q, R, piv, htau, T, Q2, R2, piv2, x1, x2, z1, z2,
               info, qdd, lam):
    """:func:`constrained_accel` on the unpacked workspace (inlined where it is called; no
    allocation: ``T`` is free once the factorization is done and holds ``z``, ``x2`` ``Q_r^T y``;
    ``Q`` is applied from its reflectors, not formed)."""
    n = M.shape[0]
    k = A.shape[0]
    r = factor_into(M, A, rcond, False, L, Y, Q, R, piv, htau, T, Q2, R2, piv2, z1, info)
    if r < 0:
        for i in range(n):
            qdd[i] = np.nan
        return -r
    if r < k and not allow_dependent:
        return RANK_DEFICIENT
    y = x1
    for i in range(n):
        y[i] = tau[i] - h[i]
    lower_solve(L, y)
    z = T[0, :r] if k > 0 else x1[:0]  # (r <= k: a row of the free T)
    gt_into(R, piv, Q2, R2, piv2, z1, z2, r, b, z)
    for i in range(n):
        x2[i] = y[i]
    reflect(Y, htau, r, x2, True)  # x2[:r] = Q_r^T y
    for j in range(r):
        z[j] = -z[j] - x2[j]
    for i in range(n):
        qdd[i] = z[i] if i < r else 0.0
    reflect(Y, htau, r, qdd, False)  # qdd = Q_r (-G^T b - Q_r^T y)
    for i in range(n):
        qdd[i] += y[i]
    lower_t_solve(L, qdd)
    for i in range(k):
        lam[i] = 0.0
    if r > 0:
        g_into(R, piv, Q2, R2, piv2, z1, z2, r, z, lam)
    for i in range(n):
        if not np.isfinite(qdd[i]):
            return NON_FINITE
    return OK


@kernel
def constrained_accel_one(M, h, A, b, tau, rcond, allow_dependent, qdd, lam, fc):
    """One state, checked: returns ``(status, rank)``; status -1 when an input is not finite
    (the caller names it), else that of :func:`constrained_accel`; ``fc = A^T lam``."""
    n = M.shape[0]
    k = A.shape[0]
    if not (all_finite(M) and all_finite(h) and all_finite(A) and all_finite(b) and all_finite(tau)):
        for i in range(n):
            qdd[i] = np.nan
        for i in range(k):
            lam[i] = np.nan
        return -1, 0
    ws = workspace(n, k)
    st = constrained_accel(M, h, A, b, tau, rcond, allow_dependent, ws, qdd, lam)
    matvec_t_into(A, lam, fc)
    return st, ws[14][0]


@kernel(nogil=True)
def constrained_accel_batch(M, h, A, b, tau, rcond, allow_dependent, want_pw, qdd, lam, Pw, status, ranks):
    """:func:`constrained_accel` (and ``P_w`` when ``want_pw``) over a batch (B, ...), one workspace."""
    B, n, _ = M.shape
    k = A.shape[1]
    ws = workspace(n, k)
    L, Y, Q, R, piv, htau, T, Q2, R2, piv2, x1, x2, z1, z2, info = ws
    for s in range(B):
        st = accel_into(M[s], h[s], A[s], b[s], tau[s], rcond, allow_dependent, L, Y, Q, R, piv, htau, T, Q2, R2,
                        piv2, x1, x2, z1, z2, info, qdd[s], lam[s])
        r = info[0]
        status[s] = st
        ranks[s] = r
        if st == OK and want_pw:
            force_projection_into(L, Y, htau, r, x1, x2, Pw[s])


@kernel
def force_coordinates_kernel(A, f, rcond, ws, lam):
    """``lam = (A A^T)^+ A f`` (the least-squares coordinates of ``f`` in ``range A^T``); returns
    the rank of ``A``."""
    L, Y, Q, R, piv, htau, T, Q2, R2, piv2, x1, x2, z1, z2, info = ws
    k = A.shape[0]
    r = factor_rows(A, rcond, ws)
    c = np.empty(r)
    qt_times(Q, r, f, c)
    for i in range(k):
        lam[i] = 0.0
    if r > 0:
        apply_g(ws, r, c, lam)
    return r


@kernel(nogil=True)
def force_coordinates_batch(A, f, rcond, lam, ranks):
    """:func:`force_coordinates_kernel` over a batch (B, k, n), (B, n)."""
    B, k, n = A.shape
    ws = workspace(n, k)
    for s in range(B):
        ranks[s] = force_coordinates_kernel(A[s], f[s], rcond, ws, lam[s])


# ---------------------------------------------------------------------------------------------
# public, validated functions
# ---------------------------------------------------------------------------------------------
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
        Row rank of ``A`` (the smallest over a batch).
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
    rcond: float | None = None,
) -> ConstrainedDynamics:
    """Constrained forward dynamics (eq. 4).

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
        Dependent rows: raise :class:`~conmech.errors.RankDeficientError` naming them, or warn
        once (:class:`~conmech.errors.RankDeficiencyWarning`) and return the minimum-norm
        ``lam`` (the constraint force ``A^T lam`` and ``qdd`` are then still unique).
    rcond : float, optional
        Rank tolerance relative to the largest pivot of the QR of ``L^{-1} A^T``; default
        ``10 max(n, k) eps``.

    Returns
    -------
    ConstrainedDynamics

    Raises
    ------
    ShapeError, NonFiniteError, NotSPDError, RankDeficientError

    Notes
    -----
    One Cholesky factorization ``M = L L^T``, one triangular solve for ``Y = L^{-1} A^T``, one
    column-pivoted QR of ``Y`` (see the module notes); leading batch dimensions broadcast.

    Examples
    --------
    A unit point mass in the plane held on the x axis (``A = [0, 1]``) under gravity: the
    constraint carries the weight, the mass does not fall.

    >>> import numpy as np, conmech as cm
    >>> r = cm.constrained_dynamics(np.eye(2), [0.0, 9.81], [[0.0, 1.0]], [0.0], [1.0, 0.0])
    >>> r.qdd.round(12).tolist(), r.lam.round(12).tolist(), r.rank
    ([1.0, 0.0], [9.81], 1)
    """
    allow = check_on_dependent(on_dependent)
    single = _single_state(M, h, A, b, tau)
    if single is not None:  # one state: shapes checked here, finiteness in the kernel
        M, h, A, b, tau = single
        n, k = M.shape[0], A.shape[0]
        rc = check_rcond(rcond, n, k)
        qdd, lam, fc = np.empty(n), np.empty(k), np.empty(n)
        st, r = constrained_accel_one(M, h, A, b, tau, rc, allow, qdd, lam, fc)
        if st == 0 and (r == k or not allow):
            return ConstrainedDynamics(qdd=qdd, lam=lam, constraint_force=fc, rank=int(r))
        if st != -1:  # the descriptive error, or the dependent-rows warning
            r = report_batch(np.array([st]), np.array([r]), M[None], A[None], (), allow, rc)
            return ConstrainedDynamics(qdd=qdd, lam=lam, constraint_force=fc, rank=r)
    M = as_square(M, "M")
    n = M.shape[-1]
    A = as_matrix(A, "A", cols=n)
    k = A.shape[-2]
    h = as_vector(h, "h", n)
    b = as_vector(b, "b", k)
    tau = as_vector(tau, "tau", n)
    rc = check_rcond(rcond, n, k)
    batch = broadcast_batch(M=M.shape[:-2], A=A.shape[:-2], h=h.shape[:-1], b=b.shape[:-1], tau=tau.shape[:-1])
    Ms, As = flatten_batch(M, 2, batch), flatten_batch(A, 2, batch)
    hs, bs, ts = flatten_batch(h, 1, batch), flatten_batch(b, 1, batch), flatten_batch(tau, 1, batch)
    S = Ms.shape[0]
    qdd, lam = np.empty((S, n)), np.empty((S, k))
    status, ranks = np.empty(S, np.int64), np.empty(S, np.int64)
    no_pw = np.empty((1, n, n))
    split_batch(S, lambda a, z: constrained_accel_batch(Ms[a:z], hs[a:z], As[a:z], bs[a:z], ts[a:z], rc, allow, False,
                                                        qdd[a:z], lam[a:z], no_pw, status[a:z], ranks[a:z]))
    r = report_batch(status, ranks, Ms, As, batch, allow, rc)
    qdd, lam = qdd.reshape(batch + (n,)), lam.reshape(batch + (k,))
    return ConstrainedDynamics(qdd=qdd, lam=lam, constraint_force=_mtv(A, lam), rank=r)


def _single_state(M, h, A, b, tau):
    """The five arrays as C-contiguous floats when they describe exactly one state of
    consistent shapes; None otherwise (the general path validates and names the problem)."""
    try:
        M, h, A, b, tau = (np.ascontiguousarray(x, dtype=float) for x in (M, h, A, b, tau))
    except (TypeError, ValueError):
        return None
    if M.ndim != 2 or A.ndim != 2 or h.ndim != 1 or b.ndim != 1 or tau.ndim != 1:
        return None
    n = M.shape[0]
    if M.shape[1] != n or A.shape[1] != n or h.shape[0] != n or tau.shape[0] != n or b.shape[0] != A.shape[0]:
        return None
    return M, h, A, b, tau


@dataclass(frozen=True)
class BatchedDynamics:
    """Result of :func:`batched_constrained_dynamics`.

    Attributes
    ----------
    qdd : ndarray (B, n)
    lam : ndarray (B, k)
    Pw : ndarray (B, n, n) or None
        ``P_w`` at each state, when asked for.
    rank : int
        Smallest row rank over the batch.
    """

    qdd: np.ndarray
    lam: np.ndarray
    Pw: np.ndarray | None
    rank: int


def batched_constrained_dynamics(M, h, A, b, tau, *, with_projections: bool = True,
                                 on_dependent: OnDependent = "raise", rcond: float | None = None) -> BatchedDynamics:
    """Constrained dynamics (eq. 4) and ``P_w`` for a batch of states in one compiled loop.

    Parameters
    ----------
    M : (B, n, n), h : (B, n), A : (B, k, n), b : (B, k), tau : (B, n)
        One batch dimension; validated once (shapes, finiteness), symmetry and definiteness
        of each ``M`` in the loop.
    with_projections : bool
        Also return ``P_w = I - A^T Lambda A M^{-1}`` (B, n, n).
    on_dependent, rcond
        As in :func:`constrained_dynamics`.

    Returns
    -------
    BatchedDynamics
    """
    M = np.ascontiguousarray(as_square(M, "M"))
    if M.ndim != 3:
        raise ShapeError(f"M must have shape (B, n, n), got {M.shape}")
    B, n = M.shape[0], M.shape[-1]
    A = np.ascontiguousarray(as_matrix(A, "A", cols=n))
    k = A.shape[-2]
    if A.shape != (B, k, n):
        raise ShapeError(f"A must have shape ({B}, k, {n}), got {A.shape}")
    try:
        h, b, tau = (np.ascontiguousarray(as_vector(x, nm, sz)) for x, nm, sz in ((h, "h", n), (b, "b", k),
                                                                                   (tau, "tau", n)))
    except NonFiniteError as exc:
        if len(exc.index) == 2:
            raise NonFiniteError(f"batch entry {exc.index[0]}: {exc}", name=exc.name, index=exc.index) from None
        raise
    for name, arr, shape in (("h", h, (B, n)), ("b", b, (B, k)), ("tau", tau, (B, n))):
        if arr.shape != shape:
            raise ShapeError(f"{name} must have shape {shape}, got {arr.shape}")
    allow = check_on_dependent(on_dependent)
    rc = check_rcond(rcond, n, k)
    qdd, lam = np.empty((B, n)), np.empty((B, k))
    Pw = np.empty((B, n, n)) if with_projections else np.empty((1, n, n))
    status, ranks = np.empty(B, np.int64), np.empty(B, np.int64)
    want = bool(with_projections)
    split_batch(B, lambda a, z: constrained_accel_batch(M[a:z], h[a:z], A[a:z], b[a:z], tau[a:z], rc, allow, want,
                                                        qdd[a:z], lam[a:z], Pw[a:z] if want else Pw, status[a:z],
                                                        ranks[a:z]))
    r = report_batch(status, ranks, M, A, (B,), allow, rc)
    return BatchedDynamics(qdd=qdd, lam=lam, Pw=Pw if with_projections else None, rank=r)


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
    rank : int
        Row rank of ``A``.
    """

    lam: np.ndarray
    force: np.ndarray
    residual: np.ndarray
    rank: int


def constraint_force_coordinates(
    A, f, *, on_dependent: OnDependent = "raise", rcond: float | None = None
) -> ForceCoordinates:
    """Multipliers of a sensed constraint force, ``lam = (A A^T)^{-1} A f`` (eq. 20's measured
    multipliers).

    Parameters
    ----------
    A : array_like (..., k, n)
        Constraint matrix.
    f : array_like (..., n)
        A sensed or desired generalized force.
    on_dependent : {"raise", "min_norm"}
        Dependent rows: raise, or warn and return the minimum-norm least-squares solution.
    rcond : float, optional
        Rank tolerance (see :func:`constrained_dynamics`).

    Returns
    -------
    ForceCoordinates

    Notes
    -----
    A column-pivoted QR of ``A^T`` (no normal equations): ``lam = G Q_r^T f``.
    """
    A = as_matrix(A, "A")
    k, n = A.shape[-2:]
    f = as_vector(f, "f", n)
    allow = check_on_dependent(on_dependent)
    rc = check_rcond(rcond, n, k)
    batch = broadcast_batch(A=A.shape[:-2], f=f.shape[:-1])
    As, fs = flatten_batch(A, 2, batch), flatten_batch(f, 1, batch)
    S = As.shape[0]
    lam, ranks = np.empty((S, k)), np.empty(S, np.int64)
    split_batch(S, lambda a, z: force_coordinates_batch(As[a:z], fs[a:z], rc, lam[a:z], ranks[a:z]))
    r = int(ranks.min()) if S else k
    if r < k:
        i = int(np.argmin(ranks))
        if not allow:
            raise_status(RANK_DEFICIENT, A=As[i], where=batch_entry(batch, i), rcond=rc)
        warn_dependent(As[i], rcond=rc)
    lam = lam.reshape(batch + (k,))
    force = _mtv(np.broadcast_to(A, batch + (k, n)), lam)
    return ForceCoordinates(lam=lam, force=force, residual=np.broadcast_to(f, batch + (n,)) - force, rank=r)


def row_force_scale(A, point_jacobian=None, *, tol: float = 1e-9) -> np.ndarray:
    """Newtons per unit multiplier of each constraint row: ``s_i = |c_i|`` with ``J_p^T c_i = a_i``.

    The constraint force of row ``i`` is ``a_i^T lam_i`` (``a_i`` the row of ``A``, eq. 3). When it
    acts at a point ``p(q)`` with Jacobian ``J_p = dp/dq``, it is the joint-space image of a force
    ``c_i lam_i`` at that point, ``J_p^T c_i = a_i``, so a multiplier ``lam_i`` is
    ``|c_i| |lam_i|`` newtons. Without ``point_jacobian`` the coordinates are taken to be the
    point's Cartesian coordinates (``J_p = I``: ``s_i = |a_i|``), as for a point mass or the
    Cartesian robot of the paper's Example 2. Rows written as signed distances
    (``PointOnSurface``, ``FlatToolOnSphere``) have ``s_i = 1``: ``lam`` is in newtons.

    Parameters
    ----------
    A : array_like (k, n)
        Constraint rows at the configuration.
    point_jacobian : array_like (d, n), optional
        ``J_p`` of the point where the rows act (``d = 3`` in space, 2 in the plane).
    tol : float
        Largest relative residual of ``J_p^T c_i = a_i`` accepted (a row that does not act on the
        point has no force there).

    Returns
    -------
    ndarray (k,)
        ``s_i`` [N per unit of ``lam_i``].

    Raises
    ------
    ValueError
        If a row is zero or is not the image of a force at the point.
    """
    A = as_matrix(A, "A")
    if A.ndim != 2:
        raise ShapeError(f"A must be one (k, n) matrix, got shape {A.shape}")
    k, n = A.shape
    if point_jacobian is None:
        C = A
    else:
        Jp = as_matrix(point_jacobian, "point_jacobian", cols=n)
        if Jp.ndim != 2:
            raise ShapeError(f"point_jacobian must be one (d, {n}) matrix, got shape {Jp.shape}")
        C = np.linalg.lstsq(Jp.T, A.T, rcond=None)[0].T  # (k, d), SVD-based least squares
        res = np.linalg.norm(C @ Jp - A, axis=1)
        bad = np.flatnonzero(res > tol * np.maximum(np.linalg.norm(A, axis=1), 1e-300))
        if bad.size:
            raise ValueError(f"constraint row {int(bad[0])} is not a force at the point (residual "
                             f"{res[bad[0]]:.3g} of J_p^T c = a_i): give the Jacobian of the point where it acts")
    s = np.linalg.norm(C, axis=1)
    if np.any(s == 0):
        raise ValueError(f"constraint row {int(np.argmin(s))} of A is zero: it has no force direction")
    return s


def newtons_from_lambda(A, lam, point_jacobian=None) -> np.ndarray:
    """The force of each row in newtons, ``f_i = s_i lam_i`` (:func:`row_force_scale`).

    Parameters
    ----------
    A : array_like (k, n)
        Constraint rows at the configuration.
    lam : array_like (k,) or (N, k)
        Multipliers (N samples at the one configuration of ``A``).
    point_jacobian : array_like (d, n), optional
        ``J_p`` of the point where the rows act (default: the coordinates are the point's).

    Returns
    -------
    ndarray, the shape of ``lam``
        Forces [N].

    Examples
    --------
    A point mass on the paraboloid ``z = (x^2 + y^2)/2`` at ``(0.3, 0.4)``: the row is
    ``(-x, -y, 1)``, of norm ``sqrt(1.25)``.

    >>> import numpy as np, conmech as cm
    >>> A = np.array([[-0.3, -0.4, 1.0]])
    >>> print(np.round(cm.newtons_from_lambda(A, [2.0]), 4))
    [2.2361]
    """
    return np.asarray(lam, float) * row_force_scale(A, point_jacobian)


def lambda_from_newtons(A, newtons, point_jacobian=None) -> np.ndarray:
    """The multipliers that press with ``newtons`` along each row, ``lam_i = f_i / s_i``
    (:func:`row_force_scale`), at the configuration of ``A``.

    Parameters
    ----------
    A : array_like (k, n)
        Constraint rows at the configuration.
    newtons : array_like (k,) or (N, k)
        Desired forces [N].
    point_jacobian : array_like (d, n), optional
        ``J_p`` of the point where the rows act (default: the coordinates are the point's).

    Returns
    -------
    ndarray, the shape of ``newtons``
        Multipliers ``lam``.

    Examples
    --------
    >>> import numpy as np, conmech as cm
    >>> A = np.array([[-0.3, -0.4, 1.0]])
    >>> print(np.round(cm.lambda_from_newtons(A, [15.0]), 4))
    [13.4164]
    """
    return np.asarray(newtons, float) / row_force_scale(A, point_jacobian)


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
    on_dependent : {"raise", "min_norm"}
        Dependent rows of ``A`` in the projections: raise, or warn and use the pseudo-inverse.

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


