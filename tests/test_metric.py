"""A metric W other than the inertia in the hybrid controllers (Remark 3).

The law with ``P_w`` of ``W`` (``tau_P = P_w (M J a + h1)``, ``tau_F = (I - P_w) h1 + A^T mu``)
applied to an exact model gives, at every state, ``phidd = a`` (eq. 22's position loop) and
``lam = -mu + y_W`` with ``y_W = (A W^-1 A^T)^-1 A W^-1 M J a``; the test computes the plant's
response with an independent numpy solve of eq. 4 and ``y_W`` from its definition.
"""

from __future__ import annotations

import numpy as np
import pytest

from conmech.control.hybrid import HybridPositionForceController, Metric
from conmech.control.interface import Measurement
from conmech.control.velocity_force import HybridVelocityForceController
from conmech.errors import NotSPDError, ShapeError
from conmech.examples.base import eq22_deviation
from conmech.scenario import builtin
from conmech.scenario.build import build, simulate_scenario


def _plant_response(tm, tau):
    """Eq. 4 by dense numpy solves: ``(qdd, lam)``."""
    M, h, A, b = tm.M, tm.C + tm.N, tm.A, tm.b
    MiAt = np.linalg.solve(M, A.T)
    lam = np.linalg.solve(A @ MiAt, -b + A @ np.linalg.solve(M, h - tau))
    return np.linalg.solve(M, tau - h + A.T @ lam), lam


def _y(W, tm, J, a):
    WiAt = np.linalg.solve(W, tm.A.T)
    return np.linalg.solve(tm.A @ WiAt, WiAt.T @ (tm.M @ (J @ a)))


def _metrics(tm, n, rng):
    X = rng.normal(size=(n, n))
    return {"model": ("model", tm.M), "identity": ("identity", np.eye(n)), "random SPD": (X @ X.T + n * np.eye(n),) * 2,
            "3M + A^T A": (3 * tm.M + tm.A.T @ tm.A,) * 2}


@pytest.fixture(scope="module", params=["ellipse", "ur5-sphere"])
def holonomic(request):
    b = build(builtin(request.param))
    rng = np.random.default_rng(3)
    cs = b.chart.evaluate(b.q0, np.zeros(b.model.n))
    v = cs.J @ (0.3 * rng.normal(size=b.chart.m))  # a tangent velocity
    return request.param, b, v, rng


@pytest.mark.parametrize("compiled", [True, False])
def test_position_loop_keeps_eq22_and_force_error_is_y_w(holonomic, compiled):
    name, b, v, rng = holonomic
    model, chart, c0 = b.model, b.chart, b.controller
    q, n = b.q0, model.n
    tm = model.terms(q, v)
    cs = chart.evaluate(q, v)
    lam_d = c0.force_reference(0.0, tm.A, c0.law)
    for label, (spec, W) in _metrics(tm, n, rng).items():
        c = HybridPositionForceController(model, chart, c0.Kp, c0.Kv, c0.KI, c0.reference, lam_d=lam_d, metric=spec,
                                          compiled=compiled)
        assert c.compiled_sample == compiled
        st = c.step(0.0, q, v, Measurement(0.0, np.zeros(n)))  # first sample: mu = -lam_d
        ref = c.reference(0.0)
        a = ref.acc - c.Kv @ st.edot - c.Kp @ st.e
        qdd, lam = _plant_response(tm, st.tau)
        phidd = np.linalg.lstsq(cs.J, qdd - cs.jdot_phidot, rcond=None)[0]
        scale = max(1.0, np.abs(a).max())
        assert np.abs(phidd - a).max() <= 1e-10 * scale, (name, label)
        y = _y(W, tm, cs.J, a)
        assert np.abs(lam - (lam_d + y)).max() <= 1e-10 * max(1.0, np.abs(st.tau).max()), (name, label)
        if label in ("model", "3M + A^T A"):  # W^-1 M ker A = ker A: no force coupling
            assert np.abs(y).max() <= 1e-12 * max(1.0, np.abs(st.tau).max())
        else:
            assert np.abs(y).max() > 1e-6, (name, label)  # the coupling is there and the check can see it


def test_projection_is_unchanged_by_a_plus_At_K_A():
    """``P_w`` of ``c M + A^T K A`` equals ``P_w`` of ``M`` (the same W-orthogonal complement of ker A)."""
    from conmech.control.laws import LawData

    rng = np.random.default_rng(0)
    n, k = 6, 2
    X = rng.normal(size=(n, n))
    M = X @ X.T + np.eye(n)
    A = rng.normal(size=(k, n))
    K = np.diag([2.0, 5.0])
    law = LawData(n, k)
    P1 = law.force_projection(M, A)
    P2 = law.force_projection(2.5 * M + A.T @ K @ A, A)
    P3 = law.force_projection(np.eye(n), A)
    assert np.abs(P1 - P2).max() <= 1e-12
    assert np.abs(P1 - P3).max() > 1e-3


