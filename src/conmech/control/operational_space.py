"""Khatib's operational-space hybrid motion/force controller, a baseline for the unified law.

The task is a map ``x(q)`` into ``r`` operational coordinates (a frame's pose, a point) with
Jacobian ``J_x`` (r, n) and ``Jdot_x v``. Khatib's unified formulation (IEEE J. Robotics and
Automation 3(1), 1987) controls it through the task-space inertia and selection matrices in the
task frame::

    Lambda  = (J_x M^-1 J_x^T)^-1                           task-space inertia (r, r)
    mu_x + p_x = Lambda (J_x M^-1 (C + N) - Jdot_x v)       task-space Coriolis and gravity
    xdd*    = xdd_d - K_v (xdot - xdot_d) - K_p e(x, x_d)   the motion servo
    F       = Lambda Omega xdd* + A_x^T mu_f + mu_x + p_x
    tau     = J_x^T F + (I - J_x^T Jbar^T) tau_0,   Jbar = M^-1 J_x^T Lambda

with the force directions ``A_x`` (k, r) of the constraint in the task frame (``A = A_x J_x``:
checked at the reference's start; at other states ``A_x`` is the least-squares solution, so a task
that does not carry every constrained motion — a position-only task with a tool whose contact
row has rotational parts — applies the force channel only approximately),
the force selection ``Omega_f = A_x^T (A_x A_x^T)^-1 A_x`` (orthogonal in the task coordinates:
the task frame's axes), the motion selection ``Omega = I - Omega_f``, the PI force loop
``mu_f = -lam_d + K_F (lam - lam_d) + K_I int (lam - lam_d) dt`` on the measured multipliers, and
``tau_0 = M (qdd_d - K_v (v - v_d) - K_p (q - q_d))`` the posture servo in the dynamically
consistent null space (for a redundant arm, ``r < n``).

Beside the unified law of eq. 20, the operational-space law:

- commands no acceleration along the force directions, so the constraint's curvature — the normal
  acceleration that sliding on a curved surface needs, the unified law's feed-forward
  ``(I - P_w) M Jdot phidot`` — comes out of the contact force instead;
- splits motion and force with a Euclidean selection in the task coordinates (which mixes metres
  and radians where the force directions have rotational parts);
- is invariant under changes of joint coordinates ``q' = T q``, as the unified law is (``Lambda``,
  ``x`` and the selection live in the task space).

The desired task trajectory is the image of the chart reference: ``q_d = psi(phi_d)``,
``x_d = x(q_d)``, ``xdot_d = J_x(q_d) v_d``, ``xdd_d = J_x(q_d) a_d + Jdot_x(q_d) v_d``.
"""

from __future__ import annotations

from typing import Any, NamedTuple, Protocol

import numpy as np
from scipy.linalg import cho_factor, cho_solve, qr, solve_triangular

from ..dynamics.chart import Chart
from ..dynamics.system import ConstrainedSystem
from ..errors import ChartDomainError, ShapeError
from .hybrid import ForceIntegrator, ForceReference, as_gain, check_dimensions, period_array, wrap_error
from .interface import check_chart_on_manifold, own_views, require_scleronomic
from .laws import LawData
from .reference import as_reference, joint_reference

__all__ = ["TaskState", "TaskSpace", "LinearTask", "OperationalSpaceController", "task_space_inertia"]


class TaskState(NamedTuple):
    """A task map at a state ``(q, v)`` (immutable).

    Attributes
    ----------
    x : object
        The task's pose (whatever its ``error`` takes: an array, or a frame's ``(p, R)``).
    J : ndarray (r, n)
        ``J_x = dx/dq`` (velocities: ``xdot = J_x v``).
    jdot_v : ndarray (r,)
        ``Jdot_x v``.
    """

    x: Any
    J: np.ndarray
    jdot_v: np.ndarray


class TaskSpace(Protocol):
    """The operational coordinates of :class:`OperationalSpaceController`: ``r`` (their number),
    ``create_data()`` (a workspace, or None), ``evaluate(q, v, data) -> TaskState`` and
    ``error(x, x_d) -> (r,)`` (the pose error whose rate is ``xdot - xdot_d``)."""

    r: int

    def create_data(self) -> Any: ...

    def evaluate(self, q: np.ndarray, v: np.ndarray, data: Any) -> TaskState: ...

    def error(self, x: Any, x_d: Any) -> np.ndarray: ...


class LinearTask:
    """Task coordinates linear in ``q``: ``x = E q + c`` (the end point of a Cartesian robot; with
    ``E = T^-1``, the same point after a change of joint coordinates ``q' = T q``).

    Parameters
    ----------
    E : array_like (r, n)
    c : array_like (r,), optional
    """

    def __init__(self, E, c=None):
        self.E = np.array(E, dtype=float)
        if self.E.ndim != 2 or not np.all(np.isfinite(self.E)):
            raise ShapeError(f"E must be a finite (r, n) matrix, got shape {self.E.shape}")
        self.r = self.E.shape[0]
        c = np.zeros(self.r) if c is None else np.array(c, dtype=float)
        if c.shape != (self.r,) or not np.all(np.isfinite(c)):
            raise ShapeError(f"c must be a finite vector of {self.r} entries (one per row of E), got shape {c.shape}")
        self.c = c

    def create_data(self) -> None:
        return None

    def evaluate(self, q, v, data=None) -> TaskState:
        return TaskState(self.E @ q + self.c, self.E, np.zeros(self.r))

    def error(self, x, x_d) -> np.ndarray:
        return np.asarray(x, dtype=float) - np.asarray(x_d, dtype=float)


