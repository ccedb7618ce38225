"""Manipulation: an object held by several arms or fingers, its motion and the internal forces
(the paper's third class of constrained systems, Section II).

The object and the manipulators are one constrained system ``M a + h = S tau_a + A^T lam``,
``A a + b = 0``: the contacts (a rigid grasp, a point contact, ...) are its constraint rows, the
manipulators' joints are actuated and the object's coordinates are passive. Split ``A`` by its
columns into the manipulators' (actuated) ``A_a`` and the object's (passive) ``A_p``; with the
contact velocities written hand minus object::

    J_h = A_a     (k, n_a)   the hand Jacobian
    G   = -A_p^T  (n_p, k)   the grasp matrix:  J_h qdot_h = G^T nu  on the constraint manifold

and ``f = -lam`` are the contact forces the hands exert on the object, whose generalized force is
``G f``. The constraint-force subspace ``range A^T`` (Section II) holds two kinds of force:

- **internal forces** ``lam in ker G = ker A_p^T``: ``A^T lam`` has no component on the object's
  coordinates — the squeezing that does no work on the object (``G f_int = 0``); their dimension
  is ``k - rank A_p`` (the redundancy of the actuation, eqs. 36–38);
- the **manipulating forces**, their orthogonal complement ``range A_p``, which move the object.

**The law.** For a chart ``q = psi(phi)`` of the object's pose (eq. 20's position part) the
commanded acceleration is ``a_d = J (phidd_d - K_v edot - K_p e) + Jdot phidot`` and the
generalized force it needs is ``F = M a_d + h``. The passive rows of ``S tau_a + A^T lam = F``
fix the manipulating part of ``lam`` (``A_p^T lam = F_p``, the minimal-norm solution ``lam_0``);
the internal part is set to the command ``lam_int = E E^T lam_c`` (``E`` an orthonormal basis of
``ker A_p^T``), and the actuated rows give the torques::

    lam   = lam_0 + E E^T lam_c,        tau_a = F_a - A_a^T lam

Without a chart — rolling contacts (:class:`~conmech.backends.pinocchio.RollingSpheres`) are
nonholonomic, so no ``psi`` parametrizes them — the object's own coordinates are the pose: its
commanded acceleration is ``a_o = phidd_d - K_v edot - K_p e`` (for a free body, whose pose
``phi = (p, yaw, pitch, roll)`` has ``phidot = J_s v_o``, the solution of
``J_s a_o = phidd_d - K_v edot - K_p e - Jdot_s v_o``: :func:`object_pose_servo`) and the hands'
follows from the contact rows, ``A_a a_h = -A_p a_o - b`` (least squares; the grasp is refused or
warned about when the hands cannot follow).

On an exact model the pair ``(a_d, lam)`` is then the solution of eq. 4 under ``tau_a``: the pose
error obeys ``edd + K_v edot + K_p e = 0`` (eq. 22) and the internal force equals the command.
The minimal-norm torques of eq. 38 are the special choice of ``lam_c`` that minimizes
``|tau_a|``; here it is a desired internal force with integral action on the measured one::

    lam_c = E E^T (lam_d - K_I int E E^T (lam_meas - lam_d) dt)

With the rows of a :class:`~conmech.backends.pinocchio.LoopWeld` the multipliers are a force [N]
at the weld point and a torque [N m] in world axes, so ``lam_d`` is the wanted wrench on each
hand (minus that on the object), and only its internal part is used.

The factorization is a column-pivoted Householder QR of ``A_p`` (:func:`conmech.linalg.qr_factor`):
its first ``r`` reflectors span ``range A_p`` and the others give ``E``; no Gram matrix is formed.
"""

from __future__ import annotations

import inspect
import math
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..compile import kernel
from ..dynamics.chart import Chart
from ..dynamics.constrained import force_coordinates_kernel
from ..dynamics.system import ConstrainedSystem
from ..errors import (
    ActuatorSingularityError,
    ActuatorSingularityWarning,
    ChartDomainError,
    FrictionConeError,
    FrictionConeWarning,
    NonFiniteError,
    ShapeError,
)
from ..geometry.se3 import free_body_pose
from ..linalg import (
    NON_FINITE,
    RANK_DEFICIENT,
    all_finite,
    as_matrix,
    as_vector,
    check_rcond,
    factor_rows,
    least_change,
    lu_solve,
    qr_factor,
    reflect,
    workspace,
)
from .hybrid import as_gain, check_dimensions, measured_lambda, period_array, tracking_errors
from .interface import (
    Measurement,
    actuated_indices,
    check_chart_on_manifold,
    own_views,
    require_scleronomic,
    sample_params,
)
from .laws import LawData, evaluate_sample, model_terms, sample_kernel, tracking_accel
from .reference import as_reference

__all__ = ["GraspMatrices", "grasp_matrices", "internal_force_basis", "grasp_law", "grasp_step", "grasp_object_step",
           "object_pose_servo",
           "hand_accelerations", "split_forces", "friction_cone_margins", "cone_margins", "FrictionCones",
           "GraspController"]


def _takes_configuration(f) -> bool:
    """Whether ``f`` is called as ``f(t, q)``: it has two required positional parameters, or
    ``*args`` (parameters with defaults, e.g. ``lambda t, c=c: c``, are left alone)."""
    try:
        params = inspect.signature(f).parameters.values()
    except (TypeError, ValueError):  # a builtin without a signature: called as f(t)
        return False
    if any(p.kind is p.VAR_POSITIONAL for p in params):
        return True
    return sum(p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD) and p.default is p.empty for p in params) >= 2


@kernel
def internal_force_basis(Ap, rcond, Y, R, piv, htau, E):
    """``E`` (k, k): its first ``k - r`` columns an orthonormal basis of ``ker A_p^T`` (the internal
    forces), ``r`` the numerical rank of ``A_p`` (k, n_p) from a column-pivoted Householder QR
    (``|R_jj| > rcond |R_00|``); returns ``r``. ``Y`` (k, n_p) receives the reflectors, ``R``
    (n_p, n_p), ``piv`` and ``htau`` (n_p,) the rest of the factorization."""
    k, npas = Ap.shape
    for i in range(k):
        for j in range(npas):
            Y[i, j] = Ap[i, j]
    r = qr_factor(Y, R, piv, htau, rcond, -1) if npas > 0 else 0
    x = np.empty(k)
    for c in range(r, k):  # Q e_c for c >= r: the complement of range A_p
        for i in range(k):
            x[i] = 0.0
        x[c] = 1.0
        reflect(Y, htau, r, x, False)
        for i in range(k):
            E[i, c - r] = x[i]
    for c in range(k - r, k):
        for i in range(k):
            E[i, c] = 0.0
    return r


