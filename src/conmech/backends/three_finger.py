"""Three 3-DOF fingers holding a ball with frictional point contacts (the paper's third class,
Section II).

The hand is the URDF shipped with conmech (``backends/data/three_finger_hand.urdf``: a fixed palm,
three fingers at 120 degrees, each a yaw joint at its base and two flexion joints, round
fingertips); the ball is a free body (:func:`conmech.backends.mjcf.add_free_body`: a free joint in
MuJoCo, a free flyer in Pinocchio, ``q`` its position and quaternion, ``v`` its twist in its axes)
whose nominal centre is the world's origin, ``height`` above the palm. One MJCF description
(MuJoCo's importer of the URDF, then the ball) is read by Pinocchio (the tree, through
:func:`conmech.backends.mjcf.pinocchio_mjcf`) and MuJoCo; MuJoCo's fingertip and ball geoms touch with Coulomb friction
(``condim = 3``, elliptic cones, friction coefficient ``mu``).

conmech models each fingertip contact as a point contact with friction, 3 rows (fingertip minus
ball; the multipliers the world force on the fingertip, minus that on the ball), in one of two
ways (``contact``):

- ``"rolling"`` (MuJoCo's model): the fingertip sphere rolls on the ball without slipping —
  :class:`~conmech.backends.pinocchio.RollingSpheres`, the rows at the current contact point,
  nonholonomic;
- ``"soft-finger"``: rolling without slipping or spinning — the same with a 4th row per contact
  (no relative spin about the normal; MuJoCo's ``condim 4``, torsional friction);
- ``"sticking"``: the material points that touch at the grasp stay together — a
  :class:`~conmech.backends.pinocchio.LoopConnect`, holonomic (no rolling).

The contacts are at polar angle ``contact_polar`` below the ball's equator, under each finger,
at the grasp. So ``n = 15``
velocity coordinates (the fingers' 9 joints, then the ball's twist; ``q`` has 16 entries), ``k = 9``
contact rows, ``m = 6`` degrees of freedom of the ball's pose (its position and yaw, pitch, roll,
from the ball's own coordinates: with rolling contacts the fingers' configuration is not a function
of it) and 9 actuators: the internal forces ``ker G`` have dimension 3 — the
squeezes between the fingers. A squeeze of ``f_n`` newtons along each inward normal is
``lam_i = f_n d_i`` (``d_i`` the outward normal at contact ``i``); the friction cones ask
``mu f_n >= |f_t|`` of the force ``f = -lam_i`` on the ball (:func:`conmech.control.grasp.friction_cone_margins`).

At a grasped state MuJoCo's accelerations and contact forces under the same torques agree with
eq. 4 of either model up to MuJoCo's contact softness (the tests check it). Over a motion only the
rolling model stays MuJoCo's: with sticking anchors the contact points drift on both bodies
(about the fingertip radius times the relative rotation) and a squeeze commanded at the anchors
leaks into the ball's motion.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..geometry.se3 import quat_to_rot
from .mjcf import add_free_body, num, nums, pinocchio_mjcf
from .pinocchio import LoopConnect, PinocchioSystem, RollingSpheres, model_from_mjcf, pin

__all__ = ["HAND_URDF", "HandGeometry", "ThreeFingerGrasp", "three_finger_mjcf", "BALL_TASK", "BALL_OBJECT",
           "FINGER_LENGTHS"]

#: The hand's URDF file (shipped with conmech).
HAND_URDF = Path(__file__).parent / "data" / "three_finger_hand.urdf"
#: The ball's pose as task coordinates of a chart: its centre [m] and yaw, pitch, roll [rad] (offsets
#: from its nominal pose, world-aligned at the origin).
BALL_TASK = ("ball.x", "ball.y", "ball.z", "ball.yaw", "ball.pitch", "ball.roll")
#: Indices in ``v`` of the ball's free flyer (the passive coordinates: its twist in its own axes).
BALL_OBJECT = tuple(range(9, 15))
#: The URDF's finger dimensions [m]: base radius on the palm, knuckle height, proximal and distal
#: link lengths.
FINGER_LENGTHS = {"base_radius": 0.075, "knuckle": 0.02, "proximal": 0.06, "distal": 0.05}


@dataclass(frozen=True)
class HandGeometry:
    """The ball and its contacts [m, kg, rad].

    Attributes
    ----------
    ball_radius, ball_mass : float
    height : float
        Height of the ball's centre above the palm at its nominal pose.
    tip_radius : float
        Radius of the round fingertips (centred on the URDF's ``f?_tip`` frames).
    contact_polar : float
        Angle of the contacts below the ball's equator.
    mu : float
        Coulomb friction coefficient of MuJoCo's fingertip–ball contacts.
    """

    ball_radius: float = 0.035
    ball_mass: float = 0.1
    height: float = 0.1
    tip_radius: float = 0.012
    contact_polar: float = math.radians(15.0)
    mu: float = 0.8

    def __post_init__(self):
        for name in ("ball_radius", "ball_mass", "height", "tip_radius"):
            x = getattr(self, name)
            if not (math.isfinite(x) and x > 0.0):
                raise ValueError(f"HandGeometry.{name} must be positive and finite, got {x}")
        if not (math.isfinite(self.mu) and self.mu >= 0.0):
            raise ValueError(f"HandGeometry.mu must be finite and >= 0, got {self.mu}")
        if not (0.0 <= self.contact_polar < math.pi / 2):
            raise ValueError(f"HandGeometry.contact_polar must lie in [0, pi/2) rad, got {self.contact_polar}")

    def directions(self) -> np.ndarray:
        """``d_i`` (3, 3): the outward unit normals of the ball at the contacts (rows), world axes."""
        out = np.empty((3, 3))
        for i in range(3):
            a = math.pi / 2 + 2 * math.pi * i / 3  # the URDF's finger azimuths
            u = np.array([math.cos(a), math.sin(a), 0.0])
            out[i] = math.cos(self.contact_polar) * u - math.sin(self.contact_polar) * np.array([0.0, 0.0, 1.0])
        return out

    def finger_angles(self) -> np.ndarray:
        """The grasp posture (9,): each finger's (yaw, mcp, pip) with its fingertip's centre at
        ``(ball_radius + tip_radius) d_i`` from the ball's centre (two-link inverse kinematics in the
        finger's plane, the elbow bent toward the palm's axis).

        Raises
        ------
        ValueError
            If a fingertip cannot reach its contact.
        """
        L = FINGER_LENGTHS
        L1, L2 = L["proximal"], L["distal"]
        s = self.ball_radius + self.tip_radius
        X = L["base_radius"] - s * math.cos(self.contact_polar)  # toward the axis
        Z = self.height - s * math.sin(self.contact_polar) - L["knuckle"]
        c2 = (X * X + Z * Z - L1 * L1 - L2 * L2) / (2 * L1 * L2)
        if not -1.0 < c2 < 1.0:
            raise ValueError(f"the fingertips cannot reach a ball of radius {self.ball_radius} m at height "
                             f"{self.height} m (cos(pip) = {c2:.3g})")
        t2 = math.acos(c2)
        t1 = math.atan2(X, Z) - math.atan2(L2 * math.sin(t2), L1 + L2 * math.cos(t2))
        return np.tile([0.0, t1, t2], 3)


def three_finger_mjcf(geometry: HandGeometry | None = None, *, solref=(0.004, 1.0),
                      solimp=(0.95, 0.99, 0.001, 0.5, 2.0), timestep: float = 0.0005, condim: int = 3,
                      torsional_friction: float = 0.005) -> str:
    """The hand and the ball as MJCF text, with round fingertips that touch the ball only.

    Parameters
    ----------
    geometry : HandGeometry, optional
    solref, solimp
        MuJoCo's softness of the fingertip–ball contacts.
    timestep : float
        MuJoCo's step [s] (its RK4 integrator; elliptic friction cones; 20 no-slip iterations).
    condim : {3, 4}
        The contacts' dimension: Coulomb friction (3), or soft fingers that also resist spin (4).
    torsional_friction : float
        With ``condim = 4``: MuJoCo's torsional friction coefficient [m] (the largest torque about the
        normal per newton of normal force).
    """
    if condim not in (3, 4):
        raise ValueError(f"condim must be 3 (point contacts) or 4 (soft fingers), got {condim!r}")
    if not (math.isfinite(torsional_friction) and torsional_friction >= 0.0):
        raise ValueError(f"torsional_friction must be a finite number >= 0 [m], got {torsional_friction!r}")
    from .mujoco import mjspec_from_urdf

    g = geometry or HandGeometry()
    xml = ET.fromstring(mjspec_from_urdf(HAND_URDF).to_xml())
    xml.set("model", "three_finger_grasp")
    world = xml.find("worldbody")
    palm = world.find("body")
    root = ET.Element("body", {"name": "base"})  # the hand's root body, at the origin (pinocchio_mjcf)
    mount = ET.SubElement(root, "body", {"name": "hand_mount", "pos": nums((0.0, 0.0, -g.height))})
    world.remove(palm)
    mount.append(palm)
    world.append(root)
    # noslip: MuJoCo's soft friction otherwise lets the fingertips creep (2-5 mm/s under 3 N here) and
    # the contacts slide down the ball; its no-slip pass keeps them sticking (below 0.1 mm/s)
    ET.SubElement(xml, "option", {"timestep": num(timestep), "integrator": "RK4", "cone": "elliptic",
                                  "noslip_iterations": "20", "gravity": "0 0 -9.81"})
    contact = {"condim": str(condim), "friction": f"{num(g.mu)} {num(torsional_friction if condim == 4 else 0.0)} 0",
               "solref": nums(solref), "solimp": nums(solimp), "margin": "1e-06"}
    for i in range(3):
        tip = next(b for b in xml.iter("body") if b.get("name") == f"f{i + 1}_tip")
        ET.SubElement(tip, "geom", {"name": f"f{i + 1}_tip_geom", "type": "sphere", "size": num(g.tip_radius),
                                    "contype": "1", "conaffinity": "2", **contact, "rgba": "0.3 0.3 0.8 1"})
    I = 0.4 * g.ball_mass * g.ball_radius ** 2
    add_free_body(world, "ball", g.ball_mass, (I, I, I),
                  geom={"name": "ball_geom", "type": "sphere", "size": num(g.ball_radius), "contype": "2",
                        "conaffinity": "1", **contact, "rgba": "0.8 0.4 0.2 1"})
    return ET.tostring(xml, encoding="unicode")


class ThreeFingerGrasp(PinocchioSystem):
    """The hand and ball of :func:`three_finger_mjcf` as a constrained system: Pinocchio's tree of
    the MJCF text with three point contacts, fingertip minus ball, at the grasp of
    :meth:`HandGeometry.finger_angles` — rolling (:class:`~conmech.backends.pinocchio.RollingSpheres`,
    the default: nonholonomic, control it without a chart) or sticking
    (:class:`~conmech.backends.pinocchio.LoopConnect`).

    Parameters
    ----------
    geometry : HandGeometry, optional
    mjcf_options : dict, optional
        Keyword arguments of :func:`three_finger_mjcf` (MuJoCo's contact softness and step).
    compiled : bool
        As :class:`~conmech.backends.pinocchio.PinocchioSystem` (the rolling contacts run on
        Pinocchio's kinematics).
    contact : {"rolling", "soft-finger", "sticking"}
        The contact model (see the module notes); ``"soft-finger"`` also forbids the spin about the
        normal (4 rows per contact, MuJoCo's ``condim 4``).

    Attributes
    ----------
    geometry : HandGeometry
    contact : str
    mjcf : str
        The model's MJCF text (e.g. for :class:`~conmech.backends.mujoco.MjcfPlant` with
        :attr:`contact_pairs`).
    contact_pairs : tuple of (str, str)
        The fingertip and ball geoms of each contact, in the order of the constraint rows.
    actuated : ndarray of bool (15,)
        The fingers' joints.
    object_coordinates : ndarray of int (6,)
        The ball's free flyer in ``v`` (:data:`BALL_OBJECT`).
    posture : ndarray (16,)
        The grasp (:meth:`HandGeometry.finger_angles`), the ball at its nominal pose (position 0,
        quaternion ``x y z w = 0 0 0 1``).
    """

    def __init__(self, geometry: HandGeometry | None = None, *, mjcf_options: dict | None = None,
                 compiled: bool = True, contact: str = "rolling"):
        if contact not in ("rolling", "soft-finger", "sticking"):
            raise ValueError(f"contact must be 'rolling', 'soft-finger' or 'sticking', got {contact!r}")
        self.contact = contact
        self.geometry = g = geometry or HandGeometry()
        options = {"condim": 4 if contact == "soft-finger" else 3, **(mjcf_options or {})}
        self.mjcf = three_finger_mjcf(g, **options)
        model = model_from_mjcf(pinocchio_mjcf(self.mjcf))
        self.posture = np.concatenate((g.finger_angles(), np.zeros(6), [1.0]))
        d = model.createData()
        pin.framesForwardKinematics(model, d, self.posture)
        ball = d.oMf[model.getFrameId("ball")]
        contacts = []
        for i, di in enumerate(g.directions()):
            tip = d.oMf[model.getFrameId(f"f{i + 1}_tip")]
            p = tip.translation - g.tip_radius * di  # the contact: r from the fingertip's centre toward the ball
            contacts.append(LoopConnect(f"f{i + 1}_tip", "ball", tip.actInv(p), ball.actInv(p)) if contact == "sticking"
                            else RollingSpheres(f"f{i + 1}_tip", g.tip_radius, "ball", g.ball_radius,
                                                spin=contact == "rolling"))
        super().__init__(model, contacts, compiled=compiled)
        self.contact_pairs = tuple((f"f{i + 1}_tip_geom", "ball_geom") for i in range(3))
        free = model.joints[model.getJointId("ball_free")]
        self.object_coordinates = np.arange(free.idx_v, free.idx_v + 6)
        self._ball_q = free.idx_q
        assert tuple(self.object_coordinates) == BALL_OBJECT and self.free_bodies == ((9, 9),), "the ball moved"
        self.actuated = np.ones(self.n, dtype=bool)
        self.actuated[self.object_coordinates] = False
        self._contact_rows = tuple(np.cumsum([0] + [c.size for c in self.constraints[:-1]]).tolist())

    def ball_rotation(self, q) -> np.ndarray:
        """The ball's rotation (3, 3) at ``q`` (from its quaternion ``x y z w``)."""
        x, y, z, w = np.asarray(q, float)[self._ball_q + 3:self._ball_q + 7]
        return quat_to_rot(np.array([w, x, y, z]))

    def contact_normals(self, q) -> np.ndarray:
        """The ball's inward unit normals at the contacts (3, 3), world axes, at ``q``: along the
        line of centres (rolling), or the grasp's normals turning with the ball (sticking)."""
        if self.contact == "sticking":
            return -(self.ball_rotation(q) @ self.geometry.directions().T).T
        data = self.frame_placements(q)
        return -np.array([c.contact_point(data)[1] for c in self.constraints])

    @property
    def contact_rows(self) -> tuple[int, ...]:
        """The first constraint row of each contact (its 3 force rows; a soft finger's 4th row is the
        torque about the normal)."""
        return self._contact_rows

    def squeeze(self, q, newtons: float) -> np.ndarray:
        """The multipliers (k,) of a squeeze of ``newtons`` along each inward normal at ``q``
        (``lam_i = f_n d_i``: the ball gets ``-lam_i``; no torque about the normals)."""
        out = np.zeros(self.k)
        for first, n in zip(self.contact_rows, self.contact_normals(q)):
            out[first:first + 3] = -float(newtons) * n
        return out
