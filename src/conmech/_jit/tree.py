"""numba rigid-body algorithms for kinematic trees of revolute, prismatic, continuous and
free-flyer joints (the simulator's hot path for :class:`conmech.backends.pinocchio.PinocchioSystem`).

Pinocchio stays the reference (the tests compare every output with it to round-off); these
kernels exist because a Python call into Pinocchio costs microseconds each, and one RK4
period needs several. Conventions are Pinocchio's: body frames = joint frames, motions and
forces (linear, angular), ``liMi = placement * joint(q)``, ``M qdd + h = tau``.

The model is packed into one float vector ``p`` (:func:`conmech.backends.pinocchio.pack_tree`):

- ``p[0]`` body count ``nb``; ``p[1:4]`` gravity (linear, world);
  ``p[4]`` constraint count ``nc``; ``p[5]`` the time (:data:`TIME`; moving constraints);
- body ``i`` at ``8 + 32 i`` — one body per velocity coordinate, so ``v[i]``, ``h[i]`` and
  column ``i`` of ``M`` and of a Jacobian are body ``i``'s: parent (-1 = universe), type
  (0 revolute, 1 prismatic), axis (3), placement rotation (9, row-major) and translation (3),
  mass, com (3), rotational inertia about the com (9), the index of its joint's first coordinate
  in ``q`` and the joint's form (:data:`IDX_Q`, :data:`FORM`: a free flyer is six bodies on one
  pose, ``q`` holding its position and quaternion);
- constraint ``c`` at ``8 + 32 nb + 64 c``: kind (1 point fixed, 2 flat tool on a sphere,
  3 planar contact, 4 loop closure, 5 axis alignment, 6 weld loop closure, 7 flat tool on a
  cylinder, 8 point on a surface, 9 a finger surface sliding on a surface, 10 its rolling rows,
  11 a frame welded to the world, 12 a point on a sphere, 13 the tool axis along a sphere's
  normal, 14 two spheres rolling on each other, 15 a flat tool on a moving sphere, 16 a frame's
  motion restricted by a basis), frame's parent body, frame placement (9 + 3), parameters
  (target (3) | the frame motion's mode (1: world axes, + 2: holonomic), row count r, target placement
  (9 + 3) and basis (r x 6, row-major) |
  centre (3), radius | the same, then the centre's velocity (3) and sway (amplitude, omega, phase:
  3 each; :func:`sphere_trajectory`) | normal (3), offset | the cylinder (:data:`CYLINDER`) | the
  surface's placement and its solve's settings (:data:`conmech.contact.solve.POINT_PARAMS`; the
  surface's kernel is bound to the placeholder :func:`point_surface`, or ``point_surface_1`` for a
  model's second surface: :data:`SLOT`) | the surface pair's (:data:`PAIR`; the pair's kernels
  bound to :func:`surface_rows` and :func:`surface_gap`, or ``surface_rows_1`` and
  ``surface_gap_1`` for a model's second pair) | the
  weld's target placement (9 + 3) | the sphere's centre (3) and radius (a point on a sphere; the
  centre alone for the tool axis) | the two radii, whether the spheres may spin (1) or not (0)
  and the second sphere's frame block (body (-1: the world), rotation (9), translation (3)) | the
  second point's body and its position in that body (1 + 3): a loop closure's two points are frame origins, the anchors
  folded into the placements, and its rows are world-aligned, first point minus second | the
  second body (-1: the world), its axis in that body (3) and the first frame's two axis normals
  (3 + 3): an axis alignment | the second frame's body and placement (1 + 9 + 3): a weld, the
  target placement folded into the first frame's).

Algorithms: forward kinematics; recursive Newton–Euler with ``qdd = 0`` for ``h = C + N``;
the composite-rigid-body algorithm for ``M``; frame Jacobian (LOCAL) and the frame's
spatial acceleration at ``qdd = 0`` (``Jdot v``), the classical one for point constraints.
"""

from __future__ import annotations

import math

import numpy as np

from ..compile import kernel
from ..dynamics.constrained import constrained_accel
from ..geometry.se3 import quat_exp_into, quat_mul_into, quat_rot_into, to_object
from ..linalg import workspace as constraint_workspace

BODY, CONS, HEAD = 32, 64, 8
POINT_FIXED, FLAT_TOOL_ON_SPHERE, PLANAR_CONTACT, LOOP_CONNECT, AXIS_ALIGNMENT, LOOP_WELD = 1, 2, 3, 4, 5, 6
FLAT_TOOL_ON_CYLINDER, POINT_ON_SURFACE, SURFACE_ON_SURFACE, ROLLING_ON_SURFACE = 7, 8, 9, 10
FRAME_MOTION = 16
FRAME_WELDED, POINT_ON_SPHERE, TOOL_AXIS_ALONG_NORMAL, ROLLING_SPHERES, MOVING_FLAT_TOOL_ON_SPHERE = 11, 12, 13, 14, 15
#: The slot of the time ``t`` in the packed parameters (a model with a moving constraint: the
#: simulator and the controllers write it into their own copies).
TIME = 5
#: Floats of a surface pair's parameters in a constraint block
#: (:data:`conmech.contact.solve.ROWS_PARAMS`: the object's placement, the solve's settings, its
#: start); the first ``PAIR_KEY`` of them (all but the start) say which pair and solve a block is.
PAIR, PAIR_KEY = 19, 15
#: Index in a constraint block of the surface kinds' kernel slot: 0 (``point_surface``,
#: ``surface_rows``, ``surface_gap``) or 1 (``point_surface_1``, ``surface_rows_1``,
#: ``surface_gap_1``): a model binds up to two surfaces and two surface pairs.
SLOT = 63
#: Floats of a cylinder in :func:`cylinder_tool_terms`: a point on the axis (3), the unit axis (3),
#: the unit direction theta = 0 is measured from (3, normal to the axis) and the radius.
CYLINDER = 10
#: Slots of a body block: the index of its joint's first coordinate in ``q``, and the joint's form
#: (:data:`ONE_DOF`, :data:`CONTINUOUS`, :data:`FREE_FLYER`, ...).
IDX_Q, FORM = 30, 31
#: Joint forms. A body is one velocity coordinate: a free flyer is six bodies on one pose — the
#: first (``FREE_FLYER``) reads the position and quaternion, the next four (``FREE_FLYER_INNER``)
#: and the last (``FREE_FLYER_LAST``, which holds the inertia) add nothing to it; their axes are the
#: body's linear then angular unit axes, so the Jacobian's six columns are the LOCAL twist, as in
#: Pinocchio. A continuous joint reads ``(cos, sin)``.
ONE_DOF, CONTINUOUS, FREE_FLYER, FREE_FLYER_INNER, FREE_FLYER_LAST = 0, 1, 2, 3, 4


@kernel(inline="always")
def _cross(a, b, out):
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]


@kernel(inline="always")
def _act_inv(R, t, lin, ang, out_lin, out_ang):
    """A motion (lin, ang) of a parent frame seen in a child frame placed at (R, t) in it
    (Pinocchio's ``SE3.actInv``): ``ang' = R^T ang``, ``lin' = R^T (lin - t x ang)``."""
    x0 = lin[0] - (t[1] * ang[2] - t[2] * ang[1])
    x1 = lin[1] - (t[2] * ang[0] - t[0] * ang[2])
    x2 = lin[2] - (t[0] * ang[1] - t[1] * ang[0])
    for r in range(3):
        out_lin[r] = R[0, r] * x0 + R[1, r] * x1 + R[2, r] * x2
        out_ang[r] = R[0, r] * ang[0] + R[1, r] * ang[1] + R[2, r] * ang[2]


@kernel(inline="always")
def forward(q, v, p, oR, ot, lR, lt, vl, va, al, aa):
    """Placements (local ``lR, lt`` and world ``oR, ot``), body velocities ``(vl, va)`` and
    bias accelerations ``(al, aa)`` at ``qdd = 0`` (no gravity), all in body frames."""
    nb = int(p[0])
    for i in range(nb):
        o = HEAD + BODY * i
        par = int(p[o])
        kind = int(p[o + 1])
        iq = int(p[o + IDX_Q])
        form = int(p[o + FORM])
        u0, u1, u2 = p[o + 2], p[o + 3], p[o + 4]
        # the joint's motion (rotation r, translation d in the placement's axes)
        d0, d1, d2 = 0.0, 0.0, 0.0
        if form == FREE_FLYER:  # q[iq:iq + 7] = (position, quaternion (x, y, z, w)), Pinocchio's order
            d0, d1, d2 = q[iq], q[iq + 1], q[iq + 2]
            Rj = np.empty((3, 3))
            quat_rot_into(_free_flyer_quat(q, iq), Rj)
            r00, r01, r02 = Rj[0, 0], Rj[0, 1], Rj[0, 2]
            r10, r11, r12 = Rj[1, 0], Rj[1, 1], Rj[1, 2]
            r20, r21, r22 = Rj[2, 0], Rj[2, 1], Rj[2, 2]
        elif kind == 0 and form <= CONTINUOUS:  # Rodrigues about u (a continuous joint: q = (cos, sin))
            if form == CONTINUOUS:
                c, s = q[iq], q[iq + 1]
            else:
                c, s = math.cos(q[iq]), math.sin(q[iq])
            C1 = 1.0 - c
            r00, r01, r02 = c + C1 * u0 * u0, C1 * u0 * u1 - s * u2, C1 * u0 * u2 + s * u1
            r10, r11, r12 = C1 * u1 * u0 + s * u2, c + C1 * u1 * u1, C1 * u1 * u2 - s * u0
            r20, r21, r22 = C1 * u2 * u0 - s * u1, C1 * u2 * u1 + s * u0, c + C1 * u2 * u2
        else:  # a prismatic joint, or a free flyer's inner degrees of freedom (its motion is the first's)
            r00, r01, r02, r10, r11, r12, r20, r21, r22 = 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0
            if kind == 1 and form == ONE_DOF:
                d0, d1, d2 = u0 * q[iq], u1 * q[iq], u2 * q[iq]
        for r in range(3):
            P0, P1, P2 = p[o + 5 + 3 * r], p[o + 6 + 3 * r], p[o + 7 + 3 * r]
            lR[i, r, 0] = P0 * r00 + P1 * r10 + P2 * r20
            lR[i, r, 1] = P0 * r01 + P1 * r11 + P2 * r21
            lR[i, r, 2] = P0 * r02 + P1 * r12 + P2 * r22
            lt[i, r] = p[o + 14 + r] + P0 * d0 + P1 * d1 + P2 * d2
        if par < 0:
            for r in range(3):
                ot[i, r] = lt[i, r]
                for cc in range(3):
                    oR[i, r, cc] = lR[i, r, cc]
                vl[i, r] = 0.0
                va[i, r] = 0.0
                al[i, r] = 0.0
                aa[i, r] = 0.0
        else:
            for r in range(3):
                ot[i, r] = ot[par, r] + oR[par, r, 0] * lt[i, 0] + oR[par, r, 1] * lt[i, 1] + oR[par, r, 2] * lt[i, 2]
                for cc in range(3):
                    oR[i, r, cc] = (oR[par, r, 0] * lR[i, 0, cc] + oR[par, r, 1] * lR[i, 1, cc]
                                    + oR[par, r, 2] * lR[i, 2, cc])
            _act_inv(lR[i], lt[i], vl[par], va[par], vl[i], va[i])
            _act_inv(lR[i], lt[i], al[par], aa[par], al[i], aa[i])
        # v += S qdot, then the bias a += v x (S qdot) with S qdot = (0, u qd) revolute, (u qd, 0) prismatic
        qd = v[i]
        if kind == 0:
            ml0, ml1, ml2, ma0, ma1, ma2 = 0.0, 0.0, 0.0, u0 * qd, u1 * qd, u2 * qd
        else:
            ml0, ml1, ml2, ma0, ma1, ma2 = u0 * qd, u1 * qd, u2 * qd, 0.0, 0.0, 0.0
        vl[i, 0] += ml0
        vl[i, 1] += ml1
        vl[i, 2] += ml2
        va[i, 0] += ma0
        va[i, 1] += ma1
        va[i, 2] += ma2
        if form > CONTINUOUS:  # a free flyer's bias v x v_J (v_J its six coordinates) at its last body only
            if form != FREE_FLYER_LAST:
                continue
            ml0, ml1, ml2, ma0, ma1, ma2 = v[i - 5], v[i - 4], v[i - 3], v[i - 2], v[i - 1], v[i]
        # (v x m)_lin = w x m_lin + v x m_ang, (v x m)_ang = w x m_ang
        al[i, 0] += va[i, 1] * ml2 - va[i, 2] * ml1 + vl[i, 1] * ma2 - vl[i, 2] * ma1
        al[i, 1] += va[i, 2] * ml0 - va[i, 0] * ml2 + vl[i, 2] * ma0 - vl[i, 0] * ma2
        al[i, 2] += va[i, 0] * ml1 - va[i, 1] * ml0 + vl[i, 0] * ma1 - vl[i, 1] * ma0
        aa[i, 0] += va[i, 1] * ma2 - va[i, 2] * ma1
        aa[i, 1] += va[i, 2] * ma0 - va[i, 0] * ma2
        aa[i, 2] += va[i, 0] * ma1 - va[i, 1] * ma0


