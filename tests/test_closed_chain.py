"""Closed chains and redundant actuation (Example 5, Section III.C)."""

import warnings

import numpy as np
import pytest

import conmech as cm
from conmech.control.analysis import linear_error_response
from conmech.control.redundant import MinimalNormTorqueController, minimal_norm_torque
from conmech.errors import ActuatorSingularityError, ActuatorSingularityWarning
from conmech.examples import closed_chains as ex
from conmech.examples.registry import run_example
from conmech.models.closed_chain import ClosedChainMechanism, PlanarChain, endpoint_chart
from conmech.scenario import builtin

SC = builtin("parallel-planar")
L_LINK = SC["system.chains[0].links"][0]  # every link [m]
BASES = {c["name"]: tuple(c["base"]) for c in SC["system.chains"]}  # the triangle's vertices [m]
CENTER = SC.array("reference.offset")  # the circle's centre, the triangle's centroid [m]
KP, KV = SC["controller.kp"], SC["controller.kv"]


@pytest.fixture(scope="module")
def mech():
    return ex.parallel_planar()


@pytest.fixture(scope="module")
def chart(mech):
    return endpoint_chart(mech, (1, 1, 1))


@pytest.fixture(scope="module")
def built():
    return ex.parallel_scenario()


def _two_link_inertia(l1, m1, m2, lc1, lc2, I1, I2, th2):
    c2 = np.cos(th2)
    a = I1 + I2 + m1 * lc1**2 + m2 * (l1**2 + lc2**2 + 2 * l1 * lc2 * c2)
    b = I2 + m2 * (lc2**2 + l1 * lc2 * c2)
    return np.array([[a, b], [b, I2 + m2 * lc2**2]])


def test_mass_matrix_is_block_diagonal_of_two_link_arms(mech, rng):
    q = rng.uniform(-3, 3, size=6)
    M = mech.mass_matrix(q)
    l, m = L_LINK, 1.0
    for i, sl in enumerate(mech.chain_slices):
        ref = _two_link_inertia(l, m, m, l / 2, l / 2, m * l**2 / 12, m * l**2 / 12, q[sl][1])
        assert np.allclose(M[sl, sl], ref, atol=1e-14)
        for j, sl2 in enumerate(mech.chain_slices):
            if i != j:
                assert np.all(M[sl, sl2] == 0)
    assert mech.k == 4 and mech.is_holonomic and list(mech.actuated) == [True, False] * 3


def test_closure_jacobian_matches_eq35_and_finite_differences(mech, rng):
    q = rng.uniform(-3, 3, size=6)
    A = mech.constraint_jacobian(q)
    h = 1e-7
    fd = np.column_stack([(mech.constraint_residual(q + h * e) - mech.constraint_residual(q - h * e)) / (2 * h)
                          for e in np.eye(6)])
    assert np.allclose(A, fd, atol=1e-7)
    l = L_LINK
    s1, s12 = np.sin(q[0]), np.sin(q[0] + q[1])
    # eq. 35, first row: d(x_a - x_b)/d theta = (-l s1 - l s12, -l s12, l s3 + l s34, l s34, 0, 0)
    s3, s34 = np.sin(q[2]), np.sin(q[2] + q[3])
    assert np.allclose(A[0], [-l * s1 - l * s12, -l * s12, l * s3 + l * s34, l * s34, 0, 0], atol=1e-14)


