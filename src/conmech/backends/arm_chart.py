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

With numba installed, :meth:`evaluate` runs one compiled kernel after the Pinocchio calls
(:mod:`conmech._jit.sphere_chart`); :meth:`evaluate_reference` is the numpy path the tests
compare it with. Given the controller's :class:`~conmech.backends.pinocchio.PinocchioSystem`
(``system=``), the chart shares that system's kinematics: its compiled tree inside the same
kernel when it has one (no Pinocchio call; then :meth:`fused_hybrid` also offers the whole
hybrid step as one kernel), else its last ``computeAllTerms`` at the same ``(q, v)``.
"""

from __future__ import annotations

import numpy as np

from ..contact.charts import FingerOnSphereChart
from ..dynamics.chart import Chart, ChartState
from ..dynamics.rigid_body import RigidBody
from ..errors import ChartDomainError, ShapeError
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
    system : PinocchioSystem, optional
        A system on the same model whose kinematics the chart shares (one ``computeAllTerms``
        per sample for the model terms and the chart).
    compiled : bool
        Use the compiled kernel when numba is available (default).
    """

    def __init__(self, model, frame: str, contact: FingerOnSphereChart, *, cond_max: float = 1e4,
                 system=None, compiled: bool = True):
        self.model, self.frame = model, frame
        if system is not None and system.model is not model:
            raise ValueError("system= must be built on the same pinocchio.Model as the chart")
        self.system = system
        self.data = model.createData() if system is None else system.data
        self.fid = model.getFrameId(frame)
        self.contact = contact
        self.cond_max = float(cond_max)
        self.n, self.m = model.nv, 5
        self.coordinate_names = contact.coordinate_names
        self.period = contact.period
        self.last_condition = np.nan
        self._seed = pin.neutral(model)
        self._psi_cache = None
        self._kern = None
        self._tree = None
        self._fused = None
        if compiled:
            from .. import _jit

            if _jit.enabled():
                from .._jit.sphere_chart import compile_sphere_chart

                mod = compile_sphere_chart(contact)
                self._kern = mod.arm_chart_eval
                if system is not None and system.compiled_kernels() is not None:  # no Pinocchio call at all
                    self._tree = (mod.arm_tree_chart_eval, system._p, system.frame_block(frame))
                    self._fused = mod.arm_hybrid_step
        self._out = (np.empty(5), np.empty(5), np.empty((6, 5)), np.empty(6), np.empty(1))

    def _frame_terms(self, q, v):
        """(R, p, J_local, a_spatial) of the tool frame at (q, v), from Pinocchio."""
        d = self.data
        if self.system is not None:
            self.system._update(q, v)  # computeAllTerms unless (q, v) is the system's last
        else:
            pin.forwardKinematics(self.model, d, q, v, np.zeros(self.model.nv))
            pin.computeJointJacobians(self.model, d, q)
            pin.updateFramePlacements(self.model, d)
        J = pin.getFrameJacobian(self.model, d, self.fid, pin.ReferenceFrame.LOCAL)
        a = pin.getFrameAcceleration(self.model, d, self.fid, pin.ReferenceFrame.LOCAL).vector
        M = d.oMf[self.fid]
        return M.rotation, M.translation, J, a

    def _kinematics(self, q, v):
        R, p, J, a = self._frame_terms(q, v)
        J, a = np.array(J), np.array(a)
        s = np.linalg.svd(J, compute_uv=False)
        self.last_condition = float(s[0] / s[-1]) if s[-1] > 0 else np.inf
        if not self.last_condition < self.cond_max:
            raise ChartDomainError(f"arm singularity: cond(J) = {self.last_condition:.3e} > {self.cond_max:g} at "
                                   f"q = {np.array2string(np.asarray(q), precision=4)}; the eta-chart needs an "
                                   f"invertible arm Jacobian")
        return RigidBody.configuration(np.array(R), np.array(p)), J, a

    def evaluate(self, q, v) -> ChartState:
        """eta, eta', dq/deta and its ``Jdot eta'`` at (q, v) (compiled when available)."""
        if self._kern is None:
            return self.evaluate_reference(q, v)
        q = np.asarray(q, float)
        v = np.asarray(v, float)
        if q.shape != (self.n,) or v.shape != (self.n,):
            raise ShapeError(f"q and v must have shape ({self.n},), got {q.shape} and {v.shape}")
        c = self.contact
        eta, etad, Jq, jd, info = self._out
        if self._tree is not None:
            kern, ptree, frame = self._tree
            st = kern(q, v, ptree, frame, c.center, c.rho, c.gap_tolerance, np.pi / 2 - c.latitude_margin,
                      c.finger_radius, self.cond_max, eta, etad, Jq, jd, info)
        else:
            R, p, J, a = self._frame_terms(q, v)
            st = self._kern(R, p, J, a, v, c.center, c.rho, c.gap_tolerance, np.pi / 2 - c.latitude_margin,
                            c.finger_radius, self.cond_max, eta, etad, Jq, jd, info)
        self.last_condition = float(info[0])
        if st != 0:  # outside the domain or singular: the reference path raises the descriptive error
            return self.evaluate_reference(q, v)
        self._seed = q
        return ChartState(eta.copy(), etad.copy(), Jq.copy(), jd.copy())

    def fused_hybrid(self, model):
        """``(kernel, ptree, frame, cfg)`` of the fused hybrid-law step for ``model`` (this chart's
        own system, on its compiled tree), or None. ``cfg`` holds the chart's domain settings and
        the rank-screen threshold; see :func:`conmech._jit.sphere_chart` ``arm_hybrid_step``."""
        if self._fused is None or model is not self.system:
            return None
        from ..linalg import screen_threshold

        c = self.contact
        cfg = np.concatenate((c.center, [c.rho, c.gap_tolerance, np.pi / 2 - c.latitude_margin, c.finger_radius,
                                         self.cond_max, screen_threshold(model.k, model.n)]))
        return self._fused, self._tree[1], self._tree[2], cfg

    def evaluate_reference(self, q, v) -> ChartState:
        """The numpy path of :meth:`evaluate` (the contact chart's own evaluate and two solves)."""
        q = np.asarray(q, float)
        v = np.asarray(v, float)
        q7, J, a = self._kinematics(q, v)
        st = self.contact.evaluate_reference(q7, J @ v)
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
