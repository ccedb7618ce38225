"""A chart of any arm's constraint manifold from task coordinates (Section III.A without a
hand-written chart).

For a Pinocchio system with ``k`` holonomic constraint rows ``H(q) = c`` and ``m = n - k`` task
coordinates ``s(q)`` — components of a frame's position in the world, joint coordinates, and the
contact coordinates a constraint offers (where a flat tool touches a cylinder, say) — the
map ``phi = s(q)`` restricted to ``Q = {H = c}`` is a chart wherever the stacked Jacobian
``G = [J_s; A]`` (n x n) is invertible. Its inverse ``psi`` is a Newton solve of
``[s(q) - phi; H(q) - c] = 0``, and differentiating ``G qdot = (phidot, 0)`` gives::

    J = dpsi/dphi = G^{-1} [I_m; 0],        Jdot phidot = -G^{-1} [Jdot_s qdot; A' qdot]

with ``Jdot_s qdot`` the frame's classical acceleration at zero joint acceleration and
``A' qdot = b`` the constraint bias (eq. 3). The singularity monitor is ``cond(G)`` (from its
singular values): a :class:`~conmech.errors.ChartDomainError` above ``cond_max`` — where the task
coordinates stop being coordinates of ``Q`` (the arm is singular, or a task coordinate moves only
along a constrained direction).

The solve is one kernel (:func:`frame_task_solve`); the controller's compiled path evaluates the
model terms, the constraint rows and this chart in one pass of conmech's compiled tree
(:func:`frame_task_model_and_chart`), the per-call path takes the kinematics from Pinocchio.

:class:`FrameVelocityBasis` is the same construction at velocity level, for any constraint set —
nonholonomic rows (rolling) included: ``m = n - k`` quasi-velocities ``u = J_s v`` (the rates of
task coordinates, or a frame's angular velocity components, which are no coordinates' rates) give
the velocity basis ``v = J u`` of eq. 21 with the same ``J`` and ``Jdot u``.
"""

from __future__ import annotations

import re
from collections.abc import Sequence

import numpy as np

from .._jit.tree import (
    CYLINDER,
    classical_accel,
    constraint_rows,
    cylinder_tool_rows,
    forward,
    frame_terms,
    terms_and_workspace,
    tree_residual,
    tree_retract,
)
from .._jit.tree import workspace as tree_workspace
from ..compile import kernel
from ..dynamics.chart import Chart, ChartState
from ..dynamics.system import DataViews
from ..errors import ChartDomainError, NonFiniteError, ShapeError
from ..geometry.se3 import euler_zyx_row
from ..linalg import NO_CONVERGENCE, lu_solve, svd_jacobi
from .pinocchio import pin

__all__ = ["FrameTaskChart", "FrameTaskChartData", "FrameVelocityBasis", "frame_task_solve",
           "frame_task_model_and_chart", "frame_task_psi", "frame_task_newton_tree", "FRAME_TASK_SINGULAR"]

_AXIS = {"x": 0, "y": 1, "z": 2}
#: Status of :func:`frame_task_solve`: ``cond([J_s; A])`` above ``cond_max`` (or exactly singular).
FRAME_TASK_SINGULAR = 7
#: Floats per task coordinate in the chart's kernel parameters: kind (0 frame, 1 joint, 2 contact
#: coordinate of a flat tool on a cylinder, 3 a frame's angular velocity component, 4 a frame's
#: yaw, pitch or roll angle: :func:`conmech.geometry.se3.euler_zyx_row`), axis or
#: quantity index (a joint's index in ``q``), the frame's 14-float block
#: (:meth:`PinocchioSystem.frame_block`; a joint's index in ``v`` in its first float), the
#: cylinder (:data:`conmech._jit.tree.CYLINDER`).
_ROW = 16 + CYLINDER
#: Floats before the rows: ``cond_max`` and whether the kernel is a velocity basis's (``phi = phidot``).
_HEAD = 2
_CONTACT = re.compile(r"contact(\d*)\.(\w+)")
#: The angles of :func:`conmech.geometry.se3.euler_zyx_row`, by their index.
_EULER = {"yaw": 0, "pitch": 1, "roll": 2}


@kernel
def frame_task_solve(Js, A, top, bottom, cond_max, J, x, info):
    """With ``G = [J_s; A]`` (n, n): ``J = G^{-1} [I_m; 0]`` and ``x = G^{-1} [top; bottom]`` —
    the chart's ``J`` and, with ``top = -Jdot_s qdot`` and ``bottom = -b``, its ``Jdot phidot``
    (or, with ``top = -(s(q) - phi)`` and ``bottom = -(H(q) - c)``, a Newton step of ``psi``).

    ``info[0]`` receives ``cond(G)`` from a one-sided Jacobi SVD (no Gram matrix); returns 0, or
    :data:`FRAME_TASK_SINGULAR` when it exceeds ``cond_max``.
    """
    m, n = Js.shape
    k = A.shape[0]
    G = np.empty((n, n))
    for i in range(m):
        for j in range(n):
            G[i, j] = Js[i, j]
    for r in range(k):
        for j in range(n):
            G[m + r, j] = A[r, j]
    U, sv, V = np.empty((n, n)), np.empty(n), np.empty((n, n))
    if svd_jacobi(G, U, sv, V) < 0 or not sv[n - 1] > 0.0:
        info[0] = np.inf
        return FRAME_TASK_SINGULAR
    info[0] = sv[0] / sv[n - 1]
    if not info[0] <= cond_max:
        return FRAME_TASK_SINGULAR
    X = np.zeros((n, m + 1))
    for i in range(m):
        X[i, i] = 1.0
        X[i, m] = top[i]
    for r in range(k):
        X[m + r, m] = bottom[r]
    if not lu_solve(G, X):
        return FRAME_TASK_SINGULAR
    for r in range(n):
        for c in range(m):
            J[r, c] = X[r, c]
        x[r] = X[r, m]
    return 0