@kernel
def grasp_law(M, h, A, a, act, pas, lam_d, lam_target, lam_meas, integral, KI, dt, rcond, tau_a, lam, lam_int, newint,
              E, info):
    """The manipulation law on validated data (see the module notes).

    ``F = M a + h``; ``lam = lam_0 + E E^T lam_c`` with ``A_p^T lam_0 = F_p`` (minimal norm) and
    ``lam_c = E E^T (lam_d - K_I newint)``, ``newint = integral + E E^T (lam_meas - lam_target) dt``
    (``lam_target`` the internal force the held command asked for: ``lam_d``, or more after a
    friction-cone squeeze);
    ``tau_a = F_a - A_a^T lam``; ``lam_int`` receives the internal part ``E E^T lam_c``. ``act`` and
    ``pas`` are the actuated and passive coordinates, ``KI`` (k, k); ``E`` (k, k) receives
    :func:`internal_force_basis`. ``info[:5]`` receives ``(rank A_p, |A_p^T lam - F_p|,
    dim ker A_p^T, |F_p|, |R_ll| / |R_00|)``, the last the conditioning of the pivoted QR of
    ``A_p`` over all ``l = n_p`` object coordinates (0 when ``k < n_p``; at most ``rcond`` when
    ``A_p`` has lost rank): the manipulating forces grow as its inverse.
    """
    n = M.shape[0]
    k = A.shape[0]
    npas = pas.shape[0]
    F = np.empty(n)
    for i in range(n):
        s = h[i]
        for j in range(n):
            s += M[i, j] * a[j]
        F[i] = s
    Ap = np.empty((k, npas))
    for i in range(k):
        for j in range(npas):
            Ap[i, j] = A[i, pas[j]]
    Y, R = np.empty((k, npas)), np.empty((npas, npas))
    piv, htau = np.zeros(npas, np.int64), np.empty(npas)
    r = internal_force_basis(Ap, rcond, Y, R, piv, htau, E)
    ni = k - r
    # lam_0 = Q_r y with R_r^T y = F_p[piv] (forward substitution on the first r rows)
    y = np.zeros(k)
    for j in range(r):
        s = F[pas[piv[j]]]
        for i in range(j):
            s -= R[i, j] * y[i]
        y[j] = s / R[j, j]
    reflect(Y, htau, r, y, False)
    # the internal part: E E^T of the desired force and of the integral of the measured error
    w = np.empty(k)
    for i in range(k):
        w[i] = (lam_meas[i] - lam_target[i]) * dt
    _project(E, ni, w)
    for i in range(k):
        newint[i] = integral[i] + w[i]
    c = np.empty(k)
    for i in range(k):
        s = lam_d[i]
        for j in range(k):
            s -= KI[i, j] * newint[j]
        c[i] = s
    _project(E, ni, c)
    for i in range(k):
        lam_int[i] = c[i]
        lam[i] = y[i] + c[i]
    res, fp = 0.0, 0.0
    for j in range(npas):
        s = -F[pas[j]]
        for i in range(k):
            s += Ap[i, j] * lam[i]
        res += s * s
        fp += F[pas[j]] * F[pas[j]]
    for j in range(act.shape[0]):
        s = F[act[j]]
        for i in range(k):
            s -= A[i, act[j]] * lam[i]
        tau_a[j] = s
    info[0] = r
    info[1] = math.sqrt(res)
    info[2] = ni
    info[3] = math.sqrt(fp)
    if npas == 0:
        info[4] = 1.0
    elif k < npas or R[0, 0] == 0.0:
        info[4] = 0.0
    else:  # the whole diagonal: a rank below n_p shows as a ratio at most rcond
        info[4] = abs(R[npas - 1, npas - 1]) / abs(R[0, 0])


@kernel
def grasp_step(q, v, mp, cp, pos_d, vel_d, acc_d, per, Kp, Kv, act, pas, k, f_meas, lam_d, lam_target, integral, KI, dt,
               rcond, tau_a, lam, lam_int, newint, E, e, ed, phi, lam_meas, info):
    """One sample of :class:`GraspController` from the placeholder ``model_and_chart`` of
    :mod:`conmech.control.laws` (through :func:`conmech.control.laws.evaluate_sample`): the pose
    servo (:func:`conmech.control.laws.tracking_accel`), ``a = J a_phi + Jdot phidot``, the measured
    multipliers ``lam_meas = (A A^T)^{-1} A f_meas`` and :func:`grasp_law`; ``info`` (6,) receives
    :func:`grasp_law`'s five entries and 0 (the hands' residual of :func:`grasp_object_step`).
    Returns 0, 100 + the chart's status, or :data:`conmech.linalg.RANK_DEFICIENT` (dependent
    contact rows)."""
    n = v.shape[0]
    st, M, h, A, J, jd, phidot = evaluate_sample(q, v, mp, cp, k, phi)
    if st != 0:
        return 100 + st
    m = pos_d.shape[0]
    acc = np.empty(m)
    tracking_accel(phi, phidot, pos_d, vel_d, acc_d, per, Kp, Kv, e, ed, acc)
    a = np.empty(n)
    for i in range(n):
        s = jd[i]
        for j in range(m):
            s += J[i, j] * acc[j]
        a[i] = s
    if force_coordinates_kernel(A, f_meas, rcond, workspace(n, k), lam_meas) < k:
        return RANK_DEFICIENT
    grasp_law(M, h, A, a, act, pas, lam_d, lam_target, lam_meas, integral, KI, dt, rcond, tau_a, lam, lam_int, newint,
              E, info)
    info[5] = 0.0
    return 0


