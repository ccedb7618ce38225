"""Compiled evaluation of the flat-fingertip-on-sphere chart, alone and composed with an arm.

The generated module holds the chart's symbolic ``J(eta)`` (6, 5), ``Jdot(eta, eta') eta'``
(6,) and the sphere's Gauss frame (numba fillers from SymPy, cached on disk) and two kernels
written out here:

- ``chart_eval(R, p, V, ...)``: eta from the pose (contact normal ``-z`` of the tool, contact
  point the foot of the sphere centre on the tool plane), ``eta'`` from the body twist
  (contact-frame twist ``tw = Ad(p_f)^-1 V``; ``eta' = S_5^-1 tw_5`` with ``S = Ad^-1 J`` and
  the rows without ``v_z`` — Montana's equations inverted, the same numbers as
  :meth:`conmech.contact.montana.ContactPair.rates`), ``J`` and ``Jdot eta'``;
- ``arm_chart_eval(R, p, Ja, a, qd, ...)``: the same with ``V = J_a qdot``, then
  ``dq/deta = J_a^-1 J`` and ``J_a^-1 (Jdot eta' - a)``, and ``cond(J_a)`` (from the
  eigenvalues of ``J_a^T J_a``);
- ``arm_tree_chart_eval(q, qd, ptree, frame, ...)``: the same with the tool frame's pose,
  Jacobian and acceleration from :mod:`conmech._jit.tree` (no Pinocchio call);
- ``arm_hybrid_step(...)``: a whole step of the hybrid position/force law for such an arm
  (model terms, chart, measured multipliers, force integral, eq. 20) in one call — what
  :class:`conmech.control.hybrid.HybridPositionForceController` runs when its model and chart
  offer it (:meth:`conmech.backends.arm_chart.ArmContactChart.fused_hybrid`).

Status codes: 0 ok, 1 gap beyond tolerance, 2 latitude at a pole, 3 contact off the
fingertip disc, 4 non-finite, 5 arm Jacobian beyond cond_max (the Python caller re-evaluates on the reference
path, which raises the descriptive error).
"""

from __future__ import annotations

import sympy as sp

from .codegen import _DECORATOR, _HEADER, compile_module, filler_source