def task_space_inertia(M: np.ndarray, J: np.ndarray, *, cond_max: float = 1e8):
    """The task-space inertia ``Lambda = (J M^-1 J^T)^-1`` as a solver, with ``M^-1``.

    ``M = L L^T`` (Cholesky) and ``Y = L^-1 J^T = Q R`` (QR of the well-conditioned factor, not of
    ``J M^-1 J^T``): ``Lambda z = R^-1 R^-T z``.

    Parameters
    ----------
    M : ndarray (n, n)
        SPD inertia.
    J : ndarray (r, n)
        Task Jacobian of full row rank.
    cond_max : float
        Largest accepted ``cond(Y)``; above it the task is singular.

    Returns
    -------
    lam_solve : callable
        ``z (r,) or (r, p) -> Lambda z``.
    m_solve : callable
        ``z -> M^-1 z``.

    Raises
    ------
    ChartDomainError
        At a singular task Jacobian (``cond(L^-1 J^T) > cond_max``).
    """
    cf = cho_factor(M, lower=True)
    Y = solve_triangular(cf[0], J.T, lower=True)
    R = qr(Y, mode="r")[0][: J.shape[0]]
    d = np.abs(np.diag(R))
    if d.size and not d.min() > d.max() / cond_max:
        cond = d.max() / max(d.min(), 1e-300)
        raise ChartDomainError(f"the task Jacobian is singular (cond(L^-1 J_x^T) >= {cond:.3g} > {cond_max:g}): "
                               f"the arm is at a singularity of its operational coordinates")

    def lam_solve(z):
        return solve_triangular(R, solve_triangular(R, z, trans="T"))

    return lam_solve, (lambda z: cho_solve(cf, z))


