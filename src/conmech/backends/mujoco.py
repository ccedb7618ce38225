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

- :class:`MjcfPlant` steps any MJCF model of hinge and slide joints whose constraints are
  ``<connect>`` equalities (closed kinematic chains such as a Delta robot) and reports those rows'
  forces, residuals and rates, in the order conmech's
  :func:`~conmech.backends.pinocchio.loop_closures_from_mjcf` reads them.

The same controller object runs unchanged on :class:`MujocoPlant` or on a conmech
``ConstrainedSystem``: :func:`conmech.simulate` dispatches on the plant.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np

from ..errors import ShapeError
from ..linalg import as_vector

try:  # pragma: no cover - exercised when the extra is installed
    import mujoco
except ImportError:  # pragma: no cover
    mujoco = None

__all__ = ["mjspec_from_urdf", "load_example_robot_spec", "SphereObject", "FlatTool", "MujocoPlant",
           "ContactReading", "mass_matrix", "MjcfPlant", "ConstraintReading"]

_ROBOTS = {"ur5": ("ur_description/urdf/ur5_robot.urdf", ()),
           "panda": ("panda_description/urdf/panda.urdf", ("panda_finger_joint1", "panda_finger_joint2"))}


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
    """A fixed sphere (world body), frictionless contact.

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
    """

    center: tuple = (0.0, 0.0, 0.0)
    radius: float = 0.125
    solref: tuple = (0.01, 1.0)
    solimp: tuple = (0.9, 0.95, 0.001, 0.5, 2.0)

    def __post_init__(self):
        c = np.asarray(self.center, float)
        if c.shape != (3,) or not np.all(np.isfinite(c)):
            raise ShapeError(f"center must be 3 finite numbers, got {self.center}")
        if not self.radius > 0:
            raise ValueError(f"radius must be positive, got {self.radius}")
        _check_solref(self.solref, self.solimp)

    def add_to(self, spec, name: str = "object"):
        g = spec.worldbody.add_geom()
        g.name = name
        g.type = mujoco.mjtGeom.mjGEOM_SPHERE
        g.size = [self.radius, 0.0, 0.0]
        g.pos = list(map(float, self.center))
        g.condim, g.contype, g.conaffinity = 1, 2, 1
        g.solref, g.solimp = list(map(float, self.solref)), list(map(float, self.solimp))
        g.rgba = [0.6, 0.6, 0.8, 1.0]
        return g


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
    lam : ndarray (1,)
        Sum of the contact normal forces [N] (> 0 pushing); the multiplier of
        :class:`conmech.backends.pinocchio.FlatToolOnSphere` on a rigid contact.
    residual : ndarray (1,)
        Signed distance of the tool plane to the sphere, ``H = (R^T (c - p))_z - rho`` [m]
        (< 0 is penetration).
    residual_rate : ndarray (1,)
        ``dH/dt = A_body V`` [m/s].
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


class _MujocoEngine:
    """What every MuJoCo plant shares: the checks of its settings, the state, the step count of a
    control period, and stepping under held joint torques (``qfrc_applied``); ``model``, ``data``
    and ``n`` are set by the subclass (with :meth:`_attach`)."""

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

    def _attach(self, m, joint_damping, *, add: bool) -> None:
        """Take the compiled model ``m``: hinge and slide joints only, the joint damping (validated)
        added to the file's (``add``) or in its place, ``n``, ``nq`` and the joint names."""
        kinds = (mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE)
        if m.nq != m.nv or not np.all(np.isin(m.jnt_type, kinds)):
            raise ValueError(f"{type(self).__name__} supports hinge and slide joints only (nq == nv)")
        self.model = m
        self.n = self.nq = m.nv
        damping = np.broadcast_to(np.asarray(joint_damping, float), (self.n,))
        if np.any(damping < 0) or not np.all(np.isfinite(damping)):
            raise ValueError(f"joint_damping must be finite and >= 0, got {joint_damping}")
        m.dof_damping[:] = m.dof_damping + damping if add else damping
        self.coordinate_names = tuple(m.joint(i).name for i in range(m.njnt))

    # -- state -------------------------------------------------------------------------
    def reset(self, q, v) -> None:
        """Set the state (and clear warm starts, applied forces and time)."""
        q = as_vector(q, "q", self.n)  # shape and finiteness (ShapeError, NonFiniteError)
        v = as_vector(v, "v", self.n)
        if q.ndim != 1 or v.ndim != 1:
            raise ShapeError(f"q and v must have shape ({self.n},), got {q.shape} and {v.shape}")
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:] = q
        self.data.qvel[:] = v
        mujoco.mj_forward(self.model, self.data)

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """Copies of (q, v)."""
        return self.data.qpos.copy(), self.data.qvel.copy()

    def steps_per_period(self, period: float) -> int:
        """MuJoCo steps in one control period; raises unless the period is a whole multiple."""
        r = period / self.timestep
        n = int(round(r))
        if n < 1 or abs(r - n) > 1e-9 * max(1.0, r):
            raise ValueError(f"control period {period} s is not a whole multiple of the MuJoCo timestep "
                             f"{self.timestep} s; choose the timestep accordingly")
        return n

    def advance(self, tau, steps: int) -> None:
        """Hold the joint torques ``tau`` over ``steps`` MuJoCo steps."""
        d = self.data
        d.qfrc_applied[:] = tau
        for _ in range(steps):
            mujoco.mj_step(self.model, d)
        mujoco.mj_forward(self.model, d)  # contact and forces at the new state, under the held torque
        if not (np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel))):
            from ..errors import SimulationError

            bad = int(np.flatnonzero(~np.isfinite(np.concatenate((d.qpos, d.qvel))))[0])
            raise SimulationError(f"MuJoCo state became non-finite at t = {d.time:.6g} s", time=float(d.time),
                                  coordinate=f"x[{bad}]")


