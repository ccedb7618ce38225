"""Frobenius classification and hybrid velocity/force control (eq. 21) on the rolling disk."""

import numpy as np
import pytest
import sympy as sp

import conmech as cm
from conmech.control import FunctionReference
from conmech.control.analysis import first_order_error_response
from conmech.control.velocity_force import HybridVelocityForceController
from conmech.geometry.frobenius import frobenius_test
from conmech.models import spherical_pendulum
from conmech.models.ellipse import ellipse_robot
from conmech.models.rolling_disk import rolling_disk, rolling_disk_basis
from conmech.simulation import Measurement

x, y, z = sp.symbols("x y z", real=True)


def test_frobenius_classification():
    disk = rolling_disk()
    r = disk.classify_constraints()
    assert not r.involutive and r.kind == "nonholonomic" and r.max_defect > 1e-2
    for s in (spherical_pendulum(), ellipse_robot()):
        assert s.classify_constraints().involutive
    # rows written as "nonholonomic" that are exact (d(xy) = y dx + x dy): integrable
    exact = cm.SymbolicSystem([x, y, z], mass_matrix=sp.eye(3), nonholonomic=sp.Matrix([[y, x, 0]]))
    assert exact.classify_constraints().involutive
    # an integrable one-form up to a factor, (1 + x^2)(dx + dy): still involutive
    scaled = cm.SymbolicSystem([x, y, z], mass_matrix=sp.eye(3), nonholonomic=sp.Matrix([[1 + x**2, 1 + x**2, 0]]))
    assert scaled.classify_constraints().involutive
    # the contact form dx - y dz is not
    contact = cm.SymbolicSystem([x, y, z], mass_matrix=sp.eye(3), nonholonomic=sp.Matrix([[1, 0, -y]]))
    assert not contact.classify_constraints().involutive
    # finite-difference route on a numeric A(q) agrees
    pts = np.random.default_rng(2).normal(size=(3, 4))
    assert not frobenius_test(disk.constraint_jacobian, pts).involutive
    assert frobenius_test(lambda q: np.array([[q[1], q[0], 0.0]]), pts[:, :3]).involutive


def test_velocity_basis_spans_the_kernel_and_jdot_by_differences():
    disk, basis = rolling_disk(), rolling_disk_basis()
    rng = np.random.default_rng(0)
    for _ in range(3):
        q, u = rng.normal(size=4), rng.normal(size=2)
        J = basis.jacobian(q)
        assert np.abs(disk.constraint_jacobian(q) @ J).max() < 1e-15
        h = 1e-6
        qd = J @ u
        fd = (basis.jacobian(q + h * qd) - basis.jacobian(q - h * qd)) @ u / (2 * h)
        assert np.allclose(basis.jdot_u(q, u), fd, atol=1e-8)
        assert np.allclose(basis.quasi_velocity(q, J @ u), u)


def _reference():
    return FunctionReference(lambda t: np.array([2.0 + np.sin(t), 0.5 * np.cos(0.7 * t)]),
                             lambda t: np.array([np.cos(t), -0.35 * np.sin(0.7 * t)]),
                             lambda t: np.array([-np.sin(t), -0.245 * np.cos(0.7 * t)]))


def _lam_d(t):
    return np.array([0.3 + 0.1 * np.sin(2 * t), -0.2])


def test_control_parts_are_complementary():
    disk, basis = rolling_disk(k=3.0, c=0.1), rolling_disk_basis()
    ctrl = HybridVelocityForceController(disk, basis, 4.0, 1.0, _reference(), lam_d=_lam_d)
    rng = np.random.default_rng(1)
    q = rng.normal(size=4)
    v = basis.jacobian(q) @ rng.normal(size=2)
    st = ctrl.step(0.3, q, v, Measurement(0.3, rng.normal(size=4)))
    P = cm.projections(disk.mass_matrix(q), disk.constraint_jacobian(q))
    assert np.abs(P.Pw @ st.tau_force).max() < 1e-13 * np.abs(st.tau).max()
    assert np.abs((np.eye(4) - P.Pw) @ st.tau_position).max() < 1e-13 * np.abs(st.tau).max()
    assert np.abs(st.tau_force).max() > 1e-3


def test_closed_loop_velocity_error_dynamics_and_exact_force():
    disk, basis = rolling_disk(k=3.0, c=0.1), rolling_disk_basis()
    Kp = 4.0
    ctrl = HybridVelocityForceController(disk, basis, Kp, 0.0, _reference(), lam_d=_lam_d)
    q0 = np.array([0.1, -0.2, 0.3, 0.0])
    v0 = basis.jacobian(q0) @ np.array([0.5, -0.5])  # u0 far from u_d(0) = (2, 0.5)
    r = cm.simulate(disk, ctrl, q0, v0, 2.0, control_period=2e-4)
    eu = r.signals["e_u"]
    assert np.abs(eu[0]).max() > 0.9
    ref = first_order_error_response(Kp, eu[0], r.t)
    dev = np.abs(eu - ref).max()
    assert dev < 5e-4  # zero-order hold: measured 2.0e-4 at 0.2 ms, 1.0e-3 at 1 ms
    assert np.abs(r.lam - r.signals["lam_d"]).max() < 1e-11
    assert r.metrics()["velocity_violation_max"] < 1e-12
    assert disk.classify_constraints().kind == "nonholonomic"


def test_dimension_mismatch_is_rejected():
    with pytest.raises(cm.ShapeError, match="velocity basis"):
        HybridVelocityForceController(ellipse_robot(), rolling_disk_basis(), 1.0, 1.0, _reference(), lam_d=[1.0])
