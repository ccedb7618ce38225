"""Simulator: stabilization, integrators, sensor model, determinism, errors, export."""

import csv

import numpy as np
import pytest
import sympy as sp

import conmech as cm
from conmech.examples.spherical_pendulum import initial_state
from conmech.models import spherical_pendulum
from conmech.simulation import Baumgarte, ForceSensor, Projection


@pytest.fixture(scope="module")
def pendulum():
    return spherical_pendulum(1.0, 1.0, 9.81)


@pytest.fixture(scope="module")
def long_runs(pendulum):
    q0, v0 = initial_state()
    return {st: cm.simulate(pendulum, None, q0, v0, 100.0, control_period=1e-3, stabilization=st)
            for st in ("projection", "none")}


@pytest.mark.slow
def test_projection_keeps_constraint_and_energy_over_100s(long_runs):
    r = long_runs["projection"]
    m = r.metrics()
    # guards: the pendulum really moved and the energy is far from zero
    assert np.ptp(r.q[:, 2]) > 0.05 and np.ptp(r.q[:, 1]) > 0.5
    assert abs(m["energy_initial"]) > 1.0
    assert r.t[-1] == pytest.approx(100.0) and r.t.shape == (100001,)
    assert m["constraint_violation_max"] <= 1e-12
    assert m["velocity_violation_max"] <= 1e-12
    assert m["energy_drift_relative"] <= 1e-9


@pytest.mark.slow
def test_without_stabilization_the_drift_is_real(long_runs):
    r_none, r_proj = long_runs["none"], long_runs["projection"]
    drift = r_none.metrics()["constraint_violation_max"]
    assert drift > 1e-10
    assert drift > 100 * r_proj.metrics()["constraint_violation_max"]
    # the drift grows with time
    assert r_none.constraint_violation[-1] > 10 * r_none.constraint_violation[10000]


def test_baumgarte_gains_checked_against_step(pendulum):
    q0, v0 = initial_state()
    with pytest.raises(cm.StabilizationError, match=r"unstable with RK4 at step h=0.001"):
        cm.simulate(pendulum, None, q0, v0, 0.1, stabilization=Baumgarte(alpha=5000.0, beta=5000.0))
    r = cm.simulate(pendulum, None, q0 * (1 + 1e-6), v0, 5.0, stabilization=Baumgarte(alpha=20.0, beta=20.0),
                    initial_tol=np.inf)  # start off the constraint on purpose
    # the initial violation 1e-6 decays
    assert r.constraint_violation[0] > 5e-7 and r.constraint_violation[-1] < 1e-10


def test_projection_fixes_initial_violation_and_reports_non_convergence(pendulum):
    q0, v0 = initial_state()
    r = cm.simulate(pendulum, None, q0 * 1.01, v0, 0.01, initial_tol=np.inf)
    assert r.constraint_violation[-1] < 1e-13
    with pytest.raises(cm.StabilizationError, match="did not converge"):
        Projection(max_iter=1).correct(pendulum, q0 * 3.0, v0)


def test_adaptive_integrator_agrees_with_rk4(pendulum):
    q0, v0 = initial_state()
    a = cm.simulate(pendulum, None, q0, v0, 1.0, integrator="dop853")
    b = cm.simulate(pendulum, None, q0, v0, 1.0, integrator="rk4", substeps=2)
    assert np.max(np.abs(a.q - b.q)) < 1e-9
    with pytest.raises(ValueError, match="unknown integrator"):
        cm.simulate(pendulum, None, q0, v0, 1.0, integrator="euler")


class _PD:
    """A simple controller with signals, for simulator tests."""

    def __init__(self):
        self.calls = 0

    def reset(self):
        self.calls = 0

    def __call__(self, t, q, v, meas):
        self.calls += 1
        self.last_force = meas.force
        return np.array([0.5 * np.sin(3 * t), 0.0, 0.0]) - 0.1 * v

    def signals(self):
        return {"f": self.last_force, "calls": np.array(self.calls)}


def test_determinism_bitwise(pendulum):
    q0, v0 = initial_state()
    sensor = ForceSensor(noise_std=0.1, bias=0.01, cutoff_hz=50.0, delay_steps=2, seed=3)
    runs = [cm.simulate(pendulum, _PD(), q0, v0, 0.5, sensor=sensor) for _ in range(2)]
    for name in ("q", "v", "tau", "lam", "force_measured"):
        assert np.array_equal(getattr(runs[0], name), getattr(runs[1], name))
    assert np.array_equal(runs[0].signals["f"], runs[1].signals["f"])
    other = cm.simulate(pendulum, _PD(), q0, v0, 0.5, sensor=ForceSensor(noise_std=0.1, bias=0.01, cutoff_hz=50.0,
                                                                          delay_steps=2, seed=4))
    assert not np.array_equal(other.force_measured, runs[0].force_measured)