@kernel(inline="always")
def _free_flyer_quat(q, iq):
    """A free flyer's quaternion, stored ``(x, y, z, w)`` at ``q[iq + 3:iq + 7]`` (Pinocchio's order),
    as ``(w, x, y, z)`` (4,), the order of :mod:`conmech.geometry.se3`'s quaternion kernels."""
    qt = np.empty(4)
    qt[0], qt[1], qt[2], qt[3] = q[iq + 6], q[iq + 3], q[iq + 4], q[iq + 5]
    return qt


@kernel(inline="always")
def _set_free_flyer_quat(qt, out, iq):
    """``qt`` (w, x, y, z) into ``out[iq + 3:iq + 7]`` in Pinocchio's order ``(x, y, z, w)``."""
    out[iq + 3], out[iq + 4], out[iq + 5], out[iq + 6] = qt[1], qt[2], qt[3], qt[0]


@kernel
def tree_rate(q, v, p, out):
    """``qdot = T(q) v`` (nq,), Pinocchio's tangent map: ``v`` for a 1-DOF joint, ``(-s, c) v`` for a
    continuous one's ``(c, s)``, and for a free flyer ``(R v_lin, 1/2 quat * (0, omega))`` with the
    LOCAL twist ``(v_lin, omega)`` and the quaternion in Pinocchio's order ``(x, y, z, w)``."""
    nb = int(p[0])
    for i in range(nb):
        o = HEAD + BODY * i
        form = int(p[o + FORM])
        iq = int(p[o + IDX_Q])
        if form == ONE_DOF:
            out[iq] = v[i]
        elif form == CONTINUOUS:
            out[iq] = -q[iq + 1] * v[i]
            out[iq + 1] = q[iq] * v[i]
        elif form == FREE_FLYER:
            qt = _free_flyer_quat(q, iq)
            R = np.empty((3, 3))
            quat_rot_into(qt, R)
            for r in range(3):
                out[iq + r] = R[r, 0] * v[i] + R[r, 1] * v[i + 1] + R[r, 2] * v[i + 2]
            wq, rate = np.empty(4), np.empty(4)
            wq[0], wq[1], wq[2], wq[3] = 0.0, 0.5 * v[i + 3], 0.5 * v[i + 4], 0.5 * v[i + 5]
            quat_mul_into(qt, wq, rate)
            _set_free_flyer_quat(rate, out, iq)


@kernel
def tree_retract(q, dv, p, out):
    """``q (+) dv`` (nq,), Pinocchio's ``integrate``: ``q + dv`` for a 1-DOF joint, a continuous
    joint's ``(c, s)`` turned by ``dv``, and a free flyer's pose times ``exp(dv)`` on SE(3) — the
    position ``p + R V(omega) v_lin`` (``V`` the left Jacobian of SO(3)) and the quaternion
    ``quat * exp(omega / 2)``, renormalized, of the sign nearer ``quat``'s."""
    nb = int(p[0])
    for i in range(nb):
        o = HEAD + BODY * i
        form = int(p[o + FORM])
        iq = int(p[o + IDX_Q])
        if form == ONE_DOF:
            out[iq] = q[iq] + dv[i]
        elif form == CONTINUOUS:
            c, s = math.cos(dv[i]), math.sin(dv[i])
            out[iq] = q[iq] * c - q[iq + 1] * s
            out[iq + 1] = q[iq + 1] * c + q[iq] * s
        elif form == FREE_FLYER:
            a0, a1, a2, b0, b1, b2 = dv[i], dv[i + 1], dv[i + 2], dv[i + 3], dv[i + 4], dv[i + 5]
            t2 = b0 * b0 + b1 * b1 + b2 * b2
            th = math.sqrt(t2)
            if th < 1e-2:  # the series of (1 - cos)/th^2 and (th - sin)/th^3 (to ~1e-17 here)
                ca = 0.5 - t2 / 24.0 + t2 * t2 / 720.0
                cb = 1.0 / 6.0 - t2 / 120.0 + t2 * t2 / 5040.0
            else:
                ca = (1.0 - math.cos(th)) / t2
                cb = (th - math.sin(th)) / (t2 * th)
            # V v = v + ca (w x v) + cb w x (w x v)
            c0, c1, c2 = b1 * a2 - b2 * a1, b2 * a0 - b0 * a2, b0 * a1 - b1 * a0
            e0, e1, e2 = b1 * c2 - b2 * c1, b2 * c0 - b0 * c2, b0 * c1 - b1 * c0
            l0, l1, l2 = a0 + ca * c0 + cb * e0, a1 + ca * c1 + cb * e1, a2 + ca * c2 + cb * e2
            qt = _free_flyer_quat(q, iq)
            R = np.empty((3, 3))
            quat_rot_into(qt, R)
            for r in range(3):
                out[iq + r] = q[iq + r] + R[r, 0] * l0 + R[r, 1] * l1 + R[r, 2] * l2
            turned = np.empty(4)
            quat_exp_into(qt, dv[i + 3:i + 6], 1.0, turned)  # quat * exp(omega / 2), renormalized
            if turned[0] * qt[0] + turned[1] * qt[1] + turned[2] * qt[2] + turned[3] * qt[3] < 0.0:
                for r in range(4):  # the sign nearer q's, as Pinocchio (a turn over pi)
                    turned[r] = -turned[r]
            _set_free_flyer_quat(turned, out, iq)


@kernel
def tree_normalize(q, p):
    """``q`` back on the configuration manifold in place: a continuous joint's ``(c, s)`` and a free
    flyer's quaternion scaled to unit length (Pinocchio's ``normalize``)."""
    nb = int(p[0])
    for i in range(nb):
        o = HEAD + BODY * i
        form = int(p[o + FORM])
        iq = int(p[o + IDX_Q])
        if form == CONTINUOUS:
            s = math.sqrt(q[iq] * q[iq] + q[iq + 1] * q[iq + 1])
            q[iq] /= s
            q[iq + 1] /= s
        elif form == FREE_FLYER:
            s = math.sqrt(q[iq + 3] * q[iq + 3] + q[iq + 4] * q[iq + 4] + q[iq + 5] * q[iq + 5] + q[iq + 6] * q[iq + 6])
            for r in range(3, 7):
                q[iq + r] /= s


@kernel(inline="always")
def _inertia_times(p, o, ml, ma, fl, fa):
    """Spatial inertia of the body at ``p[o:]`` times the motion (ml, ma): (fl, fa)."""
    mass = p[o + 17]
    c0, c1, c2 = p[o + 18], p[o + 19], p[o + 20]
    # fl = m (ml - c x ma)
    x0 = ml[0] - (c1 * ma[2] - c2 * ma[1])
    x1 = ml[1] - (c2 * ma[0] - c0 * ma[2])
    x2 = ml[2] - (c0 * ma[1] - c1 * ma[0])
    fl[0], fl[1], fl[2] = mass * x0, mass * x1, mass * x2
    # fa = I_c ma + c x fl
    for r in range(3):
        fa[r] = p[o + 21 + 3 * r] * ma[0] + p[o + 22 + 3 * r] * ma[1] + p[o + 23 + 3 * r] * ma[2]
    fa[0] += c1 * fl[2] - c2 * fl[1]
    fa[1] += c2 * fl[0] - c0 * fl[2]
    fa[2] += c0 * fl[1] - c1 * fl[0]


@kernel(inline="always")
def _motion_column(oR, ot, j, p, jl, ja, Rb, tb):
    """Joint j's axis as a motion at the frame with world pose (Rb, tb), in its coordinates:
    revolute ``(R^T ((o_j - o_b) x u), R^T u)``, prismatic ``(R^T u, 0)`` (u the world axis)."""
    o = HEAD + BODY * j
    a0, a1, a2 = p[o + 2], p[o + 3], p[o + 4]
    u0 = oR[j, 0, 0] * a0 + oR[j, 0, 1] * a1 + oR[j, 0, 2] * a2
    u1 = oR[j, 1, 0] * a0 + oR[j, 1, 1] * a1 + oR[j, 1, 2] * a2
    u2 = oR[j, 2, 0] * a0 + oR[j, 2, 1] * a1 + oR[j, 2, 2] * a2
    if int(p[o + 1]) == 0:
        d0, d1, d2 = ot[j, 0] - tb[0], ot[j, 1] - tb[1], ot[j, 2] - tb[2]
        w0 = d1 * u2 - d2 * u1
        w1 = d2 * u0 - d0 * u2
        w2 = d0 * u1 - d1 * u0
        for r in range(3):
            ja[r] = Rb[0, r] * u0 + Rb[1, r] * u1 + Rb[2, r] * u2
            jl[r] = Rb[0, r] * w0 + Rb[1, r] * w1 + Rb[2, r] * w2
    else:
        for r in range(3):
            ja[r] = 0.0
            jl[r] = Rb[0, r] * u0 + Rb[1, r] * u1 + Rb[2, r] * u2


@kernel
def workspace(nb):
    """Scratch arrays of one evaluation (the algorithms use views of them): ``WR`` (3, nb, 3, 3)
    world and local rotations and composite rotational inertias; ``WV`` (12, nb, 3) world and
    local translations, body velocities, bias accelerations, RNEA forces, composite first
    moments and masses; ``WT`` (16, 3) small vectors and a frame's pose; ``WJ`` (6, nb) a frame
    Jacobian; ``W6`` (2, 6) a frame's velocity and acceleration."""
    return np.empty((3, nb, 3, 3)), np.empty((12, nb, 3)), np.empty((16, 3)), np.empty((6, nb)), np.empty((2, 6))


@kernel
def tree_dynamics(q, v, p, M, h, W):
    """Mass matrix and ``h = C + N`` (RNEA at qdd = 0 with gravity); the kinematics stay in the
    workspace ``W`` (``WR[0]`` world rotations, ``WV[0]`` world translations, ``WV[2:6]`` body
    velocities and bias accelerations)."""
    WR, WV, WT = W[0], W[1], W[2]
    forward(q, v, p, WR[0], WV[0], WR[1], WV[1], WV[2], WV[3], WV[4], WV[5])
    _rnea(p, WR[0], WR[1], WV[1], WV[2], WV[3], WV[4], WV[5], h, WV, WT)
    _crba(p, WR[1], WV[1], M, WR[2], WV[8], WV[9])