class MujocoPlant(_MujocoEngine):
    """MuJoCo stepping an arm that presses a flat tool on a sphere, driven by joint torques.

    Parameters
    ----------
    spec : mujoco.MjSpec or str
        The arm (e.g. :func:`load_example_robot_spec`) or an example-robot-data name; it is
        copied, then the tool and the sphere are added.
    tool : FlatTool
    sphere : SphereObject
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
        One constraint (the tool–sphere contact).
    model, data : mujoco.MjModel, mujoco.MjData
    """

    k = 1

    def __init__(self, spec, tool: FlatTool | None = None, sphere: SphereObject | None = None, *,
                 timestep: float = 5e-4, integrator: str = "euler", joint_damping=0.0, gravity: float = 9.81,
                 mass_scale: float = 1.0):
        _require()
        if isinstance(spec, str):
            spec = load_example_robot_spec(spec)
        else:
            spec = spec.copy()
        self.tool = tool or FlatTool()
        self.sphere = sphere or SphereObject()
        timestep = self._check_timestep(timestep)
        if self.sphere.solref[0] > 0 and self.sphere.solref[0] < 2 * timestep:
            raise ValueError(f"sphere.solref timeconst {self.sphere.solref[0]} < 2 * timestep = {2 * timestep}: "
                             f"MuJoCo would clamp it; lower the timestep or raise the time constant")
        code = self._integrator(integrator)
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
        self._jacp = np.zeros((3, self.n))
        self._jacr = np.zeros((3, self.n))
        self._f6 = np.zeros(6)
        from ..contact.constraints import FlatFingerOnSphere

        self._monitor = FlatFingerOnSphere(self.sphere.center, self.sphere.radius)
        self._vel = np.zeros(6)

    # -- contact -----------------------------------------------------------------------
    def contact(self) -> ContactReading:
        """The contact at the current state (after :meth:`reset` or :meth:`advance`).

        MuJoCo's contact frame has its first axis along the normal from geom1 to geom2 and
        ``mj_contactForce`` gives the force that geom1 exerts on geom2 in that frame; the
        force on the tool is therefore ``+F`` when the tool is geom2 and ``-F`` otherwise.
        """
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
            mujoco.mj_contactForce(m, d, i, self._f6)
            frame = c.frame.reshape(3, 3)
            F = frame.T @ self._f6[:3]
            if c.geom1 == self._tool_geom:
                F = -F
            fn += float(self._f6[0])
            count += 1
            mujoco.mj_jac(m, d, self._jacp, self._jacr, c.pos, self._tool_body)
            f += self._jacp.T @ F
            wrench[:3] += F
            r = c.pos - p_tool
            wrench[3:] += (r[1] * F[2] - r[2] * F[1], r[2] * F[0] - r[0] * F[2], r[0] * F[1] - r[1] * F[0])
        # the gap H and dH/dt = A_b V: FlatFingerOnSphere's residual and body row at the tool pose
        R = d.xmat[self._tool_body].reshape(3, 3)
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, self._tool_body, self._vel, 1)  # (rot, lin), local
        V = np.concatenate((self._vel[3:], self._vel[:3]))  # conmech's twist order (v, omega)
        gap = self._monitor.residual_at(R, p_tool)
        return ContactReading(f, np.array([fn]), gap, self._monitor.rows_at(R, p_tool) @ V, wrench, count)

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
                "sphere": {"center": list(map(float, self.sphere.center)), "radius": self.sphere.radius,
                           "solref": list(map(float, self.sphere.solref)),
                           "solimp": list(map(float, self.sphere.solimp)), "condim": 1}}


