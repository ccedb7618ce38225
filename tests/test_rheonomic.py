"""Rheonomic (moving) constraints, Remark 2: ``H(q, t) = 0``, ``A v + a = 0``, ``A qdd + b = 0``.

Layers: the symbolic builder's ``a`` and ``b`` against finite differences of ``H(q(t), t)`` and
``A(q(t), t) qdot(t) + a(q(t), t)`` along a polynomial path; a moving chart's ``qdot`` and ``qdd``
against finite differences of ``psi(phi(t), t)``; a closed form — a bead on a rod turning at
``omega`` slides out as ``r0 cosh(omega t)``; the unified controller on the turning ellipse keeps
eq. 22; and the guards of the paths that do not handle time.
"""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

import conmech as cm
from conmech.dynamics.symbolic import SymbolicSystem
from conmech.models.ellipse import ellipse_angle_chart, ellipse_robot
from conmech.scenario import builtin
from conmech.scenario.build import simulate_scenario

OMEGA = 0.5


def _path(q0, v0, a0, t0):
    return (lambda t: q0 + v0 * (t - t0) + 0.5 * a0 * (t - t0) ** 2), (lambda t: v0 + a0 * (t - t0))


def test_velocity_term_and_bias_against_finite_differences():
    sys_ = ellipse_robot(omega=OMEGA)
    assert sys_.is_rheonomic and sys_.time == 0.0
    rng = np.random.default_rng(0)
    h = 1e-5
    for _ in range(5):
        q0, v0, a0 = rng.normal(size=2), rng.normal(size=2), rng.normal(size=2)
        t0 = rng.uniform(0, 10)
        q, v = _path(q0, v0, a0, t0)
        st = sys_.at_time(t0)
        assert st.time == t0 and sys_.time == 0.0  # at_time is a copy; the model is unchanged
        dH = (sys_.at_time(t0 + h).constraint_residual(q(t0 + h))
              - sys_.at_time(t0 - h).constraint_residual(q(t0 - h))) / (2 * h)
        rate = st.constraint_jacobian(q0) @ v0 + st.constraint_velocity_bias(q0)
        assert np.allclose(dH, rate, rtol=1e-8, atol=1e-9)

        def g(t, q=q, v=v):
            s = sys_.at_time(t)
            return s.constraint_jacobian(q(t)) @ v(t) + s.constraint_velocity_bias(q(t))

        dg = (g(t0 + h) - g(t0 - h)) / (2 * h)
        assert np.allclose(dg, st.constraint_jacobian(q0) @ a0 + st.constraint_bias(q0, v0), rtol=1e-7, atol=1e-8)
    # a fixed ellipse is scleronomic: no time parameter, a = 0
    fixed = ellipse_robot()
    assert not fixed.is_rheonomic and fixed.at_time(3.0) is fixed
    assert np.all(fixed.constraint_velocity_bias(np.zeros(2)) == 0.0)


def test_moving_chart_against_finite_differences():
    chart = ellipse_angle_chart(omega=OMEGA)
    sys_ = ellipse_robot(omega=OMEGA)
    assert chart.is_rheonomic and chart.kernel_time_slot >= 0
    h = 1e-4
    for s0, sd, sdd, t0 in ((0.3, 0.7, -0.4, 0.9), (2.5, -1.1, 0.6, 4.2)):
        def q(t, s0=s0, sd=sd, sdd=sdd, t0=t0):
            return chart.at_time(t).psi(np.array([s0 + sd * (t - t0) + 0.5 * sdd * (t - t0) ** 2]))

        ct = chart.at_time(t0)
        phi, phidot = np.array([s0]), np.array([sd])
        qdot = (q(t0 + h) - q(t0 - h)) / (2 * h)
        qdd = (q(t0 + h) - 2 * q(t0) + q(t0 - h)) / h**2
        assert np.allclose(ct.velocity(phi, phidot), qdot, rtol=1e-7, atol=1e-8)
        assert np.allclose(ct.jacobian(phi) @ [sdd] + ct.jdot_phidot(phi, phidot), qdd, rtol=1e-5, atol=1e-6)
        cs = ct.evaluate(q(t0), ct.velocity(phi, phidot))  # the compiled evaluation
        assert np.allclose(cs.phi, phi, atol=1e-12) and np.allclose(cs.phidot, phidot, atol=1e-12)
        assert np.allclose(cs.jdot_phidot, ct.jdot_phidot(phi, phidot), atol=1e-12)
        # psi(phi, t) is on the moving manifold, and J spans ker A there
        st = sys_.at_time(t0)
        assert abs(st.constraint_residual(q(t0))[0]) <= 1e-14
        assert abs((st.constraint_jacobian(q(t0)) @ ct.jacobian(phi))[0, 0]) <= 1e-14


