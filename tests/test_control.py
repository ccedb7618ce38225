"""Hybrid position/force control (eqs. 18–22) on Example 2, references and baselines."""

import functools

import numpy as np
import pytest

import conmech as cm
from conmech.control import (
    ComputedTorqueController,
    FunctionReference,
    HybridPositionForceController,
    MinimumJerkReference,
    RaibertCraigController,
    SplineReference,
)
from conmech.control.analysis import linear_error_response
from conmech.examples import ellipse as ex
from conmech.models.ellipse import ellipse_angle_chart, ellipse_robot, ellipse_x_chart, paper_force_projection
from conmech.scenario import builtin
from conmech.simulation import ForceSensor, Measurement

#: The shipped ellipse scenario (Example 2): the gains and the chart's centre the tests use.
ELLIPSE = builtin("ellipse")
KP, KV, KI = (ELLIPSE[f"controller.{g}"] for g in ("kp", "kv", "ki"))
X0, Y0 = ELLIPSE["system.parameters.x0"], ELLIPSE["system.parameters.y0"]


@functools.cache
def ellipse_task():
    """(reference, lam_d) of the shipped ellipse scenario."""
    b = ex.hybrid_scenario()
    return b.reference, b.lam_d



def _ellipse_point(rng, upper=True):
    s = rng.uniform(0.1, np.pi - 0.1) if upper else rng.uniform(-np.pi, np.pi)
    return np.cos(s), 0.5 * np.sin(s)


def test_paper_closed_form_of_Pw(rng):
    for m1, m2 in [(1.0, 1.0), (0.7, 2.3)]:
        sys_ = ellipse_robot(m1, m2)
        for _ in range(10):
            x, y = _ellipse_point(rng, upper=False)
            q = np.array([x - 2.0, y - 1.0])
            P = cm.projections(sys_.mass_matrix(q), sys_.constraint_jacobian(q))
            ref = paper_force_projection(x, y, m1, m2)
            assert np.allclose(P.Pw, ref, atol=1e-14)
            a = 1 / ((m1 + m2) * x**2 + 16 * m1 * y**2)
            ImPw = a * np.array([[(m1 + m2) * x**2, 4 * m1 * x * y], [4 * (m1 + m2) * x * y, 16 * m1 * y**2]])
            assert np.allclose(np.eye(2) - P.Pw, ImPw, atol=1e-14)


def test_x_chart_domain_errors():
    ch = ellipse_x_chart()
    with pytest.raises(cm.ChartDomainError, match=r"violates y0 \+ q2 > 0|violates q2 \+ y0 > 0"):
        ch.inverse(np.array([0.5 - 2.0, -0.43 - 1.0]))  # lower half of the ellipse
    with pytest.raises(cm.ChartDomainError, match="x < 1"):
        ch.jacobian([1.2])
    ang = ellipse_angle_chart()
    for s in (-3.0, -1.0, 0.0, 2.0, 3.1):
        q = ang.psi([s])
        assert np.allclose(ang.inverse(q), [s], atol=1e-12)


def _measure(sc, q, v, tau_prev):
    t = sc.plant.terms(q, v)
    dyn = cm.constrained_dynamics(t.M, t.C + t.N, t.A, t.b, tau_prev)
    return Measurement(0.0, t.A.T @ dyn.lam), t


def test_control_step_parts_are_complementary(rng):
    sc = ex.hybrid_scenario()
    ctrl = sc.controller
    for i in range(5):
        x, y = _ellipse_point(rng)
        q = np.array([x - 2.0, y - 1.0])
        v = sc.chart.jacobian([x]) @ rng.normal(size=1)
        meas, t = _measure(sc, q, v, rng.normal(size=2))
        st = ctrl.step(0.1 * (i + 1), q, v, meas)
        P = cm.projections(t.M, t.A)
        s = max(1, np.abs(st.tau).max())
        assert np.abs(P.Pw @ st.tau_force).max() <= 1e-13 * s
        assert np.abs((np.eye(2) - P.Pw) @ st.tau_position).max() <= 1e-13 * s
        assert np.allclose(st.tau, st.tau_position + st.tau_force)
        assert np.abs(st.tau_force).max() > 1e-3 and np.abs(st.tau_position).max() > 1e-3
        # curvature feed-forward: (I - P_w) C1 = M S(v, v)
        S = cm.second_fundamental_form(t.M, t.C, t.A, t.b, v)
        C1 = t.M @ sc.chart.jdot_phidot([x], sc.chart.inverse_velocity(q, v)) + t.C
        assert np.allclose((np.eye(2) - P.Pw) @ C1, t.M @ S, atol=1e-12)


