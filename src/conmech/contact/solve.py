"""The contact between two surfaces from the bodies' relative pose: a compiled common-normal
(closest-point / Gauss-map) solve, the contact coordinates' rates and the contact rows.

An object surface ``c_o(alpha_o)`` is fixed in the object's frame O; a finger surface
``c_f(alpha_f)`` is fixed in the finger body's frame F, whose pose in O is ``(R, p)``. The
contact is where the finger point and the object point share a normal line and the normals are
opposite — the four **common-normal conditions** on ``alpha = (alpha_o, alpha_f)``::

    d = R c_f + p - c_o,   n = R z_f
    C(alpha) = (d . x_o,  d . y_o,  n . x_o,  n . y_o) = 0,      n . z_o < 0

solved by Newton's method with the analytic Jacobian (the derivatives of the Gauss frames of
:mod:`conmech.contact.surfaces`). At the solution ``H = d . z_o`` is the signed gap (0 in contact,
< 0 in penetration) and the contact angle is ``psi = atan2(-x_f . y_o, x_f . x_o)`` — the
coordinates ``eta = (alpha_o, alpha_f, psi)`` of Montana's equations (Section IV). The Jacobian
of ``C`` is singular exactly where ``K_f + R_psi K_o R_psi`` is (flat on flat, a cylinder's axis on
a plane): there the contact is not isolated and the coordinates do not exist.

Along a body twist ``V = (v, w)`` (body axes, relative to the object) the coordinates move by the
implicit-function theorem, ``dC/dalpha alpha' = -dC/dt|_alpha``, with
``dC/dt|_alpha = (P' . x_o, P' . y_o, n' . x_o, n' . y_o)``, ``P' = R (v + w x c_f)``,
``n' = R (w x z_f)`` — Montana's equations where ``H = 0`` (eqs. 26, 32), and exact off the
contact as well. The contact rows on ``V`` (body axes; ``t_b = R^T t`` for an object axis ``t``)::

    normal (sliding, eq. 26):   [ n_b^T ,  (c_f x n_b)^T ]          H' = that row . V
    rolling (eq. 32):           [ t_b^T ,  (c_f x t_b)^T ],  t = x_o, y_o;   [ 0 , n_b^T ]

with ``n_b = R^T z_o``; their biases ``b = Adot V`` follow from ``alpha'`` (the contact point moving
on both surfaces) and the body's rotation.

Status codes of the kernels: 0 ok, 1 no convergence, 2 the normals are not opposite (the far
side of a surface), 3 a singular contact (the conditions' Jacobian), 4 not finite, 7 a solution
outside a surface's domain (6 is :data:`GAP_EXCEEDED` of the chart kernel; 5 is left to the arm
kernels' singularity).
"""

from __future__ import annotations

import math

import numpy as np

from ..compile import kernel
from ..geometry.se3 import quat_rot_into, to_object
from ..linalg import lu_solve, svd_jacobi

__all__ = ["contact_solve", "contact_state", "surface_chart_eval", "surface_body_rows", "surface_body_gap",
           "body_surface_chart", "NO_CONVERGENCE", "WRONG_SIDE", "SINGULAR", "NOT_FINITE", "OUT_OF_DOMAIN",
           "GAP_EXCEEDED",
           "CHART_PARAMS", "ROWS_PARAMS", "TOL", "MAXIT", "RCOND", "surface_body_rows_warm", "surface_body_gap_warm",
           "POINT_PARAMS", "point_surface_row", "point_surface_row_warm"]

NO_CONVERGENCE, WRONG_SIDE, SINGULAR, NOT_FINITE = 1, 2, 3, 4
#: A solution outside a surface's parametrization domain (e.g. past a sphere's pole).
OUT_OF_DOMAIN = 7