def test_endpoint_chart(mech, chart, rng):
    for _ in range(5):
        phi = CENTER + rng.uniform(-0.1, 0.1, size=2)
        q = chart.psi(phi)
        assert np.max(np.abs(mech.constraint_residual(q))) < 1e-14
        assert np.allclose(mech.end_points(q), phi, atol=1e-14)
        J = chart.jacobian(phi)
        assert np.max(np.abs(mech.constraint_jacobian(q) @ J)) < 1e-13
        h = 1e-6
        fdJ = np.column_stack([(chart.psi(phi + h * e) - chart.psi(phi - h * e)) / (2 * h) for e in np.eye(2)])
        assert np.allclose(J, fdJ, atol=1e-7)
        phidot = rng.normal(size=2)
        fdjd = (chart.jacobian(phi + h * phidot) - chart.jacobian(phi - h * phidot)) @ phidot / (2 * h)
        assert np.allclose(chart.jdot_phidot(phi, phidot), fdjd, atol=1e-6)
        assert np.allclose(chart.inverse(q), phi, atol=1e-14)
    with pytest.raises(cm.ChartDomainError, match="c2|acos|outside the chart's domain"):
        chart.psi(np.array([0.5, 1.4]))  # out of chain A's and B's reach
    q = chart.psi(CENTER)
    q_other = q.copy()
    q_other[1] = -q_other[1]  # chain A on the other elbow branch
    with pytest.raises(cm.ChartDomainError, match="inverse map"):
        chart.inverse(q_other)
    with pytest.raises(ValueError, match="two-link"):
        endpoint_chart(ClosedChainMechanism([PlanarChain((0, 0), (1, 1, 1), (1, 1, 1), (True, False, False)),
                                             PlanarChain((1, 0), (1, 1), (1, 1), (True, False))]), (1, 1))


def test_passive_simulation_keeps_the_loop_closed(chart):
    mech = ClosedChainMechanism([PlanarChain(b, (L_LINK,) * 2, (1.0, 1.0), (True, False), name=n)
                                 for n, b in BASES.items()], gravity=9.81)
    q0 = chart.psi(CENTER)
    v0 = chart.jacobian(CENTER) @ np.array([0.3, -0.2])
    r = cm.simulate(mech, None, q0, v0, 10.0)
    assert np.ptp(r.q[:, 0]) > 0.05  # it really moved
    assert r.metrics()["constraint_violation_max"] < 1e-12
    assert r.metrics()["energy_drift_relative"] < 1e-6  # measured 9e-8 (RK4 at 1 ms)


@pytest.mark.slow
def test_dependent_closure_rows_are_reported_and_handled(chart, rng):
    chains = [PlanarChain(b, (L_LINK,) * 2, (1.0, 1.0), (True, False), name=n) for n, b in BASES.items()]
    loop3 = ClosedChainMechanism(chains, loops=[(0, 1), (1, 2), (2, 0)])
    star = ex.parallel_planar()
    q0 = chart.psi(CENTER)
    kept, dropped = loop3.independent_rows(q0)
    assert len(kept) == 4 and len(dropped) == 2
    t = loop3.terms(q0, np.zeros(6))
    with pytest.raises(cm.RankDeficientError, match=r"rank 4 < k = 6"):
        cm.constrained_dynamics(t.M, t.C + t.N, t.A, t.b, np.zeros(6))
    v0 = chart.jacobian(CENTER) @ np.array([0.2, 0.1])
    tau = lambda t, q, v, m: np.array([0.1, 0, -0.05, 0, 0.02, 0])  # noqa: E731
    with pytest.warns(cm.RankDeficiencyWarning, match="minimum-norm"):
        r3 = cm.simulate(loop3, tau, q0, v0, 0.5, on_dependent="min_norm")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        rs = cm.simulate(star, tau, q0, v0, 0.5)
    assert np.max(np.abs(r3.q - rs.q)) < 1e-10
    # same constraint force from either row set
    f3 = np.einsum("ik,ikn->in", r3.lam, np.stack([loop3.constraint_jacobian(q) for q in r3.q]))
    fs = np.einsum("ik,ikn->in", rs.lam, np.stack([star.constraint_jacobian(q) for q in rs.q]))
    assert np.allclose(f3, fs, atol=1e-9)