def test_force_reference_from_desired_force(rng):
    model = ellipse_robot()
    ch = ellipse_x_chart()
    f_d = np.array([0.3, 1.1])
    ctrl = HybridPositionForceController(model, ch, 3, 2, 1, FunctionReference(
        lambda t: np.array([0.2]), lambda t: np.array([0.0]), lambda t: np.array([0.0])), f_d=f_d)
    q = ex.hybrid_scenario().q0
    A = model.constraint_jacobian(q)
    st = ctrl.step(0.0, q, np.zeros(2), Measurement(0.0, np.zeros(2)))
    assert np.allclose(st.lam_d, np.linalg.solve(A @ A.T, A @ f_d))
    with pytest.raises(ValueError, match="exactly one"):
        HybridPositionForceController(model, ch, 3, 2, 1, [0.2])
    with pytest.raises(cm.ShapeError, match="Kp"):
        HybridPositionForceController(model, ch, np.ones(3), 2, 1, [0.2], lam_d=[1.0])


def test_reset_clears_the_integral():
    sc = ex.hybrid_scenario()
    q, v = sc.q0, sc.v0
    c = sc.controller
    c.step(0.0, q, v, Measurement(0.0, np.array([5.0, 5.0])))
    c.step(0.1, q, v, Measurement(0.1, np.array([5.0, 5.0])))
    assert np.abs(c.integral).max() > 0.1
    c.reset()
    assert np.all(c.integral == 0)


@pytest.fixture(scope="module")
def exact_runs():
    """Exact model, fine control period, ideal sensor (eq. 22 check)."""
    out = {}
    for T in (2e-4, 4e-4):
        sc = ex.hybrid_scenario(KI_=0.0)
        out[("KI0", T)] = cm.simulate(sc.plant, sc.controller, sc.q0, sc.v0, 2.0, control_period=T)
    sc = ex.hybrid_scenario()
    out[("KI1", 2e-4)] = cm.simulate(sc.plant, sc.controller, sc.q0, sc.v0, 2.0, control_period=2e-4)
    return out


def test_closed_loop_follows_linear_error_dynamics(exact_runs):
    devs = {}
    for T in (2e-4, 4e-4):
        r = exact_runs[("KI0", T)]
        e, ed = r.signals["e"], r.signals["edot"]
        assert abs(e[0, 0]) == pytest.approx(0.2)  # a real initial error
        e_an, _ = linear_error_response(KP, KV, e[0], ed[0], r.t)
        devs[T] = float(np.max(np.abs(e - e_an)))
        assert devs[T] < 5e-5 * (T / 2e-4)  # measured 9.1e-6 at T = 0.2 ms
        # without the controller the error would not decay like this: the ODE check can fail
        assert np.max(np.abs(e_an)) > 0.1
    # sampling (zero-order hold) is the only deviation: it halves with the period
    assert 1.6 < devs[4e-4] / devs[2e-4] < 2.4


def test_force_error_is_round_off_with_exact_model(exact_runs):
    r = exact_runs[("KI0", 2e-4)]
    fe = np.abs(r.lam - r.signals["lam_d"])
    assert fe.max() < 1e-11
    assert np.ptp(r.signals["lam_d"]) > 0.5  # the reference really varies
    # with the integral on, the measured (one-period-old) force enters: error O(T)
    r1 = exact_runs[("KI1", 2e-4)]
    fe1 = np.abs(r1.lam - r1.signals["lam_d"]).max()
    assert 1e-8 < fe1 < 2e-4  # measured 9.6e-5 at T = 0.2 ms


def test_integral_term_reduces_force_error_under_mismatch():
    runs = ex.mismatch_runs(builtin("ellipse-mismatch", ["duration=8.0"]))
    on = runs["ki_on"].metrics()["force_error_rms_last_half"]
    off = runs["ki_off"].metrics()["force_error_rms_last_half"]
    assert on < 0.7 * off
    assert off > 1e-3  # mismatch really produces a force error


def test_loop_with_angle_chart_goes_round():
    sc = ex.hybrid_scenario(chart="s")
    r = cm.simulate(sc.plant, sc.controller, sc.q0, sc.v0, 6.0)
    x = r.q[:, 0] + 2.0
    y = r.q[:, 1] + 1.0
    assert y.min() < -0.45 and y.max() > 0.45 and x.min() < -0.95  # went all the way round
    assert r.metrics()["position_error_final"] < 1e-3
    assert r.metrics()["constraint_violation_max"] < 1e-12


