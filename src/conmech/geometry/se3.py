"""SE(3) utilities: hat maps, exponentials, adjoints, unit quaternions.

Conventions: a twist is ``V = (v, omega)`` (linear part first), a wrench ``F = (f, tau)``;
body velocity ``V^b`` satisfies ``gdot = g V^b^``. Quaternions are ``(w, x, y, z)``.
"""

from __future__ import annotations

import math

import numpy as np

from ..compile import kernel

__all__ = [
    "to_object",
    "cross3",
    "hat",
    "so3_exp",
    "ad",
    "ad_star",
    "adjoint",
    "free_motions_defect",
    "quat_to_rot",
    "quat_rot_into",
    "rot_to_quat",
    "quat_mul",
    "quat_mul_into",
    "quat_exp_into",
    "quat_exp_update",
    "euler_zyx_row",
    "free_body_pose",
]


def cross3(a, b) -> np.ndarray:
    """``a x b`` for two 3-vectors (no broadcasting): about 20x faster than ``np.cross`` at
    this size, which matters in the per-step rigid-body and contact code."""
    a0, a1, a2 = a.tolist() if isinstance(a, np.ndarray) else a
    b0, b1, b2 = b.tolist() if isinstance(b, np.ndarray) else b
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def hat(w) -> np.ndarray:
    """``hat(w) x = w x x``, shape (3, 3)."""
    w = np.asarray(w, float)
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def so3_exp(w) -> np.ndarray:
    """Rodrigues' formula ``exp(hat(w))``."""
    w = np.asarray(w, float)
    th = float(np.linalg.norm(w))
    W = hat(w)
    if th < 1e-8:
        return np.eye(3) + W + 0.5 * W @ W
    return np.eye(3) + np.sin(th) / th * W + (1 - np.cos(th)) / th**2 * W @ W


def ad(V) -> np.ndarray:
    """``ad_V`` (6, 6) for ``V = (v, omega)``: ``[[hat(w), hat(v)], [0, hat(w)]]``."""
    v, w = np.asarray(V[:3], float), np.asarray(V[3:], float)
    out = np.zeros((6, 6))
    out[:3, :3] = hat(w)
    out[:3, 3:] = hat(v)
    out[3:, 3:] = hat(w)
    return out


def ad_star(V, P) -> np.ndarray:
    """``ad*_V P = ad_V^T P`` for a momentum/wrench ``P = (p, l)``: ``(-w x p, -v x p - w x l)``."""
    v, w = np.asarray(V[:3], float), np.asarray(V[3:], float)
    p, l = np.asarray(P[:3], float), np.asarray(P[3:], float)
    return np.concatenate((-cross3(w, p), -cross3(v, p) - cross3(w, l)))


def free_motions_defect(S, *, world: bool = False) -> float:
    """How far the free motions ``ker S`` of a frame restricted by ``S V = 0`` are from closing under
    the Lie bracket: 0 (to round-off) iff they form a subalgebra, i.e. iff the constraint is
    holonomic (Frobenius: a constant basis on left- or right-invariant twists gives an involutive
    distribution exactly when its span is closed under the bracket).

    Parameters
    ----------
    S : array_like (r, 6)
        The restricted twist directions (full row rank), on ``V = (v, omega)``.
    world : bool
        False: ``V`` is the frame's twist in its own axes (the bracket of se(3), ``[X, Y] = ad_X Y``);
        True: the origin's velocity and the angular velocity in world axes (the group R^3 x SO(3):
        ``[X, Y] = (0, w_X x w_Y)``).

    Returns
    -------
    float
        ``max |N [f_i, f_j]|`` over an orthonormal basis ``f`` of ``ker S`` (``N`` an orthonormal basis
        of the row space of ``S``): the part of the brackets that leaves the free motions.
    """
    S = np.asarray(S, dtype=float)
    if S.ndim != 2 or S.shape[1] != 6 or not 1 <= S.shape[0] <= 6 or not np.all(np.isfinite(S)):
        from ..errors import ShapeError

        raise ShapeError(f"S must be 1 to 6 finite rows of 6, got shape {S.shape}")
    _, sv, Vt = np.linalg.svd(S)
    r = S.shape[0]
    if not sv[-1] > 1e-12 * sv[0]:
        raise ValueError(f"S must have full row rank (singular values {sv.tolist()})")
    N, F = Vt[:r], Vt[r:]
    worst = 0.0
    for i in range(F.shape[0]):
        for j in range(i + 1, F.shape[0]):
            x, y = F[i], F[j]
            br = np.concatenate((np.zeros(3), cross3(x[3:], y[3:]))) if world else ad(x) @ y
            worst = max(worst, float(np.abs(N @ br).max()))
    return worst


