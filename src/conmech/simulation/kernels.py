"""The plant's integration kernels: one RK4 period with constraint stabilization (eq. 4 at
every stage), written once for every model.

A model enters as two kernels bound to the placeholders below by
:meth:`conmech.compile.Kernel.specialize` (``rk4_period.specialize(terms=..., hfun=...)``):

- ``terms(q, v, p, M, C, N, A, b)`` fills ``M`` (n, n), ``C``, ``N`` (n,), ``A`` (k, n) and
  ``b = Adot v`` (k,) from the parameter array ``p``;
- ``hfun(q, p, H)`` fills the holonomic residual ``H(q) - c`` (nh,);
- ``qrate``, ``retract``, ``normalize``: the configuration manifold (``qdot = G(q) v``, ``q (+) dv``,
  the projection back onto it) — :func:`vector_rate`, :func:`vector_retract`,
  :func:`vector_normalize` on a vector space.

Stabilization ``mode``: 0 none; 1 Baumgarte, ``A qdd + b + 2 alpha A v + beta^2 H = 0``;
2 projection after each step — positions onto ``H = c`` by Gauss–Newton in the metric M
(``dq = -M^{-1} A_h^T (A_h M^{-1} A_h^T)^+ H``, the kinetic-energy-minimal correction) to
``tol``, then ``v <- P_T v``. Status codes are those of :mod:`conmech.linalg`.
"""

from __future__ import annotations

import numpy as np

from ..compile import kernel
from ..dynamics.constrained import constrained_accel
from ..linalg import NO_CONVERGENCE, NON_FINITE, OK, default_rcond, factor_metric, least_change, workspace

__all__ = ["terms", "hfun", "qrate", "retract", "normalize", "vector_rate", "vector_retract", "vector_normalize",
           "stage_accel", "plant_sample", "project_state", "rk4_period", "plant_workspace"]


@kernel
def terms(q, v, p, M, C, N, A, b):
    """Placeholder for a model's terms kernel (bind it with ``specialize(terms=...)``)."""
    raise NotImplementedError("bind a model's terms kernel with specialize(terms=...)")


@kernel
def hfun(q, p, H):
    """Placeholder for a model's holonomic-residual kernel (``specialize(hfun=...)``)."""
    raise NotImplementedError("bind a model's residual kernel with specialize(hfun=...)")


@kernel
def qrate(q, v, p, out):
    """Placeholder: ``qdot`` (nq,) of the configuration (``specialize(qrate=...)``)."""
    raise NotImplementedError("bind a model's rate kernel with specialize(qrate=...)")


@kernel
def retract(q, dv, p, out):
    """Placeholder: ``out = q (+) dv`` (nq,) (``specialize(retract=...)``)."""
    raise NotImplementedError("bind a model's retraction with specialize(retract=...)")


@kernel
def normalize(q, p):
    """Placeholder: project ``q`` onto the configuration manifold in place (``specialize(normalize=...)``)."""
    raise NotImplementedError("bind a model's normalization with specialize(normalize=...)")


@kernel(inline="always")
def vector_rate(q, v, p, out):
    """``qdot = v`` on a vector space."""
    for i in range(v.shape[0]):
        out[i] = v[i]


@kernel(inline="always")
def vector_retract(q, dv, p, out):
    """``q + dv`` on a vector space."""
    for i in range(q.shape[0]):
        out[i] = q[i] + dv[i]


@kernel(inline="always")
def vector_normalize(q, p):
    """Nothing to do on a vector space."""
    return


@kernel
def plant_workspace(n, k, nh):
    """Scratch arrays of one plant: ``(M, C, N, A, b, H, h, ws, ws_h)``."""
    return (np.empty((n, n)), np.empty(n), np.empty(n), np.empty((k, n)), np.empty(k), np.empty(max(nh, 1)),
            np.empty(n), workspace(n, k), workspace(n, nh))


@kernel(inline="always")
def stage_accel(nh, q, v, p, tau, mode, alpha, beta, rcond, allow, pws, qdd, lam):
    """Model terms at ``(q, v)``, the stabilized bias, and eq. 4; returns a status code."""
    M, C, N, A, b, H, h, ws, ws_h = pws
    n = v.shape[0]
    k = A.shape[0]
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
    st = constrained_accel(M, h, A, b, tau, rcond, allow, ws, qdd, lam)
    return OK if st == NON_FINITE else st  # an overflowing acceleration shows as a non-finite state


