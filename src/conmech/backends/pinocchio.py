"""Pinocchio backend: a ``ConstrainedSystem`` from a URDF model with end-effector constraints.

M, C and N come from Pinocchio (one ``computeAllTerms``: ``data.M``, ``data.nle = C + N``,
``data.g = N``; the kinematics of the last ``(q, v)`` are kept, so the terms and an arm chart
at one sample share the call). The hot path (``dynamics_terms``, ``forward_dynamics``, the
simulator's compiled plant) can instead run conmech's compiled tree algorithms
(:mod:`conmech._jit.tree`) on the same model data — an independent implementation the tests
hold to Pinocchio's results at ~1e-15; :meth:`PinocchioSystem.terms` and
``pinocchio_dynamics_terms`` always call Pinocchio. Constraints act on frames:

- :class:`PointFixed` (3-D): the frame origin does not move. ``A = J_local[:3]`` (the
  origin's velocity in the frame's axes) and ``b`` = the *classical* acceleration of the
  origin at zero joint acceleration (``getFrameClassicalAcceleration``), as Pinocchio's
  ``CONTACT_3D``; equal to ``Adot v`` on the constraint manifold.
- :class:`FrameWelded` (6-D): the frame does not move. ``A = J_local`` and ``b`` = the
  *spatial* acceleration (``getFrameAcceleration``) = ``Jdot v`` exactly (``CONTACT_6D``);
  ``H = log6(target^-1 oMf)``.
- :class:`FrameMotion` (1-D to 6-D): the frame's twist restricted by a basis ``S V = 0``, in the
  frame's own axes (configuration-dependent in the world) or in world axes; holonomic when its
  free motions close under the Lie bracket (a hinge, a slider, a plane contact, a weld), else
  nonholonomic (a knife edge).
- :class:`LoopConnect` (3-D) and :class:`LoopWeld` (6-D): loop closures between two frames of one
  model (a ball joint, a rigid joint), also read from MJCF ``<equality>`` by
  :func:`loop_closures_from_mjcf`; with passive joints these model closed chains such as a Delta
  robot. :class:`AxisAlignment` (2-D) keeps two frames' axes parallel: with a :class:`LoopConnect`,
  a 5-row revolute loop joint.
- :class:`PointOnSphere` (1-D, holonomic): the origin stays on a sphere,
  ``H = |p - c| - rho``, ``A = n^T J_lwa[:3]``,
  ``b = n^T a_classical + |pdot_t|^2 / |p - c|`` (``n`` the outward normal, ``pdot_t`` the
  tangential velocity).

- :class:`PointOnSurface` (1-D): the origin stays on any conmech ``ParametricSurface``
  (signed distance from the closest point; the curvature form enters the bias) — one kernel
  (:func:`conmech.contact.solve.point_surface_row`), also in the compiled tree.
- :class:`SurfaceOnSurface` (1-D) and :class:`RollingOnSurface` (3-D, nonholonomic): a finger
  surface on a frame sliding or rolling on any fixed surface (the compiled common-normal solve of
  :mod:`conmech.contact.solve`), also in the compiled tree.
- :class:`FlatToolOnCylinder` (2-D): a flat tool along a generator of a cylinder (a line contact).
- :class:`FlatToolOnSphere` (1-D): Example 3's flat tool tangent to a sphere;
  :class:`PlanarContact` (3-D), :class:`ToolAxisAlongNormal` (2-D).

On models of revolute, prismatic, continuous and free-flyer joints, every constraint listed above
also runs in conmech's compiled tree (:func:`pack_tree`; the tests hold the two paths together to
round-off), the configuration of a free flyer moving on SE(3) by the tree's own tangent map and
exponential. What runs per call: models with other joints (spherical, planar, ...), loop closures to the world,
an axis alignment or rolling spheres whose first frame is on the world, a third surface (or surface
pair) on one model, and subclasses.

Mixing the spatial acceleration into a point constraint gives O(1) errors (the term
``omega x v``); the tests compare both against finite differences.
"""

from __future__ import annotations

import copy
import importlib.metadata
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .._jit import tree
from .._jit.tree import (
    flat_tool_rows,
    tree_constrained_dynamics,
    tree_plant_terms,
    tree_potential,
    tree_residual,
    tree_terms,
)
from ..contact.constraints import SurfaceContact
from ..control.operational_space import TaskState
from ..dynamics.constrained import ConstrainedDynamics
from ..dynamics.energy import potential_rows
from ..dynamics.system import ConstrainedSystem, DataViews, DynamicsTerms, PlantModel, SystemTerms
from ..errors import ShapeError
from ..geometry.se3 import cross3
from ..linalg import OK, as_vector, default_rcond

try:  # pragma: no cover - exercised when the extra is installed
    import pinocchio as pin
except ImportError:  # pragma: no cover
    pin = None

__all__ = ["example_robot_data_dir", "example_robots", "load_example_robot", "load_example_robot_visual",
           "PinocchioSystem", "PinocchioData", "PointFixed", "FrameWelded", "FrameMotion", "LoopConnect", "LoopWeld",
           "AxisAlignment", "RollingSpheres", "SurfaceOnSurface", "RollingOnSurface",
           "loop_closures_from_mjcf", "model_from_mjcf", "PointOnSphere", "PointOnSurface",
           "FlatToolOnSphere", "MovingFlatToolOnSphere", "PlanarContact", "ToolAxisAlongNormal", "FlatToolOnCylinder",
           "cylinder_parameters",
           "solve_frame_pose", "pack_tree", "scaled_masses", "check_frame", "FrameTask"]

_ROBOTS = {"ur5": "ur_description/urdf/ur5_robot.urdf", "panda": "panda_description/urdf/panda.urdf"}


def _require():
    if pin is None:
        raise ImportError("the Pinocchio backend needs the 'pinocchio' extra: pip install 'conmech[pinocchio]'")


def example_robot_data_dir() -> Path:
    """The ``robots`` folder that the ``example-robot-data`` package installs (located from the
    package's own file list, never a fixed path)."""
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError as exc:
        raise ImportError("example-robot-data is not installed: pip install 'conmech[pinocchio]'") from exc
    for f in dist.files or ():
        s = str(f)
        if s.endswith("robots/ur_description/urdf/ur5_robot.urdf"):
            return Path(dist.locate_file(s)).parents[2]
    raise FileNotFoundError("example-robot-data is installed but its robots folder was not found")


def example_robots() -> dict[str, str]:
    """Every robot of example-robot-data by name -> its URDF (relative to
    :func:`example_robot_data_dir`): the file's stem without a ``_robot`` suffix (``ur10_robot.urdf``
    is ``"ur10"``, and is preferred to a plain ``ur10.urdf``); ``"ur5"`` and ``"panda"`` as in
    :func:`load_example_robot`."""
    root = example_robot_data_dir()
    files = sorted(p.relative_to(root).as_posix() for p in root.glob("*/urdf/*.urdf"))
    out = {}
    for f in sorted(files, key=lambda f: not Path(f).stem.endswith("_robot")):  # X_robot.urdf first
        stem = Path(f).stem
        out.setdefault(stem[:-6] if stem.endswith("_robot") else stem, f)
    out.update(_ROBOTS)
    return dict(sorted(out.items()))


def load_example_robot(name: str, *, floating: bool = False):
    """A Pinocchio model of an example-robot-data robot, by name (:func:`example_robots`): e.g.
    "ur5" (frame ``tool0``), "ur10", "z1", "xarm7", "so100", or "panda" (7-DOF: the two finger
    joints locked with ``buildReducedModel``; frame ``panda_hand_tcp``); with ``floating`` on a
    free-flyer root joint (a legged robot or humanoid: "go1", "anymal", "g1_29dof_rev_1_0", ...;
    ``nq = nv + 1``, the base's pose first in ``q`` as position and quaternion ``(x, y, z, w)``),
    else with a fixed base.

    Raises
    ------
    KeyError
        For an unknown name (the message lists the known ones).
    """
    _require()
    robots = example_robots()
    if name not in robots:
        raise KeyError(f"unknown robot {name!r}; example-robot-data has: {', '.join(sorted(robots))} (or pass a URDF "
                       f"path: system.urdf in a scenario, pinocchio.buildModelFromUrdf in Python)")
    try:
        path = str(example_robot_data_dir() / robots[name])
        model = pin.buildModelFromUrdf(path, pin.JointModelFreeFlyer()) if floating else pin.buildModelFromUrdf(path)
    except ValueError as exc:
        raise ValueError(f"robot {name!r}: its URDF ({robots[name]}) does not load in Pinocchio: {exc}") from None
    if name == "panda":
        lock = [model.getJointId(j) for j in ("panda_finger_joint1", "panda_finger_joint2")]
        model = pin.buildReducedModel(model, lock, pin.neutral(model))
    return model


def load_example_robot_visual(name: str):
    """The visual ``pinocchio.GeometryModel`` of an example-robot-data arm (its URDF's visual
    meshes) that matches :func:`load_example_robot` — for the panda, reduced with the same
    locked finger joints (``buildReducedModel``, so the fingers' meshes ride on the hand) — for
    :func:`conmech.viewer.pinocchio_bodies`.

    Parameters
    ----------
    name : str
        A name of :func:`example_robots`.
    """
    _require()
    robots = example_robots()
    if name not in robots:
        raise KeyError(f"unknown robot {name!r}; example-robot-data has: {', '.join(robots)}")
    root = example_robot_data_dir()
    urdf = str(root / robots[name])
    full = pin.buildModelFromUrdf(urdf)
    geom = pin.buildGeomFromUrdf(full, urdf, pin.GeometryType.VISUAL, package_dirs=[str(root.parents[1])])
    if name == "panda":
        lock = [full.getJointId(j) for j in ("panda_finger_joint1", "panda_finger_joint2")]
        _, geom = pin.buildReducedModel(full, geom, lock, pin.neutral(full))
    return geom


class _FrameConstraint:
    """A constraint on a frame: ``rows_bias(model, data, v, cdata) -> (A (size, n), b (size,))`` and
    ``residual(model, data, cdata)`` — ``(size,)`` for a holonomic one, ``(0,)`` for a nonholonomic
    one — read a ``pinocchio.Data`` after ``computeAllTerms``; ``cdata`` is the constraint's own slot
    of the system's data (:meth:`create_data`)."""

    size = 0
    holonomic = True

    def __init__(self, frame: str):
        self.frame = frame

    def create_data(self):
        """This constraint's warm starts (None: it keeps none)."""
        return None

    def bind(self, model):
        check_frame(model, self.frame)
        self.fid = model.getFrameId(self.frame)


def check_frame(model, frame: str) -> None:
    """Raise a ``KeyError`` naming the frames that exist (closest names first) when the Pinocchio
    ``model`` has no frame called ``frame``.

    Parameters
    ----------
    model : pinocchio.Model
    frame : str
    """
    if model.existFrame(frame):
        return
    import difflib

    names = [f.name for f in model.frames if f.name != "universe"]
    close = difflib.get_close_matches(frame, names, n=3, cutoff=0.5)
    hint = f"did you mean {', '.join(repr(c) for c in close)}? " if close else ""
    raise KeyError(f"frame {frame!r} is not in the model {model.name!r}; {hint}its frames: {', '.join(names)}")


class PointFixed(_FrameConstraint):
    """The origin of ``frame`` stays at ``target`` (world) — 3 rows in the frame's axes
    (``A = J_local[:3]``), and ``H = R^T (p - target)`` in the same axes."""

    size = 3

    def __init__(self, frame: str, target):
        super().__init__(frame)
        self.target = np.asarray(target, float)

    def rows_bias(self, model, data, v, cdata=None):
        J = pin.getFrameJacobian(model, data, self.fid, pin.ReferenceFrame.LOCAL)[:3]
        a = pin.getFrameClassicalAcceleration(model, data, self.fid, pin.ReferenceFrame.LOCAL).linear
        return J, a

    def residual(self, model, data, cdata=None):
        # in the frame's axes, as the rows: dH/dt = A v where H = 0, so the projection's Gauss-Newton
        # steps and Baumgarte's beta^2 H are in the rows' coordinates (|H| is the world distance)
        X = data.oMf[self.fid]
        return X.rotation.T @ (X.translation - self.target)


class FrameWelded(_FrameConstraint):
    """``frame`` keeps the placement ``target`` — 6 rows (log of the error).

    ``target`` is a ``pinocchio.SE3`` or 6 floats: the world position [m] and the orientation as
    roll, pitch, yaw [rad] (``R = R_z(yaw) R_y(pitch) R_x(roll)``)."""

    size = 6

    def __init__(self, frame: str, target):
        super().__init__(frame)
        self.target = _placement(target)

    def rows_bias(self, model, data, v, cdata=None):
        J = pin.getFrameJacobian(model, data, self.fid, pin.ReferenceFrame.LOCAL)
        a = pin.getFrameAcceleration(model, data, self.fid, pin.ReferenceFrame.LOCAL).vector
        return J, a

    def residual(self, model, data, cdata=None):
        return pin.log6(self.target.actInv(data.oMf[self.fid])).vector


