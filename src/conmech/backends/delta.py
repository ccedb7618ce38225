"""A Delta robot as a 3-D closed chain: three actuated arms, passive universal joints, loop
closures at a translating platform.

The model is one MJCF description, read by both Pinocchio (``buildModelFromMJCF``: the tree)
and MuJoCo (the same tree with ``<equality><connect/>`` constraints), so the two simulators see
the same bodies, inertias and joints. Arm ``i`` (azimuth ``phi_i = 2 pi i / 3``) has an actuated
hinge ``theta_i`` at the base (about the tangent ``t_i = z x u_i``, ``u_i`` the radial
direction), an upper arm of length ``L1``, and a forearm of length ``L2`` hung from the elbow by
a passive universal joint (two hinges: ``t_i``, then the axis normal to ``t_i`` and the
forearm). The platform translates on three passive slides (standing for the parallelograms
that keep a real Delta's platform level); the tip of each forearm is joined to the platform
by a ball joint — a :class:`~conmech.backends.pinocchio.LoopConnect` of 3 rows. So ``n = 12``
coordinates (platform ``x, y, z``, then per arm ``theta, beta_1, beta_2``), ``k = 9`` loop rows
and ``m = 3`` degrees of freedom, driven by 3 actuators: the inverse dynamics of Section III.C
(eqs. 36–38 with passive joints) gives the actuator torques and the ball-joint forces.

The joint angles are measured from the assembled reference configuration (``qpos0``): the
platform at ``(0, 0, -h0)`` and the upper arms tilted down by ``theta0``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import ShapeError
from ..linalg import as_vector
from .pinocchio import PinocchioSystem, loop_closures_from_mjcf, model_from_mjcf, pin

__all__ = ["DeltaGeometry", "DeltaRobot", "delta_mjcf", "delta_configuration", "DELTA_ACTUATED", "DELTA_PLATFORM",
           "DELTA_TASK"]

#: Indices in ``q`` of the actuated base hinges ``theta_1..3``.
DELTA_ACTUATED = (3, 6, 9)
#: Indices in ``q`` of the platform's slides ``x, y, z`` (offsets from the reference position).
DELTA_PLATFORM = (0, 1, 2)
#: The platform's world position as task coordinates of a
#: :class:`~conmech.backends.frame_chart.FrameTaskChart`.
DELTA_TASK = ("platform.x", "platform.y", "platform.z")


@dataclass(frozen=True)
class DeltaGeometry:
    """Dimensions [m], masses [kg] and the reference tilt [rad] of a Delta robot.

    Attributes
    ----------
    base_radius, platform_radius : float
        Distances of the base hinges and the platform's ball joints from the axis.
    upper, fore : float
        Lengths of the upper arm and the forearm.
    upper_mass, fore_mass, platform_mass, cross_mass : float
        Masses (the universal joint's cross piece is a small body of its own).
    theta0 : float
        Downward tilt of the upper arms at the reference configuration.
    """

    base_radius: float = 0.15
    platform_radius: float = 0.04
    upper: float = 0.20
    fore: float = 0.45
    upper_mass: float = 0.30
    fore_mass: float = 0.10
    platform_mass: float = 0.30
    cross_mass: float = 0.01
    theta0: float = 0.5

    def __post_init__(self):
        for name in ("base_radius", "platform_radius", "upper", "fore", "upper_mass", "fore_mass", "platform_mass",
                     "cross_mass"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) > 0.0):
                raise ValueError(f"DeltaGeometry.{name} must be positive and finite, got {getattr(self, name)}")
        if not (math.isfinite(self.theta0) and -math.pi / 2 < self.theta0 < math.pi / 2):
            raise ValueError(f"DeltaGeometry.theta0 must lie in (-pi/2, pi/2) rad, got {self.theta0}")
        if self.base_radius <= self.platform_radius:
            raise ValueError(f"base_radius ({self.base_radius}) must exceed platform_radius ({self.platform_radius})")
        if self.fore <= self.upper * math.sin(self.theta0) or self.reach() <= 0.0:
            raise ValueError("the forearm is too short to reach the platform at theta0; lengthen `fore`")

    def reach(self) -> float:
        """``(L2^2 - (R - r + L1 cos theta0)^2)``: positive when the reference is assembled."""
        x = self.base_radius - self.platform_radius + self.upper * math.cos(self.theta0)
        return self.fore ** 2 - x * x

    @property
    def height0(self) -> float:
        """Depth ``h0`` [m] of the platform below the base at the reference configuration."""
        return self.upper * math.sin(self.theta0) + math.sqrt(self.reach())

    def frames(self, i: int):
        """``(u_i, t_i, z)``: arm ``i``'s radial, tangent (hinge axis) and vertical unit vectors."""
        a = 2.0 * math.pi * i / 3.0
        u = np.array([math.cos(a), math.sin(a), 0.0])
        return u, np.array([-math.sin(a), math.cos(a), 0.0]), np.array([0.0, 0.0, 1.0])

    def reference_arm(self, i: int):
        """Arm ``i`` at the reference configuration: ``(u, t, d0, B, E, f)`` — its frame vectors,
        the upper arm's direction ``d0``, the base hinge ``B``, the elbow ``E`` and the forearm
        ``f`` from the elbow to the ball joint (world [m]; what the MJCF model is built on)."""
        u, t, z = self.frames(i)
        d0 = u * math.cos(self.theta0) - z * math.sin(self.theta0)
        B = self.base_radius * u
        E = B + self.upper * d0
        f = np.array([0.0, 0.0, -self.height0]) + self.platform_radius * u - E
        return u, t, d0, B, E, f


def _vec(x) -> str:
    return " ".join(f"{float(c):.17g}" for c in x)


def _full_inertia(I) -> str:
    """MJCF's ``fullinertia`` order: xx yy zz xy xz yz."""
    return " ".join(f"{I[i, j]:.17g}" for i, j in ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)))