def test_geometric_controller_is_invariant_baseline_is_not():
    errs = {}
    for name in ("identity", "shear", "scale"):
        sc = ex.hybrid_scenario(T=builtin("ellipse-compare").table("compare.transforms")[name])
        g = cm.simulate(sc.plant, sc.controller, sc.q0, sc.v0, 3.0)
        rc = RaibertCraigController(sc.model, sc.chart, KP, KV, KI, ellipse_task()[0], lam_d=ellipse_task()[1])
        b = cm.simulate(sc.plant, rc, sc.q0, sc.v0, 3.0)
        errs[name] = (g.signals["e"], g.lam - g.signals["lam_d"], b.signals["e"], b.lam - b.signals["lam_d"])
    ref = errs["identity"]
    for name in ("shear", "scale"):
        assert np.max(np.abs(errs[name][0] - ref[0])) < 1e-9
        assert np.max(np.abs(errs[name][1] - ref[1])) < 1e-9
        dforce = np.sqrt(np.mean(errs[name][3] ** 2)) / np.sqrt(np.mean(ref[3] ** 2))
        assert dforce > 1.5 or dforce < 1 / 1.5  # Euclidean split: force error changes with coordinates
    # and the Euclidean split has a much larger force error than the geometric controller
    assert np.sqrt(np.mean(ref[3] ** 2)) > 10 * np.sqrt(np.mean(ref[1] ** 2))


def test_computed_torque_has_no_force_control():
    sc = ex.hybrid_scenario()
    ct = ComputedTorqueController(sc.model, sc.chart, KP, KV, ellipse_task()[0], lam_d=ellipse_task()[1])
    r = cm.simulate(sc.plant, ct, sc.q0, sc.v0, 2.0)
    assert r.metrics()["position_error_final"] < 0.05
    assert r.metrics()["force_error_rms_last_half"] > 0.3


def test_measured_lambda_is_used_not_the_plant_value():
    sc = ex.hybrid_scenario()
    biased = cm.simulate(sc.plant, sc.controller, sc.q0, sc.v0, 1.0, sensor=ForceSensor(bias=0.2))
    ideal = cm.simulate(sc.plant, sc.controller, sc.q0, sc.v0, 1.0)
    assert np.max(np.abs(biased.signals["lam_meas"] - ideal.signals["lam_meas"])) > 0.05
    assert np.max(np.abs(biased.tau - ideal.tau)) > 1e-3
    # the ideal-sensor option takes the plant's own multipliers
    ctrl = HybridPositionForceController(sc.model, sc.chart, KP, KV, KI, ellipse_task()[0],
                                         lam_d=ellipse_task()[1], ideal_force_sensor=True)
    r = cm.simulate(sc.plant, ctrl, sc.q0, sc.v0, 0.2, sensor=ForceSensor(bias=0.2, expose_plant_lambda=True))
    assert np.allclose(r.signals["lam_meas"][1:], r.lam[:-1], atol=1e-12)


@pytest.mark.parametrize("make", [
    lambda: MinimumJerkReference([0.0, 1.0, 2.5], [[0.0, 1.0], [1.0, -1.0], [0.5, 0.5]]),
    lambda: SplineReference([0.0, 1.0, 2.5, 3.0], [[0.0], [1.0], [-0.5], [0.2]]),
])
def test_references_derivatives_by_finite_differences(make):
    ref = make()
    h = 1e-6
    for t in (0.3, 1.2, 2.0):
        r0, rp, rm = ref(t), ref(t + h), ref(t - h)
        assert np.allclose((rp.pos - rm.pos) / (2 * h), r0.vel, rtol=1e-6, atol=1e-7)
        assert np.allclose((rp.vel - rm.vel) / (2 * h), r0.acc, rtol=1e-5, atol=1e-6)


def test_minimum_jerk_rests_at_waypoints():
    ref = MinimumJerkReference([0.0, 1.0], [[0.0], [2.0]])
    assert np.allclose(ref(1.0).pos, 2.0) and np.allclose(ref(1.0).vel, 0) and np.allclose(ref(5.0).pos, 2.0)
    assert ref(0.5).vel[0] == pytest.approx(2.0 * 30 / 16)


def test_function_reference_checks_derivatives():
    with pytest.raises(ValueError, match="disagrees"):
        FunctionReference(lambda t: np.sin(t), lambda t: np.sin(t), lambda t: -np.sin(t))


