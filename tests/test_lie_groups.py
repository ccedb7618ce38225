"""Pinocchio models whose configuration is not a vector space (nq > nv): continuous joints and a
free flyer, through the system's tangent map, retraction and normalization."""

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio")

import conmech as cm  # noqa: E402
from conmech.backends.pinocchio import PinocchioSystem, PointFixed  # noqa: E402


def test_continuous_joints_equal_the_revolute_model():
    """example-robot-data's double pendulum with continuous joints (nq 4, nv 2: cos/sin per joint)
    against the same pendulum with revolute joints, both RK4 at 0.25 ms for 1 s: the same motion
    to RK4's error."""
    c, d = PinocchioSystem("double_pendulum_continuous"), PinocchioSystem("double_pendulum")
    assert (c.nq, c.n, d.nq, d.n) == (4, 2, 2, 2)
    th0 = np.array([0.7, -0.4])
    q0 = np.array([np.cos(th0[0]), np.sin(th0[0]), np.cos(th0[1]), np.sin(th0[1])])
    rc = cm.simulate(c, None, q0, np.zeros(2), 1.0, control_period=1e-3, substeps=4)
    rd = cm.simulate(d, None, th0, np.zeros(2), 1.0, control_period=1e-3, substeps=4)
    th = np.column_stack([np.arctan2(rc.q[:, 1], rc.q[:, 0]), np.arctan2(rc.q[:, 3], rc.q[:, 2])])
    assert np.abs(np.angle(np.exp(1j * (th - rd.q)))).max() < 1e-6
    assert np.abs(rc.v - rd.v).max() < 1e-5
    assert np.abs(np.hypot(rc.q[:, 0], rc.q[:, 1]) - 1.0).max() < 1e-12  # on the unit circle
    v = np.array([0.3, -1.0])
    qdot = c.configuration_rate(q0, v)
    assert np.allclose(qdot, [-q0[1] * v[0], q0[0] * v[0], -q0[3] * v[1], q0[2] * v[1]], atol=1e-15)


@pytest.mark.parametrize("compiled", [True, False])
def test_free_flyer_hung_at_a_point_keeps_the_point_energy_and_the_quaternion(compiled):
    """A rigid body on a free flyer (nq 7, nv 6) with one of its points fixed in the world (a 3-D
    compound pendulum): the point stays put, the energy is conserved and the quaternion stays
    unit over 1 s of RK4 with projection — on the compiled tree and on Pinocchio's terms."""
    model = pin.Model()
    j = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "body")
    model.appendBodyToJoint(j, pin.Inertia(2.0, np.array([0.0, 0.0, -0.2]), np.diag([0.02, 0.03, 0.01])),
                            pin.SE3.Identity())
    model.addFrame(pin.Frame("pivot", j, pin.SE3(np.eye(3), np.array([0.05, 0.0, 0.1])), pin.FrameType.OP_FRAME))
    q0 = pin.neutral(model)
    q0[3:7] = pin.Quaternion(pin.exp3(np.array([0.6, -0.3, 0.2]))).coeffs()
    d = model.createData()
    pin.framesForwardKinematics(model, d, q0)
    system = PinocchioSystem(model, [PointFixed("pivot", d.oMf[model.getFrameId("pivot")].translation.copy())],
                             compiled=compiled)
    assert (system.nq, system.n, system.k) == (7, 6, 3) and (system.plant_model() is not None) == compiled
    A = system.constraint_jacobian(q0)
    _, s, Vt = np.linalg.svd(A)
    v0 = Vt[3:].T @ np.array([1.0, -2.0, 0.5])  # a velocity that keeps the pivot
    res = cm.simulate(system, None, q0, v0, 1.0, control_period=1e-3)
    assert np.abs(res.constraint_violation).max() < 1e-10
    assert np.abs(np.linalg.norm(res.q[:, 3:7], axis=1) - 1.0).max() < 1e-12
    E = [0.5 * v @ system.mass_matrix(q) @ v + system.potential_energy(q) for q, v in zip(res.q[::100], res.v[::100])]
    assert np.ptp(E) < 1e-6 * max(1.0, abs(E[0])) and np.abs(res.q[-1] - q0).max() > 0.1  # it swung
    with pytest.raises(cm.ShapeError, match=r"\(7,\)"):
        system.forward_dynamics(np.zeros(6), np.zeros(6), np.zeros(6))
    with pytest.raises(ValueError, match="not a vector space"):
        system.classify_constraints()
    # an initial state 1 mm off the pivot is projected onto it; the change is reported in velocity space
    off = system.retract(q0, np.array([1e-3, 0.0, 0.0, 0.0, 0.0, 0.0]))
    res = cm.simulate(system, None, off, v0, 0.01, control_period=1e-3, project_initial=True)
    change = res.info["initial_projection"]["q_change_max"]
    assert 1e-4 < change < 1e-2 and np.abs(res.constraint_violation).max() < 1e-10
    # inverse dynamics takes q of nq entries: with the body's six coordinates actuated (thrusters) the
    # passive swing needs no torque, and lam is the pivot force; by default no motor drives a free
    # flyer (system.actuated), and no torque can then produce an arbitrary acceleration
    fd = system.forward_dynamics(q0, v0, np.zeros(6))
    inv = cm.inverse_dynamics(system, q0, v0, fd.qdd, actuated=np.ones(6, bool))
    assert np.abs(inv.tau).max() < 1e-9 and np.abs(inv.lam - fd.lam).max() < 1e-9 * np.abs(fd.lam).max()
    assert not system.actuated.any()
    with pytest.raises(cm.ActuatorSingularityError, match="0 actuators cannot span"):
        cm.inverse_dynamics(system, q0, v0, fd.qdd)