@kernel(inline="always")
def _rnea(p, oR, lR, lt, vl, va, al, aa, h, WV, WT):
    """``h = C + N``: recursive Newton–Euler at ``qdd = 0`` with gravity as a base acceleration."""
    nb = int(p[0])
    fl = WV[6]
    fa = WV[7]
    gl = WT[0]
    t1 = WT[1]
    t2 = WT[2]
    t3 = WT[3]
    t4 = WT[4]
    for i in range(nb):
        o = HEAD + BODY * i
        for r in range(3):  # gravity as a base acceleration: a_g = a - R^T g
            gl[r] = al[i, r] - (oR[i, 0, r] * p[1] + oR[i, 1, r] * p[2] + oR[i, 2, r] * p[3])
        _inertia_times(p, o, gl, aa[i], t1, t2)  # I a_g
        _inertia_times(p, o, vl[i], va[i], t3, t4)  # I v
        # + v x* (I v): (w x f_l, w x f_a + v x f_l)
        fl[i, 0] = t1[0] + va[i, 1] * t3[2] - va[i, 2] * t3[1]
        fl[i, 1] = t1[1] + va[i, 2] * t3[0] - va[i, 0] * t3[2]
        fl[i, 2] = t1[2] + va[i, 0] * t3[1] - va[i, 1] * t3[0]
        fa[i, 0] = t2[0] + va[i, 1] * t4[2] - va[i, 2] * t4[1] + vl[i, 1] * t3[2] - vl[i, 2] * t3[1]
        fa[i, 1] = t2[1] + va[i, 2] * t4[0] - va[i, 0] * t4[2] + vl[i, 2] * t3[0] - vl[i, 0] * t3[2]
        fa[i, 2] = t2[2] + va[i, 0] * t4[1] - va[i, 1] * t4[0] + vl[i, 0] * t3[1] - vl[i, 1] * t3[0]
    for i in range(nb - 1, -1, -1):
        o = HEAD + BODY * i
        par = int(p[o])
        u0, u1, u2 = p[o + 2], p[o + 3], p[o + 4]
        if int(p[o + 1]) == 0:
            h[i] = u0 * fa[i, 0] + u1 * fa[i, 1] + u2 * fa[i, 2]
        else:
            h[i] = u0 * fl[i, 0] + u1 * fl[i, 1] + u2 * fl[i, 2]
        if par >= 0:  # act: f_l' = R f_l, f_a' = R f_a + t x f_l'
            for r in range(3):
                t1[r] = lR[i, r, 0] * fl[i, 0] + lR[i, r, 1] * fl[i, 1] + lR[i, r, 2] * fl[i, 2]
                t2[r] = lR[i, r, 0] * fa[i, 0] + lR[i, r, 1] * fa[i, 1] + lR[i, r, 2] * fa[i, 2]
            _cross(lt[i], t1, t3)
            for r in range(3):
                fl[par, r] += t1[r]
                fa[par, r] += t2[r] + t3[r]


@kernel(inline="always")
def _crba(p, lR, lt, M, Io, hc, mc):
    """The mass matrix by the composite-rigid-body algorithm. Composite inertias are kept as
    (mass ``m``, first moment ``h = m c``, rotational inertia ``Io`` about the body origin),
    accumulated from the leaves (bodies are numbered parents first); column i is
    ``F = I^c_i S_i`` carried to each ancestor j, ``M[i, j] = S_j . F``."""
    nb = int(p[0])
    for i in range(nb):
        o = HEAD + BODY * i
        m = p[o + 17]
        c0, c1, c2 = p[o + 18], p[o + 19], p[o + 20]
        mc[i, 0] = m
        hc[i, 0], hc[i, 1], hc[i, 2] = m * c0, m * c1, m * c2
        cc = c0 * c0 + c1 * c1 + c2 * c2
        for r in range(3):  # Io = Ic + m (|c|^2 I - c c^T)
            for k in range(3):
                Io[i, r, k] = p[o + 21 + 3 * r + k] - m * p[o + 18 + r] * p[o + 18 + k] + (m * cc if r == k else 0.0)
        for j in range(nb):
            M[i, j] = 0.0
    for i in range(nb - 1, -1, -1):
        o = HEAD + BODY * i
        m = mc[i, 0]
        h0, h1, h2 = hc[i, 0], hc[i, 1], hc[i, 2]
        u0, u1, u2 = p[o + 2], p[o + 3], p[o + 4]
        if int(p[o + 1]) == 0:  # S = (0, u): F = (u x h, Io u)
            f0, f1, f2 = u1 * h2 - u2 * h1, u2 * h0 - u0 * h2, u0 * h1 - u1 * h0
            g0 = Io[i, 0, 0] * u0 + Io[i, 0, 1] * u1 + Io[i, 0, 2] * u2
            g1 = Io[i, 1, 0] * u0 + Io[i, 1, 1] * u1 + Io[i, 1, 2] * u2
            g2 = Io[i, 2, 0] * u0 + Io[i, 2, 1] * u1 + Io[i, 2, 2] * u2
            M[i, i] = u0 * g0 + u1 * g1 + u2 * g2
        else:  # S = (u, 0): F = (m u, h x u)
            f0, f1, f2 = m * u0, m * u1, m * u2
            g0, g1, g2 = h1 * u2 - h2 * u1, h2 * u0 - h0 * u2, h0 * u1 - h1 * u0
            M[i, i] = u0 * f0 + u1 * f1 + u2 * f2
        j = i
        par = int(p[o])
        while par >= 0:  # F to the parent's frame: f_l' = R f_l, f_a' = R f_a + t x f_l'
            R = lR[j]
            t = lt[j]
            a0 = R[0, 0] * f0 + R[0, 1] * f1 + R[0, 2] * f2
            a1 = R[1, 0] * f0 + R[1, 1] * f1 + R[1, 2] * f2
            a2 = R[2, 0] * f0 + R[2, 1] * f1 + R[2, 2] * f2
            b0 = R[0, 0] * g0 + R[0, 1] * g1 + R[0, 2] * g2 + t[1] * a2 - t[2] * a1
            b1 = R[1, 0] * g0 + R[1, 1] * g1 + R[1, 2] * g2 + t[2] * a0 - t[0] * a2
            b2 = R[2, 0] * g0 + R[2, 1] * g1 + R[2, 2] * g2 + t[0] * a1 - t[1] * a0
            f0, f1, f2, g0, g1, g2 = a0, a1, a2, b0, b1, b2
            j = par
            oj = HEAD + BODY * j
            if int(p[oj + 1]) == 0:
                val = p[oj + 2] * g0 + p[oj + 3] * g1 + p[oj + 4] * g2
            else:
                val = p[oj + 2] * f0 + p[oj + 3] * f1 + p[oj + 4] * f2
            M[i, j] = val
            M[j, i] = val
            par = int(p[oj])
        par = int(p[o])
        if par >= 0:  # the composite of i, seen from its parent's origin, joins the parent's
            R = lR[i]
            t0, t1, t2 = lt[i, 0], lt[i, 1], lt[i, 2]
            r0 = R[0, 0] * h0 + R[0, 1] * h1 + R[0, 2] * h2
            r1 = R[1, 0] * h0 + R[1, 1] * h1 + R[1, 2] * h2
            r2 = R[2, 0] * h0 + R[2, 1] * h1 + R[2, 2] * h2
            mc[par, 0] += m
            hc[par, 0] += r0 + m * t0
            hc[par, 1] += r1 + m * t1
            hc[par, 2] += r2 + m * t2
            hr = (r0, r1, r2)
            tt = (t0, t1, t2)
            ht = r0 * t0 + r1 * t1 + r2 * t2
            t_sq = t0 * t0 + t1 * t1 + t2 * t2
            # Io_parent += R Io R^T - (t hr^T + hr t^T - 2 (hr . t) I) - m (t t^T - |t|^2 I)
            for r in range(3):
                for k in range(3):
                    s = 0.0
                    for a in range(3):
                        s += R[r, a] * (Io[i, a, 0] * R[k, 0] + Io[i, a, 1] * R[k, 1] + Io[i, a, 2] * R[k, 2])
                    s -= tt[r] * hr[k] + hr[r] * tt[k] + m * tt[r] * tt[k]
                    if r == k:
                        s += 2.0 * ht + m * t_sq
                    Io[par, r, k] += s


@kernel(inline="always")
def frame_pose(fr, off, oR, ot, Rf, tf):
    """World pose ``oMf = oM_fb * placement`` of the frame block at ``fr[off:]``; returns fb."""
    fb = int(fr[off + 1])
    for r in range(3):
        tf[r] = ot[fb, r]
        for c in range(3):
            Rf[r, c] = 0.0
            for s in range(3):
                Rf[r, c] += oR[fb, r, s] * fr[off + 2 + 3 * s + c]
            tf[r] += oR[fb, r, c] * fr[off + 11 + c]
    return fb


@kernel(inline="always")
def classical_accel(vf, af, c):
    """A frame origin's classical acceleration in the frame's axes, ``a_l + w x v_l`` (3,), from its
    LOCAL spatial velocity ``vf = (v_l, w)`` and acceleration ``af`` (6,) (zero joint acceleration:
    the bias of a point constraint)."""
    c[0] = af[0] + vf[4] * vf[2] - vf[5] * vf[1]
    c[1] = af[1] + vf[5] * vf[0] - vf[3] * vf[2]
    c[2] = af[2] + vf[3] * vf[1] - vf[4] * vf[0]


@kernel(inline="always")
def frame_terms(p, fr, off, oR, ot, vl, va, al, aa, Rf, tf, J, vf, af, WT):
    """World pose (Rf, tf), LOCAL Jacobian J (6, nb) and LOCAL velocity/spatial acceleration
    (vf, af: (linear, angular)) of the frame described at ``fr[off + 1:off + 14]`` (parent body,
    placement rotation and translation) on the tree ``p``."""
    nb = int(p[0])
    fb = frame_pose(fr, off, oR, ot, Rf, tf)
    for c in range(nb):
        for r in range(6):
            J[r, c] = 0.0
    jl = WT[5]
    ja = WT[6]
    j = fb
    while j >= 0:
        _motion_column(oR, ot, j, p, jl, ja, Rf, tf)
        for r in range(3):
            J[r, j] = jl[r]
            J[3 + r, j] = ja[r]
        j = int(p[HEAD + BODY * j])
    # placement.actInv of the parent's velocity and acceleration
    P = np.empty((3, 3))
    for r in range(3):
        for c in range(3):
            P[r, c] = fr[off + 2 + 3 * r + c]
    t = fr[off + 11:off + 14]
    _act_inv(P, t, vl[fb], va[fb], vf[:3], vf[3:])
    _act_inv(P, t, al[fb], aa[fb], af[:3], af[3:])


@kernel(inline="always")
def rotation_log(R, out):
    """The rotation vector ``log(R)`` (3,) of a rotation matrix, accurate near 0 and near pi."""
    c = 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0)
    c = min(1.0, max(-1.0, c))
    a0, a1, a2 = R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]
    # the angle from sin and cos together (acos alone loses half the digits near 0 and pi)
    th = math.atan2(0.5 * math.sqrt(a0 * a0 + a1 * a1 + a2 * a2), c)
    if th < 1e-4:  # th / (2 sin th) = 1/2 + th^2 / 12 + ...
        f = 0.5 + th * th / 12.0
        out[0], out[1], out[2] = f * a0, f * a1, f * a2
    elif th < math.pi - 1e-2:
        f = th / (2.0 * math.sin(th))
        out[0], out[1], out[2] = f * a0, f * a1, f * a2
    else:  # near pi: the axis from the diagonal (R = I + 2 sin^2(th/2) [u]^2 + ...)
        d = 1.0 - c
        k = 0
        if R[1, 1] > R[k, k]:
            k = 1
        if R[2, 2] > R[k, k]:
            k = 2
        u = np.empty(3)
        u[k] = math.sqrt(max(0.0, (R[k, k] - c) / d))
        for i in range(3):
            if i != k:
                u[i] = 0.5 * (R[i, k] + R[k, i]) / (d * u[k])
        s = a0 * u[0] + a1 * u[1] + a2 * u[2]
        sign = -1.0 if s < 0.0 else 1.0
        for i in range(3):
            out[i] = sign * th * u[i]


