"""MuJoCo as an independent plant (issue 7): URDF import and a plant adapter.

conmech's own simulator integrates the same equations the controllers were designed
from. This module lets the simulator drive MuJoCo instead — soft contacts (``solref``,
``solimp``), its own integrator and solver, optional joint damping — so that the
controllers meet physics conmech did not write.

- :func:`mjspec_from_urdf` imports a URDF into an ``MjSpec`` after stripping visuals and
  collision meshes (MuJoCo's URDF importer; fixed links are kept as bodies, so frames such
  as ``tool0`` survive). :func:`load_example_robot_spec` does it for the arms of
  ``example-robot-data`` (Panda: the finger joints become fixed, as the Pinocchio loader
  locks them).
- :class:`SphereObject` and :class:`FlatTool` add the Example-3 geometry: a fixed sphere
  and a thin box whose face is the tool plane ``z = 0`` of a frame, frictionless
  (``condim = 1``), with documented ``solref``/``solimp``.
- :class:`MujocoPlant` steps MuJoCo with the controller's joint torques held over a control
  period (``qfrc_applied``; the period is a whole number of MuJoCo steps) and reads q, v and
  the contact: the wrench of every tool contact from ``mj_contactForce``, mapped to joint
  space by the contact-point Jacobian (``f = sum_c J_c^T F_c``, what the controller's
  ``A^T lam`` measures), the normal force, the contact count and the signed gap of the
  tool plane to the sphere.

- :class:`MjcfPlant` steps any MJCF model of hinge, slide and free joints whose constraints are
  ``<connect>`` and ``<weld>`` equalities (closed kinematic chains such as a Delta robot, rigid
  grasps) and frictional contact pairs, and reports those rows' forces, residuals and rates, in
  the order conmech's :func:`~conmech.backends.pinocchio.loop_closures_from_mjcf` reads them; a
  free joint's state is read and written in Pinocchio's conventions (:func:`qpos_from_pinocchio`).

The same controller object runs unchanged on :class:`MujocoPlant` or on a conmech
``ConstrainedSystem``: :func:`conmech.simulate` dispatches on the plant.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import NamedTuple

import numpy as np

from ..errors import NonFiniteError, ShapeError
from ..linalg import as_vector

try:  # pragma: no cover - exercised when the extra is installed
    import mujoco
except ImportError:  # pragma: no cover
    mujoco = None

__all__ = ["mjspec_from_urdf", "load_example_robot_spec", "SphereObject", "CylinderObject", "FlatTool", "MujocoPlant",
           "ContactReading", "mass_matrix", "MjcfPlant", "ConstraintReading", "free_joints", "qpos_from_pinocchio"]

_ROBOTS = {"ur5": ("ur_description/urdf/ur5_robot.urdf", ()),
           "panda": ("panda_description/urdf/panda.urdf", ("panda_finger_joint1", "panda_finger_joint2"))}


def free_joints(m) -> tuple[tuple[int, int], ...]:
    """``(qpos address, dof address)`` of each free joint of the MuJoCo model ``m``."""
    free = int(mujoco.mjtJoint.mjJNT_FREE)
    return tuple((int(m.jnt_qposadr[j]), int(m.jnt_dofadr[j])) for j in range(m.njnt) if int(m.jnt_type[j]) == free)


def qpos_from_pinocchio(m, q, out=None) -> np.ndarray:
    """MuJoCo's ``qpos`` (first ``len(q)`` entries) of a configuration ``q`` in Pinocchio's
    conventions: each free joint's quaternion ``x y z w`` becomes MuJoCo's ``w x y z``, normalized
    (Pinocchio's MJCF parser puts the free joints in the same places of ``q``). ``out`` (optional)
    receives it."""
    q = np.asarray(q, dtype=float)
    free = free_joints(m)
    if q.ndim != 1 or (free and q.shape[0] < free[-1][0] + 7):
        raise ShapeError(f"q must be a vector holding every free joint's 7 entries (at least "
                         f"{free[-1][0] + 7 if free else 0}), got shape {q.shape}")
    out = q.copy() if out is None else out
    out[:q.shape[0]] = q
    for a, _ in free:
        x = q[a + 3:a + 7]
        nrm = float(np.sqrt(x @ x))
        if not (np.isfinite(nrm) and nrm > 0.0):
            raise NonFiniteError(f"the free joint's quaternion q[{a + 3}:{a + 7}] = {x.tolist()} is not a rotation")
        out[a + 3], out[a + 4:a + 7] = x[3] / nrm, x[:3] / nrm
    return out


def _require():
    if mujoco is None:
        raise ImportError("the MuJoCo plant needs the 'mujoco' extra: pip install 'conmech[mujoco]'")


def mjspec_from_urdf(urdf: str | Path, *, fix_joints: tuple[str, ...] = ()):
    """An ``MjSpec`` from a URDF file, with visuals and collision meshes stripped.

    Parameters
    ----------
    urdf : str or Path
        The URDF file.
    fix_joints : tuple of str
        Joints turned into fixed joints before the import (e.g. gripper fingers).

    Returns
    -------
    mujoco.MjSpec
        Bodies named after the URDF links (fixed links kept: ``fusestatic="false"``),
        joints after the URDF joints, no geoms (add contact geometry explicitly).
    """
    _require()
    root = ET.fromstring(Path(urdf).read_text())
    for link in root.iter("link"):
        for tag in ("visual", "collision"):
            for e in link.findall(tag):
                link.remove(e)
    found = set()
    for j in root.iter("joint"):
        if j.get("name") in fix_joints:
            j.set("type", "fixed")
            for tag in ("limit", "axis", "dynamics", "mimic"):
                for e in j.findall(tag):
                    j.remove(e)
            found.add(j.get("name"))
    missing = set(fix_joints) - found
    if missing:
        raise KeyError(f"fix_joints: joints {sorted(missing)} are not in {urdf}")
    for e in root.findall("mujoco"):
        root.remove(e)
    ext = ET.SubElement(root, "mujoco")
    ET.SubElement(ext, "compiler", discardvisual="true", fusestatic="false")
    return mujoco.MjSpec.from_string(ET.tostring(root, encoding="unicode"))


def load_example_robot_spec(name: str):
    """``MjSpec`` of an example-robot-data arm: "ur5" or "panda" (finger joints fixed)."""
    from .pinocchio import example_robot_data_dir

    if name not in _ROBOTS:
        raise KeyError(f"unknown robot {name!r}; known: {sorted(_ROBOTS)} (or call mjspec_from_urdf)")
    path, fixed = _ROBOTS[name]
    return mjspec_from_urdf(example_robot_data_dir() / path, fix_joints=fixed)


def mass_matrix(model, data, q) -> np.ndarray:
    """Dense joint-space mass matrix at ``q`` (``mj_fullM``; ``d.qM`` is gone in MuJoCo 4)."""
    data.qpos[:] = q
    mujoco.mj_forward(model, data)
    M = np.zeros((model.nv, model.nv))
    try:
        mujoco.mj_fullM(model, data, M)  # MuJoCo >= 4: (m, d, dst)
    except TypeError:  # pragma: no cover - MuJoCo 3.x: (m, dst, qM)
        mujoco.mj_fullM(model, M, data.qM)
    return M


def _check_solref(solref, solimp):
    solref = np.asarray(solref, float)
    solimp = np.asarray(solimp, float)
    if solref.shape != (2,) or not np.all(np.isfinite(solref)):
        raise ShapeError(f"solref must be two finite numbers (timeconst, dampratio), got {solref}")
    if solref[0] > 0 and solref[1] <= 0:
        raise ValueError(f"solref = {solref}: with a positive time constant the damping ratio must be positive")
    if solimp.shape != (5,) or not (0 < solimp[0] < 1 and 0 < solimp[1] < 1 and solimp[2] > 0):
        raise ValueError(f"solimp must be (dmin, dmax, width, midpoint, power) with 0 < dmin, dmax < 1 and "
                         f"width > 0; got {solimp}")
    return solref, solimp


@dataclass(frozen=True)
class SphereObject:
    """A sphere, fixed or moving at a constant velocity (Remark 2), frictionless contact.

    A moving sphere is a body on a slide joint along ``velocity`` (and a hinge about the world z
    axis through its centre when it spins) whose mass and inertia (:data:`DRIVEN_MASS`) make the
    contact's push on it negligible (2 N moves it by 1e-5 mm in 10 s), gravity compensated; the
    plant starts it at ``velocity`` (and ``spin``), so MuJoCo's contact sees the surface's true
    velocity. Its joints come after the robot's and are not part of the plant's state.

    Parameters
    ----------
    center : array_like (3,)
        Centre in the world [m].
    radius : float
        Radius [m].
    solref : (timeconst, dampratio)
        MuJoCo's reference spring–damper of the contact constraint: the penetration is
        driven back like a mass-normalised spring of stiffness ``1 / (timeconst^2 dampratio^2)``
        per unit impedance. Default (0.01 s, 1.0): critically damped, stiffer than MuJoCo's
        default 0.02 s. ``timeconst`` must be at least twice the MuJoCo timestep (MuJoCo
        clamps it otherwise, :class:`MujocoPlant` refuses).
    solimp : (dmin, dmax, width, midpoint, power)
        Impedance as a function of penetration; MuJoCo's default (0.9, 0.95, 0.001, 0.5, 2).
    velocity : (3,)
        The centre's velocity [m/s] (world): ``c(t) = center + velocity t`` from the plant's reset.
    spin : float
        Its angular velocity about the world z axis [rad/s] (no effect on a frictionless contact:
        the surface does not change).
    """

    center: tuple = (0.0, 0.0, 0.0)
    radius: float = 0.125
    solref: tuple = (0.01, 1.0)
    solimp: tuple = (0.9, 0.95, 0.001, 0.5, 2.0)
    velocity: tuple = (0.0, 0.0, 0.0)
    spin: float = 0.0

    def __post_init__(self):
        c = np.asarray(self.center, float)
        if c.shape != (3,) or not np.all(np.isfinite(c)):
            raise ShapeError(f"center must be 3 finite numbers, got {self.center}")
        if not self.radius > 0:
            raise ValueError(f"radius must be positive, got {self.radius}")
        u = np.asarray(self.velocity, float)
        if u.shape != (3,) or not np.all(np.isfinite(u)):
            raise ShapeError(f"velocity must be 3 finite numbers [m/s], got {self.velocity}")
        if not np.isfinite(self.spin):
            raise ValueError(f"spin must be a finite number [rad/s], got {self.spin}")
        _check_solref(self.solref, self.solimp)

    @property
    def driven(self) -> np.ndarray:
        """The initial velocities of the sphere's joints: ``|velocity|`` along it, then ``spin``
        (only those that move; empty for a fixed sphere)."""
        speed = float(np.linalg.norm(self.velocity))
        return np.array([x for x, on in ((speed, speed > 0.0), (float(self.spin), self.spin != 0.0)) if on])

    def add_to(self, spec, name: str = "object"):
        speed = float(np.linalg.norm(self.velocity))
        if speed > 0.0 or self.spin != 0.0:
            body = spec.worldbody.add_body()
            body.name = f"{name}_body"
            body.pos = list(map(float, self.center))
            body.mass = DRIVEN_MASS
            body.inertia = [DRIVEN_MASS * self.radius ** 2] * 3
            body.ipos, body.iquat = [0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]
            body.explicitinertial = True
            body.gravcomp = 1.0
            if speed > 0.0:
                j = body.add_joint()
                j.name, j.type = f"{name}_slide", mujoco.mjtJoint.mjJNT_SLIDE
                j.axis = list(map(float, np.asarray(self.velocity, float) / speed))
            if self.spin != 0.0:
                j = body.add_joint()
                j.name, j.type, j.axis = f"{name}_spin", mujoco.mjtJoint.mjJNT_HINGE, [0.0, 0.0, 1.0]
            g = body.add_geom()
            g.density = 0.0
        else:
            g = spec.worldbody.add_geom()
            g.pos = list(map(float, self.center))
        g.name = name
        g.type = mujoco.mjtGeom.mjGEOM_SPHERE
        g.size = [self.radius, 0.0, 0.0]
        g.condim, g.contype, g.conaffinity = 1, 2, 1
        g.solref, g.solimp = list(map(float, self.solref)), list(map(float, self.solimp))
        g.rgba = [0.6, 0.6, 0.8, 1.0]
        return g

    #: One constraint row (the flat tool tangent to the sphere).
    k = 1

    def reading(self, R, p, V, wrench_body, normal_force, center, velocity):
        """``(lam, residual, rate)`` of the tool–sphere contact: the summed normal force [N], the
        gap ``H = (R^T (c - p))_z - rho`` [m] and its rate ``A_b V + (R^T u)_z`` [m/s] on the sphere
        where it is now (centre ``center``, velocity ``velocity``, world)."""
        from ..contact.constraints import FlatFingerOnSphere

        at = FlatFingerOnSphere(center, self.radius)
        rate = at.rows_at(R, p) @ V + (R.T @ velocity)[2]
        return np.array([normal_force]), at.residual_at(R, p), rate

    def describe(self) -> dict:
        return {"sphere": {"center": list(map(float, self.center)), "radius": self.radius,
                           "solref": list(map(float, self.solref)), "solimp": list(map(float, self.solimp)),
                           "condim": 1, "velocity": list(map(float, self.velocity)), "spin": float(self.spin)}}


@dataclass(frozen=True)
class CylinderObject:
    """A fixed cylinder of finite length, frictionless contact: the object of
    :class:`conmech.backends.pinocchio.FlatToolOnCylinder` (whose cylinder is infinite). MuJoCo's
    box–cylinder collision gives a flat tool lying on it two contacts, at the ends of the contact
    segment, so the line contact holds the tool's tilt across the generator as conmech's second row.

    Parameters
    ----------
    point : array_like (3,)
        The middle of its axis [m] (world).
    axis : array_like (3,)
        The axis direction (world).
    radius : float
        [m].
    half_length : float
        Half its length [m].
    solref, solimp
        As :class:`SphereObject`.
    zero : array_like (3,), optional
        Where the contact angle is measured from (:func:`conmech.backends.pinocchio.cylinder_parameters`).
    """

    point: tuple = (0.5, 0.0, 0.25)
    axis: tuple = (0.0, 1.0, 0.0)
    radius: float = 0.08
    half_length: float = 0.3
    solref: tuple = (0.01, 1.0)
    solimp: tuple = (0.9, 0.95, 0.001, 0.5, 2.0)
    zero: tuple | None = None

    #: Two constraint rows (the axis in front of the tool plane, and parallel to it).
    k = 2
    driven = np.zeros(0)

    def __post_init__(self):
        self.parameters  # noqa: B018 - validates (and keeps) the cylinder's floats
        if not (np.isfinite(self.half_length) and self.half_length > 0):
            raise ValueError(f"half_length must be a positive number of metres, got {self.half_length!r}")
        _check_solref(self.solref, self.solimp)

    @cached_property
    def parameters(self) -> np.ndarray:
        """The cylinder's floats for :func:`conmech._jit.tree.cylinder_tool_terms` (computed once;
        read-only)."""
        from .pinocchio import cylinder_parameters

        out = cylinder_parameters(self.point, self.axis, self.radius, self.zero)
        out.setflags(write=False)
        return out

    def add_to(self, spec, name: str = "object"):
        multi = getattr(mujoco.mjtEnableBit, "mjENBL_MULTICCD", None)
        if multi is not None:  # (MuJoCo versions where several contacts per convex pair are opt-in)
            spec.option.enableflags |= int(multi)
        g = spec.worldbody.add_geom()
        g.name = name
        g.type = mujoco.mjtGeom.mjGEOM_CYLINDER
        g.size = [float(self.radius), float(self.half_length), 0.0]
        g.pos = list(map(float, self.point))
        quat = np.zeros(4)
        a = np.asarray(self.axis, float)
        mujoco.mju_quatZ2Vec(quat, a / np.linalg.norm(a))
        g.quat = quat.tolist()
        g.condim, g.contype, g.conaffinity = 1, 2, 1
        g.solref, g.solimp = list(map(float, self.solref)), list(map(float, self.solimp))
        g.rgba = [0.6, 0.6, 0.8, 1.0]
        return g

    def reading(self, R, p, V, wrench_body, normal_force, center, velocity):
        """``(lam, residual, rate)`` of the line contact: the multipliers of
        :class:`~conmech.backends.pinocchio.FlatToolOnCylinder` that give MuJoCo's contact wrench on
        the tool (body axes, about its origin: ``A_b^T lam = W_b`` in least squares; normal force
        [N], moment across the contact line [N m]), its residual ``H`` [m, -] and rate ``A_b V``."""
        from .._jit.tree import cylinder_tool_terms

        vals, rows, bias = np.empty(6), np.empty((6, 6)), np.empty(6)
        cylinder_tool_terms(np.ascontiguousarray(R), np.ascontiguousarray(p, dtype=float), V, np.zeros(6),
                            self.parameters, vals, rows, bias)
        Ab = rows[:2]
        lam = np.linalg.lstsq(Ab.T, wrench_body, rcond=None)[0]
        return lam, vals[:2].copy(), Ab @ V

    def describe(self) -> dict:
        return {"cylinder": {"point": list(map(float, self.point)), "axis": list(map(float, self.axis)),
                             "radius": self.radius, "half_length": self.half_length,
                             "solref": list(map(float, self.solref)), "solimp": list(map(float, self.solimp)),
                             "condim": 1, "zero": None if self.zero is None else list(map(float, self.zero))}}


@dataclass(frozen=True)
class FlatTool:
    """A thin massless box fixed to the body of ``frame`` whose face is the frame's plane
    ``z = 0`` (the box lies on ``z < 0``; the object is on the ``+z`` side, as
    :class:`conmech.backends.pinocchio.FlatToolOnSphere`).

    Parameters
    ----------
    frame : str
        Body of the MuJoCo model (URDF link, e.g. ``tool0``).
    half_size : float
        Half side of the square face [m] (should cover the chart's ``finger_radius``).
    thickness : float
        Box thickness [m].
    """

    frame: str = "tool0"
    half_size: float = 0.06
    thickness: float = 0.01

    def add_to(self, spec, name: str = "tool"):
        body = spec.body(self.frame)
        if body is None:
            raise KeyError(f"frame {self.frame!r} is not a body of the MuJoCo model; bodies: "
                           f"{[b.name for b in spec.bodies]}")
        g = body.add_geom()
        g.name = name
        g.type = mujoco.mjtGeom.mjGEOM_BOX
        g.size = [self.half_size, self.half_size, 0.5 * self.thickness]
        g.pos = [0.0, 0.0, -0.5 * self.thickness]
        g.mass = 0.0
        g.condim, g.contype, g.conaffinity = 1, 1, 2
        g.rgba = [0.8, 0.4, 0.2, 1.0]
        return g


class ContactReading(NamedTuple):
    """What the plant reports at a sample (immutable).

    Attributes
    ----------
    force : ndarray (n,)
        Generalized contact force on the arm, ``sum_c J_c^T F_c`` (joint space) — what a
        conmech plant reports as ``A^T lam``.
    lam : ndarray (k,)
        On a sphere: the sum of the contact normal forces [N] (> 0 pushing), the multiplier of
        :class:`conmech.backends.pinocchio.FlatToolOnSphere` on a rigid contact. On a cylinder: the
        multipliers of :class:`conmech.backends.pinocchio.FlatToolOnCylinder` (normal force [N],
        moment across the contact line [N m]) that give the contact wrench.
    residual : ndarray (k,)
        The constraint's residual at the tool pose: on a sphere the signed distance of the tool
        plane, ``H = (R^T (c - p))_z - rho`` [m] (< 0 is penetration); on a cylinder the same of its
        axis and the tilt ``a_z`` [-].
    residual_rate : ndarray (k,)
        ``dH/dt = A_body V`` [m/s, 1/s].
    wrench : ndarray (6,)
        Contact wrench on the tool in the world: force, and moment about the tool-frame origin.
    n_contacts : int
        Number of active tool–object contacts.
    """

    force: np.ndarray
    lam: np.ndarray
    residual: np.ndarray
    residual_rate: np.ndarray
    wrench: np.ndarray
    n_contacts: int


#: Mass [kg] (and inertia, times the radius squared [kg m^2]) of a driven body (a moving sphere).
DRIVEN_MASS = 1e6


class _MujocoEngine:
    """What every MuJoCo plant shares: the checks of its settings, the state, the step count of a
    control period, and stepping under held joint torques (``qfrc_applied``); ``model``, ``data``
    and ``n`` are set by the subclass (with :meth:`_attach`). Driven joints (a moving sphere's,
    :attr:`_driven` their initial velocities) come after the ``n`` joints of the state."""

    _driven = np.zeros(0)

    @staticmethod
    def _check_timestep(timestep) -> float:
        if not (timestep > 0 and np.isfinite(timestep)):
            raise ValueError(f"timestep must be a positive number of seconds, got {timestep}")
        return float(timestep)

    @staticmethod
    def _integrator(name: str):
        mi = mujoco.mjtIntegrator
        integrators = {"euler": mi.mjINT_EULER, "implicitfast": mi.mjINT_IMPLICITFAST, "rk4": mi.mjINT_RK4,
                       "implicit": mi.mjINT_IMPLICIT}
        if name not in integrators:
            raise ValueError(f"unknown integrator {name!r}; choose one of {sorted(integrators)}")
        return integrators[name]

    def _attach(self, m, joint_damping, *, add: bool, free: bool = False) -> None:
        """Take the compiled model ``m``: hinge and slide joints (and, with ``free``, free joints),
        the joint damping (validated) added to the file's (``add``) or in its place, ``n``, ``nq``
        and the coordinate names (a free joint's ``NAME[0]`` ... ``NAME[5]``)."""
        jt = mujoco.mjtJoint
        kinds = (jt.mjJNT_HINGE, jt.mjJNT_SLIDE) + ((jt.mjJNT_FREE,) if free else ())
        if not np.all(np.isin(m.jnt_type, kinds)):
            raise ValueError(f"{type(self).__name__} supports hinge, slide{' and free' if free else ''} joints only")
        self.model = m
        self.n = m.nv - self._driven.size
        self.nq = m.nq - self._driven.size
        #: per free joint: its first index in qpos and in qvel (the same in Pinocchio's q and v)
        self._free = free_joints(m)
        self._R = np.empty(9)
        given = np.asarray(joint_damping, float)
        damping = np.array(np.broadcast_to(given, (self.n,)))
        if np.any(damping < 0) or not np.all(np.isfinite(damping)):
            raise ValueError(f"joint_damping must be finite and >= 0, got {joint_damping}")
        if given.ndim == 0:  # a scalar damps the joints, not a free body's motion in the world
            for _, b in self._free:
                damping[b:b + 6] = 0.0
        m.dof_damping[:self.n] = m.dof_damping[:self.n] + damping if add else damping
        names = []
        for i in range(self.n):
            j = int(m.dof_jntid[i])
            names.append(m.joint(j).name if m.jnt_type[j] != jt.mjJNT_FREE
                         else f"{m.joint(j).name}[{i - int(m.jnt_dofadr[j])}]")
        self.coordinate_names = tuple(names)

    # -- a free joint in Pinocchio's conventions ----------------------------------------------
    # MuJoCo's free joint: qpos (position, quaternion w x y z), qvel (the origin's world velocity,
    # the angular velocity in the body's axes). Pinocchio's free flyer: q (position, quaternion
    # x y z w), v (the origin's velocity and the angular velocity, both in the body's axes).
    def _rotation(self, qadr: int) -> np.ndarray:
        """The body's rotation (3, 3) from MuJoCo's quaternion at ``qpos[qadr + 3:]``."""
        mujoco.mju_quat2Mat(self._R, self.data.qpos[qadr + 3:qadr + 7])
        return self._R.reshape(3, 3)

    def _set_state(self, q, v) -> None:
        """Write Pinocchio's ``(q, v)`` into MuJoCo's qpos and qvel."""
        d, n = self.data, self.n
        qpos_from_pinocchio(self.model, q, d.qpos)
        d.qvel[:n] = v
        for a, b in self._free:
            d.qvel[b:b + 3] = self._rotation(a) @ v[b:b + 3]

    def _world_to_body(self, x) -> np.ndarray:
        """A copy of the first ``n`` entries of ``x`` (a MuJoCo qvel-shaped velocity, acceleration
        or generalized force) with each free joint's linear part turned from world to body axes."""
        out = np.array(x[:self.n], dtype=float)
        for a, b in self._free:
            out[b:b + 3] = self._rotation(a).T @ out[b:b + 3]
        return out

    def _contact_force_on(self, i: int, geom: int) -> np.ndarray:
        """The world force (3,) [N] that MuJoCo's contact ``i`` exerts on ``geom`` (one of its two
        geoms). MuJoCo's contact frame has its first axis along the normal from geom1 to geom2 and
        ``mj_contactForce`` gives the force geom1 exerts on geom2 in that frame."""
        c = self.data.contact[i]
        mujoco.mj_contactForce(self.model, self.data, i, self._f6)
        F = c.frame.reshape(3, 3).T @ self._f6[:3]
        return F if c.geom2 == geom else -F

    # -- state -------------------------------------------------------------------------
    def reset(self, q, v) -> None:
        """Set the state (and clear warm starts, applied forces and time)."""
        q = as_vector(q, "q", self.nq)  # shape and finiteness (ShapeError, NonFiniteError)
        v = as_vector(v, "v", self.n)
        if q.ndim != 1 or v.ndim != 1:
            raise ShapeError(f"q and v must have shapes ({self.nq},) and ({self.n},), got {q.shape} and {v.shape}")
        mujoco.mj_resetData(self.model, self.data)
        self._set_state(q, v)
        self.data.qvel[self.n:] = self._driven  # a moving sphere at its t = 0 place and velocity
        mujoco.mj_forward(self.model, self.data)

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """Copies of (q, v) (nq,), (n,) in Pinocchio's conventions (a free joint's quaternion
        ``x y z w`` and its linear velocity in the body's axes)."""
        q = self.data.qpos[:self.nq].copy()
        for a, _ in self._free:
            q[a + 3:a + 6], q[a + 6] = self.data.qpos[a + 4:a + 7], self.data.qpos[a + 3]
        return q, self._world_to_body(self.data.qvel)

    def steps_per_period(self, period: float) -> int:
        """MuJoCo steps in one control period; raises unless the period is a whole multiple."""
        r = period / self.timestep
        n = int(round(r))
        if n < 1 or abs(r - n) > 1e-9 * max(1.0, r):
            raise ValueError(f"control period {period} s is not a whole multiple of the MuJoCo timestep "
                             f"{self.timestep} s; choose the timestep accordingly")
        return n

    def advance(self, tau, steps: int) -> None:
        """Hold the joint torques ``tau`` (n,) over ``steps`` MuJoCo steps (a free joint's force in its
        body's axes, Pinocchio's convention; 0 steps: only ``mj_forward`` under them)."""
        d = self.data
        d.qfrc_applied[:self.n] = tau
        held = [(a, b, np.array(tau[b:b + 3], dtype=float)) for a, b in self._free]
        for a, b, f in held:  # a free joint's force is held in its body's axes (as on conmech's plant);
            d.qfrc_applied[b:b + 3] = self._rotation(a) @ f  # MuJoCo's is in world axes: turned each step
        held = [h for h in held if np.any(h[2] != 0.0)]
        for _ in range(steps):
            mujoco.mj_step(self.model, d)
            for a, b, f in held:
                d.qfrc_applied[b:b + 3] = self._rotation(a) @ f
        mujoco.mj_forward(self.model, d)  # contact and forces at the new state, under the held torque
        if not (np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel))):
            from ..errors import SimulationError

            bad = int(np.flatnonzero(~np.isfinite(np.concatenate((d.qpos, d.qvel))))[0])
            raise SimulationError(f"MuJoCo state became non-finite at t = {d.time:.6g} s", time=float(d.time),
                                  coordinate=f"x[{bad}]")