@kernel
def hand_accelerations(A, b, act, pas, acc, rcond, a):
    """The joint accelerations ``a`` (n,) of a grasp without a chart: the object's ``acc``
    (n_p,) on the passive coordinates ``pas`` and, on the hands' ``act``, the minimal-norm
    least-squares solution of the contact rows ``A_a a_h = -A_p acc - b`` (``A`` (k, n), ``b``
    (k,)), from the column-pivoted QR of ``A_a^T`` (:func:`conmech.linalg.factor_rows`: ``a_h`` in
    ``range A_a^T``; the rank counts the pivots ``|R_jj| > rcond |R_00|``, dependent rows are
    solved in the least-squares sense). Returns the relative residual
    ``|A_a a_h - rhs| / max(1, |rhs|)`` (0 when the hands can follow), or -1 when ``A_a`` or the
    right-hand side is not finite (``a`` is then not written)."""
    k = A.shape[0]
    na = act.shape[0]
    Aa = np.empty((k, na))
    rhs = np.empty(k)
    for i in range(k):
        s = -b[i]
        for j in range(pas.shape[0]):
            s -= A[i, pas[j]] * acc[j]
        rhs[i] = s
        for j in range(na):
            Aa[i, j] = A[i, act[j]]
    if not (all_finite(Aa) and all_finite(rhs)):
        return -1.0
    ws = workspace(na, k)
    r = factor_rows(Aa, rcond, ws)
    if r < 0:
        return -1.0
    ah = np.zeros(na)
    least_change(ws, r, rhs, ah)  # ah <- -A_a^+ rhs
    for j in range(na):
        a[act[j]] = -ah[j]
    for j in range(pas.shape[0]):
        a[pas[j]] = acc[j]
    res, nr = 0.0, 0.0
    for i in range(k):
        s = -rhs[i]
        for j in range(na):
            s -= Aa[i, j] * ah[j]
        res += s * s
        nr += rhs[i] * rhs[i]
    return math.sqrt(res) / max(1.0, math.sqrt(nr))


#: Status of :func:`grasp_object_step`: a free object's yaw, pitch, roll are singular (pitch = +-pi/2).
POSE_SINGULAR = 101


@kernel
def object_pose_servo(q, v, pas, iq, pos_d, vel_d, acc_d, per, Kp, Kv, e, ed, phi, acc):
    """The pose servo of a grasp without a chart: the object's pose ``phi`` (6,) and its commanded
    acceleration ``acc`` (n_p,) in its velocity coordinates ``v[pas]``. With ``iq < 0`` the object's
    own coordinates are the pose (``phi = q[pas]``, ``acc = phidd_d - K_v edot - K_p e``,
    :func:`conmech.control.laws.tracking_accel`); with ``iq >= 0`` the object is a free body whose
    configuration is ``q[iq:iq + 7]`` and ``phi = (p, yaw, pitch, roll)``
    (:func:`conmech.geometry.se3.free_body_pose`: ``phidot = J_s v_o``), and ``acc`` solves
    ``J_s acc = phidd_cmd - Jdot_s v_o``. Returns 0, or 1 at the free body's gimbal lock
    (pitch = +-pi/2) or a singular ``J_s``."""
    m = pas.shape[0]
    phidot = np.empty(m)
    vo = np.empty(m)
    for j in range(m):
        vo[j] = v[pas[j]]
    if iq < 0:
        for j in range(m):
            phi[j] = q[pas[j]]
            phidot[j] = vo[j]
        tracking_accel(phi, phidot, pos_d, vel_d, acc_d, per, Kp, Kv, e, ed, acc)
        return 0
    Js, top = np.empty((6, 6)), np.empty(6)
    if free_body_pose(q[iq:iq + 7], vo, phi, phidot, Js, top) != 0:
        return 1
    cmd = np.empty(6)
    tracking_accel(phi, phidot, pos_d, vel_d, acc_d, per, Kp, Kv, e, ed, cmd)
    X = np.empty((6, 1))
    for r in range(6):
        X[r, 0] = cmd[r] - top[r]
    if not lu_solve(Js, X):
        return 1
    for r in range(6):
        acc[r] = X[r, 0]
    return 0


@kernel
def grasp_object_step(q, v, mp, pos_d, vel_d, acc_d, per, Kp, Kv, act, pas, iq, k, f_meas, lam_d, lam_target,
                      integral, KI, dt, rcond, tau_a, lam, lam_int, newint, E, e, ed, phi, lam_meas, info):
    """One sample of :class:`GraspController` without a chart (the object's own coordinates are
    the pose, e.g. rolling contacts) from the placeholder ``model_terms`` of
    :mod:`conmech.control.laws`: the model's terms, the pose servo on ``phi = q[pas]`` or, with
    ``iq >= 0``, on a free body's position and yaw, pitch, roll (:func:`object_pose_servo`), the
    hands' accelerations
    (:func:`hand_accelerations`, its residual into ``info[5]``), the measured multipliers
    ``lam_meas = (A A^T)^{-1} A f_meas`` and :func:`grasp_law`; ``info`` (6,) receives
    :func:`grasp_law`'s five entries and the hands' residual. Returns 0,
    :data:`conmech.linalg.NON_FINITE` (terms a failed evaluation left non-finite, or a non-finite
    right-hand side of the hands' rows), :data:`conmech.linalg.RANK_DEFICIENT` (dependent
    contact rows) or :data:`POSE_SINGULAR` (a free object at pitch = +-pi/2): the caller then takes
    the per-call path, which raises the conmech error."""
    n = v.shape[0]
    m = pas.shape[0]
    M, h, N = np.empty((n, n)), np.empty(n), np.empty(n)
    A, b = np.empty((k, n)), np.empty(k)
    model_terms(q, v, mp, M, h, N, A, b)
    for i in range(n):
        h[i] += N[i]  # h = C + N
    if not (all_finite(A) and all_finite(b) and all_finite(M) and all_finite(h)):
        return NON_FINITE
    acc = np.empty(m)
    if object_pose_servo(q, v, pas, iq, pos_d, vel_d, acc_d, per, Kp, Kv, e, ed, phi, acc) != 0:
        return POSE_SINGULAR
    a = np.empty(n)
    res = hand_accelerations(A, b, act, pas, acc, rcond, a)
    if res < 0.0:
        return NON_FINITE
    if force_coordinates_kernel(A, f_meas, rcond, workspace(n, k), lam_meas) < k:
        return RANK_DEFICIENT
    grasp_law(M, h, A, a, act, pas, lam_d, lam_target, lam_meas, integral, KI, dt, rcond, tau_a, lam, lam_int, newint,
              E, info)
    info[5] = res
    return 0


@kernel(inline="always")
def _project(E, ni, x):
    """In place ``x <- E_ni E_ni^T x`` (the first ``ni`` columns of ``E``)."""
    k = x.shape[0]
    z = np.empty(ni)
    for c in range(ni):
        s = 0.0
        for i in range(k):
            s += E[i, c] * x[i]
        z[c] = s
    for i in range(k):
        s = 0.0
        for c in range(ni):
            s += E[i, c] * z[c]
        x[i] = s