def _box_inertia(m, a, b, c):
    return m / 12.0 * np.array([b * b + c * c, a * a + c * c, a * a + b * b])


def delta_mjcf(geometry: DeltaGeometry | None = None, *, solref=(0.002, 1.0),
               solimp=(0.9999, 0.9999, 0.001, 0.5, 2.0), timestep: float = 0.0005) -> str:
    """The Delta robot as MJCF text (bodies, joints, inertias, the three ``<connect>`` loop
    closures and a motor on each actuated hinge); every body frame is world-aligned at
    ``qpos0``, where the loops are closed.

    Parameters
    ----------
    geometry : DeltaGeometry, optional
    solref, solimp
        MuJoCo's softness of the ``<connect>`` constraints (ignored by Pinocchio and conmech,
        whose loop closures are exact); the default impedance 0.9999 makes them nearly hard.
    timestep : float
        MuJoCo's step [s] (its RK4 integrator).
    """
    g = geometry or DeltaGeometry()
    h0 = g.height0
    p0 = np.array([0.0, 0.0, -h0])
    w = 0.02  # link width [m], for the inertias
    # the universal joints' crosses and the platform's carriages: small bodies of their own
    small = f'<inertial pos="0 0 0" mass="{g.cross_mass:.17g}" diaginertia="1e-6 1e-6 1e-6"/>'
    arms, eqs, motors = [], [], []
    for i in range(3):
        u, t, d0, B, E, f = g.reference_arm(i)  # f: the forearm, elbow to ball joint (in the arm's plane)
        a2 = np.cross(f / np.linalg.norm(f), t)
        Iu = _box_inertia(g.upper_mass, g.upper, w, w)  # along its own axis; rotated below
        If = _box_inertia(g.fore_mass, g.fore, w, w)
        Ru = np.column_stack([d0, t, np.cross(d0, t)])
        Rf = np.column_stack([f / g.fore, t, np.cross(f / g.fore, t)])
        Iu_w, If_w = Ru @ np.diag(Iu) @ Ru.T, Rf @ np.diag(If) @ Rf.T
        arms.append(f"""
    <body name="upper{i + 1}" pos="{_vec(B)}">
      <joint name="theta{i + 1}" type="hinge" axis="{_vec(t)}"/>
      <inertial pos="{_vec(g.upper / 2 * d0)}" mass="{g.upper_mass:.17g}" fullinertia="{_full_inertia(Iu_w)}"/>
      <geom type="capsule" fromto="0 0 0 {_vec(g.upper * d0)}" size="0.01" contype="0" conaffinity="0"/>
      <body name="cross{i + 1}" pos="{_vec(g.upper * d0)}">
        <joint name="beta{i + 1}a" type="hinge" axis="{_vec(t)}"/>
        {small}
        <body name="fore{i + 1}">
          <joint name="beta{i + 1}b" type="hinge" axis="{_vec(a2)}"/>
          <inertial pos="{_vec(f / 2)}" mass="{g.fore_mass:.17g}" fullinertia="{_full_inertia(If_w)}"/>
          <geom type="capsule" fromto="0 0 0 {_vec(f)}" size="0.008" contype="0" conaffinity="0"/>
        </body>
      </body>
    </body>""")
        eqs.append(f'    <connect name="ball{i + 1}" body1="fore{i + 1}" body2="platform" anchor="{_vec(f)}" '
                   f'solref="{_vec(solref)}" solimp="{_vec(solimp)}"/>')
        motors.append(f'    <motor name="motor{i + 1}" joint="theta{i + 1}" gear="1"/>')
    rp = g.platform_radius
    Ip = np.array([0.25, 0.25, 0.5]) * g.platform_mass * rp * rp
    return f"""<mujoco model="delta">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{timestep:.17g}" gravity="0 0 -9.81" integrator="RK4"/>
  <worldbody>
  <body name="base">
    <body name="platform_x" pos="{_vec(p0)}">
      <joint name="x" type="slide" axis="1 0 0"/>
      {small}
      <body name="platform_y">
        <joint name="y" type="slide" axis="0 1 0"/>
        {small}
        <body name="platform">
          <joint name="z" type="slide" axis="0 0 1"/>
          <inertial pos="0 0 0" mass="{g.platform_mass:.17g}" diaginertia="{_vec(Ip)}"/>
          <geom type="cylinder" size="{rp:.17g} 0.005" contype="0" conaffinity="0"/>
        </body>
      </body>
    </body>{"".join(arms)}
  </body>
  </worldbody>
  <equality>
{chr(10).join(eqs)}
  </equality>
  <actuator>
{chr(10).join(motors)}
  </actuator>
</mujoco>
"""