class MujocoPlant(_MujocoEngine):
    """MuJoCo stepping an arm that presses a flat tool on a sphere or a cylinder, driven by joint
    torques.

    Parameters
    ----------
    spec : mujoco.MjSpec or str
        The arm (e.g. :func:`load_example_robot_spec`) or an example-robot-data name; it is
        copied, then the tool and the sphere are added.
    tool : FlatTool
    sphere : SphereObject or CylinderObject
        The object the tool presses on (default a :class:`SphereObject`).
    timestep : float
        MuJoCo's step [s] (default 0.5 ms). A control period must be a whole multiple.
    integrator : {"euler", "implicitfast", "rk4", "implicit"}
    joint_damping : float or array_like (n,)
        Viscous joint damping set on every joint, in place of the URDF's [N·m·s/rad] (unknown to the
        controller).
    gravity : float
        Magnitude along -z [m/s^2].
    mass_scale : float
        Every body's mass and rotational inertia times this (a heavier or lighter real robot
        than the URDF the controller's model is built from).

    Attributes
    ----------
    n, nq : int
        Joint count (velocity and configuration: hinge/slide joints only).
    k : int
        The object's constraint rows (1 on a sphere, 2 on a cylinder).
    model, data : mujoco.MjModel, mujoco.MjData
    """

    def __init__(self, spec, tool: FlatTool | None = None, sphere: SphereObject | CylinderObject | None = None, *,
                 timestep: float = 5e-4, integrator: str = "euler", joint_damping=0.0, gravity: float = 9.81,
                 mass_scale: float = 1.0):
        _require()
        if isinstance(spec, str):
            spec = load_example_robot_spec(spec)
        else:
            spec = spec.copy()
        self.tool = tool or FlatTool()
        self.sphere = sphere or SphereObject()
        self.k = self.sphere.k
        timestep = self._check_timestep(timestep)
        if self.sphere.solref[0] > 0 and self.sphere.solref[0] < 2 * timestep:
            raise ValueError(f"sphere.solref timeconst {self.sphere.solref[0]} < 2 * timestep = {2 * timestep}: "
                             f"MuJoCo would clamp it; lower the timestep or raise the time constant")
        code = self._integrator(integrator)
        self._driven = self.sphere.driven
        self.tool.add_to(spec)
        self.sphere.add_to(spec)
        spec.option.timestep = timestep
        spec.option.integrator = code
        spec.option.gravity = [0.0, 0.0, -float(gravity)]
        self.spec = spec
        self._attach(spec.compile(), joint_damping, add=False)  # in place of the URDF's (Panda's 0.003)
        m = self.model
        if not (mass_scale > 0 and np.isfinite(mass_scale)):
            raise ValueError(f"mass_scale must be a positive number, got {mass_scale}")
        self.mass_scale = float(mass_scale)
        m.body_mass[1:] *= self.mass_scale  # every body but the world: as backends.pinocchio.scaled_masses
        m.body_inertia[1:] *= self.mass_scale
        self.data = mujoco.MjData(m)
        mujoco.mj_setConst(m, self.data)  # the constants derived from the masses
        self.timestep = timestep
        self.integrator = integrator
        self._tool_geom = m.geom("tool").id
        self._object_geom = m.geom("object").id
        self._tool_body = m.body(self.tool.frame).id
        self._jacp = np.zeros((3, m.nv))
        self._jacr = np.zeros((3, m.nv))
        self._f6 = np.zeros(6)
        self._object_body = m.geom_bodyid[self._object_geom]  # the world for a fixed sphere
        self._vel = np.zeros(6)

    # -- contact -----------------------------------------------------------------------
    def contact(self) -> ContactReading:
        """The contact at the current state (after :meth:`reset` or :meth:`advance`)."""
        m, d = self.model, self.data
        f = np.zeros(self.n)
        wrench = np.zeros(6)
        fn, count = 0.0, 0
        p_tool = d.xpos[self._tool_body]
        for i in range(d.ncon):
            c = d.contact[i]
            pair = (c.geom1, c.geom2)
            if self._tool_geom not in pair or self._object_geom not in pair or c.efc_address < 0:
                continue
            F = self._contact_force_on(i, self._tool_geom)
            fn += float(self._f6[0])
            count += 1
            mujoco.mj_jac(m, d, self._jacp, self._jacr, c.pos, self._tool_body)
            f += self._jacp[:, :self.n].T @ F
            wrench[:3] += F
            r = c.pos - p_tool
            wrench[3:] += (r[1] * F[2] - r[2] * F[1], r[2] * F[0] - r[0] * F[2], r[0] * F[1] - r[1] * F[0])
        # the multipliers, the gap H and its rate from the object's constraint at the tool pose, on
        # the object where it is now (a moving sphere's centre and velocity)
        R = d.xmat[self._tool_body].reshape(3, 3)
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, self._tool_body, self._vel, 1)  # (rot, lin), local
        V = np.concatenate((self._vel[3:], self._vel[:3]))  # conmech's twist order (v, omega)
        center, u = np.asarray(getattr(self.sphere, "center", np.zeros(3)), float), np.zeros(3)
        if self._driven.size:
            center = d.xpos[self._object_body].copy()
            mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, self._object_body, self._vel, 0)  # world
            u = self._vel[3:].copy()
        wb = np.concatenate((R.T @ wrench[:3], R.T @ wrench[3:]))
        lam, gap, rate = self.sphere.reading(R, p_tool, V, wb, fn, center, u)
        return ContactReading(f, lam, gap, rate, wrench, count)

    def mjcf(self) -> str:
        """The plant's model (arm, tool, sphere, options) as MJCF text, e.g. to save it or to open
        it in MuJoCo's viewer; joint damping set on the compiled model is included."""
        for i in range(self.model.nv):
            j = self.spec.joints[i]
            if np.ndim(j.damping):  # MuJoCo 4: (linear, ...) coefficients
                d = np.array(j.damping, float)
                d[0] = self.model.dof_damping[i]
                j.damping = d
            else:  # pragma: no cover - MuJoCo 3.x: a scalar
                j.damping = float(self.model.dof_damping[i])
        return self.spec.to_xml()

    def describe(self) -> dict:
        return {"engine": f"MuJoCo {mujoco.__version__}", "timestep": self.timestep, "integrator": self.integrator,
                "joint_damping": self.model.dof_damping.tolist(), "tool": {"frame": self.tool.frame,
                "half_size": self.tool.half_size, "thickness": self.tool.thickness},
                **self.sphere.describe()}