#: Largest Newton step, in the surfaces' parameters (radians or metres): a damped start far away.
MAX_STEP = 0.5
#: The solve's default settings: the largest step at which Newton stops (in the surfaces'
#: parameters), the iterations at most, and the relative singular value below which a contact is
#: not isolated.
TOL, MAXIT, RCOND = 1e-12, 50, 1e-9


@kernel
def obj_geometry(alpha, c, F, m, K, T):
    """Placeholder: the object surface's :meth:`~conmech.contact.surfaces.ParametricSurface.geometry_kernel`
    (returns the domain margin)."""
    raise NotImplementedError("bind with specialize(obj_geometry=...)")


@kernel
def finger_geometry(alpha, c, F, m, K, T):
    """Placeholder: the finger surface's :meth:`~conmech.contact.surfaces.ParametricSurface.geometry_kernel`."""
    raise NotImplementedError("bind with specialize(finger_geometry=...)")


@kernel(inline="always")
def _dot3(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@kernel
def contact_geometry(R, p, alpha, G):
    """Both surfaces at ``alpha`` (4,), in the object's frame: fills ``G`` (12, 3) with the rows
    ``c_o, x_o, y_o, z_o, P = R c_f + p, R x_f, R y_f, R z_f, c_f, x_f, y_f, z_f`` (the last four in
    the finger's frame) and returns ``(m_o, K_o, T_o, m_f, K_f, T_f, margin)``: ``margin > 0`` when
    both points are inside their surfaces' domains."""
    co, Fo, mo, Ko, To = np.empty(3), np.empty((3, 3)), np.empty(2), np.empty((2, 2)), np.empty(2)
    cf, Ff, mf, Kf, Tf = np.empty(3), np.empty((3, 3)), np.empty(2), np.empty((2, 2)), np.empty(2)
    dom = min(obj_geometry(alpha[0:2], co, Fo, mo, Ko, To), finger_geometry(alpha[2:4], cf, Ff, mf, Kf, Tf))
    for i in range(3):
        G[0, i] = co[i]
        G[8, i] = cf[i]
        for a in range(3):
            G[1 + a, i] = Fo[i, a]
            G[9 + a, i] = Ff[i, a]
    for i in range(3):
        s = p[i]
        for j in range(3):
            s += R[i, j] * cf[j]
        G[4, i] = s
        for a in range(3):
            s = 0.0
            for j in range(3):
                s += R[i, j] * Ff[j, a]
            G[5 + a, i] = s
    return mo, Ko, To, mf, Kf, Tf, dom


@kernel
def frame_rates(m, K, T, x, y, z, da, dx, dy, dz):
    """The rates of a Gauss frame ``(x, y, z)`` when its point moves by ``alpha' = da`` (2,):
    ``dx = sum_i m_i da_i (T_i y - K_0i z)``, ``dy = sum_i m_i da_i (-T_i x - K_1i z)``,
    ``dz = sum_i m_i da_i (K_0i x + K_1i y)`` (3,) each."""
    for k in range(3):
        dx[k] = 0.0
        dy[k] = 0.0
        dz[k] = 0.0
    for i in range(2):
        w = m[i] * da[i]
        for k in range(3):
            dx[k] += w * (T[i] * y[k] - K[0, i] * z[k])
            dy[k] += w * (-T[i] * x[k] - K[1, i] * z[k])
            dz[k] += w * (K[0, i] * x[k] + K[1, i] * y[k])


@kernel
def conditions(G, mo, Ko, To, mf, Kf, Tf, C, JC):
    """The common-normal conditions ``C`` (4, 1) and their Jacobian ``dC/dalpha`` (4, 4) from
    :func:`contact_geometry`'s ``G``."""
    xo, yo, zo = G[1], G[2], G[3]
    n = G[7]
    d = np.empty(3)
    for k in range(3):
        d[k] = G[4, k] - G[0, k]
    C[0, 0] = _dot3(d, xo)
    C[1, 0] = _dot3(d, yo)
    C[2, 0] = _dot3(n, xo)
    C[3, 0] = _dot3(n, yo)
    dx, dy, dz = np.empty(3), np.empty(3), np.empty(3)
    da = np.zeros(2)
    for i in range(2):  # object parameters: c_o moves along e_i, x_o and y_o turn
        da[0] = 1.0 if i == 0 else 0.0
        da[1] = 1.0 - da[0]
        frame_rates(mo, Ko, To, xo, yo, zo, da, dx, dy, dz)
        e = G[1 + i]
        JC[0, i] = -mo[i] * _dot3(e, xo) + _dot3(d, dx)
        JC[1, i] = -mo[i] * _dot3(e, yo) + _dot3(d, dy)
        JC[2, i] = _dot3(n, dx)
        JC[3, i] = _dot3(n, dy)
    for j in range(2):  # finger parameters: P moves along R e_j, n turns
        da[0] = 1.0 if j == 0 else 0.0
        da[1] = 1.0 - da[0]
        frame_rates(mf, Kf, Tf, G[5], G[6], G[7], da, dx, dy, dz)
        e = G[5 + j]
        JC[0, 2 + j] = mf[j] * _dot3(e, xo)
        JC[1, 2 + j] = mf[j] * _dot3(e, yo)
        JC[2, 2 + j] = _dot3(dz, xo)
        JC[3, 2 + j] = _dot3(dz, yo)


@kernel
def contact_solve(R, p, alpha, tol, maxit, G, C, JC):
    """Newton's method on the common-normal conditions from the start ``alpha`` (4,), which
    receives the solution; at it, ``G`` (12, 3) receives :func:`contact_geometry`, ``C`` (4, 1) and
    ``JC`` (4, 4) the conditions and their Jacobian. Steps are limited to :data:`MAX_STEP`; it stops
    when the largest step is below ``tol``. Returns ``(status, m_o, K_o, T_o, m_f, K_f, T_f)`` (the
    status of the module notes)."""
    status = NO_CONVERGENCE
    for _ in range(maxit):
        mo, Ko, To, mf, Kf, Tf, dom = contact_geometry(R, p, alpha, G)
        conditions(G, mo, Ko, To, mf, Kf, Tf, C, JC)
        for i in range(4):
            if not math.isfinite(C[i, 0]):
                return NOT_FINITE, mo, Ko, To, mf, Kf, Tf
        if not lu_solve(JC, C):
            return SINGULAR, mo, Ko, To, mf, Kf, Tf
        big = 0.0
        for i in range(4):
            if not math.isfinite(C[i, 0]):
                return SINGULAR, mo, Ko, To, mf, Kf, Tf
            big = max(big, abs(C[i, 0]))
        scale = MAX_STEP / big if big > MAX_STEP else 1.0
        for i in range(4):
            alpha[i] -= scale * C[i, 0]
        if big <= tol:
            status = 0
            break
    mo, Ko, To, mf, Kf, Tf, dom = contact_geometry(R, p, alpha, G)
    conditions(G, mo, Ko, To, mf, Kf, Tf, C, JC)
    if status == 0:
        if not dom > 0.0:
            status = OUT_OF_DOMAIN
        elif not _dot3(G[7], G[3]) < 0.0:
            status = WRONG_SIDE
    return status, mo, Ko, To, mf, Kf, Tf


@kernel
def contact_state(R, p, V, alpha, tol, maxit, rcond, eta, etad, A, b, gap):
    """The contact at the finger's pose ``(R, p)`` in the object's frame and body twist ``V`` (6,):
    solves for ``alpha`` (4,, the warm start, overwritten) and fills ``eta`` (5,), ``etad`` (5,),
    the rows ``A`` (4, 6) — normal, then the rolling rows ``x_o``, ``y_o`` and the spin — with their
    biases ``b`` (4,), and ``gap`` (1,) = ``H``. Returns a status code; a contact whose conditions'
    Jacobian has a singular value below ``rcond`` times its largest is singular."""
    G, C, JC = np.empty((12, 3)), np.empty((4, 1)), np.empty((4, 4))
    st, mo, Ko, To, mf, Kf, Tf = contact_solve(R, p, alpha, tol, maxit, G, C, JC)
    if st != 0:
        return st
    v, w = V[0:3], V[3:6]
    cf, xf, zf = G[8], G[9], G[11]
    wc, wz, wx = np.empty(3), np.empty(3), np.empty(3)
    _cross_into(w, cf, wc)
    _cross_into(w, zf, wz)
    _cross_into(w, xf, wx)
    Pd, nd = np.empty(3), np.empty(3)
    for i in range(3):
        s, t = 0.0, 0.0
        for j in range(3):
            s += R[i, j] * (v[j] + wc[j])
            t += R[i, j] * wz[j]
        Pd[i] = s
        nd[i] = t
    xo, yo, zo = G[1], G[2], G[3]
    rhs = np.empty((4, 1))
    rhs[0, 0] = -_dot3(Pd, xo)
    rhs[1, 0] = -_dot3(Pd, yo)
    rhs[2, 0] = -_dot3(nd, xo)
    rhs[3, 0] = -_dot3(nd, yo)
    U, sv, W = np.empty((4, 4)), np.empty(4), np.empty((4, 4))
    svd_jacobi(JC, U, sv, W)
    smin, smax = sv.min(), sv.max()
    if not smin > rcond * smax:  # a contact that is not isolated (K_f + R_psi K_o R_psi singular)
        return SINGULAR
    if not lu_solve(JC, rhs):
        return SINGULAR
    ao_d, af_d = rhs[0:2, 0].copy(), rhs[2:4, 0].copy()
    for i in range(4):
        eta[i] = alpha[i]
        etad[i] = rhs[i, 0]
    gap[0] = _dot3(G[4], zo) - _dot3(G[0], zo)
    xfw = G[5]
    ca, sb = _dot3(xfw, xo), -_dot3(xfw, yo)
    eta[4] = math.atan2(sb, ca)
    # rates of the frames: the object's from alpha_o', the finger's (object axes) from alpha_f' and w
    dxo, dyo, dzo = np.empty(3), np.empty(3), np.empty(3)
    frame_rates(mo, Ko, To, xo, yo, zo, ao_d, dxo, dyo, dzo)
    dxf, dyf, dzf = np.empty(3), np.empty(3), np.empty(3)
    frame_rates(mf, Kf, Tf, G[9], G[10], G[11], af_d, dxf, dyf, dzf)
    dxfw = np.empty(3)
    for i in range(3):
        s = 0.0
        for j in range(3):
            s += R[i, j] * (wx[j] + dxf[j])
        dxfw[i] = s
    dca = _dot3(dxfw, xo) + _dot3(xfw, dxo)
    dsb = -(_dot3(dxfw, yo) + _dot3(xfw, dyo))
    etad[4] = (ca * dsb - sb * dca) / (ca * ca + sb * sb)
    # rows in body axes and their rates: t_b = R^T t, t_b' = -w x t_b + R^T t'
    cfd = np.empty(3)
    for k in range(3):
        cfd[k] = mf[0] * af_d[0] * G[9, k] + mf[1] * af_d[1] * G[10, k]
    tb, tbd, tmp, tmp2 = np.empty(3), np.empty(3), np.empty(3), np.empty(3)
    for r in range(3):
        t = zo if r == 0 else (xo if r == 1 else yo)
        td = dzo if r == 0 else (dxo if r == 1 else dyo)
        for j in range(3):
            s, u = 0.0, 0.0
            for i in range(3):
                s += R[i, j] * t[i]
                u += R[i, j] * td[i]
            tb[j] = s
            tmp2[j] = u
        _cross_into(w, tb, tmp)
        for j in range(3):
            tbd[j] = tmp2[j] - tmp[j]
        _cross_into(cf, tb, tmp)
        for j in range(3):
            A[r, j] = tb[j]
            A[r, 3 + j] = tmp[j]
        # b = tb' . v + (cf' x tb + cf x tb') . w
        _cross_into(cfd, tb, tmp)
        _cross_into(cf, tbd, tmp2)
        b[r] = _dot3(tbd, v) + _dot3(tmp, w) + _dot3(tmp2, w)
        if r == 0:  # the spin row [0, n_b] and its bias n_b' . w
            for j in range(3):
                A[3, j] = 0.0
                A[3, 3 + j] = tb[j]
            b[3] = _dot3(tbd, w)
    for i in range(5):
        if not math.isfinite(etad[i]):
            return NOT_FINITE
    return 0


@kernel(inline="always")
def _cross_into(a, b, out):
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]