def _placement(target, name: str = "target"):
    """A ``pinocchio.SE3`` (a copy: ``data.oMf[i]`` is a view into live data) from an SE3 or from 6
    floats (x, y, z, roll, pitch, yaw)."""
    if isinstance(target, pin.SE3):
        return target.copy()
    try:
        x = np.asarray(target, dtype=float)
    except (TypeError, ValueError):
        x = np.zeros(0)
    if x.shape != (6,) or not np.all(np.isfinite(x)):
        raise ShapeError(f"{name} must be a pinocchio.SE3 or 6 finite floats (x, y, z, roll, pitch, yaw), got "
                         f"{target!r}")
    return pin.SE3(pin.rpy.rpyToMatrix(*x[3:]), x[:3])


class FrameMotion(_FrameConstraint):
    """The motion of ``frame`` restricted to a subspace, ``S V = 0`` — a frame constraint of any rank
    from 1 to 6 rows, given by its basis ``S`` (r, 6) on the twist ``V = (v, omega)``:

    - ``axes="local"``: ``V`` is the frame's twist in its own axes (``J_local v``), so the basis
      turns with the frame (a configuration-dependent basis in the world); ``A = S J_local``,
      ``b = S a`` with ``a`` the frame's spatial acceleration at zero joint acceleration (``J̇ v``);
    - ``axes="world"``: ``V`` is the origin's velocity and the angular velocity in world axes
      (``LOCAL_WORLD_ALIGNED``), a constant basis; ``A = S J_w``, ``b = S (a_o, alpha)`` with the
      origin's classical acceleration.

    The constraint is holonomic iff the free motions ``ker S`` close under the Lie bracket
    (:func:`conmech.geometry.se3.free_motions_defect`, Frobenius; in the frame's axes the bracket of
    se(3), in world axes that of R^3 x SO(3)). Then it holds the frame on ``target · exp(ker S)``
    with the residual ``H = S log6(target^-1 oMf)`` (local) or ``H = S (p - p_t, log(R R_t^T))``
    (world), and needs the ``target``. Otherwise (e.g. a knife edge, ``S = [[0, 1, 0, 0, 0, 0]]``
    local: no sideways slip) it is nonholonomic: the rows hold at velocity level, there is no
    residual, and it goes after the holonomic constraints.

    Examples (local axes): ``S = I_6`` a weld; the first three rows of ``I_6`` a fixed point (as
    :class:`PointFixed`); ``I_6`` without its last row a hinge about the frame's z axis through its
    origin (5 rows; the free motion ``omega_z``); rows ``v_z, omega_x, omega_y`` the tool plane
    z = 0 on a plane (as :class:`PlanarContact`); ``I_6`` without ``v_z`` and ``omega_z`` a
    cylindrical joint. The multipliers are the wrench on the frame in the basis: the frame feels the
    wrench ``S^T lambda`` (force [N], moment [N m]) in the same axes. Both paths (per call, and
    conmech's compiled tree, kind 16) use the same kernels
    (:func:`conmech._jit.tree.frame_motion_rows`, :func:`~conmech._jit.tree.frame_motion_residual`).

    Parameters
    ----------
    frame : str
    basis : array_like (r, 6)
        The restricted directions, full row rank, ``1 <= r <= 6``. It counts as holonomic when the
        bracket defect of the basis scaled to a largest singular value of 1 is at most 1e-9.
    axes : {"local", "world"}
    target : pinocchio.SE3 or array_like (6,), optional
        The placement the frame keeps up to its free motions (a holonomic one), as ``pinocchio.SE3``
        (copied) or ``(x, y, z, roll, pitch, yaw)`` [m, rad]; unused by a nonholonomic one.
    holonomic : bool, optional
        None (default): from the bracket test; False: hold an integrable one at velocity level only
        (no residual, no target needed). True asks for the test to pass.
    """

    def __init__(self, frame: str, basis, *, axes: str = "local", target=None, holonomic: bool | None = None):
        super().__init__(frame)
        from ..geometry.se3 import free_motions_defect

        try:
            S = np.array(basis, dtype=float, ndmin=2)
            got = f"shape {S.shape}"
        except (TypeError, ValueError):  # ragged rows, strings
            S, got = np.zeros((0, 0)), f"{basis!r}"
        if S.ndim != 2 or S.shape[1] != 6 or not 1 <= S.shape[0] <= 6 or not np.all(np.isfinite(S)):
            raise ShapeError(f"basis must be 1 to 6 finite rows of 6 (on the twist (v, omega)), got {got}")
        sv = np.linalg.svd(S, compute_uv=False)
        if sv[-1] <= 1e-9 * sv[0]:
            raise ValueError(f"basis rows are dependent (singular values {sv.tolist()}): give independent rows, e.g. "
                             f"the rows of an orthonormal basis of the restricted directions")
        if axes not in ("local", "world"):
            raise ValueError(f"axes must be 'local' (the frame's own axes) or 'world', got {axes!r}")
        self.basis, self.axes, self.size = S, axes, S.shape[0]
        self.defect = free_motions_defect(S / sv[0], world=axes == "world")
        integrable = self.defect <= 1e-9
        if holonomic and not integrable:
            raise ValueError(f"the free motions of this basis do not close under the Lie bracket (defect "
                             f"{self.defect:.3g}): the constraint is nonholonomic; pass holonomic=None or False")
        self.holonomic = integrable if holonomic is None else bool(holonomic)
        self.target = None if target is None else _placement(target)  # (validated whenever given)
        if self.holonomic:
            if target is None:
                raise ValueError("a holonomic FrameMotion needs target=: the frame's placement on the constraint "
                                 "(a pinocchio.SE3 or x, y, z, roll, pitch, yaw), e.g. data.oMf[frame] at the "
                                 "initial q (copied); or pass holonomic=False to hold it at velocity level only")
        self._world = 1 if axes == "world" else 0
        self._target = (np.zeros(12) if self.target is None else  # (the residual kernel's form, made once)
                        np.concatenate((np.asarray(self.target.rotation).ravel(), self.target.translation)))

    def target_vector(self) -> np.ndarray:
        """The target as 12 floats (rotation row-major, translation); zeros when there is none."""
        return self._target.copy()

    def rows_bias(self, model, data, v, cdata=None):
        lo = pin.ReferenceFrame.LOCAL
        A, b = np.empty((self.size, model.nv)), np.empty(self.size)
        tree.frame_motion_rows(np.array(data.oMf[self.fid].rotation), np.array(pin.getFrameJacobian(model, data,
                               self.fid, lo)), np.array(pin.getFrameVelocity(model, data, self.fid, lo).vector),
                               np.array(pin.getFrameAcceleration(model, data, self.fid, lo).vector), self._world,
                               self.basis.ravel(), self.size, A, b)
        return A, b

    def residual(self, model, data, cdata=None):
        if not self.holonomic:
            return np.zeros(0)
        X = data.oMf[self.fid]
        H = np.empty(self.size)
        tree.frame_motion_residual(np.array(X.rotation), np.array(X.translation), self._target, self._world,
                                   self.basis.ravel(), self.size, H)
        return H


def _anchor_rows(model, data, fid, r):
    """World-aligned terms of frame ``fid`` at zero joint acceleration: the velocity rows (3, n) and
    classical acceleration (3,) of its material point at the world offset ``r`` from its origin
    (``v_p = v_o + omega x r``, ``a_p = a_o + alpha x r + omega x (omega x r)``), then its angular
    rows (3, n), angular acceleration ``alpha`` and angular velocity ``omega`` (3,)."""
    lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    J = pin.getFrameJacobian(model, data, fid, lwa)
    w = pin.getFrameVelocity(model, data, fid, lwa).angular
    acc = pin.getFrameClassicalAcceleration(model, data, fid, lwa).linear
    alpha = pin.getFrameAcceleration(model, data, fid, lwa).angular
    rows = J[:3] - pin.skew(r) @ J[3:]
    return rows, acc + cross3(alpha, r) + cross3(w, cross3(w, r)), J[3:], alpha, w


def _world_terms(model, data, fid):
    """A frame's origin (3,), Jacobian (6, n), velocity (6,) and accelerations at zero joint
    acceleration (the origin's classical one, the angular one) in world axes
    (``LOCAL_WORLD_ALIGNED``), as :func:`conmech._jit.tree.world_frame_terms` gives them in the
    compiled tree."""
    lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    C = np.concatenate((pin.getFrameClassicalAcceleration(model, data, fid, lwa).linear,
                        pin.getFrameAcceleration(model, data, fid, lwa).angular))
    return (np.array(data.oMf[fid].translation), np.array(pin.getFrameJacobian(model, data, fid, lwa)),
            np.array(pin.getFrameVelocity(model, data, fid, lwa).vector), C)


def _neutral_placements(model):
    """The frames' world placements at the model's neutral configuration (``data.oMf``), where
    the loop closures' default anchors and placements are taken (MuJoCo's ``qpos0``)."""
    d = model.createData()
    pin.framesForwardKinematics(model, d, pin.neutral(model))
    return d.oMf


class _FramePair(_FrameConstraint):
    """A constraint between ``frame`` and a second frame ``other`` (``"universe"``: the world)."""

    def __init__(self, frame: str, other: str):
        super().__init__(frame)
        self.other = other

    def bind(self, model):
        super().bind(model)
        check_frame(model, self.other)
        self.fid_b = model.getFrameId(self.other)


def _point(x, name: str) -> np.ndarray:
    a = as_vector(x, name, 3)
    if a.ndim != 1:
        raise ShapeError(f"{name} must be one point of shape (3,), got shape {a.shape}")
    return a.copy()


class LoopConnect(_FramePair):
    """A loop closure: a point of ``frame`` and a point of ``other`` coincide — 3 holonomic rows
    (a ball joint closing a kinematic loop, MJCF's ``<equality><connect/>``).

    ``H = p_a - p_b`` (world, [m]) with ``p_a = o_a + R_a anchor`` and ``p_b = o_b + R_b
    other_anchor``; ``A = J_a - J_b`` (the points' world velocity rows) and ``b`` the difference of
    their classical accelerations at zero joint acceleration, so ``A qdd + b`` is ``d^2 H / dt^2``
    exactly (eq. 3).

    Parameters
    ----------
    frame, other : str
        The two frames (``other`` may be ``"universe"``: a point fixed in the world).
    anchor : array_like (3,)
        The point in ``frame``'s axes [m].
    other_anchor : array_like (3,), optional
        The point in ``other``'s axes [m]; default: where ``anchor`` lies at the model's neutral
        configuration (MuJoCo's convention: the loop is closed at ``qpos0``).
    """

    size = 3

    def __init__(self, frame: str, other: str, anchor=(0.0, 0.0, 0.0), other_anchor=None):
        super().__init__(frame, other)
        self.anchor = _point(anchor, "anchor")
        self.other_anchor = None if other_anchor is None else _point(other_anchor, "other_anchor")

    def bind(self, model):
        super().bind(model)
        if self.other_anchor is None:  # derived for this model (a second model derives its own)
            oMf = _neutral_placements(model)
            self._anchor_b = oMf[self.fid_b].actInv(oMf[self.fid] * self.anchor)
        else:
            self._anchor_b = self.other_anchor

    def _offsets(self, data):
        return data.oMf[self.fid].rotation @ self.anchor, data.oMf[self.fid_b].rotation @ self._anchor_b

    def rows_bias(self, model, data, v, cdata=None):
        ra, rb = self._offsets(data)
        Ja, aa = _anchor_rows(model, data, self.fid, ra)[:2]
        Jb, ab = _anchor_rows(model, data, self.fid_b, rb)[:2]
        return Ja - Jb, aa - ab

    def residual(self, model, data, cdata=None):
        return (data.oMf[self.fid] * self.anchor) - (data.oMf[self.fid_b] * self._anchor_b)


