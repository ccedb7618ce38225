"""The plant's integration kernels: one RK4 period with constraint stabilization (eq. 4 at
every stage), written once for every model.

A model enters as two kernels bound to the placeholders below by
:meth:`conmech.compile.Kernel.specialize` (``rk4_period.specialize(terms=..., hfun=...)``):

- ``terms(q, v, p, M, C, N, A, b)`` fills ``M`` (n, n), ``C``, ``N`` (n,), ``A`` (k, n) and
  ``b = Adot v`` (k,) from the parameter array ``p``;
- ``hfun(q, p, H)`` fills the holonomic residual ``H(q) - c`` (nh,);
- ``afun(q, p, a)`` fills the velocity term ``a`` (k,) of rheonomic constraints
  ``A(q, t) v + a(q, t) = 0`` (Remark 2; :func:`no_velocity_bias` for scleronomic ones). A
  rheonomic model reads the time from its parameter array: the kernels below write ``t`` into
  ``p[tslot]`` before each stage (``tslot = -1``: the model does not depend on time);
- ``qrate``, ``retract``, ``normalize``: the configuration manifold (``qdot = G(q) v``, ``q (+) dv``,
  the projection back onto it) — :func:`vector_rate`, :func:`vector_retract`,
  :func:`vector_normalize` on a vector space.

Stabilization ``mode``: 0 none; 1 Baumgarte, ``A qdd + b + 2 alpha (A v + a) + beta^2 H = 0``
(:func:`stab_bias`); 2 projection after each step (:func:`stab_correct`) — positions onto
``H = c`` by Gauss–Newton in the metric M (``dq = -M^{-1} A_h^T (A_h M^{-1} A_h^T)^+ H``, the
kinetic-energy-minimal correction) to ``tol``, then ``v <- v - M^-1 A^T (A M^-1 A^T)^+ (A v + a)``
(``v <- P_T v`` for scleronomic constraints), both at the step's end time. Status codes are those of
:mod:`conmech.linalg`.

A system with only Python methods runs these same kernels in their Python form:
:func:`python_hooks` turns its methods into the placeholders, :func:`stabilization_hooks` a
user stabilization's ``bias``/``correct`` into ``stab_bias``/``stab_correct``, and
:meth:`conmech.compile.Kernel.bind` binds them (the linear algebra below stays compiled).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..compile import kernel
from ..dynamics.constrained import constrained_accel
from ..linalg import (
    NO_CONVERGENCE,
    NON_FINITE,
    OK,
    all_finite,
    axpy_into,
    copy_into,
    copy_into2,
    default_rcond,
    factor_metric,
    least_change,
    matvec_into,
    max_abs,
    quadratic_form,
    workspace,
)

__all__ = ["terms", "hfun", "afun", "no_velocity_bias", "set_time",
           "qrate", "retract", "normalize", "vector_rate", "vector_retract", "vector_normalize",
           "stab_bias", "stab_correct", "stage_accel", "plant_sample", "project_state", "rk4_period", "rk4_combine",
           "plant_workspace",
           "python_hooks", "stabilization_hooks", "NO_PARAMS"]

#: The parameter array of a model given by Python hooks (they read their system, not ``p``).
NO_PARAMS = np.zeros(0)


@kernel
def terms(q, v, p, M, C, N, A, b):
    """Placeholder for a model's terms kernel (bind it with ``specialize(terms=...)``)."""
    raise NotImplementedError("bind a model's terms kernel with specialize(terms=...)")


@kernel
def hfun(q, p, H):
    """Placeholder for a model's holonomic-residual kernel (``specialize(hfun=...)``)."""
    raise NotImplementedError("bind a model's residual kernel with specialize(hfun=...)")


@kernel
def afun(q, p, a):
    """Placeholder: a model's rheonomic velocity term ``a(q, t)`` (k,) (``specialize(afun=...)``)."""
    raise NotImplementedError("bind a model's velocity-term kernel with specialize(afun=...)")


@kernel
def no_velocity_bias(q, p, a):
    """``a = 0``: scleronomic constraints ``A(q) v = 0``."""
    for i in range(a.shape[0]):
        a[i] = 0.0


