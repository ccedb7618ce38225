"""numba kernels: small dense Cholesky solves, constrained dynamics, projections, and a
per-model RK4 plant step (same mathematics as the numpy/LAPACK reference paths).

Status codes: 0 ok, 1 M not positive definite, 2 full row rank not certified,
3 position projection did not converge, 4 non-finite state.
"""

from __future__ import annotations

import math

import numba
import numpy as np

OK, NOT_SPD, NOT_CERTIFIED, NO_CONVERGENCE, NON_FINITE = 0, 1, 2, 3, 4


@numba.njit(cache=True)
def chol(M, L):
    """Lower Cholesky factor of M into L; False if M is not positive definite."""
    n = M.shape[0]
    for j in range(n):
        s = M[j, j]
        for p in range(j):
            s -= L[j, p] * L[j, p]
        if not s > 0.0:
            return False
        d = math.sqrt(s)
        L[j, j] = d
        for i in range(j + 1, n):
            s = M[i, j]
            for p in range(j):
                s -= L[i, p] * L[j, p]
            L[i, j] = s / d
        for i in range(j):
            L[i, j] = 0.0
    return True


@numba.njit(cache=True)
def fwd(L, B):
    """In place: B <- L^{-1} B (B is n x r)."""
    n, r = B.shape
    for c in range(r):
        for i in range(n):
            s = B[i, c]
            for p in range(i):
                s -= L[i, p] * B[p, c]
            B[i, c] = s / L[i, i]


@numba.njit(cache=True)
def bwd(L, B):
    """In place: B <- L^{-T} B."""
    n, r = B.shape
    for c in range(r):
        for i in range(n - 1, -1, -1):
            s = B[i, c]
            for p in range(i + 1, n):
                s -= L[p, i] * B[p, c]
            B[i, c] = s / L[i, i]


@numba.njit(cache=True)
def minv_at(L, A, Z):
    """In place: ``Z <- M^-1 A[:r]^T`` for ``M = L L^T`` (Z is n x r, r <= rows of A)."""
    n, r = Z.shape
    for i in range(n):
        for j in range(r):
            Z[i, j] = A[j, i]
    fwd(L, Z)
    bwd(L, Z)


@numba.njit(cache=True)
def certified(Lg, screen):
    k = Lg.shape[0]
    dmin, dmax = np.inf, 0.0
    for i in range(k):
        d = abs(Lg[i, i])
        dmin = min(dmin, d)
        dmax = max(dmax, d)
    return dmin > screen * dmax


@numba.njit(cache=True)
def certified_solve(G, X, screen):
    """In place: ``X <- G^-1 X`` for SPD G (k, k) by Cholesky; False (X untouched) when the
    factor does not certify full rank (see :func:`conmech.linalg.screen_threshold`)."""
    Lg = np.empty(G.shape)
    if not chol(G, Lg) or not certified(Lg, screen):
        return False
    fwd(Lg, X)
    bwd(Lg, X)
    return True


@numba.njit(cache=True)
def metric_correction(L, A, r, x, screen):
    """In place: ``x <- x - M^-1 A^T (A M^-1 A^T)^-1 r`` (``M = L L^T``; A (k, n), r (k,)) — the
    M-metric least-change step onto ``A dx = r``; returns a status code."""
    n, k = L.shape[0], A.shape[0]
    Z = np.empty((n, k))
    minv_at(L, A, Z)
    y = r.copy().reshape(k, 1)
    if not certified_solve(A @ Z, y, screen):
        return NOT_CERTIFIED
    for i in range(n):
        s = 0.0
        for j in range(k):
            s += Z[i, j] * y[j, 0]
        x[i] -= s
    return OK