#: Status of :func:`surface_chart_eval`: the gap exceeds the chart's tolerance.
GAP_EXCEEDED = 6
#: Layout of :func:`surface_chart_eval`'s parameters: the object frame's rotation (9, row-major) and
#: origin (3), gap tolerance, Newton tolerance, iterations, rcond, the start ``alpha`` (4), and a flag:
#: 1 to keep the solution there as the next call's warm start (a data object's array), 0 to start
#: every call from the same ``alpha`` (a controller's fixed parameters: runs stay repeatable).
CHART_PARAMS = 21
#: Layout of :func:`surface_body_rows`'s parameters: the object frame's rotation (9, row-major) and
#: origin (3), Newton tolerance, iterations, rcond, the start ``alpha`` (4).
ROWS_PARAMS = 19


@kernel
def chart_jacobian(eta, J):
    """Placeholder: the chart's generated ``J(eta)`` (6, 5)."""
    raise NotImplementedError("bind with specialize(chart_jacobian=...)")


@kernel
def chart_jdot(eta, etad, jd):
    """Placeholder: the chart's generated ``Jdot(eta, eta') eta'`` (6,)."""
    raise NotImplementedError("bind with specialize(chart_jdot=...)")


@kernel
def surface_chart_eval(R, p, V, cp, eta, etad, J, jd):
    """The contact-coordinate chart of a body at the world pose ``(R, p)`` with body twist ``V``:
    ``eta``, ``eta'`` (5,), ``J`` (6, 5) and ``Jdot eta'`` (6,); ``cp`` as :data:`CHART_PARAMS` (with
    its flag set, the start receives the solution; it is left as it was when the solve fails).
    Returns a status code (the module's, or :data:`GAP_EXCEEDED`)."""
    Rr, pr = np.empty((3, 3)), np.empty(3)
    to_object(cp, R, p, Rr, pr)
    alpha = cp[16:20].copy()
    A, b, gap = np.empty((4, 6)), np.empty(4), np.empty(1)
    st = contact_state(Rr, pr, V, alpha, cp[13], int(cp[14]), cp[15], eta, etad, A, b, gap)
    if st == 0 and not abs(gap[0]) <= cp[12]:
        st = GAP_EXCEEDED
    if st != 0:
        return st
    if cp[20] != 0.0:
        for i in range(4):
            cp[16 + i] = alpha[i]
    chart_jacobian(eta, J)
    chart_jdot(eta, etad, jd)
    for i in range(6):
        if not math.isfinite(jd[i]):
            return NOT_FINITE
    return 0