class RollingSpheres(_FramePair):
    """Two spheres rolling on each other without slipping (Montana's point contact with friction,
    no spin resistance: MuJoCo's ``condim 3``) — 3 rows at the current contact point,
    nonholonomic.

    The spheres are centred on the origins of ``frame`` (radius ``radius``) and ``other`` (radius
    ``other_radius``). With ``d = |o_a - o_b|`` and the normal ``n = (o_a - o_b) / d``, the contact
    point is ``p = o_b + r_b n``. The rows are the velocity of ``frame``'s material point at ``p``
    relative to ``other``'s, ``A v = v_a(p) - v_b(p)`` (world): the normal row is ``d/dt (d - r_a -
    r_b)`` (holonomic in itself), the two tangential ones — no slip — are not integrable, because
    ``p`` moves on both bodies as they roll. With ``pdot = v_b + r_b ndot``, ``ndot = (I - n n^T)
    (v_a - v_b) / d`` the rate of the contact point, the bias is::

        b = a_a(p) - a_b(p) + omega_a x (pdot - v_a(p)) - omega_b x (pdot - v_b(p))

    (``a_x(p)`` the material points' classical accelerations at zero joint acceleration), so that
    ``A qdd + b = d/dt (A v)``. The multipliers are the world force on ``frame``'s sphere at the
    contact [N], minus that on ``other``'s (as :class:`LoopConnect`'s); the residual is the gap
    ``d - r_a - r_b`` (:meth:`gap`).

    With ``spin=False`` (a soft finger: rolling without slipping or spinning, 4 rows, MuJoCo's
    ``condim 4``) a fourth row forbids the relative spin about the normal, ``n . (omega_a -
    omega_b) = 0``, with the bias ``ndot . (omega_a - omega_b) + n . (alpha_a - alpha_b)``; its
    multiplier is the torque about the normal on ``frame``'s sphere [N m].

    Parameters
    ----------
    frame, other : str
        The frames at the two spheres' centres.
    radius, other_radius : float
        Their radii [m].
    spin : bool
        Whether the spheres may spin about the normal (3 rows, default) or not (4 rows).
    """

    size = 3
    holonomic = False

    def __init__(self, frame: str, radius: float, other: str, other_radius: float, *, spin: bool = True):
        super().__init__(frame, other)
        for name, r in (("radius", radius), ("other_radius", other_radius)):
            if not (math.isfinite(r) and r > 0.0):
                raise ValueError(f"RollingSpheres {name} must be a positive number of metres, got {r!r}")
        self.radius, self.other_radius = float(radius), float(other_radius)
        self.spin = bool(spin)
        self.size = 3 if self.spin else 4

    def _geometry(self, data):
        oa, ob = data.oMf[self.fid].translation, data.oMf[self.fid_b].translation
        diff = oa - ob
        d = math.sqrt(float(diff @ diff))
        if d == 0.0:
            raise ValueError(f"RollingSpheres {self.frame!r}-{self.other!r}: the centres coincide; no contact normal")
        n = diff / d
        return oa, ob, d, n, ob + self.other_radius * n

    def contact_point(self, data) -> tuple[np.ndarray, np.ndarray]:
        """``(p, n)``: the contact point and the normal from ``other`` toward ``frame`` (world), from a
        ``pinocchio.Data`` after the frame placements."""
        geometry = self._geometry(data)
        return geometry[4], geometry[3]

    def rows_bias(self, model, data, v, cdata=None):
        self._geometry(data)  # (refuses coincident centres)
        A, b = np.empty((self.size, model.nv)), np.empty(self.size)
        tree.rolling_spheres_rows(*_world_terms(model, data, self.fid), *_world_terms(model, data, self.fid_b),
                                  self.radius, self.other_radius, self.size, A, b)
        return A, b

    def gap(self, data) -> float:
        """``d - r_a - r_b`` [m] (negative: penetration) from a ``pinocchio.Data`` after the frame
        placements."""
        return self._geometry(data)[2] - self.radius - self.other_radius

    def residual(self, model, data, cdata=None):
        return np.zeros(0)  # no holonomic rows (the gap: gap())


class LoopWeld(_FramePair):
    """A loop closure: ``other`` keeps a fixed placement relative to ``frame`` — 6 holonomic rows
    (MJCF's ``<equality><weld/>``).

    With the target placement ``X`` of ``other`` in ``frame`` (position ``t``, rotation ``R_X``)::

        H = (o_a + R_a t - o_b,  log(R_a R_X R_b^T))        (world, [m] and [rad])

    (``frame`` minus ``other``, as :class:`LoopConnect`). The rows are the velocity of the point
    of ``frame`` at ``R_a t`` relative to ``other``'s origin, and ``omega_a - omega_b``;
    ``A qdd + b`` equals ``d^2 H / dt^2`` (eq. 3) where ``H = 0`` — the angular rows are the
    derivative of the error's rotation vector only there, and the bias holds
    ``-omega_a x omega_b``, the rate of ``omega_a - E omega_b`` at ``E = I``. Projection or
    Baumgarte stabilization keeps the motion there.

    Parameters
    ----------
    frame, other : str
        The two frames (``other`` may be ``"universe"``).
    placement : pinocchio.SE3, optional
        ``X``; default the relative placement at the model's neutral configuration.
    """

    size = 6

    def __init__(self, frame: str, other: str, placement=None):
        super().__init__(frame, other)
        self.placement = placement

    def bind(self, model):
        super().bind(model)
        if self.placement is None:  # derived for this model
            oMf = _neutral_placements(model)
            self._X = oMf[self.fid].actInv(oMf[self.fid_b])
        else:
            self._X = self.placement

    def rows_bias(self, model, data, v, cdata=None):
        r = data.oMf[self.fid].rotation @ self._X.translation
        Ja, aa, Wa, alpha_a, wa = _anchor_rows(model, data, self.fid, r)
        Jb, ab, Wb, alpha_b, wb = _anchor_rows(model, data, self.fid_b, np.zeros(3))
        return np.vstack([Ja - Jb, Wa - Wb]), np.concatenate([aa - ab, alpha_a - alpha_b - cross3(wa, wb)])

    def residual(self, model, data, cdata=None):
        Xa, Xb = data.oMf[self.fid], data.oMf[self.fid_b]
        target = Xa * self._X
        return np.concatenate([target.translation - Xb.translation, pin.log3(target.rotation @ Xb.rotation.T)])


class AxisAlignment(_FramePair):
    """An axis of ``frame`` stays parallel to an axis of ``other`` — 2 holonomic rows; with a
    :class:`LoopConnect` of the same frames it is a revolute joint closing a loop (5 rows: the
    "hinge" constraint), with ``other = "universe"`` an axis held in a fixed direction.

    With ``x_i = R_a e_i`` (``e_1, e_2`` orthonormal and normal to the axis ``u_a`` in ``frame``)
    and ``z = R_b u_b``: ``H_i = x_i . z``. Both rotate with their frames, so
    ``dH_i/dt = (omega_a - omega_b) . w_i`` with ``w_i = x_i x z``: ``A_i = w_i^T (J_omega,a -
    J_omega,b)`` and ``b_i = (alpha_a - alpha_b) . w_i + (omega_a - omega_b) . dw_i/dt`` at zero joint
    acceleration — exact everywhere (eq. 3), not only where ``H = 0``. (``H = 0`` holds for
    anti-parallel axes too: start the motion with the axes parallel.)

    Parameters
    ----------
    frame, other : str
        The two frames (``other`` may be ``"universe"``).
    axis, other_axis : array_like (3,)
        The axes in each frame's own axes (default both z); normalized.
    """

    size = 2

    def __init__(self, frame: str, other: str = "universe", axis=(0.0, 0.0, 1.0), other_axis=(0.0, 0.0, 1.0)):
        super().__init__(frame, other)
        u = _point(axis, "axis")
        ub = _point(other_axis, "other_axis")
        for name, x in (("axis", u), ("other_axis", ub)):
            if not np.linalg.norm(x) > 0.0:
                raise ValueError(f"{name} must be a non-zero vector, got {x}")
        self.axis, self.other_axis = u / np.linalg.norm(u), ub / np.linalg.norm(ub)
        # e_1, e_2: an orthonormal basis of the plane normal to the axis (from its SVD)
        self._normals = np.linalg.svd(self.axis[None, :])[2][1:]

    def _vectors(self, data):
        return data.oMf[self.fid].rotation @ self._normals.T, data.oMf[self.fid_b].rotation @ self.other_axis

    def rows_bias(self, model, data, v, cdata=None):
        X, z = self._vectors(data)
        _, _, Wa, alpha_a, wa = _anchor_rows(model, data, self.fid, np.zeros(3))
        _, _, Wb, alpha_b, wb = _anchor_rows(model, data, self.fid_b, np.zeros(3))
        alpha = alpha_a - alpha_b
        zdot = cross3(wb, z)
        A, b = np.empty((2, model.nv)), np.empty(2)
        for i in range(2):
            x = X[:, i]
            w = cross3(x, z)
            wdot = cross3(cross3(wa, x), z) + cross3(x, zdot)
            A[i] = w @ (Wa - Wb)
            b[i] = alpha @ w + (wa - wb) @ wdot
        return A, b

    def residual(self, model, data, cdata=None):
        X, z = self._vectors(data)
        return X.T @ z


def model_from_mjcf(text: str):
    """Pinocchio's model (``pinocchio.buildModelFromMJCF``) of MJCF ``text`` (Pinocchio's parser
    reads files: the text goes through a temporary one)."""
    import tempfile

    _require()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "model.xml"
        path.write_text(str(text))
        return pin.buildModelFromMJCF(str(path))


def loop_closures_from_mjcf(path) -> list[_FrameConstraint]:
    """The ``<equality>`` loop closures of an MJCF file (or MJCF text, starting with ``<``) as
    conmech constraints on the Pinocchio model that ``pinocchio.buildModelFromMJCF`` builds from
    it (its frames are the bodies' names).

    ``<connect body1 body2 anchor/>`` becomes :class:`LoopConnect` (``anchor`` in ``body1``, the
    point of ``body2`` where it lies at ``qpos0``); ``<weld body1 body2 [relpose]/>`` becomes
    :class:`LoopWeld` (``relpose`` = position and quaternion ``w x y z`` of ``body2`` in ``body1``;
    default the relative placement at ``qpos0``). A missing ``body2`` (or ``"world"``) is the world.
    Inactive equalities (``active="false"``) are skipped; ``solref``/``solimp`` are ignored —
    conmech's constraints are exact. ``qpos0`` is Pinocchio's neutral configuration, so joints with a
    ``ref`` are refused. (Pinocchio's MJCF parser reads only the first top-level body of
    ``<worldbody>``: wrap a model of several in one root body, as
    :func:`conmech.backends.delta.delta_mjcf` does, and give a scene with free bodies — which
    MuJoCo wants at the top level — to Pinocchio through
    :func:`conmech.backends.mjcf.pinocchio_mjcf`.)

    Raises
    ------
    ValueError
        For an equality conmech cannot read (site-based connect/weld, joint, tendon and flex
        equalities; a weld with both ``relpose`` and an ``anchor``), or a joint with a ``ref``,
        naming it.
    """
    import xml.etree.ElementTree as ET

    text = str(path)
    root = ET.fromstring(text) if text.lstrip().startswith("<") else ET.parse(text).getroot()
    where = "the MJCF text" if text.lstrip().startswith("<") else text
    for j in root.iter("joint"):
        if float(j.get("ref", "0")) != 0.0:
            raise ValueError(f"joint {j.get('name') or j.get('class') or ''!r} in {where} has ref = {j.get('ref')}: "
                             f"MuJoCo's qpos0 would differ from Pinocchio's neutral configuration, where conmech "
                             f"closes the loops; remove the ref (measure the joint from the assembled pose)")
    out: list[_FrameConstraint] = []
    for eq in root.iter("equality"):
        for e in eq:
            if e.get("active", "true").lower() == "false":
                continue
            label = f"<{e.tag}{' name=' + repr(e.get('name')) if e.get('name') else ''}> in {where}"
            if e.tag not in ("connect", "weld") or e.get("site1") or e.get("site2"):
                raise ValueError(f"{label}: only body-based <connect> and <weld> equalities are loop closures "
                                 f"conmech reads")
            b1, b2 = e.get("body1"), e.get("body2") or "universe"
            if b1 is None:
                raise ValueError(f"{label}: body1 is required")
            b1, b2 = ("universe" if b == "world" else b for b in (b1, b2))
            anchor = np.array(e.get("anchor", "0 0 0").split(), float)
            if anchor.shape != (3,):
                raise ValueError(f"{label}: anchor must be 3 numbers, got {e.get('anchor')!r}")
            if e.tag == "connect":
                out.append(LoopConnect(b1, b2, anchor))
            else:
                rel = e.get("relpose")
                placement = None
                if rel is not None:
                    x = np.array(rel.split(), float)
                    if x.shape != (7,):
                        raise ValueError(f"{label}: relpose must be 7 numbers (pos, quat w x y z), got {rel!r}")
                    if np.any(x[3:] != 0.0) and np.any(anchor != 0.0):
                        raise ValueError(f"{label}: a weld with both relpose and an anchor is not read; give the "
                                         f"relative pose of body2's origin (anchor 0)")
                    if np.any(x[3:] != 0.0):  # MuJoCo: a zero quaternion means "as at qpos0"
                        quat = pin.Quaternion(x[3], x[4], x[5], x[6]).normalized()
                        placement = pin.SE3(quat.matrix(), x[:3])
                # MuJoCo's weld keeps body2 in body1; LoopWeld keeps `other` in `frame`
                out.append(LoopWeld(b1, b2, placement))
    return out