@kernel(error_model="numpy")
def frame_task_model_and_chart(q, v, mp, cp, M, C, N, A, b, phi, phidot, J, jd):
    """The model terms (``C`` holds ``h = C + N``, ``N`` zero) and the frame-task chart from one
    forward pass of the packed tree ``mp`` (:func:`conmech.control.laws.model_and_chart`):
    ``cp = (cond_max, velocity, then per task coordinate: kind, axis or quantity (a joint's index in
    ``q``), frame block (14; a joint's index in ``v``), cylinder)``. A frame coordinate's row of
    ``J_s`` is the world-aligned linear Jacobian's, and its ``Jdot_s qdot`` the world classical
    acceleration ``R (a_l + w x v_l)`` at zero joint acceleration; an angular velocity component's
    the world angular rows and acceleration; a contact coordinate's are
    :func:`conmech._jit.tree.cylinder_tool_rows`'. With ``velocity`` (a :class:`FrameVelocityBasis`),
    ``phi = phidot = u = J_s v``."""
    n = v.shape[0]
    m = phi.shape[0]
    WR, WV, WT, Ja, W6 = terms_and_workspace(q, v, mp, M, C, N, A, b)
    Js = np.zeros((m, n))
    top = np.zeros(m)
    _task_rows(q, v, mp, cp, WR, WV, WT, Ja, W6, phi, phidot, Js, top)
    bottom = np.empty(A.shape[0])
    for r in range(A.shape[0]):
        bottom[r] = -b[r]
    info = np.empty(1)
    return frame_task_solve(Js, A, top, bottom, cp[0], J, jd, info)


@kernel(inline="always")
def _same_frame(cp, a, b):
    """Whether the 14-float frame blocks of ``cp`` at ``a`` and ``b`` are the same frame's."""
    for i in range(14):
        if cp[a + i] != cp[b + i]:
            return False
    return True


@kernel(inline="always")
def _task_rows(q, v, mp, cp, WR, WV, WT, Ja, W6, phi, phidot, Js, top):
    """The task coordinates ``phi = s(q)`` (m,), their rates ``phidot = J_s v``, rows ``J_s``
    (m, n, zero on entry) and ``top = -Jdot_s v`` (m,) from a forward pass of the packed tree in
    the workspace ``(WR, WV, WT, Ja, W6)``; ``cp`` as in :func:`frame_task_model_and_chart` (a joint
    coordinate's row holds its index in ``q`` and in ``v``)."""
    n = v.shape[0]
    m = phi.shape[0]
    R = WT[8:11]
    t = WT[11]
    vf = W6[0]
    af = W6[1]
    c = np.empty(3)
    vals = np.empty(6)
    last = -1  # the offset of the frame block whose kinematics are in (R, t, Ja, vf, af)
    for i in range(m):
        o = _HEAD + _ROW * i
        idx = int(cp[o + 1])
        if cp[o] != 1.0 and not (last >= 0 and _same_frame(cp, last, o + 2)):
            frame_terms(mp, cp, o + 2, WR[0], WV[0], WV[2], WV[3], WV[4], WV[5], R, t, Ja, vf, af, WT)
            last = o + 2  # (rows on one frame, e.g. a pose's six, share one evaluation)
        if cp[o] == 1.0:
            phi[i] = q[idx]
            Js[i, int(cp[o + 2])] = 1.0
        elif cp[o] == 2.0:
            cylinder_tool_rows(R, t, Ja, vf, af, cp[o + 16:o + 16 + CYLINDER], idx, 1, Js[i:i + 1], top[i:i + 1],
                               vals)
            phi[i] = vals[idx]
            top[i] = -top[i]
        elif cp[o] == 4.0:
            ang, jd = euler_zyx_row(R, Ja, vf, af, idx, Js[i])
            phi[i] = ang
            top[i] = -jd
        else:
            k0 = 3 if cp[o] == 3.0 else 0  # the angular rows, or the origin's linear ones
            if k0 == 0:
                phi[i] = t[idx]
                classical_accel(vf, af, c)
            else:
                phi[i] = np.nan  # (no coordinate has this rate)
                for r in range(3):
                    c[r] = af[3 + r]
            for j in range(n):
                Js[i, j] = R[idx, 0] * Ja[k0, j] + R[idx, 1] * Ja[k0 + 1, j] + R[idx, 2] * Ja[k0 + 2, j]
            top[i] = -(R[idx, 0] * c[0] + R[idx, 1] * c[1] + R[idx, 2] * c[2])
        acc = 0.0
        for j in range(n):
            acc += Js[i, j] * v[j]
        phidot[i] = acc
        if cp[1] != 0.0:
            phi[i] = acc