@kernel(inline="always")
def _body_rows_from(R, p, V, rp, alpha, A, b):
    """:func:`surface_body_rows` from the start ``alpha`` (4,), which receives the solution."""
    Rr, pr = np.empty((3, 3)), np.empty(3)
    to_object(rp, R, p, Rr, pr)
    eta, etad, gap = np.empty(5), np.empty(5), np.empty(1)
    st = contact_state(Rr, pr, V, alpha, rp[12], int(rp[13]), rp[14], eta, etad, A, b, gap)
    if st != 0:
        for i in range(4):
            b[i] = np.nan
            for j in range(6):
                A[i, j] = np.nan
        return np.nan
    return gap[0]


@kernel
def surface_body_rows(R, p, V, rp, A, b):
    """The contact's four rows ``A`` (4, 6) and biases ``b`` (4,) on the body twist ``V`` at the world
    pose ``(R, p)``, and its gap (returned); ``rp`` as :data:`ROWS_PARAMS` (its start is not
    changed). A failed solve returns NaN and NaN rows (the simulator reports them)."""
    return _body_rows_from(R, p, V, rp, rp[15:19].copy(), A, b)


@kernel
def surface_body_rows_warm(R, p, V, rp, A, b):
    """:func:`surface_body_rows` that keeps a successful solve's ``alpha`` in ``rp[15:19]`` as the
    next call's start — for the simulator, which runs on its own copy of the parameters (a run's
    warm start; runs still repeat exactly)."""
    alpha = rp[15:19].copy()
    gap = _body_rows_from(R, p, V, rp, alpha, A, b)
    if gap == gap:  # not NaN: the solve succeeded
        for i in range(4):
            rp[15 + i] = alpha[i]
    return gap


