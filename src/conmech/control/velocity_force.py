"""Hybrid velocity/force control for nonholonomic systems (Section III.B, eq. 21).

With ``qdot = J(q) u`` (range J = ker A) the dynamics read
``M J udot + (M Jdot u + C) + N = tau + A^T lam`` and the law is::

    tau = M J (udot_d - K_p (u - u_d)) + (M Jdot u + C) + N + A^T (-lam_d + K_I int(lam - lam_d) dt)

split like the holonomic law into the ``P_w`` part (velocity servo + dynamics compensation)
and the ``(I - P_w)`` part (curvature feed-forward + force servo). The closed loop is
``(udot - udot_d) + K_p (u - u_d) = 0`` and ``(lam - lam_d) + K_I int(lam - lam_d) = 0``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..dynamics.system import ConstrainedSystem
from .hybrid import (
    CompiledSampleMixin,
    ControlStep,
    ForceIntegrator,
    ForceReference,
    Metric,
    as_gain,
    check_dimensions,
    measured_lambda,
)
from .interface import own_views, require_scleronomic, sample_params
from .laws import LawData, hybrid_step, sample_kernel
from .reference import as_reference

__all__ = ["HybridVelocityForceController"]


class HybridVelocityForceController(CompiledSampleMixin):
    """Hybrid velocity/force controller (eq. 21).

    Parameters
    ----------
    model : ConstrainedSystem
    basis : velocity basis with ``jacobian(q)``, ``jdot_u(q, u)``, ``quasi_velocity(q, v, J)``
        (e.g. :class:`conmech.dynamics.velocity_basis.SymbolicVelocityBasis`).
    Kp : scalar, (m,) or (m, m)
        Velocity gain.
    KI : scalar, (k,) or (k, k)
        Force-integral gain.
    reference : Reference
        Its ``pos`` is ``u_d(t)`` and its ``vel`` is ``udot_d(t)``.
    lam_d, f_d : the force reference (one of them), as for the holonomic controller.
    ideal_force_sensor : bool
        Use the plant's own multipliers when the measurement carries them.
    compiled : bool
        Run a whole sample as one kernel (:func:`conmech.control.laws.hybrid_step` with the basis
        in chart-kernel form) when the model offers ``plant_model()``, the basis ``chart_kernel()``
        and ``lam_d`` is given directly (default); False: the same kernels called one by one.
    metric : {"model", "identity", "frozen", "gravity"}, ndarray (n, n) or callable
        The metric ``W`` of ``P_w`` (Remark 3; :class:`conmech.control.hybrid.Metric`), the
        model's inertia by default (eq. 21).
    """

    signal_roles = {"velocity_error": "e_u", "force_reference": "lam_d"}
    #: The class whose sample ``loop_control`` compiles (a subclass overriding it runs per sample).
    _loop_owner = True
    #: The signals of the compiled loop's sample (``edot`` is not one).
    _loop_layout = (("u", "u_d", "e_u", None, "lam_meas", "lam_d", "lam_int", "tau_vel", "tau_force"), True)

    def __init__(self, model: ConstrainedSystem, basis, Kp, KI, reference, *, lam_d=None, f_d=None,
                 ideal_force_sensor: bool = False, compiled: bool = True, metric="model"):
        check_dimensions(model, basis, "velocity basis")
        require_scleronomic(model, None, "HybridVelocityForceController")
        self.model, self.basis = model, basis
        self.Kp = as_gain(Kp, basis.m, "Kp")
        self.KI = as_gain(KI, model.k, "KI", allow_zero=True)
        self.force_loop = ForceIntegrator(self.KI)
        self.reference = as_reference(reference, basis.m, "reference")
        self.force_reference = ForceReference(model.k, model.n, lam_d, f_d)
        self.ideal_force_sensor = ideal_force_sensor
        self.law = LawData(model.n, model.k)  # this controller's own workspace
        self.metric = Metric(metric, model.n)
        self._no_metric = np.zeros((model.n, model.n))
        self._fast = self._compiled_step() if compiled and self.metric.compiled else None
        self.reset()

    def _compiled_step(self):
        """:func:`conmech.control.laws.hybrid_step` over the model's terms and the basis in chart-kernel
        form (``basis.chart_kernel()``: ``phi = phidot = u``), when both have kernels and ``lam_d`` is
        given directly; else None."""
        sk = sample_kernel(self.model, self.basis) if self.force_reference.kind == "lam" else None
        if sk is None:
            return None
        m = self.basis.m
        return hybrid_step.specialize(model_and_chart=sk[0]), sk[1], sk[2], np.zeros(m), np.zeros((m, m))

    def _step_compiled(self, t, q, v, measurement):
        """Eq. 21 in one kernel call (the hybrid step with ``phi_d = phidot_d = u_d``, ``K_v = 0``);
        None when it reports a problem (the per-call path then names it)."""
        kern, _, _, zero_per, zero_gain = self._fast
        mp, cp = self._mp, self._cp
        n, k, m = self.model.n, self.model.k, self.basis.m
        ref = self.reference(t)
        ud = np.ascontiguousarray(ref.pos, dtype=float)
        lam_d = np.ascontiguousarray(self.force_reference(t, None, self.law), dtype=float)
        loop = self.force_loop
        tp, tf, Pw = np.empty(n), np.empty(n), np.empty((n, n))
        e, ed, lam, u, newint = np.empty(m), np.empty(m), np.empty(k), np.empty(m), np.empty(k)
        W, model_metric = self._kernel_metric(q, v)
        st = kern(q, v, mp, cp, ud, ud, np.ascontiguousarray(ref.vel, dtype=float), zero_per, self.Kp, zero_gain,
                  self.KI, loop.integral, np.ascontiguousarray(measurement.force, dtype=float), lam_d,
                  loop.interval(t), self.law.rcond, W, model_metric, tp, tf, Pw, e, ed, lam, u, newint)
        if st != 0:
            return None
        loop.commit(t, newint)
        return ControlStep(tau=tp + tf, tau_position=tp, tau_force=tf, e=e, edot=np.zeros(0), lam_meas=lam,
                           lam_d=lam_d, integral=newint, Pw=Pw, phi=u, phi_d=ref.pos)

    def reset(self):
        self.force_loop.reset()
        self.last: ControlStep | None = None
        self._W_frozen: np.ndarray | None = None
        self._model = own_views(self.model)[0]
        self._mp, self._cp = sample_params(self._fast)
        self.fallbacks = 0
        b = self.basis  # a basis with a warm start (a contact solve) gets its own data
        self._basis = b.with_data(b.create_data(self._model)) if hasattr(b, "create_data") else b

    def step(self, t, q, v, measurement) -> ControlStep:
        q = np.ascontiguousarray(q, dtype=float)
        v = np.ascontiguousarray(v, dtype=float)
        step = self._try_compiled(t, q, v, measurement)
        if step is not None:
            return step
        J = self._basis.jacobian(q)
        u = self._basis.quasi_velocity(q, v, J)
        ref = self.reference(t)
        e = u - ref.pos
        tm = self._model.terms(q, v)
        a = ref.vel - self.Kp @ e
        lam_meas = measured_lambda(measurement, tm.A, self.ideal_force_sensor, self.law)
        lam_d = self.force_reference(t, tm.A, self.law)
        mu = self.force_loop.update(t, lam_meas, lam_d)
        W = self._sample_metric(q, v, tm)
        tau_v, tau_f, Pw = self.law.split(tm.M, tm.C + tm.N, tm.A, J, self._basis.jdot_u(q, u), a, mu, W)
        self.last = ControlStep(tau=tau_v + tau_f, tau_position=tau_v, tau_force=tau_f, e=e, edot=np.zeros(0),
                                lam_meas=lam_meas, lam_d=lam_d, integral=self.force_loop.integral, Pw=Pw,
                                phi=u, phi_d=ref.pos)
        return self.last

    def __call__(self, t, q, v, measurement):
        return self.step(t, q, v, measurement).tau

    def signals(self) -> dict[str, np.ndarray]:
        s = self.last
        return {"u": s.phi, "u_d": s.phi_d, "e_u": s.e, "lam_meas": s.lam_meas, "lam_d": s.lam_d,
                "lam_int": s.integral, "tau_vel": s.tau_position, "tau_force": s.tau_force}

    def describe(self) -> dict[str, Any]:
        return {"type": "geometric hybrid velocity/force (Liu & Li eq. 21)", "Kp": self.Kp.tolist(),
                "KI": self.KI.tolist(), "force_reference": self.force_reference.kind,
                "metric": self.metric.describe()}