def adjoint(R, p) -> np.ndarray:
    """``Ad_g`` (6, 6) of ``g = (R, p)`` acting on twists ``(v, omega)``."""
    out = np.zeros((6, 6))
    out[:3, :3] = R
    out[:3, 3:] = hat(p) @ R
    out[3:, 3:] = R
    return out


@kernel(inline="always")
def quat_rot_into(qt, R):
    """Fill ``R`` (3, 3) with the rotation matrix of the unit quaternion ``qt = (w, x, y, z)``."""
    w, x, y, z = qt[0], qt[1], qt[2], qt[3]
    R[0, 0] = 1 - 2 * (y * y + z * z)
    R[0, 1] = 2 * (x * y - w * z)
    R[0, 2] = 2 * (x * z + w * y)
    R[1, 0] = 2 * (x * y + w * z)
    R[1, 1] = 1 - 2 * (x * x + z * z)
    R[1, 2] = 2 * (y * z - w * x)
    R[2, 0] = 2 * (x * z - w * y)
    R[2, 1] = 2 * (y * z + w * x)
    R[2, 2] = 1 - 2 * (x * x + y * y)


def quat_to_rot(qt) -> np.ndarray:
    """Rotation matrix (3, 3) of a unit quaternion ``(w, x, y, z)`` (:func:`quat_rot_into`)."""
    R = np.empty((3, 3))
    quat_rot_into.py_func(np.asarray(qt, dtype=float), R)
    return R


def rot_to_quat(R) -> np.ndarray:
    """Unit quaternion ``(w, x, y, z)`` with ``w >= 0`` of a rotation matrix (Shepperd)."""
    R = np.asarray(R, float)
    tr = np.trace(R)
    if tr > 0:
        s = 2.0 * np.sqrt(1.0 + tr)
        q = np.array([0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s])
    else:
        i = int(np.argmax(np.diag(R)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + R[i, i] - R[j, j] - R[k, k])
        q = np.empty(4)
        q[0] = (R[k, j] - R[j, k]) / s
        q[1 + i] = 0.25 * s
        q[1 + j] = (R[j, i] + R[i, j]) / s
        q[1 + k] = (R[k, i] + R[i, k]) / s
    q /= np.linalg.norm(q)
    return q if q[0] >= 0 else -q


@kernel(inline="always")
def quat_mul_into(a, b, out):
    """``out = a * b`` (Hamilton product of quaternions ``(w, x, y, z)``, all (4,))."""
    w1, x1, y1, z1 = a[0], a[1], a[2], a[3]
    w2, x2, y2, z2 = b[0], b[1], b[2], b[3]
    out[0] = w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2
    out[1] = w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2
    out[2] = w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2
    out[3] = w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2


@kernel(inline="always")
def quat_exp_into(qt, w, dt, out):
    """``out = qt * exp(w dt / 2)`` (a body-frame rotation increment), renormalized (all (4,), w (3,))."""
    nw = math.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2])
    th = nw * dt
    dq = np.empty(4)
    if th < 1e-12:
        dq[0], dq[1], dq[2], dq[3] = 1.0, 0.5 * dt * w[0], 0.5 * dt * w[1], 0.5 * dt * w[2]
    else:
        sh = math.sin(0.5 * th) / nw
        dq[0], dq[1], dq[2], dq[3] = math.cos(0.5 * th), sh * w[0], sh * w[1], sh * w[2]
    quat_mul_into(qt, dq, out)
    s = math.sqrt(out[0] * out[0] + out[1] * out[1] + out[2] * out[2] + out[3] * out[3])
    for i in range(4):
        out[i] /= s