@kernel(inline="always")
def _body_gap_from(R, p, rp, alpha):
    """:func:`surface_body_gap` from the start ``alpha`` (4,), which receives the solution."""
    Rr, pr = np.empty((3, 3)), np.empty(3)
    to_object(rp, R, p, Rr, pr)
    G, C, JC = np.empty((12, 3)), np.empty((4, 1)), np.empty((4, 4))
    st, _, _, _, _, _, _ = contact_solve(Rr, pr, alpha, rp[12], int(rp[13]), G, C, JC)
    if st != 0:
        return np.nan
    return _dot3(G[4], G[3]) - _dot3(G[0], G[3])


@kernel
def surface_body_gap(R, p, rp):
    """The contact's gap ``H`` at the world pose ``(R, p)`` (the solve alone: no rows, rates or
    conditioning check); ``rp`` as :data:`ROWS_PARAMS`. NaN when the solve fails."""
    return _body_gap_from(R, p, rp, rp[15:19].copy())


@kernel
def surface_body_gap_warm(R, p, rp):
    """:func:`surface_body_gap` that keeps a successful solve's ``alpha`` in ``rp[15:19]`` (as
    :func:`surface_body_rows_warm`)."""
    alpha = rp[15:19].copy()
    gap = _body_gap_from(R, p, rp, alpha)
    if gap == gap:
        for i in range(4):
            rp[15 + i] = alpha[i]
    return gap


