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
    lower_solve,
    q_times,
    qt_times,
    raise_status,
    workspace,
)

__all__ = ["hybrid_law", "force_projection", "LawData", "wrap_periodic", "integral_step", "hybrid_step",
           "terms_then_chart", "model_terms", "chart_kernel", "model_and_chart"]


@kernel
def wrap_periodic(e, per):
    """In place: ``e_i <- (e_i + p_i/2) mod p_i - p_i/2`` where ``p_i = per[i] > 0`` (periodic chart
    coordinates); other entries unchanged."""
    for i in range(e.shape[0]):
        p = per[i]
        if p > 0.0:
            e[i] = (e[i] + 0.5 * p) % p - 0.5 * p


@kernel
def integral_step(integral, lam, lam_d, dt, KI, newint, mu):
    """The force loop of eq. 20: ``newint = integral + (lam - lam_d) dt`` (rectangle rule) and
    ``mu = K_I newint - lam_d``."""
    k = lam.shape[0]
    for i in range(k):
        newint[i] = integral[i] + (lam[i] - lam_d[i]) * dt
    for i in range(k):
        s = 0.0
        for j in range(k):
            s += KI[i, j] * newint[j]
        mu[i] = s - lam_d[i]


@kernel
def model_terms(q, v, p, M, C, N, A, b):
    """Placeholder: the controller model's terms kernel (``specialize(model_terms=...)``)."""
    raise NotImplementedError("bind with specialize(model_terms=...)")


@kernel
def chart_kernel(q, v, cp, phi, phidot, J, jd):
    """Placeholder: a chart's evaluation kernel ``(q, v, params) -> phi, phidot, J, Jdot phidot``,
    returning 0 inside its domain (``specialize(chart_kernel=...)``)."""
    raise NotImplementedError("bind with specialize(chart_kernel=...)")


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
    qt_times(Q, r, y, c)
    q_times(Q, r, c, x1)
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


@kernel
def force_projection_one(M, A, rcond, Pw):
    """:func:`force_projection` with its own workspace (a call from Python passes no tuple)."""
    return force_projection(M, A, rcond, workspace(M.shape[0], A.shape[0]), Pw)


@kernel
def force_coordinates_one(A, f, rcond, lam):
    """``lam = (A A^T)^+ A f`` with its own workspace; returns the rank."""
    return force_coordinates_kernel(A, f, rcond, workspace(f.shape[0], A.shape[0]), lam)


@kernel
def hybrid_law_one(M, h, A, J, jd, a, mu, rcond, tau_pos, tau_force, Pw):
    """:func:`hybrid_law` with its own workspace."""
    return hybrid_law(M, h, A, J, jd, a, mu, rcond, workspace(M.shape[0], A.shape[0]), tau_pos, tau_force, Pw)


def _c(x):
    return x if isinstance(x, np.ndarray) and x.dtype == np.float64 and x.flags.c_contiguous \
        else np.ascontiguousarray(x, dtype=float)


class LawData:
    """A controller's per-sample kernels (see the module notes): results or the conmech error.

    Parameters
    ----------
    n, k : int
        Coordinates and constraint rows of the controller's model.
    """

    def __init__(self, n: int, k: int):
        self.n, self.k = n, k
        self.rcond = default_rcond(n, k)

    def _fail(self, st, M, A):
        raise_status(st, M=M, A=A, where="controller model: ", rcond=self.rcond)

    def force_projection(self, M, A) -> np.ndarray:
        """``P_w = I - A^T (A M^-1 A^T)^-1 A M^-1`` (n, n)."""
        M, A = _c(M), _c(A)
        Pw = np.empty((self.n, self.n))
        st = force_projection_one(M, A, self.rcond, Pw)
        if st != OK:
            self._fail(st, M, A)
        return Pw

    def force_coordinates(self, A, f) -> np.ndarray:
        """``lam = (A A^T)^{-1} A f`` (k,) of a sensed or desired force ``f`` (n,)."""
        A = _c(A)
        lam = np.empty(self.k)
        if force_coordinates_one(A, _c(f), self.rcond, lam) < self.k:
            self._fail(RANK_DEFICIENT, None, A)
        return lam

    def split(self, M, h, A, J, jd, a, mu):
        """``(tau_P, tau_F, P_w)`` of eqs. 20/21 (see :func:`hybrid_law`)."""
        n = self.n
        M, A = _c(M), _c(A)
        tp, tf, Pw = np.empty(n), np.empty(n), np.empty((n, n))
        st = hybrid_law_one(M, _c(h), A, _c(J), _c(jd), _c(a), _c(mu), self.rcond, tp, tf, Pw)
        if st != OK:
            self._fail(st, M, A)
        return tp, tf, Pw