def _floating_arm():
    """A free-flying base carrying a continuous joint and a revolute joint, random inertias, two
    frames (one on the base, one at the tip)."""
    model = pin.Model()
    base = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3(pin.rpy.rpyToMatrix(0.1, 0.2, 0.3),
                                                                np.array([0.1, 0.0, 0.2])), "base")
    pin.seed(3)
    model.appendBodyToJoint(base, pin.Inertia.Random(), pin.SE3.Identity())
    c = model.addJoint(base, pin.JointModelRUBZ(), pin.SE3(np.eye(3), np.array([0.3, 0.0, 0.0])), "c")
    model.appendBodyToJoint(c, pin.Inertia.Random(), pin.SE3.Identity())
    r = model.addJoint(c, pin.JointModelRY(), pin.SE3(pin.rpy.rpyToMatrix(0.3, 0.0, 0.0), np.array([0, 0.2, 0])), "r")
    model.appendBodyToJoint(r, pin.Inertia.Random(), pin.SE3.Identity())
    model.addFrame(pin.Frame("tip", r, 0, pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.25])), pin.FrameType.OP_FRAME))
    model.addFrame(pin.Frame("handle", base, 0, pin.SE3(pin.rpy.rpyToMatrix(0.2, 0.0, 0.1), np.array([0.05, 0.1, 0.0])),
                             pin.FrameType.OP_FRAME))
    model.gravity.linear[:] = (0.0, 0.0, -9.81)
    return model