@kernel
def task_newton_terms(q, mp, cp, s, Js, A, H):
    """Placeholder: the task coordinates ``s(q)`` (m,), their rows ``J_s`` (m, n), the constraint
    rows ``A`` (k, n) and residual ``H(q)`` (k,) at ``q`` (``specialize`` / ``bind``
    ``task_newton_terms=...``: :func:`frame_task_newton_tree`, or Pinocchio's per call)."""
    raise NotImplementedError("bind with specialize(task_newton_terms=...)")


@kernel(error_model="numpy")
def frame_task_newton_tree(q, mp, cp, s, Js, A, H):
    """``task_newton_terms`` from conmech's compiled tree: one forward pass of the kinematics at
    zero velocity (no mass matrix or bias forces), the constraint rows and the task rows on it
    (:func:`_task_rows`), and :func:`conmech._jit.tree.tree_residual`; ``cp`` as in
    :func:`frame_task_model_and_chart`."""
    n = Js.shape[1]
    k = A.shape[0]
    m = s.shape[0]
    v = np.zeros(n)
    b = np.empty(k)
    W = tree_workspace(int(mp[0]))
    WR, WV, WT, Ja, W6 = W
    forward(q, v, mp, WR[0], WV[0], WR[1], WV[1], WV[2], WV[3], WV[4], WV[5])
    constraint_rows(v, mp, W, A, b)
    for i in range(m):
        for j in range(n):
            Js[i, j] = 0.0
    phidot, top = np.empty(m), np.empty(m)
    _task_rows(q, v, mp, cp, WR, WV, WT, Ja, W6, s, phidot, Js, top)
    tree_residual(q, mp, H)


@kernel
def task_retract(q, dv, mp, out):
    """Placeholder: ``out = q (+) dv`` (nq,) for the step ``dv`` (n,) (``specialize`` / ``bind``
    ``task_retract=...``: :func:`conmech._jit.tree.tree_retract`, or the system's per call)."""
    raise NotImplementedError("bind with specialize(task_retract=...)")


@kernel(error_model="numpy")
def frame_task_psi(q, phi, n, mp, cp, wrap, tol, max_iter, info):
    """``psi(phi)`` of a :class:`FrameTaskChart`: Newton on ``[s(q) - phi; H(q)] = 0`` from ``q``
    (nq,), in place, with the steps ``G dq = -[s(q) - phi; H(q)]``, ``G = [J_s; A]``
    (:func:`frame_task_solve`; ``dq`` (n,) applied by the placeholder ``task_retract``: ``q + dq``,
    or the exponential of a free flyer's configuration); the differences of the coordinates with
    ``wrap[i] != 0`` (angles) wrapped into ``[-pi, pi)``. The terms come from the placeholder ``task_newton_terms``
    (``mp``, ``cp`` its parameters; ``cp[0]`` is ``cond_max``). ``info`` (2,) receives the last
    ``cond(G)`` and the last residual ``max(|s - phi|, |H|)``. Returns 0 (converged to ``tol`` within
    ``max_iter`` evaluations), :data:`FRAME_TASK_SINGULAR` or
    :data:`conmech.linalg.NO_CONVERGENCE`."""
    m = phi.shape[0]
    k = n - m
    qn = np.empty(q.shape[0])
    s, Js, A, H = np.empty(m), np.empty((m, n)), np.empty((k, n)), np.empty(k)
    top, bottom, J, x, cond = np.empty(m), np.empty(k), np.empty((n, m)), np.empty(n), np.empty(1)
    info[0] = np.nan
    for _ in range(max_iter):
        task_newton_terms(q, mp, cp, s, Js, A, H)
        err = 0.0
        for i in range(m):
            d = phi[i] - s[i]
            if wrap[i] != 0.0:
                d = (d + np.pi) % (2.0 * np.pi) - np.pi
            top[i] = d
            a = abs(d)
            if a > err or a != a:  # a NaN sticks: once err is NaN no comparison replaces it
                err = a
        for r in range(k):
            bottom[r] = -H[r]
            a = abs(H[r])
            if a > err or a != a:
                err = a
        info[1] = err
        if err <= tol:
            return 0
        st = frame_task_solve(Js, A, top, bottom, cp[0], J, x, cond)
        info[0] = cond[0]
        if st != 0:
            return st
        task_retract(q, x, mp, qn)
        for j in range(q.shape[0]):
            q[j] = qn[j]
    return NO_CONVERGENCE