class PointOnSphere(_FrameConstraint):
    """The origin of ``frame`` stays on the sphere (centre, radius) — 1 holonomic row,
    ``H = |p - c| - rho``, ``A = n^T J_p``, ``b = n^T a_p + |pdot_t|^2 / |p - c|`` (one kernel,
    :func:`conmech._jit.tree.point_sphere_terms`, also in the compiled tree)."""

    size = 1

    def __init__(self, frame: str, center, radius: float):
        super().__init__(frame)
        self.center = _point(center, "center")
        self.radius = float(radius)
        if not (math.isfinite(self.radius) and self.radius > 0.0):
            raise ValueError(f"radius must be a positive finite length [m], got {radius!r}")

    def _terms(self, p, pd, pa):
        out = np.empty(5)
        tree.point_sphere_terms(np.ascontiguousarray(p, dtype=float), np.ascontiguousarray(pd, dtype=float),
                                np.ascontiguousarray(pa, dtype=float), self.center, self.radius, out)
        return out

    def rows_bias(self, model, data, v, cdata=None):
        lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        J = pin.getFrameJacobian(model, data, self.fid, lwa)[:3]
        a = pin.getFrameClassicalAcceleration(model, data, self.fid, lwa).linear
        out = self._terms(data.oMf[self.fid].translation, J @ np.asarray(v, dtype=float), a)
        return (out[1:4] @ J)[None, :], out[4:5].copy()

    def residual(self, model, data, cdata=None):
        z = np.zeros(3)
        return self._terms(data.oMf[self.fid].translation, z, z)[:1].copy()


class PointOnSurface(_FrameConstraint):
    """The origin of ``frame`` stays on any conmech surface (1 holonomic row).

    The surface ``c(alpha)`` (a :class:`conmech.contact.surfaces.ParametricSurface`) is placed in
    the world by ``x = R_s c + p_s``. H is the signed distance along the surface's normal z (its
    Gauss frame's third axis), from the closest point ``alpha*`` (Gauss–Newton on
    ``|p - c(alpha)|^2``, warm-started at the last solution)::

        H = n . (p - c(alpha*)),   A = n^T J_p,
        b = n^T a_p + t^T K (I + H K)^-1 t,   t = (x . pdot, y . pdot)

    with ``J_p``, ``a_p`` the point's world-aligned Jacobian and classical acceleration and K the
    curvature form at ``alpha*`` (the Hessian of the distance function in the tangent frame; for a
    sphere ``K = I / rho`` and the bias is :class:`PointOnSphere`'s ``|pdot_t|^2 / |p - c|``).

    Parameters
    ----------
    frame : str
    surface : ParametricSurface
    alpha0 : array_like (2,)
        Initial guess of the closest point's parameters.
    rotation, position : the surface's placement in the world (default identity).
    max_distance : float
        Largest accepted ``|H|`` [m]: beyond it the closest-point map is not trusted
        (``ChartDomainError``); keep it below the smallest radius of curvature.
    """

    size = 1

    def __init__(self, frame: str, surface, alpha0=(0.0, 0.0), *, rotation=None, position=(0.0, 0.0, 0.0),
                 max_distance: float = 0.05):
        super().__init__(frame)
        self.surface = surface
        self.alpha0 = np.asarray(alpha0, float).copy()
        if self.alpha0.shape != (2,):
            raise ShapeError(f"alpha0 must have shape (2,), got {self.alpha0.shape}")
        self.R = np.eye(3) if rotation is None else np.asarray(rotation, float)
        self.p0 = np.asarray(position, float)
        if self.R.shape != (3, 3) or not np.allclose(self.R.T @ self.R, np.eye(3), atol=1e-10):
            raise ValueError(f"rotation must be a 3x3 rotation matrix, got {self.R}")
        self.max_distance = float(max_distance)

    def create_data(self):
        """The warm start of the closest-point solve: ``alpha`` (2,), updated by every solve."""
        return self.alpha0.copy()

    def point_params(self) -> np.ndarray:
        """The :data:`conmech.contact.solve.POINT_PARAMS` floats of the compiled row: the surface's
        placement, the start ``alpha0``, the solve's tolerance and iterations, ``max_distance``."""
        return np.concatenate((self.R.ravel(), self.p0, self.alpha0, [1e-14, 60.0, self.max_distance]))

    def kernel_bindings(self, warm: bool = False) -> dict:
        """``point_surface`` of the compiled tree: this surface's
        :func:`~conmech.contact.solve.point_surface_row` (with ``warm``, the form that keeps its
        solution in the parameters: the simulator's own copy)."""
        key = "_bindings_warm" if warm else "_bindings"
        if key not in self.__dict__:
            from ..contact.solve import point_surface_row, point_surface_row_warm

            k = point_surface_row_warm if warm else point_surface_row
            self.__dict__[key] = {"point_surface": k.specialize(obj_geometry=self.surface.geometry_kernel())}
        return self.__dict__[key]

    def _solve(self, p, pd, pa, warm):
        """The compiled row at a world point (its velocity, classical acceleration): ``(out (5,),
        alpha (2,))``; ``warm`` (2,) starts it and receives the solution."""
        from ..contact.solve import GAP_EXCEEDED, NO_CONVERGENCE, OUT_OF_DOMAIN
        from ..errors import ChartDomainError

        if "_params" not in self.__dict__:
            self.__dict__["_params"] = self.point_params()
        sp = self.__dict__["_params"].copy()  # the kernel writes its solution here
        if warm is not None:
            sp[12:14] = warm
        out = np.empty(5)
        st = self.kernel_bindings(warm=True)["point_surface"](np.ascontiguousarray(p, dtype=float),
                                                              np.ascontiguousarray(pd, dtype=float),
                                                              np.ascontiguousarray(pa, dtype=float), sp, out)
        S = self.surface
        if st == GAP_EXCEEDED:
            raise ChartDomainError(f"the point is {out[0]:.4g} m from {S.name}, beyond max_distance = "
                                   f"{self.max_distance} m (the closest-point map is not trusted there)")
        if st == OUT_OF_DOMAIN:
            raise ChartDomainError(f"the closest point on {S.name} (solved from alpha = {sp[12:14]}) is outside its "
                                   f"parametrization's domain; start alpha0 on the side the point is on")
        if st != 0:
            raise ChartDomainError(f"closest point on {S.name} did not converge for p = {p} "
                                   f"({'no convergence' if st == NO_CONVERGENCE else 'not finite'}); the point is "
                                   f"too far from the surface or alpha0 is a poor guess")
        if warm is not None:
            warm[:] = sp[12:14]
        return out, sp[12:14].copy()

    def closest(self, p, warm=None) -> tuple[np.ndarray, np.ndarray, float]:
        """(alpha*, Gauss frame [x y z] in the world, signed distance) for a world point p — the
        compiled row's Gauss–Newton solve (:func:`conmech.contact.solve.point_surface_row`).

        Parameters
        ----------
        p : array_like (3,)
            The world point.
        warm : ndarray (2,), optional
            Warm start (from :meth:`create_data`), overwritten with the solution; without it the
            solve starts at ``alpha0``.
        """
        out, a = self._solve(p, np.zeros(3), np.zeros(3), warm)
        return a, self.R @ self.surface.frame(a), float(out[0])

    def rows_bias(self, model, data, v, cdata=None):
        lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        J = pin.getFrameJacobian(model, data, self.fid, lwa)[:3]
        acc = pin.getFrameClassicalAcceleration(model, data, self.fid, lwa).linear
        out, _ = self._solve(data.oMf[self.fid].translation, J @ np.asarray(v, dtype=float), acc, cdata)
        return (out[1:4] @ J)[None, :], out[4:5].copy()

    def residual(self, model, data, cdata=None):
        out, _ = self._solve(data.oMf[self.fid].translation, np.zeros(3), np.zeros(3), cdata)
        return out[:1].copy()


class SurfaceOnSurface(_FrameConstraint):
    """A finger surface fixed to ``frame`` slides on an object surface fixed in the world — any two
    conmech surfaces (eq. 26): one holonomic row, the arm form of
    :class:`conmech.contact.constraints.SurfaceContact`.

    With ``V = J v`` the frame's body twist (Pinocchio's ``LOCAL`` Jacobian) and ``r`` the contact's
    normal row on it (:meth:`conmech.contact.montana.ContactPair.contact`, the compiled
    common-normal solve)::

        H = gap,   A = r J,   b = r (Jdot v) + rdot V

    ``Jdot v`` is the frame's spatial acceleration at zero joint acceleration.

    Parameters
    ----------
    frame : str
    obj, finger : ParametricSurface
        The object surface (in its frame, placed in the world by ``rotation``, ``position``) and the
        finger surface in ``frame``'s coordinates (its outward normal towards the object).
    seed : array_like (4,) or (5,)
        ``(alpha_o, alpha_f[, psi])`` near the contact: where the solve starts without data.
    rotation, position
        The object frame's placement in the world (default identity).
    """

    size = 1
    _rows = slice(0, 1)

    def __init__(self, frame: str, obj, finger, seed=None, *, rotation=None, position=(0.0, 0.0, 0.0)):
        super().__init__(frame)
        self.contact = SurfaceContact(obj, finger, rotation=rotation, position=position, seed=seed)

    def create_data(self):
        """The warm start of the contact solve, ``alpha`` (4,)."""
        return self.contact.create_data()

    def kernel_bindings(self, warm: bool = False) -> dict:
        """``surface_rows`` and ``surface_gap`` of the compiled tree: this pair's
        :func:`~conmech.contact.solve.surface_body_rows` and
        :func:`~conmech.contact.solve.surface_body_gap` (with ``warm``, the forms that keep each
        solution in the parameters: the simulator's own copy)."""
        key = "_bindings_warm" if warm else "_bindings"
        if key not in self.__dict__:
            self.__dict__[key] = self.contact.kernel_bindings(warm=warm)
        return self.__dict__[key]

    def state(self, model, data, v, cdata=None):
        """The :class:`~conmech.contact.montana.ContactState` of the frame's placement and twist."""
        X = data.oMf[self.fid]
        J = pin.getFrameJacobian(model, data, self.fid, pin.ReferenceFrame.LOCAL)
        return self.contact.contact_at(X.rotation, X.translation, None if v is None else J @ v, cdata), J

    def rows_bias(self, model, data, v, cdata=None):
        cs, J = self.state(model, data, v, cdata)
        acc = pin.getFrameAcceleration(model, data, self.fid, pin.ReferenceFrame.LOCAL).vector
        r = cs.rows[self._rows]
        return r @ J, r @ acc + cs.bias[self._rows]

    def residual(self, model, data, cdata=None):
        X = data.oMf[self.fid]
        return np.array([self.contact.contact_at(X.rotation, X.translation, None, cdata).gap])


class RollingOnSurface(SurfaceOnSurface):
    """Rolling without slipping or spinning of a frame's finger surface on an object surface
    (eq. 32): the three nonholonomic rows of :class:`conmech.contact.constraints.SurfaceRolling`
    on the joint velocities, after a :class:`SurfaceOnSurface` of the same surfaces. Parameters as
    :class:`SurfaceOnSurface`; in the compiled tree a :class:`SurfaceOnSurface` just before it on
    the same frame and placement shares its solve (started from that constraint's seed)."""

    size = 3
    holonomic = False
    _rows = slice(1, 4)

    def residual(self, model, data, cdata=None):
        return np.zeros(0)


_AXES = {"RX": (0, (1.0, 0.0, 0.0)), "RY": (0, (0.0, 1.0, 0.0)), "RZ": (0, (0.0, 0.0, 1.0)),
          "PX": (1, (1.0, 0.0, 0.0)), "PY": (1, (0.0, 1.0, 0.0)), "PZ": (1, (0.0, 0.0, 1.0))}


def _joint_body(model, joint: int) -> int:
    """The body of :mod:`conmech._jit.tree` that a joint's frames move with: its last velocity
    coordinate (-1: the universe)."""
    return -1 if joint == 0 else model.joints[joint].idx_v + model.joints[joint].nv - 1


def _pack_inertia(p: np.ndarray, o: int, Y) -> None:
    """A body's mass, centre of mass and rotational inertia about it into the block at ``p[o:]``."""
    p[o + 17] = Y.mass
    p[o + 18:o + 21] = Y.lever
    p[o + 21:o + 30] = np.asarray(Y.inertia).ravel()


