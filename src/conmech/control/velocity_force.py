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
from ..errors import ShapeError
from .hybrid import ControlStep, ForceIntegrator, ForceReference, as_gain, measured_lambda
from .interface import own_views
from .laws import LawData
from .reference import as_reference

__all__ = ["HybridVelocityForceController"]


class HybridVelocityForceController:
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
    """

    signal_roles = {"velocity_error": "e_u", "force_reference": "lam_d"}

    def __init__(self, model: ConstrainedSystem, basis, Kp, KI, reference, *, lam_d=None, f_d=None,
                 ideal_force_sensor: bool = False):
        if basis.n != model.n or basis.m != model.n - model.k:
            raise ShapeError(f"velocity basis (n={basis.n}, m={basis.m}) does not match the system "
                             f"(n={model.n}, m={model.n - model.k})")
        self.model, self.basis = model, basis
        self.Kp = as_gain(Kp, basis.m, "Kp")
        self.KI = as_gain(KI, model.k, "KI")
        self.force_loop = ForceIntegrator(self.KI)
        self.reference = as_reference(reference, basis.m, "reference")
        self.force_reference = ForceReference(model.k, model.n, lam_d, f_d)
        self.ideal_force_sensor = ideal_force_sensor
        self.law = LawData(model.n, model.k)  # this controller's own workspace
        self.reset()

    def reset(self):
        self.force_loop.reset()
        self.last: ControlStep | None = None
        self._model = own_views(self.model)[0]

    def step(self, t, q, v, measurement) -> ControlStep:
        q, v = np.asarray(q, float), np.asarray(v, float)
        J = self.basis.jacobian(q)
        u = self.basis.quasi_velocity(q, v, J)
        ref = self.reference(t)
        e = u - ref.pos
        tm = self._model.terms(q, v)
        a = ref.vel - self.Kp @ e
        lam_meas = measured_lambda(measurement, tm.A, self.ideal_force_sensor, self.law)
        lam_d = self.force_reference(t, tm.A, self.law)
        mu = self.force_loop.update(t, lam_meas, lam_d)
        tau_v, tau_f, Pw = self.law.split(tm.M, tm.C + tm.N, tm.A, J, self.basis.jdot_u(q, u), a, mu)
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
                "KI": self.KI.tolist(), "force_reference": self.force_reference.kind}