class OperationalSpaceController:
    """Khatib's operational-space hybrid motion/force controller (see the module notes).

    Parameters
    ----------
    model : ConstrainedSystem
        The controller's model (holonomic).
    chart : Chart
        The chart whose reference ``phi_d(t)`` gives the desired trajectory (and the logged
        chart-coordinate errors, comparable with the unified law's).
    task : TaskSpace
        The operational coordinates (:class:`LinearTask`, or
        :class:`conmech.backends.pinocchio.FrameTask` for a frame's pose).
    Kp, Kv : scalar, (r,) or (r, r)
        Task-space servo gains [1/s^2], [1/s] (per unit of task acceleration, so the unified
        law's chart gains carry over as scalars).
    KI : scalar, (k,) or (k, k)
        Force-integral gain.
    reference : Reference or callable or array
        ``phi_d(t)``.
    lam_d, f_d : the force reference (one of them), as for the unified law.
    KF : scalar, (k,) or (k, k)
        Proportional force gain (dimensionless; 0 by default, an integral-only loop like eq. 20's).
    null_kp, null_kv : scalar, optional
        Joint-space posture gains of the null-space servo toward ``q_d = psi(phi_d)``
        (default ``Kp``, ``Kv``'s scalars); unused when ``r = n``.
    cond_max : float
        Singularity bound of :func:`task_space_inertia`.
    """

    signal_roles = {"position_error": "e", "force_reference": "lam_d"}

    def __init__(self, model: ConstrainedSystem, chart: Chart, task: TaskSpace, Kp, Kv, KI, reference, *,
                 lam_d=None, f_d=None, KF=0.0, null_kp=None, null_kv=None, cond_max: float = 1e8):
        if not model.is_holonomic:
            raise ValueError("OperationalSpaceController needs a holonomic system")
        check_dimensions(model, chart, "chart")
        require_scleronomic(model, chart, "OperationalSpaceController")
        if model.nq != model.n:
            raise ShapeError("OperationalSpaceController needs nq == n (its posture servo differences q)")
        self.model, self.chart, self.task = model, chart, task
        r, k, n = int(task.r), model.k, model.n
        if not k <= r <= n:
            raise ShapeError(f"the task has {r} coordinates; it needs k = {k} <= r <= n = {n}")
        self.Kp, self.Kv = as_gain(Kp, r, "Kp"), as_gain(Kv, r, "Kv")
        self.KI = as_gain(KI, k, "KI", allow_zero=True)
        self.KF = as_gain(KF, k, "KF", allow_zero=True)
        self.null_Kp = as_gain(np.mean(np.diag(self.Kp)) if null_kp is None else null_kp, n, "null_kp")
        self.null_Kv = as_gain(np.mean(np.diag(self.Kv)) if null_kv is None else null_kv, n, "null_kv")
        self.force_loop = ForceIntegrator(self.KI)
        self.reference = as_reference(reference, chart.m, "reference")
        check_chart_on_manifold(model, chart, self.reference)
        self.force_reference = ForceReference(k, n, lam_d, f_d)
        self.cond_max = float(cond_max)
        self.period = getattr(chart, "period", None)
        self._per = period_array(self.period, chart.m)
        self.law = LawData(n, k)  # this controller's own workspace
        self.reset()
        self._check_force_directions()

    def reset(self) -> None:
        """Zero the force integral and start on fresh data of the model, chart and task."""
        self.force_loop.reset()
        self._model, self._chart = own_views(self.model, self.chart)
        self._task_data = self.task.create_data()
        self._desired_data = self.task.create_data()
        self._sig: dict[str, np.ndarray] = {}

    def _check_force_directions(self) -> None:
        """The constraint must act through the task: ``A = A_x J_x`` at the reference's start."""
        q = self._chart.psi(self.reference(0.0).pos)
        ts = self.task.evaluate(q, np.zeros(self.model.n), self._task_data)
        r, n = int(self.task.r), self.model.n
        if np.shape(ts.J) != (r, n) or np.shape(ts.jdot_v) != (r,):
            raise ShapeError(f"the task's J_x must be ({r}, {n}) and Jdot_x v ({r},) for this model, got "
                             f"{np.shape(ts.J)} and {np.shape(ts.jdot_v)}")
        A = self._model.dynamics_terms(q, np.zeros(self.model.n)).A
        Ax = self._force_directions(A, ts.J)
        res = np.abs(Ax @ ts.J - A).max()
        if res > 1e-8 * max(1.0, np.abs(A).max()):
            raise ValueError(f"the constraint rows are not in the row space of the task Jacobian (residual "
                             f"{res:.3e}): the task coordinates must include the constrained motion")

    @staticmethod
    def _force_directions(A, J):
        """``A_x`` (k, r) with ``A_x J_x = A`` (least squares: ``J_x^T A_x^T = A^T``)."""
        return np.linalg.lstsq(J.T, A.T, rcond=None)[0].T

    def _desired(self, t):
        ref = self.reference(t)
        qd, vd, ad = joint_reference(self._chart, ref)
        ts = self.task.evaluate(qd, vd, self._desired_data)
        return ref, qd, vd, ad, ts.x, ts.J @ vd, ts.J @ ad + ts.jdot_v

    def __call__(self, t, q, v, measurement):
        q = np.ascontiguousarray(q, dtype=float)
        v = np.ascontiguousarray(v, dtype=float)
        ref, qd, vd, ad, xd, xdd, xddd = self._desired(t)
        ts = self.task.evaluate(q, v, self._task_data)
        J = ts.J
        tm = self._model.dynamics_terms(q, v)
        lam_solve, m_solve = task_space_inertia(tm.M, J, cond_max=self.cond_max)
        # the force directions in the task frame and the selections
        Ax = self._force_directions(tm.A, J)
        Qf = qr(Ax.T, mode="economic")[0]
        e_x = self.task.error(ts.x, xd)
        ed_x = J @ v - xdd
        xdd_cmd = xddd - self.Kv @ ed_x - self.Kp @ e_x
        motion = xdd_cmd - Qf @ (Qf.T @ xdd_cmd)  # Omega xdd*
        lam_meas = self.law.force_coordinates(tm.A, measurement.force)
        lam_d = self.force_reference(t, tm.A, self.law)
        mu_f = self.force_loop.update(t, lam_meas, lam_d) + self.KF @ (lam_meas - lam_d)
        F = lam_solve(motion + J @ m_solve(tm.h) - ts.jdot_v) + Ax.T @ mu_f
        tau = J.T @ F
        if J.shape[0] < self.model.n:  # the posture servo in the dynamically consistent null space
            tau0 = tm.M @ (ad - self.null_Kv @ (v - vd) - self.null_Kp @ (q - qd))
            tau += tau0 - J.T @ lam_solve(J @ m_solve(tau0))
        cs = self._chart.evaluate(q, v)
        self._sig = {"phi": cs.phi, "phi_d": ref.pos, "e": wrap_error(cs.phi - ref.pos, self.period),
                     "edot": cs.phidot - ref.vel, "e_task": e_x, "lam_meas": lam_meas, "lam_d": lam_d,
                     "lam_int": self.force_loop.integral}
        return tau

    def signals(self) -> dict[str, np.ndarray]:
        """Signals logged by the simulator after each step (chart errors ``e``, ``edot``; the task
        error ``e_task``; the multipliers)."""
        return self._sig

    def describe(self) -> dict[str, Any]:
        return {"type": "operational-space hybrid motion/force (Khatib 1987)", "Kp": self.Kp.tolist(),
                "Kv": self.Kv.tolist(), "KI": self.KI.tolist(), "KF": self.KF.tolist(),
                "task": type(self.task).__name__, "task_dimension": int(self.task.r)}