class _TaskRows:
    """Task coordinates of a Pinocchio system, parsed once: their values ``s(q)``, rows ``J_s`` and
    ``Jdot_s v`` (:meth:`rows`), and their kernel parameters (:meth:`kernel_rows`).

    ``"FRAME.x"`` / ``".y"`` / ``".z"`` (a frame origin's world position), ``"FRAME.yaw"`` /
    ``".pitch"`` / ``".roll"`` (its orientation: :func:`conmech.geometry.se3.euler_zyx_row`), ``"q3"`` / a joint name,
    ``"contact.NAME"`` (``"contactI.NAME"``) of a constraint that offers contact coordinates, and —
    for a velocity basis (``owner`` ``"FrameVelocityBasis"``) — ``"FRAME.wx"`` / ``".wy"`` / ``".wz"``
    (the frame's angular velocity in world axes [rad/s], the rate of no coordinate). ``owner`` names
    the class in the errors; ``m = n - k`` coordinates are needed."""

    def __init__(self, system, coordinates: Sequence[str], owner: str):
        model = system.model
        angular = owner == "FrameVelocityBasis"  # (a velocity basis's rows need not be coordinates' rates)
        if system.is_rheonomic:
            raise ValueError(f"{owner} does not handle moving (rheonomic) constraints: its rows would be those of "
                             f"one time; use the moving sphere's contact chart (ArmContactChart(velocity=...))")
        self.system, self.model, self.n, self.m = system, model, model.nv, model.nv - system.k
        what = ("free velocities", "quasi-velocities") if angular else ("free coordinates", "task coordinates")
        if len(coordinates) != self.m:
            raise ValueError(f"{self.n} joints with {system.k} constraint rows leave {self.m} {what[0]}; got "
                             f"{len(coordinates)} {what[1]} {list(coordinates)}")
        frames = [f.name for f in model.frames]
        joints = list(model.names)[1:]
        self.frame_rows: list[tuple[int, int, int]] = []  # (row of s, frame id, axis)
        self.angular_rows: list[tuple[int, int, int]] = []  # (row of s, frame id, axis)
        self.euler_rows: list[tuple[int, int, int]] = []  # (row of s, frame id, angle: _EULER)
        self.joint_rows: list[tuple[int, int, int]] = []  # (row of s, index in q, index in v)
        self.contact_rows: list[tuple[int, object, int]] = []  # (row of s, constraint, quantity index)
        extra = ", FRAME.wx|wy|wz" if angular else ""
        for i, c in enumerate(coordinates):
            m = re.fullmatch(r"(.+)\.([xyz])", c)
            mw = re.fullmatch(r"(.+)\.w([xyz])", c) if angular else None
            mc = _CONTACT.fullmatch(c)
            me = re.fullmatch(r"(.+)\.(yaw|pitch|roll)", c)
            if mc and not ((m or me) and (m or me).group(1) in frames):  # (a frame called "contact" is a frame)
                self.contact_rows.append((i, *self._contact_coordinate(system, c, mc)))
            elif me:
                if me.group(1) not in frames:
                    raise ValueError(f"task coordinate {c!r}: no frame {me.group(1)!r}; frames: {', '.join(frames)}")
                self.euler_rows.append((i, model.getFrameId(me.group(1)), _EULER[me.group(2)]))
            elif m or mw:
                name, ax = (m or mw).group(1), (m or mw).group(2)
                if name not in frames:
                    raise ValueError(f"task coordinate {c!r}: no frame {name!r}; frames: {', '.join(frames)}")
                (self.frame_rows if m else self.angular_rows).append((i, model.getFrameId(name), _AXIS[ax]))
            elif (re.fullmatch(r"q\d+", c) and int(c[1:]) < model.nq) or c in joints:
                jm = (model.joints[model.getJointId(c)] if c in joints else
                      next(j for j in model.joints[1:] if j.idx_q <= int(c[1:]) < j.idx_q + j.nq))
                if jm.nq != 1 or jm.nv != 1:
                    raise ValueError(f"task coordinate {c!r}: a coordinate of a {jm.shortname()} (nq = {jm.nq}, "
                                     f"nv = {jm.nv}) is not a task coordinate; use a frame's position")
                self.joint_rows.append((i, jm.idx_q if c in joints else int(c[1:]), jm.idx_v))
            else:
                raise ValueError(f"task coordinate {c!r} is neither FRAME.x|y|z|yaw|pitch|roll{extra} nor "
                                 f"q0..q{model.nq - 1} nor a "
                                 f"joint name ({', '.join(joints)}) nor contact.NAME")

    @staticmethod
    def _contact_coordinate(system, name: str, match) -> tuple[object, int]:
        """The constraint and quantity index of the contact coordinate ``name``."""
        offering = [(i, c) for i, c in enumerate(system.constraints)
                    if hasattr(c, "cylinder") and hasattr(c, "coordinate_names")]
        if not offering:
            raise ValueError(f"task coordinate {name!r}: no constraint of the system offers contact coordinates "
                             f"(a FlatToolOnCylinder does)")
        if match.group(1):
            index = int(match.group(1))
            found = [c for i, c in offering if i == index]
            if not found:
                raise ValueError(f"task coordinate {name!r}: constraint {index} offers no contact coordinates; "
                                 f"those that do: {', '.join(str(i) for i, _ in offering)}")
            con = found[0]
        else:
            con = offering[0][1]
        if match.group(2) not in con.coordinate_names:
            raise ValueError(f"task coordinate {name!r}: a {type(con).__name__} has the contact coordinates "
                             f"{', '.join(con.coordinate_names)}")
        return con, 2 + con.coordinate_names.index(match.group(2))

    def rows(self, d, q, v):
        """``s(q)`` (NaN for an angular velocity component), ``J_s`` (m, n) and ``Jdot_s v`` at
        ``(q, v)``, with the kinematics computed in the ``pinocchio.Data`` ``d``."""
        s, Js, acc = np.empty(self.m), np.zeros((self.m, self.n)), np.zeros(self.m)
        if self.frame_rows or self.angular_rows or self.contact_rows or self.euler_rows:
            pin.forwardKinematics(self.model, d, q, v, np.zeros(self.n))
            pin.computeJointJacobians(self.model, d, q)
            pin.updateFramePlacements(self.model, d)
            lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
            for i, fid, ax in self.frame_rows:
                s[i] = d.oMf[fid].translation[ax]
                Js[i] = pin.getFrameJacobian(self.model, d, fid, lwa)[ax]
                acc[i] = pin.getFrameClassicalAcceleration(self.model, d, fid, lwa).linear[ax]
            for i, fid, ax in self.angular_rows:
                s[i] = np.nan
                Js[i] = pin.getFrameJacobian(self.model, d, fid, lwa)[3 + ax]
                acc[i] = pin.getFrameAcceleration(self.model, d, fid, lwa).angular[ax]
            local = pin.ReferenceFrame.LOCAL
            for i, fid, idx in self.euler_rows:
                J = np.ascontiguousarray(pin.getFrameJacobian(self.model, d, fid, local))
                af = np.ascontiguousarray(pin.getFrameAcceleration(self.model, d, fid, local).vector)
                s[i], acc[i] = euler_zyx_row(np.ascontiguousarray(d.oMf[fid].rotation), J, J @ v, af, idx, Js[i])
            vals = np.empty(6)
            for i, con, idx in self.contact_rows:
                fid = con.fid
                J = np.ascontiguousarray(pin.getFrameJacobian(self.model, d, fid, pin.ReferenceFrame.LOCAL))
                af = np.ascontiguousarray(pin.getFrameAcceleration(self.model, d, fid, pin.ReferenceFrame.LOCAL).vector)
                X = d.oMf[fid]
                cylinder_tool_rows(np.ascontiguousarray(X.rotation), np.ascontiguousarray(X.translation), J, J @ v, af,
                                   con.cylinder, idx, 1, Js[i:i + 1], acc[i:i + 1], vals)
                s[i] = vals[idx]
        for i, j, jv in self.joint_rows:
            s[i] = q[j]
            Js[i, jv] = 1.0
        return s, Js, acc

    def kernel_rows(self) -> np.ndarray:
        """The rows' part of :func:`frame_task_model_and_chart`'s parameters (``_ROW`` floats each)."""
        rows = np.zeros(_ROW * self.m)
        for kind, group in ((0.0, self.frame_rows), (3.0, self.angular_rows), (4.0, self.euler_rows)):
            for i, fid, ax in group:
                rows[_ROW * i:_ROW * i + 2] = (kind, ax)
                rows[_ROW * i + 2:_ROW * i + 16] = self.system.frame_block(self.model.frames[fid].name)
        for i, j, jv in self.joint_rows:
            rows[_ROW * i:_ROW * i + 3] = (1.0, j, jv)
        for i, con, idx in self.contact_rows:
            rows[_ROW * i:_ROW * i + 2] = (2.0, idx)
            rows[_ROW * i + 2:_ROW * i + 16] = self.system.frame_block(con.frame)
            rows[_ROW * i + 16:_ROW * (i + 1)] = con.cylinder
        return rows