@pytest.mark.slow
def test_frozen_metric_is_m_at_the_first_sample_until_reset():
    b = build(builtin("ur5-sphere"))
    model, chart, c0 = b.model, b.chart, b.controller
    q0 = b.q0
    lam_d = c0.force_reference(0.0, model.terms(q0, b.v0).A, c0.law)
    ref = c0.reference
    c = HybridPositionForceController(model, chart, c0.Kp, c0.Kv, c0.KI, ref, lam_d=lam_d, metric="frozen")
    cm_ = HybridPositionForceController(model, chart, c0.Kp, c0.Kv, c0.KI, ref, lam_d=lam_d,
                                        metric=model.terms(q0, b.v0).M)
    q1 = chart.psi(ref(1.0).pos)
    for ctl in (c, cm_):
        ctl.step(0.0, q0, b.v0, Measurement(0.0, np.zeros(model.n)))
    s1, s2 = (ctl.step(1e-3, q1, b.v0, Measurement(1e-3, np.zeros(model.n))) for ctl in (c, cm_))
    assert np.abs(s1.tau - s2.tau).max() <= 1e-10 * np.abs(s2.tau).max()
    c.reset()
    s3 = c.step(0.0, q1, b.v0, Measurement(0.0, np.zeros(model.n)))  # frozen anew at q1: the law of eq. 20
    s4 = c0.step(0.0, q1, b.v0, Measurement(0.0, np.zeros(model.n)))
    assert np.abs(s3.tau - s4.tau).max() <= 1e-10 * np.abs(s4.tau).max()


def test_velocity_force_controller_with_a_metric():
    """Eq. 21 with a random SPD ``W`` on the rolling sphere: ``udot = a`` and ``lam = lam_d + y_W``."""
    b = build(builtin("sphere-rolling"))
    model, basis, c0 = b.model, b.basis, b.controller
    q, n = b.q0, model.n
    rng = np.random.default_rng(5)
    v = basis.jacobian(q) @ rng.normal(size=basis.m)  # an admissible velocity
    X = rng.normal(size=(n, n))
    W = X @ X.T + n * np.eye(n)
    tm = model.terms(q, v)
    lam_d = c0.force_reference(0.0, tm.A, c0.law)
    for compiled in (True, False):
        c = HybridVelocityForceController(model, basis, c0.Kp, c0.KI, c0.reference, lam_d=lam_d, metric=W,
                                          compiled=compiled)
        assert c.compiled_sample == compiled
        st = c.step(0.0, q, v, Measurement(0.0, np.zeros(n)))
        J = basis.jacobian(q)
        u = basis.quasi_velocity(q, v, J)
        a = c.reference(0.0).vel - c.Kp @ (u - c.reference(0.0).pos)
        qdd, lam = _plant_response(tm, st.tau)
        udot = np.linalg.lstsq(J, qdd - basis.jdot_u(q, u), rcond=None)[0]
        assert np.abs(udot - a).max() <= 1e-9 * max(1.0, np.abs(a).max())
        y = _y(W, tm, J, a)
        assert np.abs(lam - (lam_d + y)).max() <= 1e-9 * max(1.0, np.abs(st.tau).max())
        assert np.abs(y).max() > 1e-8


def test_simulated_position_error_follows_eq22_for_the_identity_metric():
    """The ellipse (Example 2) with ``W = I``: eq. 22 holds as with ``W = M`` (1 ms zero-order hold),
    while the force error is larger by the coupling ``y_W``."""
    runs = {m: simulate_scenario(s) for m, s in
            ((m, builtin("ellipse", [f"controller.metric={m!r}", "duration=4.0"])) for m in ("model", "identity"))}
    for m, r in runs.items():
        _, rel = eq22_deviation(builtin("ellipse"), r)
        assert rel <= 1e-2, m
    fe = {m: float(np.sqrt(np.mean((r.lam - r.signals["lam_d"]) ** 2))) for m, r in runs.items()}
    assert fe["identity"] > 3 * fe["model"], fe


def test_metric_validation():
    with pytest.raises(ValueError, match="metric = 'euclid'"):
        Metric("euclid", 3)
    with pytest.raises(ShapeError, match="metric"):
        Metric(np.eye(2), 3)
    with pytest.raises(NotSPDError, match="metric"):
        Metric(-np.eye(3), 3)
    assert Metric(lambda q: np.eye(3), 3).compiled is False
    with pytest.raises(Exception, match="controller.metric is not used by controller.kind = 'raibert-craig'"):
        builtin("ellipse", ["controller.kind='raibert-craig'", "controller.metric='identity'"])