def test_sensor_model_bias_delay_and_filter(pendulum):
    q0, v0 = initial_state()
    ideal = cm.simulate(pendulum, _PD(), q0, v0, 0.2)
    true_f = np.einsum("ij,ik->ik", ideal.lam, ideal.q)  # A^T lam with A = q^T
    # the ideal sensor sees the force under the previous torque; compare bias and delay to it
    biased = cm.simulate(pendulum, _PD(), q0, v0, 0.2, sensor=ForceSensor(bias=0.25))
    assert np.allclose(biased.force_measured - ideal.force_measured, 0.25, atol=1e-12)
    delayed = cm.simulate(pendulum, _PD(), q0, v0, 0.2, sensor=ForceSensor(delay_steps=3))
    assert np.allclose(delayed.force_measured[3:], ideal.force_measured[:-3], atol=1e-12)
    filt = cm.simulate(pendulum, _PD(), q0, v0, 0.2, sensor=ForceSensor(cutoff_hz=5.0))
    alpha = 1 - np.exp(-2 * np.pi * 5.0 * 1e-3)
    y = ideal.force_measured[0].copy()
    for k in range(1, ideal.t.shape[0]):
        y = y + alpha * (ideal.force_measured[k] - y)
        assert np.allclose(filt.force_measured[k], y, atol=1e-12)
    assert np.max(np.abs(filt.force_measured - ideal.force_measured)) > 1e-3
    assert np.max(np.abs(ideal.force_measured[1:] - true_f[:-1])) < 0.5  # one-period-old torque
    with pytest.raises(ValueError, match="noise_std"):
        ForceSensor(noise_std=-1)


def test_non_finite_state_names_time_and_coordinate(pendulum):
    q0, v0 = initial_state()
    with pytest.raises(cm.SimulationError, match=r"controller returned non-finite tau\[1\]") as ei:
        cm.simulate(pendulum, lambda t, q, v, m: np.array([0.0, np.nan if t > 0.0025 else 0.0, 0.0]), q0, v0, 0.01)
    assert ei.value.coordinate == "tau[1]" and ei.value.time == pytest.approx(0.003)
    with pytest.raises(cm.SimulationError, match=r"non-finite (state|model term) .*t = ") as ei:
        cm.simulate(pendulum, lambda t, q, v, m: np.array([1e305, 0.0, 0.0]), q0, v0, 0.01,
                    stabilization="none")
    assert ei.value.coordinate  # names the diverged signal, e.g. "b[0]" or "v[0]"
    x, xd = sp.symbols("x x_dot")
    light = cm.SymbolicSystem([x], [xd], kinetic=1e-10 * xd**2 / 2)  # unconstrained, tiny mass
    with pytest.raises(cm.SimulationError, match=r"non-finite state at t = 0.001 s: [qv]\[0\] = inf") as ei:
        cm.simulate(light, lambda t, q, v, m: np.array([1e300]), [0.0], [0.0], 0.01)
    assert ei.value.coordinate in ("q[0]", "v[0]") and ei.value.time == pytest.approx(1e-3)
    with pytest.raises(cm.ShapeError, match=r"controller returned tau of shape \(2,\)"):
        cm.simulate(pendulum, lambda t, q, v, m: np.zeros(2), q0, v0, 0.01)
    with pytest.raises(cm.ShapeError):
        cm.simulate(pendulum, None, q0[:2], v0, 0.01)


def test_export_csv_npz_and_metrics(pendulum, tmp_path):
    q0, v0 = initial_state()
    r = cm.simulate(pendulum, _PD(), q0, v0, 0.05)
    path = r.to_csv(tmp_path / "ts.csv")
    with path.open() as fh:
        rows = list(csv.reader(fh))
    header = rows[0]
    assert header[:4] == ["t", "q0", "q1", "q2"] and "lam0" in header and "f0" in header and "h_viol" in header
    data = np.array(rows[1:], dtype=float)
    assert data.shape == (51, len(header))
    assert np.array_equal(data[:, header.index("q1")], r.q[:, 1])  # full precision round trip
    z = np.load(r.to_npz(tmp_path / "ts.npz"))
    assert np.array_equal(z["lam"], r.lam) and "signal_f" in z
    m = r.metrics()
    assert m["steps"] == 50 and m["control_period"] == 1e-3 and "energy_drift_relative" not in m