class ConstraintReading(NamedTuple):
    """The ``<connect>`` constraints of an :class:`MjcfPlant` at a sample.

    Attributes
    ----------
    force : ndarray (n,)
        Their generalized force ``J_eq^T f_eq`` (conmech's ``A^T lam``).
    lam : ndarray (k,)
        Their forces ``f_eq`` (MuJoCo's ``efc_force`` of the equality rows: for a connect [N], the
        multipliers of :class:`~conmech.backends.pinocchio.LoopConnect` up to MuJoCo's constraint
        softness; for a weld, MuJoCo's six rows).
    residual : ndarray (k,)
        Their violations (``efc_pos``; a connect's ``p_1 - p_2`` [m], a weld's position and
        rotation errors in MuJoCo's convention).
    residual_rate : ndarray (k,)
        Their rates (``efc_vel``).
    n_contacts : int
        Equality rows active (``k`` while every constraint holds).
    """

    force: np.ndarray
    lam: np.ndarray
    residual: np.ndarray
    residual_rate: np.ndarray
    n_contacts: int


class MjcfPlant(_MujocoEngine):
    """MuJoCo stepping an MJCF model of hinge and slide joints under joint torques, with its
    active ``<connect>`` (3 rows each: the loop closures of a closed chain) and ``<weld>``
    equalities (6 rows: a rigid grasp) as the plant's constraints, in the order of the file (that
    of :func:`~conmech.backends.pinocchio.loop_closures_from_mjcf`). A connect's rows are
    :class:`~conmech.backends.pinocchio.LoopConnect`'s; a weld's rotation rows are MuJoCo's own
    (from the relative quaternion), not :class:`~conmech.backends.pinocchio.LoopWeld`'s, so compare
    welds through the generalized force :attr:`ConstraintReading.force` (the same covector in
    both conventions).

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
        controller).

    Raises
    ------
    ValueError
        For joints other than hinge/slide, or active equalities other than connect and weld.
    """

    def __init__(self, mjcf, *, timestep: float | None = None, integrator: str | None = None, joint_damping=0.0):
        _require()
        text = str(mjcf)
        m = (mujoco.MjModel.from_xml_string(text) if text.lstrip().startswith("<")
             else mujoco.MjModel.from_xml_path(text))
        if timestep is not None:
            m.opt.timestep = self._check_timestep(timestep)
        if integrator is not None:
            m.opt.integrator = self._integrator(integrator)
        self._attach(m, joint_damping, add=True)
        active = [i for i in range(m.neq) if m.eq_active0[i]]
        rows = {int(mujoco.mjtEq.mjEQ_CONNECT): 3, int(mujoco.mjtEq.mjEQ_WELD): 6}
        bad = [i for i in active if int(m.eq_type[i]) not in rows]
        if bad:
            raise ValueError(f"equality {m.equality(bad[0]).name or bad[0]!r} is neither a connect nor a weld; "
                             f"MjcfPlant reports <connect> and <weld> loop closures only")
        self.k = sum(rows[int(m.eq_type[i])] for i in active)
        self.data = mujoco.MjData(m)
        self.timestep = float(m.opt.timestep)
        self._vec = np.zeros(self.n)

    def acceleration(self, q, v, tau) -> np.ndarray:
        """MuJoCo's constrained joint acceleration ``qacc`` (n,) at ``(q, v)`` under the joint
        torques ``tau`` (one ``mj_forward``; the plant's state is set to ``(q, v)``)."""
        self.reset(q, v)
        self.data.qfrc_applied[:] = as_vector(tau, "tau", self.n)
        mujoco.mj_forward(self.model, self.data)
        return self.data.qacc.copy()

    def contact(self) -> ConstraintReading:
        """The equality rows at the current state (after :meth:`reset` or :meth:`advance`)."""
        m, d = self.model, self.data
        eq = np.flatnonzero(d.efc_type[: d.nefc] == int(mujoco.mjtConstraint.mjCNSTR_EQUALITY))
        f = np.zeros(d.nefc)
        f[eq] = d.efc_force[eq]
        mujoco.mj_mulJacTVec(m, d, self._vec, f)
        lam, res, rate = (np.full(self.k, np.nan) for _ in range(3))
        lam[: eq.size], res[: eq.size], rate[: eq.size] = d.efc_force[eq], d.efc_pos[eq], d.efc_vel[eq]
        return ConstraintReading(self._vec.copy(), lam, res, rate, int(eq.size))

    def describe(self) -> dict:
        m = self.model
        return {"engine": f"MuJoCo {mujoco.__version__}", "timestep": self.timestep,
                "integrator": mujoco.mjtIntegrator(m.opt.integrator).name, "joint_damping": m.dof_damping.tolist(),
                "equalities": [{"name": m.equality(i).name, "solref": m.eq_solref[i].tolist(),
                                "solimp": m.eq_solimp[i].tolist()} for i in range(m.neq)]}
