"""The symbolic builder against sympy.physics.mechanics.LagrangesMethod and finite differences."""

import numpy as np
import pytest
import sympy as sp
from sympy.physics.mechanics import LagrangesMethod, dynamicsymbols

import conmech as cm
from conmech.models import spherical_chart, spherical_pendulum


def _lagranges_rhs(L, qs, params, state, hol=None, nonhol=None):
    """qdd and lambda from sympy's LagrangesMethod at a numeric state."""
    lm = LagrangesMethod(L, qs, hol_coneqs=hol, nonhol_coneqs=nonhol)
    lm.form_lagranges_equations()
    Mf = lm.mass_matrix_full
    Ff = lm.forcing_full
    t = dynamicsymbols._t
    n = len(qs)
    qd = [sp.diff(q, t) for q in qs]
    sub = dict(params)
    for q, val in zip(qs, state[0]):
        sub[q] = val
    for d, val in zip(qd, state[1]):
        sub[d] = val
    Mn = np.array(Mf.subs(sub).evalf(), dtype=float)
    Fn = np.array(Ff.subs(sub).evalf(), dtype=float).ravel()
    x = np.linalg.solve(Mn, Fn)
    return x[n:2 * n], x[2 * n:]


def test_spherical_pendulum_against_lagranges_method():
    m, g, r = 1.3, 9.81, 0.8
    sys_ = spherical_pendulum(m, r, g)
    x, y, z = dynamicsymbols("x y z")
    t = dynamicsymbols._t
    ms, gs, rs = sp.symbols("m g r")
    L = ms / 2 * (x.diff(t) ** 2 + y.diff(t) ** 2 + z.diff(t) ** 2) - ms * gs * z
    hol = [(x**2 + y**2 + z**2 - rs**2) / 2]
    rng = np.random.default_rng(3)
    for _ in range(3):
        q = rng.normal(size=3)
        q *= r / np.linalg.norm(q)
        v = np.cross(q, rng.normal(size=3))
        qdd_s, lam_s = _lagranges_rhs(L, [x, y, z], {ms: m, gs: g, rs: r}, (q, v), hol=hol)
        dyn = cm.system_dynamics(sys_, q, v, np.zeros(3))
        assert np.allclose(dyn.qdd, qdd_s, rtol=1e-12, atol=1e-12)
        # same convention as sympy: M qdd + C + N = tau + A^T lam
        assert np.allclose(dyn.lam, lam_s, rtol=1e-12, atol=1e-12)
        assert abs(dyn.lam[0]) > 1e-3  # a real multiplier was compared


def _rolling_disk():
    """Upright disk rolling without slipping: q = (x, y, theta, phi) (heading, spin)."""
    xs, ys, th, ph = sp.symbols("x y theta phi")
    xd, yd, thd, phd = sp.symbols("x_dot y_dot theta_dot phi_dot")
    m, R, Ih, Is, k = sp.symbols("m R I_h I_s k")
    T = m / 2 * (xd**2 + yd**2) + Ih / 2 * thd**2 + Is / 2 * phd**2
    V = k / 2 * (xs**2 + 0.5 * ys**2) + sp.Rational(1, 10) * sp.cos(th)  # springs so that C, N are non-trivial
    Anh = sp.Matrix([[1, 0, 0, -R * sp.cos(th)], [0, 1, 0, -R * sp.sin(th)]])
    params = {m: 2.0, R: 0.3, Ih: 0.05, Is: 0.09, k: 3.0}
    sys_ = cm.SymbolicSystem([xs, ys, th, ph], [xd, yd, thd, phd], kinetic=T, potential=V, nonholonomic=Anh,
                             params=params)
    return sys_, (m, R, Ih, Is, k), params


def test_rolling_disk_nonholonomic_against_lagranges_method():
    sys_, (m, R, Ih, Is, k), params = _rolling_disk()
    assert sys_.constraint_kind == "nonholonomic" and not sys_.is_holonomic
    x, y, th, ph = dynamicsymbols("x y theta phi")
    t = dynamicsymbols._t
    L = (m / 2 * (x.diff(t) ** 2 + y.diff(t) ** 2) + Ih / 2 * th.diff(t) ** 2 + Is / 2 * ph.diff(t) ** 2
         - (k / 2 * (x**2 + 0.5 * y**2) + sp.Rational(1, 10) * sp.cos(th)))
    nonhol = [x.diff(t) - R * sp.cos(th) * ph.diff(t), y.diff(t) - R * sp.sin(th) * ph.diff(t)]
    rng = np.random.default_rng(5)
    for _ in range(3):
        q = rng.normal(size=4)
        thd, phd = rng.normal(size=2)
        v = np.array([0.3 * np.cos(q[2]) * phd, 0.3 * np.sin(q[2]) * phd, thd, phd])
        assert np.allclose(sys_.constraint_jacobian(q) @ v, 0, atol=1e-14)
        qdd_s, lam_s = _lagranges_rhs(L, [x, y, th, ph], params, (q, v), nonhol=nonhol)
        dyn = cm.system_dynamics(sys_, q, v, np.zeros(4))
        assert np.allclose(dyn.qdd, qdd_s, rtol=1e-11, atol=1e-12)
        assert np.allclose(dyn.lam, lam_s, rtol=1e-11, atol=1e-12)
        assert np.max(np.abs(dyn.lam)) > 1e-3
    with pytest.raises(TypeError, match="no holonomic"):
        sys_.constraint_residual(np.zeros(4))