@pytest.mark.parametrize("compiled", [None, False])
def test_bead_on_a_turning_rod_slides_out_as_cosh(compiled):
    """A unit mass on a frictionless rod through the origin turning at omega, ``-sin(wt) x + cos(wt) y
    = 0``, released at r0 co-rotating: ``r(t) = r0 cosh(omega t)`` (no torque; the rod's force is
    the Coriolis force ``2 m omega rdot``)."""
    x, y, t, w = sp.symbols("x y t w", real=True)
    rod = SymbolicSystem([x, y], mass_matrix=sp.eye(2), holonomic=[-sp.sin(w * t) * x + sp.cos(w * t) * y],
                         params={w: 1.3}, time=t)
    r0 = 0.2
    res = cm.simulate(rod, None, np.array([r0, 0.0]), np.array([0.0, 1.3 * r0]), 2.0, control_period=1e-3,
                      compiled=compiled)
    r = np.linalg.norm(res.q, axis=1)
    assert np.abs(r - r0 * np.cosh(1.3 * res.t)).max() <= 1e-9 * r.max()
    ang = np.unwrap(np.arctan2(res.q[:, 1], res.q[:, 0]))
    assert np.abs(ang - 1.3 * res.t).max() <= 1e-12
    rdot = r0 * 1.3 * np.sinh(1.3 * res.t)
    assert np.allclose(np.abs(res.lam[:, 0]), 2 * 1.3 * rdot, rtol=1e-6, atol=1e-9)
    m = res.metrics()
    assert m["velocity_violation_max"] <= 1e-12
    assert "energy_drift_relative" not in m  # the turning rod does work on the bead
    assert rod.time == 0.0  # the plant wrote the time into its own parameters, not the model's


def test_unified_controller_on_the_turning_ellipse_keeps_eq22():
    sc = builtin("ellipse-rotating", ["duration=4.0"])
    res = simulate_scenario(sc)
    from conmech.examples.base import eq22_deviation

    _, rel = eq22_deviation(sc, res)
    m = res.metrics()
    assert rel <= 1e-2 and m["constraint_violation_max"] <= 1e-12 and m["velocity_violation_max"] <= 1e-12
    assert res.info["compiled"] or cm.backend() != "numba"
    # the compiled and per-call controllers, and the python plant path, are the same law
    from dataclasses import replace

    from conmech.control.hybrid import HybridPositionForceController
    from conmech.scenario.build import build

    b = build(builtin("ellipse-rotating", ["duration=0.5"]))
    c0 = b.controller
    assert c0.compiled_sample
    # a per-call controller on a fresh model and chart (their generated functions not built yet):
    # every sample's at_time copy must share them, not generate its own
    model, chart = ellipse_robot(omega=OMEGA), ellipse_angle_chart(omega=OMEGA)
    slow = HybridPositionForceController(model, chart, c0.Kp, c0.Kv, c0.KI, c0.reference, lam_d=b.lam_d,
                                         compiled=False)
    import time

    t0 = time.perf_counter()
    for i in range(40):
        slow.step(i * 1e-3, b.q0, b.v0, cm.Measurement(i * 1e-3, np.zeros(2)))
    assert time.perf_counter() - t0 < 5.0  # a sympy code generation per sample would take ~0.3 s each
    slow.reset()
    sc2 = builtin("ellipse-rotating", ["duration=0.5"])
    r1 = simulate_scenario(sc2, b)
    r2 = simulate_scenario(sc2, replace(b, controller=slow, simulate_kwargs={**b.simulate_kwargs, "compiled": False}))
    assert np.abs(r1.q - r2.q).max() <= 1e-12 and np.abs(r1.lam - r2.lam).max() <= 1e-10
    assert b.model.time == b.chart.time == b.plant.time == 0.0  # immutable: every run used copies


