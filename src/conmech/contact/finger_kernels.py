"""The flat-fingertip-on-sphere chart (Example 3) as one kernel of the pose and the body twist.

``finger_chart_eval`` computes eta from the pose (contact normal ``-z`` of the tool, contact
point the foot of the sphere centre on the tool plane), ``eta'`` from the body twist
(contact-frame twist ``tw = Ad(p_f)^-1 V``; ``eta' = S_5^-1 tw_5`` with ``S = Ad^-1 J`` and the
rows without ``v_z`` — Montana's equations inverted), ``J`` and ``Jdot eta'``. The three
geometry functions (the sphere's Gauss frame ``F(u, v)``, ``J(eta)`` and ``Jdot(eta, eta') eta'``)
are the placeholders below, bound by :meth:`conmech.compile.Kernel.specialize` to kernels
generated from the chart's SymPy expressions (:meth:`conmech.contact.charts.FingerOnSphereChart.kernels`).

Status codes: 0 ok, 1 gap beyond tolerance, 2 latitude at a pole, 3 contact off the
fingertip disc, 4 non-finite.
"""

from __future__ import annotations

import math

import numpy as np

from ..compile import kernel
from ..geometry.se3 import quat_rot_into
from ..linalg import lu_solve
from .solve import chart_jacobian, chart_jdot  # the placeholders, shared with the surface charts

__all__ = ["finger_chart_eval", "finger_chart_params", "body_chart", "GAP", "POLE", "OFF_DISC", "NOT_FINITE"]

GAP, POLE, OFF_DISC, NOT_FINITE = 1, 2, 3, 4


@kernel
def sphere_frame(ao, F):
    """Placeholder: the object's Gauss frame ``F(u, v)`` (3, 3)."""
    raise NotImplementedError("bind with specialize(sphere_frame=...)")


@kernel(error_model="numpy")
def finger_chart_eval(R, p, V, center, rho, gap_tol, lat_max, finger_r,
                      eta, etad, J, jd):
    """eta, eta', J (6, 5) and ``Jdot eta'`` (6,) of the flat fingertip on the sphere from the pose
    ``(R, p)`` and the body twist ``V``; returns a status code (see the module notes)."""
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
    if not lu_solve(S5, tw5):
        return 4
    for i in range(5):
        etad[i] = tw5[i, 0]
    chart_jdot(eta, etad, jd)
    for i in range(6):
        if not math.isfinite(jd[i]):
            return 4
    return 0


@kernel
def pose_chart_eval(R, p, V, center, rho, gap_tol, lat_max, finger_r, eta, etad, J, jd):
    """Placeholder: a specialized :func:`finger_chart_eval` (``specialize(pose_chart_eval=...)``)."""
    raise NotImplementedError("bind with specialize(pose_chart_eval=...)")


@kernel
def body_chart(q, v, cp, phi, phidot, J, jd):
    """The chart on a rigid body's configuration ``q = (p, quat)`` (7,) and twist ``v`` (6,), in the
    chart-kernel form of :func:`conmech.control.laws.hybrid_step`; ``cp = (centre (3), rho,
    gap_tol, lat_max, finger_r)``."""
    R = np.empty((3, 3))
    quat_rot_into(q[3:7], R)
    return pose_chart_eval(R, q[0:3], v, cp[0:3], cp[3], cp[4], cp[5], cp[6], phi, phidot, J, jd)


@kernel
def finger_chart_params(R, p, V, cp, eta, etad, J, jd):
    """A specialized :func:`finger_chart_eval` on one parameter array ``cp = (centre (3), rho,
    gap_tol, lat_max, finger_r)``: the contact-chart kernel form of
    :mod:`conmech.backends.arm_kernels` (``specialize(pose_chart_eval=...)``)."""
    return pose_chart_eval(R, p, V, cp[0:3], cp[3], cp[4], cp[5], cp[6], eta, etad, J, jd)