def test_an_inconsistent_initial_state_is_refused_or_projected_and_reported(pendulum):
    """simulate() never projects an initial state silently: off the constraints it raises with the
    residuals, or with project_initial=True it projects and reports the change."""
    q0, v0 = initial_state()
    with pytest.raises(cm.InitialStateError, match=r"max \|H\(q0\)\| = .* project_initial=True"):
        cm.simulate(pendulum, None, q0 * 1.01, v0, 0.01)
    with pytest.raises(cm.InitialStateError, match=r"max \|A\(q0\) v0\|"):
        cm.simulate(pendulum, None, q0, v0 + 0.3 * q0 / np.linalg.norm(q0), 0.01)
    r = cm.simulate(pendulum, None, q0 * 1.01, v0, 0.01, project_initial=True)
    rep = r.info["initial_projection"]
    assert rep["residual_before"] > 1e-3 and rep["q_change_max"] > 1e-3
    assert r.constraint_violation[0] < 1e-12
    assert "initial_projection" not in cm.simulate(pendulum, None, q0, v0, 0.01).info


def test_saved_results_load_back_npz_exactly_and_csv_by_columns(tmp_path):
    from conmech.examples import ellipse as ex
    from conmech.simulation import SimulationResult

    sc = ex.hybrid_scenario()
    res = cm.simulate(sc.plant, sc.controller, sc.q0, sc.v0, 0.2)
    back = SimulationResult.load(res.to_npz(tmp_path / "r.npz"))
    for name in ("t", "q", "v", "tau", "lam", "force_measured", "constraint_violation", "velocity_violation"):
        assert np.array_equal(getattr(back, name), getattr(res, name)), name
    assert set(back.signals) == set(res.signals)
    assert all(np.array_equal(back.signals[k], res.signals[k]) for k in res.signals)
    assert back.info["control_period"] == res.info["control_period"] and back.metrics() == res.metrics()
    csv_back = SimulationResult.load(res.to_csv(tmp_path / "r.csv"))
    assert np.array_equal(csv_back.q, res.q) and np.array_equal(csv_back.lam, res.lam)  # repr: full precision
    assert np.array_equal(csv_back.signals["lam_d"], res.signals["lam_d"].reshape(len(res.t), -1))
    assert csv_back.info == {}
    with pytest.raises(ValueError, match=".csv or a .npz"):
        SimulationResult.load(tmp_path / "r.txt")
    (tmp_path / "bad.csv").write_text("a,b\n1,2\n")
    with pytest.raises(ValueError, match="no column 't'"):
        SimulationResult.load(tmp_path / "bad.csv")
    d = res.decimate(7)
    assert np.array_equal(d.t, res.t[np.r_[0:len(res.t):7, len(res.t) - 1]]) and d.signals["e"].shape[0] == len(d.t)
    with pytest.raises(ValueError, match="positive integer"):
        res.decimate(0)


def test_csv_signals_come_back_exactly_with_their_shapes(tmp_path):
    """Names ending in digits and (N, a, b) signals: exact with signal_shapes() (what `conmech run`
    stores in metrics.json); the documented heuristic without."""
    from conmech.simulation import SimulationResult

    N = 5
    z = np.zeros
    r = SimulationResult(t=np.arange(N) * 1.0, q=z((N, 2)), v=z((N, 2)), tau=z((N, 2)), lam=z((N, 1)),
                         force_measured=z((N, 2)), constraint_violation=z(N), velocity_violation=z(N), energy=None,
                         signals={"e2": np.arange(N) * 1.0, "x1": np.ones((N, 2)), "x": np.full((N, 1), 3.0),
                                  "P": np.arange(N * 6.0).reshape(N, 2, 3)})
    path = r.to_csv(tmp_path / "r.csv")
    back = SimulationResult.load(path, r.signal_shapes())
    assert set(back.signals) == set(r.signals)
    assert all(np.array_equal(back.signals[k], r.signals[k]) for k in r.signals)
    guessed = SimulationResult.load(path)
    assert "e" in guessed.signals and "e2" not in guessed.signals  # the documented misreading
    with pytest.raises(ValueError, match="has no columns"):
        SimulationResult.load(path, {"y": [2]})