def test_minimal_norm_solution_properties(rng):
    n, na, m = 6, 3, 2
    B = rng.normal(size=(n, m))
    Pa = B @ rng.normal(size=(m, na))  # rank m
    tau_tilde = Pa @ rng.normal(size=na)
    a = minimal_norm_torque(Pa, tau_tilde, m, method="pinv")
    b = minimal_norm_torque(Pa, tau_tilde, m, method="paper")
    assert np.allclose(a.tau_a, b.tau_a, atol=1e-12)
    assert a.residual < 1e-12 and a.null_space.shape == (3, 1)
    for g in rng.normal(size=20) * 3:
        other = a.tau_a + g * a.null_space[:, 0]
        assert np.allclose(Pa @ other, tau_tilde, atol=1e-12)  # also a valid solution
        assert np.linalg.norm(a.tau_a) <= np.linalg.norm(other) + 1e-15
    Ps = np.outer(B[:, 0], rng.normal(size=na))  # rank 1 < m: actuator singularity
    with pytest.raises(ActuatorSingularityError, match="actuator singularity"):
        minimal_norm_torque(Ps, Ps @ np.ones(na), m)
    with pytest.warns(ActuatorSingularityWarning):
        s = minimal_norm_torque(Ps, B @ np.ones(m), m, on_singular="lstsq")
    assert s.residual > 1e-3


@pytest.mark.slow
def test_closed_loop_error_dynamics_and_zero_passive_torque():
    out = run_example("parallel-planar", duration=3.0)
    res, met = out.results["main"], out.metrics
    e = res.signals["e"]
    assert np.linalg.norm(e[0]) > 0.03
    e_an, _ = linear_error_response(KP, KV, e[0], res.signals["edot"][0], res.t)
    assert np.max(np.abs(e - e_an)) < 2e-4  # zero-order hold at 1 ms is the only deviation
    assert met["passive_torque_max_abs"] == 0.0
    assert met["min_norm_residual_max"] < 1e-12
    assert met["torque_norm_min_norm_never_larger"] and met["torque_norm_rms_two_actuators"] > \
        1.2 * met["torque_norm_rms_min_norm"]
    assert met["constraint_violation_max"] < 1e-12


@pytest.mark.slow
def test_controller_warns_before_an_actuator_singularity(mech, chart, built):
    ref = built.reference  # the circle of radius 0.08 m, period 4 s
    ctrl = MinimalNormTorqueController(mech, chart, KP, KV, ref, warn_ratio=0.95)  # triggers here (~0.86)
    q0 = chart.psi(ref(0.0).pos)
    with pytest.warns(ActuatorSingularityWarning, match="approaching an actuator singularity"):
        cm.simulate(mech, ctrl, q0, np.zeros(6), 0.01)
    assert 0 < ctrl.min_sigma_ratio < 0.95


@pytest.mark.slow
def test_five_bar_tracks():
    out = run_example("five-bar", duration=2.0)
    assert out.metrics["position_error_final"] < 1e-3 and out.metrics["passive_torque_max_abs"] == 0.0


@pytest.mark.slow
def test_one_kernel_min_norm_step_equals_the_per_call_step():
    """MinimalNormTorqueController's compiled sample (min_norm_step: model terms, chart, the P_w part
    of eq. 20, eq. 38 in one kernel) gives the per-call torques and signals along a run."""
    b = ex.parallel_scenario()
    mech, chart, ref, q0 = b.model, b.chart, b.reference, b.q0  # q0: 0.03 m / -0.02 m off the circle
    fast = MinimalNormTorqueController(mech, chart, KP, KV, ref)
    slow = MinimalNormTorqueController(mech, chart, KP, KV, ref, compiled=False)
    res = cm.simulate(mech, fast, q0, np.zeros(mech.n), 0.3)
    for i in range(0, res.t.shape[0], 13):
        t, q, v = float(res.t[i]), res.q[i], res.v[i]
        a, b = fast(t, q, v), slow(t, q, v)
        assert np.abs(a - b).max() <= 1e-11 * max(1.0, np.abs(b).max())
        for name in ("e", "edot", "tau_tilde", "sigma_ratio", "phi"):
            x, y = np.asarray(fast.signals()[name]), np.asarray(slow.signals()[name])
            assert np.abs(x - y).max() <= 1e-11 * max(1.0, np.abs(y).max()), name
    assert np.abs(res.tau[:, ~mech.actuated]).max() == 0.0