def test_the_compiled_tree_on_a_free_flyer_and_a_continuous_joint_equals_pinocchio():
    """nq 10, nv 8: the compiled tree's M, h, constraint rows and biases, its tangent map,
    exponential and normalization against Pinocchio's crba, nonLinearEffects, frame terms,
    tangentMap, integrate and normalize at random states, to 1e-12."""
    from conmech._jit import tree
    from conmech.backends.pinocchio import FrameWelded, LoopConnect, pack_tree

    model = _floating_arm()
    p = pack_tree(model)
    assert p is not None and p[0] == model.nv == 8 and model.nq == 10
    rng = np.random.default_rng(1)
    d = model.createData()
    for _ in range(5):
        q = pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq))
        v = rng.standard_normal(model.nv)
        M, h = np.empty((8, 8)), np.empty(8)
        tree.tree_dynamics(q, v, p, M, h, tree.workspace(8))
        pin.crba(model, d, q)
        assert np.abs(M - (np.triu(d.M) + np.triu(d.M, 1).T)).max() < 1e-12
        assert np.abs(h - pin.nonLinearEffects(model, d, q, v)).max() < 1e-12
        out = np.empty(10)
        tree.tree_rate(q, v, p, out)
        assert np.abs(out - pin.tangentMap(model, q) @ v).max() < 1e-14
        for turn in (7.0, 1.0, 1.01e-2, 0.99e-2, 1e-7):  # over pi, the closed form, the series and its edge
            dv = rng.standard_normal(8)
            dv *= turn / np.linalg.norm(dv[3:6])
            tree.tree_retract(q, dv, p, out)
            assert np.abs(out - pin.integrate(model, q, dv)).max() < 1e-14
        qn = q * np.r_[1, 1, 1, 1.1, 1.1, 1.1, 1.1, 0.9, 0.9, 1]
        tree.tree_normalize(qn, p)
        assert np.abs(qn - pin.normalize(model, q * np.r_[1, 1, 1, 1.1, 1.1, 1.1, 1.1, 0.9, 0.9, 1])).max() < 1e-15
        pin.framesForwardKinematics(model, d, q)
        handle = d.oMf[model.getFrameId("handle")]
        for cons in ([FrameWelded("handle", handle)], [PointFixed("tip", np.zeros(3))], [LoopConnect("tip", "handle")]):
            system = PinocchioSystem(model, cons)
            assert system.tree_parameters() is not None  # (else dynamics_terms would be Pinocchio's too)
            tc, tp = system.dynamics_terms(q, v), system.pinocchio_dynamics_terms(q, v)
            assert np.abs(tc.A - tp.A).max() < 1e-12 and np.abs(tc.b - tp.b).max() < 1e-12, cons


def test_a_free_flying_body_held_at_its_tip_simulates_compiled_as_on_pinocchio():
    """The floating arm with its tip held at a point (3 rows): 0.3 s of RK4 with projection under a
    constant torque on the two joints, on the compiled tree (its own tangent map and exponential)
    and on Pinocchio's terms per call — the same q and v to 1e-9, the tip held to 1e-10."""
    model = _floating_arm()
    q0 = pin.neutral(model)
    q0[3:7] = pin.Quaternion(pin.exp3(np.array([0.2, -0.4, 0.1]))).coeffs()
    d = model.createData()
    pin.framesForwardKinematics(model, d, q0)
    tip = d.oMf[model.getFrameId("tip")].translation.copy()
    runs = []
    tau = np.r_[np.zeros(6), 0.3, -0.2]
    for compiled in (True, False):
        system = PinocchioSystem(model, [PointFixed("tip", tip)], compiled=compiled)
        assert (system.plant_model() is not None) == compiled
        runs.append(cm.simulate(system, lambda t, q, v, m: tau, q0, np.zeros(8), 0.3, control_period=1e-3))
    a, b = runs
    assert np.abs(a.constraint_violation).max() < 1e-10 and np.abs(b.constraint_violation).max() < 1e-10
    assert np.abs(a.q - b.q).max() < 1e-9 and np.abs(a.v - b.v).max() < 1e-9
    assert np.abs(a.q[-1] - q0).max() > 1e-2  # it moved