class DeltaRobot(PinocchioSystem):
    """The Delta robot of :func:`delta_mjcf` as a constrained system: Pinocchio's tree of the MJCF
    text with its three :class:`~conmech.backends.pinocchio.LoopConnect` loop closures (read from
    the same text by :func:`~conmech.backends.pinocchio.loop_closures_from_mjcf`).

    Parameters
    ----------
    geometry : DeltaGeometry, optional
    mjcf_options : dict, optional
        Keyword arguments of :func:`delta_mjcf` (MuJoCo's softness and step: what a MuJoCo
        plant built from :attr:`mjcf` uses; conmech's loops are exact).
    compiled : bool
        As :class:`~conmech.backends.pinocchio.PinocchioSystem`.

    Attributes
    ----------
    geometry : DeltaGeometry
    mjcf : str
        The model's MJCF text (e.g. for :class:`~conmech.backends.mujoco.MjcfPlant`).
    actuated : ndarray of bool (12,)
        The base hinges.
    """

    def __init__(self, geometry: DeltaGeometry | None = None, *, mjcf_options: dict | None = None,
                 compiled: bool = True):
        self.geometry = geometry or DeltaGeometry()
        self.mjcf = delta_mjcf(self.geometry, **(mjcf_options or {}))
        model = model_from_mjcf(self.mjcf)
        super().__init__(model, loop_closures_from_mjcf(self.mjcf), compiled=compiled)
        self.actuated = np.zeros(self.n, dtype=bool)
        self.actuated[list(DELTA_ACTUATED)] = True

    def configuration(self, position) -> np.ndarray:
        """:func:`delta_configuration` of this robot's geometry."""
        return delta_configuration(self.geometry, position)


def delta_configuration(geometry: DeltaGeometry, position) -> np.ndarray:
    """The configuration ``q`` (12,) with the platform at ``position`` (world [m]), in closed form
    (each arm's inverse kinematics in its own plane, then the universal joint's two angles).

    Raises
    ------
    ValueError
        If ``position`` is out of reach of an arm.
    """
    g = geometry
    p = as_vector(position, "position", 3)
    if p.ndim != 1:
        raise ShapeError(f"position must have shape (3,), got {p.shape}")
    p0 = np.array([0.0, 0.0, -g.height0])
    q = np.zeros(12)
    q[0:3] = p - p0
    for i in range(3):
        u, t, z = g.frames(i)
        c = p + g.platform_radius * u - g.base_radius * u  # ball joint relative to the base hinge
        # |c - L1 d(th)|^2 = L2^2 with d = u cos(th) - z sin(th): with x, y, s the components of c along
        # u, z, t, x cos(th) - y sin(th) = (L1^2 + |c|^2 - L2^2) / (2 L1) = k
        x, y, s = c @ u, c @ z, c @ t
        rho2 = g.fore ** 2 - s * s
        k = (g.upper ** 2 + x * x + y * y - rho2) / (2.0 * g.upper)
        r = math.hypot(x, y)
        if rho2 <= 0.0 or abs(k) > r:
            raise ValueError(f"platform position {p} is out of reach of arm {i + 1}")
        # x cos th - y sin th = r cos(th + gamma), gamma = atan2(y, x)
        gamma = math.atan2(y, x)
        th = -math.acos(k / r) - gamma  # the branch of the reference (elbows out)
        q[3 + 3 * i] = th - g.theta0
        d = u * math.cos(th) - z * math.sin(th)
        fwd = (c - g.upper * d) / g.fore  # forearm direction (world)
        # in the upper arm's frame (rotated by th - theta0 about t from the reference)
        omega = pin.exp3(-(th - g.theta0) * t) @ fwd
        e1, e3 = t, g.reference_arm(i)[5] / g.fore  # the universal joint's axes at the reference
        e2 = np.cross(e3, e1)
        q[4 + 3 * i] = math.atan2(-(omega @ e2), omega @ e3)
        q[5 + 3 * i] = math.asin(max(-1.0, min(1.0, omega @ e1)))
    return q