def pack_tree(model, constraints: Sequence[_FrameConstraint] = ()) -> np.ndarray | None:
    """The model and its constraints as the float vector of :mod:`conmech._jit.tree`, or None
    when something is not supported there (joints other than revolute, prismatic, continuous
    (``RevoluteUnbounded``) and free-flyer ones, or constraints other than :class:`PointFixed`,
    :class:`FlatToolOnSphere`, :class:`PlanarContact`, :class:`FrameWelded`,
    :class:`PointOnSphere`, :class:`ToolAxisAlongNormal`,
    :class:`FlatToolOnCylinder`, :class:`PointOnSurface` (up to two surfaces per model: their kernels
    are bound into the tree's, :meth:`PinocchioSystem.tree_kernel`, :func:`_surface_slots`),
    :class:`SurfaceOnSurface` and :class:`RollingOnSurface` (up to two surface pairs per model, bound
    likewise),
    :class:`LoopConnect` and :class:`LoopWeld` between two moving bodies, :class:`AxisAlignment` and
    :class:`RollingSpheres` of a moving frame)."""

    nb = model.nv  # one body per velocity coordinate
    cons = []
    for c in constraints:
        kind = {PointFixed: tree.POINT_FIXED, FlatToolOnSphere: tree.FLAT_TOOL_ON_SPHERE,
                PlanarContact: tree.PLANAR_CONTACT, LoopConnect: tree.LOOP_CONNECT,
                AxisAlignment: tree.AXIS_ALIGNMENT, LoopWeld: tree.LOOP_WELD,
                FlatToolOnCylinder: tree.FLAT_TOOL_ON_CYLINDER, PointOnSurface: tree.POINT_ON_SURFACE,
                SurfaceOnSurface: tree.SURFACE_ON_SURFACE, RollingOnSurface: tree.ROLLING_ON_SURFACE,
                FrameWelded: tree.FRAME_WELDED, PointOnSphere: tree.POINT_ON_SPHERE,
                ToolAxisAlongNormal: tree.TOOL_AXIS_ALONG_NORMAL, RollingSpheres: tree.ROLLING_SPHERES,
                MovingFlatToolOnSphere: tree.MOVING_FLAT_TOOL_ON_SPHERE, FrameMotion: tree.FRAME_MOTION}.get(type(c))
        if kind is None or (kind in (tree.LOOP_CONNECT, tree.LOOP_WELD)
                            and 0 in (model.frames[c.fid].parentJoint, model.frames[c.fid_b].parentJoint)) \
                or (kind in (tree.AXIS_ALIGNMENT, tree.ROLLING_SPHERES) and model.frames[c.fid].parentJoint == 0):
            return None  # (a point held to the world is a PointFixed)
        cons.append((kind, c))
    slots = _surface_slots([c for _, c in cons])
    if slots is None:
        return None  # two surfaces' and two surface pairs' kernels per model (more run per call)
    p = np.zeros(tree.HEAD + tree.BODY * nb + tree.CONS * len(cons))
    p[0] = nb
    p[1:4] = model.gravity.linear
    p[4] = len(cons)
    for i in range(1, model.njoints):
        j = model.joints[i]
        name = j.shortname().replace("JointModel", "")
        parent = _joint_body(model, model.parents[i])
        P, Y = model.jointPlacements[i], model.inertias[i]
        if name == "FreeFlyer":  # six bodies on one pose: the linear, then the angular unit axes
            blocks = [(1, ax, tree.FREE_FLYER if ax == 0 else tree.FREE_FLYER_INNER) for ax in range(3)] \
                + [(0, ax, tree.FREE_FLYER_LAST if ax == 2 else tree.FREE_FLYER_INNER) for ax in range(3)]
            for b, (kind, ax, form) in enumerate(blocks):
                axis = np.eye(3)[ax]
                o = tree.HEAD + tree.BODY * (j.idx_v + b)
                p[o:o + 5] = (parent if b == 0 else j.idx_v + b - 1, kind, *axis)
                p[o + 5:o + 14] = (np.asarray(P.rotation) if b == 0 else np.eye(3)).ravel()
                p[o + 14:o + 17] = P.translation if b == 0 else 0.0
                p[o + tree.IDX_Q], p[o + tree.FORM] = j.idx_q, form
            _pack_inertia(p, tree.HEAD + tree.BODY * (j.idx_v + 5), Y)
            continue
        form = tree.ONE_DOF
        if name.startswith("RUB") or name == "RevoluteUnboundedUnaligned":  # continuous: q = (cos, sin)
            form = tree.CONTINUOUS
            name = "R" + name[3:] if name.startswith("RUB") else "RevoluteUnaligned"
        if j.nv != 1 or j.nq != (2 if form == tree.CONTINUOUS else 1):
            return None
        if name in _AXES:
            kind, axis = _AXES[name]
        elif name in ("RevoluteUnaligned", "PrismaticUnaligned"):  # the axis from the motion subspace
            kind = 0 if name.startswith("Revolute") else 1  # (an unbounded joint's binding has no .axis)
            jd = j.createData()
            j.calc(jd, pin.neutral(model))
            axis = tuple(np.asarray(jd.S, float).reshape(6)[3 * (1 - kind):3 * (1 - kind) + 3])
        else:
            return None
        o = tree.HEAD + tree.BODY * j.idx_v
        p[o:o + 5] = (parent, kind, *axis)
        p[o + 5:o + 14] = np.asarray(P.rotation).ravel()
        p[o + 14:o + 17] = P.translation
        p[o + tree.IDX_Q], p[o + tree.FORM] = j.idx_q, form
        _pack_inertia(p, o, Y)
    for ci, (kind, c) in enumerate(cons):
        o = tree.HEAD + tree.BODY * nb + tree.CONS * ci
        f = model.frames[model.getFrameId(c.frame)]
        p[o:o + 2] = (kind, _joint_body(model, f.parentJoint))
        p[o + 2:o + 11] = np.asarray(f.placement.rotation).ravel()
        p[o + 11:o + 14] = f.placement.translation
        if kind == tree.LOOP_CONNECT:  # both points as frame origins: the anchors folded into the placements
            fb = model.frames[c.fid_b]
            p[o + 11:o + 14] = f.placement * c.anchor
            p[o + 14] = _joint_body(model, fb.parentJoint)
            p[o + 15:o + 18] = fb.placement * c._anchor_b
        elif kind == tree.LOOP_WELD:  # the target folded into the first frame; the second frame's placement
            X = f.placement * c._X
            p[o + 2:o + 11] = np.asarray(X.rotation).ravel()
            p[o + 11:o + 14] = X.translation
            fb = model.frames[c.fid_b]
            p[o + 14] = _joint_body(model, fb.parentJoint)
            p[o + 15:o + 24] = np.asarray(fb.placement.rotation).ravel()
            p[o + 24:o + 27] = fb.placement.translation
        elif kind == tree.AXIS_ALIGNMENT:  # the second body (-1: world), its axis there, the normals in the frame
            fb = model.frames[c.fid_b]
            p[o + 14] = _joint_body(model, fb.parentJoint)
            p[o + 15:o + 18] = fb.placement.rotation @ c.other_axis
            p[o + 18:o + 24] = c._normals.ravel()
        elif kind == tree.ROLLING_SPHERES:  # the radii, spin, the second sphere's frame (-1: the world)
            fb = model.frames[c.fid_b]
            p[o + 14:o + 18] = (c.radius, c.other_radius, 1.0 if c.spin else 0.0, _joint_body(model, fb.parentJoint))
            p[o + 18:o + 27] = np.asarray(fb.placement.rotation).ravel()
            p[o + 27:o + 30] = fb.placement.translation
        elif kind == tree.POINT_FIXED:
            p[o + 14:o + 17] = c.target
        elif kind == tree.PLANAR_CONTACT:
            p[o + 14:o + 17] = c.n
            p[o + 17] = c.d
        elif kind == tree.FLAT_TOOL_ON_CYLINDER:
            p[o + 14:o + 14 + tree.CYLINDER] = c.cylinder
        elif kind == tree.POINT_ON_SURFACE:
            sp = c.point_params()
            p[o + 14:o + 14 + sp.size] = sp
            p[o + tree.SLOT] = slots[id(c)]
        elif kind in (tree.SURFACE_ON_SURFACE, tree.ROLLING_ON_SURFACE):
            p[o + 14:o + 14 + tree.PAIR] = c.contact.rows_params()
            p[o + tree.SLOT] = slots[id(c)]
        elif kind == tree.FRAME_WELDED:
            p[o + 14:o + 23] = np.asarray(c.target.rotation).ravel()
            p[o + 23:o + 26] = c.target.translation
        elif kind == tree.TOOL_AXIS_ALONG_NORMAL:
            p[o + 14:o + 17] = c.center
        elif kind == tree.FRAME_MOTION:  # mode (1: world axes, + 2: holonomic), rows, target, basis
            p[o + 14:o + 16] = (c._world + 2 * int(c.holonomic), c.size)
            p[o + 16:o + 28] = c.target_vector()
            p[o + 28:o + 28 + 6 * c.size] = c.basis.ravel()
        elif kind == tree.MOVING_FLAT_TOOL_ON_SPHERE:  # the centre's trajectory (the time: p[TIME])
            p[o + 14:o + 17] = c.center0
            p[o + 17] = c.radius
            p[o + 18:o + 21] = c.velocity
            p[o + 21:o + 24], p[o + 24:o + 27], p[o + 27:o + 30] = c.amplitude, c.omega, c.phase
        else:
            p[o + 14:o + 17] = c.center
            p[o + 17] = c.radius
    return p


def _surface_slots(constraints) -> dict | None:
    """The compiled tree's kernel slot (0 or 1: :data:`conmech._jit.tree.SLOT`) of each
    :class:`PointOnSurface` (by its surface) and :class:`SurfaceOnSurface` / :class:`RollingOnSurface`
    (by its surface pair) among ``constraints``, by ``id``, in the order they come; None when there
    are more than two surfaces or more than two pairs (their kernels do not fit the tree's two
    placeholders each: such a model runs per call)."""
    out: dict = {}
    surfaces: dict = {}
    pairs: dict = {}
    for c in constraints:
        if isinstance(c, PointOnSurface):
            out[id(c)] = surfaces.setdefault(id(c.surface), len(surfaces))
        elif isinstance(c, SurfaceOnSurface):
            out[id(c)] = pairs.setdefault((id(c.contact.pair.obj), id(c.contact.pair.finger)), len(pairs))
    return None if len(surfaces) > 2 or len(pairs) > 2 else out


class PinocchioData:
    """The data of a :class:`PinocchioSystem` (:meth:`PinocchioSystem.create_data`): everything an
    evaluation caches, kept apart from the immutable model.

    Attributes
    ----------
    pin : pinocchio.Data
        Pinocchio's workspace, after ``computeAllTerms`` and ``updateFramePlacements`` at ``key``.
    key : bytes or None
        ``q.tobytes() + v.tobytes()`` of the state ``pin`` holds (None: none).
    placed : bytes or None
        ``q.tobytes()`` of the configuration ``pin``'s frame placements are at (after
        :meth:`PinocchioSystem.frame_placements` alone, ``key`` is None).
    constraints : tuple
        Each constraint's own slot (its warm starts; None for most).
    packed : ndarray or None
        This data's own copy of the compiled tree's parameters, for a system whose compiled
        constraints keep warm starts there (a :class:`PointOnSurface`'s closest point, a surface
        pair's contact); None until first used, or for other systems.
    """

    __slots__ = ("model", "owner", "pin", "key", "placed", "constraints", "packed")

    def __init__(self, model, constraints):
        self.model = model
        self.owner = constraints  # the system's constraint tuple: data fit only systems that share it
        self.pin = model.createData()
        self.key = None
        self.placed = None
        self.constraints = tuple(c.create_data() for c in constraints)
        self.packed = None


