"""The compiled closed loop (one call per chunk of control periods) against the per-sample loop.

The per-sample loop of ``simulate`` calls the same kernels one by one from Python; a subclass of
the controller that overrides ``step`` keeps a run on it (the compiled loop would skip the
override). Both must give the same run, bit for bit, and the same errors.
"""

import numpy as np
import pytest

import conmech as cm
from conmech.control.reference import HarmonicReference, HarmonicSignal
from conmech.models import ellipse_robot, ellipse_x_chart
from conmech.scenario import builtin
from conmech.scenario.build import build
from conmech.simulation import ForceSensor


class PerSample(cm.HybridPositionForceController):
    """The same controller on the per-sample loop (its ``step`` overridden)."""

    def step(self, t, q, v, measurement):
        return super().step(t, q, v, measurement)


def _ellipse(cls, *, reference=None, lam_d=None, **kw):
    robot, chart = ellipse_robot(), ellipse_x_chart()
    ref = reference or HarmonicReference([0.3], [0.3], 0.8)
    lam_d = lam_d if lam_d is not None else HarmonicSignal([1.0], [0.5], 2.0)
    return robot, chart, cls(robot, chart, 3.0, 2 * np.sqrt(3), 1.0, ref, lam_d=lam_d, **kw)


def _same(a, b):
    for name in ("t", "q", "v", "tau", "lam", "force_measured", "constraint_violation", "velocity_violation",
                 "energy"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert set(a.signals) == set(b.signals)
    for name in a.signals:
        np.testing.assert_array_equal(a.signals[name], b.signals[name], err_msg=name)


@pytest.mark.parametrize("metric", ["model", "frozen", "identity"])
def test_compiled_loop_equals_per_sample_loop_with_a_noisy_filtered_delayed_sensor(metric):
    """Example 2 (the ellipse, eq. 20) for 1.5 s — more than five chunks, not a whole number of them —
    with sensor noise, bias, a low-pass filter and a delay: every logged array is identical."""
    sensor = ForceSensor(noise_std=0.05, bias=0.01, cutoff_hz=40.0, delay_steps=2, seed=7)
    runs = {}
    for cls in (cm.HybridPositionForceController, PerSample):
        robot, chart, ctrl = _ellipse(cls, metric=metric)
        runs[cls] = cm.simulate(robot, ctrl, chart.psi(np.array([0.5])), np.zeros(2), 1.5, sensor=sensor)
    fast, slow = runs[cm.HybridPositionForceController], runs[PerSample]
    assert fast.info["compiled_loop"] and fast.info["timing"]["compiled_loop_s"] > 0
    assert not slow.info["compiled_loop"] and "overrides step" in slow.info["compiled_loop_path"]
    _same(fast, slow)
    # and the run is eq. 22 (not two equal wrong runs): on the exact model the sensor's noise reaches only
    # the force part, and e(t) = (e0 + (edot0 + w e0) t) exp(-w t) with w = sqrt(Kp), critically damped
    # (e0 = 0.5 - 0.3, edot0 = -0.3 * 0.8) for every metric W (Remark 3); within the zero-order hold's O(T)
    w, e0, ed0, t = np.sqrt(3.0), 0.2, -0.24, fast.t
    np.testing.assert_allclose(fast.signals["e"][:, 0], (e0 + (ed0 + w * e0) * t) * np.exp(-w * t), atol=2e-4)


def test_compiled_loop_on_a_moving_constraint_equals_per_sample_loop():
    """Remark 2: the ellipse turning at 0.5 rad/s; the loop writes each sample's time into the model's
    and the chart's parameters as the per-sample controller does."""
    b = build(builtin("ellipse-rotating", ["duration=0.6"]))
    assert b.controller.rheonomic
    slow_ctrl = PerSample(b.model, b.chart, b.controller.Kp, b.controller.Kv, b.controller.KI, b.reference,
                          lam_d=b.lam_d)
    fast = cm.simulate(b.plant, b.controller, b.q0, b.v0, 0.6, **b.simulate_kwargs)
    slow = cm.simulate(b.plant, slow_ctrl, b.q0, b.v0, 0.6, **b.simulate_kwargs)
    assert fast.info["compiled_loop"] and fast.info["rheonomic"]
    _same(fast, slow)


def test_a_sample_the_loop_cannot_run_goes_to_the_per_sample_path():
    """The x chart of the ellipse ends at |x| = 0.6 (its singular point is x = 1): a reference that
    drives x past the chart's domain makes the controller's compiled sample report it; the loop returns
    to Python for that sample, whose per-call path raises the chart's error — the same error, at the
    same time, as the per-sample loop."""
    far = HarmonicReference([0.5], [0.6], 3.0)
    errors = []
    for cls in (cm.HybridPositionForceController, PerSample):
        robot, chart, ctrl = _ellipse(cls, reference=far)
        with pytest.raises(Exception) as info:
            cm.simulate(robot, ctrl, chart.psi(np.array([0.5])), np.zeros(2), 3.0)
        errors.append((type(info.value), str(info.value), getattr(info.value, "__notes__", None)))
    assert errors[0] == errors[1]
    assert errors[0][2] and errors[0][2][0].startswith("at t = ")


def test_compiled_loop_equals_per_sample_loop_from_a_later_start_time():
    """``t0 = 0.37 s``: the loop runs at the sample times the references were evaluated at."""
    runs = []
    for cls in (cm.HybridPositionForceController, PerSample):
        robot, chart, ctrl = _ellipse(cls)
        runs.append(cm.simulate(robot, ctrl, chart.psi(np.array([0.5])), np.zeros(2), 0.6, t0=0.37))
    assert runs[0].info["compiled_loop"]
    _same(*runs)


@pytest.mark.parametrize("bad", ["raises", "nan"])
def test_a_failing_force_reference_gives_the_per_sample_error(bad):
    """``lam_d(t)`` raising (or turning NaN, a non-finite torque) from t = 0.2 s: the loop runs up to
    that sample and the per-sample path raises the same error, with the same time; the controller's
    force integral is where the per-sample run left it."""

    def lam_d(t):
        if t > 0.2:
            if bad == "raises":
                raise ValueError("lam_d undefined here")
            return np.array([np.nan])
        return np.array([1.0 + 0.5 * np.sin(2 * t)])

    out = []
    for cls in (cm.HybridPositionForceController, PerSample):
        robot, chart, ctrl = _ellipse(cls, lam_d=lam_d)
        with pytest.raises(Exception) as info:
            cm.simulate(robot, ctrl, chart.psi(np.array([0.5])), np.zeros(2), 1.0)
        out.append((type(info.value), str(info.value), getattr(info.value, "__notes__", None),
                    repr(ctrl.integral.tolist())))
    assert out[0] == out[1]
    assert "0.201" in (out[0][2][0] if bad == "raises" else out[0][1])


def test_the_loop_keeps_the_controller_state_for_a_later_per_sample_call():
    """After a run on the compiled loop the controller's force integral and last sample time are its
    own (the simulator's last sample runs the per-call path, which reads them)."""
    robot, chart, fast = _ellipse(cm.HybridPositionForceController)
    _, _, slow = _ellipse(PerSample)
    q0 = chart.psi(np.array([0.5]))
    a = cm.simulate(robot, fast, q0, np.zeros(2), 0.7)
    b = cm.simulate(robot, slow, q0, np.zeros(2), 0.7)
    np.testing.assert_array_equal(fast.integral, slow.integral)
    np.testing.assert_array_equal(a.signals["lam_int"][-1], fast.integral)
    assert fast.fallbacks == slow.fallbacks == 0
    _same(a, b)


def test_sensor_kernel_matches_the_sensor_model():
    """``sense_into`` against the sensor model written out with numpy: bias, noise, first-order
    low-pass discretized at the period, a pure delay of d periods (the first value held)."""
    from collections import deque

    cfg = ForceSensor(noise_std=[0.1, 0.2], bias=0.3, cutoff_hz=30.0, delay_steps=2, seed=4)
    run = cfg.start(2, 1e-3)
    rng, state, buf = np.random.default_rng(4), None, deque(maxlen=3)
    a = 1 - np.exp(-2 * np.pi * 30.0 * 1e-3)
    for i in range(8):
        f = np.array([1.0 + i, -0.5 * i])
        y = f + 0.3 + np.array([0.1, 0.2]) * rng.standard_normal(2)
        state = y if state is None else state + a * (y - state)
        buf.append(state)
        np.testing.assert_allclose(run(i * 1e-3, f, np.zeros(1)).force, buf[0], rtol=0, atol=1e-14)


def test_harmonic_reference_and_signal_batch_equal_their_calls():
    ref = HarmonicReference([0.1, -0.2], [0.3, 0.05], [0.8, 2.0], [0.0, 0.4], [0.01, 0.0])
    times = np.linspace(0.0, 3.0, 17)
    P, V, A = ref.samples(times)
    for r, t in enumerate(times):
        s = ref(t)
        np.testing.assert_array_equal(P[r], s.pos)
        np.testing.assert_array_equal(V[r], s.vel)
        np.testing.assert_array_equal(A[r], s.acc)
    # the closed forms
    np.testing.assert_allclose(P[:, 1], -0.2 + 0.05 * np.sin(2.0 * times + 0.4), atol=1e-15)
    np.testing.assert_allclose(A[:, 0], -0.3 * 0.64 * np.sin(0.8 * times), atol=1e-15)
    sig = HarmonicSignal([1.0], [0.5], 2.0)
    np.testing.assert_array_equal(sig.samples(times)[:, 0], [sig(t)[0] for t in times])


class PerSampleVelocity(cm.HybridVelocityForceController):
    """The velocity/force controller on the per-sample loop."""

    def step(self, t, q, v, measurement):
        return super().step(t, q, v, measurement)


def test_velocity_force_loop_equals_per_sample_loop_on_the_rolling_sphere():
    """Example 4 (eq. 21): the finger rolling on the sphere, nonholonomic; identical runs, and the
    quasi-velocity error decays as ``e_u' = -K_p e_u`` says."""
    b = build(builtin("sphere-rolling", ["duration=0.8"]))
    c = b.controller
    slow_ctrl = PerSampleVelocity(b.model, b.basis, c.Kp, c.KI, b.reference, lam_d=b.lam_d)
    fast = cm.simulate(b.plant, c, b.q0, b.v0, 0.8, **b.simulate_kwargs)
    slow = cm.simulate(b.plant, slow_ctrl, b.q0, b.v0, 0.8, **b.simulate_kwargs)
    assert fast.info["compiled_loop"] and not slow.info["compiled_loop"]
    _same(fast, slow)
    # e_u' = -K_p e_u (K_p = 5 I): within the zero-order hold's lag on the moving u_d(t), 4 % of e_u(0)
    e = fast.signals["e_u"]
    assert np.abs(e[0]).max() > 4e-3
    np.testing.assert_allclose(e, e[0] * np.exp(-5.0 * fast.t)[:, None], atol=3e-4)


class PerSampleMinNorm(cm.MinimalNormTorqueController):
    """The minimal-norm controller on the per-sample loop."""

    def __call__(self, t, q, v, measurement=None):
        return super().__call__(t, q, v, measurement)


def test_minimal_norm_loop_equals_per_sample_loop_on_the_five_bar():
    """Eqs. 36-38 on the redundantly actuated five-bar: identical runs (the actuator-singularity
    ratio's minimum too), and the end point follows eq. 22 (its error decays)."""
    b = build(builtin("five-bar", ["duration=0.6"]))
    c = b.controller
    slow_ctrl = PerSampleMinNorm(b.model, b.chart, c.Kp, c.Kv, b.reference, actuated=c.actuated, method=c.method)
    fast = cm.simulate(b.plant, c, b.q0, b.v0, 0.6, **b.simulate_kwargs)
    slow = cm.simulate(b.plant, slow_ctrl, b.q0, b.v0, 0.6, **b.simulate_kwargs)
    assert fast.info["compiled_loop"] and not slow.info["compiled_loop"]
    _same(fast, slow)
    assert c.min_sigma_ratio == slow_ctrl.min_sigma_ratio < 1.0
    e = np.linalg.norm(fast.signals["e"], axis=1)
    assert e[-1] < 0.5 * e[0]


def test_a_passive_run_on_the_loop_equals_a_zero_torque_controller_per_sample():
    """No controller: the loop's passive sample; against a Python zero-torque controller (per
    sample), with a noisy sensor and a later start — the state, the multipliers, the measurements and
    the energy log (the model's potential in one compiled call) agree bit for bit."""
    from conmech.models import spherical_pendulum

    pend = spherical_pendulum()
    q0, v0 = [0.5, 0.0, -np.sqrt(0.75)], [0.0, 0.8, 0.0]
    sensor = ForceSensor(noise_std=0.1, cutoff_hz=50.0, delay_steps=1, seed=3)
    a = cm.simulate(pend, None, q0, v0, 0.7, sensor=sensor, t0=0.2)
    b = cm.simulate(pend, lambda t, q, v, m: np.zeros(3), q0, v0, 0.7, sensor=sensor, t0=0.2)
    assert a.info["compiled_loop"] and not b.info["compiled_loop"]
    _same(a, b)
    assert abs(a.energy[-1] - a.energy[0]) < 1e-9


def test_chunk_inputs_that_fail_only_in_a_chunk_stop_the_loop_not_the_run():
    """A reference whose batch ``samples`` fails while its per-time call works: the run is the
    per-sample one from that sample on, says why in ``info``, and equals the per-sample loop."""

    class OnlyPerCall(HarmonicReference):
        def samples(self, times):
            if np.shape(times)[0] > 1 and times[0] > 0.3:
                raise RuntimeError("no batch here")
            return super().samples(times)

    ref = OnlyPerCall([0.3], [0.3], 0.8)
    runs = []
    for cls in (cm.HybridPositionForceController, PerSample):
        robot, chart, ctrl = _ellipse(cls, reference=ref)
        runs.append(cm.simulate(robot, ctrl, chart.psi(np.array([0.5])), np.zeros(2), 1.0))
    _same(*runs)
    assert not runs[0].info["compiled_loop"] and runs[0].info["compiled_loop_path"].startswith("stopped at t = ")
    assert runs[0].info["timing"]["compiled_loop_s"] > 0