@dataclass(frozen=True)
class GraspMatrices:
    """The grasp's matrices at a configuration (:func:`grasp_matrices`).

    Attributes
    ----------
    G : ndarray (n_p, k)
        The grasp matrix ``-A_p^T``: ``G f`` is the object's generalized force from the contact
        forces ``f = -lam`` (for an object on joints, in its joint coordinates).
    J_h : ndarray (k, n_a)
        The hand Jacobian ``A_a``: ``J_h qdot_h = G^T nu`` on the constraint manifold.
    internal : ndarray (k, k - rank)
        Orthonormal basis ``E`` of ``ker G`` (the internal forces).
    rank : int
        ``rank G``: the dimension of the manipulating forces.
    object_coordinates, hand_coordinates : ndarray of int
        The columns of ``A`` in ``G`` and ``J_h``.
    """

    G: np.ndarray
    J_h: np.ndarray
    internal: np.ndarray
    rank: int
    object_coordinates: np.ndarray
    hand_coordinates: np.ndarray


def _basis(Ap: np.ndarray, rcond: float) -> tuple[np.ndarray, int]:
    k, npas = Ap.shape
    Y, R, piv, htau, E = (np.empty((k, npas)), np.empty((npas, npas)), np.zeros(npas, np.int64), np.empty(npas),
                          np.empty((k, k)))
    r = int(internal_force_basis(np.ascontiguousarray(Ap), float(rcond), Y, R, piv, htau, E))
    return E[:, :k - r].copy(), r


def grasp_matrices(A, object_coordinates, *, rcond: float | None = None) -> GraspMatrices:
    """The grasp matrix, the hand Jacobian and the internal forces of constraint rows ``A``.

    Parameters
    ----------
    A : array_like (k, n)
        The contact constraints' rows (``system.constraint_jacobian(q)``), written hand minus object.
    object_coordinates : sequence of int or bool mask (n,)
        The object's velocity coordinates (the passive ones); the others are the hands'.
    rcond : float, optional
        Rank tolerance of the pivoted QR of ``A_p`` (default :func:`conmech.linalg.default_rcond`).

    Returns
    -------
    GraspMatrices
    """
    A = as_matrix(A, "A")
    k, n = A.shape
    obj = actuated_indices(object_coordinates, n, "object_coordinates")
    hand = np.setdiff1d(np.arange(n), obj)
    rc = check_rcond(rcond, n, k)
    E, r = _basis(A[:, obj], rc)
    return GraspMatrices(G=-A[:, obj].T.copy(), J_h=A[:, hand].copy(), internal=E, rank=r,
                         object_coordinates=obj, hand_coordinates=hand)


def split_forces(grasp: GraspMatrices, lam) -> tuple[np.ndarray, np.ndarray]:
    """``(lam_manipulating, lam_internal)``: the orthogonal split of multipliers ``lam`` (k,) into
    ``range A_p`` (what moves the object) and ``ker G`` (``lam_internal = E E^T lam``)."""
    E = grasp.internal
    lam = as_vector(lam, "lam", E.shape[0])
    internal = E @ (E.T @ lam)
    return lam - internal, internal


def friction_cone_margins(forces, normals, mu) -> np.ndarray:
    """Friction-cone margins ``mu f_n - |f_t|`` [N] of point-contact forces (Coulomb's cone).

    Parameters
    ----------
    forces : array_like (c, 3)
        The force each contact exerts on the object (``-lam`` of a hand-minus-object
        :class:`~conmech.backends.pinocchio.LoopConnect`), world axes [N].
    normals : array_like (c, 3)
        The object's inward surface normals at the contacts (normalized here).
    mu : float or array_like (c,)
        Friction coefficients.

    Returns
    -------
    ndarray (c,)
        Positive inside the cone; ``f_n = f . n`` negative (pulling) gives a negative margin.
    """
    f = as_matrix(forces, "forces", cols=3)
    nrm = as_matrix(normals, "normals", f.shape[0], 3)
    mu = np.asarray(mu, float)
    if mu.ndim > 1 or (mu.ndim == 1 and mu.shape != (f.shape[0],)):
        raise ShapeError(f"mu must be a number or one per contact, shape ({f.shape[0]},); got shape {mu.shape}")
    mu = np.broadcast_to(mu, (f.shape[0],))
    if np.any(~np.isfinite(mu)) or np.any(mu < 0.0):
        raise ValueError(f"mu must be finite and >= 0, got {np.asarray(mu).tolist()}")
    out = np.empty(f.shape[0])
    if cone_margins(-f.ravel(), np.arange(0, 3 * f.shape[0], 3), np.ascontiguousarray(nrm),
                    np.ascontiguousarray(mu, dtype=float), out) >= 0:
        raise ValueError(f"normals must be non-zero vectors, got {nrm.tolist()}")
    return out


@kernel
def cone_margins(lam, first, normals, mu, out):
    """``out[i] = mu_i f_n - |f_t|`` [N] (c,) of the forces ``f_i = -lam[first_i : first_i + 3]`` on
    the object, ``f_n = f_i . n_i / |n_i|`` along the normals ``normals`` (c, 3) (Coulomb's cone of
    :func:`friction_cone_margins`). Returns -1, or the first contact whose normal is zero or not
    finite (its margin and the later ones are then not written)."""
    for i in range(first.shape[0]):
        n0, n1, n2 = normals[i, 0], normals[i, 1], normals[i, 2]
        s = max(abs(n0), abs(n1), abs(n2))  # scaled first: no overflow for large normals
        if not (s > 0.0 and math.isfinite(s)):
            return i
        n0, n1, n2 = n0 / s, n1 / s, n2 / s
        length = math.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
        n0, n1, n2 = n0 / length, n1 / length, n2 / length
        j = first[i]
        f0, f1, f2 = -lam[j], -lam[j + 1], -lam[j + 2]
        fn = f0 * n0 + f1 * n1 + f2 * n2
        t0, t1, t2 = f0 - fn * n0, f1 - fn * n1, f2 - fn * n2
        out[i] = mu[i] * fn - math.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
    return -1


