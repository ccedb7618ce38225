"""Contact coordinates as a chart of an arm's joint space (issue 6, item 3).

For a non-redundant 6-DOF arm whose flat tool slides on a sphere, ``eta`` (the
:class:`conmech.contact.charts.FingerOnSphereChart` coordinates of the tool pose) is a
chart of the 5-dimensional Q: ``phi(q)`` by forward kinematics and the geometric
recomputation; with the arm's body Jacobian ``J_a`` (``V = J_a qdot``) and the contact map
``J_eta`` (``V = J_eta eta'``)::

    dq/deta = J_a^{-1} J_eta,     (dq/deta)' eta' = J_a^{-1} (Jdot_eta eta' - a_spatial(q, qdot))

No inverse kinematics is needed. Arm singularities: ``cond(J_a)`` is recorded at every
evaluation (:attr:`last_condition`) and a :class:`ChartDomainError` is raised above
``cond_max``.
"""

from __future__ import annotations

import numpy as np

from ..contact.charts import FingerOnSphereChart
from ..dynamics.chart import Chart, ChartState
from ..dynamics.rigid_body import RigidBody
from ..errors import ChartDomainError
from .pinocchio import pin, solve_frame_pose

__all__ = ["ArmContactChart"]


class ArmContactChart(Chart):
    """eta-chart of an arm with a flat tool on a sphere.

    Parameters
    ----------
    model : pinocchio.Model
    frame : str
        The tool frame (its plane z = 0 is the fingertip).
    contact : FingerOnSphereChart
    cond_max : float
        Largest accepted condition number of the arm Jacobian.
    """

    def __init__(self, model, frame: str, contact: FingerOnSphereChart, *, cond_max: float = 1e4):
        self.model, self.frame = model, frame
        self.data = model.createData()
        self.fid = model.getFrameId(frame)
        self.contact = contact
        self.cond_max = float(cond_max)
        self.n, self.m = model.nv, 5
        self.coordinate_names = contact.coordinate_names
        self.period = contact.period
        self.last_condition = np.nan
        self._seed = pin.neutral(model)
        self._psi_cache = None

    def _kinematics(self, q, v):
        d = self.data
        pin.forwardKinematics(self.model, d, q, v, np.zeros(self.model.nv))
        pin.computeJointJacobians(self.model, d, q)
        pin.updateFramePlacements(self.model, d)
        J = np.array(pin.getFrameJacobian(self.model, d, self.fid, pin.ReferenceFrame.LOCAL))
        a = np.array(pin.getFrameAcceleration(self.model, d, self.fid, pin.ReferenceFrame.LOCAL).vector)
        s = np.linalg.svd(J, compute_uv=False)
        self.last_condition = float(s[0] / s[-1]) if s[-1] > 0 else np.inf
        if not self.last_condition < self.cond_max:
            raise ChartDomainError(f"arm singularity: cond(J) = {self.last_condition:.3e} > {self.cond_max:g} at "
                                   f"q = {np.array2string(np.asarray(q), precision=4)}; the eta-chart needs an "
                                   f"invertible arm Jacobian")
        M = d.oMf[self.fid]
        return RigidBody.configuration(M.rotation, M.translation), J, a

    def evaluate(self, q, v) -> ChartState:
        q = np.asarray(q, float)
        v = np.asarray(v, float)
        q7, J, a = self._kinematics(q, v)
        st = self.contact.evaluate(q7, J @ v)
        Jq = np.linalg.solve(J, st.J)
        jd = np.linalg.solve(J, st.jdot_phidot - a)
        self._seed = q
        return ChartState(st.phi, st.phidot, Jq, jd)

    def inverse(self, q):
        return self.evaluate(q, np.zeros(self.n)).phi

    def inverse_velocity(self, q, v):
        return self.evaluate(q, v).phidot

    def psi(self, eta):
        """Joint configuration for ``eta`` by Gauss–Newton from the last evaluated q (the
        hybrid controller never needs it; joint-space baselines call it for ``q_d``). The
        last solution is memoised, so ``psi``, ``jacobian`` and ``jdot_phidot`` at one eta
        solve once."""
        eta = np.asarray(eta, float)
        key = eta.tobytes()
        if self._psi_cache is not None and self._psi_cache[0] == key:
            return self._psi_cache[1].copy()
        q7 = self.contact.psi(eta)
        from ..geometry.se3 import quat_to_rot

        target = pin.SE3(quat_to_rot(q7[3:]), q7[:3])
        q = solve_frame_pose(self.model, self.frame, target, self._seed)
        self._psi_cache = (key, q)
        return q.copy()

    def jacobian(self, eta):
        return self.evaluate(self.psi(eta), np.zeros(self.n)).J

    def jdot_phidot(self, eta, eta_dot):
        q = self.psi(eta)
        v = self.jacobian(eta) @ np.asarray(eta_dot, float)
        return self.evaluate(q, v).jdot_phidot

    def check_domain(self, eta):
        return self.contact.check_domain(eta)