def _solve_rows(Js, A, top, bottom, cond_max, names, q, data):
    """:func:`frame_task_solve` at ``q``: ``(J, x)``, ``cond(G)`` kept in ``data.condition``; raises a
    ChartDomainError at a singular ``G`` naming the task coordinates."""
    n, m = A.shape[1], Js.shape[0]
    J, x, info = np.empty((n, m)), np.empty(n), np.empty(1)
    st = frame_task_solve(np.ascontiguousarray(Js), np.ascontiguousarray(A), np.ascontiguousarray(top, dtype=float),
                          np.ascontiguousarray(bottom, dtype=float), cond_max, J, x, info)
    data.condition = float(info[0])
    if st != 0:
        raise ChartDomainError(f"the task coordinates {list(names)} are singular at q = "
                               f"{np.array2string(q, precision=4)}: cond([J_s; A]) = {info[0]:.3g} > cond_max = "
                               f"{cond_max:g}; move the task away or choose other coordinates")
    return J, x


class FrameTaskChartData:
    """The data of a :class:`FrameTaskChart` (or a :class:`FrameVelocityBasis`): a Pinocchio
    workspace, the Newton seed (the last configuration found; empty for a basis), the last
    ``cond(G)`` and a view of the system on its own data (the constraints' warm starts)."""

    __slots__ = ("model", "pin", "seed", "condition", "system")

    def __init__(self, chart: FrameTaskChart):
        self.model = chart.model
        self.pin = chart.model.createData()
        self.seed = chart.seed.copy()
        self.condition = np.nan
        self.system = chart.system.with_data(chart.system.create_data())  # the constraints' own data