def test_a_quadruped_on_its_four_feet_matches_constraint_dynamics():
    """example-robot-data's go1 loaded by name on a free flyer (nq 19, nv 18) with its four feet
    held (12 rows): the compiled tree's constrained accelerations equal
    ``pinocchio.constraintDynamics`` (four 3-D contacts) to 1e-10 relative at random states, and
    both give the same generalized contact force ``A^T lam`` (the multipliers' axes differ)."""
    system = PinocchioSystem("go1", floating=True)
    model = system.model
    assert (system.nq, system.n) == (19, 18) and model.joints[1].shortname() == "JointModelFreeFlyer"
    with pytest.raises(ValueError, match="own root joint"):
        PinocchioSystem(model, floating=True)
    feet = ["FL_foot", "FR_foot", "RL_foot", "RR_foot"]
    rng = np.random.default_rng(4)
    d = model.createData()
    for _ in range(3):
        q = pin.neutral(model)
        q[:3] = rng.uniform(-0.2, 0.2, 3)
        q[3:7] = pin.Quaternion(pin.exp3(rng.uniform(-0.5, 0.5, 3))).coeffs()
        q[7:] = np.tile([0.0, 0.8, -1.6], 4) + rng.uniform(-0.3, 0.3, 12)
        pin.framesForwardKinematics(model, d, q)
        fids = [model.getFrameId(f) for f in feet]
        system = PinocchioSystem(model, [PointFixed(f, d.oMf[i].translation.copy()) for f, i in zip(feet, fids)])
        assert system.plant_model() is not None and system.k == 12
        v, tau = rng.standard_normal(18), np.r_[np.zeros(6), rng.standard_normal(12)]
        fd = system.forward_dynamics(q, v, tau)
        cms = [pin.RigidConstraintModel(pin.ContactType.CONTACT_3D, model, model.frames[i].parentJoint,
                                        model.frames[i].placement, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
               for i in fids]
        cds = [c.createData() for c in cms]
        pin.initConstraintDynamics(model, d, cms, cds)
        a = pin.constraintDynamics(model, d, q, v, tau, cms, cds, pin.ProximalSettings(1e-12, 0.0, 1))
        assert np.abs(fd.qdd - a).max() < 1e-10 * np.abs(a).max()
        J = np.vstack([pin.getFrameJacobian(model, d, i, pin.LOCAL_WORLD_ALIGNED)[:3] for i in fids])
        f_pin = J.T @ np.concatenate([c.contact_force.linear for c in cds])
        A = system.constraint_jacobian(q)
        assert np.abs(A.T @ fd.lam - f_pin).max() < 1e-10 * np.abs(f_pin).max()


URDF = """<robot name="unaligned">
 <link name="base"/>
 <link name="l1"><inertial><mass value="1.2"/><origin xyz="0.1 0 0"/>
  <inertia ixx="0.01" iyy="0.02" izz="0.015" ixy="0.001" ixz="0" iyz="0"/></inertial></link>
 <link name="l2"><inertial><mass value="0.8"/><origin xyz="0 0.1 0"/>
  <inertia ixx="0.01" iyy="0.02" izz="0.015" ixy="0" ixz="0" iyz="0"/></inertial></link>
 <link name="l3"><inertial><mass value="0.5"/><origin xyz="0 0 0.1"/>
  <inertia ixx="0.01" iyy="0.02" izz="0.015" ixy="0" ixz="0" iyz="0"/></inertial></link>
 <link name="tip"/>
 <joint name="a" type="continuous"><parent link="base"/><child link="l1"/><axis xyz="0.6 0 0.8"/></joint>
 <joint name="b" type="prismatic"><parent link="l1"/><child link="l2"/><origin xyz="0.3 0 0"/>
  <axis xyz="0 0.6 0.8"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
 <joint name="c" type="revolute"><parent link="l2"/><child link="l3"/><origin xyz="0 0.2 0"/>
  <axis xyz="0 -1 0"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
 <joint name="t" type="fixed"><parent link="l3"/><child link="tip"/><origin xyz="0 0 0.3"/></joint>
</robot>"""


def test_unaligned_axes_from_a_urdf_on_a_free_flyer_run_compiled(tmp_path):
    """A URDF whose continuous, prismatic and revolute joints have axes off the coordinate axes
    (Pinocchio's ``*Unaligned`` joints; the continuous one's binding has no ``axis``), loaded on a
    free flyer: compiled, and its terms with a held tip equal Pinocchio's to 1e-12."""
    path = tmp_path / "unaligned.urdf"
    path.write_text(URDF)
    system = PinocchioSystem(path, [PointFixed("tip", np.zeros(3))], floating=True)
    names = [j.shortname() for j in system.model.joints[1:]]
    assert names == ["JointModelFreeFlyer", "JointModelRevoluteUnboundedUnaligned", "JointModelPrismaticUnaligned",
                     "JointModelRevoluteUnaligned"]
    assert system.plant_model() is not None and (system.nq, system.n) == (11, 9)
    rng = np.random.default_rng(5)
    for _ in range(3):
        q = pin.randomConfiguration(system.model, -np.ones(11), np.ones(11))
        v = rng.standard_normal(9)
        a, b = system.dynamics_terms(q, v), system.pinocchio_dynamics_terms(q, v)
        for x, y in ((a.M, b.M), (a.h, b.h), (a.A, b.A), (a.b, b.b)):
            assert np.abs(x - y).max() < 1e-12


def test_a_quadruped_moves_its_trunk_on_its_held_feet_by_the_grasp_law():
    """go1 on a free flyer with its four feet held (n 18, k 12): a FrameTaskChart on its trunk (five
    frame coordinates and a hip joint) is a chart of the constraint manifold (psi's Newton steps
    move the base by the SE(3) exponential), and GraspController — the base's six coordinates
    passive, the legs' twelve actuated, the feet's multipliers split into the part that carries the
    trunk and the internal part — tracks the trunk's reference with eq. 22 while the internal
    force follows its command. 1 s at 1 ms from 1 cm off: compiled samples (no fallback) and per
    call give the same run to 1e-9; the error follows the critically damped closed form to 3 % of
    its start (the zero-order hold); the internal-force error ends below 0.02 N of 20 N."""
    from conmech.backends.frame_chart import FrameTaskChart
    from conmech.control.grasp import GraspController
    from conmech.control.reference import HarmonicReference

    model = PinocchioSystem("go1", floating=True).model
    q0 = pin.neutral(model)
    q0[2], q0[7:] = 0.28, np.tile([0.0, 0.8, -1.6], 4)
    d = model.createData()
    pin.framesForwardKinematics(model, d, q0)
    feet = ["FL_foot", "FR_foot", "RL_foot", "RR_foot"]
    system = PinocchioSystem(model, [PointFixed(f, d.oMf[model.getFrameId(f)].translation.copy()) for f in feet])
    chart = FrameTaskChart(system, ["trunk.x", "trunk.y", "trunk.z", "FL_hip.z", "FR_hip.z", "FL_hip_joint"], seed=q0)
    assert (chart.nq, chart.n, chart.m) == (19, 18, 6)
    phi0 = chart.inverse(q0)
    assert np.abs(chart.psi(phi0) - q0).max() < 1e-12
    shifted = phi0 + np.array([0.01, -0.02, 0.03, 0.02, 0.04, 0.05])
    q1 = chart.psi(shifted)
    assert np.abs(chart.inverse(q1) - shifted).max() < 1e-11 and np.abs(system.constraint_residual(q1)).max() < 1e-11
    assert abs(np.linalg.norm(q1[3:7]) - 1.0) < 1e-14 and abs(q1[8] - q0[8]) > 1e-3  # the base turned, a leg moved
    from conmech.backends.frame_chart import FrameVelocityBasis
    from conmech.control.velocity_force import HybridVelocityForceController

    basis = FrameVelocityBasis(system, chart.coordinate_names)  # the velocity controllers check nq too
    assert basis.nq == 19 and np.abs(system.constraint_jacobian(q1) @ basis.jacobian(q1)).max() < 1e-12
    HybridVelocityForceController(system, basis, 10.0, 1.0, np.zeros(6), lam_d=np.zeros(12))
    with pytest.raises(ValueError, match="JointModelFreeFlyer"):
        FrameTaskChart(system, ["trunk.x", "trunk.y", "trunk.z", "FL_hip.z", "FR_hip.z", "q3"])
    hip = model.joints[model.getJointId("FL_hip_joint")]
    v = np.random.default_rng(6).standard_normal(18)
    assert chart.inverse(q1)[5] == q1[hip.idx_q] and chart.inverse_velocity(q1, v)[5] == v[hip.idx_v]

    omega = np.array([0.0, 2.0, 3.0, 3.0, 3.0, 2.0])
    ref = HarmonicReference(phi0, amplitude=[0.0, 0.02, 0.03, 0.02, 0.02, 0.05], omega=omega)
    squeeze = np.array([20.0, 0, 0, 20, 0, 0, -20, 0, 0, -20, 0, 0])  # front and rear feet pushed apart
    actuated = np.r_[np.zeros(6, bool), np.ones(12, bool)]
    start = chart.psi(ref(0.0).pos + np.array([0.0, 0.0, 0.01, 0.0, 0.0, 0.0]))
    runs = []
    for compiled in (True, False):
        ctrl = GraspController(system, chart, 100.0, 20.0, ref, internal_force=squeeze, KI=5.0, actuated=actuated,
                               compiled=compiled)
        assert ctrl.compiled_sample == compiled
        runs.append(cm.simulate(system, ctrl, start, np.zeros(18), 1.0, control_period=1e-3))
        assert ctrl.fallbacks == 0
    a, b = runs
    assert np.abs(a.q - b.q).max() < 1e-9 and np.abs(a.tau - b.tau).max() < 1e-7
    assert np.abs(a.constraint_violation).max() < 1e-10
    e = a.signals["e"]
    t = a.t[: len(e)]
    e0, ed0 = e[0], -ref(0.0).vel  # from rest: the error's rate is minus the reference's
    closed = (e0 + (ed0 + 10.0 * e0) * t[:, None]) * np.exp(-10.0 * t[:, None])  # Kp 100, Kv 20
    assert np.abs(e - closed).max() < 3e-2 * np.abs(e0).max()
    assert np.abs(a.signals["lam_int_error"][-200:]).max() < 0.02


def test_a_free_bodys_pose_coordinates_and_their_derivatives():
    """free_body_pose (the chart-free grasp's object pose): phi = (p, yaw, pitch, roll) equals the
    free flyer's translation and Pinocchio's matrixToRpy; phidot = J_s v and phiddot = J_s a + top
    equal central differences along q(t) = q (+) (v t + a t^2 / 2) (Pinocchio's integrate);
    a gimbal lock (pitch = pi/2) is reported."""
    from conmech.geometry.se3 import free_body_pose

    model = pin.Model()
    model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "ff")
    rng = np.random.default_rng(5)

    def pose(q):
        phi, phidot, Js, top = np.empty(6), np.empty(6), np.empty((6, 6)), np.empty(6)
        assert free_body_pose(q, np.zeros(6), phi, phidot, Js, top) == 0
        return phi

    for _ in range(5):
        q = pin.randomConfiguration(model, -np.ones(7), np.ones(7))
        v, a = rng.normal(size=6), rng.normal(size=6)
        phi, phidot, Js, top = np.empty(6), np.empty(6), np.empty((6, 6)), np.empty(6)
        assert free_body_pose(q, v, phi, phidot, Js, top) == 0
        R = pin.Quaternion(q[6], q[3], q[4], q[5]).toRotationMatrix()
        assert np.abs(phi[:3] - q[:3]).max() == 0.0 and np.abs(phi[3:] - pin.rpy.matrixToRpy(R)[::-1]).max() < 1e-13
        assert np.abs(phidot - Js @ v).max() < 1e-14
        h = 1e-4

        def at(t, q=q, v=v, a=a):
            return pose(pin.integrate(model, q, v * t + 0.5 * a * t * t))

        d = np.array([at(h), at(-h)]) - phi
        d[:, 3:] = (d[:, 3:] + np.pi) % (2 * np.pi) - np.pi  # yaw and roll may wrap
        assert np.abs((d[0] - d[1]) / (2 * h) - phidot).max() < 1e-6 * max(1.0, np.abs(phidot).max())
        acc = Js @ a + top
        assert np.abs((d[0] + d[1]) / (h * h) - acc).max() < 1e-4 * max(1.0, np.abs(acc).max())
    lock = np.array([0.0, 0.0, 0.0, 0.0, np.sin(np.pi / 4), 0.0, np.cos(np.pi / 4)])  # pitch = pi/2
    assert free_body_pose(lock, np.zeros(6), np.empty(6), np.empty(6), np.empty((6, 6)), np.empty(6)) == 1
