"""Rigid bodies on SE(3) (eq. 25): group integration, dynamics, contact constraint rows."""

import numpy as np
import pytest

import conmech as cm
from conmech.contact.constraints import FlatFingerOnSphere
from conmech.dynamics.rigid_body import RigidBody, pose
from conmech.geometry.se3 import ad, ad_star, quat_to_rot, rot_to_quat, so3_exp

M_EE, I_EE = 0.91, (0.0025, 0.0025, 0.005)  # the paper's end-effector (Example 3)


def test_se3_identities(rng):
    V, P = rng.normal(size=6), rng.normal(size=6)
    assert np.allclose(ad_star(V, P), ad(V).T @ P)
    R = so3_exp(rng.normal(size=3))
    assert np.allclose(R.T @ R, np.eye(3)) and np.isclose(np.linalg.det(R), 1)
    assert np.allclose(quat_to_rot(rot_to_quat(R)), R)
    for _ in range(5):  # all branches of the quaternion extraction
        R = so3_exp(rng.normal(size=3) * 3)
        assert np.allclose(quat_to_rot(rot_to_quat(R)), R)


def test_free_body_euler_equations_and_conservation():
    body = RigidBody(M_EE, I_EE, gravity=0.0)
    V0 = np.array([0.1, -0.2, 0.05, 3.0, 0.5, 8.0])  # spin close to the intermediate axis: tumbling
    q0 = RigidBody.configuration(np.eye(3), np.zeros(3))
    r = cm.simulate(body, None, q0, V0, 100.0, stabilization="none")  # 1e5 steps
    R_end, p_end = pose(r.q[-1])
    assert np.max(np.abs(R_end.T @ R_end - np.eye(3))) < 1e-13
    assert abs(np.linalg.det(R_end) - 1) < 1e-13
    m = r.metrics()
    assert m["energy_drift_relative"] < 1e-7
    # spatial angular momentum R I omega and linear momentum R m v are conserved
    L = np.array([quat_to_rot(q[3:]) @ (body.inertia @ v[3:]) for q, v in zip(r.q[::1000], r.v[::1000])])
    P = np.array([quat_to_rot(q[3:]) @ (M_EE * v[:3]) for q, v in zip(r.q[::1000], r.v[::1000])])
    assert np.max(np.abs(L - L[0])) < 1e-7 * np.linalg.norm(L[0])
    assert np.max(np.abs(P - P[0])) < 1e-7 * np.linalg.norm(P[0])  # measured 3e-8 relative
    assert np.ptp(r.v[:, 3]) > 0.5  # the spin really changed in the body frame (Euler's equations)
    # position follows the world-frame linear velocity
    assert np.allclose(p_end, P[0] / M_EE * 100.0, atol=1e-6)


def test_spherical_free_body_closed_form():
    """Spherical inertia, no gravity: omega is constant in the body, the world velocity is
    constant: R(t) = R0 exp(t hat(w)), p(t) = p0 + R0 v0 t (and v_body rotates: -w x v)."""
    body = RigidBody(M_EE, I_EE, gravity=0.0)
    sph = RigidBody(1.0, (1.0, 1.0, 1.0), gravity=0.0)
    V = np.array([0.3, 0.1, -0.2, 0.4, -0.7, 1.1])
    R0 = so3_exp([0.2, 0.1, -0.3])
    q0 = RigidBody.configuration(R0, [0.1, 0.2, 0.3])
    r = cm.simulate(sph, None, q0, V, 2.0, stabilization="none")
    R_end, p_end = pose(r.q[-1])
    assert np.allclose(R_end, R0 @ so3_exp(V[3:] * 2.0), atol=1e-11)
    assert np.allclose(p_end, np.array([0.1, 0.2, 0.3]) + R0 @ V[:3] * 2.0, atol=1e-11)
    assert np.allclose(r.v[-1][:3], so3_exp(V[3:] * 2.0).T @ V[:3], atol=1e-11)
    # and the exponential map of a constant twist agrees with its own definition
    g = RigidBody.exp_step(q0, V, 0.5)
    assert np.allclose(quat_to_rot(g[3:]), R0 @ so3_exp(V[3:] * 0.5))
    assert body.nq == 7 and body.n == 6 and body.k == 0