@kernel(inline="always")
def second_frame(p, off, blk):
    """The 14-float frame block (:func:`frame_pose`) of a loop closure's second point: its body
    ``p[off + 14]`` and, with the identity rotation, its offset ``p[off + 15:off + 18]`` there."""
    blk[0] = 0.0
    blk[1] = p[off + 14]
    for i in range(9):
        blk[2 + i] = 1.0 if i % 4 == 0 else 0.0
    for r in range(3):
        blk[11 + r] = p[off + 15 + r]


@kernel(inline="always")
def weld_second_frame(p, off, blk):
    """The 14-float frame block of a weld's second frame: its body ``p[off + 14]`` and placement
    (rotation ``p[off + 15:off + 24]``, translation ``p[off + 24:off + 27]``)."""
    blk[0] = 0.0
    for i in range(13):
        blk[1 + i] = p[off + 14 + i]


@kernel(inline="always")
def world_rows(Rf, J, j0, acc, first, A, b):
    """World rows ``R J_local[j0:j0 + 3]`` (3, nb) and bias ``R acc`` (3,) of a frame — its origin's
    velocity and classical acceleration (``j0 = 0``, ``acc`` = :func:`classical_accel`) or its angular
    velocity and acceleration (``j0 = 3``, ``acc = af[3:]``) at zero joint acceleration: written into
    ``A``, ``b`` when ``first``, else subtracted (a loop closure: the first frame's minus the second's)."""
    nb = J.shape[1]
    sign = 1.0 if first else -1.0
    for r in range(3):
        s = Rf[r, 0] * acc[0] + Rf[r, 1] * acc[1] + Rf[r, 2] * acc[2]
        b[r] = sign * s if first else b[r] + sign * s
        for j in range(nb):
            s = Rf[r, 0] * J[j0, j] + Rf[r, 1] * J[j0 + 1, j] + Rf[r, 2] * J[j0 + 2, j]
            A[r, j] = sign * s if first else A[r, j] + sign * s


@kernel(inline="always")
def point_rows(Rf, J, vf, af, first, A, b):
    """:func:`world_rows` of a frame origin's velocity and classical acceleration."""
    c = np.empty(3)
    classical_accel(vf, af, c)
    world_rows(Rf, J, 0, c, first, A, b)


@kernel(inline="always")
def rotate_into(R, x, out):
    """``out = R x`` (3,)."""
    for r in range(3):
        out[r] = R[r, 0] * x[0] + R[r, 1] * x[1] + R[r, 2] * x[2]


@kernel(inline="always")
def axis_alignment_rows(p, off, oR, Rf, J, vf, af, va, aa, A, b):
    """The two rows and biases of an axis alignment (:class:`conmech.backends.pinocchio.AxisAlignment`)
    from the first frame's pose and LOCAL terms (``Rf``, ``J``, ``vf``, ``af``) and the second
    body's world rotation and motion (``H_i = (R_a e_i) . (R_b u_b)``)."""
    nb = J.shape[1]
    fb = int(p[off + 14])
    sc = np.zeros((11, 3))  # one scratch block: the second body's terms stay zero for the world
    z, wb, alb, wa, ala, zdot, x, w, t1, t2, xdot = (sc[0], sc[1], sc[2], sc[3], sc[4], sc[5], sc[6], sc[7],
                                                     sc[8], sc[9], sc[10])
    Wa = np.empty((3, nb))
    world_rows(Rf, J, 3, af[3:], True, Wa, ala)  # the first frame's world angular rows and acceleration
    rotate_into(Rf, vf[3:], wa)
    second_axis(p, off, oR, z)
    if fb >= 0:  # the second body's angular velocity and acceleration in the world
        rotate_into(oR[fb], va[fb], wb)
        rotate_into(oR[fb], aa[fb], alb)
    _cross(wb, z, zdot)
    for i in range(2):
        rotate_into(Rf, p[off + 18 + 3 * i:off + 21 + 3 * i], x)
        _cross(x, z, w)
        _cross(wa, x, xdot)
        _cross(xdot, z, t1)
        _cross(x, zdot, t2)
        bi = 0.0
        for r in range(3):
            bi += (ala[r] - alb[r]) * w[r] + (wa[r] - wb[r]) * (t1[r] + t2[r])
        b[i] = bi
        for j in range(nb):
            s = 0.0
            for r in range(3):
                s += w[r] * Wa[r, j]
            A[i, j] = s
        j = fb
        while j >= 0:  # minus the second body's angular rows: w . (world axis) of its revolute ancestors
            o = HEAD + BODY * j
            if int(p[o + 1]) == 0:
                s = 0.0
                for r in range(3):
                    s += w[r] * (oR[j, r, 0] * p[o + 2] + oR[j, r, 1] * p[o + 3] + oR[j, r, 2] * p[o + 4])
                A[i, j] -= s
            j = int(p[o])


@kernel(inline="always")
def second_axis(p, off, oR, z):
    """An axis alignment's second axis in the world, ``R_b u_b`` (``u_b`` itself for the world)."""
    fb = int(p[off + 14])
    if fb >= 0:
        rotate_into(oR[fb], p[off + 15:off + 18], z)
    else:
        for r in range(3):
            z[r] = p[off + 15 + r]


@kernel(inline="always")
def axis_alignment_residual(p, off, oR, Rf, H):
    """``H_i = (R_a e_i) . (R_b u_b)`` of an axis alignment (the first frame's rotation ``Rf``)."""
    z, x = np.empty(3), np.empty(3)
    second_axis(p, off, oR, z)
    for i in range(2):
        rotate_into(Rf, p[off + 18 + 3 * i:off + 21 + 3 * i], x)
        H[i] = x[0] * z[0] + x[1] * z[1] + x[2] * z[2]


@kernel
def surface_rows(R, p, V, rp, A, b):
    """Placeholder: a surface pair's contact rows ``A`` (4, 6) on the body twist, their biases ``b``
    (4,) and the gap (returned) at the finger frame's world pose ``(R, p)`` and body twist ``V``
    (``specialize(surface_rows=...)``: the constraints' ``kernel_bindings()``, which bind
    :func:`conmech.contact.solve.surface_body_rows` of their pair). Unbound (a model without
    surface pairs never calls it), it gives NaN."""
    for i in range(4):
        b[i] = np.nan
        for j in range(6):
            A[i, j] = np.nan
    return np.nan


@kernel
def surface_rows_1(R, p, V, rp, A, b):
    """Placeholder: :func:`surface_rows` of a model's second surface pair (:data:`SLOT` 1)."""
    for i in range(4):
        b[i] = np.nan
        for j in range(6):
            A[i, j] = np.nan
    return np.nan


@kernel
def surface_gap(R, p, rp):
    """Placeholder: a surface pair's gap at the finger frame's world pose ``(R, p)``
    (``specialize(surface_gap=...)``); unbound, NaN."""
    return np.nan


@kernel
def surface_gap_1(R, p, rp):
    """Placeholder: :func:`surface_gap` of a model's second surface pair (:data:`SLOT` 1)."""
    return np.nan


@kernel(inline="always")
def _normal_row(Rf, J, res, A, b):
    """A point constraint's row on the joints from ``res = (H, n (world), bias)``:
    ``A = n^T R J_lin = (R^T n)^T J_lin`` (J the LOCAL Jacobian), ``b = bias``."""
    nl = np.empty(3)
    for r in range(3):
        nl[r] = Rf[0, r] * res[1] + Rf[1, r] * res[2] + Rf[2, r] * res[3]
    for j in range(A.shape[0]):
        A[j] = nl[0] * J[0, j] + nl[1] * J[1, j] + nl[2] * J[2, j]
    b[0] = res[4]


@kernel(inline="always")
def _body_rows_into(Ab, bb, first, size, J, af, A, b):
    """Rows ``first:first + size`` of rows on the body twist, ``Ab`` (., 6) with their rates ``bb``,
    on the joints: ``A = Ab J``, ``b = Ab af + bb`` (J the LOCAL Jacobian, af the spatial
    acceleration at zero joint acceleration)."""
    for i in range(size):
        s = bb[first + i]
        for k in range(6):
            s += Ab[first + i, k] * af[k]
        b[i] = s
        for j in range(J.shape[1]):
            s = 0.0
            for k in range(6):
                s += Ab[first + i, k] * J[k, j]
            A[i, j] = s


@kernel(inline="always")
def _same_pair(p, a, b):
    """Whether the constraint blocks at offsets ``a`` and ``b`` hold the same frame and surface pair
    (their rows come from one solve): the same frame, object placement and solve settings, and the
    same kernel slot (two pairs that differ only in their surfaces' shapes sit in two slots)."""
    if p[a + SLOT] != p[b + SLOT]:
        return False
    for i in range(1, 14 + PAIR_KEY):
        if p[a + i] != p[b + i]:
            return False
    return True


@kernel
def tree_terms(q, v, p, M, h, A, b):
    """M, h = C + N and the constraint rows and biases ``A qdd + b = 0``."""
    W = workspace(int(p[0]))
    tree_dynamics(q, v, p, M, h, W)
    constraint_rows(v, p, W, A, b)