def quat_mul(a, b) -> np.ndarray:
    """Hamilton product ``a * b`` (:func:`quat_mul_into`)."""
    out = np.empty(4)
    quat_mul_into.py_func(np.asarray(a, dtype=float), np.asarray(b, dtype=float), out)
    return out


def quat_exp_update(qt, w, dt) -> np.ndarray:
    """``q * exp(w dt / 2)`` (body-frame rotation increment), renormalized (:func:`quat_exp_into`)."""
    out = np.empty(4)
    quat_exp_into.py_func(np.asarray(qt, dtype=float), np.asarray(w, dtype=float), float(dt), out)
    return out


@kernel(inline="always")
def to_object(cp, R, p, Rr, pr):
    """The pose ``(R, p)`` (world) in the frame whose rotation (row-major) and origin are
    ``cp[0:9]`` and ``cp[9:12]`` (an object's frame, a weld's target): ``Rr = R_O^T R``,
    ``pr = R_O^T (p - p_O)``."""
    for i in range(3):
        s = 0.0
        for k in range(3):
            s += cp[3 * k + i] * (p[k] - cp[9 + k])
        pr[i] = s
        for j in range(3):
            s = 0.0
            for k in range(3):
                s += cp[3 * k + i] * R[k, j]
            Rr[i, j] = s


@kernel(inline="always")
def euler_zyx_row(R, Ja, vf, af, idx, row):
    """One Z-Y-X Euler angle of a frame and its derivatives: with the frame's world rotation
    ``R = R_z(yaw) R_y(pitch) R_x(roll)`` (3, 3), its LOCAL Jacobian ``Ja`` (6, n), velocity ``vf``
    and spatial acceleration at zero joint acceleration ``af`` (6,: linear, angular), fills ``row``
    (n,) with the angle's gradient ``d angle / d v`` and returns ``(angle, Jdot_s v)`` for
    ``idx`` 0 (yaw, in ``(-pi, pi]``), 1 (pitch, in ``[-pi/2, pi/2]``) or 2 (roll, in ``(-pi, pi]``).

    With the world angular velocity ``w = R w_l = E(yaw, pitch) (yawdot, pitchdot, rolldot)`` and
    ``u = c_y w_x + s_y w_y`` (``c_y = cos yaw``, ``c_p = cos pitch``, ...)::

        rolldot = u / c_p,    pitchdot = -s_y w_x + c_y w_y,    yawdot = w_z + s_p rolldot

    and, differentiated (``alpha = R a_l`` the world angular acceleration)::

        rollddot  = (c_y alpha_x + s_y alpha_y + yawdot pitchdot + s_p pitchdot rolldot) / c_p
        pitchddot = -s_y alpha_x + c_y alpha_y - yawdot u
        yawddot   = alpha_z + c_p pitchdot rolldot + s_p rollddot

    The rows are singular at ``pitch = +-pi/2`` (gimbal lock: ``1 / c_p``).
    """
    n = row.shape[0]
    yaw = np.arctan2(R[1, 0], R[0, 0])
    pitch = np.arctan2(-R[2, 0], np.sqrt(R[0, 0] * R[0, 0] + R[1, 0] * R[1, 0]))
    cy, sy, cp, sp = np.cos(yaw), np.sin(yaw), np.cos(pitch), np.sin(pitch)
    w = np.zeros(3)
    al = np.zeros(3)
    for r in range(3):
        for c in range(3):
            w[r] += R[r, c] * vf[3 + c]
            al[r] += R[r, c] * af[3 + c]
    u = cy * w[0] + sy * w[1]
    rolld = u / cp
    pitchd = -sy * w[0] + cy * w[1]
    yawd = w[2] + sp * rolld
    rolldd = (cy * al[0] + sy * al[1] + yawd * pitchd + sp * pitchd * rolld) / cp
    for j in range(n):
        jx = R[0, 0] * Ja[3, j] + R[0, 1] * Ja[4, j] + R[0, 2] * Ja[5, j]
        jy = R[1, 0] * Ja[3, j] + R[1, 1] * Ja[4, j] + R[1, 2] * Ja[5, j]
        if idx == 1:
            row[j] = -sy * jx + cy * jy
        else:
            ju = (cy * jx + sy * jy) / cp
            if idx == 2:
                row[j] = ju
            else:
                row[j] = R[2, 0] * Ja[3, j] + R[2, 1] * Ja[4, j] + R[2, 2] * Ja[5, j] + sp * ju
    if idx == 1:
        return pitch, -sy * al[0] + cy * al[1] - yawd * u
    if idx == 2:
        return np.arctan2(R[2, 1], R[2, 2]), rolldd
    return yaw, al[2] + cp * pitchd * rolld + sp * rolldd


