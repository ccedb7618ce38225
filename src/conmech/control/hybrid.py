"""The unified hybrid position/force controller for holonomic systems (eqs. 18–20).

With a chart ``q = psi(phi)`` (``J = dpsi/dphi``), ``e = phi - phi_d``::

    tau = M J (phidd_d - K_v edot - K_p e) + C1 + N + A^T (-lam_d + K_I int(lam - lam_d) dt)
    C1  = M Jdot phidot + C(q, v)

split into the part in ``T*Q`` and the part in ``T*Q⊥`` (``P_w M J = M J``)::

    tau_position = M J (phidd_d - K_v edot - K_p e) + P_w (C1 + N)       (P_w-part)
    tau_force    = (I - P_w)(C1 + N) + A^T (-lam_d + K_I int(lam - lam_d)) ((I - P_w)-part)

``(I - P_w) C1 = M S(v, v)`` is the curvature feed-forward. ``lam`` is the *measured*
multiplier ``(A A^T)^{-1} A f`` of the sensed constraint force f. The closed loop
(eq. 22) is ``edd + K_v edot + K_p e = 0`` and ``(lam - lam_d) + K_I int(lam - lam_d) = 0``.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

from ..compile import overridden_hook
from ..dynamics.chart import Chart
from ..dynamics.system import ConstrainedSystem
from ..errors import ShapeError
from .interface import Measurement, check_chart_on_manifold, own_views, sample_params
from .laws import LawData, hybrid_step, integral_step, sample_kernel, tracking_accel, wrap_periodic
from .loop_kernels import hybrid_loop
from .reference import Reference, as_reference

__all__ = ["ControlStep", "HybridPositionForceController", "ForceIntegrator", "ForceReference", "as_gain",
           "wrap_error", "measured_lambda", "tracking_errors", "CompiledSampleMixin", "check_dimensions", "Metric",
           "METRICS", "gravity_blind_metric"]


def as_gain(K, dim: int, name: str, *, allow_zero: bool = False) -> np.ndarray:
    """A gain matrix (dim, dim) from a scalar, a vector (diagonal) or a matrix, checked symmetric
    positive definite (positive semi-definite with ``allow_zero``, e.g. an integral gain that may
    be switched off): the closed loops of eqs. 22 are stable only for such gains.

    Raises
    ------
    ShapeError
        For a wrong shape.
    ValueError
        For a non-finite, non-symmetric or indefinite gain (the message gives its eigenvalues).
    """
    K = np.asarray(K, float)
    if K.ndim == 0:
        K = K * np.eye(dim)
    elif K.ndim == 1:
        if K.shape[0] != dim:
            raise ShapeError(f"{name} diagonal must have {dim} entries, got {K.shape[0]}")
        K = np.diag(K)
    if K.shape != (dim, dim):
        raise ShapeError(f"{name} must be a scalar, ({dim},) or ({dim}, {dim}); got {K.shape}")
    if not np.all(np.isfinite(K)):
        raise ValueError(f"{name} must be finite, got {K}")
    if np.abs(K - K.T).max(initial=0.0) > 1e-12 * np.abs(K).max(initial=0.0):
        raise ValueError(f"{name} must be symmetric, got {K.tolist()}")
    ev = np.linalg.eigvalsh(K) if dim else np.zeros(0)
    if ev.size and (ev.min() < 0 or (not allow_zero and ev.min() <= 0)):
        kind = "positive semi-definite" if allow_zero else "positive definite"
        raise ValueError(f"{name} must be symmetric {kind} (its eigenvalues are {np.round(ev, 6).tolist()}); the "
                         f"error dynamics of eq. 22 are unstable otherwise")
    return K


def check_dimensions(model, coords, what: str) -> None:
    """Raise :class:`ShapeError` unless a chart or velocity basis fits the model: ``n`` coordinates,
    ``m = n - k`` chart (or quasi-velocity) coordinates and configurations of size ``nq``."""
    nq = getattr(coords, "nq", coords.n)
    if coords.n != model.n or coords.m != model.n - model.k or nq != model.nq:
        raise ShapeError(f"{what} dimensions (n={coords.n}, m={coords.m}, nq={nq}) do not match the system "
                         f"(n={model.n}, m={model.n - model.k}, nq={model.nq})")


#: The named metrics of the controllers' ``metric=`` (Remark 3).
METRICS = ("model", "identity", "frozen", "gravity")


class Metric:
    """The metric ``W`` of a hybrid controller's projections (Remark 3; see
    :mod:`conmech.control.laws` for the closed loop it gives).

    Parameters
    ----------
    spec : {"model", "identity", "frozen", "gravity"}, ndarray (n, n) or callable
        ``"model"`` (default): the controller model's inertia ``M(q)`` at every sample — the law of
        eqs. 20/21 itself. ``"identity"``: the Euclidean metric of the joint coordinates.
        ``"frozen"``: ``M(q)`` at the first sample after ``reset()``, then constant.
        ``"gravity"``: the metric of :func:`gravity_blind_metric` at every sample, whose ``P_w``
        puts the model's gravity torque wholly in ``T*Q``, so that an error of the gravity model
        does not reach the force loop (per-call path). An array: a constant symmetric
        positive-definite ``W``. A callable ``W(q) -> (n, n)``: evaluated at every sample (the
        controller then takes its per-call path).
    n : int
        The model's coordinates.

    Raises
    ------
    ShapeError, NotSPDError, ValueError
        A wrong shape, a matrix that is not symmetric positive definite, or an unknown name.
    """

    def __init__(self, spec, n: int):
        from ..linalg import as_square, cholesky_spd

        self.n = n
        self.constant: np.ndarray | None = None
        self.function = None
        if spec is None or isinstance(spec, str):
            kind = "model" if spec is None else spec
            if kind not in METRICS:
                raise ValueError(f"metric = {spec!r} is not one of {', '.join(METRICS)} (or pass an (n, n) symmetric "
                                 f"positive-definite array or a function W(q))")
            if kind == "identity":
                self.constant = np.eye(n)
        elif callable(spec):
            kind, self.function = "function", spec
        else:
            W = as_square(spec, "metric")
            if W.shape != (n, n):
                raise ShapeError(f"metric must be ({n}, {n}) for this model, got {W.shape}")
            cholesky_spd(W, "metric")
            kind, self.constant = "constant", np.array(W, dtype=float)  # the controller's own copy
        self.kind = kind

    @property
    def compiled(self) -> bool:
        """Whether the compiled sample can take this metric (all but a function of ``q``)."""
        return self.kind not in ("function", "gravity")

    def at(self, q: np.ndarray, M: np.ndarray, frozen: np.ndarray | None, terms=None) -> np.ndarray:
        """``W`` at a sample: the model's ``M``, the frozen one, the constant, the gravity-blind
        metric of the model's ``terms`` (M, N, A at ``q``) or ``W(q)`` (validated: a function's
        value is checked at every call)."""
        from ..linalg import as_square, cholesky_spd

        if self.kind == "model":
            return M
        if self.kind == "gravity":
            return gravity_blind_metric(terms.M, terms.N, terms.A)
        if self.kind == "frozen":
            return M if frozen is None else frozen
        if self.constant is not None:
            return self.constant
        W = as_square(self.function(q), "metric(q)")
        if W.shape != (self.n, self.n):
            raise ShapeError(f"metric(q) must return ({self.n}, {self.n}), got {W.shape}")
        cholesky_spd(W, "metric(q)")
        return W

    def describe(self):
        """A JSON-ready description."""
        return self.constant.tolist() if self.kind == "constant" else self.kind


def gravity_blind_metric(M: np.ndarray, N: np.ndarray, A: np.ndarray, *, tol: float = 1e-9,
                         max_tilt: float = 10.0) -> np.ndarray:
    """A metric ``W`` (n, n) SPD whose force projection leaves a gravity torque ``N`` wholly in
    ``T*Q`` (``(I - P_w) N = 0``), the one closest to ``M`` in the sense below.

    With ``W`` in the law of :mod:`conmech.control.laws`, the force error of a model whose bias
    is off by ``delta`` is the ``W``-normal coordinate ``(A D)^-1 D^T (M J phidd - delta)`` of
    ``D = W^-1 A^T``; a mass error makes ``delta`` mostly ``(s - 1) N``. This metric takes
    ``D = M^-1 (A^T - P_w N alpha^T)`` with ``P_w`` of ``M`` and ``alpha = A M^-1 N /
    (N^T M^-1 P_w N)`` (k,), so ``D^T N = 0`` while ``A D = A M^-1 A^T``; the tilt
    ``M^-1 P_w N alpha^T`` is the least in the norm of ``M`` on ``ker A`` (so the motion's
    coupling into the force, ``D^T M J phidd``, is the least that cancels gravity). Then::

        W = A^T (A D)^-1 A + B^T M B,      B = I - D (A D)^-1 A

    (``W D = A^T``; SPD since ``A x = 0`` and ``B x = 0`` give ``x = 0``). The tilt grows like
    ``1 / |P_w N|`` as gravity turns normal to the constraint, and ``W`` then becomes ill-conditioned;
    it is capped at ``|tilt| <= max_tilt |M^-1 A^T|`` (Frobenius norms; gravity is then only partly
    hidden from the force loop). Where gravity has no tangential part to trade
    (``N^T M^-1 P_w N <= tol |N|^2 / |M|``) or there is no gravity, ``W = M``.

    Parameters
    ----------
    M : ndarray (n, n)
        The model's inertia (SPD).
    N : ndarray (n,)
        The model's gravity torque.
    A : ndarray (k, n)
        Constraint rows (full row rank).
    tol, max_tilt : float
        See above.

    Returns
    -------
    ndarray (n, n)

    Raises
    ------
    NotSPDError
        If ``M`` is not symmetric positive definite.
    """
    from ..linalg import cho_solve, cholesky_spd

    L = cholesky_spd(M, "M")
    MiAt = cho_solve(L, A.T)
    MiN = cho_solve(L, N)
    S = A @ MiAt  # A M^-1 A^T (k, k) SPD
    ANt = A @ MiN  # A M^-1 N (k,)
    t = MiN - MiAt @ np.linalg.solve(S, ANt)  # M^-1 P_w N (P_w N = N - A^T S^-1 A M^-1 N)
    denom = float(N @ t)
    scale = float(np.abs(M).max()) or 1.0
    if not denom > tol * float(N @ N) / scale:
        return np.array(M, dtype=float)
    tilt = np.outer(t, ANt / denom)  # (n, k)
    size, cap = float(np.linalg.norm(tilt)), max_tilt * float(np.linalg.norm(MiAt))
    if size > cap:
        tilt *= cap / size
    D = MiAt - tilt
    AD = A @ D  # = S
    B = np.eye(M.shape[0]) - D @ np.linalg.solve(AD, A)
    W = A.T @ np.linalg.solve(AD, A) + B.T @ M @ B
    return 0.5 * (W + W.T)


def _write_time(params: np.ndarray, slot: int, t: float) -> None:
    """Write the time ``t`` into ``slot`` of a kernel's parameter array (nothing when ``slot < 0``:
    it does not depend on time). In place: the arrays are the controller's own copies, where the
    warm-form kernels also keep their solves' last solutions."""
    if slot >= 0:
        params[slot] = t