@kernel
def constraint_rows(v, p, W, A, b):
    """The packed constraints' rows and biases from the kinematics held in the workspace."""
    nb = int(p[0])
    WR, WV, WT = W[0], W[1], W[2]
    oR, ot, vl, va, al, aa = WR[0], WV[0], WV[2], WV[3], WV[4], WV[5]
    nc = int(p[4])
    Rf = WT[8:11]
    tf = WT[11]
    J = W[3]
    vf = W[4][0]
    af = W[4][1]
    blk = np.empty(14)
    wa, wb, ab = np.empty(3), np.empty(3), np.empty(3)
    A4, b4 = np.empty((4, 6)), np.empty(4)
    last = -1  # the block of the last surface pair solved: a pair's normal and rolling rows share it
    row = 0
    for c in range(nc):
        off = HEAD + BODY * nb + CONS * c
        kind = int(p[off])
        frame_terms(p, p, off, oR, ot, vl, va, al, aa, Rf, tf, J, vf, af, WT)
        if kind == LOOP_WELD:  # the first frame (target folded in) and the second coincide, first minus second
            point_rows(Rf, J, vf, af, True, A[row:row + 3], b[row:row + 3])
            world_rows(Rf, J, 3, af[3:], True, A[row + 3:row + 6], b[row + 3:row + 6])
            rotate_into(Rf, vf[3:], wa)
            weld_second_frame(p, off, blk)
            frame_terms(p, blk, 0, oR, ot, vl, va, al, aa, Rf, tf, J, vf, af, WT)
            point_rows(Rf, J, vf, af, False, A[row:row + 3], b[row:row + 3])
            world_rows(Rf, J, 3, af[3:], False, A[row + 3:row + 6], b[row + 3:row + 6])
            rotate_into(Rf, vf[3:], wb)
            # the rate of omega_a - E omega_b at E = I: - omega_a x omega_b
            b[row + 3] -= wa[1] * wb[2] - wa[2] * wb[1]
            b[row + 4] -= wa[2] * wb[0] - wa[0] * wb[2]
            b[row + 5] -= wa[0] * wb[1] - wa[1] * wb[0]
            row += 6
        elif kind == AXIS_ALIGNMENT:
            axis_alignment_rows(p, off, oR, Rf, J, vf, af, va, aa, A[row:row + 2], b[row:row + 2])
            row += 2
        elif kind == LOOP_CONNECT:  # two points coincide: world rows and accelerations, first minus second
            point_rows(Rf, J, vf, af, True, A[row:row + 3], b[row:row + 3])
            second_frame(p, off, blk)
            frame_terms(p, blk, 0, oR, ot, vl, va, al, aa, Rf, tf, J, vf, af, WT)
            point_rows(Rf, J, vf, af, False, A[row:row + 3], b[row:row + 3])
            row += 3
        elif kind == POINT_FIXED:  # the bias is the classical acceleration
            for r in range(3):
                for j in range(nb):
                    A[row + r, j] = J[r, j]
            classical_accel(vf, af, b[row:row + 3])
            row += 3
        elif kind == PLANAR_CONTACT:
            planar_contact_rows(Rf, J, af, v, p[off + 14:off + 17], A[row:row + 3], b[row:row + 3])
            row += 3
        elif kind == FLAT_TOOL_ON_CYLINDER:
            cylinder_tool_rows(Rf, tf, J, vf, af, p[off + 14:off + 14 + CYLINDER], 0, 2, A[row:row + 2],
                               b[row:row + 2], np.empty(6))
            row += 2
        elif kind == POINT_ON_SURFACE:  # NaN when the closest point fails
            res = np.empty(5)
            if _point_on_surface(Rf, tf, vf, af, p[off + 14:off + SLOT], res, p[off + SLOT]) != 0:
                for r in range(1, 5):
                    res[r] = np.nan
            _normal_row(Rf, J, res, A[row], b[row:row + 1])
            row += 1
        elif kind == FRAME_WELDED:  # A = J, b = the spatial acceleration (Jdot v)
            for r in range(6):
                for j in range(nb):
                    A[row + r, j] = J[r, j]
                b[row + r] = af[r]
            row += 6
        elif kind == POINT_ON_SPHERE:  # A = n^T R J_lin, as POINT_ON_SURFACE
            res, vw, cw = np.empty(5), np.empty(3), np.empty(3)
            _world_rates(Rf, vf, af, vw, cw)
            point_sphere_terms(tf, vw, cw, p[off + 14:off + 17], p[off + 17], res)
            _normal_row(Rf, J, res, A[row], b[row:row + 1])
            row += 1
        elif kind == TOOL_AXIS_ALONG_NORMAL:
            Ab, bb, hh = np.empty((2, 6)), np.empty(2), np.empty(2)
            tool_axis_normal_terms(Rf, tf, vf, p[off + 14:off + 17], Ab, bb, hh)
            _body_rows_into(Ab, bb, 0, 2, J, af, A[row:row + 2], b[row:row + 2])
            row += 2
        elif kind == FRAME_MOTION:
            size = int(p[off + 15])
            frame_motion_rows(Rf, J, vf, af, int(p[off + 14]) & 1, p[off + 28:off + 28 + 6 * size], size,
                              A[row:row + size], b[row:row + size])
            row += size
        elif kind == ROLLING_SPHERES:
            size = 3 if p[off + 16] != 0.0 else 4
            Jw, Vw, Cw, ow = np.zeros((2, 6, nb)), np.zeros((2, 6)), np.zeros((2, 6)), np.empty((2, 3))
            world_frame_terms(Rf, tf, J, vf, af, Jw[0], Vw[0], Cw[0], ow[0])
            if int(p[off + 17]) >= 0:
                weld_second_frame(p, off + 3, blk)
                frame_terms(p, blk, 0, oR, ot, vl, va, al, aa, Rf, tf, J, vf, af, WT)
                world_frame_terms(Rf, tf, J, vf, af, Jw[1], Vw[1], Cw[1], ow[1])
            else:  # a sphere fixed in the world: its frame's placement is its pose
                for r in range(3):
                    ow[1, r] = p[off + 27 + r]
            rolling_spheres_rows(ow[0], Jw[0], Vw[0], Cw[0], ow[1], Jw[1], Vw[1], Cw[1], p[off + 14], p[off + 15],
                                 size, A[row:row + size], b[row:row + size])
            row += size
        elif kind == SURFACE_ON_SURFACE or kind == ROLLING_ON_SURFACE:
            if last < 0 or not _same_pair(p, last, off):
                if p[off + SLOT] == 0.0:
                    surface_rows(Rf, tf, vf, p[off + 14:off + 14 + PAIR], A4, b4)
                else:
                    surface_rows_1(Rf, tf, vf, p[off + 14:off + 14 + PAIR], A4, b4)
                last = off
            first, size = (0, 1) if kind == SURFACE_ON_SURFACE else (1, 3)
            _body_rows_into(A4, b4, first, size, J, af, A[row:row + size], b[row:row + size])
            row += size
        else:  # a flat tool on a sphere, fixed or moving (scratch: the centre, its velocity in the tool frame)
            sphere_at_time(p, off, Rf, wa, wb, ab)
            flat_tool_rows(Rf, tf, J, af, v, wb, ab, wa, p[off + 17], A[row:row + 1], b[row:row + 1])
            row += 1


@kernel
def tree_residual(q, p, H):
    """The holonomic residuals H(q) of the packed constraints."""
    nb = int(p[0])
    WR, WV, WT, _, _ = workspace(nb)
    oR, ot = WR[0], WV[0]
    forward(q, np.zeros(nb), p, oR, ot, WR[1], WV[1], WV[2], WV[3], WV[4], WV[5])
    nc = int(p[4])
    Rf = WT[8:11]
    tf = WT[11]
    blk = np.empty(14)
    row = 0
    for c in range(nc):
        off = HEAD + BODY * nb + CONS * c
        frame_pose(p, off, oR, ot, Rf, tf)
        kind = int(p[off])
        if kind == LOOP_WELD:  # (p_a' - p_b, log(R_a' R_b^T))
            Ra = Rf.copy()
            for r in range(3):
                H[row + r] = tf[r]
            weld_second_frame(p, off, blk)
            frame_pose(blk, 0, oR, ot, Rf, tf)
            E = np.empty((3, 3))
            for r in range(3):
                H[row + r] -= tf[r]
                for c2 in range(3):
                    E[r, c2] = Ra[r, 0] * Rf[c2, 0] + Ra[r, 1] * Rf[c2, 1] + Ra[r, 2] * Rf[c2, 2]
            rotation_log(E, H[row + 3:row + 6])
            row += 6
        elif kind == AXIS_ALIGNMENT:
            axis_alignment_residual(p, off, oR, Rf, H[row:row + 2])
            row += 2
        elif kind == LOOP_CONNECT:
            for r in range(3):
                H[row + r] = tf[r]
            second_frame(p, off, blk)
            frame_pose(blk, 0, oR, ot, Rf, tf)
            for r in range(3):
                H[row + r] -= tf[r]
            row += 3
        elif kind == POINT_FIXED:  # in the frame's axes, as its rows
            for r in range(3):
                H[row + r] = 0.0
                for c in range(3):
                    H[row + r] += Rf[c, r] * (tf[c] - p[off + 14 + c])
            row += 3
        elif kind == PLANAR_CONTACT:
            planar_contact_residual(Rf, tf, p[off + 14:off + 17], p[off + 17], H[row:row + 3])
            row += 3
        elif kind == POINT_ON_SURFACE:
            res, z = np.empty(5), np.zeros(6)
            st = _point_on_surface(Rf, tf, z, z, p[off + 14:off + SLOT], res, p[off + SLOT])
            H[row] = res[0] if st == 0 else np.nan
            row += 1
        elif kind == SURFACE_ON_SURFACE:
            if p[off + SLOT] == 0.0:
                H[row] = surface_gap(Rf, tf, p[off + 14:off + 14 + PAIR])
            else:
                H[row] = surface_gap_1(Rf, tf, p[off + 14:off + 14 + PAIR])
            row += 1
        elif kind == FRAME_WELDED:
            weld_residual(Rf, tf, p[off + 14:off + 26], H[row:row + 6])
            row += 6
        elif kind == POINT_ON_SPHERE:
            res, z3 = np.empty(5), np.zeros(3)
            point_sphere_terms(tf, z3, z3, p[off + 14:off + 17], p[off + 17], res)
            H[row] = res[0]
            row += 1
        elif kind == TOOL_AXIS_ALONG_NORMAL:
            Ab, bb, z6 = np.empty((2, 6)), np.empty(2), np.zeros(6)
            tool_axis_normal_terms(Rf, tf, z6, p[off + 14:off + 17], Ab, bb, H[row:row + 2])
            row += 2
        elif kind == ROLLING_ON_SURFACE or kind == ROLLING_SPHERES:  # nonholonomic: no residual
            pass
        elif kind == FRAME_MOTION:  # a residual when holonomic
            mode, size = int(p[off + 14]), int(p[off + 15])
            if mode & 2:
                frame_motion_residual(Rf, tf, p[off + 16:off + 28], mode & 1, p[off + 28:off + 28 + 6 * size], size,
                                      H[row:row + size])
                row += size
        elif kind == FLAT_TOOL_ON_CYLINDER:
            vals = np.empty(6)
            cylinder_tool_values(Rf, tf, p[off + 14:off + 14 + CYLINDER], vals)
            H[row] = vals[0]
            H[row + 1] = vals[1]
            row += 2
        else:
            c3, ub, ab = np.empty(3), np.empty(3), np.empty(3)
            sphere_at_time(p, off, Rf, c3, ub, ab)
            dz = 0.0
            for r in range(3):
                dz += Rf[r, 2] * (c3[r] - tf[r])
            H[row] = dz - p[off + 17]
            row += 1


@kernel
def tree_velocity_bias(q, p, a):
    """The velocity terms ``a(q, t)`` (k,) of the packed constraints, ``A v + a = 0`` (Remark 2):
    ``dH/dt = (R^T cd)_z`` for a flat tool on a moving sphere (``cd`` its centre's velocity at the
    packed time), zero for the others."""
    nb = int(p[0])
    WR, WV, WT, _, _ = workspace(nb)
    oR, ot = WR[0], WV[0]
    forward(q, np.zeros(nb), p, oR, ot, WR[1], WV[1], WV[2], WV[3], WV[4], WV[5])
    Rf = WT[8:11]
    tf = WT[11]
    c3, ub, ab = np.empty(3), np.empty(3), np.empty(3)
    row = 0
    for c in range(int(p[4])):
        off = HEAD + BODY * nb + CONS * c
        size = constraint_size(p, off)
        for r in range(size):
            a[row + r] = 0.0
        if int(p[off]) == MOVING_FLAT_TOOL_ON_SPHERE:
            frame_pose(p, off, oR, ot, Rf, tf)
            sphere_at_time(p, off, Rf, c3, ub, ab)
            a[row] = ub[2]
        row += size


@kernel(inline="always")
def constraint_size(p, off):
    """The rows of the packed constraint at ``off`` (by kind; rolling spheres 3, or 4 when they may
    not spin; a frame motion its basis's rows)."""
    kind = int(p[off])
    if kind == LOOP_WELD or kind == FRAME_WELDED:
        return 6
    if kind == POINT_FIXED or kind == PLANAR_CONTACT or kind == LOOP_CONNECT or kind == ROLLING_ON_SURFACE:
        return 3
    if kind == ROLLING_SPHERES:
        return 3 if p[off + 16] != 0.0 else 4
    if kind == FRAME_MOTION:
        return int(p[off + 15])
    if kind == AXIS_ALIGNMENT or kind == FLAT_TOOL_ON_CYLINDER or kind == TOOL_AXIS_ALONG_NORMAL:
        return 2
    return 1


@kernel(inline="always")
def sphere_trajectory(c0, u, amplitude, omega, phase, t, c, cd, cdd):
    """A moving sphere's centre at time ``t`` and its two derivatives (3,) each, per axis::

        c(t) = c0 + u t + amplitude (sin(omega t + phase) - sin(phase))
        cd   = u + amplitude omega cos(omega t + phase),     cdd = -amplitude omega^2 sin(omega t + phase)

    (a constant velocity ``u`` with a harmonic sway, ``c(0) = c0``; every argument (3,) but ``t``)."""
    for r in range(3):
        s = np.sin(omega[r] * t + phase[r])
        c[r] = c0[r] + u[r] * t + amplitude[r] * (s - np.sin(phase[r]))
        cd[r] = u[r] + amplitude[r] * omega[r] * np.cos(omega[r] * t + phase[r])
        cdd[r] = -amplitude[r] * omega[r] * omega[r] * s


