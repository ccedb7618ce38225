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


def test_free_flyer_hung_at_a_point_keeps_the_point_energy_and_the_quaternion():
    """A rigid body on a free flyer (nq 7, nv 6) with one of its points fixed in the world (a 3-D
    compound pendulum): the point stays put, the energy is conserved and the quaternion stays
    unit over 1 s of RK4 with projection."""
    model = pin.Model()
    j = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "body")
    model.appendBodyToJoint(j, pin.Inertia(2.0, np.array([0.0, 0.0, -0.2]), np.diag([0.02, 0.03, 0.01])),
                            pin.SE3.Identity())
    model.addFrame(pin.Frame("pivot", j, pin.SE3(np.eye(3), np.array([0.05, 0.0, 0.1])), pin.FrameType.OP_FRAME))
    q0 = pin.neutral(model)
    q0[3:7] = pin.Quaternion(pin.exp3(np.array([0.6, -0.3, 0.2]))).coeffs()
    d = model.createData()
    pin.framesForwardKinematics(model, d, q0)
    system = PinocchioSystem(model, [PointFixed("pivot", d.oMf[model.getFrameId("pivot")].translation.copy())])
    assert (system.nq, system.n, system.k) == (7, 6, 3) and system.tree_parameters() is None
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
    # inverse dynamics takes q of nq entries: the passive swing needs no torque, and lam is the pivot force
    fd = system.forward_dynamics(q0, v0, np.zeros(6))
    inv = cm.inverse_dynamics(system, q0, v0, fd.qdd)
    assert np.abs(inv.tau).max() < 1e-9 and np.abs(inv.lam - fd.lam).max() < 1e-9 * np.abs(fd.lam).max()