def test_paths_that_do_not_handle_time_refuse_a_moving_constraint():
    sys_, chart = ellipse_robot(omega=OMEGA), ellipse_angle_chart(omega=OMEGA)
    ref = np.array([1.0])
    for make in (lambda: cm.RaibertCraigController(sys_, chart, 3.0, 3.0, 1.0, ref, lam_d=[1.0]),
                 lambda: cm.ComputedTorqueController(sys_, chart, 3.0, 3.0, ref),
                 lambda: cm.OperationalSpaceController(sys_, chart, cm.control.LinearTask(np.eye(2)), 3.0, 3.0, 1.0,
                                                       ref, lam_d=[1.0]),
                 lambda: cm.MinimalNormTorqueController(sys_, chart, 3.0, 3.0, ref, actuated=[True, True]),
                 lambda: cm.LinearlyTransformedSystem(sys_, np.eye(2)),
                 lambda: cm.LinearlyTransformedChart(chart, np.eye(2))):
        with pytest.raises(ValueError, match="rheonomic|moving"):
            make()
    assert "t" not in sys_.parameters and sys_.parameters["omega"] == OMEGA
    with pytest.raises(KeyError, match="unknown parameters"):
        sys_.with_parameters(t=1.0)  # the time is at_time's, not a parameter
    q0 = chart.psi(ref)
    with pytest.raises(ValueError, match="integrator='rk4'"):
        cm.simulate(sys_, None, q0, chart.velocity(ref, [0.0]), 0.01, integrator="rk45")
    with pytest.raises(cm.InitialStateError, match=r"A\(q0\) v0 \+ a\(q0\)"):
        cm.simulate(sys_, None, q0, np.zeros(2), 0.01)  # at rest in the world: off the moving ellipse


#: A sway of the moving sphere's centre [m], [rad/s], [rad] (per world axis).
SWAY = {"sway_amplitude": [0.01, 0.0, 0.02], "sway_omega": [2.0, 0.0, 3.0], "sway_phase": [0.3, 0.0, 0.5]}