def _fd_bias(sys_, q, v, h=1e-6):
    # b = d/dt(A(q)) v along q(t) = q + t v
    return (sys_.constraint_jacobian(q + h * v) - sys_.constraint_jacobian(q - h * v)) @ v / (2 * h)


def test_constraint_bias_matches_finite_differences():
    rng = np.random.default_rng(8)
    for sys_ in (spherical_pendulum(1.0, 1.2, 9.81), _rolling_disk()[0]):
        for _ in range(3):
            q, v = rng.normal(size=sys_.n), rng.normal(size=sys_.n)
            b = sys_.constraint_bias(q, v)
            assert np.allclose(b, _fd_bias(sys_, q, v), rtol=1e-7, atol=1e-8)
            assert np.max(np.abs(b)) > 1e-3


def test_coriolis_matches_lagrangian_derivative():
    # C = Mdot v - dK/dq by finite differences for a system with configuration-dependent M
    a, b_ = sp.symbols("a b")
    ad, bd = sp.symbols("a_dot b_dot")
    K = sp.Rational(1, 2) * ((2 + sp.cos(b_)) * ad**2 + 2 * sp.sin(b_) * ad * bd + (1 + a**2) * bd**2)
    s = cm.SymbolicSystem([a, b_], [ad, bd], kinetic=K)
    rng = np.random.default_rng(0)
    q, v = rng.normal(size=2), rng.normal(size=2)
    h = 1e-6
    Mdot = (s.mass_matrix(q + h * v) - s.mass_matrix(q - h * v)) / (2 * h)
    dKdq = np.array([(0.5 * v @ s.mass_matrix(q + h * e) @ v - 0.5 * v @ s.mass_matrix(q - h * e) @ v) / (2 * h)
                     for e in np.eye(2)])
    assert np.allclose(s.coriolis(q, v), Mdot @ v - dKdq, rtol=1e-7, atol=1e-9)
    assert s.constraint_kind == "none"


def test_builder_rejects_bad_input():
    x, xd = sp.symbols("x x_dot")
    with pytest.raises(ValueError, match="exactly one"):
        cm.SymbolicSystem([x], [xd])
    with pytest.raises(ValueError, match="homogeneous quadratic"):
        cm.SymbolicSystem([x], [xd], kinetic=xd**2 + xd)
    with pytest.raises(TypeError, match="SymPy symbols"):
        cm.SymbolicSystem([x + 1], [xd], kinetic=xd**2)


def test_with_parameters_shares_code_and_changes_values():
    s = spherical_pendulum(1.0, 1.0, 9.81)
    s2 = s.with_parameters(m=1.2)
    q = np.array([0.0, 0.6, -0.8])
    assert np.allclose(s2.mass_matrix(q), 1.2 * np.eye(3)) and np.allclose(s.mass_matrix(q), np.eye(3))
    assert s2.parameters["m"] == 1.2 and s.plant_model().terms is s2.plant_model().terms
    with pytest.raises(KeyError, match="unknown parameters"):
        s.with_parameters(mass=2)


def test_symbolic_matrices_stay_accessible():
    s = spherical_pendulum()
    assert s.A_sym.shape == (1, 3) and s.M_sym.shape == (3, 3)
    assert sp.simplify(s.A_sym[0, 0] - sp.Symbol("x", real=True)) == 0


def test_chart_jdot_phidot_matches_finite_differences():
    ch = spherical_chart(0.9)
    rng = np.random.default_rng(4)
    for _ in range(3):
        phi = np.array([rng.uniform(-1.2, 1.2), rng.uniform(-3, 3)])
        phidot = rng.normal(size=2)
        h = 1e-6
        fd = (ch.jacobian(phi + h * phidot) - ch.jacobian(phi - h * phidot)) @ phidot / (2 * h)
        assert np.allclose(ch.jdot_phidot(phi, phidot), fd, rtol=1e-7, atol=1e-9)
        # inverse maps
        q = ch.psi(phi)
        assert np.allclose(ch.inverse(q), phi, atol=1e-12)
        assert np.allclose(ch.inverse_velocity(q, ch.jacobian(phi) @ phidot), phidot, atol=1e-12)
        st = ch.evaluate(q, ch.jacobian(phi) @ phidot)
        assert np.allclose(st.jdot_phidot, ch.jdot_phidot(phi, phidot))


def test_chart_domain_errors():
    ch = spherical_chart(1.0)
    with pytest.raises(cm.ChartDomainError, match=r"outside the chart's domain \(violates mu < pi/2\)"):
        ch.jacobian([np.pi / 2 + 0.1, 0.0])
    assert not ch.in_domain([2.0, 0.0]) and ch.in_domain([0.2, 0.0])
    with pytest.raises(cm.ChartDomainError, match="inverse map"):
        ch.inverse([0.0, 0.0, 1.0])  # the pole: nu undefined
    with pytest.raises(cm.ShapeError):
        ch.psi([0.1, 0.2, 0.3])
