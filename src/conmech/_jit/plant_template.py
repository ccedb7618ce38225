"""Template of the per-model plant kernels (RK4 with stabilization).

Not imported as a module: :func:`conmech._jit.codegen.compile_plant` appends this text to a
generated module that first defines the model functions ``terms(q, v, p, M, C, N, A, b)``
and ``hfun(q, p, H)`` and the sizes ``n, k, nh``, so numba compiles (and caches on disk)
one specialised kernel set per model. Stabilization mode: 0 none, 1 Baumgarte
(alpha, beta), 2 projection (Gauss–Newton in the metric M to ``tol``, then ``v <- P_T v``).
"""

import math

import numba
import numpy as np

from conmech._jit.kernels import (
    NO_CONVERGENCE,
    NON_FINITE,
    NOT_SPD,
    OK,
    chol,
    dynamics,
    metric_correction,
)


@numba.njit(cache=True)
def accel(q, v, p, tau, mode, alpha, beta, screen, M, C, N, A, b, H, h, qdd, lam):
    terms(q, v, p, M, C, N, A, b)
    for i in range(n):
        h[i] = C[i] + N[i]
    if mode == 1:
        for i in range(k):
            s = 0.0
            for j in range(n):
                s += A[i, j] * v[j]
            b[i] += 2.0 * alpha * s
        if nh:
            hfun(q, p, H)
            for i in range(nh):
                b[i] += beta * beta * H[i]
    return dynamics(M, h, A, b, tau, qdd, lam, screen)

@numba.njit(cache=True)
def sample(q, v, p, tau_prev, mode, alpha, beta, screen, M, C, N, A, b, H, h, qdd_prev, lam_prev, info):
    """Terms at (q, v) (b with the stabilization bias, h = C + N, H = residual), the
    dynamics under the held torque tau_prev, and the logged figures
    ``info = (max |H|, max |A v|, 1/2 v^T M v)``."""
    st = accel(q, v, p, tau_prev, mode, alpha, beta, screen, M, C, N, A, b, H, h, qdd_prev, lam_prev)
    hmax = 0.0
    if nh:
        hfun(q, p, H)
        for i in range(nh):
            hmax = max(hmax, abs(H[i]))
    avmax = 0.0
    for i in range(k):
        s = 0.0
        for j in range(n):
            s += A[i, j] * v[j]
        avmax = max(avmax, abs(s))
    kin = 0.0
    for i in range(n):
        s = 0.0
        for j in range(n):
            s += M[i, j] * v[j]
        kin += 0.5 * v[i] * s
    info[0] = hmax
    info[1] = avmax
    info[2] = kin
    return st

@numba.njit(cache=True)
def project(q, v, p, tol, maxit, screen, M, C, N, A, b, H):
    L = np.empty((n, n))
    if nh:
        it = 0
        while True:
            hfun(q, p, H)
            r = 0.0
            for i in range(nh):
                r = max(r, abs(H[i]))
            if r <= tol:
                break
            if it == maxit:
                return NO_CONVERGENCE
            terms(q, v, p, M, C, N, A, b)
            if not chol(M, L):
                return NOT_SPD
            st = metric_correction(L, A[:nh], H[:nh], q, screen)  # Gauss-Newton in the metric M
            if st != OK:
                return st
            it += 1
    terms(q, v, p, M, C, N, A, b)
    if not chol(M, L):
        return NOT_SPD
    if k:
        return metric_correction(L, A, A @ v, v, screen)  # v <- P_T v
    return OK

@numba.njit(cache=True)
def advance(q, v, p, tau, hstep, substeps, mode, alpha, beta, tol, maxit, screen, qout, vout, lam0):
    """Integrate one control period (``substeps`` RK4 steps of ``hstep``) into qout, vout;
    ``lam0`` receives the multipliers at the start state under ``tau`` (for the log).

    Stage j (1..3) evaluates at ``(q, v) + c_j h (Kq[j-1], Kv[j-1])`` with ``c = (1/2, 1/2, 1)``;
    ``Kq[j]`` is the stage velocity and ``Kv[j]`` the stage acceleration.
    """
    M = np.empty((n, n))
    C = np.empty(n)
    N = np.empty(n)
    A = np.empty((k, n))
    b = np.empty(k)
    H = np.empty(max(nh, 1))
    hh = np.empty(n)
    lam = np.empty(k)
    Kq = np.empty((4, n))
    Kv = np.empty((4, n))
    qc = q.copy()
    vc = v.copy()
    qs = np.empty(n)
    for s in range(substeps):
        st = accel(qc, vc, p, tau, mode, alpha, beta, screen, M, C, N, A, b, H, hh, Kv[0], lam)
        if st != OK:
            return st
        if s == 0:
            lam0[:] = lam
        Kq[0] = vc
        for j in range(1, 4):
            c = 1.0 if j == 3 else 0.5
            for i in range(n):
                qs[i] = qc[i] + c * hstep * Kq[j - 1, i]
                Kq[j, i] = vc[i] + c * hstep * Kv[j - 1, i]
            st = accel(qs, Kq[j], p, tau, mode, alpha, beta, screen, M, C, N, A, b, H, hh, Kv[j], lam)
            if st != OK:
                return st
        for i in range(n):
            qc[i] = qc[i] + (hstep / 6.0) * (Kq[0, i] + 2.0 * Kq[1, i] + 2.0 * Kq[2, i] + Kq[3, i])
            vc[i] = vc[i] + (hstep / 6.0) * (Kv[0, i] + 2.0 * Kv[1, i] + 2.0 * Kv[2, i] + Kv[3, i])
        for i in range(n):
            if not (math.isfinite(qc[i]) and math.isfinite(vc[i])):
                qout[:] = qc
                vout[:] = vc
                return NON_FINITE
        if mode == 2:
            st = project(qc, vc, p, tol, maxit, screen, M, C, N, A, b, H)
            if st != OK:
                return st
    qout[:] = qc
    vout[:] = vc
    return OK