def _sphere_setup(rng):
    rho = 0.125
    c = np.array([0.0, 0.0, 0.0])
    con = FlatFingerOnSphere(c, rho)
    # a pose touching the sphere: body z axis points to the centre, at distance rho
    R = so3_exp(rng.normal(size=3))
    u = rng.uniform(-0.05, 0.05, size=2)
    p = c - R @ np.array([u[0], u[1], rho])
    return con, RigidBody.configuration(R, p)


def test_flat_finger_on_sphere_rows_and_bias_by_finite_differences(rng):
    con, q = _sphere_setup(rng)
    assert abs(con.residual(q)[0]) < 1e-15
    V = rng.normal(size=6)
    h = 1e-6
    Hp = con.residual(RigidBody.exp_step(q, V, h))[0]
    Hm = con.residual(RigidBody.exp_step(q, V, -h))[0]
    assert con.rows(q) @ V == pytest.approx((Hp - Hm) / (2 * h), rel=1e-6, abs=1e-9)
    # b = d/dt (A(q(t))) V along the flow
    Ap = con.rows(RigidBody.exp_step(q, V, h))
    Am = con.rows(RigidBody.exp_step(q, V, -h))
    assert con.bias(q, V)[0] == pytest.approx(((Ap - Am) @ V / (2 * h))[0], rel=1e-6, abs=1e-9)


def test_sliding_on_the_sphere_stays_in_contact(rng):
    con, q0 = _sphere_setup(rng)
    body = RigidBody(M_EE, I_EE, gravity=9.81, constraints=[con])
    A = con.rows(q0)
    V0 = rng.normal(size=6)
    V0 -= A[0] * (A[0] @ V0) / (A[0] @ A[0])  # tangent initial twist
    # push onto the sphere with a constant body wrench along +z (towards the centre)
    tau = np.array([0.0, 0.0, 5.0, 0.0, 0.0, 0.0])
    r = cm.simulate(body, lambda t, q, v, m: tau, q0, V0, 2.0)
    assert r.metrics()["constraint_violation_max"] < 1e-12
    assert np.ptp(r.q[:, 0]) > 1e-3  # it slid
    R, _ = pose(r.q[-1])
    assert np.max(np.abs(R.T @ R - np.eye(3))) < 1e-13
    res = cm.simulate(body, lambda t, q, v, m: tau, q0, V0, 2.0, stabilization="none")
    assert res.metrics()["constraint_violation_max"] > 1e-12  # stabilization is doing real work


def test_body_kernels_match_independent_formulas(rng):
    """The rigid body's kernels (rate, retraction, C, N) against the SE(3) formulas of
    conmech.geometry.se3 written with numpy."""
    from conmech.geometry.se3 import quat_exp_update, quat_mul

    body = RigidBody(M_EE, I_EE, gravity=9.81)
    for _ in range(5):
        R, p = so3_exp(rng.normal(size=3) * 2), rng.normal(size=3)
        q, V, dv = RigidBody.configuration(R, p), rng.normal(size=6), rng.normal(size=6) * 0.3
        ref_rate = np.concatenate((R @ V[:3], 0.5 * quat_mul(q[3:], np.concatenate(([0.0], V[3:])))))
        np.testing.assert_allclose(body.configuration_rate(q, V), ref_rate, atol=1e-14)
        ref_ret = np.concatenate((p + R @ dv[:3], quat_exp_update(q[3:], dv[3:], 1.0)))
        np.testing.assert_allclose(body.retract(q, dv), ref_ret, atol=1e-14)
        Mb = body.mass_matrix(q)
        np.testing.assert_allclose(body.coriolis(q, V), -ad_star(V, Mb @ V), atol=1e-13)
        np.testing.assert_allclose(body.gravity(q)[:3], M_EE * 9.81 * R.T @ [0.0, 0.0, 1.0], atol=1e-13)