class PinocchioSystem(DataViews, ConstrainedSystem):
    """A Pinocchio model with frame constraints — any joints Pinocchio has; with continuous joints or
    a free flyer (``nq > nv``) the configuration moves on Pinocchio's Lie groups
    (:meth:`configuration_rate`, :meth:`retract`, :meth:`normalize`; the compiled plant uses the
    tree's :func:`~conmech._jit.tree.tree_rate`, :func:`~conmech._jit.tree.tree_retract` and
    :func:`~conmech._jit.tree.tree_normalize`, checked against these).

    Parameters
    ----------
    model : pinocchio.Model or str or Path
        A model, or a URDF path (``*.urdf``: ``buildModelFromUrdf``), or an example-robot-data name
        (:func:`example_robots`).
    constraints : sequence of PointFixed, FrameWelded, PointOnSphere, FlatToolOnSphere, ...
        Evaluated in order: the holonomic ones, then the nonholonomic ones
        (:class:`RollingSpheres`).
    floating : bool
        For a URDF path or a robot name: put the robot on a free-flyer root joint
        (:func:`load_example_robot`); a given ``pinocchio.Model`` keeps its own root.
    compiled : bool
        Let :meth:`dynamics_terms`, :meth:`forward_dynamics` and the simulator's plant
        kernels run conmech's compiled tree algorithms (:mod:`conmech._jit.tree`, checked
        against Pinocchio to round-off) when numba is installed and the joints and
        constraints are supported (revolute, prismatic, continuous and free-flyer joints;
        the constraints :func:`pack_tree` lists). :meth:`terms` and :meth:`pinocchio_dynamics_terms`
        always call Pinocchio.

    Attributes
    ----------
    actuated : ndarray of bool (n,)
        The coordinates a motor drives: all but a free flyer's six (a floating base moves only by
        the constraint forces, e.g. its feet's) — the default of the controllers that split
        actuated from passive coordinates (:class:`~conmech.control.grasp.GraspController`).
    free_bodies : tuple of (int, int)
        ``(idx_q, idx_v)`` of each free flyer on the world at the origin: its ``q[idx_q:idx_q + 7]``
        is the body's world pose (position, quaternion ``x y z w``), e.g. a grasped object's.
    """

    #: Each constraint row is a signed distance, a unit normal or a frame axis, so its multiplier is
    #: a force [N] (or a moment [N m]) at the frame (``lambda_from_newtons`` is the identity).
    constraint_rows_in_newtons = True

    def __init__(self, model, constraints: Sequence[_FrameConstraint] = (), *, compiled: bool = True,
                 floating: bool = False):
        _require()
        if isinstance(model, (str, Path)):
            path = Path(model)
            if path.suffix.lower() == ".urdf" or path.is_file():
                model = (pin.buildModelFromUrdf(str(path), pin.JointModelFreeFlyer()) if floating
                         else pin.buildModelFromUrdf(str(path)))
            else:
                model = load_example_robot(str(model), floating=floating)
        elif floating:
            raise ValueError("floating=True puts a URDF or a robot name on a free-flyer root; a given pinocchio.Model "
                             "keeps its own root joint (add JointModelFreeFlyer when you build it)")
        self.model = model
        self.constraints = tuple(constraints)
        for c in self.constraints:
            c.bind(model)
        self.n = model.nv
        self.k = sum(c.size for c in self.constraints)
        self.n_holonomic = sum(c.size for c in self.constraints if c.holonomic)
        kinds = [c.holonomic for c in self.constraints]
        if kinds != sorted(kinds, reverse=True):
            raise ValueError("give the holonomic constraints first, then the nonholonomic ones (e.g. RollingSpheres): "
                             "the first n_holonomic rows of A are the holonomic ones")
        # one name per velocity coordinate: a joint's own name, or name[i] for a multi-DOF joint
        self.coordinate_names = tuple(nm if model.joints[j].nv == 1 else f"{nm}[{i}]"
                                      for j, nm in enumerate(model.names) if j > 0 for i in range(model.joints[j].nv))
        self._nq = model.nq
        self.actuated = np.ones(self.n, dtype=bool)
        free = []
        for i, j in enumerate(model.joints[1:], start=1):
            if j.shortname() == "JointModelFreeFlyer":
                self.actuated[j.idx_v:j.idx_v + 6] = False
                if model.parents[i] == 0 and model.jointPlacements[i].isIdentity():
                    free.append((j.idx_q, j.idx_v))
        self.free_bodies = tuple(free)
        self._zero = np.zeros(self.n)
        self._rcond = default_rcond(self.n, self.k)
        self.compiled = bool(compiled)

    def create_data(self) -> PinocchioData:
        """A fresh :class:`PinocchioData` (Pinocchio's ``model.createData()``, the ``(q, v)`` it
        holds, the constraints' warm starts)."""
        return PinocchioData(self.model, self.constraints)

    def with_data(self, data: PinocchioData | None) -> PinocchioSystem:
        """A view of this system that evaluates with ``data`` (the model is shared). Each plant and
        controller holds its own view; a data object serves one thread at a time."""
        return self._view(data, isinstance(data, PinocchioData) and data.model is self.model
                          and data.owner is self.constraints)  # the same model and constraints

    def _ws(self) -> PinocchioData:
        """The data in use: the view's, or this thread's default."""
        return self._data_in_use()

    @property
    def data(self):
        """The ``pinocchio.Data`` in use (the view's, or this thread's default)."""
        return self._ws().pin

    # -- the configuration manifold: Pinocchio's Lie groups (nq != nv: continuous joints, a free flyer)
    @property
    def nq(self) -> int:
        """``model.nq`` (larger than ``n = model.nv`` with continuous joints or a free flyer)."""
        return self._nq

    def configuration_rate(self, q, v) -> np.ndarray:
        """``qdot = T(q) v`` (nq,) — Pinocchio's tangent map (``v`` itself when ``nq == nv``)."""
        if self._nq == self.n:
            return np.asarray(v, dtype=float)
        return pin.tangentMap(self.model, np.asarray(q, dtype=float)) @ np.asarray(v, dtype=float)

    def retract(self, q, dv) -> np.ndarray:
        """``q (+) dv``: Pinocchio's ``integrate`` (the exponential map of each joint)."""
        return pin.integrate(self.model, np.asarray(q, dtype=float), np.asarray(dv, dtype=float))

    def normalize(self, q) -> np.ndarray:
        """``q`` with its unit-complex and unit-quaternion blocks renormalized."""
        return pin.normalize(self.model, np.asarray(q, dtype=float))

    def difference(self, q0, q1) -> np.ndarray:
        """``q1 (-) q0`` (n,): Pinocchio's ``difference`` (the velocity that retracts ``q0`` to ``q1``)."""
        return pin.difference(self.model, np.asarray(q0, dtype=float), np.asarray(q1, dtype=float))

    def _update(self, q, v):
        """``(q, v, data)``: the data in use, after ``computeAllTerms`` at ``(q, v)`` (skipped when it
        holds that state already)."""
        q = np.asarray(q, dtype=float)
        v = np.asarray(v, dtype=float)
        if q.shape != (self._nq,) or v.shape != (self.n,):
            raise ShapeError(f"q and v must have shapes ({self._nq},) and ({self.n},), got {q.shape} and {v.shape}")
        ws = self._ws()
        key = q.tobytes() + v.tobytes()
        if key != ws.key:  # the terms of one (q, v) share one computeAllTerms
            pin.computeAllTerms(self.model, ws.pin, q, v)
            pin.updateFramePlacements(self.model, ws.pin)
            ws.key, ws.placed = key, q.tobytes()
        return q, v, ws

    def _timed(self):
        """The constraints at this system's :attr:`time` (moving ones shifted there)."""
        if not self.is_rheonomic:
            return self.constraints
        return tuple(c.at_time(self._time) if getattr(c, "moving", False) else c for c in self.constraints)

    # -- moving constraints (Remark 2) ------------------------------------------------------
    _time = 0.0

    @property
    def is_rheonomic(self) -> bool:
        """True with a moving constraint (e.g. :class:`MovingFlatToolOnSphere`)."""
        return any(getattr(c, "moving", False) for c in self.constraints)

    @property
    def time(self) -> float:
        return self._time

    def at_time(self, t: float) -> PinocchioSystem:
        """This system with its moving constraints at ``t`` (a view sharing the model and the
        data; itself when nothing moves)."""
        if not self.is_rheonomic:
            return self
        self._data_in_use()  # the data the views share (this thread's default, when none is bound)
        view = copy.copy(self)
        view._time = float(t)
        return view

    def constraint_velocity_bias(self, q) -> np.ndarray:
        """``a(q, t)`` (k,): the moving constraints' ``dH/dt`` (zero rows for the others)."""
        if not self.is_rheonomic:
            return np.zeros(self.k)
        q = np.asarray(q, float)
        ws = self._ws()
        if ws.key is None or ws.key[: q.nbytes] != q.tobytes():
            self._update(q, self._zero)
        return np.concatenate([c.velocity_term(self.model, ws.pin) if getattr(c, "moving", False)
                               else np.zeros(c.size) for c in self._timed()])

    def _rows_bias(self, ws, v):
        """The constraint rows and biases from ``ws`` (after :meth:`_update`)."""
        cons = self._timed()
        if len(cons) == 1:
            return cons[0].rows_bias(self.model, ws.pin, v, ws.constraints[0])
        if not cons:
            return np.zeros((0, self.n)), np.zeros(0)
        rb = [c.rows_bias(self.model, ws.pin, v, cd) for c, cd in zip(cons, ws.constraints, strict=True)]
        return np.vstack([r[0] for r in rb]), np.concatenate([r[1] for r in rb])

    def kinematics(self, q, v):
        """The ``pinocchio.Data`` in use (:attr:`data`) after ``computeAllTerms`` and
        ``updateFramePlacements`` at ``(q, v)`` (frame placements, Jacobians, velocities and
        accelerations at ``qdd = 0``), shared with :meth:`terms` at the same state: read it, do not
        keep it."""
        return self._update(q, v)[2].pin

    def frame_placements(self, q):
        """The ``pinocchio.Data`` in use with its joint and frame placements (``oMi``, ``oMf``) at
        ``q`` — those of :meth:`terms` when it holds ``q``, else one ``framesForwardKinematics``
        (which leaves the other terms for the next :meth:`terms` to recompute): read it, do not keep
        it."""
        q = np.asarray(q, dtype=float)
        if q.shape != (self._nq,):
            raise ShapeError(f"q must have shape ({self._nq},), got {q.shape}")
        ws = self._ws()
        placed = q.tobytes()
        if placed != ws.placed:
            pin.framesForwardKinematics(self.model, ws.pin, q)
            ws.key, ws.placed = None, placed
        return ws.pin

    def terms(self, q, v) -> SystemTerms:
        q, v, ws = self._update(q, v)
        d = ws.pin
        M = np.array(d.M)
        h = np.array(d.nle)
        N = np.array(d.g)  # computeAllTerms computes the generalized gravity too
        A, b = self._rows_bias(ws, v)
        return SystemTerms(M, h - N, N, A, b)

    def dynamics_terms(self, q, v) -> DynamicsTerms:
        """``(M, C + N, A, b)``: one compiled call (see ``compiled``), else
        :meth:`pinocchio_dynamics_terms`."""
        packed = self.tree_parameters()
        if packed is None:
            return self.pinocchio_dynamics_terms(q, v)
        q = np.asarray(q, dtype=float)
        v = np.asarray(v, dtype=float)
        if q.shape != (self._nq,) or v.shape != (self.n,):
            raise ShapeError(f"q and v must have shapes ({self._nq},) and ({self.n},), got {q.shape} and {v.shape}")
        n, k = self.n, self.k
        M, h, A, b = np.empty((n, n)), np.empty(n), np.empty((k, n)), np.empty(k)
        self.tree_kernel(tree_terms, warm=True)(q, v, self._warm_packed(packed), M, h, A, b)
        if not (np.all(np.isfinite(A)) and np.all(np.isfinite(b))):
            # a failed closest point, coincident sphere centres: the per-call path says why
            return self.pinocchio_dynamics_terms(q, v)
        return DynamicsTerms(M, h, A, b)

    def _warm_packed(self, packed):
        """The packed parameters a compiled evaluation runs on: the data's own copy when the
        constraints keep warm starts in them (each view starts where its last solve ended), else
        the system's."""
        if not self._tree_bindings(True):
            return packed
        ws = self._ws()
        if ws.packed is None:
            ws.packed = packed.copy()
        ws.packed[tree.TIME] = packed[tree.TIME]  # (a moving constraint's clock: this view's)
        return ws.packed

    def pinocchio_dynamics_terms(self, q, v) -> DynamicsTerms:
        """``(M, C + N, A, b)`` from Pinocchio (one ``computeAllTerms``; no separate gravity call)."""
        q, v, ws = self._update(q, v)
        d = ws.pin
        A, b = self._rows_bias(ws, v)
        return DynamicsTerms(d.M.copy(), d.nle.copy(), A, b)

    def frame_block(self, frame: str) -> np.ndarray:
        """A frame as the 14-float block of :func:`conmech._jit.tree.tree_frame`."""
        check_frame(self.model, frame)
        f = self.model.frames[self.model.getFrameId(frame)]
        return np.concatenate(([0.0, _joint_body(self.model, f.parentJoint)], np.asarray(f.placement.rotation).ravel(),
                               f.placement.translation))

    def forward_dynamics(self, q, v, tau) -> ConstrainedDynamics:
        """Constrained forward dynamics ``(qdd, lam)`` at ``(q, v)`` under ``tau`` (eq. 4).

        One compiled call (:func:`conmech._jit.tree.tree_constrained_dynamics`) when the
        model and constraints are supported, else Pinocchio's terms; both end in the same eq. 4
        kernel. A failure (M not positive definite, dependent rows) raises the descriptive
        error of :func:`conmech.system_dynamics`.
        """
        q = np.asarray(q, dtype=float)
        v = np.asarray(v, dtype=float)
        tau = np.asarray(tau, dtype=float)
        n, k = self.n, self.k
        if q.shape != (self._nq,) or v.shape != (n,) or tau.shape != (n,):
            raise ShapeError(f"q must have shape ({self._nq},), v and tau ({n},); got {q.shape}, {v.shape} and "
                             f"{tau.shape}")
        packed = self.tree_parameters()
        if packed is not None:
            qdd, lam = np.empty(n), np.empty(k)
            if self.tree_kernel(tree_constrained_dynamics, warm=True)(q, v, tau, self._warm_packed(packed), self._rcond,
                                                                      qdd, lam) == OK:
                return ConstrainedDynamics(qdd=qdd, lam=lam, constraint_force=None, rank=k)
        from ..dynamics.system import system_dynamics

        return system_dynamics(self, q, v, tau)

    def tree_parameters(self) -> np.ndarray | None:
        """The model and constraints packed for :mod:`conmech._jit.tree` (:func:`pack_tree`), or
        None when ``compiled=False`` or the joints/constraints are not supported there."""
        if "_packed" not in self.__dict__:
            self.__dict__["_packed"] = pack_tree(self.model, self.constraints) if self.compiled and self.k else None
        packed = self.__dict__["_packed"]
        if packed is not None and self.is_rheonomic:  # this view's time (a copy: the views share the cache)
            packed = packed.copy()
            packed[tree.TIME] = self._time
        return packed

    def plant_model(self) -> PlantModel | None:
        """The simulator's compiled model: conmech's tree algorithms (:mod:`conmech._jit.tree`:
        forward kinematics, RNEA, the mass matrix from body Jacobians, frame Jacobians and
        accelerations) on the packed model — an independent implementation checked against
        Pinocchio to round-off in the tests; None when unsupported (the simulator then runs
        Pinocchio's terms per stage)."""
        packed = self.tree_parameters()
        if packed is None:
            return None
        timed = dict(velocity_bias=tree.tree_velocity_bias, time_slot=tree.TIME) if self.is_rheonomic else {}
        if self._nq != self.n:  # continuous joints, a free flyer: the tree's tangent map and exponential
            timed.update(rate=tree.tree_rate, retract=tree.tree_retract, normalize=tree.tree_normalize)
        if not self._tree_bindings(False):
            return PlantModel(tree_plant_terms, tree_residual, packed, **timed)
        return PlantModel(self.tree_kernel(tree_plant_terms), self.tree_kernel(tree_residual), packed,
                          warm_terms=self.tree_kernel(tree_plant_terms, warm=True),
                          warm_residual=self.tree_kernel(tree_residual, warm=True), **timed)

    def _tree_bindings(self, warm: bool) -> dict:
        key = "_bindings_warm" if warm else "_bindings"
        if key not in self.__dict__:
            out: dict = {}
            slots = _surface_slots(self.constraints) or {}
            for c in self.constraints:
                if isinstance(c, (PointOnSurface, SurfaceOnSurface)) and id(c) in slots:
                    suffix = "_1" if slots[id(c)] else ""  # the model's second surface (pair): its own placeholders
                    out.update({f"{name}{suffix}": k for name, k in c.kernel_bindings(warm=warm).items()})
            self.__dict__[key] = out
        return self.__dict__[key]

    def tree_kernel(self, kernel, *, warm: bool = False):
        """A kernel of :mod:`conmech._jit.tree` that evaluates this system's constraints (e.g.
        ``tree_terms``, or a chart's kernel built on them), specialized to the kernels they need —
        a :class:`PointOnSurface`'s surface bound to ``point_surface``, a :class:`SurfaceOnSurface`'s pair to
        ``surface_rows`` and ``surface_gap``; ``kernel`` itself when none.
        With ``warm``, the forms that keep warm starts in the parameters (for a copy of them: the
        simulator's)."""
        b = self._tree_bindings(warm)
        if not b:
            return kernel
        cache = self.__dict__.setdefault("_tree_kernels", {})
        key = (kernel, warm)
        if key not in cache:
            cache[key] = kernel.specialize(**b)
        return cache[key]

    def mass_matrix(self, q):
        return self._update(q, self._zero)[2].pin.M.copy()

    def coriolis(self, q, v):
        return self.terms(q, v).C

    def gravity(self, q):
        return self.terms(q, np.zeros(self.n)).N

    def constraint_jacobian(self, q):
        return self.dynamics_terms(q, self._zero).A

    def constraint_bias(self, q, v):
        return self.terms(q, v).b

    def constraint_residual(self, q):
        if not self.constraints:  # an unconstrained robot: no rows (a task chart is then its inverse kinematics)
            return np.zeros(0)
        q = np.asarray(q, float)
        ws = self._ws()
        if ws.key is None or ws.key[: q.nbytes] != q.tobytes():
            self._update(q, self._zero)  # the placements are then those of q (and stay cached)
        return np.concatenate([c.residual(self.model, ws.pin, cd)
                               for c, cd in zip(self._timed(), ws.constraints, strict=True)])

    def potential_energies(self, Q) -> np.ndarray:
        """The gravitational potential of each row of ``Q`` (N, nq): one compiled call on the tree
        when it has one, else :meth:`potential_energy` per row (equal to it either way)."""
        Q = np.ascontiguousarray(Q, dtype=float)
        packed = self.tree_parameters()
        if packed is None or Q.ndim != 2 or Q.shape[1] != self._nq:
            return np.array([self.potential_energy(q) for q in Q])
        out = np.empty(Q.shape[0])
        potential_rows.specialize(potential=tree_potential)(Q, packed, out)
        return out

    def potential_energy(self, q):
        """Gravitational potential (compiled when available, else Pinocchio's)."""
        q = np.asarray(q, float)
        packed = self.tree_parameters()
        if packed is not None and q.shape == (self._nq,):
            return float(tree_potential(q, packed))
        ws = self._ws()
        ws.key = None  # computePotentialEnergy overwrites the kinematics
        return float(pin.computePotentialEnergy(self.model, ws.pin, q))