def period_array(period, m: int) -> np.ndarray:
    """A chart's ``period`` (None, or per coordinate a period or None) as an (m,) array, 0 where
    the coordinate is not periodic."""
    if period is None:
        return np.zeros(m)
    return np.array([p or 0.0 for p in period], dtype=float)


def wrap_error(e: np.ndarray, period) -> np.ndarray:
    """Wrap chart-coordinate errors of periodic coordinates into ``[-period/2, period/2)``
    (:func:`conmech.control.laws.wrap_periodic`)."""
    if period is None:
        return e
    out = np.array(e, dtype=float)
    wrap_periodic(out, period_array(period, out.shape[0]))
    return out


def tracking_errors(phi, phidot, ref, per, Kp, Kv) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(e, edot, a)`` (m,) of the chart-space servo at one sample
    (:func:`conmech.control.laws.tracking_accel`): ``e = phi - phi_d`` wrapped on periodic
    coordinates (``per`` (m,), 0 where not periodic), ``a = phidd_d - K_v edot - K_p e``."""
    m = per.shape[0]
    e, ed, a = np.empty(m), np.empty(m), np.empty(m)
    c = np.ascontiguousarray
    tracking_accel(c(phi, dtype=float), c(phidot, dtype=float), c(ref.pos, dtype=float), c(ref.vel, dtype=float),
                   c(ref.acc, dtype=float), per, Kp, Kv, e, ed, a)
    return e, ed, a


class ControlStep(NamedTuple):
    """One evaluation of a hybrid controller (immutable; a NamedTuple because it is created
    at every control sample).

    Attributes
    ----------
    tau : ndarray (n,)
        The command, ``tau_position + tau_force``.
    tau_position : ndarray (n,)
        The ``P_w`` part (position servo + dynamics compensation in ``T*Q``).
    tau_force : ndarray (n,)
        The ``(I - P_w)`` part (curvature feed-forward + force servo, in ``range A^T``).
    e, edot : ndarray (m,)
        Position (or velocity) error and its rate.
    lam_meas, lam_d : ndarray (k,)
        Measured and desired multipliers.
    integral : ndarray (k,)
        ``int (lam - lam_d) dt`` after this step.
    Pw : ndarray (n, n)
        The force projection used.
    """

    tau: np.ndarray
    tau_position: np.ndarray
    tau_force: np.ndarray
    e: np.ndarray
    edot: np.ndarray
    lam_meas: np.ndarray
    lam_d: np.ndarray
    integral: np.ndarray
    Pw: np.ndarray
    phi: np.ndarray
    phi_d: np.ndarray


class ForceReference:
    """``lam_d(t)`` given either directly or as a desired constraint force ``f_d(t)``.

    Parameters
    ----------
    k, n : int
        Constraint rows and coordinates.
    lam_d : callable or array (k,), optional
        Desired multipliers ``lam_d(t)``.
    f_d : callable or array (n,), optional
        Desired constraint force, converted at each sample by ``lam_d = (A A^T)^{-1} A f_d``.

    Call it as ``lam_d = ref(t, A, law)`` with ``A`` (k, n) and the controller's
    :class:`~conmech.control.laws.LawData`.
    """

    def __init__(self, k: int, n: int, lam_d=None, f_d=None):
        if (lam_d is None) == (f_d is None):
            raise ValueError("give exactly one of lam_d= (multipliers) or f_d= (a desired constraint force)")
        self.k, self.n = k, n
        src = lam_d if lam_d is not None else f_d
        self.kind = "lam" if lam_d is not None else "force"
        dim = k if self.kind == "lam" else n
        self._const = None if callable(src) else np.atleast_1d(np.asarray(src, float))
        self._call = src if callable(src) else (lambda t, c=self._const: c)
        val = np.atleast_1d(np.asarray(self._call(0.0), float))
        if val.shape != (dim,):
            raise ShapeError(f"{'lam_d' if self.kind == 'lam' else 'f_d'}(t) must have shape ({dim},), got {val.shape}")

    def samples(self, times) -> np.ndarray:
        """``lam_d`` at several times (L,): (L, k), equal to the calls at each time (``lam_d`` given
        directly only)."""
        times = np.asarray(times, float)
        if self._const is not None:
            return np.tile(self._const, (times.shape[0], 1))
        if hasattr(self._call, "samples"):
            return np.asarray(self._call.samples(times), dtype=float).reshape(times.shape[0], self.k)
        return np.array([np.atleast_1d(np.asarray(self._call(float(t)), float)) for t in times]).reshape(
            times.shape[0], self.k)

    def __call__(self, t: float, A: np.ndarray, law: LawData) -> np.ndarray:
        if self._const is not None and self.kind == "lam":
            return self._const.copy()
        val = np.atleast_1d(np.asarray(self._call(t), float))
        if self.kind == "lam":
            return val
        return law.force_coordinates(A, val)


class ForceIntegrator:
    """The force-integral state ``int (lam - lam_d) dt`` (rectangle rule over sample intervals)
    and the force command ``mu = -lam_d + K_I int (lam - lam_d) dt``."""

    def __init__(self, KI: np.ndarray):
        self.KI = KI
        self.reset()

    def reset(self) -> None:
        self.integral = np.zeros(self.KI.shape[0])
        self._t_last: float | None = None

    def interval(self, t: float) -> float:
        """The rectangle's width at sample ``t`` (0 at the first sample)."""
        return 0.0 if self._t_last is None else t - self._t_last

    def commit(self, t: float, integral: np.ndarray) -> None:
        """Store the integral after the sample at ``t``."""
        self.integral, self._t_last = integral, t

    def update(self, t: float, lam_meas: np.ndarray, lam_d: np.ndarray) -> np.ndarray:
        """Advance the integral to sample ``t`` (:func:`conmech.control.laws.integral_step`) and
        return ``mu``."""
        k = self.KI.shape[0]
        newint, mu = np.empty(k), np.empty(k)
        integral_step(self.integral, np.ascontiguousarray(lam_meas, dtype=float),
                      np.ascontiguousarray(lam_d, dtype=float), self.interval(t), self.KI, newint, mu)
        self.commit(t, newint)
        return mu