def test_force_error_is_the_w_normal_part_of_the_bias_error():
    """A model whose bias ``h`` is off by ``delta`` (gravity the plant does not have): on the plant,
    ``lam + mu = (A W^-1 A^T)^-1 A W^-1 (M J phidd - delta)`` at every state — the metric picks
    which component of the bias error reaches the force loop (W = M: its M-normal part, no motion
    coupling; W = I: its Euclidean-normal part, plus the motion's)."""
    from conmech.models import ellipse_robot, ellipse_x_chart

    plant, model, chart = ellipse_robot(), ellipse_robot(g=9.81), ellipse_x_chart()
    q = chart.psi(np.array([0.4]))
    v = chart.jacobian(np.array([0.4])) @ np.array([0.2])
    ref = np.array([0.3])
    for W in ("model", "identity", np.array([[3.0, 0.5], [0.5, 1.0]])):
        c = HybridPositionForceController(model, chart, 4.0, 4.0, 1.0, ref, lam_d=[1.5], metric=W)
        st = c.step(0.0, q, v, Measurement(0.0, np.zeros(2)))
        tp, tm = plant.terms(q, v), model.terms(q, v)
        qdd, lam = _plant_response(tp, st.tau)
        cs = chart.evaluate(q, v)
        phidd = np.linalg.lstsq(cs.J, qdd - cs.jdot_phidot, rcond=None)[0]
        delta = (tm.C + tm.N) - (tp.C + tp.N)
        assert np.abs(delta).max() > 1.0
        Wm = c.metric.at(q, tm.M, None)
        WiAt = np.linalg.solve(Wm, tp.A.T)
        pred = np.linalg.solve(tp.A @ WiAt, WiAt.T @ (tp.M @ cs.J @ phidd - delta))
        mu = -np.array([1.5])  # the first sample: no integral yet
        assert np.abs(lam + mu - pred).max() <= 1e-10 * max(1.0, np.abs(st.tau).max()), W


def test_gravity_blind_metric():
    """``W`` SPD, ``(I - P_w) N = 0`` for its ``P_w``, ``A W^-1 A^T = A M^-1 A^T``; and on the
    ellipse with gravity only in the model the force error drops to the motion's coupling."""
    from conmech.control.hybrid import gravity_blind_metric
    from conmech.control.laws import LawData

    rng = np.random.default_rng(2)
    for n, k in ((6, 1), (6, 2), (7, 3)):
        X = rng.normal(size=(n, n))
        M = X @ X.T + np.eye(n)
        A, N = rng.normal(size=(k, n)), rng.normal(size=n)
        W = gravity_blind_metric(M, N, A)
        assert np.linalg.eigvalsh(W).min() > 0
        Pw = LawData(n, k).force_projection(W, A)
        assert np.abs(N - Pw @ N).max() <= 1e-10 * np.abs(N).max()
        assert np.allclose(A @ np.linalg.solve(W, A.T), A @ np.linalg.solve(M, A.T), rtol=1e-10, atol=0)
        assert np.abs(gravity_blind_metric(M, np.zeros(n), A) - M).max() == 0.0
    import conmech as cm
    from conmech.models import ellipse_robot, ellipse_x_chart

    # The ellipse with gravity only in the model, K_I = 0, held at x_d = 0.4: once the servo has
    # settled (phidd = 0) the force error is -(A D)^-1 D^T delta — the M-normal part of the bias
    # error for W = M, zero for the gravity-blind W.
    plant, model, chart = ellipse_robot(), ellipse_robot(g=9.81), ellipse_x_chart()
    q0 = chart.psi(np.array([0.4]))
    errs = {}
    for W in ("model", "gravity"):
        c = HybridPositionForceController(model, chart, 25.0, 10.0, 0.0, np.array([0.4]), lam_d=[1.5], metric=W)
        assert c.compiled_sample == (W == "model")
        res = cm.simulate(plant, c, q0, np.zeros(2), 6.0)
        errs[W] = float(abs(res.lam[-1, 0] - 1.5))
        if W == "model":
            tp, tm = plant.terms(res.q[-1], np.zeros(2)), model.terms(res.q[-1], np.zeros(2))
            MiAt = np.linalg.solve(tp.M, tp.A.T)
            pred = np.linalg.solve(tp.A @ MiAt, MiAt.T @ (tm.N - tp.N))
            assert abs(errs[W] - abs(pred[0])) <= 1e-6 * abs(pred[0])
    assert errs["model"] > 1.0 and errs["gravity"] <= 1e-8, errs