@kernel(inline="always")
def set_time(p, tslot, t):
    """``p[tslot] = t`` for a rheonomic model (``tslot >= 0``); nothing otherwise."""
    if tslot >= 0:
        p[tslot] = t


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
    """Scratch arrays of one plant: ``(M, C, N, A, b, H, h, s, ws, ws_h)`` (``s``: a vector of
    length ``max(n, k)``)."""
    return (np.empty((n, n)), np.empty(n), np.empty(n), np.empty((k, n)), np.empty(k), np.empty(max(nh, 1)),
            np.empty(n), np.empty(max(n, k, 1)), workspace(n, k), workspace(n, nh))


@kernel(inline="always")
def stab_bias(nh, q, v, p, mode, alpha, beta, A, b, H, sv):
    """The stabilized constraint bias in place: Baumgarte (``mode`` 1) adds ``2 alpha (A v + a)`` to
    every row and ``beta^2 (H(q) - c)`` to the ``nh`` holonomic rows; other modes leave ``b``
    (``H`` (nh,) and ``sv`` (k,) are scratch)."""
    if mode == 1:
        k = A.shape[0]
        Av = sv[:k]
        matvec_into(A, v, Av)
        a = np.empty(k)
        afun(q, p, a)
        for i in range(k):
            Av[i] += a[i]
        axpy_into(b, b, 2.0 * alpha, Av)
        if nh:
            hfun(q, p, H)
            axpy_into(b[:nh], b[:nh], beta * beta, H[:nh])


@kernel(inline="always")
def stage_accel(nh, q, v, p, tau, mode, alpha, beta, rcond, allow, pws, qdd, lam):
    """Model terms at ``(q, v)``, the stabilized bias, and eq. 4; returns a status code."""
    M, C, N, A, b, H, h, sv, ws, ws_h = pws
    terms(q, v, p, M, C, N, A, b)
    for i in range(v.shape[0]):
        h[i] = C[i] + N[i]
    stab_bias(nh, q, v, p, mode, alpha, beta, A, b, H, sv)
    st = constrained_accel(M, h, A, b, tau, rcond, allow, ws, qdd, lam)
    return OK if st == NON_FINITE else st  # an overflowing acceleration shows as a non-finite state


@kernel
def plant_sample(nh, q, v, p, t, tslot, tau_prev, mode, alpha, beta, rcond, allow, M, h, A, b, qdd, lam, info, pws):
    """:func:`stage_accel` at a sample (time ``t``) under the held torque — ``M``, ``h = C + N``,
    ``A`` and the stabilized bias ``b`` are returned for the log and the last sample — and the
    logged figures ``info = (max |H|, max |A v + a|, 1/2 v^T M v, rank)``; returns a status code.
    ``pws`` is the plant's scratch (:func:`plant_workspace`), allocated once per run."""
    k = A.shape[0]
    set_time(p, tslot, t)
    st = stage_accel(nh, q, v, p, tau_prev, mode, alpha, beta, rcond, allow, pws, qdd, lam)
    Mw, C, N, Aw, bw, H, hw, sv, ws, ws_h = pws
    copy_into2(Mw, M)
    copy_into2(Aw, A)
    copy_into(bw, b)
    copy_into(hw, h)
    hmax = 0.0
    if nh:
        hfun(q, p, H)
        hmax = max_abs(H[:nh])
    Av = sv[:k]
    matvec_into(A, v, Av)
    a = np.empty(k)
    afun(q, p, a)
    for i in range(k):
        Av[i] += a[i]
    info[0] = hmax
    info[1] = max_abs(Av)
    info[2] = 0.5 * quadratic_form(M, v)
    info[3] = ws[14][0]
    return st


@kernel(inline="always")
def stab_correct(nh, q, v, p, mode, tol, maxit, pws):
    """The post-step correction of ``(q, v)`` in place: :func:`project_state` for ``mode`` 2,
    nothing otherwise; returns a status."""
    if mode == 2:
        return project_state(nh, q, v, p, tol, maxit, pws)
    return OK


@kernel
def project_state(nh, q, v, p, tol, maxit, pws):
    """Projection stabilization of ``(q, v)`` in place (see the module notes); returns a status."""
    M, C, N, A, b, H, h, sv, ws, ws_h = pws
    n = v.shape[0]
    k = A.shape[0]
    if nh:
        it = 0
        while True:
            hfun(q, p, H)
            if max_abs(H[:nh]) <= tol:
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
            copy_into(qn, q)
            it += 1
    terms(q, v, p, M, C, N, A, b)
    if k:
        rk = factor_metric(M, A, default_rcond(n, k), ws)
        if rk < 0:
            return -rk
        Av = sv[:k]
        matvec_into(A, v, Av)
        a = np.empty(k)
        afun(q, p, a)
        for i in range(k):
            Av[i] += a[i]
        least_change(ws, rk, Av, v)  # v <- v - M^-1 A^T (A M^-1 A^T)^+ (A v + a)
    return OK


