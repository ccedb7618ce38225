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

:meth:`evaluate` is one kernel (:mod:`conmech.backends.arm_kernels`) after the frame's
kinematics: from conmech's compiled tree inside the same kernel when the ``system=`` given
has one (no Pinocchio call), else from Pinocchio (this chart's own ``Data``).
"""

from __future__ import annotations

import numpy as np

from ..contact.charts import FingerOnSphereChart, SurfaceContactChart
from ..dynamics.chart import Chart, ChartState
from ..dynamics.rigid_body import RigidBody
from ..dynamics.system import DataViews
from ..errors import ChartDomainError, ShapeError
from ..linalg import svd_jacobi
from .arm_kernels import ARM_SINGULAR
from .pinocchio import check_frame, pin, solve_frame_pose

__all__ = ["ArmContactChart", "ArmChartData"]


class ArmChartData:
    """The data of an :class:`ArmContactChart` (:meth:`ArmContactChart.create_data`).

    Attributes
    ----------
    system : PinocchioSystem or None
        The view of the chart's system it reads the kinematics from (None without ``system=``).
    pin : pinocchio.Data
        The chart's own Pinocchio workspace (kinematics without a system, inverse kinematics).
    seed : ndarray (nq,)
        Initial guess of the next :meth:`ArmContactChart.psi` (the last evaluated q).
    psi_cache : tuple or None
        ``(eta.tobytes(), q)`` of the last :meth:`ArmContactChart.psi`.
    condition : float
        ``cond(J_a)`` at the last evaluation (NaN before the first).
    contact : object or None
        The contact chart's own data (the common-normal solve's warm start of a
        :class:`~conmech.contact.charts.SurfaceContactChart`).
    """

    __slots__ = ("model", "system", "pin", "seed", "psi_cache", "condition", "contact")

    def __init__(self, chart, system):
        self.model, self.system = chart.model, system
        self.contact = chart.contact.create_data()  # the contact chart's warm start (None: it keeps none)
        self.pin = chart.model.createData()
        self.seed = chart.seed.copy()
        self.psi_cache, self.condition = None, np.nan


class ArmContactChart(DataViews, Chart):
    """eta-chart of an arm whose tool slides on an object: a flat tool on a sphere, or any two surfaces.

    Parameters
    ----------
    model : pinocchio.Model
    frame : str
        The tool frame (the contact chart's finger body: for :class:`FingerOnSphereChart` its plane
        z = 0 is the fingertip; for :class:`SurfaceContactChart` the finger surface is in its axes).
    contact : FingerOnSphereChart or SurfaceContactChart
        The contact coordinates of the tool's pose.
    cond_max : float
        Largest accepted condition number of the arm Jacobian.
    system : PinocchioSystem, optional
        A system on the same model whose kinematics the chart reads. A controller's views
        (:func:`conmech.control.interface.own_views`) share one data object between its model
        and this chart: one ``computeAllTerms`` per sample for both.
    compiled : bool
        Take the frame kinematics from the system's compiled tree when it has one (default).
    seed : array_like (nq,), optional
        Initial guess for :meth:`psi` (inverse kinematics); later calls start from the last
        configuration evaluated with the same data object (:meth:`create_data`). Default: the
        model's neutral configuration.
    velocity : array_like (3,), optional
        A sphere translating at this velocity [m/s] (world; Remark 2): ``contact``'s centre is
        then the centre at ``t = 0`` and the chart is ``psi(eta, t)`` (:meth:`at_time`); its
        compiled forms read the time at :attr:`kernel_time_slot` of their parameters.
    amplitude, omega, phase : array_like (3,), optional
        A harmonic sway of the centre on top, ``amplitude (sin(omega t + phase) - sin(phase))`` per
        world axis [m], [rad/s], [rad] (:func:`conmech._jit.tree.sphere_trajectory`; ``contact``'s
        centre is the centre at ``t = 0`` here too). ``omega`` and ``phase`` act only where
        ``amplitude`` is not zero.
    spin : float
        The sphere's rate of turn [rad/s] about the world z axis through its centre (Remark 2): eta
        are then the coordinates on the turning sphere, its longitude that of the material point
        (the world's plus ``spin t``; :mod:`conmech.backends.arm_kernels`), so a constant eta rides
        along with the surface. The constraint of a frictionless flat tool does not change.
    """

    def __init__(self, model, frame: str, contact: FingerOnSphereChart | SurfaceContactChart, *,
                 cond_max: float = 1e4, system=None, compiled: bool = True, seed=None, velocity=None,
                 spin: float = 0.0, amplitude=(0.0, 0.0, 0.0), omega=(0.0, 0.0, 0.0), phase=(0.0, 0.0, 0.0)):
        if model.nv != 6 or model.nq != 6:
            raise ValueError(f"the eta-chart of an arm needs a non-redundant 6-DOF arm of revolute/prismatic joints "
                             f"(nq = nv = 6), got nq = {model.nq}, nv = {model.nv}")
        self.model, self.frame = model, frame
        if system is not None and system.model is not model:
            raise ValueError("system= must be built on the same pinocchio.Model as the chart")
        self.system = system
        self.seed = pin.neutral(model) if seed is None else np.array(seed, dtype=float)
        if self.seed.shape != (model.nq,):
            raise ShapeError(f"seed must have shape ({model.nq},), got {self.seed.shape}")
        check_frame(model, frame)
        self.fid = model.getFrameId(frame)
        self.contact = contact
        self.cond_max = float(cond_max)
        self.n, self.m = model.nv, 5
        self.coordinate_names = contact.coordinate_names
        self.period = contact.period
        self._tree = None
        self.sphere_velocity = np.zeros(3) if velocity is None else np.asarray(velocity, dtype=float).copy()
        if self.sphere_velocity.shape != (3,) or not np.all(np.isfinite(self.sphere_velocity)):
            raise ShapeError(f"velocity must be a finite 3-vector, got {velocity!r}")
        self.spin = float(spin)
        if not np.isfinite(self.spin):
            raise ValueError(f"spin must be a finite rate [rad/s], got {spin!r}")
        self.sway = tuple(np.asarray(x, dtype=float).copy() for x in (amplitude, omega, phase))
        for name, x in zip(("amplitude", "omega", "phase"), self.sway):
            if x.shape != (3,) or not np.all(np.isfinite(x)):
                raise ShapeError(f"{name} must be a finite 3-vector, got {x}")
        if self.is_rheonomic and not isinstance(contact, FingerOnSphereChart):
            raise ValueError("velocity=, amplitude= and spin= (a moving object) are supported for a "
                             "FingerOnSphereChart contact only")
        self.contact0, self._time = contact, 0.0
        if compiled and system is not None and system.tree_parameters() is not None:
            self._tree = (system.tree_parameters(), system.frame_block(frame))  # no Pinocchio call

    # -- a moving sphere (Remark 2) ---------------------------------------------------------
    @property
    def is_rheonomic(self) -> bool:
        """True for a sphere that moves (translates, sways or turns)."""
        return bool(self._translating or self.spin != 0.0)

    @property
    def _translating(self) -> bool:
        return bool(np.any(self.sphere_velocity != 0.0) or np.any(self.sway[0] != 0.0))

    def _sphere_motion(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The sphere's centre, its velocity and acceleration (3,) at ``t``."""
        from .._jit.tree import sphere_trajectory

        c, cd, cdd = np.empty(3), np.empty(3), np.empty(3)
        sphere_trajectory(np.asarray(self.contact0.center, dtype=float), self.sphere_velocity, *self.sway, float(t),
                          c, cd, cdd)
        return c, cd, cdd

    @property
    def time(self) -> float:
        return self._time

    @property
    def kernel_time_slot(self) -> int:
        """The index of the time in the parameters of :meth:`chart_kernel` and
        :meth:`model_and_chart_kernel` (-1: the sphere does not move)."""
        from .arm_kernels import MOTION

        return 2 + self.contact0.kernel_params().size + MOTION - 1 if self.is_rheonomic else -1

    def _motion(self) -> np.ndarray:
        """The kernels' ``(u, c0, amplitude, omega, phase, spin, t)`` (17,) after the frame block (see
        :mod:`conmech.backends.arm_kernels`)."""
        c0 = self.contact0.center if self.is_rheonomic else np.zeros(3)
        return np.concatenate((self.sphere_velocity, c0, *self.sway, [self.spin, self._time]))

    def at_time(self, t: float) -> ArmContactChart:
        """This chart with the sphere where it is at ``t`` (a view sharing the data)."""
        if not self.is_rheonomic:
            return self
        import copy

        self.kernels()  # built once, shared by the views
        self._data_in_use()  # the data (IK seed, caches) the views share
        view = copy.copy(self)
        view._time = float(t)
        view.contact = copy.copy(self.contact0)
        view.contact.center = self._sphere_motion(t)[0]
        return view

    def velocity_of(self, q) -> np.ndarray:
        """``psi_t`` (n,) at ``q``: the joint rates that carry the tool along with the sphere at fixed
        eta, ``J_a^-1 (R^T cdot, 0)`` (``cdot`` the centre's velocity at the chart's time) and, for
        a turning sphere, ``spin`` times the column of the longitude (the material point moves by
        ``-spin`` in the world's longitude; ``q`` must then be in the chart's domain: a
        :class:`ChartDomainError` otherwise)."""
        q = np.ascontiguousarray(q, dtype=float)
        R, _, J, _ = self._frame_terms(q, np.zeros(self.n))
        rhs = np.concatenate((R.T @ self._sphere_motion(self._time)[1], np.zeros(3)))
        out = np.linalg.solve(J, rhs)
        if self.spin != 0.0:
            out -= self.spin * self.evaluate(q, np.zeros(self.n)).J[:, 1]
        return out

    def velocity(self, phi, phidot) -> np.ndarray:
        """``qdot = J phidot + psi_t`` (n,)."""
        q = self.psi(phi)
        qd = self.jacobian(phi) @ np.asarray(phidot, dtype=float)
        return qd + self.velocity_of(q) if self.is_rheonomic else qd

    def create_data(self, model=None) -> ArmChartData:
        """A fresh :class:`ArmChartData` (IK seed, caches, a Pinocchio workspace).

        Parameters
        ----------
        model : PinocchioSystem, optional
            A view of the chart's ``system`` (from ``system.with_data``) evaluated at the same
            states — a controller's model: the chart reads that view's kinematics (one
            ``computeAllTerms`` per sample for both). Default: a view with fresh data.
        """
        system = self.system
        if system is not None:
            if model is not None and getattr(model, "model", None) is self.model:
                system = model
            else:
                system = system.with_data(system.create_data())
        return ArmChartData(self, system)

    def with_data(self, data: ArmChartData | None) -> ArmContactChart:
        """A view of this chart that evaluates with ``data`` (from :meth:`create_data`)."""
        return self._view(data, isinstance(data, ArmChartData) and data.model is self.model)

    def _state(self) -> ArmChartData:
        """The data in use: the view's, or this thread's default."""
        return self._data_in_use()

    @property
    def last_condition(self) -> float:
        """``cond(J_a)`` at the last :meth:`evaluate` with this chart's data (the view's, or this
        thread's default; NaN before the first)."""
        return self._state().condition

    def kernels(self):
        """``(arm_chart_eval, arm_tree_chart_eval)`` of :mod:`conmech.backends.arm_kernels`
        specialized to the contact chart's kernel."""
        ks = self.__dict__.get("_kernels")
        if ks is None:
            from .arm_kernels import arm_chart_eval, arm_tree_chart_eval

            ev = self.contact.eval_kernel()
            ks = self.__dict__["_kernels"] = (arm_chart_eval.specialize(chart_eval=ev),
                                              arm_tree_chart_eval.specialize(chart_eval=ev))
        return ks

    def chart_kernel(self):
        """``(kernel, params)`` for :func:`conmech.control.laws.hybrid_step` when the kinematics come
        from the system's compiled tree; None otherwise."""
        if self._tree is None:
            return None
        from .arm_kernels import arm_tree_chart

        ptree, frame = self._tree
        ccp = self.contact.kernel_params()  # a fresh copy: the contact's warm start is this cp's own
        cp = np.concatenate(([self.cond_max, ccp.size], ccp, frame, self._motion(), ptree))
        return arm_tree_chart.specialize(chart_eval=self.contact.eval_kernel()), cp

    def model_and_chart_kernel(self, model, warm: bool = False):
        """``(kernel, params)`` evaluating ``model``'s terms and this chart in one pass of the tree
        (``model_and_chart`` of :func:`conmech.control.laws.hybrid_step`) when ``model`` is the chart's own compiled
        system; None otherwise. ``warm``: the system's constraint kernels in their warm form, and the
        contact chart's solve keeping its solution in the chart parameters (a controller runs both on
        its own copies: :func:`conmech.control.interface.sample_params`)."""
        if self._tree is None or model is not self.system:
            return None
        from .arm_kernels import arm_tree_model_and_chart

        _, frame = self._tree
        # warm: the contact chart's own solve keeps its solution too (its data's parameters)
        ccp = self.contact.kernel_params(self.contact.create_data()) if warm else self.contact.kernel_params()
        cp = np.concatenate(([self.cond_max, ccp.size], ccp, frame, self._motion()))
        kern = self.system.tree_kernel(arm_tree_model_and_chart, warm=warm)  # (the system's constraint kernels)
        return kern.specialize(chart_eval=self.contact.eval_kernel()), cp

    def _frame_terms(self, q, v):
        """(R, p, J_local, a_spatial) of the tool frame at (q, v), from Pinocchio (the system's
        kinematics at the same state when the chart was given one: one computeAllTerms a sample)."""
        state = self._state()
        if state.system is not None:
            d = state.system.kinematics(q, v)
        else:
            d = state.pin
            pin.forwardKinematics(self.model, d, q, v, np.zeros(self.model.nv))
            pin.computeJointJacobians(self.model, d, q)
            pin.updateFramePlacements(self.model, d)
        J = pin.getFrameJacobian(self.model, d, self.fid, pin.ReferenceFrame.LOCAL)
        a = pin.getFrameAcceleration(self.model, d, self.fid, pin.ReferenceFrame.LOCAL).vector
        M = d.oMf[self.fid]
        return (np.ascontiguousarray(M.rotation), np.ascontiguousarray(M.translation), np.ascontiguousarray(J),
                np.ascontiguousarray(a))

    def tool_kinematics(self, q, v):
        """The tool frame at ``(q, v)`` from Pinocchio.

        Returns
        -------
        q7 : ndarray (7,)
            Its configuration (position, unit quaternion) as a free rigid body.
        J : ndarray (6, n)
            LOCAL frame Jacobian (``V = J qdot``, body twist).
        a : ndarray (6,)
            Spatial acceleration at ``qdd = 0`` (``Jdot qdot``).
        cond : float
            ``cond(J)``, the chart's singularity measure.
        """
        q = np.ascontiguousarray(q, dtype=float)
        v = np.ascontiguousarray(v, dtype=float)
        R, p, J, a = self._frame_terms(q, v)
        n = J.shape[1]
        s = np.empty(n)
        svd_jacobi(J, np.empty((6, n)), s, np.empty((n, n)))  # the kernel the chart's cond(J) comes from
        return RigidBody.configuration(R, p), J, a, float(s[0] / s[-1]) if s[-1] > 0 else np.inf

    def evaluate(self, q, v) -> ChartState:
        """eta, eta', dq/deta and its ``Jdot eta'`` at (q, v).

        Raises
        ------
        ChartDomainError
            At an arm singularity (``cond(J_a) >= cond_max``) or outside the contact chart's domain.
        """
        q = np.ascontiguousarray(q, dtype=float)
        v = np.ascontiguousarray(v, dtype=float)
        if q.shape != (self.n,) or v.shape != (self.n,):
            raise ShapeError(f"q and v must have shape ({self.n},), got {q.shape} and {v.shape}")
        c = self.contact
        eta, etad, Jq, jd, info = np.empty(5), np.empty(5), np.empty((self.n, 5)), np.empty(self.n), np.empty(1)
        arm_eval, arm_tree_eval = self.kernels()
        state = self._state()
        ccp = c.kernel_params(state.contact)  # with data: the array holding its warm start
        _, u, ua = self._sphere_motion(self._time) if self._translating else (None, np.zeros(3), np.zeros(3))
        if self._tree is not None:
            ptree, frame = self._tree
            st = arm_tree_eval(q, v, ptree, frame, u, ua, self.spin, self._time, ccp, self.cond_max, eta, etad, Jq, jd,
                               info)
        else:
            R, p, J, a = self._frame_terms(q, v)
            st = arm_eval(R, p, J, a, v, u, ua, self.spin, self._time, ccp, self.cond_max, eta, etad, Jq, jd, info)
        state.condition = float(info[0])
        if st == ARM_SINGULAR:
            raise ChartDomainError(f"arm singularity: cond(J) = {state.condition:.3e} >= {self.cond_max:g} at "
                                   f"q = {np.array2string(q, precision=4)}; the eta-chart needs an invertible arm "
                                   f"Jacobian")
        if st != 0:
            R, p, _, _ = self._frame_terms(q, v)
            raise c.domain_error(st, R, p)  # both contact charts' kernels check their domains
        state.seed = q.copy()
        return ChartState(eta, etad, Jq, jd)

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
        key = eta.tobytes() + np.float64(self._time).tobytes()  # a moving sphere: psi(eta, t)
        state = self._state()
        if state.psi_cache is not None and state.psi_cache[0] == key:
            return state.psi_cache[1].copy()
        if self.spin != 0.0:  # the world's longitude of the material point
            eta = eta.copy()
            eta[1] -= self.spin * self._time
        q7 = self.contact.psi(eta)
        from ..geometry.se3 import quat_to_rot

        target = pin.SE3(quat_to_rot(q7[3:]), q7[:3])
        q = solve_frame_pose(self.model, self.frame, target, state.seed)
        state.psi_cache = (key, q)
        return q.copy()

    def jacobian(self, eta):
        return self.evaluate(self.psi(eta), np.zeros(self.n)).J

    def jdot_phidot(self, eta, eta_dot):
        q = self.psi(eta)
        v = self.velocity(eta, eta_dot)  # with a moving sphere: J eta' + psi_t
        return self.evaluate(q, v).jdot_phidot

    def check_domain(self, eta):
        return self.contact.check_domain(eta)