@numba.njit(cache=True)
def dynamics(M, h, A, b, tau, qdd, lam, screen):
    """Eq. 4 by Cholesky: fills qdd (n,) and lam (k,); returns a status code."""
    n = M.shape[0]
    k = A.shape[0]
    L = np.empty((n, n))
    if not chol(M, L):
        return NOT_SPD
    Y = np.empty((n, k + 1))
    for i in range(n):
        for j in range(k):
            Y[i, j] = A[j, i]
        Y[i, k] = tau[i] - h[i]
    fwd(L, Y)
    if k:
        G = np.empty((k, k))
        g = np.empty((k, 1))
        for i in range(k):
            s = 0.0
            for r in range(n):
                s -= Y[r, i] * Y[r, k]
            g[i, 0] = s - b[i]
            for j in range(i + 1):
                s = 0.0
                for r in range(n):
                    s += Y[r, i] * Y[r, j]
                G[i, j] = s
                G[j, i] = s
        if not certified_solve(G, g, screen):
            return NOT_CERTIFIED
        for i in range(k):
            lam[i] = g[i, 0]
    x = np.empty((n, 1))
    for i in range(n):
        s = Y[i, k]
        for j in range(k):
            s += Y[i, j] * lam[j]
        x[i, 0] = s
    bwd(L, x)
    for i in range(n):
        qdd[i] = x[i, 0]
    return OK


@numba.njit(cache=True)
def force_projection(M, A, Pw, screen):
    """P_w = I - A^T (A M^-1 A^T)^-1 A M^-1 into Pw; returns a status code."""
    n = M.shape[0]
    k = A.shape[0]
    L = np.empty((n, n))
    if not chol(M, L):
        return NOT_SPD
    Z = np.empty((n, k))
    minv_at(L, A, Z)
    X = Z.T.copy()
    if not certified_solve(A @ Z, X, screen):  # X = Lambda A M^-1
        return NOT_CERTIFIED
    for i in range(n):
        for j in range(n):
            s = 1.0 if i == j else 0.0
            for r in range(k):
                s -= A[r, i] * X[r, j]
            Pw[i, j] = s
    return OK


@numba.njit(cache=True)
def force_coordinates(A, f, lam, screen):
    """lam = (A A^T)^-1 A f; returns a status code."""
    k = A.shape[0]
    g = (A @ f).reshape(k, 1)
    if not certified_solve(A @ A.T, g, screen):
        return NOT_CERTIFIED
    for i in range(k):
        lam[i] = g[i, 0]
    return OK


@numba.njit(cache=True)
def hybrid_law(M, C, N, A, J, jd, a, mu, tau_pos, tau_force, Pw, screen):
    """The unified law's two parts: ``tau_P = M J a + P_w h1``, ``tau_F = (I - P_w) h1 + A^T mu``
    with ``h1 = M jd + C + N`` (``jd`` = Jdot phidot or Jdot u); returns a status code."""
    n = M.shape[0]
    st = force_projection(M, A, Pw, screen)
    if st != OK:
        return st
    Ja = J @ a
    h1 = M @ jd + C + N
    Pwh = Pw @ h1
    MJa = M @ Ja
    ATmu = A.T @ mu
    for i in range(n):
        tau_pos[i] = MJa[i] + Pwh[i]
        tau_force[i] = h1[i] - Pwh[i] + ATmu[i]
    return OK


@numba.njit(cache=True)
def flat_tool_rows(R, p, J, a, v, center, rho, A, b):
    """Row and bias of the flat tool tangent to a sphere on an arm (FlatToolOnSphere):
    ``A = A_b J``, ``b = A_b a + Adot_b V`` with ``A_b = [0, 0, -1, -d_y, d_x, 0]``,
    ``d = R^T (c - p)``, ``V = J v``; returns the residual ``H = d_z - rho``."""
    n = J.shape[1]
    e0, e1, e2 = center[0] - p[0], center[1] - p[1], center[2] - p[2]
    d0 = R[0, 0] * e0 + R[1, 0] * e1 + R[2, 0] * e2
    d1 = R[0, 1] * e0 + R[1, 1] * e1 + R[2, 1] * e2
    d2 = R[0, 2] * e0 + R[1, 2] * e1 + R[2, 2] * e2
    V = np.zeros(6)
    for i in range(6):
        s = 0.0
        for j in range(n):
            s += J[i, j] * v[j]
        V[i] = s
    for j in range(n):
        A[0, j] = -J[2, j] - d1 * J[3, j] + d0 * J[4, j]
    ddx = -(V[4] * d2 - V[5] * d1) - V[0]
    ddy = -(V[5] * d0 - V[3] * d2) - V[1]
    b[0] = -a[2] - d1 * a[3] + d0 * a[4] - ddy * V[3] + ddx * V[4]
    return d2 - rho


@numba.njit(cache=True)
def gauss_solve(A, B):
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
