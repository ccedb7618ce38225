"""Batched constrained dynamics + force projection (numba, allocation-free inner loop).

For each state i: ``qdd_i, lam_i`` of eq. 4 and ``P_w,i = I - A^T Lambda A M^-1``, by the
same Cholesky route as :mod:`conmech._jit.kernels`. ``status[i]`` is 0, or 1 (M not SPD),
2 (full row rank not certified), 3 (M not symmetric), 4 (non-finite result: a non-finite
input) for states the caller must recompute with the validating numpy path.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from .kernels import certified, chol


@numba.njit(cache=True, fastmath={"contract"})
def batched_dynamics(M, h, A, b, tau, screen, want_pw, qdd, lam, Pw, status):
    B, n, _ = M.shape
    k = A.shape[1]
    L = np.empty((n, n))
    Y = np.empty((n, k + 1))
    Z = np.empty((n, k))
    G = np.empty((k, k))
    Lg = np.empty((k, k))
    g = np.empty(k)
    X = np.empty((k, n))
    U = np.empty((k, n))
    il = np.empty(n)  # reciprocal diagonals: multiplications instead of divisions in the solves
    ig = np.empty(k)
    for s in range(B):
        status[s] = 0
        # symmetry (relative 1e-10) and Cholesky of M
        mmax, asym = 0.0, 0.0
        for i in range(n):
            for j in range(i + 1):
                mmax = max(mmax, abs(M[s, i, j]))
                asym = max(asym, abs(M[s, i, j] - M[s, j, i]))
        if asym > 1e-10 * mmax:
            status[s] = 3
            continue
        if not chol(M[s], L):
            status[s] = 1
            continue
        for i in range(n):
            il[i] = 1.0 / L[i, i]
        # Y = L^-1 [A^T, tau - h]
        for c in range(k + 1):
            for i in range(n):
                acc = A[s, c, i] if c < k else tau[s, i] - h[s, i]
                for p in range(i):
                    acc -= L[i, p] * Y[p, c]
                Y[i, c] = acc * il[i]
        # G = Y_A^T Y_A, g = -b - Y_A^T y_f
        for i in range(k):
            acc = -b[s, i]
            for r in range(n):
                acc -= Y[r, i] * Y[r, k]
            g[i] = acc
            for j in range(i + 1):
                acc = 0.0
                for r in range(n):
                    acc += Y[r, i] * Y[r, j]
                G[i, j] = acc
        for i in range(k):
            for j in range(i):
                G[j, i] = G[i, j]
        if not chol(G, Lg) or not certified(Lg, screen):
            status[s] = 2
            continue
        for i in range(k):
            ig[i] = 1.0 / Lg[i, i]
        # lam = Lg^-T Lg^-1 g
        for i in range(k):
            acc = g[i]
            for p in range(i):
                acc -= Lg[i, p] * g[p]
            g[i] = acc * ig[i]
        for i in range(k - 1, -1, -1):
            acc = g[i]
            for p in range(i + 1, k):
                acc -= Lg[p, i] * g[p]
            g[i] = acc * ig[i]
            lam[s, i] = g[i]
        # qdd = L^-T (y_f + Y_A lam)
        for i in range(n):
            acc = Y[i, k]
            for j in range(k):
                acc += Y[i, j] * g[j]
            qdd[s, i] = acc
        for i in range(n - 1, -1, -1):
            acc = qdd[s, i]
            for p in range(i + 1, n):
                acc -= L[p, i] * qdd[s, p]
            qdd[s, i] = acc * il[i]
        for i in range(n):  # a NaN/inf anywhere in the inputs reaches qdd
            if not math.isfinite(qdd[s, i]):
                status[s] = 4
        if status[s]:
            continue
        if want_pw:
            # Z = M^-1 A^T = L^-T Y_A;  Pw = I - A^T Lambda Z^T = I - U^T X with
            # U = Lg^-1 A and X = Lg^-1 Z^T (Lambda = Lg^-T Lg^-1)
            for c in range(k):
                for i in range(n - 1, -1, -1):
                    acc = Y[i, c]
                    for p in range(i + 1, n):
                        acc -= L[p, i] * Z[p, c]
                    Z[i, c] = acc * il[i]
            for c in range(n):
                for i in range(k):
                    acc = Z[c, i]
                    acu = A[s, i, c]
                    for p in range(i):
                        acc -= Lg[i, p] * X[p, c]
                        acu -= Lg[i, p] * U[p, c]
                    X[i, c] = acc * ig[i]
                    U[i, c] = acu * ig[i]
            for i in range(n):
                for j in range(n):
                    acc = 1.0 if i == j else 0.0
                    for r in range(k):
                        acc -= U[r, i] * X[r, j]
                    Pw[s, i, j] = acc