def measured_lambda(measurement: Measurement, A: np.ndarray, ideal: bool, law: LawData) -> np.ndarray:
    """``lam = (A A^T)^{-1} A f`` of the sensed force, or the plant's own multipliers when an
    ideal sensor was asked for and the measurement carries them."""
    if ideal and measurement.lam_plant is not None:
        return measurement.lam_plant
    f = np.asarray(measurement.force, dtype=float)
    if f.shape != (A.shape[1],):
        raise ShapeError(f"measurement.force must be the sensed generalized constraint force, shape ({A.shape[1]},), "
                         f"got shape {f.shape} (multipliers go in lam_plant, with an ideal sensor)")
    return law.force_coordinates(A, f)


class CompiledSampleMixin:
    """Base of the hybrid controllers: their one-kernel sample (built in ``__init__`` as ``_fast``,
    run by ``_step_compiled``) is tried first, where it applies.

    Attributes
    ----------
    fallbacks : int
        Samples since the last ``reset()`` whose compiled kernel reported a problem (a chart or
        contact solve that failed, a singular chart) and that ran on the per-call path instead, which
        names the problem when it persists.
    """

    fallbacks = 0

    @property
    def compiled_sample(self) -> bool:
        """Whether a sample can run as one compiled kernel (the model offers a compiled tree or
        model kernel, the chart a kernel, ``lam_d`` is given directly and the metric is not a
        function of ``q`` or the gravity-blind one); False: the per-call path of the same kernels."""
        return self._fast is not None

    def _try_compiled(self, t, q, v, measurement):
        """The compiled sample, or None (no kernel, other shapes, ideal-sensor multipliers to use, or
        a problem the per-call path names)."""
        if self._fast is None or q.shape != (self.model.nq,) or v.shape != (self.model.n,) or (
                self.ideal_force_sensor and measurement.lam_plant is not None) or (
                np.shape(measurement.force) != (self.model.n,)):
            return None  # the per-call path names a wrong shape
        step = self._step_compiled(t, q, v, measurement)
        if step is not None:
            self.last = step
        else:
            self.fallbacks += 1
        return step

    #: Methods whose override in a subclass keeps the controller off the compiled closed loop.
    _loop_hooks = ("step", "__call__", "signals", "reset", "_step_compiled", "_try_compiled")

    def loop_control(self, N: int, *, expose_plant_lambda: bool = False):
        """This controller's sample in the compiled closed loop
        (:class:`~conmech.control.interface.LoopControl`), or None where it is not available (no
        compiled sample, multipliers from an ideal sensor, a subclass overriding the sample); the
        reason is then in ``why_no_loop_control``.

        Parameters
        ----------
        N : int
            Samples of the run (the signals' rows).
        expose_plant_lambda : bool
            Whether the sensor hands over the plant's multipliers.
        """
        why = None
        if self._fast is None:
            why = "its sample has no compiled form (see compiled_sample)"
        elif self.ideal_force_sensor and expose_plant_lambda:
            why = "it reads the plant's multipliers (ideal_force_sensor with an ideal sensor)"
        elif type(self.force_loop) is not ForceIntegrator:
            why = f"its force integrator is a {type(self.force_loop).__name__}, not the compiled rectangle rule"
        else:
            hook = overridden_hook(self, "_loop_owner", self._loop_hooks)
            if hook is not None:
                why = f"{type(self).__name__} overrides {hook}"
        self.why_no_loop_control = why
        return None if why is not None else _SampleLoop(self, N, *self._loop_layout)

    def _kernel_metric(self, q, v) -> tuple[np.ndarray, bool]:
        """``(W, model_metric)`` for the compiled sample (``model_metric``: use the model's ``M``)."""
        mt = self.metric
        if mt.kind == "model":
            return self._no_metric, True
        if mt.kind == "frozen" and self._W_frozen is None:
            self._W_frozen = np.array(self._model.terms(q, v).M, dtype=float)  # a copy: never a view of a workspace
        return (self._W_frozen if mt.kind == "frozen" else mt.constant), False

    def _sample_metric(self, q, v, terms, model=None) -> np.ndarray:
        """``W`` for the per-call path from the model's ``terms`` at ``(q, v)`` (freezing ``M`` at
        the first sample for ``"frozen"``; the gravity-blind metric reads ``N``)."""
        if self.metric.kind == "frozen" and self._W_frozen is None:
            self._W_frozen = np.array(terms.M, dtype=float)
        if self.metric.kind == "gravity" and not hasattr(terms, "N"):
            terms = (model or self._model).terms(q, v)
        return self.metric.at(q, terms.M, self._W_frozen, terms)