@dataclass(frozen=True)
class FrictionCones:
    """Point contacts among a grasp's constraint rows whose forces must stay inside Coulomb cones.

    Parameters
    ----------
    normals : callable ``q -> (c, 3)``
        The object's inward unit normals at the contacts, world axes, at a configuration.
    mu : float or sequence of c floats
        Friction coefficients.
    rows : sequence of int, optional
        The first of each contact's 3 rows (a hand-minus-object
        :class:`~conmech.backends.pinocchio.LoopConnect`: the force on the object is ``-lam``);
        default ``0, 3, 6, ...``.
    min_margin : float
        The margin ``mu f_n - |f_t|`` [N] every contact must keep.
    """

    normals: Any
    mu: Any
    rows: tuple | None = None
    min_margin: float = 0.0

    def __post_init__(self):
        if not callable(self.normals):
            raise TypeError(f"FrictionCones.normals must be a function q -> (c, 3), got {self.normals!r}")
        if not (math.isfinite(self.min_margin) and self.min_margin >= 0.0):
            raise ValueError(f"FrictionCones.min_margin must be >= 0 [N], got {self.min_margin}")
        mu = np.asarray(self.mu, float)
        if mu.ndim > 1 or mu.size == 0 or not np.all(np.isfinite(mu)) or np.any(mu < 0.0):
            raise ValueError(f"FrictionCones.mu must be a finite number >= 0 or one per contact, got {self.mu!r}")
        object.__setattr__(self, "mu", float(mu) if mu.ndim == 0 else tuple(mu.tolist()))
        if self.rows is not None:
            first = np.asarray(self.rows)
            if first.ndim != 1 or first.size == 0 or not np.issubdtype(first.dtype, np.integer):
                raise ValueError(f"FrictionCones.rows must be the first row (an int) of each contact, got "
                                 f"{self.rows!r}")
            srt = np.sort(first)
            if srt[0] < 0 or np.any(np.diff(srt) < 3):
                raise ValueError(f"FrictionCones.rows must be non-negative and 3 apart (a contact has 3 rows), got "
                                 f"{first.tolist()}")
            object.__setattr__(self, "rows", tuple(int(r) for r in first))

    def slots(self, k: int, c: int) -> np.ndarray:
        """The rows (c, 3) of the contacts' forces among ``k`` constraint rows."""
        if c < 1:
            raise ValueError("FrictionCones.normals(q) gave no contact; give one normal per point contact")
        first = np.arange(0, 3 * c, 3) if self.rows is None else np.asarray(self.rows, np.int64)
        if first.shape != (c,) or first.max() + 3 > k:
            raise ValueError(f"FrictionCones.rows must give {c} contacts' first rows within the {k} constraint rows, "
                             f"got {None if self.rows is None else list(self.rows)}")
        return first[:, None] + np.arange(3)[None, :]

    def margins(self, q, lam, normals=None) -> np.ndarray:
        """``mu f_n - |f_t|`` (c,) [N] of the forces ``f = -lam`` on the object at ``q`` (``normals``
        (c, 3): ``self.normals(q)`` when already evaluated; :func:`cone_margins`)."""
        n = np.ascontiguousarray(self.normals(q) if normals is None else normals, dtype=float)
        lam = np.ascontiguousarray(lam, dtype=float)
        if n.ndim != 2 or n.shape[1] != 3:
            raise ShapeError(f"FrictionCones.normals(q) must have shape (c, 3), got {n.shape}")
        if lam.ndim != 1:
            raise ShapeError(f"lam must be a vector (k,) of multipliers, got shape {lam.shape}")
        c = n.shape[0]
        slots = self.slots(lam.shape[0], c)
        if not np.all(np.isfinite(lam[slots])):
            raise NonFiniteError(f"the contact forces -lam are not finite: {lam[slots].tolist()}")
        first = np.ascontiguousarray(slots[:, 0])
        mu = np.full(c, self.mu) if isinstance(self.mu, float) else np.array(self.mu)
        if mu.shape != (c,):
            raise ShapeError(f"FrictionCones.mu must be a number or one per contact ({c}), got {len(mu)} values")
        out = np.empty(c)
        bad = cone_margins(lam, first, n, mu, out)
        if bad >= 0:
            raise ValueError(f"FrictionCones.normals(q) gave a zero or non-finite normal for contact {bad}: "
                             f"{n[bad].tolist()}")
        return out


def _least_squeeze(cones: FrictionCones, q, lam, direction, s_max: float) -> float | None:
    """The least ``s`` in ``[0, s_max]`` with every margin of ``lam + s direction`` at least
    ``cones.min_margin`` (each margin is concave in ``s``: a grid of 33 points, then bisection to
    1e-9 of ``s_max``), or None when no such ``s`` exists on the grid."""
    normals = np.asarray(cones.normals(q), float)

    def ok(s):
        return cones.margins(q, lam + s * direction, normals).min() >= cones.min_margin

    grid = np.linspace(0.0, s_max, 33)
    hit = next((i for i, s in enumerate(grid) if ok(s)), None)
    if hit is None:
        return None
    if hit == 0:
        return 0.0
    lo, hi = grid[hit - 1], grid[hit]
    while hi - lo > 1e-9 * s_max:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if ok(mid) else (mid, hi)
    return float(hi)