@kernel(inline="always")
def rk4_combine(x, h, K):
    """The RK4 update ``x <- x + h/6 (K_0 + 2 K_1 + 2 K_2 + K_3)`` for the stage rates ``K`` (4, len x)."""
    for i in range(x.shape[0]):
        x[i] = x[i] + (h / 6.0) * (K[0, i] + 2.0 * K[1, i] + 2.0 * K[2, i] + K[3, i])


@kernel
def rk4_period(nh, q, v, p, t0, tslot, tau, hstep, substeps, mode, alpha, beta, tol, maxit, rcond, allow, qout, vout,
               lam0, Mf, Af, M0, h0, A0, b0, reuse, pws):
    """Integrate one control period from time ``t0`` (``substeps`` RK4 steps of ``hstep``) under the
    held torque into ``qout, vout``; ``lam0`` receives the multipliers at the start state. Each
    stage writes its time into ``p[tslot]`` (:func:`set_time`). Returns a status;
    on a failure ``Mf`` (n, n) and ``Af`` (k, n) receive the terms of the stage that failed (for
    the error message). With ``reuse``, the first stage takes the terms the sample has just
    evaluated at ``(q, v, t0)`` — ``M0``, ``h0 = C + N``, ``A0`` and the stabilized bias ``b0`` of
    :func:`plant_sample` — instead of evaluating them again (eq. 4 under the new torque only).
    ``pws`` is the plant's scratch (:func:`plant_workspace`).

    Stage j (1..3) evaluates at ``(q, v) + c_j h (Kq[j-1], Kv[j-1])`` with ``c = (1/2, 1/2, 1)``;
    ``Kq[j]`` is the stage's configuration rate (``qrate``, (nq,)) and ``Kv[j]`` its acceleration;
    ``normalize`` projects q back onto the configuration manifold after each step.
    """
    n = v.shape[0]
    nq = q.shape[0]
    k = lam0.shape[0]
    lam = np.empty(k)
    Kq = np.empty((4, nq))
    Kv = np.empty((4, n))
    qc = q.copy()
    vc = v.copy()
    qs = np.empty(nq)
    vs = np.empty(n)
    for s in range(substeps):
        ts = t0 + s * hstep
        set_time(p, tslot, ts)
        if s == 0 and reuse:
            st = constrained_accel(M0, h0, A0, b0, tau, rcond, allow, pws[8], Kv[0], lam)
            if st == NON_FINITE:
                st = OK  # as in stage_accel: an overflowing acceleration shows as a non-finite state
            if st != OK:
                copy_into2(M0, Mf)
                copy_into2(A0, Af)
                return st
        else:
            st = stage_accel(nh, qc, vc, p, tau, mode, alpha, beta, rcond, allow, pws, Kv[0], lam)
        if st != OK:
            copy_into2(pws[0], Mf)
            copy_into2(pws[3], Af)
            return st
        if s == 0:
            copy_into(lam, lam0)
        qrate(qc, vc, p, Kq[0])
        for j in range(1, 4):
            c = 1.0 if j == 3 else 0.5
            axpy_into(qs, qc, c * hstep, Kq[j - 1])
            axpy_into(vs, vc, c * hstep, Kv[j - 1])
            set_time(p, tslot, ts + c * hstep)
            st = stage_accel(nh, qs, vs, p, tau, mode, alpha, beta, rcond, allow, pws, Kv[j], lam)
            if st != OK:
                copy_into2(pws[0], Mf)
                copy_into2(pws[3], Af)
                return st
            qrate(qs, vs, p, Kq[j])
        rk4_combine(qc, hstep, Kq)
        rk4_combine(vc, hstep, Kv)
        normalize(qc, p)
        if not (all_finite(qc) and all_finite(vc)):
            copy_into(qc, qout)
            copy_into(vc, vout)
            return NON_FINITE
        set_time(p, tslot, ts + hstep)
        st = stab_correct(nh, qc, vc, p, mode, tol, maxit, pws)
        if st != OK:
            copy_into2(pws[0], Mf)
            copy_into2(pws[3], Af)
            return st
    copy_into(qc, qout)
    copy_into(vc, vout)
    return OK