@pytest.mark.parametrize("sway", [False, True])
def test_ur5_flat_tool_on_a_moving_sphere(sway):
    """The UR5's flat tool on a sphere translating at 10 cm/s and turning at 0.5 rad/s
    (``MovingFlatToolOnSphere``, the eta chart of the moving sphere on its material points), and
    with its centre swaying too (1-2 cm at 2-3 rad/s: an accelerating centre): ``a``, ``b``, a
    constant eta carried with the surface, the chart's ``phidot``, ``qdot`` and ``qdd`` against
    finite differences, then eq. 22 in closed loop on conmech's plant."""
    pytest.importorskip("pinocchio")
    from conmech.examples.base import eq22_deviation
    from conmech.scenario.build import build

    sc = builtin("ur5-moving-sphere", ["duration=1.0"])
    if sway:  # (keys the shipped example does not use: a scenario of its own)
        from conmech.scenario import from_settings

        d = sc.to_dict()
        d.pop("example")
        d["constraints"][0].update(SWAY)
        sc = from_settings(d)
    b = build(sc)
    model, chart = b.model, b.chart
    assert model.is_rheonomic and chart.is_rheonomic and b.controller.compiled_sample
    rng = np.random.default_rng(0)
    q0, v0, a0 = b.q0, 0.1 * rng.normal(size=6), 0.1 * rng.normal(size=6)
    t0, h = 0.3, 1e-5
    q, v = _path(q0, v0, a0, t0)

    def g(t):
        s = model.at_time(t)
        return s.constraint_jacobian(q(t)) @ v(t) + s.constraint_velocity_bias(q(t))

    st = model.at_time(t0)
    dH = (model.at_time(t0 + h).constraint_residual(q(t0 + h)) - model.at_time(t0 - h).constraint_residual(q(t0 - h)))
    assert np.allclose(dH / (2 * h), st.constraint_jacobian(q0) @ v0 + st.constraint_velocity_bias(q0), atol=1e-9)
    assert np.allclose((g(t0 + h) - g(t0 - h)) / (2 * h), st.constraint_jacobian(q0) @ a0 + st.constraint_bias(q0, v0),
                       atol=1e-8)
    assert abs(st.constraint_velocity_bias(q0)[0]) > 1e-3  # the sphere's motion is in a
    # the chart: q(t) = psi(phi(t), t) (psi is an IK solve: second differences need a larger step)
    c0 = chart.at_time(t0)
    phi0 = c0.inverse(c0.psi(b.controller.reference(0.0).pos))
    pd, pdd = 0.05 * rng.normal(size=5), 0.05 * rng.normal(size=5)

    def qc(t):
        return chart.at_time(t).psi(phi0 + pd * (t - t0) + 0.5 * pdd * (t - t0) ** 2)

    # the sphere turns at chart.spin about the vertical through its centre: a constant eta is a material
    # point of the surface, carried along (the tool's contact point turned by spin t about c(t))
    assert chart.spin == 0.5
    c_at = [np.asarray(chart.at_time(t).contact.center) for t in (0.0, t0)]
    poses = [model.frame_placements(chart.at_time(t).psi(phi0)).oMf[model.model.getFrameId("tool0")].copy()
             for t in (0.0, t0)]
    tool = [X.translation for X in poses]
    a = chart.spin * t0
    Rz = np.array([[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0], [0.0, 0.0, 1.0]])
    assert np.abs(tool[1] - c_at[1] - Rz @ (tool[0] - c_at[0])).max() < 1e-9
    assert np.abs(poses[1].rotation - Rz @ poses[0].rotation).max() < 1e-9  # (psi turns with the surface)
    assert np.abs(tool[1] - c_at[1] - (tool[0] - c_at[0])).max() > 5e-3  # (it did turn: 0.15 rad, 9 mm)
    hc = 3e-3
    qdot = (qc(t0 + hc) - qc(t0 - hc)) / (2 * hc)
    qdd = (qc(t0 + hc) - 2 * qc(t0) + qc(t0 - hc)) / hc**2
    cs = c0.evaluate(qc(t0), c0.velocity(phi0, pd))
    assert np.abs(cs.phidot - pd).max() <= 1e-9
    assert np.abs(c0.velocity(phi0, pd) - qdot).max() <= 1e-6
    assert np.abs(cs.J @ pdd + cs.jdot_phidot - qdd).max() <= 2e-5
    assert np.abs(c0.jdot_phidot(phi0, pd) - cs.jdot_phidot).max() <= 1e-9  # the chart's own method agrees
    res = simulate_scenario(sc, b)
    assert b.controller.fallbacks == 0  # every sample in one compiled call, the sphere at the sample's time
    m = res.metrics()
    assert m["constraint_violation_max"] <= 1e-10 and m["velocity_violation_max"] <= 1e-9
    # the compiled sample (the sphere's centre at the sample's time in the kernel) is the per-call controller's
    import dataclasses

    from conmech.control.hybrid import HybridPositionForceController

    c = b.controller
    slow = HybridPositionForceController(model, chart, c.Kp, c.Kv, c.KI, c.reference, lam_d=b.lam_d, compiled=False)
    assert not slow.compiled_sample
    by_call = simulate_scenario(sc, dataclasses.replace(b, controller=slow, duration=0.3))
    n_03 = by_call.t.shape[0]
    assert np.abs(by_call.q - res.q[:n_03]).max() <= 1e-9
    assert np.abs(by_call.tau - res.tau[:n_03]).max() <= 1e-9 * np.abs(res.tau[:n_03]).max()
    assert eq22_deviation(sc, res)[1] <= 2e-2
    # the compiled tree (kind 15, the time in the packed parameters) is the per-call path on Pinocchio
    from conmech._jit.tree import tree_residual, tree_terms, tree_velocity_bias

    assert res.info["compiled"] and model.plant_model().time_slot >= 0
    p0 = model.at_time(0.0).tree_parameters()
    for t in (0.0, 0.7, 2.5):
        st = model.at_time(t)
        p = st.tree_parameters()
        qt, vt = q0 + 0.05 * rng.normal(size=6), rng.normal(size=6)
        ref = st.pinocchio_dynamics_terms(qt, vt)
        M, hh, A, bb, H, a = (np.empty((6, 6)), np.empty(6), np.empty((1, 6)), np.empty(1), np.empty(1),
                              np.empty(1))
        tree_terms(qt, vt, p, M, hh, A, bb)
        tree_residual(qt, p, H)
        tree_velocity_bias(qt, p, a)
        assert np.abs(A - ref.A).max() <= 1e-13 and abs(bb[0] - ref.b[0]) <= 1e-12 * max(1.0, abs(ref.b[0]))
        assert abs(H[0] - st.constraint_residual(qt)[0]) <= 1e-14
        assert abs(a[0] - st.constraint_velocity_bias(qt)[0]) <= 1e-15
        H0 = np.empty(1)
        tree_residual(qt, p0, H0)
        # the time in the packed parameters moves the sphere (by 7 and 25 cm: H changes by mm)
        assert abs(H[0] - H0[0]) > 1e-3 if t > 0.0 else H[0] == H0[0]
    from conmech.backends.frame_chart import FrameTaskChart, FrameVelocityBasis

    for make in (FrameTaskChart, FrameVelocityBasis):  # the rows of one time: refused
        with pytest.raises(ValueError, match="rheonomic"):
            make(model, ["tool0.x", "tool0.y", "tool0.z", "q3", "q4"])
    per_call = simulate_scenario(sc, b, compiled=False)
    assert not per_call.info["compiled"]
    assert np.abs(per_call.q - res.q).max() <= 1e-9 and np.abs(per_call.lam - res.lam).max() <= 1e-7
    from conmech.scenario import ScenarioError, from_settings

    d = sc.to_dict()
    d.pop("example", None)
    if sway:  # MuJoCo's driven sphere moves at a constant velocity: a sway is refused there, by name
        mj = dict(d, plant={"kind": "mujoco"})
        with pytest.raises(ScenarioError, match="sway_amplitude.*conmech's plant only"):
            build(from_settings(mj))
        still = dict(d, constraints=[{k: v for k, v in d["constraints"][0].items() if k != "sway_amplitude"}])
        with pytest.raises(ScenarioError, match="sway_omega acts only with a sway_amplitude"):
            build(from_settings(still))
    d["constraints"][0]["kind"] = "point-on-sphere"
    with pytest.raises(ScenarioError, match="flat-tool-on-sphere constraint of a robot"):
        build(from_settings(d))