#: Farther than this [m] the gap of a contact pair is not computed (NaN).
_FAR = 1e3


class ConstraintReading(NamedTuple):
    """The constraints of an :class:`MjcfPlant` at a sample: its equalities, then its contact pairs.

    Attributes
    ----------
    force : ndarray (n,)
        Their generalized force ``J^T f`` (conmech's ``A^T lam``; a free joint's in Pinocchio's
        coordinates, its force in the body's axes).
    lam : ndarray (k,)
        Their forces in conmech's conventions, up to MuJoCo's constraint softness: for a connect
        MuJoCo's ``efc_force`` [N] (the multipliers of
        :class:`~conmech.backends.pinocchio.LoopConnect`); for a weld the multipliers of
        :class:`~conmech.backends.pinocchio.LoopWeld` — force [N] and torque [N m] in world axes at
        ``body2``'s origin, converted from MuJoCo's rows through their generalized force; then per
        contact pair the world force on its first geom [N] (and for ``condim 4`` the torque on it
        about the normal from the second geom [N m]).
    residual : ndarray (k,)
        Their violations: ``efc_pos`` of the equalities (a connect's ``p_1 - p_2`` [m], a weld's
        position and rotation errors in MuJoCo's convention), then per contact pair the segment
        between the geoms' nearest points [m] (NaN beyond 1 km; 0 for a spin row).
    residual_rate : ndarray (k,)
        Their rates: ``efc_vel`` of the equalities, then per contact pair the relative velocity of
        the first body's material point at the contact [m/s] (and the relative spin about the normal
        [rad/s]).
    n_contacts : int
        Rows active: the equality rows, and 3 (4) per contact pair in contact (``k`` while every
        constraint holds).
    """

    force: np.ndarray
    lam: np.ndarray
    residual: np.ndarray
    residual_rate: np.ndarray
    n_contacts: int