# ---------------------------------------------------------------------------------------------
# the same kernels on a system that has only Python methods (Kernel.bind)
# ---------------------------------------------------------------------------------------------
def python_hooks(system) -> dict[str, Callable]:
    """The model placeholders of these kernels as plain-Python functions of a system's methods.

    Parameters
    ----------
    system : ConstrainedSystem
        Its ``dynamics_terms``, ``constraint_residual``, ``constraint_velocity_bias``,
        ``configuration_rate``, ``retract`` and ``normalize`` supply ``terms``, ``hfun``, ``afun``,
        ``qrate``, ``retract`` and ``normalize`` (a rheonomic system: the one fixed at a time,
        :meth:`~conmech.ConstrainedSystem.at_time`).

    Returns
    -------
    dict of str -> callable
        For :meth:`conmech.compile.Kernel.bind`; ``plant_workspace`` returns one scratch set,
        allocated on first use and then reused (the hooks belong to one plant, and no kernel reads
        scratch it has not written). ``terms`` keeps the last state's terms: the first RK4 stage
        is the sample the plant has just evaluated, and a system's Python terms (e.g. a Pinocchio
        call) cost more than the comparison.
    """
    nh = system.n_holonomic
    last: list = []
    scratch: list = []
    rheonomic = bool(getattr(system, "is_rheonomic", False))
    clock = [float(getattr(system, "time", 0.0))]  # the time the kernels last set (set_time), if rheonomic

    fixed: list = [None, system]  # (time, the system at that time): one copy per stage time

    def at(q):
        if not rheonomic:
            return system
        if fixed[0] != clock[0]:
            fixed[:] = [clock[0], system.at_time(clock[0])]
        return fixed[1]

    def set_time_hook(p, tslot, t):
        clock[0] = float(t)

    def workspace_hook(n, k, nh_):
        if not scratch:
            scratch.append(plant_workspace(system.n, system.k, nh))
        return scratch[0]

    def terms(q, v, p, M, C, N, A, b):
        key = q.tobytes() + v.tobytes() + (np.float64(clock[0]).tobytes() if rheonomic else b"")
        if last and key == last[0]:
            _, M[:, :], C[:], A[:, :], b[:] = last
        else:
            tm = at(q).dynamics_terms(q, v)
            M[:, :], C[:], A[:, :], b[:] = tm.M, tm.h, tm.A, tm.b
            last[:] = (key, M.copy(), C.copy(), A.copy(), b.copy())
        N[:] = 0.0

    def hfun(q, p, H):
        H[:nh] = at(q).constraint_residual(q)

    def afun(q, p, a):
        a[:] = at(q).constraint_velocity_bias(q)

    def qrate(q, v, p, out):
        out[:] = system.configuration_rate(q, v)

    def retract(q, dv, p, out):
        out[:] = system.retract(q, dv)

    def normalize(q, p):
        q[:] = system.normalize(q)

    hooks = {"terms": terms, "hfun": hfun, "afun": afun, "qrate": qrate, "retract": retract, "normalize": normalize,
             "plant_workspace": workspace_hook}
    if rheonomic:
        hooks["set_time"] = set_time_hook
    return hooks


def stabilization_hooks(system, stab) -> dict[str, Callable]:
    """``stab_bias`` and ``stab_correct`` as calls of a stabilization's Python methods.

    Parameters
    ----------
    system : ConstrainedSystem
    stab : Stabilization
        Its ``bias(system, q, v, A, b) -> b`` (k,) and ``correct(system, q, v) -> (q, v)``.

    Returns
    -------
    dict of str -> callable
        For :meth:`conmech.compile.Kernel.bind`.
    """

    def bias_hook(nh, q, v, p, mode, alpha, beta, A, b, H, sv):
        b[:] = stab.bias(system, q.copy(), v.copy(), A.copy(), b.copy())

    def correct_hook(nh, q, v, p, mode, tol, maxit, pws):
        q1, v1 = stab.correct(system, q.copy(), v.copy())
        q[:], v[:] = q1, v1
        return OK

    return {"stab_bias": bias_hook, "stab_correct": correct_hook}
