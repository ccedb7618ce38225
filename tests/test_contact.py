"""Surfaces (Section IV closed forms, principal curvatures) and Montana's contact kinematics,
verified by integrating eta along random motions and recomputing it from the pose."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import conmech as cm
from conmech.contact.montana import ContactPair, contact_frame_rotation
from conmech.contact.surfaces import ParametricSurface, cylinder, plane, sphere, spheroid, torus
from conmech.geometry.se3 import quat_to_rot, rot_to_quat

RHO = 0.125


def test_sphere_forms_match_spec(rng):
    s = sphere(RHO)
    for _ in range(5):
        u, v = rng.uniform(-1.4, 1.4), rng.uniform(-3, 3)
        a = np.array([u, v])
        assert np.allclose(s.metric(a), np.diag([RHO, RHO * np.cos(u)]), atol=1e-15)
        assert np.allclose(s.curvature(a), np.eye(2) / RHO, atol=1e-12)
        assert np.allclose(s.torsion(a), [[0.0, -np.tan(u) / RHO]], atol=1e-12)
        F = s.frame(a)
        assert np.allclose(F.T @ F, np.eye(3), atol=1e-14) and np.linalg.det(F) == pytest.approx(1.0)
        assert np.allclose(F[:, 2], s.point(a) / RHO, atol=1e-14)  # z is the outward normal
    with pytest.raises(cm.ChartDomainError):
        s.metric([1.7, 0.0])
    p = plane()
    assert np.allclose(p.metric([0.1, 0.2]), np.eye(2)) and np.allclose(p.curvature([0.1, 0.2]), 0)


@pytest.mark.slow
def test_principal_curvatures(rng):
    for _ in range(3):
        u, v = rng.uniform(-1.2, 1.2), rng.uniform(-3, 3)
        a = np.array([u, v])
        assert np.allclose(np.sort(np.linalg.eigvalsh(cylinder(0.2).curvature(a))), [0.0, 5.0])
        R, r = 1.0, 0.3
        k = np.linalg.eigvalsh(torus(R, r).curvature(a))
        assert np.allclose(np.sort(k), np.sort([np.cos(v) / (R + r * np.cos(v)), 1 / r]))
        A, C = 0.3, 0.2
        w = np.sqrt(A**2 * np.sin(u) ** 2 + C**2 * np.cos(u) ** 2)
        k = np.linalg.eigvalsh(spheroid(A, C).curvature(a))
        assert np.allclose(np.sort(k), np.sort([A * C / w**3, C / (A * w)]))


def test_non_orthogonal_parametrization_is_rejected():
    import sympy as sp

    u, v = sp.symbols("u v", real=True)
    with pytest.raises(ValueError, match="orthogonal"):
        ParametricSurface([u, v, u * v])


def test_sliding_inverse_and_forward_equations_agree(rng):
    for pair in (ContactPair(sphere(RHO), plane()), ContactPair(torus(1.0, 0.3), spheroid(0.05, 0.03))):
        for _ in range(5):
            eta = np.concatenate((rng.uniform(-0.8, 0.8, 2), rng.uniform(-0.5, 0.5, 2), rng.uniform(-3, 3, 1)))
            eta_dot = rng.normal(size=5)
            tw = pair.sliding_twist(eta, eta_dot)
            assert tw[2] == 0.0
            assert np.allclose(pair.rates(eta, tw), eta_dot, atol=1e-11)
            assert np.allclose(pair.sliding_map(eta) @ eta_dot, tw)


def _geometric_eta(R, p):
    """Contact coordinates of a flat finger (pose R, p relative to the sphere centre) touching
    the sphere, recomputed from the pose alone."""
    d = -R.T @ p  # sphere centre in finger coordinates
    af = d[:2]
    n = (p + R @ np.array([af[0], af[1], 0.0])) / RHO  # contact point direction on the sphere
    ao = np.array([np.arcsin(n[2]), np.arctan2(-n[1], n[0])])
    s = sphere(RHO)
    Rlo = s.frame(ao)
    Rlf = R @ plane().frame(af)
    Rc = Rlo.T @ Rlf
    psi = np.arctan2(-Rc[0, 1], Rc[0, 0])
    return np.concatenate((ao, af, [psi])), d[2]


def _integrate(pair, eta0, rates_fn, twist_fn, T=2.0):
    R0, p0 = pair.finger_pose(eta0)

    def f(t, x):
        qt, eta = x[3:7] / np.linalg.norm(x[3:7]), x[7:]
        eta_dot = rates_fn(t, eta)
        V = pair.contact_to_body(eta) @ twist_fn(eta, eta_dot)
        R = quat_to_rot(qt)
        w = V[3:]
        qdot = 0.5 * np.array([-qt[1:] @ w, qt[0] * w[0] + qt[2] * w[2] - qt[3] * w[1],
                               qt[0] * w[1] + qt[3] * w[0] - qt[1] * w[2],
                               qt[0] * w[2] + qt[1] * w[1] - qt[2] * w[0]])
        return np.concatenate((R @ V[:3], qdot, eta_dot))

    x0 = np.concatenate((p0, rot_to_quat(R0), eta0))
    sol = solve_ivp(f, (0, T), x0, method="DOP853", rtol=1e-12, atol=1e-13, dense_output=False, max_step=0.01)
    return sol.y.T


@pytest.mark.slow
def test_sliding_conventions_by_geometric_recomputation(rng):
    pair = ContactPair(sphere(RHO), plane())
    eta0 = np.array([0.3, 0.4, 0.01, -0.02, 0.7])
    a, w = rng.normal(size=5) * 0.5, rng.uniform(0.5, 2.0, size=5)

    def rates(t, eta):
        return a * np.cos(w * t)

    X = _integrate(pair, eta0, rates, pair.sliding_twist)
    worst = 0.0
    for x in X[::10]:
        R = quat_to_rot(x[3:7] / np.linalg.norm(x[3:7]))
        eta_geo, dist = _geometric_eta(R, x[:3])
        assert dist == pytest.approx(RHO, abs=1e-9)  # still touching
        diff = eta_geo - x[7:]
        diff[4] = (diff[4] + np.pi) % (2 * np.pi) - np.pi
        worst = max(worst, np.abs(diff).max())
    assert worst <= 1e-8
    assert np.ptp(X[:, 7:], axis=0).min() > 1e-3  # every coordinate moved


@pytest.mark.slow
def test_rolling_conventions_by_geometric_recomputation(rng):
    pair = ContactPair(sphere(RHO), plane())
    eta0 = np.array([-0.2, 0.5, 0.0, 0.0, 0.3])
    a, w = rng.normal(size=2) * 0.05, rng.uniform(0.5, 2.0, size=2)

    def rates(t, eta):
        return pair.rates(eta, pair.rolling_twist(eta, a * np.cos(w * t)))

    def twist(eta, eta_dot):
        return pair.rolling_twist(eta, eta_dot[2:4])

    X = _integrate(pair, eta0, rates, twist)
    worst = 0.0
    for x in X[::10]:
        R = quat_to_rot(x[3:7] / np.linalg.norm(x[3:7]))
        eta_geo, dist = _geometric_eta(R, x[:3])
        assert dist == pytest.approx(RHO, abs=1e-9)
        diff = eta_geo - x[7:]
        diff[4] = (diff[4] + np.pi) % (2 * np.pi) - np.pi
        worst = max(worst, np.abs(diff).max())
    assert worst <= 1e-8
    assert np.ptp(X[:, 9:11], axis=0).min() > 1e-3


def test_contact_frame_rotation_has_opposite_normals():
    Rc = contact_frame_rotation(0.4)
    assert np.allclose(Rc @ np.array([0, 0, 1.0]), [0, 0, -1]) and np.isclose(np.linalg.det(Rc), 1)


def _finger_chart_reference(c, q, V):
    """Independent numpy reference: eta from the pose (normal -z of the tool, contact point the
    foot of the centre on the tool plane), Montana's rates, J and Jdot from lambdified SymPy."""
    import sympy as sp

    from conmech.dynamics.rigid_body import pose

    R, p = pose(q)
    d = -R.T @ (p - c.center)
    nrm = -R[:, 2]
    ao = np.array([np.arcsin(np.clip(nrm[2], -1.0, 1.0)), np.arctan2(-nrm[1], nrm[0])])
    Rc = c.pair.obj.frame(ao).T @ R
    eta = np.array([ao[0], ao[1], d[0], d[1], np.arctan2(-Rc[0, 1], Rc[0, 0])])
    eta_dot = c.pair.rates(eta, np.linalg.solve(c.pair.contact_to_body(eta), V))
    es = sp.symbols("u_o v_o u_f v_f psi", real=True)
    eds = sp.symbols("u_o_dot v_o_dot u_f_dot v_f_dot psi_dot", real=True)
    J = np.array(sp.lambdify([es], c.J_sym, "numpy")(eta), float)
    jd = np.array(sp.lambdify([es, eds], c.Jdot_sym, "numpy")(eta, eta_dot), float).ravel()
    return eta, eta_dot, J, jd