@kernel
def model_and_chart(q, v, mp, cp, M, C, N, A, b, phi, phidot, J, jd):
    """Placeholder: model terms and chart state in one kernel, for a chart that shares the model's
    kinematics (``specialize(model_and_chart=...)``); returns the chart's status."""
    raise NotImplementedError("bind with specialize(model_and_chart=...)")


@kernel(inline="always")
def tracking_accel(phi, phidot, pos_d, vel_d, acc_d, per, Kp, Kv, e, ed, a):
    """The chart-space servo of eqs. 20/36: ``e = phi - phi_d`` (wrapped on periodic coordinates),
    ``edot = phidot - phidot_d`` and ``a = phidd_d - K_v edot - K_p e`` (all (m,))."""
    m = pos_d.shape[0]
    for i in range(m):
        e[i] = phi[i] - pos_d[i]
        ed[i] = phidot[i] - vel_d[i]
    wrap_periodic(e, per)
    for i in range(m):
        s = acc_d[i]
        for j in range(m):
            s -= Kv[i, j] * ed[j] + Kp[i, j] * e[j]
        a[i] = s


@kernel(inline="always")
def _law_sample(M, h, A, J, jd, phi, phidot, pos_d, vel_d, acc_d, per, Kp, Kv, KI, integral, f_meas, lam_d, dt,
                rcond, tp, tf, Pw, e, ed, lam, newint):
    """The part of a controller sample after the model and chart evaluations: errors, measured
    multipliers, force integral, the split of :func:`hybrid_law`."""
    n = M.shape[0]
    k = lam_d.shape[0]
    a = np.empty(pos_d.shape[0])
    tracking_accel(phi, phidot, pos_d, vel_d, acc_d, per, Kp, Kv, e, ed, a)
    ws = workspace(n, k)
    if force_coordinates_kernel(A, f_meas, rcond, ws, lam) < k:
        return RANK_DEFICIENT
    mu = np.empty(k)
    integral_step(integral, lam, lam_d, dt, KI, newint, mu)
    return hybrid_law(M, h, A, J, jd, a, mu, rcond, ws, tp, tf, Pw)


@kernel
def terms_then_chart(q, v, mp, cp, M, C, N, A, b, phi, phidot, J, jd):
    """``model_and_chart`` from separate kernels: the placeholders ``model_terms`` and
    ``chart_kernel`` (``specialize(model_terms=..., chart_kernel=...)``)."""
    model_terms(q, v, mp, M, C, N, A, b)
    return chart_kernel(q, v, cp, phi, phidot, J, jd)


@kernel(inline="always")
def evaluate_sample(q, v, mp, cp, k, phi):
    """The placeholder ``model_and_chart`` at one state into fresh arrays: returns ``(status, M,
    h = C + N, A, J, Jdot phidot, phidot)``; ``phi`` (m,) is filled."""
    n = v.shape[0]
    m = phi.shape[0]
    M = np.empty((n, n))
    C = np.empty(n)
    N = np.empty(n)
    A = np.empty((k, n))
    b = np.empty(k)
    J = np.empty((n, m))
    jd = np.empty(n)
    phidot = np.empty(m)
    st = model_and_chart(q, v, mp, cp, M, C, N, A, b, phi, phidot, J, jd)
    for i in range(n):
        C[i] += N[i]  # h = C + N
    return st, M, C, A, J, jd, phidot


@kernel
def hybrid_step(q, v, mp, cp, pos_d, vel_d, acc_d, per, Kp, Kv, KI, integral, f_meas, lam_d, dt, rcond,
                tp, tf, Pw, e, ed, lam, phi, newint):
    """One sample of the unified controller (eqs. 18–20) from the placeholder ``model_and_chart``
    (the model's terms and the chart's state: :func:`terms_then_chart` for separate kernels, or
    one kernel sharing the kinematics): errors (wrapped on periodic coordinates), measured
    multipliers, force integral and the split of :func:`hybrid_law`. Returns 0, 100 + the chart's
    status outside its domain, or a status of :mod:`conmech.linalg` (the caller then takes the
    per-call path, which names the problem)."""
    st, M, C, A, J, jd, phidot = evaluate_sample(q, v, mp, cp, lam_d.shape[0], phi)
    if st != 0:
        return 100 + st
    return _law_sample(M, C, A, J, jd, phi, phidot, pos_d, vel_d, acc_d, per, Kp, Kv, KI, integral, f_meas, lam_d,
                       dt, rcond, tp, tf, Pw, e, ed, lam, newint)
