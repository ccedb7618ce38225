"""The unified control law's split (eqs. 20, 21) and the controllers' per-sample linear algebra.

With ``h1 = M jd + C + N`` (``jd = Jdot phidot`` for a chart, eq. 20, or ``Jdot u`` for a
velocity basis, eq. 21) and a commanded acceleration ``a`` in chart coordinates::

    tau_P = M J a + P_w h1                 (the part in T*Q)
    tau_F = (I - P_w) h1 + A^T mu          (the part in T*Q⊥ = range A^T)

with ``P_w = I - (L Q_r)(L^{-T} Q_r)^T`` from the factorization of :mod:`conmech.linalg`, so
``(I - P_w) h1 = L Q_r Q_r^T L^{-1} h1`` is the curvature feed-forward ``M S(v, v)``.

**Another metric (Remark 3).** With ``P_w`` built from a symmetric positive-definite ``W``
instead of ``M`` (``P_w = I - A^T (A W^-1 A^T)^-1 A W^-1``) the split reads
``tau_P = P_w (M J a + h1)``, ``tau_F = (I - P_w) h1 + A^T mu``. The sum differs from the law
of eq. 20 by ``-(I - P_w) M J a = -A^T y_W``, ``y_W = (A W^-1 A^T)^-1 A W^-1 M J a``, a covector
in ``range A^T``. On an exact model the closed loop is then::

    M J (phidd - a) = A^T (lam + mu - y_W)     =>     phidd = a          (J^T kills range A^T)
                                                      lam = -mu + y_W

so the position error keeps eq. 22 for every ``W``; the force error obeys
``(lam - lam_d) + K_I int (lam - lam_d) dt = y_W``, driven by the motion command unless
``W^-1 M J a`` lies in ``ker A`` (``W = c M``, or ``W = c M + A^T K A``, which give the same
``P_w``). With a plant inertia ``M_p`` different from the model's ``M``, the part of the motion
command that reaches the plant's multipliers is ``y_W - (A M_p^-1 A^T)^-1 A M_p^-1 M J a``:
it vanishes for ``W = M_p``. With a bias error ``delta`` in the model the force error is
``(A D)^-1 D^T (M J phidd - delta)``, ``D = W^-1 A^T``: the metric also decides which part of a
model error reaches the force loop, so the inertia is not always the best choice when the model
is wrong (``docs/controllers.md`` measures it).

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
    lower_mul,
    lower_solve,
    q_times,
    qt_times,
    raise_status,
    workspace,
)

__all__ = ["hybrid_law", "force_projection", "LawData", "wrap_periodic", "integral_step", "hybrid_step",
           "terms_then_chart", "model_terms", "chart_kernel", "model_and_chart", "sample_kernel"]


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


@kernel(inline="always")
def normal_part(ws, r, x, out):
    """``out <- (I - P_w) x = L Q_r Q_r^T L^{-1} x`` (n,) from a factor of
    :func:`conmech.linalg.factor_metric` of rank ``r``: the component of a covector ``x`` in
    ``range A^T`` along ``T*Q`` in the factored metric."""
    L, Y, Q, R, piv, htau, T, Q2, R2, piv2, x1, x2, z1, z2, info = ws
    y = x.copy()
    lower_solve(L, y)
    c = np.empty(r)
    qt_times(Q, r, y, c)
    q_times(Q, r, c, x1)
    lower_mul(L, x1, out)


@kernel
def hybrid_law(M, W, model_metric, h, A, J, jd, a, mu, rcond, ws, tau_pos, tau_force, Pw):
    """Eqs. 20/21 split in the metric ``W`` (``W = M`` for the paper's law): fills ``tau_pos``,
    ``tau_force`` (n,) and ``P_w`` (n, n) of ``W`` for ``h1 = M jd + h`` (``h = C + N``) and the
    commanded acceleration ``a`` (m,)::

        tau_pos   = P_w (M J a + h1)
        tau_force = (I - P_w) h1 + A^T mu

    With ``W = M`` (``model_metric`` true: ``W`` is ``M``), ``P_w M J a = M J a`` (``A J = 0``), so
    that projection is skipped and the sum is the whole law of eq. 20; with another metric
    ``tau_pos`` drops the part ``(I - P_w) M J a`` of the motion command that lies in ``range A^T``.
    Returns a status code."""
    n = M.shape[0]
    k = A.shape[0]
    m = J.shape[1]
    st = force_projection(W, A, rcond, ws, Pw)
    if st != OK:
        return st
    h1 = np.empty(n)
    MJa = np.empty(n)
    Ja = np.empty(n)
    for i in range(n):
        t = 0.0
        for j in range(m):
            t += J[i, j] * a[j]
        Ja[i] = t
    for i in range(n):
        s = h[i]
        t = 0.0
        for j in range(n):
            s += M[i, j] * jd[j]
            t += M[i, j] * Ja[j]
        h1[i] = s
        MJa[i] = t
    s1 = np.empty(n)
    s2 = np.zeros(n)
    normal_part(ws, k, h1, s1)
    if not model_metric:
        normal_part(ws, k, MJa, s2)
    for i in range(n):
        u = 0.0
        for j in range(k):
            u += A[j, i] * mu[j]
        tau_force[i] = s1[i] + u
        tau_pos[i] = MJa[i] - s2[i] + (h1[i] - s1[i])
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
def hybrid_law_one(M, W, model_metric, h, A, J, jd, a, mu, rcond, tau_pos, tau_force, Pw):
    """:func:`hybrid_law` with its own workspace."""
    return hybrid_law(M, W, model_metric, h, A, J, jd, a, mu, rcond, workspace(M.shape[0], A.shape[0]), tau_pos,
                      tau_force, Pw)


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

    def _fail(self, st, M, A, name: str = "M"):
        raise_status(st, M=M, A=A, name=name, where="controller model: ", rcond=self.rcond)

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

    def split(self, M, h, A, J, jd, a, mu, W=None):
        """``(tau_P, tau_F, P_w)`` of eqs. 20/21 in the metric ``W`` (n, n) SPD, default ``M`` (see
        :func:`hybrid_law`)."""
        n = self.n
        M, A = _c(M), _c(A)
        W = M if W is None else _c(W)
        tp, tf, Pw = np.empty(n), np.empty(n), np.empty((n, n))
        st = hybrid_law_one(M, W, W is M, _c(h), A, _c(J), _c(jd), _c(a), _c(mu), self.rcond, tp, tf, Pw)
        if st != OK:
            self._fail(st, W, A, "M" if W is M else "W (the metric)")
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
def _law_sample(M, W, model_metric, h, A, J, jd, phi, phidot, pos_d, vel_d, acc_d, per, Kp, Kv, KI, integral, f_meas,
                lam_d, dt, rcond, tp, tf, Pw, e, ed, lam, newint):
    """The part of a controller sample after the model and chart evaluations: errors, measured
    multipliers, force integral, the split of :func:`hybrid_law` in the metric ``W``."""
    n = M.shape[0]
    k = lam_d.shape[0]
    a = np.empty(pos_d.shape[0])
    tracking_accel(phi, phidot, pos_d, vel_d, acc_d, per, Kp, Kv, e, ed, a)
    ws = workspace(n, k)
    if force_coordinates_kernel(A, f_meas, rcond, ws, lam) < k:
        return RANK_DEFICIENT
    mu = np.empty(k)
    integral_step(integral, lam, lam_d, dt, KI, newint, mu)
    return hybrid_law(M, W, model_metric, h, A, J, jd, a, mu, rcond, ws, tp, tf, Pw)


@kernel
def terms_then_chart(q, v, mp, cp, M, C, N, A, b, phi, phidot, J, jd):
    """``model_and_chart`` from separate kernels: the placeholders ``model_terms`` and
    ``chart_kernel`` (``specialize(model_terms=..., chart_kernel=...)``)."""
    model_terms(q, v, mp, M, C, N, A, b)
    return chart_kernel(q, v, cp, phi, phidot, J, jd)


def sample_kernel(model, chart):
    """``(model_and_chart kernel, model parameters, chart parameters)`` of a compiled control
    sample — one kernel of both when the chart offers ``model_and_chart_kernel(model, warm=True)``
    (one pass of the kinematics, e.g. :class:`~conmech.backends.frame_chart.FrameTaskChart` on its
    robot), else :func:`terms_then_chart` on the model's ``plant_model()`` and the chart's
    ``chart_kernel()`` — or None when either has no kernel form (the controller then runs per call).

    The model's part is its warm form where it has one (``PlantModel.warm_terms``: iterative
    solves, such as a contact's, keep their solution in the model parameters as the next start),
    so a controller runs it on its own copy of the parameters, made afresh at every ``reset()``."""
    pm = model.plant_model()
    if pm is None:
        return None
    shared = getattr(chart, "model_and_chart_kernel", None)
    sk = shared(model, warm=True) if shared is not None else None
    if sk is not None:
        return sk[0], pm.params, sk[1]
    ck = chart.chart_kernel() if hasattr(chart, "chart_kernel") else None
    if ck is None:
        return None
    return (terms_then_chart.specialize(model_terms=pm.warm_terms or pm.terms, chart_kernel=ck[0]), pm.params,
            ck[1])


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
def hybrid_step(q, v, mp, cp, pos_d, vel_d, acc_d, per, Kp, Kv, KI, integral, f_meas, lam_d, dt, rcond, W,
                model_metric, tp, tf, Pw, e, ed, lam, phi, newint):
    """One sample of the unified controller (eqs. 18–20) from the placeholder ``model_and_chart``
    (the model's terms and the chart's state: :func:`terms_then_chart` for separate kernels, or
    one kernel sharing the kinematics): errors (wrapped on periodic coordinates), measured
    multipliers, force integral and the split of :func:`hybrid_law` in the metric ``W`` (n, n), or
    in the model's ``M`` where ``model_metric`` is true (then ``W`` is not read). Returns 0, 100 + the chart's
    status outside its domain, or a status of :mod:`conmech.linalg` (the caller then takes the
    per-call path, which names the problem)."""
    st, M, C, A, J, jd, phidot = evaluate_sample(q, v, mp, cp, lam_d.shape[0], phi)
    if st != 0:
        return 100 + st
    Wm = M if model_metric else W
    return _law_sample(M, Wm, model_metric, C, A, J, jd, phi, phidot, pos_d, vel_d, acc_d, per, Kp, Kv, KI, integral,
                       f_meas, lam_d, dt, rcond, tp, tf, Pw, e, ed, lam, newint)