@kernel(inline="always")
def sphere_at_time(p, off, R, c, ub, ab):
    """A flat tool's sphere at the packed time :data:`TIME`: its centre ``c`` (3,) and its velocity
    and acceleration in the tool frame ``ub = R^T cd``, ``ab = R^T cdd``
    (:func:`sphere_trajectory` of the packed ``c0, u, amplitude, omega, phase`` at
    ``off + 14, 18, 21, 24, 27``; zero for a fixed sphere)."""
    for r in range(3):
        c[r] = p[off + 14 + r]
        ub[r] = 0.0
        ab[r] = 0.0
    if int(p[off]) == MOVING_FLAT_TOOL_ON_SPHERE:
        cd, cdd = np.empty(3), np.empty(3)
        sphere_trajectory(p[off + 14:off + 17], p[off + 18:off + 21], p[off + 21:off + 24], p[off + 24:off + 27],
                          p[off + 27:off + 30], p[TIME], c, cd, cdd)
        for r in range(3):
            ub[r] = R[0, r] * cd[0] + R[1, r] * cd[1] + R[2, r] * cd[2]
            ab[r] = R[0, r] * cdd[0] + R[1, r] * cdd[1] + R[2, r] * cdd[2]


@kernel
def tree_constrained_dynamics(q, v, tau, p, rcond, qdd, lam):
    """(qdd, lam) of ``M qdd + h = tau + A^T lam``, ``A qdd + b = 0`` (eq. 4) in one call; status
    code as :func:`conmech.dynamics.constrained.constrained_accel` (dependent rows an error)."""
    n = v.shape[0]
    k = lam.shape[0]
    M = np.empty((n, n))
    h = np.empty(n)
    A = np.empty((k, n))
    b = np.empty(k)
    tree_terms(q, v, p, M, h, A, b)
    return constrained_accel(M, h, A, b, tau, rcond, False, constraint_workspace(n, k), qdd, lam)


@kernel(inline="always")
def terms_and_workspace(q, v, p, M, C, N, A, b):
    """:func:`tree_plant_terms` into a fresh workspace that is returned, with the frames'
    kinematics of ``(q, v)`` in it — for kernels that go on to a chart on the same pass."""
    W = workspace(int(p[0]))
    tree_dynamics(q, v, p, M, C, W)
    constraint_rows(v, p, W, A, b)
    for i in range(N.shape[0]):
        N[i] = 0.0
    return W


@kernel
def tree_plant_terms(q, v, p, M, C, N, A, b):
    """The simulator's model kernel (``terms`` of :mod:`conmech.simulation.kernels`): ``C`` holds
    ``h = C + N`` and ``N`` is zero."""
    tree_terms(q, v, p, M, C, A, b)
    for i in range(N.shape[0]):
        N[i] = 0.0
    return 0


@kernel
def flat_tool_rows(R, p, J, a, v, ub, ab, center, rho, A, b):
    """Row and bias of the flat tool tangent to a sphere on an arm (FlatToolOnSphere):
    ``A = A_b J``, ``b = A_b a + Adot_b V`` with ``A_b = [0, 0, -1, -d_y, d_x, 0]``,
    ``d = R^T (c - p)``, ``V = J v``; returns the residual ``H = d_z - rho``.

    A moving sphere (Remark 2), its centre's velocity ``cd`` and acceleration ``cdd`` in the world,
    enters through ``ub = R^T cd`` and ``ab = R^T cdd`` (zeros for a fixed sphere):
    ``ddot = -w x d - (v_l - ub)`` uses the tool's velocity relative to the sphere, and ``b`` gains
    the rate of ``ub`` in the body frame, ``(-w x ub + ab)_z``; the velocity term
    ``a = dH/dt = ub_z`` is the caller's."""
    n = J.shape[1]
    e0, e1, e2 = center[0] - p[0], center[1] - p[1], center[2] - p[2]
    d0 = R[0, 0] * e0 + R[1, 0] * e1 + R[2, 0] * e2
    d1 = R[0, 1] * e0 + R[1, 1] * e1 + R[2, 1] * e2
    d2 = R[0, 2] * e0 + R[1, 2] * e1 + R[2, 2] * e2
    V0 = V1 = V3 = V4 = V5 = 0.0
    for j in range(n):  # V = J v (the third row is not needed)
        V0 += J[0, j] * v[j]
        V1 += J[1, j] * v[j]
        V3 += J[3, j] * v[j]
        V4 += J[4, j] * v[j]
        V5 += J[5, j] * v[j]
        A[0, j] = -J[2, j] - d1 * J[3, j] + d0 * J[4, j]
    ddx = -(V4 * d2 - V5 * d1) - (V0 - ub[0])
    ddy = -(V5 * d0 - V3 * d2) - (V1 - ub[1])
    b[0] = -a[2] - d1 * a[3] + d0 * a[4] - ddy * V3 + ddx * V4 - (V3 * ub[1] - V4 * ub[0]) + ab[2]
    return d2 - rho


@kernel
def planar_contact_rows(R, J, a, v, normal, A, b):
    """Rows and biases of the tool plane (z = 0 of the frame) lying on the world plane
    ``n . x = d`` (PlanarContact): with ``n_b = R^T n``, ``V = J v = (v_l, w)`` and the LOCAL
    spatial acceleration ``a`` at zero joint acceleration, the body rows are ``[n_b, 0]``,
    ``[0, e_x x n_b]``, ``[0, e_y x n_b]`` (``A = A_b J``) and, with ``n_b' = -w x n_b``,
    ``b = A_b a + (n_b' . v_l, (e_x x n_b') . w, (e_y x n_b') . w)``."""
    n = J.shape[1]
    nb0 = R[0, 0] * normal[0] + R[1, 0] * normal[1] + R[2, 0] * normal[2]
    nb1 = R[0, 1] * normal[0] + R[1, 1] * normal[1] + R[2, 1] * normal[2]
    nb2 = R[0, 2] * normal[0] + R[1, 2] * normal[1] + R[2, 2] * normal[2]
    V0 = V1 = V2 = V3 = V4 = V5 = 0.0
    for j in range(n):
        V0 += J[0, j] * v[j]
        V1 += J[1, j] * v[j]
        V2 += J[2, j] * v[j]
        V3 += J[3, j] * v[j]
        V4 += J[4, j] * v[j]
        V5 += J[5, j] * v[j]
        A[0, j] = nb0 * J[0, j] + nb1 * J[1, j] + nb2 * J[2, j]
        A[1, j] = -nb2 * J[4, j] + nb1 * J[5, j]  # e_x x n_b = (0, -nb2, nb1)
        A[2, j] = nb2 * J[3, j] - nb0 * J[5, j]  # e_y x n_b = (nb2, 0, -nb0)
    d0 = -(V4 * nb2 - V5 * nb1)  # n_b' = -w x n_b
    d1 = -(V5 * nb0 - V3 * nb2)
    d2 = -(V3 * nb1 - V4 * nb0)
    b[0] = nb0 * a[0] + nb1 * a[1] + nb2 * a[2] + d0 * V0 + d1 * V1 + d2 * V2
    b[1] = -nb2 * a[4] + nb1 * a[5] - d2 * V4 + d1 * V5
    b[2] = nb2 * a[3] - nb0 * a[5] + d2 * V3 - d0 * V5


@kernel
def point_surface(p, pd, pa, sp, out):
    """Placeholder: a point held on a surface, ``conmech.contact.solve.point_surface_row`` of the
    system's surface (``specialize(point_surface=...)``: a point-on-surface constraint's model)."""
    raise NotImplementedError("bind with specialize(point_surface=...)")


@kernel
def point_surface_1(p, pd, pa, sp, out):
    """Placeholder: :func:`point_surface` of a model's second surface (:data:`SLOT` 1)."""
    raise NotImplementedError("bind with specialize(point_surface_1=...)")


@kernel(inline="always")
def _world_rates(Rf, vf, af, vw, cw):
    """A frame origin's world velocity ``R v_l`` and classical acceleration ``R (a_l + w x v_l)``
    from its LOCAL velocity and spatial acceleration."""
    c = np.empty(3)
    classical_accel(vf, af, c)
    for r in range(3):
        vw[r] = Rf[r, 0] * vf[0] + Rf[r, 1] * vf[1] + Rf[r, 2] * vf[2]
        cw[r] = Rf[r, 0] * c[0] + Rf[r, 1] * c[1] + Rf[r, 2] * c[2]


@kernel(inline="always")
def _point_on_surface(Rf, tf, vf, af, sp, out, slot):
    """:func:`point_surface` (``slot`` 0) or ``point_surface_1`` (1) at a frame origin from its
    world pose and LOCAL velocity and spatial acceleration."""
    vw, cw = np.empty(3), np.empty(3)
    _world_rates(Rf, vf, af, vw, cw)
    if slot == 0.0:
        return point_surface(tf, vw, cw, sp, out)
    return point_surface_1(tf, vw, cw, sp, out)


@kernel
def point_sphere_terms(p, pd, pa, center, radius, out):
    """A point on a sphere (PointOnSphere): from the point ``p``, its velocity ``pd`` and classical
    acceleration ``pa`` (world), ``out`` (5,) = ``(H, n, b)`` with ``H = |p - c| - rho``, the outward
    normal ``n = (p - c) / |p - c|`` (the row is ``n^T J_p``) and the bias
    ``b = n . pa + |pd_t|^2 / |p - c|`` (``pd_t`` the tangential velocity)."""
    d = 0.0
    for i in range(3):
        d += (p[i] - center[i]) ** 2
    d = math.sqrt(d)
    npd = 0.0
    for i in range(3):
        out[1 + i] = (p[i] - center[i]) / d
        npd += out[1 + i] * pd[i]
    b, tt = 0.0, 0.0
    for i in range(3):
        b += out[1 + i] * pa[i]
        t = pd[i] - out[1 + i] * npd
        tt += t * t
    out[0] = d - radius
    out[4] = b + tt / d


@kernel
def tool_axis_normal_terms(R, p, V, center, A, b, H):
    """The tool's x and y axes normal to a sphere's radius at the tool point (ToolAxisAlongNormal):
    rows ``A`` (2, 6) on the body twist ``V``, their rates ``b = Adot V`` (2,) and ``H`` (2,) at the
    pose ``(R, p)``. With ``n_b = R^T (p - c) / r``, ``r = |p - c|``, the row of axis ``e`` is
    ``[(e - n_b (n_b . e))^T / r, (e x n_b)^T]`` and ``H = (n_b)_{x, y}``."""
    rv = np.empty(3)
    for i in range(3):
        rv[i] = p[i] - center[i]
    dist = math.sqrt(rv[0] * rv[0] + rv[1] * rv[1] + rv[2] * rv[2])
    nb = np.empty(3)
    for i in range(3):
        nb[i] = (R[0, i] * rv[0] + R[1, i] * rv[1] + R[2, i] * rv[2]) / dist
    v, w = V[0:3], V[3:6]
    nbv = nb[0] * v[0] + nb[1] * v[1] + nb[2] * v[2]
    wn, nbd = np.empty(3), np.empty(3)
    _cross(w, nb, wn)
    for i in range(3):
        nbd[i] = -wn[i] + (v[i] - nb[i] * nbv) / dist
    e, lin, lind, ang = np.zeros(3), np.empty(3), np.empty(3), np.empty(3)
    for k in range(2):
        e[0], e[1], e[2] = 0.0, 0.0, 0.0
        e[k] = 1.0
        ne, nde = nb[k], nbd[k]
        s = 0.0
        for i in range(3):
            lin[i] = (e[i] - nb[i] * ne) / dist
            lind[i] = -(nbd[i] * ne + nb[i] * nde) / dist - lin[i] * nbv / dist
            s += lind[i] * v[i]
            A[k, i] = lin[i]
        _cross(e, nb, ang)
        for i in range(3):
            A[k, 3 + i] = ang[i]
        _cross(e, nbd, ang)
        b[k] = s + ang[0] * w[0] + ang[1] * w[1] + ang[2] * w[2]
        H[k] = nb[k]