class _BodyRowsConstraint(_FrameConstraint):
    """A constraint given by rows on the frame's body twist ``V = J_local v``:
    ``A = A_b(R, p) J_local`` and ``b = A_b a_spatial + (d/dt A_b) V`` — subclasses give
    ``body_rows(R, p)``, ``body_bias(R, p, V)`` and ``body_residual(R, p)``."""

    def rows_bias(self, model, data, v, cdata=None):
        J = np.array(pin.getFrameJacobian(model, data, self.fid, pin.ReferenceFrame.LOCAL))
        a = np.array(pin.getFrameAcceleration(model, data, self.fid, pin.ReferenceFrame.LOCAL).vector)
        M = data.oMf[self.fid]
        R, p = np.array(M.rotation), np.array(M.translation)
        Ab = self.body_rows(R, p)
        return Ab @ J, Ab @ a + self.body_bias(R, p, J @ v)

    def residual(self, model, data, cdata=None):
        M = data.oMf[self.fid]
        return self.body_residual(np.array(M.rotation), np.array(M.translation))


class FlatToolOnSphere(_BodyRowsConstraint):
    """The flat fingertip of ``frame`` (its plane z = 0, normal +z towards the object) stays
    tangent to a sphere — the Example-3 contact on an arm. One holonomic row: the body rows of
    :class:`conmech.contact.constraints.FlatFingerOnSphere` at the frame's pose; with numba the
    whole row and bias in one kernel (:func:`conmech._jit.tree.flat_tool_rows`)."""

    size = 1

    def __init__(self, frame: str, center, radius: float):
        super().__init__(frame)
        from ..contact.constraints import FlatFingerOnSphere

        self.body = FlatFingerOnSphere(center, radius)
        self.center, self.radius = self.body.center, self.body.radius

    def rows_bias(self, model, data, v, cdata=None):
        J = pin.getFrameJacobian(model, data, self.fid, pin.ReferenceFrame.LOCAL)
        a = pin.getFrameAcceleration(model, data, self.fid, pin.ReferenceFrame.LOCAL).vector
        M = data.oMf[self.fid]
        A, b = np.empty((1, J.shape[1])), np.empty(1)
        ub, ab = self._ub_ab(M.rotation)
        flat_tool_rows(np.ascontiguousarray(M.rotation), np.ascontiguousarray(M.translation), np.ascontiguousarray(J),
                       np.ascontiguousarray(a), np.ascontiguousarray(v, dtype=float), ub, ab, self.center,
                       float(self.radius), A, b)
        return A, b

    def _ub_ab(self, R):
        """The sphere's velocity and acceleration in the tool frame (zero: a fixed sphere)."""
        return np.zeros(3), np.zeros(3)

    def body_rows(self, R, p):
        return self.body.rows_at(R, p)

    def body_bias(self, R, p, V):
        return self.body.bias_at(R, p, V)

    def body_residual(self, R, p):
        return self.body.residual_at(R, p)


class MovingFlatToolOnSphere(FlatToolOnSphere):
    """:class:`FlatToolOnSphere` on a sphere whose centre follows a given trajectory, a constant
    velocity with a harmonic sway per axis (Remark 2: a rheonomic constraint)::

        c(t) = center + velocity t + amplitude (sin(omega t + phase) - sin(phase))

    (:func:`conmech._jit.tree.sphere_trajectory`). The row is the fixed sphere's at ``c(t)``; the
    velocity term is ``a = dH/dt = (R^T cdot)_z`` and the bias uses the tool's twist relative to
    the sphere and ``R^T cddot`` (:func:`conmech._jit.tree.flat_tool_rows`). A system with one is
    rheonomic (:meth:`PinocchioSystem.at_time`); in the compiled tree (kind 15) the time is
    ``p[TIME]`` of the packed parameters (:data:`conmech._jit.tree.TIME`), which the simulator and
    the controllers write into their own copies.

    Parameters
    ----------
    frame : str
    center : array_like (3,)
        The centre at ``t = 0`` [m].
    radius : float
    velocity : array_like (3,)
        The centre's constant velocity [m/s], in the world.
    t : float
        The time the constraint is evaluated at.
    amplitude, omega, phase : array_like (3,), optional
        The sway per world axis [m], [rad/s], [rad] (default none).
    """

    moving = True

    def __init__(self, frame: str, center, radius: float, velocity, t: float = 0.0, *, amplitude=(0.0, 0.0, 0.0),
                 omega=(0.0, 0.0, 0.0), phase=(0.0, 0.0, 0.0)):
        self.center0 = np.asarray(center, dtype=float).copy()
        self.velocity = np.asarray(velocity, dtype=float).copy()
        self.amplitude, self.omega, self.phase = (np.asarray(x, dtype=float).copy() for x in (amplitude, omega, phase))
        for name in ("center0", "velocity", "amplitude", "omega", "phase"):
            x = getattr(self, name)
            if x.shape != (3,) or not np.all(np.isfinite(x)):
                raise ShapeError(f"{'center' if name == 'center0' else name} must be a finite 3-vector, got {x}")
        self.t = float(t)
        c, self._cd, self._cdd = np.empty(3), np.empty(3), np.empty(3)
        tree.sphere_trajectory(self.center0, self.velocity, self.amplitude, self.omega, self.phase, self.t, c,
                               self._cd, self._cdd)
        super().__init__(frame, c, radius)

    def at_time(self, t: float) -> MovingFlatToolOnSphere:
        """The constraint with the sphere where it is at ``t``."""
        new = MovingFlatToolOnSphere(self.frame, self.center0, self.radius, self.velocity, t, amplitude=self.amplitude,
                                     omega=self.omega, phase=self.phase)
        if hasattr(self, "fid"):
            new.fid = self.fid
        return new

    def _ub_ab(self, R):
        R = np.asarray(R)
        return R.T @ self._cd, R.T @ self._cdd

    def velocity_term(self, model, data) -> np.ndarray:
        """``a = (R^T cdot)_z`` (1,) after ``computeAllTerms`` (the frame's rotation in ``data``)."""
        return self._ub_ab(data.oMf[self.fid].rotation)[0][2:3]