class HybridPositionForceController(CompiledSampleMixin):
    """Unified hybrid position/force controller (eqs. 18–20) for a holonomic system.

    Parameters
    ----------
    model : ConstrainedSystem
        The controller's model (may differ from the plant).
    chart : Chart
        Local coordinates of Q with an inverse map ``phi(q)``.
    Kp, Kv : scalar, (m,) or (m, m)
        Position and velocity gains.
    KI : scalar, (k,) or (k, k)
        Force-integral gain.
    reference : Reference or callable or array
        ``phi_d(t)`` with its derivatives (see :mod:`conmech.control.reference`).
    lam_d : callable or array (k,), optional
        Desired multipliers ``lam_d(t)``.
    f_d : callable or array (n,), optional
        Desired constraint force, converted by ``lam_d = (A A^T)^{-1} A f_d``.
    ideal_force_sensor : bool
        Use the plant's internal multipliers when the measurement carries them (an
        ideal sensor); by default the sensed force is always projected.
    compiled : bool
        Run a whole sample as one kernel (:func:`conmech.control.laws.hybrid_step`) when the
        model offers ``plant_model()``, the chart ``chart_kernel()`` and ``lam_d`` is given
        (default); False: the same kernels called one by one.
    metric : {"model", "identity", "frozen", "gravity"}, ndarray (n, n) or callable
        The metric ``W`` of the projection ``P_w`` (Remark 3, :class:`Metric`): the model's
        inertia by default (eq. 20). With another ``W`` the position error still follows eq. 22
        on an exact model, and the force error is driven by
        ``y_W = (A W^-1 A^T)^-1 A W^-1 M J a`` (see :mod:`conmech.control.laws`).

    Notes
    -----
    Moving (rheonomic) constraints, Remark 2: with a model ``H(q, t) = 0`` and a chart
    ``q = psi(phi, t)`` (``SymbolicSystem(time=)``, ``SymbolicChart(time=)``) the law is the same,
    with both taken at the sample's time and the chart's ``Jdot phidot`` holding the time terms
    ``2 J_t phidot + psi_tt``; the closed loop is still eq. 22.

    Call it as ``tau = controller(t, q, v, measurement)``; :meth:`step` returns the full
    :class:`ControlStep`. The force integral is the controller's state
    (:meth:`reset`); it integrates the measured error by the rectangle rule over the
    sample interval.

    Examples
    --------
    Example 2 of the paper: the Cartesian robot on the ellipse ``x^2 + 4 y^2 = 1``, its end
    point driven along ``x_d(t)`` while pressing with ``lambda_d = 2``; the position error obeys
    eq. 22 and the force converges.

    >>> import numpy as np, conmech as cm
    >>> from conmech.models import ellipse_robot, ellipse_x_chart
    >>> robot, chart = ellipse_robot(), ellipse_x_chart()
    >>> ref = cm.control.reference.FunctionReference(lambda t: np.array([0.3 + 0.1 * np.sin(t)]),
    ...                                              lambda t: np.array([0.1 * np.cos(t)]),
    ...                                              lambda t: np.array([-0.1 * np.sin(t)]))
    >>> ctrl = cm.HybridPositionForceController(robot, chart, 3.0, 2 * np.sqrt(3), 1.0, ref, lam_d=[2.0])
    >>> q0 = chart.psi(np.array([0.5]))
    >>> res = cm.simulate(robot, ctrl, q0, np.zeros(2), 10.0)
    >>> m = res.metrics()
    >>> bool(m["position_error_final"] < 1e-3), bool(m["force_error_final"] < 1e-2)
    (True, True)
    """

    #: Signals with a meaning for the metrics (:data:`conmech.control.interface.SIGNAL_ROLES`).
    signal_roles = {"position_error": "e", "force_reference": "lam_d"}
    #: The class whose sample :meth:`loop_control` compiles (a subclass overriding it runs per sample).
    _loop_owner = True
    #: The signals of the compiled loop's sample (see :class:`_SampleLoop`).
    _loop_layout = (("phi", "phi_d", "e", "edot", "lam_meas", "lam_d", "lam_int", "tau_pos", "tau_force"), False)

    def __init__(
        self,
        model: ConstrainedSystem,
        chart: Chart,
        Kp,
        Kv,
        KI,
        reference,
        *,
        lam_d=None,
        f_d=None,
        ideal_force_sensor: bool = False,
        compiled: bool = True,
        metric="model",
    ):
        if not model.is_holonomic:
            raise ValueError(f"{type(self).__name__} needs a holonomic system; this one is "
                             f"{model.constraint_kind} — use the velocity/force controller")
        check_dimensions(model, chart, "chart")
        self.model, self.chart = model, chart
        m, k = chart.m, model.k
        self.Kp = as_gain(Kp, m, "Kp")
        self.Kv = as_gain(Kv, m, "Kv")
        self.KI = as_gain(KI, k, "KI", allow_zero=True)
        self.force_loop = ForceIntegrator(self.KI)
        self.reference: Reference = as_reference(reference, m, "reference")
        check_chart_on_manifold(model, chart, self.reference)
        self.force_reference = ForceReference(k, model.n, lam_d, f_d)
        self.ideal_force_sensor = ideal_force_sensor
        self.period = getattr(chart, "period", None)
        self.law = LawData(model.n, k)  # this controller's own workspace
        self._per = period_array(self.period, m)
        self.metric = Metric(metric, model.n)
        self._no_metric = np.zeros((model.n, model.n))
        # moving constraints (Remark 2): the model and chart at each sample's time
        self.rheonomic = bool(model.is_rheonomic or chart.is_rheonomic)
        pm = model.plant_model()
        self._time_slots = (pm.time_slot if pm is not None else -1, chart.kernel_time_slot)
        self._fast = self._compiled_step() if compiled and self.metric.compiled else None
        self.reset()

    def _compiled_step(self):
        """:func:`conmech.control.laws.hybrid_step` specialized to the model's terms kernel and the
        chart's kernel (or one kernel of both), when both offer one and ``lam_d`` is given directly; else None."""
        sk = sample_kernel(self.model, self.chart) if self.force_reference.kind == "lam" else None
        if sk is None:
            return None
        return hybrid_step.specialize(model_and_chart=sk[0]), sk[1], sk[2]

    def _step_compiled(self, t, q, v, measurement):
        """The whole sample in one kernel call; None (nothing changed) when it reports a problem,
        so that the per-call path raises the descriptive error."""
        kern, mp, cp = self._fast[0], self._mp, self._cp
        if self.rheonomic:
            _write_time(mp, self._time_slots[0], t)
            _write_time(cp, self._time_slots[1], t)
        n, k, m = self.model.n, self.model.k, self.chart.m
        ref = self.reference(t)
        lam_d = np.ascontiguousarray(self.force_reference(t, None, self.law), dtype=float)
        loop = self.force_loop
        tp, tf, Pw = np.empty(n), np.empty(n), np.empty((n, n))
        e, ed, lam, phi, newint = np.empty(m), np.empty(m), np.empty(k), np.empty(m), np.empty(k)
        W, model_metric = self._kernel_metric(q, v)
        st = kern(q, v, mp, cp, np.ascontiguousarray(ref.pos, dtype=float), np.ascontiguousarray(ref.vel, dtype=float),
                  np.ascontiguousarray(ref.acc, dtype=float), self._per, self.Kp, self.Kv, self.KI, loop.integral,
                  np.ascontiguousarray(measurement.force, dtype=float), lam_d, loop.interval(t), self.law.rcond,
                  W, model_metric, tp, tf, Pw, e, ed, lam, phi, newint)
        if st != 0:
            return None
        loop.commit(t, newint)
        return ControlStep(tau=tp + tf, tau_position=tp, tau_force=tf, e=e, edot=ed, lam_meas=lam, lam_d=lam_d,
                           integral=newint, Pw=Pw, phi=phi, phi_d=ref.pos)

    def reset(self) -> None:
        """Zero the force integral, forget the last sample time (and a frozen metric), and start on
        fresh data objects of the model and chart (:func:`conmech.control.interface.own_views`)."""
        self.force_loop.reset()
        self.last: ControlStep | None = None
        self._W_frozen: np.ndarray | None = None
        self._model, self._chart = own_views(self.model, self.chart)
        self._mp, self._cp = sample_params(self._fast)
        self.fallbacks = 0

    @property
    def integral(self) -> np.ndarray:
        """The force integral ``int (lam - lam_d) dt``."""
        return self.force_loop.integral

    def step(self, t: float, q, v, measurement: Measurement) -> ControlStep:
        """Evaluate the control law at a sample (see the class notes)."""
        q = np.ascontiguousarray(q, dtype=float)
        v = np.ascontiguousarray(v, dtype=float)
        step = self._try_compiled(t, q, v, measurement)
        if step is not None:
            return step
        chart, model = self._chart, self._model
        if self.rheonomic:
            chart, model = chart.at_time(t), model.at_time(t)
        cs = chart.evaluate(q, v)
        phi = cs.phi
        ref = self.reference(t)
        e, edot, a = tracking_errors(phi, cs.phidot, ref, self._per, self.Kp, self.Kv)
        tm = model.dynamics_terms(q, v)  # C and N enter the law only as h = C + N
        J = cs.J
        lam_meas = measured_lambda(measurement, tm.A, self.ideal_force_sensor, self.law)
        lam_d = self.force_reference(t, tm.A, self.law)
        mu = self.force_loop.update(t, lam_meas, lam_d)
        W = self._sample_metric(q, v, tm, model)
        tau_position, tau_force, Pw = self.law.split(tm.M, tm.h, tm.A, J, cs.jdot_phidot, a, mu, W)
        step = ControlStep(tau=tau_position + tau_force, tau_position=tau_position, tau_force=tau_force,
                           e=e, edot=edot, lam_meas=lam_meas, lam_d=lam_d, integral=self.integral,
                           Pw=Pw, phi=phi, phi_d=ref.pos)
        self.last = step
        return step

    def __call__(self, t, q, v, measurement):
        return self.step(t, q, v, measurement).tau

    def signals(self) -> dict[str, np.ndarray]:
        """Signals logged by the simulator after each step."""
        s = self.last
        return {"phi": s.phi, "phi_d": s.phi_d, "e": s.e, "edot": s.edot, "lam_meas": s.lam_meas,
                "lam_d": s.lam_d, "lam_int": s.integral, "tau_pos": s.tau_position, "tau_force": s.tau_force}

    def describe(self) -> dict[str, Any]:
        """Gains and settings (for metrics)."""
        return {"type": "geometric hybrid position/force (Liu & Li eqs. 18-20)",
                "Kp": self.Kp.tolist(), "Kv": self.Kv.tolist(), "KI": self.KI.tolist(),
                "force_reference": self.force_reference.kind, "metric": self.metric.describe()}