@kernel
def se3_log(R, p, out):
    """``log6`` of the placement ``(R, p)`` (6,), Pinocchio's convention ``(linear, angular)``:
    ``w = log(R)``, ``v = V(w)^-1 p = p - w x p / 2 + c w x (w x p)`` with
    ``c = (1 - (th / 2) cot(th / 2)) / th^2`` (its series ``1/12 + th^2/720 + th^4/30240`` near 0)."""
    rotation_log(R, out[3:6])
    w = out[3:6]
    th = math.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2])
    if th < 1e-2:  # the series: 1 - x cot x cancels below
        t2 = th * th
        c = 1.0 / 12.0 + t2 / 720.0 + t2 * t2 / 30240.0
    else:
        c = (1.0 - 0.5 * th * math.cos(0.5 * th) / math.sin(0.5 * th)) / (th * th)
    wp, wwp = np.empty(3), np.empty(3)
    _cross(w, p, wp)
    _cross(w, wp, wwp)
    for i in range(3):
        out[i] = p[i] - 0.5 * wp[i] + c * wwp[i]


@kernel(inline="always")
def weld_residual(Rf, tf, target, H):
    """``log6(target^-1 oMf)`` (6,) of a frame at ``(Rf, tf)`` welded to ``target`` (rotation (9,
    row-major), translation (3))."""
    Re, pe = np.empty((3, 3)), np.empty(3)
    to_object(target, Rf, tf, Re, pe)
    se3_log(Re, pe, H)


@kernel
def frame_motion_rows(Rf, J, vf, af, world, S, r, A, b):
    """Rows and biases of a frame's motion restricted by ``S V = 0``
    (:class:`conmech.backends.pinocchio.FrameMotion`; ``S`` the basis (r, 6) row-major, flat): on
    the frame's twist in its own axes (``world = 0``: ``A = S J``, ``b = S a``, ``J``, ``a`` its LOCAL
    Jacobian and spatial acceleration at zero joint acceleration) or in world axes at its origin
    (``world = 1``: the origin's velocity and the angular velocity, ``A = S J_w``, ``b = S (a_o,
    alpha)`` with the origin's classical acceleration). Each world row ``s`` acts as the local row
    ``(R^T s_v, R^T s_w)`` on the LOCAL terms."""
    c = np.empty(3)
    classical_accel(vf, af, c)
    sl = np.empty(6)
    for i in range(r):
        for k in range(6):
            sl[k] = S[6 * i + k]
        bi = 0.0
        if world:
            for k in range(3):
                sl[k] = Rf[0, k] * S[6 * i] + Rf[1, k] * S[6 * i + 1] + Rf[2, k] * S[6 * i + 2]
                sl[3 + k] = Rf[0, k] * S[6 * i + 3] + Rf[1, k] * S[6 * i + 4] + Rf[2, k] * S[6 * i + 5]
            for k in range(3):
                bi += sl[k] * c[k] + sl[3 + k] * af[3 + k]
        else:
            for k in range(6):
                bi += sl[k] * af[k]
        b[i] = bi
        for j in range(J.shape[1]):
            s = 0.0
            for k in range(6):
                s += sl[k] * J[k, j]
            A[i, j] = s


@kernel
def frame_motion_residual(Rf, tf, target, world, S, r, H):
    """The residual ``H = S x`` (r,) of a holonomic frame motion at the frame's pose ``(Rf, tf)``:
    ``x = log6(target^-1 oMf)`` in the frame's own axes (``world = 0``), or ``x = (p - p_t,
    log(R R_t^T))`` in world axes (``world = 1``); ``target`` the rotation (9, row-major) and
    translation (3). On the constraint set ``x`` stays in the free motions ``ker S``."""
    x = np.empty(6)
    if world:
        E = np.empty((3, 3))
        for i in range(3):
            x[i] = tf[i] - target[9 + i]
            for j in range(3):
                E[i, j] = Rf[i, 0] * target[3 * j] + Rf[i, 1] * target[3 * j + 1] + Rf[i, 2] * target[3 * j + 2]
        rotation_log(E, x[3:])
    else:
        weld_residual(Rf, tf, target, x)
    for i in range(r):
        s = 0.0
        for k in range(6):
            s += S[6 * i + k] * x[k]
        H[i] = s


@kernel(inline="always")
def _cylinder_body(R, p, cyl, c, a, e1, e2):
    """The cylinder in the tool's axes: its axis point ``c = R^T (c_w - p)``, axis ``a = R^T a_w``
    and the directions ``e1 = R^T e1_w``, ``e2 = R^T (a_w x e1_w)`` that theta is measured in."""
    for r in range(3):
        c[r] = R[0, r] * (cyl[0] - p[0]) + R[1, r] * (cyl[1] - p[1]) + R[2, r] * (cyl[2] - p[2])
        a[r] = R[0, r] * cyl[3] + R[1, r] * cyl[4] + R[2, r] * cyl[5]
        e1[r] = R[0, r] * cyl[6] + R[1, r] * cyl[7] + R[2, r] * cyl[8]
    e2[0] = a[1] * e1[2] - a[2] * e1[1]
    e2[1] = a[2] * e1[0] - a[0] * e1[2]
    e2[2] = a[0] * e1[1] - a[1] * e1[0]


@kernel(inline="always")
def _cylinder_scalars(c, a, e1, e2, rho, out):
    """The six quantities of :func:`cylinder_tool_values` from the cylinder in the tool's axes."""
    ca = c[0] * a[0] + c[1] * a[1] + c[2] * a[2]
    out[0] = c[2] - a[2] * ca - rho  # the axis point nearest the tool origin, c - a (c . a)
    out[1] = a[2]
    out[2] = math.atan2(-e2[2], -e1[2])
    out[3] = -(c[0] * a[0] + c[1] * a[1] + c[2] * a[2])
    out[4] = c[0] * a[1] - c[1] * a[0]
    out[5] = math.atan2(-a[1], a[0])


@kernel
def cylinder_tool_values(R, p, cyl, out):
    """A flat tool (the plane z = 0 of a frame at ``(R, p)``, its normal +z towards the object)
    against a cylinder (``cyl``: :data:`CYLINDER` floats, world): ``out`` (6,) receives the two
    constraint residuals and the four contact coordinates of the tool's pose.

    With the cylinder seen from the tool, ``c = R^T (c_w - p)``, ``a = R^T a_w``:

    - ``H_0 = (c - a (c . a))_z - rho`` [m]: the axis point nearest the tool origin lies ``rho`` in
      front of the tool plane (so the normal force's multiplier acts there, and the moment's
      multiplier is about the tool origin's place along the axis);
    - ``H_1 = a_z`` [-]: the axis is parallel to the plane (the tool touches along a generator);
    - ``theta = atan2(-n . e2, -n . e1)`` [rad]: where the contact line is around the axis (``-n``
      the outward normal there, ``e2 = a x e1``);
    - ``axial = (p - c_w) . a_w`` [m]: the tool origin's position along the axis;
    - ``lateral = (p - c_w) . e_theta`` [m] with ``e_theta = a x (-n)``: its offset from the
      contact line across the generator, in the tool plane;
    - ``yaw = atan2(x_t . e_theta, x_t . a)`` [rad]: the tool's x axis measured from the axis.
    """
    c, a, e1, e2 = np.empty(3), np.empty(3), np.empty(3), np.empty(3)
    _cylinder_body(R, p, cyl, c, a, e1, e2)
    _cylinder_scalars(c, a, e1, e2, cyl[9], out)


@kernel(inline="always")
def _cyl_rates(c, a, e1, e2, V, Vd, second, cd, ad, e1d, e2d, cdd, add, e1dd, e2dd):
    """Rates of the world-fixed cylinder seen from a tool moving with the body twist ``V =
    (v, w)``: directions ``x' = -w x x``, the point ``c' = -w x c - v``; with ``second``, also the
    second rates at the twist rate ``Vd``: ``x'' = -w' x x - w x x'``, ``c'' = -w' x c - w x c' -
    v'``."""
    w0, w1, w2 = V[3], V[4], V[5]
    for x, xd in ((a, ad), (e1, e1d), (e2, e2d), (c, cd)):
        xd[0] = -(w1 * x[2] - w2 * x[1])
        xd[1] = -(w2 * x[0] - w0 * x[2])
        xd[2] = -(w0 * x[1] - w1 * x[0])
    for r in range(3):
        cd[r] -= V[r]
    if second:
        u0, u1, u2 = Vd[3], Vd[4], Vd[5]
        for x, xd, xdd in ((a, ad, add), (e1, e1d, e1dd), (e2, e2d, e2dd), (c, cd, cdd)):
            xdd[0] = -(u1 * x[2] - u2 * x[1]) - (w1 * xd[2] - w2 * xd[1])
            xdd[1] = -(u2 * x[0] - u0 * x[2]) - (w2 * xd[0] - w0 * xd[2])
            xdd[2] = -(u0 * x[1] - u1 * x[0]) - (w0 * xd[1] - w1 * xd[0])
        for r in range(3):
            cdd[r] -= Vd[r]


@kernel(inline="always")
def _angle_rates(X, Y, Xd, Yd, Xdd, Ydd, out1, out2, i):
    """First and second rates of ``atan2(Y, X)`` into ``out1[i]``, ``out2[i]``."""
    r2 = X * X + Y * Y
    num = X * Yd - Y * Xd
    out1[i] = num / r2
    out2[i] = (X * Ydd - Y * Xdd) / r2 - 2.0 * num * (X * Xd + Y * Yd) / (r2 * r2)


@kernel(inline="always")
def _cylinder_scalar_rates(c, a, e1, e2, cd, ad, e1d, e2d, cdd, add, e1dd, e2dd, d1, d2):
    """First (``d1``) and second (``d2``) rates of the six quantities of
    :func:`cylinder_tool_values` from the rates of the cylinder seen from the tool."""
    s0 = s1 = s2 = 0.0  # c . a and its rates
    for r in range(3):
        s0 += c[r] * a[r]
        s1 += cd[r] * a[r] + c[r] * ad[r]
        s2 += cdd[r] * a[r] + 2.0 * cd[r] * ad[r] + c[r] * add[r]
    d1[0] = cd[2] - ad[2] * s0 - a[2] * s1
    d2[0] = cdd[2] - add[2] * s0 - 2.0 * ad[2] * s1 - a[2] * s2
    d1[1] = ad[2]
    d2[1] = add[2]
    _angle_rates(-e1[2], -e2[2], -e1d[2], -e2d[2], -e1dd[2], -e2dd[2], d1, d2, 2)
    d1[3] = -s1
    d2[3] = -s2
    d1[4] = cd[0] * a[1] + c[0] * ad[1] - cd[1] * a[0] - c[1] * ad[0]
    d2[4] = (cdd[0] * a[1] + 2.0 * cd[0] * ad[1] + c[0] * add[1]
             - cdd[1] * a[0] - 2.0 * cd[1] * ad[0] - c[1] * add[0])
    _angle_rates(a[0], -a[1], ad[0], -ad[1], add[0], -add[1], d1, d2, 5)