@kernel
def plant_sample(nh, q, v, p, tau_prev, mode, alpha, beta, rcond, allow, M, h, A, b, qdd, lam, info):
    """:func:`stage_accel` at a sample under the held torque — ``M``, ``h = C + N``, ``A`` and the
    stabilized bias ``b`` are returned for the log and the last sample — and the logged figures
    ``info = (max |H|, max |A v|, 1/2 v^T M v, rank)``; returns a status code."""
    n = v.shape[0]
    k = A.shape[0]
    pws = plant_workspace(n, k, nh)
    st = stage_accel(nh, q, v, p, tau_prev, mode, alpha, beta, rcond, allow, pws, qdd, lam)
    Mw, C, N, Aw, bw, H, hw, ws, ws_h = pws
    M[:, :] = Mw
    A[:, :] = Aw
    b[:] = bw
    h[:] = hw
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
    info[3] = ws[14][0]
    return st


@kernel
def project_state(nh, q, v, p, tol, maxit, pws):
    """Projection stabilization of ``(q, v)`` in place (see the module notes); returns a status."""
    M, C, N, A, b, H, h, ws, ws_h = pws
    n = v.shape[0]
    k = A.shape[0]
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
            rk = factor_metric(M, A[:nh], default_rcond(n, nh), ws_h)
            if rk < 0:
                return -rk
            for i in range(n):
                h[i] = 0.0
            least_change(ws_h, rk, H, h)  # Gauss-Newton in the metric M: dq in h
            qn = np.empty(q.shape[0])
            retract(q, h, p, qn)
            q[:] = qn
            it += 1
    terms(q, v, p, M, C, N, A, b)
    if k:
        rk = factor_metric(M, A, default_rcond(n, k), ws)
        if rk < 0:
            return -rk
        Av = np.zeros(k)
        for i in range(k):
            for j in range(n):
                Av[i] += A[i, j] * v[j]
        least_change(ws, rk, Av, v)  # v <- P_T v
    return OK


@kernel
def rk4_period(nh, q, v, p, tau, hstep, substeps, mode, alpha, beta, tol, maxit, rcond, allow, qout, vout, lam0):
    """Integrate one control period (``substeps`` RK4 steps of ``hstep``) under the held torque
    into ``qout, vout``; ``lam0`` receives the multipliers at the start state. Returns a status.

    Stage j (1..3) evaluates at ``(q, v) + c_j h (Kq[j-1], Kv[j-1])`` with ``c = (1/2, 1/2, 1)``;
    ``Kq[j]`` is the stage's configuration rate (``qrate``, (nq,)) and ``Kv[j]`` its acceleration;
    ``normalize`` projects q back onto the configuration manifold after each step.
    """
    n = v.shape[0]
    nq = q.shape[0]
    k = lam0.shape[0]
    pws = plant_workspace(n, k, nh)
    lam = np.empty(k)
    Kq = np.empty((4, nq))
    Kv = np.empty((4, n))
    qc = q.copy()
    vc = v.copy()
    qs = np.empty(nq)
    vs = np.empty(n)
    for s in range(substeps):
        st = stage_accel(nh, qc, vc, p, tau, mode, alpha, beta, rcond, allow, pws, Kv[0], lam)
        if st != OK:
            return st
        if s == 0:
            lam0[:] = lam
        qrate(qc, vc, p, Kq[0])
        for j in range(1, 4):
            c = 1.0 if j == 3 else 0.5
            for i in range(nq):
                qs[i] = qc[i] + c * hstep * Kq[j - 1, i]
            for i in range(n):
                vs[i] = vc[i] + c * hstep * Kv[j - 1, i]
            st = stage_accel(nh, qs, vs, p, tau, mode, alpha, beta, rcond, allow, pws, Kv[j], lam)
            if st != OK:
                return st
            qrate(qs, vs, p, Kq[j])
        for i in range(nq):
            qc[i] = qc[i] + (hstep / 6.0) * (Kq[0, i] + 2.0 * Kq[1, i] + 2.0 * Kq[2, i] + Kq[3, i])
        for i in range(n):
            vc[i] = vc[i] + (hstep / 6.0) * (Kv[0, i] + 2.0 * Kv[1, i] + 2.0 * Kv[2, i] + Kv[3, i])
        normalize(qc, p)
        for i in range(nq):
            if not np.isfinite(qc[i]):
                qout[:] = qc
                vout[:] = vc
                return NON_FINITE
        for i in range(n):
            if not np.isfinite(vc[i]):
                qout[:] = qc
                vout[:] = vc
                return NON_FINITE
        if mode == 2:
            st = project_state(nh, qc, vc, p, tol, maxit, pws)
            if st != OK:
                return st
    qout[:] = qc
    vout[:] = vc
    return OK
