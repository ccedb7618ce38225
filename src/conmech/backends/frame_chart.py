"""A chart of any arm's constraint manifold from task coordinates (Section III.A without a
hand-written chart).

For a Pinocchio system with ``k`` holonomic constraint rows ``H(q) = c`` and ``m = n - k`` task
coordinates ``s(q)`` — components of a frame's position in the world and joint coordinates — the
map ``phi = s(q)`` restricted to ``Q = {H = c}`` is a chart wherever the stacked Jacobian
``G = [J_s; A]`` (n x n) is invertible. Its inverse ``psi`` is a Newton solve of
``[s(q) - phi; H(q) - c] = 0``, and differentiating ``G qdot = (phidot, 0)`` gives::

    J = dpsi/dphi = G^{-1} [I_m; 0],        Jdot phidot = -G^{-1} [Jdot_s qdot; A' qdot]

with ``Jdot_s qdot`` the frame's classical acceleration at zero joint acceleration and
``A' qdot = b`` the constraint bias (eq. 3). The singularity monitor is ``cond(G)`` (from its
singular values): a :class:`~conmech.errors.ChartDomainError` above ``cond_max`` — where the task
coordinates stop being coordinates of ``Q`` (the arm is singular, or a task coordinate moves only
along a constrained direction).
"""

from __future__ import annotations

import re
from collections.abc import Sequence

import numpy as np

from ..dynamics.chart import Chart, ChartState
from ..dynamics.system import DataViews
from ..errors import ChartDomainError, ShapeError
from .pinocchio import pin

__all__ = ["FrameTaskChart", "FrameTaskChartData"]

_AXIS = {"x": 0, "y": 1, "z": 2}


class FrameTaskChartData:
    """The data of a :class:`FrameTaskChart`: a Pinocchio workspace, the Newton seed (the last
    configuration found) and the last ``cond(G)``."""

    __slots__ = ("model", "pin", "seed", "condition")

    def __init__(self, chart: FrameTaskChart):
        self.model = chart.model
        self.pin = chart.model.createData()
        self.seed = chart.seed.copy()
        self.condition = np.nan