def test_moving_sphere_on_mujoco():
    """MuJoCo's moving sphere is a driven body: the plant's state is the arm's 6 joints, the sphere
    travels at the scenario's velocity under the tool's push (its drift from c0 + u t below 1e-6 m
    after 1 s of pressing 2 N), and the gap's rate at the arm at rest is conmech's velocity term
    a = dH/dt of MovingFlatToolOnSphere. A spin about the vertical loads the frictionless contact
    only through MuJoCo's box-sphere normal (below 2 % of lambda_d)."""
    pytest.importorskip("pinocchio")
    pytest.importorskip("mujoco")
    from conmech.backends.mujoco import SphereObject
    from conmech.examples.ur5_sphere import moving_mujoco_scenario
    from conmech.scenario.build import build

    sc = builtin("ur5-moving-sphere").with_overrides(["duration=1.0"])
    mj_sc = moving_mujoco_scenario(sc)
    b = build(mj_sc)
    plant = b.plant.engine if hasattr(b.plant, "engine") else b.plant
    assert plant.n == 6 and plant.model.nv == 8
    plant.reset(b.q0, np.zeros(6))
    c = plant.contact()
    a = build(sc).model.at_time(0.0).constraint_velocity_bias(b.q0)
    u, c0 = mj_sc.array("constraints[0].velocity"), mj_sc.array("constraints[0].center")
    assert abs(a[0]) > 1e-3 and abs(c.residual_rate[0] - a[0]) < 1e-9
    res = simulate_scenario(mj_sc, b)
    body = plant.model.geom_bodyid[plant.model.geom("object").id]
    drift = plant.data.xpos[body] - (c0 + u * plant.data.time)
    assert np.abs(drift).max() < 1e-6 and res.metrics()["force_error_rms_last_half"] < 0.05
    still = moving_mujoco_scenario(sc, {"plant.sphere_spin": 0.0})
    r0 = simulate_scenario(still)
    assert 0.0 < np.abs(r0.lam - res.lam).max() < 0.02 * 2.0
    with pytest.raises(ValueError, match="velocity"):
        SphereObject(velocity=(0.0, np.nan, 0.0))