class GraspController:
    """Object pose tracking with internal-force regulation (see the module notes).

    Parameters
    ----------
    model : ConstrainedSystem
        Object and manipulators with their contact constraints (holonomic; e.g.
        :class:`~conmech.backends.dual_arm.DualArmBox`).
    chart : Chart or None
        ``q = psi(phi)``: the object's pose coordinates as a chart of the constraint manifold
        (e.g. :class:`~conmech.backends.frame_chart.FrameTaskChart` on the object's pose); or
        None: the object's own coordinates ``q[passive]`` are the pose (``nq == n``) — or, when the
        passive coordinates are one free flyer at the world's origin (``model.free_bodies``), its
        position and yaw, pitch, roll (:func:`object_pose_servo`) — and the hands'
        accelerations follow from the contact rows — what nonholonomic (rolling) contacts need, whose
        constraint set no chart parametrizes. (With more hand coordinates than contact rows the
        hands take the minimal-norm solution and nothing servoes their null-space motion.)
    Kp, Kv : scalar, (m,) or (m, m)
        Pose servo gains (eq. 22), SPD.
    reference : Reference
        ``phi_d(t)`` with two derivatives.
    internal_force : array_like (k,), callable ``t -> (k,)`` or ``(t, q) -> (k,)``
        ``lam_d``: the wanted multipliers; only their internal part ``E E^T lam_d`` is used (a
        function of ``q`` too, e.g. a squeeze along normals that turn with the object).
    KI : scalar, (k,) or (k, k)
        Integral gain on the measured internal-force error [1/s] (0: none).
    actuated : array_like of bool (n,) or sequence of int, optional
        The manipulators' coordinates (default ``model.actuated``); the others are the object's.
    ideal_force_sensor : bool
        Use the plant's own multipliers when the measurement carries them, instead of
        ``(A A^T)^{-1} A f`` of the sensed generalized force.
    singular_tol : float
        Largest ``|A_p^T lam - F_p| / max(1, |F_p|)`` accepted: above it the contacts cannot produce
        the object's commanded motion (``A_p`` of numerical rank below the object's coordinates:
        the object moves in a direction the grasp does not hold).
    conditioning_tol : float
        Smallest ``|R_rr| / |R_00|`` of the pivoted QR of ``A_p`` accepted (signal
        ``grasp_conditioning``): below it the grasp holds the object only weakly in some direction
        and the manipulating forces, hence the torques, grow as its inverse.
    on_singular : {"raise", "warn"}
        What either test does when it fails: raise
        :class:`~conmech.errors.ActuatorSingularityError`, or warn once
        (:class:`~conmech.errors.ActuatorSingularityWarning`) and go on.
    compiled : bool
        Run a whole sample as one kernel where the model and the chart have kernel forms
        (:func:`grasp_step`; without a chart :func:`grasp_object_step`, where the model has a
        compiled tree) (default); False: the same kernels called one by one.
    cones : FrictionCones, optional
        Point contacts whose commanded forces must stay inside their friction cones; their margins
        are the signal ``cone_margin`` [N].
    on_cone : {"squeeze", "warn", "raise"}
        When a commanded force leaves its cone (margin below ``cones.min_margin``): ``"squeeze"``
        adds the least multiple ``s`` (up to ``max_squeeze``) of the desired internal force
        ``E E^T lam_d`` that brings every contact back (signal ``squeeze``; a
        :class:`~conmech.errors.FrictionConeWarning` when none does), ``"warn"`` warns once per
        excursion, ``"raise"`` raises
        :class:`~conmech.errors.FrictionConeError`.
    max_squeeze : float
        The largest ``s`` of ``"squeeze"``.

    Attributes
    ----------
    signal_roles : dict
        ``e`` (the pose error) and ``lam_int_error`` (``E E^T (lam_meas - lam_d)``, [N]).
    fallbacks : int
        Samples since the last :meth:`reset` whose compiled kernel reported a problem (non-finite
        terms, dependent contact rows, a chart outside its domain) and that ran on the per-call
        path instead, which raises the conmech error when the problem is real.
    """

    def __init__(self, model: ConstrainedSystem, chart: Chart, Kp, Kv, reference, *, internal_force, KI=0.0,
                 actuated=None, ideal_force_sensor: bool = False, singular_tol: float = 1e-8,
                 conditioning_tol: float = 1e-8, on_singular: str = "raise", compiled: bool = True,
                 cones: FrictionCones | None = None, on_cone: str = "squeeze", max_squeeze: float = 10.0):
        if chart is not None and not model.is_holonomic:
            raise ValueError("a chart parametrizes holonomic constraints only: give chart=None (the object's own "
                             "coordinates) for nonholonomic contacts such as RollingSpheres")
        require_scleronomic(model, chart, "GraspController")
        n, k = model.n, model.k
        self._act = actuated_indices(actuated if actuated is not None else getattr(model, "actuated", None), n)
        self._pas = np.setdiff1d(np.arange(n), self._act).astype(np.int64)
        if self._pas.size == 0:
            raise ValueError("GraspController needs passive (object) coordinates: every coordinate is actuated")
        self._iq = -1  # without a chart: the object's own coordinates, or a free body at q[iq:iq + 7]
        if chart is None:
            if model.nq != n:
                free = [iq for iq, iv in getattr(model, "free_bodies", ())
                        if np.array_equal(self._pas, iv + np.arange(6))]
                if model.nq != n + 1 or not free:
                    raise ValueError(f"chart=None takes the object's coordinates q[passive] as its pose, or a free "
                                     f"body's position and yaw, pitch, roll when the passive coordinates are one "
                                     f"free flyer at the world's origin (model.free_bodies); this model has nq = "
                                     f"{model.nq}, n = {n} and passive coordinates {self._pas.tolist()}: give a chart")
                self._iq = int(free[0])
            m = self._pas.size
        else:
            check_dimensions(model, chart, "chart")
            m = chart.m
        self.model, self.chart, self.m = model, chart, m
        self.actuated = np.zeros(n, dtype=bool)
        self.actuated[self._act] = True
        self.Kp, self.Kv = as_gain(Kp, self.m, "Kp"), as_gain(Kv, self.m, "Kv")
        self.KI = as_gain(KI, k, "KI", allow_zero=True)
        self.reference = as_reference(reference, self.m, "reference")
        if chart is not None:
            check_chart_on_manifold(model, chart, self.reference)
        if callable(internal_force):
            self._lam_d = (internal_force if _takes_configuration(internal_force)
                           else (lambda t, q, f=internal_force: f(t)))
        else:
            const = as_vector(internal_force, "internal_force", k).copy()
            self._lam_d = lambda t, q, c=const: c
        # a configuration to try the functions at: the chart's at the reference's start, else the model's
        # posture (a grasp model's; without one the functions of q are checked at the first sample)
        if chart is not None:
            q0 = np.asarray(chart.psi(self.reference(0.0).pos), float)
        else:
            q0 = None if getattr(model, "posture", None) is None else np.asarray(model.posture, float)
        takes_q = callable(internal_force) and _takes_configuration(internal_force)
        got = None if (q0 is None and takes_q) else np.asarray(self._lam_d(0.0, q0), float)
        if got is not None and got.shape != (k,):
            raise ShapeError(f"internal_force must give shape ({k},) (one per constraint row), got {got.shape}")
        if on_cone not in ("squeeze", "warn", "raise"):
            raise ValueError(f"on_cone must be 'squeeze', 'warn' or 'raise', got {on_cone!r}")
        if not (math.isfinite(max_squeeze) and max_squeeze > 0.0):
            raise ValueError(f"max_squeeze must be a positive number, got {max_squeeze}")
        if cones is not None and q0 is not None:
            c = np.asarray(cones.normals(q0), float)
            if c.ndim != 2 or c.shape[1] != 3:
                raise ShapeError(f"cones.normals(q) must have shape (c, 3), got {c.shape}")
            cones.margins(q0, np.zeros(k), c)  # rows within the k rows, one mu per contact
        self.cones, self.on_cone, self.max_squeeze = cones, on_cone, float(max_squeeze)
        if not (0.0 < singular_tol < 1.0):
            raise ValueError(f"singular_tol must lie in (0, 1), got {singular_tol}")
        if not (0.0 <= conditioning_tol < 1.0):
            raise ValueError(f"conditioning_tol must lie in [0, 1), got {conditioning_tol}")
        self.conditioning_tol = float(conditioning_tol)
        if on_singular not in ("raise", "warn"):
            raise ValueError(f"on_singular must be 'raise' or 'warn', got {on_singular!r}")
        self.ideal_force_sensor = bool(ideal_force_sensor)
        self.singular_tol, self.on_singular = singular_tol, on_singular
        self.period = (getattr(chart, "period", None) if self._iq < 0
                       else (None, None, None, 2.0 * math.pi, None, 2.0 * math.pi))  # yaw and roll wrap
        self._per = period_array(self.period, self.m)
        self.law = LawData(n, k)
        self.signal_roles = {"position_error": "e", "internal_force_error": "lam_int_error"}
        self._fast = None
        if compiled and chart is not None:
            sk = sample_kernel(model, chart)
            if sk is not None:
                self._fast = (grasp_step.specialize(model_and_chart=sk[0]), sk[1], sk[2])
        elif compiled:  # the object's own coordinates: the model's terms kernel alone
            pm = model.plant_model()
            if pm is not None:
                self._fast = (grasp_object_step.specialize(model_terms=pm.warm_terms or pm.terms), pm.params,
                              np.zeros(0))
        self.reset()

    @property
    def compiled_sample(self) -> bool:
        """Whether a sample runs as one compiled kernel (:func:`grasp_step`: the model has a compiled
        tree and the chart a kernel form; :func:`grasp_object_step` without a chart: the model has a
        compiled tree); False: the per-call path of the same kernels."""
        return self._fast is not None

    def reset(self) -> None:
        """Forget the integral of the internal-force error, the last sample time and the warnings
        (before a new run)."""
        self.last: dict[str, Any] = {}
        self.integral = np.zeros(self.model.k)
        self._t_last: float | None = None
        self._warned: set[str] = set()
        self._cone_warned = False
        self._extra = np.zeros(self.model.k)
        self.fallbacks = 0
        self._model, self._chart = own_views(self.model, self.chart)
        self._mp, self._cp = sample_params(self._fast)

    def __call__(self, t: float, q, v, measurement: Measurement) -> np.ndarray:
        """The joint torques (n,) at time ``t`` [s] and state ``(q, v)`` from the sensed
        generalized constraint force ``measurement.force`` (n,); zero on the object's coordinates.

        Raises
        ------
        ValueError
            When ``t`` is earlier than the previous sample's (call :meth:`reset` between runs).
        ShapeError, NonFiniteError
            When ``internal_force`` gives a wrong shape or non-finite values at ``t``, or the
            measured force has the wrong shape or is not finite.
        ActuatorSingularityError, FrictionConeError
            As ``on_singular`` and ``on_cone``.
        """
        q = np.ascontiguousarray(q, dtype=float)
        v = np.ascontiguousarray(v, dtype=float)
        n, k, m = self.model.n, self.model.k, self.m
        if self._t_last is not None and t < self._t_last:
            raise ValueError(f"t = {t!r} s is earlier than the previous sample's {self._t_last!r} s; call reset() "
                             f"before a new run")
        ref = self.reference(t)
        lam_d = np.ascontiguousarray(self._lam_d(t, q), dtype=float)
        if lam_d.shape != (k,):
            raise ShapeError(f"internal_force at t = {t:.6g} s must have shape ({k},), got {lam_d.shape}")
        if not np.all(np.isfinite(lam_d)):
            raise NonFiniteError(f"internal_force at t = {t:.6g} s is not finite: {lam_d.tolist()}")
        f_meas = np.ascontiguousarray(measurement.force, dtype=float)
        if f_meas.shape != (n,):
            raise ShapeError(f"measurement.force must have shape ({n},) (the generalized constraint force), "
                             f"got {f_meas.shape}")
        if not np.all(np.isfinite(f_meas)):
            raise NonFiniteError(f"measurement.force at t = {t:.6g} s is not finite; check the force sensor")
        dt = 0.0 if self._t_last is None else t - self._t_last
        lam_target = lam_d + self._extra  # what the held command asked for (with the last squeeze)
        tau_a, lam, lam_int, newint = np.empty(self._act.size), np.empty(k), np.empty(k), np.empty(k)
        E, info = np.empty((k, k)), np.zeros(6)
        ideal = self.ideal_force_sensor and measurement.lam_plant is not None
        st = -1
        if self._fast is not None and not ideal and q.shape == (self.model.nq,) and v.shape == (n,):
            kern, mp, cp = self._fast[0], self._mp, self._cp
            e, edot, phi, lam_meas = np.empty(m), np.empty(m), np.empty(m), np.empty(k)
            pos, vel, acc = (np.ascontiguousarray(x, dtype=float) for x in (ref.pos, ref.vel, ref.acc))
            args = (self.Kp, self.Kv, self._act, self._pas)
            rest = (k, f_meas, lam_d, lam_target, self.integral, self.KI, dt, self.law.rcond, tau_a, lam, lam_int,
                    newint, E, e, edot, phi, lam_meas, info)
            st = (kern(q, v, mp, pos, vel, acc, self._per, *args, self._iq, *rest) if self.chart is None
                  else kern(q, v, mp, cp, pos, vel, acc, self._per, *args, *rest))
        hand_residual = float(info[5])
        if st != 0:  # per call (no kernel form, or a problem the per-call path names)
            if st > 0:  # a compiled sample that reported a problem
                self.fallbacks += 1
            tm = self._model.terms(q, v)
            A = np.ascontiguousarray(tm.A)
            if self.chart is None:  # the object's own coordinates (or a free body's pose); the hands' from the contacts
                e, edot, phi, acc = np.empty(m), np.empty(m), np.empty(m), np.empty(m)
                c = np.ascontiguousarray
                if object_pose_servo(q, v, self._pas, self._iq, c(ref.pos, dtype=float), c(ref.vel, dtype=float),
                                     c(ref.acc, dtype=float), self._per, self.Kp, self.Kv, e, edot, phi, acc) != 0:
                    raise ChartDomainError(f"at t = {t:.4g} s the object's pose coordinates are singular (pitch = "
                                         f"{phi[4]:.6g} rad: yaw and roll are not coordinates at pitch = +-pi/2); "
                                         f"turn the object's reference away from it")
                a = np.empty(n)
                hand_residual = float(hand_accelerations(A, np.ascontiguousarray(tm.b, dtype=float), self._act,
                                                         self._pas, np.ascontiguousarray(acc, dtype=float),
                                                         self.law.rcond, a))
                if hand_residual < 0.0:
                    raise NonFiniteError(f"at t = {t:.4g} s the hands' contact rows A_a or their right-hand side "
                                         f"-A_p a_obj - b are not finite; check the state and the contact model")
            else:
                cs = self._chart.evaluate(q, v)
                phi = cs.phi
                e, edot, acc = tracking_errors(cs.phi, cs.phidot, ref, self._per, self.Kp, self.Kv)
                a = np.ascontiguousarray(cs.J @ acc + cs.jdot_phidot)
            lam_meas = np.ascontiguousarray(measured_lambda(measurement, A, self.ideal_force_sensor, self.law),
                                            dtype=float)
            grasp_law(np.ascontiguousarray(tm.M), np.ascontiguousarray(tm.C + tm.N), A, a, self._act, self._pas,
                      lam_d, lam_target, lam_meas, self.integral, self.KI, dt, self.law.rcond, tau_a, lam, lam_int,
                      newint, E, info)
        rel = info[1] / max(1.0, info[3])
        problems = []  # (which, message): each warned once per run
        if hand_residual > self.singular_tol:
            problems.append(("hands", f"at t = {t:.4g} s the hands cannot follow the object's commanded acceleration "
                                      f"through the contacts: |A_a a_h + A_p a_obj + b| = {hand_residual:.3e} "
                                      f"(relative)"))
        if rel > self.singular_tol:
            problems.append(("singular", f"at t = {t:.4g} s the contacts cannot produce the object's commanded "
                                         f"motion: |A_p^T lam - F_p| = {info[1]:.3e} (rank A_p = {int(info[0])} of "
                                         f"{self._pas.size} object coordinates); the grasp does not hold the object "
                                         f"in every direction"))
        elif info[4] < self.conditioning_tol:
            problems.append(("conditioning", f"at t = {t:.4g} s the grasp is near-singular: |R_ll| / |R_00| = "
                                             f"{info[4]:.3e} of A_p < conditioning_tol = {self.conditioning_tol:g}; "
                                             f"the manipulating forces and torques grow as its inverse"))
        if problems and self.on_singular == "raise":
            raise ActuatorSingularityError(problems[0][1] + "; add contacts or constraints, or pass "
                                                            "on_singular='warn'")
        E = E[:, :int(info[2])]
        squeeze_d = E @ (E.T @ lam_d)  # the internal part of the desired force: the direction of a squeeze
        cone, extra = (self._cones(t, q, tau_a, lam, squeeze_d, A if st != 0 else None) if self.cones is not None
                       else ({}, 0.0 * lam))
        # after every check: a refused sample leaves no trace
        for which, msg in problems:
            if which not in self._warned:
                warnings.warn(msg, ActuatorSingularityWarning, stacklevel=2)
                self._warned.add(which)
        if cone.get("_warn"):
            warnings.warn(cone.pop("_warn"), FrictionConeWarning, stacklevel=2)
            self._cone_warned = True
        self.integral, self._t_last, self._extra = newint, t, extra
        lam_int_meas = E @ (E.T @ lam_meas)
        lam_int_d = squeeze_d + extra  # with the squeeze: what this command asks for
        tau = np.zeros(n)
        tau[self._act] = tau_a
        self.last = {"phi": phi, "phi_d": np.asarray(ref.pos, float), "e": e, "edot": edot, "tau_a": tau_a,
                     "lam_cmd": lam, "lam_int": lam_int_meas, "lam_int_d": lam_int_d,
                     "lam_int_error": lam_int_meas - lam_int_d, "internal_dim": float(info[2]),
                     "passive_residual": float(info[1]), "grasp_conditioning": float(info[4]),
                     "hand_residual": hand_residual, **cone}
        return tau

    def _cones(self, t, q, tau_a, lam, lam_int, A=None) -> tuple[dict, np.ndarray]:
        """The friction-cone check of the commanded forces (``on_cone``); ``tau_a`` and ``lam`` are
        updated in place by a squeeze along ``lam_int`` (the internal part of the desired force;
        ``A`` the sample's constraint rows when the per-call path has them).
        Returns the signals ``cone_margin`` and ``squeeze`` (with ``_warn``, a warning to give once
        the sample is accepted) and the internal force the squeeze added (k,)."""
        cones, s, out = self.cones, 0.0, {}
        margins = cones.margins(q, lam)
        if margins.min() < cones.min_margin:
            worst = int(np.argmin(margins))
            msg = (f"at t = {t:.4g} s the commanded force of contact {worst} leaves its friction cone: margin "
                   f"{margins[worst]:.3g} N < {cones.min_margin:g} N")
            found = None
            if self.on_cone == "squeeze" and np.any(lam_int != 0.0):
                found = _least_squeeze(cones, q, lam, lam_int, self.max_squeeze)
            if found is not None:
                s = found
                lam += s * lam_int
                if A is None:  # the compiled sample does not return A (a squeeze is the exception)
                    A = np.asarray(self._model.constraint_jacobian(q), float)
                tau_a -= s * (A[:, self._act].T @ lam_int)
                margins = cones.margins(q, lam)
                self._cone_warned = False
            elif self.on_cone == "raise":
                raise FrictionConeError(msg + "; raise the internal force (a firmer squeeze) or change the grasp")
            elif not self._cone_warned:
                extra = (f"; no squeeze up to {self.max_squeeze:g} times the desired internal force brings it back"
                         if self.on_cone == "squeeze" else "")
                out["_warn"] = msg + extra
        else:
            self._cone_warned = False
        out.update(cone_margin=margins, squeeze=s)
        return out, s * lam_int

    def signals(self) -> dict[str, np.ndarray]:
        """The last sample's signals: ``phi``, ``phi_d``, ``e``, ``edot`` (the pose, its reference
        and errors), ``tau_a`` (actuated torques), ``lam_cmd`` (the commanded multipliers),
        ``lam_int``, ``lam_int_d``, ``lam_int_error`` (measured and desired internal forces, [N] or
        [N m] as the rows), ``internal_dim``, ``passive_residual``, ``grasp_conditioning``,
        ``hand_residual`` (without a chart: how far the hands are from following) and, with
        ``cones``, ``cone_margin`` [N] and ``squeeze``."""
        return self.last

    def describe(self) -> dict[str, Any]:
        """The controller's settings (for a run's record)."""
        return {"type": "grasp: object pose tracking (eq. 22) with internal-force regulation in ker G",
                "Kp": self.Kp.tolist(), "Kv": self.Kv.tolist(), "KI": self.KI.tolist(),
                "actuated": self.actuated.tolist(), "ideal_force_sensor": self.ideal_force_sensor,
                "task": (("the object's own coordinates (no chart)" if self._iq < 0 else
                          "the free object's position and yaw, pitch, roll (no chart)") if self.chart is None
                         else f"chart {type(self.chart).__name__}"),
                "singular_tol": self.singular_tol, "conditioning_tol": self.conditioning_tol,
                "on_singular": self.on_singular,
                "cones": None if self.cones is None else {"mu": np.asarray(self.cones.mu, float).tolist(),
                                                          "min_margin": self.cones.min_margin,
                                                          "on_cone": self.on_cone,
                                                          "max_squeeze": self.max_squeeze},
                "compiled_sample": self._fast is not None}