class FrameTaskChart(DataViews, Chart):
    """Task coordinates of a robot (an arm, or a floating base on held feet) as a chart of its
    constraint manifold.

    Parameters
    ----------
    system : PinocchioSystem
        The robot with its holonomic frame constraints (``k`` rows); a free flyer's pose (nq > nv)
        moves by the tree's exponential in :meth:`psi`.
    coordinates : sequence of str
        ``m = n - k`` task coordinates: ``"FRAME.x"`` / ``".y"`` / ``".z"`` (a component of the
        frame origin's world position [m]), ``"FRAME.yaw"`` / ``".pitch"`` / ``".roll"`` (the
        frame's orientation in world axes, ``R = R_z(yaw) R_y(pitch) R_x(roll)`` [rad]; yaw and
        roll wrap, pitch = +-pi/2 is singular), ``"q3"`` / a joint name (a 1-DOF joint's coordinate [rad
        or m]; ``"qI"`` indexes ``q``, which a free flyer makes longer than ``v``), or
        ``"contact.NAME"`` — a contact coordinate of the system's first constraint that has them
        (``"contactI.NAME"``: of its constraint ``I``), e.g. ``"contact.theta"``, ``".axial"``,
        ``".lateral"``, ``".yaw"`` of a :class:`~conmech.backends.pinocchio.FlatToolOnCylinder`
        [rad, m, m, rad].
    seed : array_like (nq,), optional
        Initial guess of the first :meth:`psi` (then the last solution); default the neutral
        configuration.
    cond_max : float
        Largest accepted ``cond(G)``.
    tol : float
        Newton stops when ``max |[s(q) - phi; H(q) - c]| <= tol``.
    max_iter : int
        Newton iterations before :meth:`psi` gives up.
    compiled : bool
        Run :meth:`psi`'s Newton iteration (:func:`frame_task_psi`) on the system's compiled tree
        when it has one (default); False: the same kernel's Python form on Pinocchio's terms.

    Raises
    ------
    ValueError
        If the count of coordinates is not ``n - k``, a frame or joint does not exist (the message
        lists those that do), a joint coordinate belongs to a continuous joint or a free flyer, a
        ``contact.NAME`` names no constraint with contact coordinates or a coordinate it does not
        have (the message lists those it has), or the system has nonholonomic rows.
    """

    def __init__(self, system, coordinates: Sequence[str], *, seed=None, cond_max: float = 1e6, tol: float = 1e-12,
                 max_iter: int = 50, compiled: bool = True):
        if not system.is_holonomic:
            raise ValueError("FrameTaskChart needs holonomic constraints only (a chart of H(q) = c)")
        coordinates = tuple(coordinates)
        self._rows = _TaskRows(system, coordinates, "FrameTaskChart")
        self.system, self.model, self.n, self.m = system, system.model, self._rows.n, self._rows.m
        self.coordinate_names = coordinates
        # the contact angles (theta, yaw) and a frame's yaw and roll (atan2 values in (-pi, pi]) are
        # periodic: errors wrap
        angles = {i for i, con, idx in self._rows.contact_rows if con.coordinate_names[idx - 2] in ("theta", "yaw")}
        angles |= {i for i, _, idx in self._rows.euler_rows if idx != _EULER["pitch"]}
        self.period = tuple(2.0 * np.pi if i in angles else None for i in range(self.m)) if angles else None
        self._wrap = np.array([i in angles for i in range(self.m)])
        self._wrap_flags = self._wrap.astype(float)
        nq = self.model.nq
        self.seed = pin.neutral(self.model) if seed is None else np.array(seed, dtype=float)
        if self.seed.shape != (nq,):
            raise ShapeError(f"seed must have shape ({nq},), got {self.seed.shape}")
        self.cond_max, self.tol, self.max_iter = float(cond_max), float(tol), int(max_iter)
        self._zero = np.zeros(self.n)
        self._select = np.vstack([np.eye(self.m), np.zeros((system.k, self.m))])
        self._compiled_psi = bool(compiled) and system.tree_parameters() is not None

    @property
    def nq(self) -> int:
        """The model's ``nq`` (> ``n`` on a free flyer: a floating base's pose in ``q``)."""
        return self.model.nq

    # -- data ---------------------------------------------------------------------------------
    def create_data(self, model=None) -> FrameTaskChartData:
        """A fresh :class:`FrameTaskChartData`."""
        return FrameTaskChartData(self)

    def with_data(self, data: FrameTaskChartData | None) -> FrameTaskChart:
        """A view of this chart that evaluates with ``data`` (from :meth:`create_data`)."""
        return self._view(data, isinstance(data, FrameTaskChartData) and data.model is self.model)

    @property
    def last_condition(self) -> float:
        """``cond(G)`` at the last evaluation with this chart's data (NaN before the first)."""
        return self._data_in_use().condition

    # -- the maps -----------------------------------------------------------------------------
    def _task(self, q, v):
        """``s(q)``, ``J_s`` (m, n) and ``Jdot_s v`` at ``(q, v)``."""
        return self._rows.rows(self._data_in_use().pin, q, v)

    def _solve(self, q, Js, A, top, bottom):
        """:func:`frame_task_solve` at ``q`` (``A`` the constraint rows there): ``(J, x)``; raises at a
        singular ``G``."""
        return _solve_rows(Js, A, top, bottom, self.cond_max, self.coordinate_names, q, self._data_in_use())

    def inverse(self, q) -> np.ndarray:
        return self._task(np.asarray(q, float), self._zero)[0]

    def inverse_velocity(self, q, v) -> np.ndarray:
        q, v = np.asarray(q, float), np.asarray(v, float)
        return self._task(q, self._zero)[1] @ v

    def psi(self, phi) -> np.ndarray:
        """Newton on ``[s(q) - phi; H(q)] = 0`` from the last solution (:func:`frame_task_psi`: on
        the compiled tree when the system has one, else on Pinocchio's terms; a compiled run that
        fails is repeated per call from the same seed, so a constraint's own failure is named).

        Raises
        ------
        ChartDomainError
            If it does not converge in ``max_iter`` steps or passes a singular ``G``.
        NonFiniteError
            If ``phi`` is not finite.
        """
        phi = np.ascontiguousarray(phi, dtype=float)
        if phi.shape != (self.m,):
            raise ShapeError(f"phi must have shape ({self.m},), got {phi.shape}")
        if not np.all(np.isfinite(phi)):
            raise NonFiniteError(f"phi must be finite, got {phi.tolist()}")
        data = self._data_in_use()
        q = data.seed.copy()
        kern, mp, cp = self._psi_kernel(data)
        info = np.empty(2)
        st = kern(q, phi, self.n, mp, cp, self._wrap_flags, self.tol, self.max_iter, info)
        if st != 0 and mp is not None:  # the per-call form from the same seed names a constraint's own failure
            kern, mp, cp = self._psi_kernel(data, per_call=True)
            q = data.seed.copy()
            st = kern(q, phi, self.n, mp, cp, self._wrap_flags, self.tol, self.max_iter, info)
        if not np.isnan(info[0]):
            data.condition = float(info[0])
        if st == 0:
            data.seed = q.copy()
            return q
        if st == FRAME_TASK_SINGULAR:
            raise ChartDomainError(f"the task coordinates {list(self.coordinate_names)} are singular at q = "
                                   f"{np.array2string(q, precision=4)}: cond([J_s; A]) = {info[0]:.3g} > cond_max = "
                                   f"{self.cond_max:g}; move the task away or choose other coordinates")
        raise ChartDomainError(f"psi({np.array2string(phi, precision=4)}) did not converge in {self.max_iter} Newton "
                               f"steps (residual {info[1]:.3g}); give a seed near the wanted configuration")

    def _psi_kernel(self, data, per_call: bool = False):
        """``(frame_task_psi bound to its terms, mp, cp)``: compiled on the system's tree, or (without
        one, or ``per_call``) the same kernel's Python form on Pinocchio's terms (this data's view of
        the system; ``mp`` None)."""
        fast = None if per_call else self.__dict__.get("_psi_fast")
        if fast is None and self._compiled_psi and not per_call:
            packed = self.system.tree_parameters()
            fast = self.__dict__["_psi_fast"] = (
                self.system.tree_kernel(frame_task_psi.specialize(task_newton_terms=frame_task_newton_tree,
                                                                  task_retract=tree_retract)),
                np.array(packed, dtype=float), np.concatenate(([self.cond_max, 0.0], self._rows.kernel_rows())))
        if fast is not None:
            return fast

        def terms(q, mp, cp, s, Js, A, H):  # Pinocchio's, per call
            s[:], Js[:], _ = self._task(q, self._zero)
            A[:] = data.system.constraint_jacobian(q)
            H[:] = data.system.constraint_residual(q)

        def retract(q, dv, mp, out):
            out[:] = data.system.retract(q, dv)

        return frame_task_psi.bind(task_newton_terms=terms, task_retract=retract), None, np.array([self.cond_max])

    def _maps(self, q, v):
        s, Js, acc = self._task(q, v)
        t = self._data_in_use().system.terms(q, v)  # A and b = A' v from one evaluation
        J, jd = self._solve(q, Js, t.A, -acc, -t.b)
        return s, Js @ v, J, jd

    def model_and_chart_kernel(self, model, warm: bool = False):
        """``(kernel, params)`` evaluating ``model``'s terms and this chart in one pass of conmech's
        compiled tree (``model_and_chart`` of :func:`conmech.control.laws.hybrid_step`) when
        ``model`` is the chart's own system and has a compiled tree; None otherwise. ``warm``: the
        system's constraint kernels in their warm form (on a copy of the model parameters:
        :func:`conmech.control.laws.sample_kernel`)."""
        if model is not self.system or self.system.tree_parameters() is None:
            return None
        return (self.system.tree_kernel(frame_task_model_and_chart, warm=warm),
                np.concatenate(([self.cond_max, 0.0], self._rows.kernel_rows())))

    def jacobian(self, phi) -> np.ndarray:
        return self._maps(self.psi(phi), self._zero)[2]

    def jdot_phidot(self, phi, phidot) -> np.ndarray:
        q = self.psi(phi)
        J = self._maps(q, self._zero)[2]
        return self._maps(q, J @ np.asarray(phidot, float))[3]

    def evaluate(self, q, v) -> ChartState:
        """``phi``, ``phidot``, ``J`` and ``Jdot phidot`` at a state (one kinematics pass)."""
        q, v = np.asarray(q, float), np.asarray(v, float)
        s, sdot, J, jd = self._maps(q, v)
        return ChartState(s, sdot, J, jd)