class FrameTaskChart(DataViews, Chart):
    """Task coordinates of an arm as a chart of its constraint manifold.

    Parameters
    ----------
    system : PinocchioSystem
        The arm with its holonomic frame constraints (``k`` rows; nq = nv).
    coordinates : sequence of str
        ``m = n - k`` task coordinates: ``"FRAME.x"`` / ``".y"`` / ``".z"`` (a component of the
        frame origin's world position [m]) or ``"q3"`` / a joint name (a joint coordinate [rad or
        m]).
    seed : array_like (n,), optional
        Initial guess of the first :meth:`psi` (then the last solution); default the neutral
        configuration.
    cond_max : float
        Largest accepted ``cond(G)``.
    tol : float
        Newton stops when ``max |[s(q) - phi; H(q) - c]| <= tol``.
    max_iter : int
        Newton iterations before :meth:`psi` gives up.

    Raises
    ------
    ValueError
        If the count of coordinates is not ``n - k``, a frame or joint does not exist (the message
        lists those that do), or the system has nonholonomic rows.
    """

    def __init__(self, system, coordinates: Sequence[str], *, seed=None, cond_max: float = 1e6, tol: float = 1e-12,
                 max_iter: int = 50):
        model = system.model
        if model.nq != model.nv:
            raise ValueError(f"FrameTaskChart needs nq == nv (revolute/prismatic joints), got nq = {model.nq}, "
                             f"nv = {model.nv}")
        if not system.is_holonomic:
            raise ValueError("FrameTaskChart needs holonomic constraints only (a chart of H(q) = c)")
        self.system, self.model = system, model
        self.n, self.m = model.nv, model.nv - system.k
        coordinates = tuple(coordinates)
        if len(coordinates) != self.m:
            raise ValueError(f"{self.n} joints with {system.k} constraint rows leave {self.m} free coordinates; "
                             f"got {len(coordinates)} task coordinates {list(coordinates)}")
        frames = [f.name for f in model.frames]
        joints = list(model.names)[1:]
        self._frame_rows: list[tuple[int, int, int]] = []  # (row of s, frame id, axis)
        self._joint_rows: list[tuple[int, int]] = []  # (row of s, index in q)
        for i, c in enumerate(coordinates):
            m = re.fullmatch(r"(.+)\.([xyz])", c)
            if m:
                if m.group(1) not in frames:
                    raise ValueError(f"task coordinate {c!r}: no frame {m.group(1)!r}; frames: {', '.join(frames)}")
                self._frame_rows.append((i, model.getFrameId(m.group(1)), _AXIS[m.group(2)]))
            elif re.fullmatch(r"q\d+", c) and int(c[1:]) < self.n:
                self._joint_rows.append((i, int(c[1:])))
            elif c in joints:
                self._joint_rows.append((i, model.joints[model.getJointId(c)].idx_q))
            else:
                raise ValueError(f"task coordinate {c!r} is neither FRAME.x|y|z nor q0..q{self.n - 1} nor a joint "
                                 f"name ({', '.join(joints)})")
        self.coordinate_names = coordinates
        self.seed = pin.neutral(model) if seed is None else np.array(seed, dtype=float)
        if self.seed.shape != (self.n,):
            raise ShapeError(f"seed must have shape ({self.n},), got {self.seed.shape}")
        self.cond_max, self.tol, self.max_iter = float(cond_max), float(tol), int(max_iter)
        self._zero = np.zeros(self.n)
        self._select = np.vstack([np.eye(self.m), np.zeros((system.k, self.m))])

    # -- data ---------------------------------------------------------------------------------
    def create_data(self, model=None) -> FrameTaskChartData:
        """A fresh :class:`FrameTaskChartData`."""
        return FrameTaskChartData(self)

    def with_data(self, data: FrameTaskChartData | None) -> FrameTaskChart:
        """A view of this chart that evaluates with ``data`` (from :meth:`create_data`)."""
        return self._view(data, isinstance(data, FrameTaskChartData) and data.model is self.model)

    @property
    def last_condition(self) -> float:
        """``cond(G)`` at the last evaluation with this chart's data (NaN before the first)."""
        return self._data_in_use().condition

    # -- the maps -----------------------------------------------------------------------------
    def _task(self, q, v):
        """``s(q)``, ``J_s`` (m, n) and ``Jdot_s v`` at ``(q, v)``."""
        d = self._data_in_use().pin
        s, Js, acc = np.empty(self.m), np.zeros((self.m, self.n)), np.zeros(self.m)
        if self._frame_rows:
            pin.forwardKinematics(self.model, d, q, v, self._zero)
            pin.computeJointJacobians(self.model, d, q)
            pin.updateFramePlacements(self.model, d)
            lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
            for i, fid, ax in self._frame_rows:
                s[i] = d.oMf[fid].translation[ax]
                Js[i] = pin.getFrameJacobian(self.model, d, fid, lwa)[ax]
                acc[i] = pin.getFrameClassicalAcceleration(self.model, d, fid, lwa).linear[ax]
        for i, j in self._joint_rows:
            s[i] = q[j]
            Js[i, j] = 1.0
        return s, Js, acc

    def _stacked(self, q, Js):
        """``G = [J_s; A]`` and its condition number (checked against ``cond_max``)."""
        G = np.vstack([Js, self.system.constraint_jacobian(q)])
        sv = np.linalg.svd(G, compute_uv=False)
        cond = sv[0] / sv[-1] if sv[-1] > 0 else np.inf
        self._data_in_use().condition = cond
        if not cond <= self.cond_max:
            raise ChartDomainError(f"the task coordinates {list(self.coordinate_names)} are singular at q = "
                                   f"{np.array2string(q, precision=4)}: cond([J_s; A]) = {cond:.3g} > cond_max = "
                                   f"{self.cond_max:g}; move the task away or choose other coordinates")
        return G

    def inverse(self, q) -> np.ndarray:
        return self._task(np.asarray(q, float), self._zero)[0]

    def inverse_velocity(self, q, v) -> np.ndarray:
        q, v = np.asarray(q, float), np.asarray(v, float)
        return self._task(q, self._zero)[1] @ v

    def psi(self, phi) -> np.ndarray:
        """Newton on ``[s(q) - phi; H(q) - c] = 0`` from the last solution.

        Raises
        ------
        ChartDomainError
            If it does not converge in ``max_iter`` steps or passes a singular ``G``.
        """
        phi = np.asarray(phi, float)
        if phi.shape != (self.m,):
            raise ShapeError(f"phi must have shape ({self.m},), got {phi.shape}")
        data = self._data_in_use()
        q = data.seed.copy()
        for _ in range(self.max_iter):
            s, Js, _ = self._task(q, self._zero)
            F = np.concatenate([s - phi, self.system.constraint_residual(q)])
            if np.max(np.abs(F)) <= self.tol:
                data.seed = q.copy()
                return q
            q = q - np.linalg.solve(self._stacked(q, Js), F)
        raise ChartDomainError(f"psi({np.array2string(phi, precision=4)}) did not converge in {self.max_iter} Newton "
                               f"steps (residual {np.max(np.abs(F)):.3g}); give a seed near the wanted configuration")

    def _maps(self, q, v):
        s, Js, acc = self._task(q, v)
        G = self._stacked(q, Js)
        b = self.system.constraint_bias(q, v)
        rhs = np.column_stack([self._select, -np.concatenate([acc, b])])
        X = np.linalg.solve(G, rhs)  # one LU for J and Jdot phidot
        return s, Js @ v, X[:, :self.m], X[:, self.m]

    def jacobian(self, phi) -> np.ndarray:
        return self._maps(self.psi(phi), self._zero)[2]

    def jdot_phidot(self, phi, phidot) -> np.ndarray:
        q = self.psi(phi)
        J = self._maps(q, self._zero)[2]
        return self._maps(q, J @ np.asarray(phidot, float))[3]

    def evaluate(self, q, v) -> ChartState:
        """``phi``, ``phidot``, ``J`` and ``Jdot phidot`` at a state (one kinematics pass)."""
        q, v = np.asarray(q, float), np.asarray(v, float)
        s, sdot, J, jd = self._maps(q, v)
        return ChartState(s, sdot, J, jd)