class MjcfPlant(_MujocoEngine):
    """MuJoCo stepping an MJCF model of hinge, slide and free joints under joint torques, with its
    active ``<connect>`` (3 rows each: the loop closures of a closed chain) and ``<weld>``
    equalities (6 rows: a rigid grasp) as the plant's constraints, in the order of the file (that
    of :func:`~conmech.backends.pinocchio.loop_closures_from_mjcf`). A connect's rows are
    :class:`~conmech.backends.pinocchio.LoopConnect`'s; a weld's rotation rows are MuJoCo's own
    (from the relative quaternion), not :class:`~conmech.backends.pinocchio.LoopWeld`'s, so compare
    welds through the generalized force :attr:`ConstraintReading.force` (the same covector in
    both conventions).

    A free joint (a floating object) is read and written in Pinocchio's conventions, those of
    :class:`~conmech.backends.pinocchio.PinocchioSystem`'s free flyer: ``q`` holds its position and
    quaternion ``x y z w`` (MuJoCo's qpos ``w x y z``), ``v`` its origin's velocity and its angular
    velocity in the body's axes (MuJoCo's qvel has the linear part in world axes); accelerations and
    generalized forces are turned alike. Its joint must come in the same place of ``q`` as in
    Pinocchio's model of the same file (MuJoCo needs free joints on top-level bodies, which
    Pinocchio's parser skips: :func:`~conmech.backends.mjcf.pinocchio_mjcf`).

    Frictional contacts between pairs of geoms (``contact_pairs``, e.g. fingertips on an object)
    are reported after the equalities, 3 rows each, as the point contacts of
    :class:`~conmech.backends.pinocchio.LoopConnect` (``frame`` the first geom's body): ``lam`` the
    world force MuJoCo's contacts of the pair exert on the first geom [N], ``residual`` the segment
    between the geoms' nearest points ``p_1 - p_2`` (zero while touching; its length is the gap when
    the contact is lost), ``residual_rate`` the velocity of the first body's material point at the
    contact relative to the second's (its tangential part is the slip velocity).

    Parameters
    ----------
    mjcf : str or Path
        A file, or MJCF text (starting with ``<``).
    timestep : float, optional
        MuJoCo's step [s] (default: the file's).
    integrator : {"euler", "implicitfast", "rk4", "implicit"}, optional
        Default: the file's.
    joint_damping : float or array_like (n,)
        Viscous damping added to every joint's (the file's) [N m s/rad or N s/m] (unknown to the
        controller); a scalar leaves free joints undamped (an array gives every velocity coordinate's).
    contact_pairs : sequence of (str, str), optional
        Geom names whose contacts are constraints of the plant: 3 rows each, 4 for geoms of
        ``condim 4`` (a soft finger: the 4th row the torque about the normal from the second geom
        toward the first [N m], as :class:`~conmech.backends.pinocchio.RollingSpheres` with
        ``spin=False``).

    Raises
    ------
    ValueError
        For joints other than hinge/slide/free, active equalities other than connect and weld, or a geom
        name the model does not have.
    """

    def __init__(self, mjcf, *, timestep: float | None = None, integrator: str | None = None, joint_damping=0.0,
                 contact_pairs=()):
        _require()
        text = str(mjcf)
        m = (mujoco.MjModel.from_xml_string(text) if text.lstrip().startswith("<")
             else mujoco.MjModel.from_xml_path(text))
        if timestep is not None:
            m.opt.timestep = self._check_timestep(timestep)
        if integrator is not None:
            m.opt.integrator = self._integrator(integrator)
        self._attach(m, joint_damping, add=True, free=True)
        active = [i for i in range(m.neq) if m.eq_active0[i]]
        rows = {int(mujoco.mjtEq.mjEQ_CONNECT): 3, int(mujoco.mjtEq.mjEQ_WELD): 6}
        bad = [i for i in active if int(m.eq_type[i]) not in rows]
        if bad:
            raise ValueError(f"equality {m.equality(bad[0]).name or bad[0]!r} is neither a connect nor a weld; "
                             f"MjcfPlant reports <connect> and <weld> loop closures only")
        self.k_equality = sum(rows[int(m.eq_type[i])] for i in active)
        weld = int(mujoco.mjtEq.mjEQ_WELD)
        body = int(mujoco.mjtObj.mjOBJ_BODY)
        site_based = [i for i in active if int(m.eq_type[i]) == weld and int(m.eq_objtype[i]) != body]
        if site_based:
            raise ValueError(f"weld {m.equality(site_based[0]).name or site_based[0]!r} is site-based; MjcfPlant "
                             f"reports body-based welds (body1, body2) only")
        # per active weld: its index, and its bodies (the multipliers are reported at body2's origin)
        self._welds = {i: (int(m.eq_obj1id[i]), int(m.eq_obj2id[i])) for i in active if int(m.eq_type[i]) == weld}
        geoms = {m.geom(i).name for i in range(m.ngeom)}
        pairs = []
        for pair in contact_pairs:
            if len(pair) != 2 or any(g not in geoms for g in pair):
                raise ValueError(f"contact pair {pair!r}: two geom names of the model are needed; geoms: "
                                 f"{', '.join(sorted(g for g in geoms if g))}")
            g1, g2 = m.geom(pair[0]).id, m.geom(pair[1]).id
            if g1 == g2 or {g1, g2} in [set(p) for p in pairs]:
                raise ValueError(f"contact pair {pair!r}: two different geoms, each pair once")
            if not ((m.geom_contype[g1] & m.geom_conaffinity[g2]) or (m.geom_contype[g2] & m.geom_conaffinity[g1])):
                raise ValueError(f"contact pair {pair!r}: MuJoCo never collides these geoms (contype/conaffinity); "
                                 f"set their bits so that they touch")
            condim = max(m.geom_condim[g1], m.geom_condim[g2])
            if condim > 4:
                raise ValueError(f"contact pair {pair!r}: condim {condim} (rolling friction) is not reported as a "
                                 f"point contact; give the geoms condim 1, 3 or 4 (a soft finger)")
            pairs.append((g1, g2, 4 if condim == 4 else 3))
        self.contact_pairs = tuple(tuple(p) for p in contact_pairs)
        self._pairs = pairs
        self.k = self.k_equality + sum(p[2] for p in pairs)
        self.data = mujoco.MjData(m)
        self.timestep = float(m.opt.timestep)
        self._vec = np.zeros(self.n)
        self._jac = (np.zeros((3, self.n)), np.zeros((3, self.n)), np.zeros((3, self.n)), np.zeros((3, self.n)))
        self._f6, self._fromto = np.zeros(6), np.zeros(6)

    def acceleration(self, q, v, tau) -> np.ndarray:
        """MuJoCo's constrained joint acceleration ``qacc`` (n,) at ``(q, v)`` under the joint
        torques ``tau`` (the plant's state is set to ``(q, v)``), in Pinocchio's conventions: a
        free joint's ``dv/dt`` with ``v = (R^T pdot, w)``, i.e. ``R^T pddot - w x v_lin``, and
        MuJoCo's angular part."""
        self.reset(q, v)
        tau = as_vector(tau, "tau", self.n)
        self.advance(tau, 0)  # (no step: the torques in MuJoCo's axes, then mj_forward)
        a = self._world_to_body(self.data.qacc)
        v = np.asarray(v, dtype=float)
        for _, b in self._free:
            a[b:b + 3] -= np.cross(v[b + 3:b + 6], v[b:b + 3])
        return a

    def contact(self) -> ConstraintReading:
        """The equality rows and the contact pairs at the current state (after :meth:`reset` or
        :meth:`advance`)."""
        m, d = self.model, self.data
        eq = np.flatnonzero(d.efc_type[: d.nefc] == int(mujoco.mjtConstraint.mjCNSTR_EQUALITY))
        f = np.zeros(d.nefc)
        f[eq] = d.efc_force[eq]
        mujoco.mj_mulJacTVec(m, d, self._vec, f)
        lam, res, rate = (np.full(self.k, np.nan) for _ in range(3))
        lam[: eq.size], res[: eq.size], rate[: eq.size] = d.efc_force[eq], d.efc_pos[eq], d.efc_vel[eq]
        ids = d.efc_id[eq]
        for w, bodies in self._welds.items():
            rows = np.flatnonzero(ids == w)
            if rows.size:
                lam[rows] = self._weld_multipliers(eq[rows], *bodies)
        force, active = self._vec.copy(), int(eq.size)
        first = self.k_equality
        for g1, g2, rows in self._pairs:
            r = slice(first, first + 3)
            F1, torsion, touching = self._pair_force(g1, g2, rows == 4, force)
            active += rows * touching
            lam[r] = F1
            if mujoco.mj_geomDistance(m, d, g1, g2, _FAR, self._fromto) < _FAR:  # else: NaN (farther than _FAR)
                p1, p2 = self._fromto[:3], self._fromto[3:]
                res[r] = p1 - p2
                rate[r] = self._point_velocity(m.geom_bodyid[g1], p1) - self._point_velocity(m.geom_bodyid[g2], p1)
            if rows == 4:  # the spin about the normal from geom2 toward geom1
                n = self._normal(g1, g2)
                lam[first + 3], res[first + 3] = torsion, 0.0
                rate[first + 3] = n @ (self._angular_velocity(m.geom_bodyid[g1])
                                       - self._angular_velocity(m.geom_bodyid[g2]))
            first += rows
        return ConstraintReading(self._world_to_body(force), lam, res, rate, active)

    def _normal(self, g1: int, g2: int) -> np.ndarray:
        """The unit vector from ``g2``'s centre toward ``g1``'s (a sphere pair's contact normal)."""
        d = self.data.geom_xpos[g1] - self.data.geom_xpos[g2]
        return d / np.linalg.norm(d)

    def _angular_velocity(self, body: int) -> np.ndarray:
        jp, jr = self._jac[0], self._jac[1]
        mujoco.mj_jac(self.model, self.data, jp, jr, self.data.xpos[body], body)
        return jr @ self.data.qvel

    def _weld_multipliers(self, efc_rows, b1: int, b2: int) -> np.ndarray:
        """A weld's multipliers in the convention of :class:`~conmech.backends.pinocchio.LoopWeld`:
        the force [N] and torque [N m] (world axes, at ``body2``'s origin) of the least-squares
        solution of ``A_w^T lam = J_w^T f_w``, ``A_w`` the rows of ``body1``'s velocity relative to
        ``body2``'s at that point (the weld's generalized force lies in their span)."""
        m, d = self.model, self.data
        f = np.zeros(d.nefc)
        f[efc_rows] = d.efc_force[efc_rows]
        gen = np.zeros(self.n)
        mujoco.mj_mulJacTVec(m, d, gen, f)
        jp1, jr1, jp2, jr2 = self._jac
        p = d.xpos[b2]
        mujoco.mj_jac(m, d, jp1, jr1, p, b1)
        mujoco.mj_jac(m, d, jp2, jr2, p, b2)
        Aw = np.vstack((jp1 - jp2, jr1 - jr2))
        return np.linalg.lstsq(Aw.T, gen, rcond=None)[0]

    def _point_velocity(self, body: int, p) -> np.ndarray:
        jp, jr = self._jac[0], self._jac[1]
        mujoco.mj_jac(self.model, self.data, jp, jr, p, body)
        return jp @ self.data.qvel

    def _pair_force(self, g1: int, g2: int, torsion: bool, force: np.ndarray) -> tuple[np.ndarray, float, bool]:
        """The world force MuJoCo's contacts between geoms ``g1`` and ``g2`` exert on ``g1``, with
        ``torsion`` the torque on ``g1`` about the normal from ``g2`` toward it [N m] (else 0), and
        whether there are any; their generalized force is added to ``force`` (n,)."""
        m, d = self.model, self.data
        F1, tau, touching = np.zeros(3), 0.0, False
        jp1, jr1, jp2, jr2 = self._jac
        for i in range(d.ncon):
            c = d.contact[i]
            if {c.geom1, c.geom2} != {g1, g2} or c.efc_address < 0:
                continue
            touching = True
            on1 = self._contact_force_on(i, g1)
            F1 += on1
            mujoco.mj_jac(m, d, jp1, jr1, c.pos, m.geom_bodyid[g1])
            mujoco.mj_jac(m, d, jp2, jr2, c.pos, m.geom_bodyid[g2])
            force += jp1.T @ on1 - jp2.T @ on1
            if torsion:  # MuJoCo's torsional torque on geom2 about its normal (geom1 to geom2): on g1 about ours
                t = float(self._f6[3])
                tau += t
                torque = t * self._normal(g1, g2)
                force += jr1.T @ torque - jr2.T @ torque
        return F1, tau, touching

    def describe(self) -> dict:
        m = self.model
        return {"engine": f"MuJoCo {mujoco.__version__}", "timestep": self.timestep,
                "integrator": mujoco.mjtIntegrator(m.opt.integrator).name, "joint_damping": m.dof_damping.tolist(),
                "equalities": [{"name": m.equality(i).name, "solref": m.eq_solref[i].tolist(),
                                "solimp": m.eq_solimp[i].tolist()} for i in range(m.neq)],
                "contact_pairs": [list(p) for p in self.contact_pairs]}
