"""Two UR5 arms rigidly holding a box: one constrained system of arms and object (the paper's
third class, Section II).

The model is one MJCF description, written here with MuJoCo's model editor and read by both
Pinocchio (``buildModelFromMJCF``: the tree) and MuJoCo (the same tree with two
``<equality><weld/>`` constraints), so the two simulators see the same bodies, inertias and
joints. The arms come from example-robot-data's UR5 URDF (MuJoCo's importer); the box's nominal
centre is the world's origin, the left arm's base at ``(-d, 0, -height)`` and the right arm's at
``(d, 0, -height)`` turned by pi about z, both reaching toward the box between them. The box is a
floating rigid body (a free joint in MuJoCo, a free flyer in Pinocchio: SE(3), ``nq = 7``,
``nv = 6``), its pose read by the chart's task coordinates ``box.x``, ``.y``, ``.z`` (its centre
[m]) and ``box.yaw``, ``.pitch``, ``.roll`` (``R = R_z R_y R_x`` [rad], singular only at pitch =
±pi/2) — offsets from its nominal pose, which is world-aligned at the origin. Each tool flange
(``left_tool0``, ``right_tool0``) is welded to the centre of one of the box's faces normal to x,
the tool's z axis pointing into the box: a :class:`~conmech.backends.pinocchio.LoopWeld` of 6
rows. So ``n = 18`` velocity coordinates (the arms' 12 joints, then the box's twist; ``q`` has 19
entries), ``k = 12`` weld rows, ``m = 6`` degrees of freedom (the box's pose) and 12 actuators: the
internal forces (``ker G``) have dimension 6 — a squeeze along x, a twist about x, and shears and
bending between the hands — regulated by :class:`~conmech.control.grasp.GraspController`.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np

from .mjcf import add_free_body, flatten_frames, nums, pinocchio_mjcf
from .pinocchio import PinocchioSystem, loop_closures_from_mjcf, model_from_mjcf

__all__ = ["DualArmGeometry", "DualArmBox", "dual_arm_box_mjcf", "DUAL_ARM_TASK", "DUAL_ARM_OBJECT",
           "DUAL_ARM_POSTURE"]

#: The chart coordinates of the box's pose: its centre [m] and yaw, pitch, roll [rad] (offsets from
#: the nominal pose, world-aligned at the origin).
DUAL_ARM_TASK = ("box.x", "box.y", "box.z", "box.yaw", "box.pitch", "box.roll")
#: Indices in ``v`` of the box's free flyer (the passive coordinates: its twist in its own axes).
DUAL_ARM_OBJECT = tuple(range(12, 18))
#: An elbow-up posture of each arm near the grasp (the seed of the first inverse kinematics) [rad].
DUAL_ARM_POSTURE = (-0.42, -1.93, 1.91, 0.02, 1.15, 1.57)


@dataclass(frozen=True)
class DualArmGeometry:
    """Dimensions [m] and mass [kg] of the dual-arm scene.

    Attributes
    ----------
    half_span : float
        Distance ``d`` of each arm's base from the box's nominal centre along x.
    height : float
        Height of the box's nominal centre (the world's origin) above the bases.
    box_size : tuple of 3 floats
        The box's edge lengths along x (between the hands), y and z.
    box_mass : float
    """

    half_span: float = 0.5
    height: float = 0.4
    box_size: tuple = (0.3, 0.2, 0.2)
    box_mass: float = 2.0

    def __post_init__(self):
        object.__setattr__(self, "box_size", tuple(float(x) for x in self.box_size))
        for name in ("half_span", "height", "box_mass"):
            x = getattr(self, name)
            if not (math.isfinite(x) and x > 0.0):
                raise ValueError(f"DualArmGeometry.{name} must be positive and finite, got {x}")
        if len(self.box_size) != 3 or not all(math.isfinite(x) and x > 0.0 for x in self.box_size):
            raise ValueError(f"DualArmGeometry.box_size must be three positive lengths, got {self.box_size}")
        if not self.box_size[0] / 2 < self.half_span:
            raise ValueError(f"the box (x size {self.box_size[0]}) must fit between the bases (half_span "
                             f"{self.half_span})")

    def grasp(self, side: str) -> tuple[np.ndarray, np.ndarray]:
        """``(R, p)``: the world placement of a tool flange on the box at its nominal pose ("left" or
        "right"): its z axis along +x (left) or -x (right) into the box, its x axis up."""
        a = self.box_size[0] / 2
        if side == "left":
            return np.array([[0.0, 0.0, 1.0], [0.0, -1.0, 0.0], [1.0, 0.0, 0.0]]), np.array([-a, 0.0, 0.0])
        if side == "right":
            return np.array([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]]), np.array([a, 0.0, 0.0])
        raise ValueError(f"side must be 'left' or 'right', got {side!r}")


def dual_arm_box_mjcf(geometry: DualArmGeometry | None = None, *, solref=(0.002, 1.0),
                      solimp=(0.9999, 0.9999, 0.001, 0.5, 2.0), timestep: float = 0.0005) -> str:
    """The dual-arm scene as MJCF text (MuJoCo's form; Pinocchio reads :func:`pinocchio_mjcf` of it):
    two UR5s, the floating box and the two welds.

    Parameters
    ----------
    geometry : DualArmGeometry, optional
    solref, solimp
        MuJoCo's softness of the welds (ignored by Pinocchio and conmech, whose welds are exact);
        the default impedance 0.9999 makes them nearly hard.
    timestep : float
        MuJoCo's step [s] (its RK4 integrator).

    Notes
    -----
    Each weld's ``relpose`` is the box's placement in the tool flange at the nominal grasp
    (:meth:`DualArmGeometry.grasp`), so the welds hold wherever the arms put the flanges there.
    """
    import mujoco

    from .mujoco import load_example_robot_spec

    g = geometry or DualArmGeometry()
    spec = mujoco.MjSpec()
    spec.modelname = "dual_arm_box"
    spec.option.timestep = float(timestep)
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_RK4
    spec.option.gravity = [0.0, 0.0, -9.81]
    root = spec.worldbody.add_body(name="base")  # the arms' root body, at the origin (pinocchio_mjcf)
    for side, x, yaw in (("left", -g.half_span, 0.0), ("right", g.half_span, math.pi)):
        arm = load_example_robot_spec("ur5")
        mount = root.add_body(name=f"{side}_mount", pos=[x, 0.0, -g.height],
                              quat=[math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])
        mount.add_frame().attach_body(arm.worldbody.first_body(), f"{side}_", "")
    xml = ET.fromstring(spec.to_xml())
    flatten_frames(xml)
    a, b, c = g.box_size
    m = g.box_mass
    # the floating box (written as text: the editor's writer keeps 6 digits and drops explicit
    # inertials of bodies without geoms)
    add_free_body(xml.find("worldbody"), "box", m,
                  (m / 12 * (b * b + c * c), m / 12 * (a * a + c * c), m / 12 * (a * a + b * b)),
                  geom={"name": "box_geom", "type": "box", "size": nums((a / 2, b / 2, c / 2)), "contype": "0",
                        "conaffinity": "0", "rgba": "0.8 0.5 0.2 1"})
    centre = np.zeros(3)
    eqs = ET.SubElement(xml, "equality")
    for side in ("left", "right"):
        R, p = g.grasp(side)
        rel = R.T @ (centre - p)  # the box (world-aligned at its centre) in the flange
        quat = np.empty(4)
        mujoco.mju_mat2Quat(quat, np.ascontiguousarray(R.T).ravel())
        ET.SubElement(eqs, "weld", {"name": f"{side}_grasp", "body1": f"{side}_tool0", "body2": "box",
                                    "relpose": nums(np.concatenate((rel, quat))), "solref": nums(solref),
                                    "solimp": nums(solimp)})
    return ET.tostring(xml, encoding="unicode")


class DualArmBox(PinocchioSystem):
    """The scene of :func:`dual_arm_box_mjcf` as a constrained system: Pinocchio's tree of the
    MJCF text with its two :class:`~conmech.backends.pinocchio.LoopWeld` grasps (read from the
    same text by :func:`~conmech.backends.pinocchio.loop_closures_from_mjcf`).

    Parameters
    ----------
    geometry : DualArmGeometry, optional
    mjcf_options : dict, optional
        Keyword arguments of :func:`dual_arm_box_mjcf` (MuJoCo's weld softness and step).
    compiled : bool
        As :class:`~conmech.backends.pinocchio.PinocchioSystem`.

    Attributes
    ----------
    geometry : DualArmGeometry
    mjcf : str
        The model's MJCF text, MuJoCo's form (e.g. for :class:`~conmech.backends.mujoco.MjcfPlant`).
    actuated : ndarray of bool (18,)
        The arms' joints.
    object_coordinates : ndarray of int (6,)
        The box's free flyer in ``v`` (:data:`DUAL_ARM_OBJECT`).
    posture : ndarray (19,)
        :data:`DUAL_ARM_POSTURE` on both arms, the box at its nominal pose (position 0, quaternion
        ``x y z w = 0 0 0 1``): a seed of the chart's inverse kinematics.
    """

    def __init__(self, geometry: DualArmGeometry | None = None, *, mjcf_options: dict | None = None,
                 compiled: bool = True):
        self.geometry = geometry or DualArmGeometry()
        self.mjcf = dual_arm_box_mjcf(self.geometry, **(mjcf_options or {}))
        model = model_from_mjcf(pinocchio_mjcf(self.mjcf))
        super().__init__(model, loop_closures_from_mjcf(self.mjcf), compiled=compiled)
        free = model.joints[model.getJointId("box_free")]
        self.object_coordinates = np.arange(free.idx_v, free.idx_v + 6)
        assert tuple(self.object_coordinates) == DUAL_ARM_OBJECT and free.idx_q == 12, "the box moved in the tree"
        self.actuated = np.ones(self.n, dtype=bool)
        self.actuated[self.object_coordinates] = False
        self.posture = np.concatenate((DUAL_ARM_POSTURE, DUAL_ARM_POSTURE, np.zeros(6), [1.0]))