@pytest.mark.parametrize("which", ["sliding", "rolling"])
def test_compiled_body_plant_equals_the_per_stage_plant(which):
    """A rigid body with sphere contacts offers a compiled model (RK4 on SE(3): rate, retraction,
    quaternion normalization in the kernel); the run equals the per-stage run (the Python methods
    on the same kernels, the Python RK4) to round-off, and the python backend equals numba."""
    from conmech.examples import sphere as ex

    def make():
        b = ex.sliding_scenario() if which == "sliding" else ex.rolling_scenario()
        return b.model, b.chart, b.controller, b.q0, b.v0

    body, _, ctrl, q0, v0 = make()
    assert body.plant_model() is not None
    fast = cm.simulate(body, ctrl, q0, v0, 0.5)
    body2, _, ctrl2, _, _ = make()
    slow = cm.simulate(body2, ctrl2, q0, v0, 0.5, compiled=False)
    assert fast.info["compiled"] and not slow.info["compiled"]
    assert np.abs(fast.q - slow.q).max() < 1e-12
    assert np.abs(fast.tau - slow.tau).max() < 1e-9 and np.abs(fast.lam - slow.lam).max() < 1e-9
    assert np.abs(np.linalg.norm(fast.q[:, 3:], axis=1) - 1).max() < 1e-14  # unit quaternions
    body3, _, ctrl3, _, _ = make()
    with cm.backend("python"):
        py = cm.simulate(body3, ctrl3, q0, v0, 0.02)
    assert np.abs(py.q - fast.q[:21]).max() < 1e-13


def test_one_kernel_velocity_force_step_equals_the_per_call_step():
    """The velocity/force controller's compiled sample (the hybrid step over the rolling basis in
    chart-kernel form) gives the per-call torques; the basis kernels match numpy's formulas."""
    from conmech.control.velocity_force import HybridVelocityForceController
    from conmech.examples import sphere as ex
    from conmech.geometry.se3 import cross3, hat
    from conmech.scenario import builtin

    b = ex.rolling_scenario()
    body, basis, ctrl, q0, v0 = b.model, b.basis, b.controller, b.q0, b.v0
    sc = builtin("sphere-rolling")
    slow = HybridVelocityForceController(body, basis, sc["controller.kp"], sc["controller.ki"], b.reference,
                                         lam_d=b.lam_d, compiled=False)
    res = cm.simulate(body, ctrl, q0, v0, 0.3)
    ctrl.reset()
    for i in range(0, res.t.shape[0], 11):
        meas = cm.Measurement(float(res.t[i]), res.force_measured[i] + 0.05)
        a = ctrl.step(float(res.t[i]), res.q[i], res.v[i], meas)
        b = slow.step(float(res.t[i]), res.q[i], res.v[i], meas)
        for name in ("tau", "e", "lam_meas", "integral", "phi"):
            x, y = np.asarray(getattr(a, name)), np.asarray(getattr(b, name))
            assert np.abs(x - y).max() <= 1e-12 * max(1.0, np.abs(y).max()), name
    rng = np.random.default_rng(3)
    for q in res.q[::50]:
        R, p = pose(q)
        d = R.T @ (basis.center - p)
        Jref = np.vstack((hat([d[0], d[1], 0.0]) @ basis.B, basis.B))
        np.testing.assert_allclose(basis.jacobian(q), Jref, atol=1e-15)
        u, v = rng.normal(size=2), rng.normal(size=6)
        np.testing.assert_allclose(basis.jdot_u(q, u), np.concatenate((cross3([u[0], u[1], 0.0], basis.B @ u),
                                                                       np.zeros(3))), atol=1e-15)
        np.testing.assert_allclose(basis.quasi_velocity(q, v), np.linalg.lstsq(Jref, v, rcond=None)[0], atol=1e-14)
