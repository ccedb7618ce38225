"""Example 1 (spherical pendulum): the paper's closed forms (Section II.C check values)."""

import numpy as np
import pytest

import conmech as cm
from conmech.models import spherical_chart, spherical_pendulum

M_, R_ = 1.7, 0.8


def _random_state(rng, r=R_):
    mu, nu = rng.uniform(-1.3, 1.3), rng.uniform(-3.0, 3.0)
    phidot = rng.normal(size=2)
    return np.array([mu, nu]), phidot


@pytest.fixture
def model():
    return spherical_pendulum(M_, R_, 9.81), spherical_chart(R_)


def test_projections_closed_form(model, rng):
    sys_, chart = model
    for _ in range(5):
        phi, _ = _random_state(rng)
        q = chart.psi(phi)
        x, y, z = q
        P = cm.projections(sys_.mass_matrix(q), sys_.constraint_jacobian(q))
        Pw = np.array([[y**2 + z**2, -x * y, -x * z],
                       [-x * y, x**2 + z**2, -y * z],
                       [-x * z, -y * z, x**2 + y**2]]) / R_**2
        assert np.allclose(P.Pw, Pw, atol=1e-14)
        assert np.allclose(np.eye(3) - P.Pw, np.outer(q, q) / R_**2, atol=1e-14)
        assert np.allclose(P.PT, P.Pw.T, atol=1e-15) and np.allclose(P.PT, P.Pw, atol=1e-15)


def test_induced_metric_and_christoffel_symbols(model, rng):
    sys_, chart = model
    for _ in range(5):
        phi, _ = _random_state(rng)
        mu = phi[0]
        Mbar = cm.induced_metric(sys_, chart, phi)
        assert np.allclose(Mbar, M_ * np.diag([R_**2, R_**2 * np.cos(mu) ** 2]), atol=1e-14)
        G = cm.christoffel_symbols(sys_, chart, phi)
        ref = np.zeros((2, 2, 2))
        ref[0, 1, 1] = np.sin(mu) * np.cos(mu)
        ref[1, 0, 1] = ref[1, 1, 0] = -np.tan(mu)
        assert np.allclose(G, ref, atol=1e-12)


def test_christoffel_symbols_from_metric_derivatives(model, rng):
    """Independent route: Gamma^k_ij = 1/2 g^kl (d_i g_lj + d_j g_li - d_l g_ij) by central differences."""
    sys_, chart = model
    phi, _ = _random_state(rng)
    h = 1e-5
    dg = np.stack([(cm.induced_metric(sys_, chart, phi + h * e) - cm.induced_metric(sys_, chart, phi - h * e)) / (2 * h)
                   for e in np.eye(2)])  # dg[l, i, j] = d_l g_ij
    ginv = np.linalg.inv(cm.induced_metric(sys_, chart, phi))
    first = 0.5 * (np.einsum("ilj->lij", dg) + np.einsum("jli->lij", dg) - dg)  # [l, i, j]
    ref = np.einsum("kl,lij->kij", ginv, first)
    assert np.allclose(cm.christoffel_symbols(sys_, chart, phi), ref, atol=1e-8)


def test_eq12_projection_route_equals_eq14_christoffel_route(model, rng):
    sys_, chart = model
    for _ in range(10):
        phi, phidot = _random_state(rng)
        q = chart.psi(phi)
        J = chart.jacobian(phi)
        v = J @ phidot
        tau = rng.normal(size=3)
        t = sys_.terms(q, v)
        dyn = cm.constrained_dynamics(t.M, t.C + t.N, t.A, t.b, tau)
        split = cm.levi_civita_split(t.M, t.C, t.A, dyn.qdd)
        phidd = np.linalg.lstsq(J, dyn.qdd - chart.jdot_phidot(phi, phidot), rcond=None)[0]
        mu = phi[0]
        eq14 = np.array([phidd[0] + np.sin(mu) * np.cos(mu) * phidot[1] ** 2,
                         phidd[1] - 2 * np.tan(mu) * phidot[0] * phidot[1]])
        assert np.allclose(cm.induced_covariant_derivative(sys_, chart, phi, phidot, phidd), eq14, atol=1e-11)
        assert np.allclose(split.induced, J @ eq14, atol=1e-11)
        # eq. 13
        S13 = -(phidot[0] ** 2 + np.cos(mu) ** 2 * phidot[1] ** 2) * q
        assert np.allclose(split.curvature, S13, atol=1e-11)
        assert np.allclose(cm.chart_second_fundamental_form(sys_, chart, phi, phidot), S13, atol=1e-11)
        assert np.max(np.abs(S13)) > 1e-3
        # eq. 10: M nablabar = P_w (tau - N)
        P = cm.projections(t.M, t.A)
        assert np.allclose(t.M @ split.induced, P.Pw @ (tau - t.N), atol=1e-11)
        # eq. 11: M S = (I - P_w)(tau - N) + A^T lam
        assert np.allclose(t.M @ split.curvature, (np.eye(3) - P.Pw) @ (tau - t.N) + t.A.T @ dyn.lam, atol=1e-10)


def test_reduced_dynamics_equals_constrained_dynamics(model, rng):
    sys_, chart = model
    phi, phidot = _random_state(rng)
    tau = rng.normal(size=3)
    red = cm.reduced_dynamics(sys_, chart, phi, phidot, tau)
    q, J = chart.psi(phi), chart.jacobian(phi)
    dyn = cm.system_dynamics(sys_, q, J @ phidot, tau)
    assert np.allclose(J @ red.phidd + chart.jdot_phidot(phi, phidot), dyn.qdd, atol=1e-11)