class PlanarContact(_FrameConstraint):
    """The tool plane (z = 0 of ``frame``) lies on the world plane ``n . x = d`` with the tool's
    z axis along ``-n`` (planar contact, 3 holonomic rows): ``H = (n . p - d, n . x_t, n . y_t)``.
    The rows and biases are one kernel (:func:`conmech._jit.tree.planar_contact_rows`), also in the
    compiled tree. The multipliers are the normal force [N] and the moments about the tool's x and
    y axes [N m].
    """

    size = 3

    def __init__(self, frame: str, normal, offset: float = 0.0):
        super().__init__(frame)
        n = np.asarray(normal, float)
        self.n = n / np.linalg.norm(n)
        self.d = float(offset)

    def rows_bias(self, model, data, v, cdata=None):
        J = pin.getFrameJacobian(model, data, self.fid, pin.ReferenceFrame.LOCAL)
        a = pin.getFrameAcceleration(model, data, self.fid, pin.ReferenceFrame.LOCAL).vector
        R = data.oMf[self.fid].rotation
        A, b = np.empty((3, J.shape[1])), np.empty(3)
        tree.planar_contact_rows(np.ascontiguousarray(R), np.ascontiguousarray(J), np.ascontiguousarray(a),
                                 np.ascontiguousarray(v, dtype=float), self.n, A, b)
        return A, b

    def residual(self, model, data, cdata=None):
        M = data.oMf[self.fid]
        H = np.empty(3)
        tree.planar_contact_residual(np.ascontiguousarray(M.rotation), np.ascontiguousarray(M.translation), self.n,
                                     self.d, H)
        return H


class ToolAxisAlongNormal(_BodyRowsConstraint):
    """The tool's z axis stays along the sphere normal at the tool point (2 holonomic rows,
    ``x_t . n = y_t . n = 0`` with ``n = (p - c)/|p - c|``) — the "artificial constraint" of
    the paper's Example 3 for a point tool. In body coordinates (``n_b = R^T n``, ``r = |p - c|``)
    the row for axis e is ``[(e - n_b (n_b . e))^T / r, (e x n_b)^T]``; rows, rates and residual are
    one kernel (:func:`conmech._jit.tree.tool_axis_normal_terms`), also in the compiled tree."""

    size = 2

    def __init__(self, frame: str, center):
        super().__init__(frame)
        self.center = _point(center, "center")

    def _terms(self, R, p, V):
        A, b, H = np.empty((2, 6)), np.empty(2), np.empty(2)
        tree.tool_axis_normal_terms(np.ascontiguousarray(R, dtype=float), np.ascontiguousarray(p, dtype=float),
                                    np.ascontiguousarray(V, dtype=float), self.center, A, b, H)
        return A, b, H

    def rows_bias(self, model, data, v, cdata=None):  # one kernel call for the rows and their rates
        J = pin.getFrameJacobian(model, data, self.fid, pin.ReferenceFrame.LOCAL)
        a = pin.getFrameAcceleration(model, data, self.fid, pin.ReferenceFrame.LOCAL).vector
        M = data.oMf[self.fid]
        Ab, bb, _ = self._terms(M.rotation, M.translation, J @ np.asarray(v, dtype=float))
        return Ab @ J, Ab @ a + bb

    def body_rows(self, R, p):
        return self._terms(R, p, np.zeros(6))[0]

    def body_bias(self, R, p, V):
        return self._terms(R, p, V)[1]

    def body_residual(self, R, p):
        return self._terms(R, p, np.zeros(6))[2]


def cylinder_parameters(point, axis, radius: float, zero=None) -> np.ndarray:
    """The :data:`conmech._jit.tree.CYLINDER` floats of a cylinder: a point on its axis, the unit
    axis, the unit direction ``theta = 0`` is measured from and the radius.

    Parameters
    ----------
    point : array_like (3,)
        A point of the axis [m] (world).
    axis : array_like (3,)
        The axis direction (normalized here).
    radius : float
        [m], > 0.
    zero : array_like (3,), optional
        The direction of ``theta = 0`` (its part normal to the axis is used). Default: world +z
        (the top of a horizontal cylinder), or +x for a vertical one.

    Raises
    ------
    ShapeError, NonFiniteError, ValueError
        On a point, axis or ``zero`` that is not 3 finite numbers, a zero axis, a radius that is not positive,
        or a ``zero`` along the axis.
    """
    c, a = _point(point, "point"), _point(axis, "axis")
    na = float(np.linalg.norm(a))
    if not na > 0:
        raise ValueError(f"axis must be a nonzero direction, got {axis!r}")
    a = a / na
    try:
        rho = float(radius)
    except (TypeError, ValueError):
        raise ValueError(f"radius must be a positive number of metres, got {radius!r}") from None
    if not (np.isfinite(rho) and rho > 0):
        raise ValueError(f"radius must be a positive number of metres, got {radius!r}")
    if zero is None:
        zero = (0.0, 0.0, 1.0) if abs(a[2]) < 0.9 else (1.0, 0.0, 0.0)
    z = _point(zero, "zero")
    e1 = z - a * (a @ z)
    ne = float(np.linalg.norm(e1))
    if not ne > 1e-6 * float(np.linalg.norm(z)):
        raise ValueError(f"zero = {zero!r} is (nearly) along the axis {axis!r}; give a direction across it")
    e1 = e1 / ne
    e1 = e1 - a * (a @ e1)  # once more: normal to the axis to round-off
    return np.concatenate((c, a, e1 / np.linalg.norm(e1), [rho]))


class FlatToolOnCylinder(_FrameConstraint):
    """The flat tool of ``frame`` (its plane z = 0, normal +z towards the object) held tangent to a
    cylinder: a line contact along a generator — 2 holonomic rows.

    With the cylinder seen from the tool (``c = R^T (c_w - p)``, ``a = R^T a_w``)::

        H = ((c - a (c . a))_z - rho, a_z)

    the axis point nearest the tool origin lies ``rho`` in front of the tool plane, and the axis is
    parallel to it. The multipliers are the normal force [N] (> 0 pushing the tool off, its line of
    action through that axis point) and the moment about ``e_z x a`` [N m] there — zero when the
    line load's resultant passes through the tool origin's place along the contact line. A flat tool on a
    cylinder is not an isolated contact (the common-normal solve of
    :class:`SurfaceOnSurface` refuses it); this is its own constraint. The rows, biases and
    residuals are one kernel (:func:`conmech._jit.tree.cylinder_tool_terms`), also in the compiled
    tree, which also gives the contact coordinates (:attr:`coordinate_names`) a
    :class:`~conmech.backends.frame_chart.FrameTaskChart` can use (``"contact.theta"``, ...).

    Parameters
    ----------
    frame : str
    point, axis, radius, zero
        The cylinder, as :func:`cylinder_parameters`.
    """

    size = 2
    #: The contact coordinates, in the order of ``cylinder_tool_values``' entries 2..5: where the
    #: contact line is around the axis [rad], the tool origin along the axis [m] and across the
    #: generator [m], the tool's x axis from the axis direction [rad].
    coordinate_names = ("theta", "axial", "lateral", "yaw")

    def __init__(self, frame: str, point, axis, radius: float, zero=None):
        super().__init__(frame)
        self.cylinder = cylinder_parameters(point, axis, radius, zero)
        self.cylinder.setflags(write=False)
        self.point, self.axis, self.radius = self.cylinder[:3], self.cylinder[3:6], float(self.cylinder[9])

    def rows_bias(self, model, data, v, cdata=None):
        J = np.ascontiguousarray(pin.getFrameJacobian(model, data, self.fid, pin.ReferenceFrame.LOCAL))
        a = np.ascontiguousarray(pin.getFrameAcceleration(model, data, self.fid, pin.ReferenceFrame.LOCAL).vector)
        M = data.oMf[self.fid]
        A, b = np.empty((2, J.shape[1])), np.empty(2)
        tree.cylinder_tool_rows(np.ascontiguousarray(M.rotation), np.ascontiguousarray(M.translation), J,
                                J @ np.asarray(v, dtype=float), a, self.cylinder, 0, 2, A, b, np.empty(6))
        return A, b

    def values(self, R, p) -> np.ndarray:
        """``(H_0, H_1, theta, axial, lateral, yaw)`` (6,) at the tool pose ``(R, p)`` (world).

        Raises
        ------
        ShapeError
            If ``R`` is not (3, 3) or ``p`` not (3,).
        """
        R, p = np.ascontiguousarray(R, dtype=float), np.ascontiguousarray(p, dtype=float)
        if R.shape != (3, 3) or p.shape != (3,):
            raise ShapeError(f"R must be (3, 3) and p (3,), got {R.shape} and {p.shape}")
        out = np.empty(6)
        tree.cylinder_tool_values(R, p, self.cylinder, out)
        return out

    def residual(self, model, data, cdata=None):
        M = data.oMf[self.fid]
        out = np.empty(6)
        tree.cylinder_tool_values(np.ascontiguousarray(M.rotation), np.ascontiguousarray(M.translation),
                                  self.cylinder, out)
        return out[:2]


def scaled_masses(model, scale: float):
    """A copy of a Pinocchio model with every link's mass and rotational inertia times ``scale``
    (a model-mismatch study: the controller's model against the URDF's plant)."""
    _require()
    if not (scale > 0 and np.isfinite(scale)):
        raise ValueError(f"scale must be a positive number, got {scale}")
    m = model.copy()
    for i in range(1, m.njoints):
        Y = m.inertias[i]
        m.inertias[i] = pin.Inertia(Y.mass * scale, Y.lever.copy(), Y.inertia * scale)
    return m


class FrameTask:
    """A frame's pose as the operational coordinates of
    :class:`conmech.control.operational_space.OperationalSpaceController` (``r = 6``).

    The pose is ``(p, R)`` in the world; velocities are ``(v, omega)`` of the frame origin in the
    world-aligned frame (``J_x`` is Pinocchio's ``LOCAL_WORLD_ALIGNED`` frame Jacobian) and
    ``Jdot_x v`` the origin's classical acceleration and the angular acceleration at zero joint
    acceleration. The pose error is ``(p - p_d, log3(R R_d^T))``; with ``position_only`` the
    task is the origin's position alone (``r = 3``: a redundant task on a 6-joint arm).

    Parameters
    ----------
    system : PinocchioSystem
    frame : str
        A frame of the model (an unknown name lists the frames).
    position_only : bool
        Only the frame origin's position.
    """

    def __init__(self, system, frame: str, *, position_only: bool = False):
        _require()
        check_frame(system.model, frame)
        if system.model.nq != system.model.nv:
            raise ShapeError("FrameTask needs nq == nv")
        self.model, self.frame = system.model, frame
        self.position_only = bool(position_only)
        self.r = 3 if self.position_only else 6
        self.fid = system.model.getFrameId(frame)
        self._zero = np.zeros(system.model.nv)

    def create_data(self):
        """A ``pinocchio.Data`` of this task's own."""
        return self.model.createData()

    def evaluate(self, q, v, data) -> TaskState:
        pin.forwardKinematics(self.model, data, q, v, self._zero)
        pin.computeJointJacobians(self.model, data, q)
        pin.updateFramePlacements(self.model, data)
        lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        M = data.oMf[self.fid]
        J = np.array(pin.getFrameJacobian(self.model, data, self.fid, lwa))
        acc = pin.getFrameClassicalAcceleration(self.model, data, self.fid, lwa)
        if self.position_only:
            return TaskState((M.translation.copy(), None), J[:3], acc.linear.copy())
        return TaskState((M.translation.copy(), M.rotation.copy()), J, np.concatenate((acc.linear, acc.angular)))

    def error(self, x, x_d):
        (p, R), (pd, Rd) = x, x_d
        if self.position_only:
            return p - pd
        return np.concatenate((p - pd, pin.log3(R @ Rd.T)))


def solve_frame_pose(model, frame: str, target, q_seed, *, tol: float = 1e-12, max_iter: int = 100,
                     damping: float = 1e-10):
    """Damped Gauss–Newton on ``log6(oMf^-1 target)`` from ``q_seed`` (used to put an arm on
    the constraint manifold at a start pose; not a general IK solver)."""
    _require()
    check_frame(model, frame)
    data = model.createData()
    fid = model.getFrameId(frame)
    q = np.array(q_seed, float)
    for _ in range(max_iter):
        pin.framesForwardKinematics(model, data, q)
        err = pin.log6(data.oMf[fid].actInv(target)).vector
        if np.linalg.norm(err) < tol:
            return q
        pin.computeJointJacobians(model, data, q)
        J = pin.getFrameJacobian(model, data, fid, pin.ReferenceFrame.LOCAL)
        dq = J.T @ np.linalg.solve(J @ J.T + damping * np.eye(6), err)
        q = pin.integrate(model, q, dq)
    raise RuntimeError(f"pose not reached in {max_iter} iterations (error {np.linalg.norm(err):.3e}); "
                       f"choose a seed closer to the target")