_KERNELS = '''
@numba.njit(cache=True, error_model='numpy')
def chart_eval(R, p, V, center, rho, gap_tol, lat_max, finger_r, eta, etad, J, jd):
    d0 = -(R[0, 0] * (p[0] - center[0]) + R[1, 0] * (p[1] - center[1]) + R[2, 0] * (p[2] - center[2]))
    d1 = -(R[0, 1] * (p[0] - center[0]) + R[1, 1] * (p[1] - center[1]) + R[2, 1] * (p[2] - center[2]))
    d2 = -(R[0, 2] * (p[0] - center[0]) + R[1, 2] * (p[1] - center[1]) + R[2, 2] * (p[2] - center[2]))
    if not abs(d2 - rho) <= gap_tol:
        return 1
    nz = min(1.0, max(-1.0, -R[2, 2]))
    uo = math.asin(nz)
    vo = math.atan2(R[1, 2], -R[0, 2])
    if not abs(uo) < lat_max:
        return 2
    if not math.hypot(d0, d1) < finger_r:
        return 3
    ao = np.empty(2)
    ao[0] = uo
    ao[1] = vo
    F = np.empty((3, 3))
    sphere_frame(ao, F)
    rc00 = F[0, 0] * R[0, 0] + F[1, 0] * R[1, 0] + F[2, 0] * R[2, 0]
    rc01 = F[0, 0] * R[0, 1] + F[1, 0] * R[1, 1] + F[2, 0] * R[2, 1]
    eta[0] = uo
    eta[1] = vo
    eta[2] = d0
    eta[3] = d1
    eta[4] = math.atan2(-rc01, rc00)
    chart_jacobian(eta, J)
    S5 = np.empty((5, 5))
    tw5 = np.empty((5, 1))
    for c in range(5):  # S = Ad(p_f)^-1 J: v - p_f x w, w;  rows (v_x, v_y, w_x, w_y, w_z)
        S5[0, c] = J[0, c] - d1 * J[5, c]
        S5[1, c] = J[1, c] + d0 * J[5, c]
        S5[2, c] = J[3, c]
        S5[3, c] = J[4, c]
        S5[4, c] = J[5, c]
    tw5[0, 0] = V[0] - d1 * V[5]
    tw5[1, 0] = V[1] + d0 * V[5]
    tw5[2, 0] = V[3]
    tw5[3, 0] = V[4]
    tw5[4, 0] = V[5]
    if not gauss_solve(S5, tw5):
        return 4
    for i in range(5):
        etad[i] = tw5[i, 0]
    chart_jdot(eta, etad, jd)
    for i in range(6):
        if not math.isfinite(jd[i]):
            return 4
    return 0


@numba.njit(cache=True, error_model='numpy')
def arm_chart_eval(R, p, Ja, a, qd, center, rho, gap_tol, lat_max, finger_r, cond_max, eta, etad, Jq, jdq,
                   info):
    ev = np.linalg.eigvalsh(Ja.T @ Ja)  # cond(J_a)^2 = l_max / l_min (SVD costs 3x more here;
    info[0] = math.sqrt(ev[5] / ev[0]) if ev[0] > 0 else np.inf  # exact to ~eps cond^2 relative)
    if not info[0] < cond_max:
        return 5
    V = Ja @ qd
    J = np.empty((6, 5))
    jd = np.empty(6)
    st = chart_eval(R, p, V, center, rho, gap_tol, lat_max, finger_r, eta, etad, J, jd)
    if st != 0:
        return st
    rhs = np.empty((6, 6))
    for i in range(6):
        for c in range(5):
            rhs[i, c] = J[i, c]
        rhs[i, 5] = jd[i] - a[i]
    Jc = np.empty((6, 6))
    for i in range(6):
        for c in range(6):
            Jc[i, c] = Ja[i, c]
    if not gauss_solve(Jc, rhs):
        return 5
    for i in range(6):
        for c in range(5):
            Jq[i, c] = rhs[i, c]
        jdq[i] = rhs[i, 5]
    return 0


@numba.njit(cache=True, error_model='numpy')
def arm_tree_chart_eval(q, qd, ptree, fr, center, rho, gap_tol, lat_max, finger_r, cond_max, eta, etad, Jq, jdq,
                        info):
    """arm_chart_eval with the frame kinematics from conmech's tree kernels (one call)."""
    R = np.empty((3, 3))
    t = np.empty(3)
    Ja = np.empty((6, q.shape[0]))
    vf = np.empty(6)
    af = np.empty(6)
    tree_frame(q, qd, ptree, fr, R, t, Ja, vf, af)
    return arm_chart_eval(R, t, Ja, af, qd, center, rho, gap_tol, lat_max, finger_r, cond_max, eta, etad, Jq, jdq,
                          info)


@numba.njit(cache=True, error_model='numpy')
def arm_hybrid_step(q, qd, ptree, fr, cfg, pos_d, vel_d, acc_d, per, Kp, Kv, KI, integral, f_meas, lam_d, dt,
                    out, Pw):
    """One step of the unified hybrid law (eqs. 18-20) for an arm with the flat tool on the sphere,
    fused: model terms (tree), eta-chart, measured lambda, force integral, law.

    cfg = (centre (3), rho, gap_tol, lat_max, finger_r, cond_max, screen); per (m,): the period of
    each chart coordinate (0: not periodic). ``integral`` is updated in place only on success.
    out = (tau_pos (n), tau_force (n), e (5), edot (5), lam_meas (k), phi (5), cond (1)).
    """
    n = q.shape[0]
    k = lam_d.shape[0]
    M = np.empty((n, n))
    h = np.empty(n)
    A = np.empty((k, n))
    b = np.empty(k)
    WR, WV, WT = workspace(n)  # one forward pass for the model terms and the chart's frame
    tree_dynamics(q, qd, ptree, M, h, WR, WV, WT)
    constraint_rows(qd, ptree, WR, WV, WT, A, b)
    R = np.empty((3, 3))
    t = np.empty(3)
    Ja = np.empty((6, n))
    vf = np.empty(6)
    af = np.empty(6)
    frame_terms(ptree, fr, 0, WR[0], WV[0], WV[2], WV[3], WV[4], WV[5], R, t, Ja, vf, af, WT)
    eta = np.empty(5)
    etad = np.empty(5)
    Jq = np.empty((n, 5))
    jd = np.empty(n)
    info = np.empty(1)
    st = arm_chart_eval(R, t, Ja, af, qd, cfg[0:3], cfg[3], cfg[4], cfg[5], cfg[6], cfg[7], eta, etad, Jq, jd, info)
    out[2 * n + 10 + k + 5] = info[0]
    if st != 0:
        return st
    e = np.empty(5)
    ed = np.empty(5)
    for i in range(5):
        x = eta[i] - pos_d[i]
        if per[i] > 0.0:
            x = (x + 0.5 * per[i]) % per[i] - 0.5 * per[i]
        e[i] = x
        ed[i] = etad[i] - vel_d[i]
    a = acc_d - Kv @ ed - Kp @ e
    lam = np.empty(k)
    st = force_coordinates(A, f_meas, lam, cfg[8])
    if st != 0:
        return 10 + st
    newint = integral + (lam - lam_d) * dt
    mu = KI @ newint - lam_d
    tp = np.empty(n)
    tf = np.empty(n)
    st = hybrid_law(M, h, np.zeros(n), A, Jq, jd, a, mu, tp, tf, Pw, cfg[8])
    if st != 0:
        return 10 + st
    for i in range(k):
        integral[i] = newint[i]
        out[2 * n + 10 + i] = lam[i]
    for i in range(n):
        out[i] = tp[i]
        out[n + i] = tf[i]
    for i in range(5):
        out[2 * n + i] = e[i]
        out[2 * n + 5 + i] = ed[i]
        out[2 * n + 10 + k + i] = eta[i]
    return 0
'''


def compile_sphere_chart(chart):
    """The compiled module for a :class:`~conmech.contact.charts.FingerOnSphereChart`."""
    eta = sp.symbols("u_o v_o u_f v_f psi", real=True)
    etad = sp.symbols("u_o_dot v_o_dot u_f_dot v_f_dot psi_dot", real=True)
    obj = chart.pair.obj
    src = (_HEADER + "from conmech._jit.kernels import force_coordinates, gauss_solve, hybrid_law\n"
           + "from conmech._jit.tree import constraint_rows, frame_terms, tree_dynamics, tree_frame, workspace\n\n"
           + _DECORATOR + filler_source("sphere_frame", [("ao", [obj.u, obj.v])], [("F", obj.frame_sym)]) + "\n\n"
           + _DECORATOR + filler_source("chart_jacobian", [("eta", eta)], [("J", chart.J_sym)]) + "\n\n"
           + _DECORATOR + filler_source("chart_jdot", [("eta", eta), ("etad", etad)], [("jd", chart.Jdot_sym)])
           + "\n\n" + _KERNELS)
    return compile_module("sphere_chart", src)