def test_one_kernel_step_equals_the_per_call_step_on_the_ellipse():
    sc = ex.hybrid_scenario()
    res = cm.simulate(sc.plant, sc.controller, sc.q0, sc.v0, 1.0)
    gen = HybridPositionForceController(sc.model, sc.chart, KP, KV, KI, ellipse_task()[0],
                                        lam_d=ellipse_task()[1], compiled=False)
    res2 = cm.simulate(sc.plant, gen, sc.q0, sc.v0, 1.0)
    assert np.abs(res.tau - res2.tau).max() < 1e-12 and np.abs(res.q - res2.q).max() < 1e-12
    assert np.abs(res.signals["lam_int"] - res2.signals["lam_int"]).max() < 1e-12


def test_transformed_coordinates_run_compiled_and_equal_the_per_stage_path(rng):
    """q' = T q: the pulled-back model and chart kernels (LinearlyTransformedSystem.plant_model,
    LinearlyTransformedChart.chart_kernel) give the numpy transforms of the base terms, and the
    compiled closed loop equals the per-stage, per-call one."""
    T = np.array([[1.0, 0.5], [0.0, 2.0]])
    sc = ex.hybrid_scenario()
    model = cm.LinearlyTransformedSystem(sc.model, T)
    chart = cm.LinearlyTransformedChart(sc.chart, T)
    assert model.plant_model() is not None and chart.chart_kernel() is not None
    Ti = np.linalg.inv(T)  # the independent reference: explicit inverse and numpy products
    for _ in range(3):
        q, v = T @ (sc.q0 + 0.01 * rng.normal(size=2)), rng.normal(size=2)
        base = sc.model.terms(Ti @ q, Ti @ v)
        t = model.terms(q, v)
        np.testing.assert_allclose(t.M, Ti.T @ base.M @ Ti, atol=1e-14)
        np.testing.assert_allclose(t.C + t.N, Ti.T @ (base.C + base.N), atol=1e-14)
        np.testing.assert_allclose(t.A, base.A @ Ti, atol=1e-14)
    plant = cm.LinearlyTransformedSystem(sc.plant, T)
    q0, v0 = T @ sc.q0, T @ sc.v0

    def ctrl(compiled):
        return cm.HybridPositionForceController(model, chart, KP, KV, KI, ellipse_task()[0],
                                                lam_d=ellipse_task()[1], compiled=compiled)

    fast = cm.simulate(plant, ctrl(True), q0, v0, 0.5)
    slow = cm.simulate(plant, ctrl(False), q0, v0, 0.5, compiled=False)
    assert fast.info["compiled"] and not slow.info["compiled"]
    assert np.abs(fast.q - slow.q).max() < 1e-12 and np.abs(fast.tau - slow.tau).max() < 1e-10


def test_a_chart_off_the_manifold_is_refused_when_the_controller_is_built():
    """H(psi(phi)) and A J are sampled where the reference goes: a chart 1 % off the ellipse, or
    with a Jacobian that is not dpsi/dphi, raises ChartError naming the point and the residual."""
    import sympy as sp

    from conmech.dynamics.chart import SymbolicChart
    from conmech.models.ellipse import ellipse_robot, ellipse_x_chart

    x = sp.Symbol("x", real=True)
    off = SymbolicChart([x], [x - X0, 1.01 * sp.sqrt(1 - x**2) / 2 - Y0], name="1 % off")
    with pytest.raises(cm.ChartError, match=r"leaves the constraint manifold at phi = \[0\.3\].*max \|H"):
        cm.HybridPositionForceController(ellipse_robot(), off, KP, KV, KI, ellipse_task()[0],
                                         lam_d=ellipse_task()[1])
    good = ellipse_x_chart(X0, Y0)

    class WrongJacobian(cm.dynamics.chart.Chart):  # psi on the ellipse, J not its derivative
        n, m = good.n, good.m

        def psi(self, phi):
            return good.psi(phi)

        def jacobian(self, phi):
            return 2.0 * good.jacobian(phi) + np.array([[0.0], [0.1]])

        def jdot_phidot(self, phi, phidot):
            return good.jdot_phidot(phi, phidot)

    wrong = WrongJacobian()
    with pytest.raises(cm.ChartError, match="free-velocity subspace"):
        cm.RaibertCraigController(ellipse_robot(), wrong, KP, KV, KI, ellipse_task()[0],
                                  lam_d=ellipse_task()[1])
    assert cm.control.interface.check_chart_on_manifold(ellipse_robot(), good, ellipse_task()[0]) == 5
