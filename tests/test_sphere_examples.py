"""Examples 3 and 4 (sphere sliding and rolling): error dynamics, constraints, forces."""

import numpy as np
import pytest

import conmech as cm
from conmech.contact.bases import FingerRollingBasis
from conmech.contact.charts import FingerOnSphereChart
from conmech.contact.constraints import FingerRollingOnSphere, FlatFingerOnSphere, soft_finger_cone_margin
from conmech.control.analysis import first_order_error_response, linear_error_response
from conmech.dynamics.rigid_body import RigidBody
from conmech.examples import sphere as ex
from conmech.scenario import builtin

SLIDING, ROLLING = builtin("sphere-sliding"), builtin("sphere-rolling")
RHO = SLIDING["constraints[0].radius"]  # the sphere's radius [m] (paper: 125 mm)


def test_chart_maps_and_domain(rng):
    ch = FingerOnSphereChart(RHO, center=(0.1, -0.2, 0.3))
    for _ in range(3):
        eta = np.array([rng.uniform(-1, 1), rng.uniform(-3, 3), *rng.uniform(-0.03, 0.03, 2), rng.uniform(-3, 3)])
        q = ch.psi(eta)
        assert np.allclose(ch.inverse(q), eta, atol=1e-13)
        eta_dot = rng.normal(size=5)
        J = ch.jacobian(eta)
        assert np.allclose(ch.inverse_velocity(q, J @ eta_dot), eta_dot, atol=1e-12)
        con = FlatFingerOnSphere(np.array([0.1, -0.2, 0.3]), RHO)
        assert abs(con.residual(q)[0]) < 1e-15 and np.abs(con.rows(q) @ J).max() < 1e-14
        h = 1e-6
        fd = (ch.jacobian(eta + h * eta_dot) - ch.jacobian(eta - h * eta_dot)) @ eta_dot / (2 * h)
        assert np.allclose(ch.jdot_phidot(eta, eta_dot), fd, atol=1e-7)
    with pytest.raises(cm.ChartDomainError, match="pole"):
        ch.jacobian([1.56, 0, 0, 0, 0])
    with pytest.raises(cm.ChartDomainError, match="fingertip"):
        ch.psi([0.1, 0, 0.06, 0, 0])


def test_frobenius_sliding_is_holonomic_rolling_is_not():
    c = np.zeros(3)
    slide = RigidBody(ex.MASS, ex.INERTIA, constraints=[FlatFingerOnSphere(c, RHO)])
    roll = RigidBody(ex.MASS, ex.INERTIA, constraints=[FlatFingerOnSphere(c, RHO), FingerRollingOnSphere(c, RHO)])
    rs, rr = slide.classify_constraints(), roll.classify_constraints()
    assert rs.involutive and not rr.involutive and rr.max_defect > 1e-3
    assert roll.constraint_kind == "mixed" and roll.k == 4 and roll.n_holonomic == 1


def test_rolling_basis(rng):
    ch = FingerOnSphereChart(RHO)
    c = np.zeros(3)
    roll = RigidBody(ex.MASS, ex.INERTIA, constraints=[FlatFingerOnSphere(c, RHO), FingerRollingOnSphere(c, RHO)])
    basis = FingerRollingBasis(RHO)
    q = ch.psi(np.array([0.4, 0.2, 0.01, -0.02, 0.3]))
    J = basis.jacobian(q)
    assert np.abs(roll.constraint_jacobian(q) @ J).max() < 1e-15
    u = rng.normal(size=2) * 0.1
    assert np.allclose(ch.inverse_velocity(q, J @ u)[2:4], u, atol=1e-13)  # Montana: alpha_f' = u
    h = 1e-6
    V = J @ u
    fd = (basis.jacobian(RigidBody.exp_step(q, V, h)) - basis.jacobian(RigidBody.exp_step(q, V, -h))) @ u / (2 * h)
    assert np.allclose(basis.jdot_u(q, u), fd, atol=1e-9)
    # rolling constraint bias by differences along the flow
    A = FingerRollingOnSphere(c, RHO)
    V = rng.normal(size=6)
    fdA = (A.rows(RigidBody.exp_step(q, V, h)) - A.rows(RigidBody.exp_step(q, V, -h))) @ V / (2 * h)
    assert np.allclose(A.bias(q, V), fdA, atol=1e-8)


@pytest.fixture(scope="module")
def sliding_runs():
    out = {}
    for T in (1e-3, 5e-4):
        b = ex.sliding_scenario()
        out[T] = cm.simulate(b.model, b.controller, b.q0, b.v0, 2.0, control_period=T)
    return out


def test_sliding_error_dynamics_and_force(sliding_runs):
    devs = {}
    for T, r in sliding_runs.items():
        e, ed = r.signals["e"], r.signals["edot"]
        assert np.abs(e[0]).max() == pytest.approx(0.1)
        e_an, _ = linear_error_response(SLIDING["controller.kp"], SLIDING["controller.kv"], e[0], ed[0], r.t)
        devs[T] = float(np.max(np.abs(e - e_an)))
        assert r.metrics()["constraint_violation_max"] < 1e-12
        assert np.abs(r.lam - r.signals["lam_d"]).max() < 1e-4
        assert r.lam[:, 0].min() > 1.9  # the tool keeps pressing
    assert devs[1e-3] < 1e-3 and 1.6 < devs[1e-3] / devs[5e-4] < 2.4  # zero-order hold only


def test_rolling_velocity_error_dynamics_and_friction_cone():
    devs = {}
    for T in (1e-3, 5e-4):
        b = ex.rolling_scenario()
        r = cm.simulate(b.model, b.controller, b.q0, b.v0, 1.5, control_period=T)
        eu = r.signals["e_u"]
        assert np.abs(eu[0]).max() > 4e-3
        devs[T] = float(np.max(np.abs(eu - first_order_error_response(ROLLING["controller.kp"], eu[0], r.t))))
        assert r.metrics()["constraint_violation_max"] < 1e-12 and r.metrics()["velocity_violation_max"] < 1e-12
        assert np.abs(r.lam - r.signals["lam_d"]).max() < 2e-4
    assert devs[1e-3] < 1e-3 and 1.6 < devs[1e-3] / devs[5e-4] < 2.4
    margin = soft_finger_cone_margin(r.lam, ROLLING["contact.mu"], ROLLING["contact.gamma"])
    assert margin.min() > 0.5  # inside the cone with mu = 0.5
    tight = soft_finger_cone_margin(r.lam, 0.1, ROLLING["contact.gamma"])  # f_t up to 0.4 N > 0.1 * 2 N: slips
    assert (tight < 0).any() and (tight > 0).any()


def test_eq30_joint_torques_conserve_power(rng):
    J = rng.normal(size=(6, 6))
    qdot = rng.normal(size=6)
    F = rng.normal(size=6)
    tau = ex.arm_joint_torques(J, F)
    assert tau @ qdot == pytest.approx(F @ (J @ qdot))
    assert ex.arm_joint_torques(np.stack([J, J]), np.stack([F, F])).shape == (2, 6)