class _SampleLoop:
    """:class:`~conmech.control.interface.LoopControl` of the hybrid controllers: their compiled
    sample (:func:`conmech.control.laws.hybrid_step`) in :func:`conmech.control.loop_kernels.hybrid_loop`.

    Parameters
    ----------
    ctrl : HybridPositionForceController or HybridVelocityForceController
    N : int
        Samples of the run.
    names : tuple of 9 str or None
        The signal names of ``phi, phi_d, e, edot, lam_meas, lam_d, lam_int, tau_P, tau_F`` in the
        controller's ``signals()`` (None: not a signal of this controller).
    velocity : bool
        Eq. 21: the reference's position is ``u_d`` (``phi_d = phidot_d = u_d``, ``phidd_d = udot_d``),
        no velocity gain and no periodic coordinates (the velocity controller's own call of the kernel).
    """

    def __init__(self, ctrl, N: int, names, velocity: bool):
        self.ctrl, self.velocity = ctrl, velocity
        self.kernel = hybrid_loop.specialize(hybrid_law_sample=ctrl._fast[0])
        n, k, m = ctrl.model.n, ctrl.model.k, ctrl.Kp.shape[0]
        dims = (m, m, m, m, k, k, k, n, n)
        arrays = tuple(np.empty((N, d)) for d in dims)
        self.signals = {name: a for name, a in zip(names, arrays) if name is not None}
        self._sig = arrays
        self._scratch = (np.empty(n), np.empty(n), np.empty((n, n)), np.empty(m), np.empty(m), np.empty(k),
                         np.empty(m), np.empty(k))
        self.integral = np.zeros(k)
        self._m = m

    def prepare(self, i0, times, q, v):
        c, L, m = self.ctrl, times.shape[0], self._m
        RP, RV, RA = (np.ascontiguousarray(x, dtype=float).reshape(L, m) for x in c.reference.samples(times))
        LD = np.ascontiguousarray(c.force_reference.samples(times))
        W, model_metric = c._kernel_metric(q, v)
        if self.velocity:
            _, _, _, per, Kv = c._fast
            RP, RV, RA, slots = RP, RP, RV, (-1, -1)
        else:
            per, Kv = c._per, c.Kv
            slots = c._time_slots if c.rheonomic else (-1, -1)
        self.integral = np.array(c.force_loop.integral, dtype=float)
        cargs = (c._mp, c._cp, slots[0], slots[1], RP, RV, RA, LD, per, c.Kp, Kv, c.KI, self.integral,
                 c.law.rcond, W, model_metric, *self._scratch, self._sig)
        return cargs, c.force_loop.interval(float(times[0]))

    def finish(self, done, t_last):
        if done:
            self.ctrl.force_loop.commit(t_last, self.integral.copy())