@kernel
def cylinder_tool_terms(R, p, V, Vd, cyl, vals, rows, bias):
    """The quantities of :func:`cylinder_tool_values` (``vals`` (6,)), their rows on the tool's body
    twist ``V = (v, w)`` (``rows`` (6, 6): ``d vals/dt = rows V``) and their second rates at the
    twist rate ``Vd`` (``bias`` (6,): ``d^2 vals/dt^2 = rows Vd + rows' V``, the whole second rate;
    with ``Vd`` the frame's LOCAL spatial acceleration at zero joint acceleration it is the
    constraint bias of eq. 3)."""
    c, a, e1, e2 = np.empty(3), np.empty(3), np.empty(3), np.empty(3)
    _cylinder_body(R, p, cyl, c, a, e1, e2)
    _cylinder_scalars(c, a, e1, e2, cyl[9], vals)
    X = np.empty((8, 3))
    d1, d2 = np.empty(6), np.empty(6)
    unit = np.zeros(6)
    for k in range(6):  # the rows: first rates at the unit twists
        unit[k] = 1.0
        _cyl_rates(c, a, e1, e2, unit, unit, False, X[0], X[1], X[2], X[3], X[4], X[5], X[6], X[7])
        _cylinder_scalar_rates(c, a, e1, e2, X[0], X[1], X[2], X[3], X[4], X[5], X[6], X[7], d1, d2)
        for i in range(6):
            rows[i, k] = d1[i]
        unit[k] = 0.0
    zero = np.zeros(6)
    _cyl_rates(c, a, e1, e2, V, zero, True, X[0], X[1], X[2], X[3], X[4], X[5], X[6], X[7])
    _cylinder_scalar_rates(c, a, e1, e2, X[0], X[1], X[2], X[3], X[4], X[5], X[6], X[7], d1, d2)
    for i in range(6):  # at Vd = 0 the second rate is the bias alone; rows Vd is added
        acc = d2[i]
        for k in range(6):
            acc += rows[i, k] * Vd[k]
        bias[i] = acc


@kernel
def cylinder_tool_rows(R, p, J, V, Vd, cyl, first, count, A, b, vals):
    """Rows ``A = rows[first:first + count] J`` (LOCAL frame Jacobian ``J`` (6, n)) and biases
    ``b = rows Vd + rows' V`` of :func:`cylinder_tool_terms` — the constraint (``first = 0``,
    ``count = 2``: :class:`conmech.backends.pinocchio.FlatToolOnCylinder`) or contact coordinates
    of a task chart; ``vals`` (6,) receives the quantities."""
    rows, bias = np.empty((6, 6)), np.empty(6)
    cylinder_tool_terms(R, p, V, Vd, cyl, vals, rows, bias)
    n = J.shape[1]
    for i in range(count):
        for j in range(n):
            acc = 0.0
            for k in range(6):
                acc += rows[first + i, k] * J[k, j]
            A[i, j] = acc
        b[i] = bias[first + i]


@kernel
def planar_contact_residual(R, p, normal, offset, H):
    """``H = (n . p - d, n . x_t, n . y_t)`` of PlanarContact (the frame's height above the plane
    and its z axis along the normal)."""
    H[0] = normal[0] * p[0] + normal[1] * p[1] + normal[2] * p[2] - offset
    H[1] = normal[0] * R[0, 0] + normal[1] * R[1, 0] + normal[2] * R[2, 0]
    H[2] = normal[0] * R[0, 1] + normal[1] * R[1, 1] + normal[2] * R[2, 1]


@kernel
def rolling_rows(R, p, V, center, A, b):
    """Rows and bias of rolling without slipping or spin of a flat fingertip on a sphere
    (FingerRollingOnSphere), on the body twist ``V = (v, omega)``:
    ``A = [[1, 0, 0, 0, 0, -d_y], [0, 1, 0, 0, 0, d_x], [0, 0, 0, 0, 0, 1]]`` and
    ``b = (-omega_z ddot_y, omega_z ddot_x, 0)``, ``ddot = -omega x d - v``, ``d = R^T (c - p)``."""
    e0, e1, e2 = center[0] - p[0], center[1] - p[1], center[2] - p[2]
    d0 = R[0, 0] * e0 + R[1, 0] * e1 + R[2, 0] * e2
    d1 = R[0, 1] * e0 + R[1, 1] * e1 + R[2, 1] * e2
    d2 = R[0, 2] * e0 + R[1, 2] * e1 + R[2, 2] * e2
    for i in range(3):
        for j in range(6):
            A[i, j] = 0.0
    A[0, 0] = 1.0
    A[0, 5] = -d1
    A[1, 1] = 1.0
    A[1, 5] = d0
    A[2, 5] = 1.0
    w0, w1, w2 = V[3], V[4], V[5]
    dd0 = -(w1 * d2 - w2 * d1) - V[0]
    dd1 = -(w2 * d0 - w0 * d2) - V[1]
    b[0] = -w2 * dd1
    b[1] = w2 * dd0
    b[2] = 0.0


@kernel(inline="always")
def world_frame_terms(Rf, tf, J, vf, af, Jw, Vw, Cw, o):
    """A frame's terms in world axes (Pinocchio's LOCAL_WORLD_ALIGNED) from its pose and LOCAL terms
    (:func:`frame_terms`): the Jacobian ``Jw`` (6, nb), the velocity ``Vw = (v_o, omega)``, the
    accelerations at zero joint acceleration ``Cw = (a_o, alpha)`` (the origin's classical one and
    the angular one) and the origin ``o`` (3,)."""
    c = np.empty(3)
    classical_accel(vf, af, c)
    for r in range(3):
        o[r] = tf[r]
        Vw[r] = Rf[r, 0] * vf[0] + Rf[r, 1] * vf[1] + Rf[r, 2] * vf[2]
        Vw[3 + r] = Rf[r, 0] * vf[3] + Rf[r, 1] * vf[4] + Rf[r, 2] * vf[5]
        Cw[r] = Rf[r, 0] * c[0] + Rf[r, 1] * c[1] + Rf[r, 2] * c[2]
        Cw[3 + r] = Rf[r, 0] * af[3] + Rf[r, 1] * af[4] + Rf[r, 2] * af[5]
        for j in range(J.shape[1]):
            Jw[r, j] = Rf[r, 0] * J[0, j] + Rf[r, 1] * J[1, j] + Rf[r, 2] * J[2, j]
            Jw[3 + r, j] = Rf[r, 0] * J[3, j] + Rf[r, 1] * J[4, j] + Rf[r, 2] * J[5, j]


@kernel
def rolling_spheres_rows(oa, Ja, Va, Ca, ob, Jb, Vb, Cb, ra, rb, size, A, b):
    """Rows and biases of two spheres rolling on each other
    (:class:`conmech.backends.pinocchio.RollingSpheres`), from their centres' frames in world axes
    (:func:`world_frame_terms`: origins ``oa``, ``ob``, Jacobians ``J`` (6, n), velocities ``V``,
    accelerations at zero joint acceleration ``C``) and radii: with ``d = |oa - ob|``,
    ``n = (oa - ob) / d`` and the contact point ``p = ob + rb n``, the rows are the relative
    velocity of the two material points at ``p``, ``A v = v_a(p) - v_b(p)``, and

        b = a_a(p) - a_b(p) + omega_a x (pdot - v_a(p)) - omega_b x (pdot - v_b(p)),

    ``pdot = v_b + rb ndot``, ``ndot = (I - n n^T)(v_a - v_b) / d``; with ``size == 4`` (no spin) the
    row ``n . (omega_a - omega_b)`` with the bias ``ndot . (omega_a - omega_b) + n . (alpha_a - alpha_b)``.
    Coincident centres (no normal) give NaN rows."""
    n = np.empty(3)
    d = 0.0
    for r in range(3):
        n[r] = oa[r] - ob[r]
        d += n[r] * n[r]
    d = math.sqrt(d)
    sc = np.empty((12, 3))
    rA, rB, vpa, vpb, ndot, pdot, x, y, t1, t2, wa, wb = (sc[0], sc[1], sc[2], sc[3], sc[4], sc[5], sc[6], sc[7],
                                                         sc[8], sc[9], sc[10], sc[11])
    for r in range(3):
        n[r] /= d  # (NaN for coincident centres)
        rA[r] = ob[r] + rb * n[r] - oa[r]
        rB[r] = rb * n[r]
        wa[r], wb[r] = Va[3 + r], Vb[3 + r]
    _cross(wa, rA, x)
    _cross(wb, rB, y)
    for r in range(3):
        vpa[r] = Va[r] + x[r]
        vpb[r] = Vb[r] + y[r]
    dv = 0.0
    for r in range(3):
        dv += n[r] * (Va[r] - Vb[r])
    for r in range(3):
        ndot[r] = (Va[r] - Vb[r] - n[r] * dv) / d
        pdot[r] = Vb[r] + rb * ndot[r]
    # the material points' accelerations: a_o + alpha x r + omega x (omega x r)
    _cross(Ca[3:], rA, t1)
    _cross(wa, x, t2)
    for r in range(3):
        b[r] = Ca[r] + t1[r] + t2[r]
    _cross(Cb[3:], rB, t1)
    _cross(wb, y, t2)
    for r in range(3):
        b[r] -= Cb[r] + t1[r] + t2[r]
        x[r] = pdot[r] - vpa[r]
        y[r] = pdot[r] - vpb[r]
    _cross(wa, x, t1)
    _cross(wb, y, t2)
    for r in range(3):
        b[r] += t1[r] - t2[r]
    for j in range(A.shape[1]):  # v_p = v_o + omega x r on each column
        ca0, ca1, ca2 = Ja[3, j], Ja[4, j], Ja[5, j]
        cb0, cb1, cb2 = Jb[3, j], Jb[4, j], Jb[5, j]
        A[0, j] = Ja[0, j] + ca1 * rA[2] - ca2 * rA[1] - (Jb[0, j] + cb1 * rB[2] - cb2 * rB[1])
        A[1, j] = Ja[1, j] + ca2 * rA[0] - ca0 * rA[2] - (Jb[1, j] + cb2 * rB[0] - cb0 * rB[2])
        A[2, j] = Ja[2, j] + ca0 * rA[1] - ca1 * rA[0] - (Jb[2, j] + cb0 * rB[1] - cb1 * rB[0])
        if size == 4:
            A[3, j] = n[0] * (ca0 - cb0) + n[1] * (ca1 - cb1) + n[2] * (ca2 - cb2)
    if size == 4:
        s = 0.0
        for r in range(3):
            s += ndot[r] * (wa[r] - wb[r]) + n[r] * (Ca[3 + r] - Cb[3 + r])
        b[3] = s


@kernel
def tree_frame(q, v, p, fr, Rf, tf, J, vf, af):
    """Kinematics of one frame (block ``fr`` = (0, parent body, rotation (9), translation (3)))
    at (q, v): world pose, LOCAL Jacobian, LOCAL velocity and spatial acceleration (qdd = 0)."""
    WR, WV, WT, _, _ = workspace(int(p[0]))
    forward(q, v, p, WR[0], WV[0], WR[1], WV[1], WV[2], WV[3], WV[4], WV[5])
    frame_terms(p, fr, 0, WR[0], WV[0], WV[2], WV[3], WV[4], WV[5], Rf, tf, J, vf, af, WT)


@kernel
def tree_potential(q, p):
    """Gravitational potential energy ``V = -sum_i m_i g . (R_i c_i + t_i)``."""
    nb = int(p[0])
    WR, WV, WT, _, _ = workspace(nb)
    oR, ot = WR[0], WV[0]
    forward(q, np.zeros(nb), p, oR, ot, WR[1], WV[1], WV[2], WV[3], WV[4], WV[5])
    V = 0.0
    for i in range(nb):
        o = HEAD + BODY * i
        for r in range(3):
            x = ot[i, r] + oR[i, r, 0] * p[o + 18] + oR[i, r, 1] * p[o + 19] + oR[i, r, 2] * p[o + 20]
            V -= p[o + 17] * p[1 + r] * x
    return V