@kernel
def body_surface_chart(q, v, cp, phi, phidot, J, jd):
    """:func:`surface_chart_eval` on a rigid body's configuration ``q = (p, quat)`` (7,) and twist, in
    the chart-kernel form of :func:`conmech.control.laws.hybrid_step`."""
    R = np.empty((3, 3))
    quat_rot_into(q[3:7], R)
    return surface_chart_eval(R, q[0:3], v, cp, phi, phidot, J, jd)


#: Layout of :func:`point_surface_row`'s parameters: the surface frame's rotation (9, row-major) and
#: origin (3), the closest point's start ``alpha`` (2), the Gauss–Newton tolerance and iterations,
#: the largest accepted ``|H|`` [m].
POINT_PARAMS = 17


@kernel(inline="always")
def _point_row_from(p, pd, pa, sp, alpha, out):
    """:func:`point_surface_row` from the start ``alpha`` (2,), which receives the closest point."""
    x, xd = np.empty(3), np.empty(3)
    for i in range(3):  # the point and its velocity in the surface's frame
        s = 0.0
        sd = 0.0
        for k in range(3):
            s += sp[3 * k + i] * (p[k] - sp[9 + k])
            sd += sp[3 * k + i] * pd[k]
        x[i] = s
        xd[i] = sd
    c, F, m, K, T = np.empty(3), np.empty((3, 3)), np.empty(2), np.empty((2, 2)), np.empty(2)
    scale = 1.0 + max(abs(x[0]), abs(x[1]), abs(x[2]))
    status = NO_CONVERGENCE
    for _ in range(int(sp[15])):  # Gauss-Newton on |x - c(alpha)|^2: (J^T J)^-1 J^T r, J = [m0 x, m1 y]
        obj_geometry(alpha, c, F, m, K, T)
        s0 = s1 = 0.0
        for i in range(3):
            s0 += (x[i] - c[i]) * F[i, 0]
            s1 += (x[i] - c[i]) * F[i, 1]
        d0, d1 = s0 / m[0], s1 / m[1]
        if not (math.isfinite(d0) and math.isfinite(d1)):
            return NOT_FINITE
        alpha[0] += d0
        alpha[1] += d1
        if max(abs(d0 * m[0]), abs(d1 * m[1])) < sp[14] * scale:
            status = 0
            break
    if status != 0:
        return status
    if not obj_geometry(alpha, c, F, m, K, T) > 0.0:
        return OUT_OF_DOMAIN
    H = 0.0
    t0 = t1 = 0.0
    for i in range(3):
        H += (x[i] - c[i]) * F[i, 2]
        t0 += F[i, 0] * xd[i]
        t1 += F[i, 1] * xd[i]
    if not abs(H) <= sp[16]:
        out[0] = H
        return GAP_EXCEEDED
    k00, k11, k01 = K[0, 0], K[1, 1], 0.5 * (K[0, 1] + K[1, 0])
    a00, a11, a01 = 1.0 + H * k00, 1.0 + H * k11, H * k01  # (I + H K) y = t
    det = a00 * a11 - a01 * a01
    y0 = (a11 * t0 - a01 * t1) / det
    y1 = (a00 * t1 - a01 * t0) / det
    quad = t0 * (k00 * y0 + k01 * y1) + t1 * (k01 * y0 + k11 * y1)
    out[0] = H
    acc = 0.0
    for i in range(3):  # the world normal R_s z
        n = sp[3 * i] * F[0, 2] + sp[3 * i + 1] * F[1, 2] + sp[3 * i + 2] * F[2, 2]
        out[1 + i] = n
        acc += n * pa[i]
    out[4] = acc + quad
    return 0


