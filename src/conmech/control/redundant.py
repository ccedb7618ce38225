"""Minimal-norm torques for redundantly actuated closed chains (Section III.C, eqs. 36–38).

Passive joints carry no torque, so only position control is possible. With the chart
``q = psi(phi)`` the desired generalized force in ``T*Q`` is (eq. 38)::

    tau_tilde = P_w M J (phidd_d - K_v edot - K_p e) + P_w (C1 + N)

and the actuated torques ``tau_a`` must satisfy ``P_a tau_a = tau_tilde`` where ``P_a`` are
the columns of ``P_w`` at the actuated joints. A solution exists while ``image P_a = T*Q``
(no actuator singularity: ``rank P_a = m``); among all solutions the minimal 2-norm one is
``tau_min = tau_1 + gamma tau_0`` (paper; ``tau_0`` spans ``ker P_a``,
``gamma = -tau_0^T tau_1 / tau_0^T tau_0``), equal to the pseudo-inverse solution. The
closed loop is ``P_w M J (edd + K_v edot + K_p e) = 0``, i.e. ``edd + K_v edot + K_p e = 0``.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from ..compile import kernel, overridden_hook
from ..dynamics.chart import Chart
from ..dynamics.constrained import constraint_force_coordinates, force_coordinates_kernel
from ..dynamics.system import ConstrainedSystem
from ..errors import ActuatorSingularityError, ActuatorSingularityWarning, ConmechError, ConstraintError, ShapeError
from ..geometry.projections import projections
from ..linalg import as_matrix, as_vector, default_rcond, norm2, qr_pivoted, svd_jacobi, workspace
from .hybrid import as_gain, check_dimensions, period_array, tracking_errors
from .interface import actuated_indices, check_chart_on_manifold, own_views, require_scleronomic, sample_params
from .laws import LawData, evaluate_sample, hybrid_law, sample_kernel, tracking_accel
from .loop_kernels import min_norm_loop
from .reference import as_reference, joint_reference

__all__ = ["MinimalNormSolution", "minimal_norm_torque", "minimal_norm_kernel", "min_norm_step",
           "MinimalNormTorqueController", "InverseDynamics", "inverse_dynamics", "InverseDynamicsFeedforward"]


@dataclass(frozen=True)
class MinimalNormSolution:
    """Result of :func:`minimal_norm_torque`.

    Attributes
    ----------
    tau_a : ndarray (n_a,)
        Actuated torques.
    residual : float
        ``|P_a tau_a - tau_tilde|``.
    sigma_ratio : float
        ``sigma_m(P_a) / sigma_1(P_a)`` — distance from an actuator singularity.
    null_space : ndarray (n_a, n_a - m)
        Orthonormal basis of ``ker P_a`` (the torques that do nothing).
    """

    tau_a: np.ndarray
    residual: float
    sigma_ratio: float
    null_space: np.ndarray


@kernel
def minimal_norm_kernel(Pa, tau_tilde, m, singular_tol, paper, tau_a, N, info):
    """Eq. 38 on validated data: the minimal 2-norm ``tau_a`` (n_a,) with ``P_a tau_a = tau_tilde``.

    ``P_a = U diag(s) V^T`` (:func:`conmech.linalg.svd_jacobi`); the rank is ``m`` unless
    ``s_m / s_1 < singular_tol`` (then the count of ``s_j > singular_tol s_1``: the
    least-squares torque). ``paper`` selects the paper's construction — a particular solution
    ``tau_1`` on ``r`` independent actuator columns (column-pivoted QR), then its component in
    ``ker P_a`` removed — else ``tau_a = V_r diag(1/s_r) U_r^T tau_tilde``; both are the same
    torque. Fills ``N`` (n_a, n_a) with ``V`` (``ker P_a`` = its columns past the rank) and
    ``info = (s_m / s_1, rank, |P_a tau_a - tau_tilde|)``.
    """
    n, na = Pa.shape
    U, sv = np.empty((n, na)), np.empty(na)
    for i in range(na):
        tau_a[i] = 0.0
    if m > na or svd_jacobi(Pa, U, sv, N) < 0:  # the callers refuse m > n_a; no convergence: report singular
        info[0] = 0.0
        info[1] = 0
        info[2] = np.inf
        return
    ratio = 1.0
    if m > 0:
        ratio = sv[m - 1] / sv[0] if sv[0] > 0.0 else 0.0
    r = m
    if ratio < singular_tol:
        r = 0
        for j in range(na):
            if sv[j] > singular_tol * sv[0]:
                r += 1
    if paper and r == m and r > 0:
        Y, Q, R = Pa.copy(), np.empty((n, na)), np.empty((na, na))
        piv, htau = np.zeros(na, np.int64), np.empty(na)
        qr_pivoted(Y, Q, R, piv, htau, 0.0, r)
        cols = np.sort(piv[:r])
        At = np.empty((r, n))  # the chosen columns as rows: x = their least-squares coordinates of tau_tilde
        for i in range(n):
            for j in range(r):
                At[j, i] = Pa[i, cols[j]]
        x = np.empty(r)
        force_coordinates_kernel(At, tau_tilde, default_rcond(n, r), workspace(n, r), x)
        for j in range(r):
            tau_a[cols[j]] = x[j]
        for j in range(r, na):  # tau_a <- tau_1 - N N^T tau_1
            t = 0.0
            for i in range(na):
                t += N[i, j] * tau_a[i]
            for i in range(na):
                tau_a[i] -= t * N[i, j]
    else:
        for j in range(r):
            t = 0.0
            for i in range(n):
                t += U[i, j] * tau_tilde[i]
            t /= sv[j]
            for i in range(na):
                tau_a[i] += N[i, j] * t
    res = 0.0
    for i in range(n):
        t = -tau_tilde[i]
        for j in range(na):
            t += Pa[i, j] * tau_a[j]
        res += t * t
    info[0] = ratio
    info[1] = r
    info[2] = math.sqrt(res)


def _check_min_norm_options(method, on_singular, singular_tol) -> None:
    if method not in ("pinv", "paper"):
        raise ValueError(f"method must be 'pinv' or 'paper', got {method!r}")
    if on_singular not in ("raise", "lstsq"):
        raise ValueError(f"on_singular must be 'raise' or 'lstsq', got {on_singular!r}")
    if not 0.0 < singular_tol < 1.0:
        raise ValueError(f"singular_tol must lie in (0, 1), got {singular_tol}")


def minimal_norm_torque(
    Pa: np.ndarray,
    tau_tilde: np.ndarray,
    m: int,
    *,
    method: Literal["pinv", "paper"] = "pinv",
    singular_tol: float = 1e-9,
    on_singular: Literal["raise", "lstsq"] = "raise",
) -> MinimalNormSolution:
    """Minimal 2-norm ``tau_a`` with ``P_a tau_a = tau_tilde`` (eq. 38).

    Parameters
    ----------
    Pa : ndarray (n, n_a)
        Columns of ``P_w`` at the actuated joints.
    tau_tilde : ndarray (n,)
        Desired generalized force, in ``T*Q``.
    m : int
        ``dim T*Q`` (= ``n - rank A``).
    method : {"pinv", "paper"}
        Pseudo-inverse by SVD, or the paper's ``tau_1 + gamma tau_0`` (a particular
        solution on ``m`` independent actuators, then the component along ``ker P_a``
        removed); both give the same torque.
    singular_tol : float
        ``sigma_m / sigma_1`` below which the actuation is singular.
    on_singular : {"raise", "lstsq"}
        Raise :class:`ActuatorSingularityError`, or warn and return the least-squares
        (minimal-norm) torque, which then does not reach ``tau_tilde`` (see ``residual``).

    Notes
    -----
    One kernel, :func:`minimal_norm_kernel` (a one-sided Jacobi SVD of ``P_a``; no LAPACK call).
    """
    Pa = as_matrix(Pa, "Pa")
    n, na = Pa.shape
    tau_tilde = as_vector(tau_tilde, "tau_tilde", n)
    _check_min_norm_options(method, on_singular, singular_tol)
    if int(m) != m or not 0 <= m <= n:
        raise ValueError(f"m = dim T*Q must be an integer in [0, {n}], got {m}")
    if na < m:
        raise ActuatorSingularityError(f"{na} actuators cannot span T*Q of dimension {m}")
    if na > n:
        raise ShapeError(f"Pa has more actuated columns ({na}) than rows ({n}); pass the actuated columns of P_w")
    tau_a, V, info = np.empty(na), np.empty((na, na)), np.empty(3)
    minimal_norm_kernel(Pa, tau_tilde, int(m), float(singular_tol), method == "paper", tau_a, V, info)
    ratio, r = float(info[0]), int(info[1])
    if not np.isfinite(info[2]):
        raise ConmechError(f"the SVD of P_a (shape {Pa.shape}) did not converge; check P_a for non-finite or "
                           f"extreme entries")
    if ratio < singular_tol:
        msg = (f"actuator singularity: sigma_m(P_a)/sigma_1(P_a) = {ratio:.3e} < {singular_tol:g}; the actuated "
               f"columns of P_w no longer span T*Q (dim {m}), so the desired force is not reachable")
        if on_singular == "raise":
            raise ActuatorSingularityError(msg + "; move away from this configuration or pass on_singular='lstsq'")
        warnings.warn(msg + "; using the least-squares torque", ActuatorSingularityWarning, stacklevel=2)
    return MinimalNormSolution(tau_a=tau_a, residual=float(info[2]), sigma_ratio=ratio, null_space=V[:, r:])


@dataclass(frozen=True)
class InverseDynamics:
    """Result of :func:`inverse_dynamics`.

    Attributes
    ----------
    tau_a : ndarray (n_a,)
        Actuator torques (forces), in the order of ``actuated``.
    tau : ndarray (n,)
        The same as a generalized force (zero at the passive joints).
    lam : ndarray (k,)
        Constraint multipliers: ``M a + h = tau + A^T lam`` (the loop-closure forces).
    sigma_ratio : float
        ``sigma_m(P_a) / sigma_1(P_a)``: the actuator-singularity monitor (1 is best, 0 singular).
    residual : float
        ``|P_a tau_a - P_w (M a + h)|`` [N m]: zero unless ``on_singular="lstsq"`` was needed.
    constraint_residual : float
        ``|A a + b|`` of the given acceleration.
    """

    tau_a: np.ndarray
    tau: np.ndarray
    lam: np.ndarray
    sigma_ratio: float
    residual: float
    constraint_residual: float


def inverse_dynamics(system: ConstrainedSystem, q, v, a, *, actuated=None, method: Literal["pinv", "paper"] = "pinv",
                     singular_tol: float = 1e-9, on_singular: Literal["raise", "lstsq"] = "raise",
                     tol: float = 1e-8) -> InverseDynamics:
    """Actuator torques and constraint forces that produce the acceleration ``a`` of a
    constrained system with passive joints and possibly redundant actuators (eqs. 36–38).

    With ``M a + h = S tau_a + A^T lam`` (``S`` the actuated columns of the identity), the
    projection ``P_w`` removes the unknown constraint forces: ``P_a tau_a = P_w (M a + h)`` with
    ``P_a = P_w S`` (eq. 38). Its minimal 2-norm solution is returned — the unique one when the
    actuators are not redundant (``n_a = m``) — and then ``lam = (A A^T)^{-1} A (M a + h - S tau_a)``.

    Parameters
    ----------
    system : ConstrainedSystem
        The constrained system (holonomic loop closures, e.g. :class:`~conmech.backends.pinocchio.LoopConnect`).
    q : array_like (nq,)
    v, a : array_like (n,)
        The state and the wanted acceleration; ``a`` must satisfy the constraints,
        ``A a + b = 0`` (e.g. from a chart: ``a = J phidd + Jdot phidot``).
    actuated : array_like of bool (n,) or sequence of int, optional
        The actuated coordinates: a boolean mask or their indices (default: ``system.actuated``
        where the system has one — e.g. every coordinate of a :class:`PinocchioSystem` but a free
        flyer's six, which no motor drives — else all).
    method, singular_tol, on_singular
        As in :func:`minimal_norm_torque`.
    tol : float
        Largest accepted ``|A a + b| / max(1, |b|)``.

    Returns
    -------
    InverseDynamics

    Raises
    ------
    ConstraintError
        If ``a`` violates the constraints by more than ``tol``.
    ActuatorSingularityError
        At an actuator singularity (``rank P_a < m``) with ``on_singular="raise"``.
    """
    n = system.n
    q = as_vector(q, "q", system.nq)
    v, a = (as_vector(x, name, n) for x, name in ((v, "v"), (a, "a")))
    if q.ndim != 1 or v.ndim != 1 or a.ndim != 1:
        raise ShapeError(f"q must have shape ({system.nq},), v and a ({n},); got {q.shape}, {v.shape} and "
                         f"{a.shape}")
    act = actuated_indices(actuated if actuated is not None else getattr(system, "actuated", None), n)
    if not (np.isfinite(tol) and tol > 0.0):
        raise ValueError(f"tol must be a positive number, got {tol}")
    terms = system.dynamics_terms(q, v)
    M, h, A, b = terms.M, terms.h, terms.A, terms.b
    cres = float(np.max(np.abs(A @ a + b), initial=0.0))
    if cres > tol * max(1.0, float(np.max(np.abs(b), initial=0.0))):
        raise ConstraintError(f"the acceleration a violates the constraints: max |A a + b| = {cres:.3e} > tol = "
                              f"{tol:g}; give an acceleration of the constrained motion (a = J phidd + Jdot phidot "
                              f"from a chart)")
    P = projections(M, A)
    f = M @ a + h
    sol = minimal_norm_torque(P.Pw[:, act], P.Pw @ f, n - P.rank, method=method, singular_tol=singular_tol,
                              on_singular=on_singular)
    tau = np.zeros(n)
    tau[act] = sol.tau_a
    lam = constraint_force_coordinates(A, f - tau).lam if A.shape[0] else np.zeros(0)
    return InverseDynamics(tau_a=sol.tau_a, tau=tau, lam=lam, sigma_ratio=sol.sigma_ratio, residual=sol.residual,
                           constraint_residual=cres)


@kernel
def min_norm_step(q, v, mp, cp, pos_d, vel_d, acc_d, per, Kp, Kv, act, m, k, singular_tol, paper, rcond,
                  tau_a, tau_tilde, e, ed, phi, info):
    """One sample of :class:`MinimalNormTorqueController` from the placeholder ``model_and_chart``
    of :mod:`conmech.control.laws` (through :func:`conmech.control.laws.evaluate_sample`): the
    chart-space servo, ``tau_tilde`` = the ``P_w`` part of eq. 20 (:func:`conmech.control.laws.hybrid_law`
    with no force command) and eq. 38 on the actuated columns ``act`` (:func:`minimal_norm_kernel`).
    Returns 0, 100 + the chart's status, or a status of :mod:`conmech.linalg`."""
    n = v.shape[0]
    st, M, C, A, J, jd, phidot = evaluate_sample(q, v, mp, cp, k, phi)
    if st != 0:
        return 100 + st
    a = np.empty(pos_d.shape[0])
    tracking_accel(phi, phidot, pos_d, vel_d, acc_d, per, Kp, Kv, e, ed, a)
    tf = np.empty(n)
    Pw = np.empty((n, n))
    st = hybrid_law(M, M, True, C, A, J, jd, a, np.zeros(k), rcond, workspace(n, k), tau_tilde, tf, Pw)
    if st != 0:
        return st
    na = act.shape[0]
    Pa = np.empty((n, na))
    for i in range(n):
        for j in range(na):
            Pa[i, j] = Pw[i, act[j]]
    minimal_norm_kernel(Pa, tau_tilde, m, singular_tol, paper, tau_a, np.empty((na, na)), info)
    return 0


class MinimalNormTorqueController:
    """Position control of a redundantly actuated closed chain by minimal-norm torques.

    Parameters
    ----------
    model : ConstrainedSystem
        Holonomic closed-chain model; ``model.actuated`` (bool mask) unless ``actuated``
        is given.
    chart : Chart
        e.g. :func:`conmech.models.closed_chain.endpoint_chart`.
    Kp, Kv : scalar, (m,) or (m, m)
    reference : ``phi_d(t)``
    actuated : array_like of bool (n,) or sequence of int, optional
        The actuated coordinates, a mask or indices (default ``model.actuated``).
    method : {"pinv", "paper"}
    warn_ratio : float
        Warn (once per crossing) when ``sigma_m(P_a)/sigma_1(P_a)`` falls below this —
        the actuator singularity is reported before it bites.
    singular_tol, on_singular : see :func:`minimal_norm_torque`.
    compiled : bool
        Run a whole sample as one kernel (:func:`min_norm_step`) when the model offers
        ``plant_model()`` and the chart ``chart_kernel()`` (default); False: the same kernels called
        one by one.
    """

    def __init__(self, model: ConstrainedSystem, chart: Chart, Kp, Kv, reference, *, actuated=None,
                 method: Literal["pinv", "paper"] = "pinv", warn_ratio: float = 1e-2, singular_tol: float = 1e-9,
                 on_singular: Literal["raise", "lstsq"] = "raise", compiled: bool = True):
        if not model.is_holonomic:
            raise ValueError("MinimalNormTorqueController needs a holonomic (closed-chain) system")
        require_scleronomic(model, chart, "MinimalNormTorqueController")
        self.model, self.chart = model, chart
        self._act = actuated_indices(actuated if actuated is not None else model.actuated, model.n)
        self.actuated = np.zeros(model.n, dtype=bool)
        self.actuated[self._act] = True
        act = self.actuated
        self.m = chart.m
        check_dimensions(model, chart, "chart")
        _check_min_norm_options(method, on_singular, singular_tol)
        if int(act.sum()) < self.m:
            raise ActuatorSingularityError(f"{int(act.sum())} actuators cannot span T*Q of dimension {self.m}")
        self.Kp, self.Kv = as_gain(Kp, self.m, "Kp"), as_gain(Kv, self.m, "Kv")
        self.reference = as_reference(reference, self.m, "reference")
        check_chart_on_manifold(model, chart, self.reference)
        self.method, self.warn_ratio = method, warn_ratio
        self.singular_tol, self.on_singular = singular_tol, on_singular
        self.period = getattr(chart, "period", None)
        self.law = LawData(model.n, model.k)  # this controller's own workspace
        self.signal_roles = {"position_error": "e"}
        self._per = period_array(self.period, self.m)
        self._fast = self._compiled_step() if compiled else None
        self.reset()

    def _compiled_step(self):
        """:func:`min_norm_step` specialized to the model's and the chart's kernels
        (:func:`~conmech.control.laws.sample_kernel`; None when either has no kernel form)."""
        sk = sample_kernel(self.model, self.chart)
        if sk is None:
            return None
        return min_norm_step.specialize(model_and_chart=sk[0]), sk[1], sk[2]

    def _step_compiled(self, t, q, v, ref):
        """``(tau_a, tau_tilde, e, edot, phi, ratio, residual)`` from one kernel call, or None when it
        reports a problem or an actuator singularity (the per-call path then raises or warns)."""
        kern, mp, cp = self._fast[0], self._mp, self._cp
        n, k, m, na = self.model.n, self.model.k, self.m, self._act.shape[0]
        tau_a, tt, e, ed, phi, info = np.empty(na), np.empty(n), np.empty(m), np.empty(m), np.empty(m), np.empty(3)
        pos, vel, acc = (np.ascontiguousarray(x, dtype=float) for x in (ref.pos, ref.vel, ref.acc))
        st = kern(q, v, mp, cp, pos, vel, acc, self._per, self.Kp, self.Kv, self._act, m, k,
                  float(self.singular_tol), self.method == "paper", self.law.rcond, tau_a, tt, e, ed, phi, info)
        if st != 0 or not info[0] >= self.singular_tol:
            return None
        return tau_a, tt, e, ed, phi, float(info[0]), float(info[2])

    def reset(self):
        self.last: dict[str, Any] = {}
        self._warned = False
        self.min_sigma_ratio = np.inf
        self._model, self._chart = own_views(self.model, self.chart)
        self._mp, self._cp = sample_params(self._fast)

    def __call__(self, t, q, v, measurement=None):
        q = np.ascontiguousarray(q, dtype=float)
        v = np.ascontiguousarray(v, dtype=float)
        ref = self.reference(t)
        fast = None
        if self._fast is not None and q.shape == (self.model.nq,) and v.shape == (self.model.n,):
            fast = self._step_compiled(t, q, v, ref)
        if fast is None:
            cs = self._chart.evaluate(q, v)
            e, edot, a = tracking_errors(cs.phi, cs.phidot, ref, self._per, self.Kp, self.Kv)
            tm = self._model.terms(q, v)
            tau_tilde, _, Pw = self.law.split(tm.M, tm.C + tm.N, tm.A, cs.J, cs.jdot_phidot, a, np.zeros(self.model.k))
            sol = minimal_norm_torque(Pw[:, self.actuated], tau_tilde, self.m, method=self.method,
                                      singular_tol=self.singular_tol, on_singular=self.on_singular)
            tau_a, phi, ratio, residual = sol.tau_a, cs.phi, sol.sigma_ratio, sol.residual
        else:
            tau_a, tau_tilde, e, edot, phi, ratio, residual = fast
        self.min_sigma_ratio = min(self.min_sigma_ratio, ratio)
        if ratio < self.warn_ratio and not self._warned:
            warnings.warn(f"approaching an actuator singularity at t = {t:.4g} s: sigma_m(P_a)/sigma_1(P_a) = "
                          f"{ratio:.3e}", ActuatorSingularityWarning, stacklevel=2)
            self._warned = True
        elif ratio >= self.warn_ratio:
            self._warned = False
        tau = np.zeros(self.model.n)
        tau[self.actuated] = tau_a
        self.last = {"phi": phi, "phi_d": ref.pos, "e": e, "edot": edot, "tau_a": tau_a,
                     "tau_tilde": tau_tilde, "tau_norm": float(norm2(tau_a)),
                     "sigma_ratio": ratio, "residual": residual, "q_d": self._chart.psi(ref.pos)}
        return tau

    def signals(self):
        return self.last

    def loop_control(self, N: int, *, expose_plant_lambda: bool = False):
        """This controller's sample in the compiled closed loop
        (:class:`~conmech.control.interface.LoopControl`: :func:`conmech.control.loop_kernels.min_norm_loop`),
        or None without a compiled sample or in a subclass that overrides the sample (the reason is
        then in ``why_no_loop_control``). The logged ``q_d = psi(phi_d)`` is evaluated after each
        chunk for the samples it ran, in their order (a chart's ``psi`` may start from its last
        solution)."""
        why = None
        if self._fast is None:
            why = "its sample has no compiled form"
        else:
            hook = overridden_hook(self, "_loop_owner", ("__call__", "signals", "reset", "_step_compiled"))
            if hook is not None:
                why = f"{type(self).__name__} overrides {hook}"
        self.why_no_loop_control = why
        return None if why is not None else _MinNormLoop(self, N)

    #: The class whose sample :meth:`loop_control` compiles.
    _loop_owner = True

    def describe(self):
        return {"type": "minimal-norm torque position control (Liu & Li eqs. 36-38)", "Kp": self.Kp.tolist(),
                "Kv": self.Kv.tolist(), "actuated": self.actuated.tolist(), "method": self.method,
                "compiled_sample": self._fast is not None}


class InverseDynamicsFeedforward:
    """Open-loop torques along a reference: :func:`inverse_dynamics` at the desired state.

    At each sample ``q_d = psi(phi_d)``, ``v_d = J phidot_d`` and ``a_d = J phidd_d + Jdot phidot_d``
    (the chart's maps), and ``tau = S tau_a`` with ``tau_a`` the minimal-norm actuator torques that
    produce ``a_d`` (eqs. 36–38 with the gains set to zero and the measured state ignored). On an
    exact model, started on the reference, the plant follows the reference up to the zero-order
    hold; what it drifts by on another plant (MuJoCo) measures the two models' difference.

    Parameters
    ----------
    model : ConstrainedSystem
        The controller's model (holonomic constraints).
    chart : Chart
        ``q = psi(phi)`` of its constraint manifold.
    reference : Reference
        ``phi_d(t)`` with its first two derivatives.
    actuated : array_like of bool (n,) or sequence of int, optional
        The actuated coordinates, a mask or indices (default ``model.actuated``).
    method, singular_tol, on_singular
        As in :func:`minimal_norm_torque`.
    """

    def __init__(self, model: ConstrainedSystem, chart: Chart, reference, *, actuated=None,
                 method: Literal["pinv", "paper"] = "pinv", singular_tol: float = 1e-9,
                 on_singular: Literal["raise", "lstsq"] = "raise"):
        if not model.is_holonomic:
            raise ValueError("InverseDynamicsFeedforward needs a holonomic system")
        require_scleronomic(model, chart, "InverseDynamicsFeedforward")
        check_dimensions(model, chart, "chart")
        self._act = actuated_indices(actuated if actuated is not None else model.actuated, model.n)
        self.actuated = np.zeros(model.n, dtype=bool)
        self.actuated[self._act] = True
        _check_min_norm_options(method, on_singular, singular_tol)
        self.model, self.chart, self.m = model, chart, chart.m
        self.reference = as_reference(reference, self.m, "reference")
        check_chart_on_manifold(model, chart, self.reference)
        self.method, self.singular_tol, self.on_singular = method, singular_tol, on_singular
        self.signal_roles = {"position_error": "e"}
        self.reset()

    def reset(self):
        self.last: dict[str, Any] = {}
        self._model, self._chart = own_views(self.model, self.chart)

    def desired_state(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(q_d, v_d, a_d)`` at ``t`` (:func:`~conmech.control.reference.joint_reference`)."""
        return joint_reference(self._chart, self.reference(t))

    def __call__(self, t, q, v, measurement=None):
        ref = self.reference(t)
        qd, vd, ad = joint_reference(self._chart, ref)
        sol = inverse_dynamics(self._model, qd, vd, ad, actuated=self._act, method=self.method,
                               singular_tol=self.singular_tol, on_singular=self.on_singular)
        phi = self._chart.inverse(np.asarray(q, float))
        self.last = {"phi": phi, "phi_d": np.asarray(ref.pos, float), "e": phi - ref.pos, "tau_a": sol.tau_a,
                     "sigma_ratio": sol.sigma_ratio, "q_d": qd}
        return sol.tau

    def signals(self):
        return self.last

    def describe(self):
        return {"type": "inverse-dynamics feedforward along the reference (Liu & Li eqs. 36-38, no feedback)",
                "actuated": self.actuated.tolist(), "method": self.method}


class _MinNormLoop:
    """:class:`~conmech.control.interface.LoopControl` of :class:`MinimalNormTorqueController`."""

    def __init__(self, ctrl: MinimalNormTorqueController, N: int):
        self.ctrl = ctrl
        self.kernel = min_norm_loop.specialize(min_norm_sample=ctrl._fast[0])
        n, m, na, nq = ctrl.model.n, ctrl.m, ctrl._act.shape[0], ctrl.model.nq
        names = ("phi", "phi_d", "e", "edot", "tau_a", "tau_tilde", "q_d")
        self._sig = tuple(np.empty((N, d)) for d in (m, m, m, m, na, n, nq))
        self._sig1 = tuple(np.empty(N) for _ in range(3))
        self.signals = {**dict(zip(names, self._sig)), **dict(zip(("tau_norm", "sigma_ratio", "residual"),
                                                                  self._sig1))}
        self._scratch = (np.empty(na), np.empty(n), np.empty(m), np.empty(m), np.empty(m), np.empty(3))
        self._warned = np.zeros(1, dtype=np.int64)
        self._i0, self._phi_d = 0, np.zeros((0, m))

    def prepare(self, i0, times, q, v):
        c, L, m = self.ctrl, times.shape[0], self.ctrl.m
        RP, RV, RA = (np.ascontiguousarray(x, dtype=float).reshape(L, m) for x in c.reference.samples(times))
        self._warned[0] = int(c._warned)
        self._i0, self._phi_d = i0, RP
        cargs = (c._mp, c._cp, RP, RV, RA, c._per, c.Kp, c.Kv, c._act, c.m, c.model.k, float(c.singular_tol),
                 c.method == "paper", c.law.rcond, float(c.warn_ratio), self._warned, *self._scratch, self._sig,
                 self._sig1)
        return cargs, 0.0

    def finish(self, done, t_last):
        c = self.ctrl
        c._warned = bool(self._warned[0])
        i0 = self._i0
        if done:
            c.min_sigma_ratio = min(c.min_sigma_ratio, float(self._sig1[1][i0:i0 + done].min()))
            qd = self._sig[6]
            for r in range(done):  # psi of the committed samples, in their order (it may warm-start)
                qd[i0 + r] = c._chart.psi(self._phi_d[r])
