"""The compiled (numba) kernels agree with the numpy/LAPACK reference paths."""

import numpy as np
import pytest

import conmech as cm
from conmech import _jit
from conmech.control import _fast
from conmech.examples import ellipse as ex
from conmech.examples.spherical_pendulum import initial_state
from conmech.models import spherical_pendulum
from conmech.models.rolling_disk import rolling_disk
from conmech.simulation import Baumgarte

pytestmark = pytest.mark.skipif(not _jit.enabled(), reason="numba not installed")


def test_model_terms_and_chart_agree(rng):
    sc = ex.hybrid_scenario(chart="s")
    for sys_ in (sc.plant, spherical_pendulum(), rolling_disk(k=2.0, c=0.3)):
        for _ in range(3):
            q, v = rng.normal(size=sys_.n), rng.normal(size=sys_.n)
            a, b = sys_.terms(q, v), sys_.terms_reference(q, v)
            for x, y in zip(a, b):
                assert np.allclose(x, y, rtol=1e-14, atol=1e-14)
            assert sys_.potential_energy(q) == pytest.approx(float(sys_._V(q, sys_._p)), rel=1e-14, abs=1e-14)
    q, _ = ex.start_state(0.3)
    v = sc.chart.jacobian(sc.chart.inverse(q)) @ np.array([0.7])
    a, b = sc.chart.evaluate(q, v), sc.chart.evaluate_reference(q, v)
    for x, y in zip(a, b):
        assert np.allclose(x, y, rtol=1e-14, atol=1e-14)


def test_chart_domain_errors_come_through_the_compiled_path():
    ch = ex.hybrid_scenario().chart  # x-chart, y > 0
    with pytest.raises(cm.ChartDomainError, match="inverse map"):
        ch.evaluate(np.array([0.5 - 2.0, -0.43 - 1.0]), np.zeros(2))


@pytest.mark.parametrize("stab", ["projection", "none", Baumgarte(alpha=20.0, beta=20.0)])
def test_compiled_plant_equals_reference_plant(stab):
    p = spherical_pendulum()
    q0, v0 = initial_state()
    a = cm.simulate(p, None, q0 * (1 + 1e-7), v0, 2.0, stabilization=stab, compiled=True)
    b = cm.simulate(p, None, q0 * (1 + 1e-7), v0, 2.0, stabilization=stab, compiled=False)
    assert np.max(np.abs(a.q - b.q)) < 1e-12 and np.max(np.abs(a.lam - b.lam)) < 1e-10
    assert np.max(np.abs(a.constraint_violation - b.constraint_violation)) < 1e-12


def test_closed_loop_compiled_vs_reference(monkeypatch):
    sc = ex.hybrid_scenario()
    fast = cm.simulate(sc.plant, sc.controller, sc.q0, sc.v0, 1.0)
    monkeypatch.setenv("CONMECH_JIT", "0")
    monkeypatch.setattr(_fast, "_K", False)
    sc2 = ex.hybrid_scenario()
    slow = cm.simulate(sc2.plant, sc2.controller, sc2.q0, sc2.v0, 1.0)
    assert sc2.plant.compiled_kernels() is None and sc2.chart._jit() is None
    assert np.max(np.abs(fast.q - slow.q)) < 1e-12
    assert np.max(np.abs(fast.tau - slow.tau)) < 1e-10
    assert np.max(np.abs(fast.signals["e"] - slow.signals["e"])) < 1e-12


def test_compiled_kernels_report_failures_like_the_reference():
    from conmech._jit import kernels as K

    M = np.diag([1.0, -1.0])
    A = np.array([[1.0, 0.0]])
    assert K.dynamics(M, np.zeros(2), A, np.zeros(1), np.zeros(2), np.empty(2), np.empty(1), 1e-8) == K.NOT_SPD
    A2 = np.array([[1.0, 0.0], [2.0, 0.0]])
    st = K.dynamics(np.eye(2), np.zeros(2), A2, np.zeros(2), np.zeros(2), np.empty(2), np.empty(2), 0.01)
    assert st == K.NOT_CERTIFIED
    with pytest.raises(cm.RankDeficientError):
        _fast.force_projection(np.eye(2), A2)  # falls back to the validating path