@pytest.mark.parametrize("backend", ["numba", "python"])
def test_sphere_chart_kernel_matches_an_independent_reference(backend):
    """FingerOnSphereChart.evaluate (one kernel) equals a numpy reference (pose geometry,
    Montana's rates, lambdified J and Jdot) on and near the contact manifold, and outside the
    domain raises a ChartDomainError naming the violated condition."""
    from conmech.contact.charts import FingerOnSphereChart
    from conmech.errors import ChartDomainError

    c = FingerOnSphereChart(0.125, center=(0.1, 0.2, 0.3), gap_tolerance=1e-3)
    rng = np.random.default_rng(9)
    with cm.backend(backend):
        for _ in range(10):
            eta = np.array([rng.uniform(-1, 1), rng.uniform(-3, 3), rng.uniform(-0.03, 0.03),
                            rng.uniform(-0.03, 0.03), rng.uniform(-3, 3)])
            q = c.psi(eta)
            q[:3] += rng.normal(size=3) * 1e-4
            V = rng.normal(size=6)
            for x, y in zip(c.evaluate(q, V), _finger_chart_reference(c, q, V)):
                assert np.abs(x - y).max() <= 1e-13 * max(1.0, np.abs(y).max())
        c.evaluate(c.psi(np.array([0.2, 0.1, 0.049, 0.0, 0.0])), np.zeros(6))  # at the rim of the disc: inside
    q = c.psi(np.array([0.2, 0.1, 0.0, 0.0, 0.0]))
    q[2] += 0.01  # 1 cm off the sphere along z: beyond gap_tolerance
    with pytest.raises(ChartDomainError, match="gap_tolerance"):
        c.evaluate(q, np.zeros(6))
