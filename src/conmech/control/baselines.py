"""Baseline controllers for comparison runs (Section I: Raibert–Craig and computed torque).

- :class:`ComputedTorqueController` — joint-space computed-torque tracking of
  ``q_d = psi(phi_d)`` with no force loop (the constraint force is whatever results).
- :class:`RaibertCraigController` — classical hybrid control: motion and force are split
  by the *Euclidean* selection ``S = I - A^T (A A^T)^{-1} A`` (orthogonal projector onto
  ``ker A`` under the identity inner product of R^n)::

      tau = S M qdd_cmd + C + N + A^T (-lam_d + K_I int(lam - lam_d) dt)
      qdd_cmd = qdd_d - K_v (v - v_d) - K_p (q - q_d)

  The split is not coordinate invariant: ``A M^{-1} S M != 0`` unless ``M`` is a multiple of
  the identity, so the motion command leaks into the constraint force, and it changes
  under a linear change of joint coordinates ``q' = T q``. There is no curvature
  feed-forward.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..dynamics.chart import Chart
from ..dynamics.system import ConstrainedSystem, require_vector_configuration
from .hybrid import ForceIntegrator, ForceReference, as_gain, wrap_error
from .interface import check_chart_on_manifold, own_views, require_scleronomic
from .laws import LawData
from .reference import as_reference, joint_reference

__all__ = ["ComputedTorqueController", "RaibertCraigController"]


class _JointTracking:
    def __init__(self, model: ConstrainedSystem, chart: Chart, Kp, Kv, reference, lam_d=None, f_d=None):
        require_scleronomic(model, chart, type(self).__name__)
        require_vector_configuration(model, f"{type(self).__name__} (it tracks q - q_d)")
        self.model, self.chart = model, chart
        self.Kp = as_gain(Kp, model.n, "Kp")
        self.Kv = as_gain(Kv, model.n, "Kv")
        self.reference = as_reference(reference, chart.m, "reference")
        check_chart_on_manifold(model, chart, self.reference)
        self.force_reference = None
        if lam_d is not None or f_d is not None:
            self.force_reference = ForceReference(model.k, model.n, lam_d, f_d)
        self.period = getattr(chart, "period", None)
        self.law = LawData(model.n, model.k)  # this controller's own workspace
        self.signal_roles = {"position_error": "e"}
        if self.force_reference is not None:
            self.signal_roles["force_reference"] = "lam_d"
        self._sig: dict[str, np.ndarray] = {}
        self._model, self._chart = own_views(model, chart)

    def reset(self):
        self._sig = {}
        self._model, self._chart = own_views(self.model, self.chart)

    def _joint_reference(self, t):
        ref = self.reference(t)
        return (ref, *joint_reference(self._chart, ref))

    def _log(self, t, q, v, ref, tm, meas, extra=None):
        phi = self._chart.inverse(q)
        sig = {"phi": phi, "phi_d": ref.pos, "e": wrap_error(phi - ref.pos, self.period),
               "edot": self._chart.inverse_velocity(q, v) - ref.vel}
        if self.force_reference is not None:
            sig["lam_d"] = self.force_reference(t, tm.A, self.law)
            sig["lam_meas"] = self.law.force_coordinates(tm.A, meas.force)
        if extra:
            sig.update(extra)
        self._sig = sig

    def signals(self):
        return self._sig


class ComputedTorqueController(_JointTracking):
    """Joint-space computed torque ``tau = M (qdd_d - K_v (v - v_d) - K_p (q - q_d)) + C + N``.

    Parameters
    ----------
    model, chart : the controller's model and a chart (for ``q_d = psi(phi_d)``)
    Kp, Kv : scalar, (n,) or (n, n) joint-space gains
    reference : ``phi_d(t)``
    lam_d, f_d : optional, only logged (no force loop) so that force errors can be compared
    """

    def __call__(self, t, q, v, measurement):
        ref, qd, vd, ad = self._joint_reference(t)
        tm = self._model.terms(q, v)
        tau = tm.M @ (ad - self.Kv @ (v - vd) - self.Kp @ (q - qd)) + tm.C + tm.N
        self._log(t, q, v, ref, tm, measurement)
        return tau

    def describe(self) -> dict[str, Any]:
        return {"type": "joint-space computed torque (no force loop)", "Kp": self.Kp.tolist(), "Kv": self.Kv.tolist()}


class RaibertCraigController(_JointTracking):
    """Classical hybrid position/force control with a Euclidean selection matrix.

    Parameters
    ----------
    model, chart, Kp, Kv, reference : as :class:`ComputedTorqueController`
    KI : scalar, (k,) or (k, k) force-integral gain
    lam_d, f_d : the force reference (one of them)
    """

    def __init__(self, model, chart, Kp, Kv, KI, reference, *, lam_d=None, f_d=None):
        super().__init__(model, chart, Kp, Kv, reference, lam_d, f_d)
        if self.force_reference is None:
            raise ValueError("RaibertCraigController needs a force reference (lam_d= or f_d=)")
        self.KI = as_gain(KI, model.k, "KI", allow_zero=True)
        self.force_loop = ForceIntegrator(self.KI)
        self.reset()

    def reset(self):
        self.force_loop.reset()
        super().reset()

    def __call__(self, t, q, v, measurement):
        ref, qd, vd, ad = self._joint_reference(t)
        tm = self._model.terms(q, v)
        A = tm.A
        S = np.eye(self.model.n) - A.T @ np.linalg.solve(A @ A.T, A)
        qdd_cmd = ad - self.Kv @ (v - vd) - self.Kp @ (q - qd)
        lam_meas = self.law.force_coordinates(A, measurement.force)
        lam_d = self.force_reference(t, A, self.law)
        mu = self.force_loop.update(t, lam_meas, lam_d)
        tau = S @ (tm.M @ qdd_cmd) + tm.C + tm.N + A.T @ mu
        self._log(t, q, v, ref, tm, measurement, {"lam_int": self.force_loop.integral})
        return tau

    def describe(self) -> dict[str, Any]:
        return {"type": "Raibert-Craig hybrid (Euclidean selection matrix)", "Kp": self.Kp.tolist(),
                "Kv": self.Kv.tolist(), "KI": self.KI.tolist()}
