"""The unified control law's split (eqs. 20, 21) and the controllers' per-sample linear algebra.

With ``h1 = M jd + C + N`` (``jd = Jdot phidot`` for a chart, eq. 20, or ``Jdot u`` for a
velocity basis, eq. 21) and a commanded acceleration ``a`` in chart coordinates::

    tau_P = M J a + P_w h1                 (the part in T*Q)
    tau_F = (I - P_w) h1 + A^T mu          (the part in T*Q⊥ = range A^T)

with ``P_w = I - (L Q_r)(L^{-T} Q_r)^T`` from the factorization of :mod:`conmech.linalg`, so
``(I - P_w) h1 = L Q_r Q_r^T L^{-1} h1`` is the curvature feed-forward ``M S(v, v)``.

:class:`LawData` is a controller's own workspace (never shared with the plant): the force
projection, the measured multipliers ``lam = (A A^T)^{-1} A f`` and the split, each one
kernel call, with the conmech error (dependent rows named, M not SPD) instead of NaN.
"""

from __future__ import annotations

import numpy as np

from ..compile import kernel
from ..dynamics.constrained import force_coordinates_kernel
from ..geometry.projections import force_projection_kernel
from ..linalg import (
    OK,
    RANK_DEFICIENT,
    default_rcond,
    factor_metric,
    factor_rows,
    lower_solve,
    raise_status,
    workspace,
)

__all__ = ["hybrid_law", "force_projection", "LawData"]


@kernel
def force_projection(M, A, rcond, ws, Pw):
    """``P_w`` (n, n) at one state; returns a status code (dependent rows are an error here)."""
    k = A.shape[0]
    r = factor_metric(M, A, rcond, ws)
    if r < 0:
        return -r
    if r < k:
        return RANK_DEFICIENT
    force_projection_kernel(ws, r, Pw)
    return OK


@kernel
def hybrid_law(M, h, A, J, jd, a, mu, rcond, ws, tau_pos, tau_force, Pw):
    """Eqs. 20/21 split: fills ``tau_pos`` and ``tau_force`` (n,) and ``P_w`` (n, n) for
    ``h1 = M jd + h`` (``h = C + N``); returns a status code."""
    L, Y, Q, R, piv, htau, T, Q2, R2, piv2, x1, x2, z1, z2, info = ws
    n = M.shape[0]
    k = A.shape[0]
    m = J.shape[1]
    st = force_projection(M, A, rcond, ws, Pw)
    if st != OK:
        return st
    r = k
    h1 = np.empty(n)
    Ja = np.empty(n)
    for i in range(n):
        s = h[i]
        t = 0.0
        for j in range(n):
            s += M[i, j] * jd[j]
        for j in range(m):
            t += J[i, j] * a[j]
        h1[i] = s
        Ja[i] = t
    # (I - P_w) h1 = L Q_r Q_r^T L^-1 h1
    y = h1.copy()
    lower_solve(L, y)
    c = np.empty(r)
    for j in range(r):
        s = 0.0
        for i in range(n):
            s += Q[i, j] * y[i]
        c[j] = s
    for i in range(n):
        s = 0.0
        for j in range(r):
            s += Q[i, j] * c[j]
        x1[i] = s
    for i in range(n):
        s = 0.0
        for p in range(i + 1):
            s += L[i, p] * x1[p]
        t = 0.0
        for j in range(n):
            t += M[i, j] * Ja[j]
        u = 0.0
        for j in range(k):
            u += A[j, i] * mu[j]
        tau_force[i] = s + u
        tau_pos[i] = t + (h1[i] - s)
    return OK


class LawData:
    """A controller's workspace for its per-sample kernels (see the module notes).

    Parameters
    ----------
    n, k : int
        Coordinates and constraint rows of the controller's model.
    """

    def __init__(self, n: int, k: int):
        self.n, self.k = n, k
        self.rcond = default_rcond(n, k)
        self.ws = workspace(n, k)
        self.ws_rows = workspace(n, k)

    def _fail(self, st, M, A, ws):
        if st == RANK_DEFICIENT:
            r = factor_metric(M, A, self.rcond, ws) if M is not None else factor_rows(A, self.rcond, ws)
            raise_status(st, A=A, ws=ws, rank=r, where="controller model: ")
        raise_status(st, M=M, A=A, where="controller model: ")

    def force_projection(self, M, A) -> np.ndarray:
        """``P_w = I - A^T (A M^-1 A^T)^-1 A M^-1`` (n, n)."""
        M, A = np.ascontiguousarray(M, dtype=float), np.ascontiguousarray(A, dtype=float)
        Pw = np.empty((self.n, self.n))
        st = force_projection(M, A, self.rcond, self.ws, Pw)
        if st != OK:
            self._fail(st, M, A, self.ws)
        return Pw

    def force_coordinates(self, A, f) -> np.ndarray:
        """``lam = (A A^T)^{-1} A f`` (k,) of a sensed or desired force ``f`` (n,)."""
        A = np.ascontiguousarray(A, dtype=float)
        lam = np.empty(self.k)
        r = force_coordinates_kernel(A, np.ascontiguousarray(f, dtype=float), self.rcond, self.ws_rows, lam)
        if r < self.k:
            self._fail(RANK_DEFICIENT, None, A, self.ws_rows)
        return lam

    def split(self, M, h, A, J, jd, a, mu):
        """``(tau_P, tau_F, P_w)`` of eqs. 20/21 (see :func:`hybrid_law`)."""
        n = self.n
        M, A = np.ascontiguousarray(M, dtype=float), np.ascontiguousarray(A, dtype=float)
        tp, tf, Pw = np.empty(n), np.empty(n), np.empty((n, n))
        st = hybrid_law(M, np.ascontiguousarray(h, dtype=float), A, np.ascontiguousarray(J, dtype=float),
                        np.ascontiguousarray(jd, dtype=float), np.ascontiguousarray(a, dtype=float),
                        np.ascontiguousarray(mu, dtype=float), self.rcond, self.ws, tp, tf, Pw)
        if st != OK:
            self._fail(st, M, A, self.ws)
        return tp, tf, Pw