class FrameVelocityBasis(DataViews):
    """A velocity basis of any robot's constraints — holonomic and nonholonomic rows (a rolling
    contact) alike — from quasi-velocities chosen as frame or joint rates: the basis of eq. 21
    without a hand-written one.

    With the system's ``k`` constraint rows ``A`` and ``m = n - k`` quasi-velocities ``u = J_s v``,
    ``v = J u`` is the velocity in ``ker A`` with those rates wherever ``G = [J_s; A]`` is
    invertible::

        J = G^{-1} [I_m; 0],        Jdot u = -G^{-1} [Jdot_s v; A' v]    (v = J u)

    (:func:`frame_task_solve`, as :class:`FrameTaskChart`'s), with ``cond(G)`` as the singularity
    monitor. For a fingertip rolling without slipping or spinning, the frame's angular velocity
    components tangent to the contact are natural quasi-velocities.

    Parameters
    ----------
    system : PinocchioSystem
        The robot with its constraints.
    coordinates : sequence of str
        ``m = n - k`` quasi-velocities: ``"FRAME.wx"`` / ``".wy"`` / ``".wz"`` (the frame's angular
        velocity in world axes [rad/s]), ``"FRAME.x"`` / ``".y"`` / ``".z"`` (its origin's world
        velocity [m/s]), ``"FRAME.yaw"`` / ``".pitch"`` / ``".roll"`` (the rates of its Z-Y-X Euler
        angles [rad/s]), ``"q3"`` / a joint name, ``"contact.NAME"`` (the rate of a contact
        coordinate, as :class:`FrameTaskChart`).
    cond_max : float
        Largest accepted ``cond(G)`` (a :class:`~conmech.errors.ChartDomainError` above it).
    """

    def __init__(self, system, coordinates: Sequence[str], *, cond_max: float = 1e6):
        coordinates = tuple(coordinates)
        self._rows = _TaskRows(system, coordinates, "FrameVelocityBasis")
        self.system, self.model, self.n, self.m = system, system.model, self._rows.n, self._rows.m
        self.coordinate_names = coordinates
        self.cond_max = float(cond_max)

    def create_data(self, model=None) -> FrameTaskChartData:
        """A fresh data object (a Pinocchio workspace, the last ``cond(G)``, the system's own data);
        ``model`` is not used (the basis evaluates its own system's constraints)."""
        return FrameTaskChartData(self)

    def with_data(self, data: FrameTaskChartData | None) -> FrameVelocityBasis:
        """A view of this basis that evaluates with ``data`` (from :meth:`create_data`)."""
        return self._view(data, isinstance(data, FrameTaskChartData) and data.model is self.model)

    seed = np.zeros(0)  # (the data's Newton seed: a basis has none)

    @property
    def nq(self) -> int:
        """The model's ``nq`` (> ``n`` on a free flyer): the length of the ``q`` it reads."""
        return self.model.nq

    @property
    def last_condition(self) -> float:
        """``cond(G)`` at the last evaluation with this basis's data (NaN before the first)."""
        return self._data_in_use().condition

    def _check(self, q, name="q"):
        q = np.asarray(q, dtype=float)
        size = self.model.nq if name == "q" else self.n
        if q.shape != (size,):
            raise ShapeError(f"{name} must have shape ({size},), got {q.shape}")
        return q

    def jacobian(self, q) -> np.ndarray:
        """``J(q) = G^{-1} [I_m; 0]`` (n, m)."""
        q = self._check(q)
        data = self._data_in_use()
        _, Js, _ = self._rows.rows(data.pin, q, np.zeros(self.n))
        return _solve_rows(Js, data.system.constraint_jacobian(q), np.zeros(self.m), np.zeros(self.system.k),
                           self.cond_max, self.coordinate_names, q, data)[0]

    def jdot_u(self, q, u) -> np.ndarray:
        """``Jdot u = -G^{-1} [Jdot_s v; A' v]`` (n,) at ``v = J u``."""
        q, u = self._check(q), np.asarray(u, dtype=float)
        if u.shape != (self.m,):
            raise ShapeError(f"u must have shape ({self.m},), got {u.shape}")
        v = self.jacobian(q) @ u
        _, Js, acc = self._rows.rows(self._data_in_use().pin, q, v)
        t = self._data_in_use().system.terms(q, v)
        return _solve_rows(Js, t.A, -acc, -t.b, self.cond_max, self.coordinate_names, q, self._data_in_use())[1]

    def quasi_velocity(self, q, v, J=None) -> np.ndarray:
        """``u = J_s v`` (m,) (``J`` unused: the rates are read off directly)."""
        q, v = self._check(q), self._check(v, "v")
        return self._rows.rows(self._data_in_use().pin, q, np.zeros(self.n))[1] @ v

    def model_and_chart_kernel(self, model, warm: bool = False):
        """``(kernel, params)`` of the model's terms and this basis in one pass of conmech's compiled
        tree, in the chart-kernel form of the velocity law (``phi = phidot = u``), when ``model`` is the
        basis's own system and has a compiled tree; None otherwise."""
        if model is not self.system or self.system.tree_parameters() is None:
            return None
        return (self.system.tree_kernel(frame_task_model_and_chart, warm=warm),
                np.concatenate(([self.cond_max, 1.0], self._rows.kernel_rows())))