@kernel
def point_surface_row(p, pd, pa, sp, out):
    """A point held on a surface (:class:`conmech.backends.pinocchio.PointOnSurface`): from its world
    position ``p``, velocity ``pd`` and classical acceleration ``pa`` at zero joint acceleration
    (3,) each, and ``sp`` (:data:`POINT_PARAMS`: the surface's placement, the closest point's start,
    tolerance, iterations, the largest accepted distance), ``out`` (5,) receives::

        H = n . (x - c(alpha*)),  n (world, 3),  b = n . a_p + t^T K (I + H K)^-1 t

    the signed distance along the normal at the closest point ``alpha*`` (Gauss–Newton from the
    start), the normal, and the bias of the row ``A = n^T J_p`` (``t = (x . pdot, y . pdot)``, ``K``
    the curvature form at ``alpha*``). Returns 0, or the module's status (no convergence, not finite,
    outside the domain, or :data:`GAP_EXCEEDED` beyond the largest distance, ``out[0]`` then the
    distance). The start is not changed."""
    return _point_row_from(p, pd, pa, sp, sp[12:14].copy(), out)


@kernel
def point_surface_row_warm(p, pd, pa, sp, out):
    """:func:`point_surface_row` that keeps a successful solve's ``alpha`` in ``sp[12:14]`` as the next
    call's start (the simulator's own copy of the parameters)."""
    alpha = sp[12:14].copy()
    st = _point_row_from(p, pd, pa, sp, alpha, out)
    if st == 0:
        sp[12] = alpha[0]
        sp[13] = alpha[1]
    return st