@kernel
def free_body_pose(q7, v6, phi, phidot, Js, top):
    """The pose coordinates of a free body (a free flyer at the world's origin) and their
    derivatives: from its configuration ``q7`` (position, quaternion ``x y z w``: Pinocchio's) and
    its velocity ``v6 = (R^T pdot, w_b)`` (its origin's velocity and angular velocity in its axes),
    ``phi = (p, yaw, pitch, roll)`` (6,) with ``R = R_z(yaw) R_y(pitch) R_x(roll)``,
    ``phidot = Js v6``, the rows ``Js`` (6, 6) and ``top = Jdot_s v6`` (6,), so that
    ``phiddot = Js a + top`` for the body's acceleration ``a = dv6/dt``.

    The position rows are ``R`` (``pdot = R v_l``) with ``top = R (w_b x v_l)``; the angle rows
    are :func:`euler_zyx_row`'s with the body's own LOCAL Jacobian (the identity) and zero
    spatial acceleration at ``a = 0``. Returns 0, or 1 where ``Js`` is singular (pitch = +-pi/2).
    """
    qt = np.empty(4)
    qt[0] = q7[6]
    qt[1] = q7[3]
    qt[2] = q7[4]
    qt[3] = q7[5]
    R = np.empty((3, 3))
    quat_rot_into(qt, R)
    eye = np.zeros((6, 6))
    for i in range(6):
        eye[i, i] = 1.0
    zero = np.zeros(6)
    c = np.empty(3)
    c[0] = v6[4] * v6[2] - v6[5] * v6[1]
    c[1] = v6[5] * v6[0] - v6[3] * v6[2]
    c[2] = v6[3] * v6[1] - v6[4] * v6[0]
    for r in range(3):
        phi[r] = q7[r]
        t = 0.0
        for j in range(6):
            Js[r, j] = 0.0
        for j in range(3):
            Js[r, j] = R[r, j]
            t += R[r, j] * c[j]
        top[r] = t
    for i in range(3):
        ang, jd = euler_zyx_row(R, eye, v6, zero, i, Js[3 + i])
        phi[3 + i] = ang
        top[3 + i] = jd
    for r in range(6):
        s = 0.0
        for j in range(6):
            s += Js[r, j] * v6[j]
        phidot[r] = s
    cp = math.sqrt(R[0, 0] * R[0, 0] + R[1, 0] * R[1, 0])
    return 0 if cp > 1e-9 else 1
