"""Khatib's operational-space controller (the baseline of :mod:`conmech.control.operational_space`).

Layers: its torque against the textbook formula written out here for the Cartesian robot on the
ellipse (``J_x = I``, ``Lambda = M``); the closed loop at single states against an independent
numpy solve of eq. 4 — the force error is the task-space curvature term
``-(A M^-1 A^T)^-1 (b - A_x Jdot_x v)`` and the motion directions get ``Omega xdd*``; the
dynamically consistent null space leaves the task acceleration unchanged; invariance under joint
coordinate changes (``ellipse-compare``).
"""

from __future__ import annotations

import numpy as np
import pytest

from conmech.control.interface import Measurement
from conmech.control.operational_space import LinearTask, OperationalSpaceController, task_space_inertia
from conmech.errors import ChartDomainError
from conmech.scenario import builtin
from conmech.scenario.build import build


def _plant(tm, tau):
    M, h, A, b = tm.M, tm.C + tm.N, tm.A, tm.b
    MiAt = np.linalg.solve(M, A.T)
    lam = np.linalg.solve(A @ MiAt, -b + A @ np.linalg.solve(M, h - tau))
    return np.linalg.solve(M, tau - h + A.T @ lam), lam


def _ellipse():
    sc = builtin("ellipse", ["controller.kind='operational-space'"])
    return sc, build(sc)


def test_torque_is_the_textbook_formula_on_the_cartesian_robot():
    sc, b = _ellipse()
    c, model, chart = b.controller, b.model, b.chart
    assert isinstance(c, OperationalSpaceController)
    q = chart.psi(np.array([0.35]))
    v = chart.jacobian(np.array([0.35])) @ np.array([0.4])
    tau = c(0.0, q, v, Measurement(0.0, np.zeros(2)))
    # by hand: x = q (+ offset), J = I, Lambda = M, Omega = I - n n^T, F = M Omega xdd* + h + A^T mu_f
    tm = model.terms(q, v)
    ref = c.reference(0.0)
    qd = chart.psi(ref.pos)
    Jc = chart.jacobian(ref.pos)
    vd, ad = Jc @ ref.vel, Jc @ ref.acc + chart.jdot_phidot(ref.pos, ref.vel)
    xdd_cmd = ad - c.Kv @ (v - vd) - c.Kp @ (q - qd)
    n = tm.A[0] / np.linalg.norm(tm.A[0])
    Omega = np.eye(2) - np.outer(n, n)
    lam_d = c.force_reference(0.0, tm.A, c.law)
    expected = tm.M @ Omega @ xdd_cmd + tm.C + tm.N + tm.A.T @ (-lam_d)
    assert np.abs(tau - expected).max() <= 1e-12 * max(1.0, np.abs(expected).max())


@pytest.mark.parametrize("name", ["ellipse", "ur5-sphere"])
def test_closed_loop_force_error_is_the_task_curvature_term(name):
    """On the exact model: ``lam + mu_f = -(A M^-1 A^T)^-1 (b - A_x Jdot_x v)`` and the motion
    directions get ``Omega xdd = Omega xdd* - Omega Lambda^-1 A_x^T (A M^-1 A^T)^-1 (b - A_x Jdot_x v)``."""
    sc = builtin(name, ["controller.kind='operational-space'"])
    b = build(sc)
    c, model, chart = b.controller, b.model, b.chart
    rng = np.random.default_rng(4)
    phi = c.reference(0.0).pos + 0.01 * rng.normal(size=chart.m)
    q = chart.psi(phi)
    v = chart.jacobian(phi) @ (0.3 * rng.normal(size=chart.m))
    tau = c(0.0, q, v, Measurement(0.0, np.zeros(model.n)))
    tm = model.terms(q, v)
    qdd, lam = _plant(tm, tau)
    ts = c.task.evaluate(q, v, c.task.create_data())
    J = ts.J
    Ax = np.linalg.lstsq(J.T, tm.A.T, rcond=None)[0].T
    S = tm.A @ np.linalg.solve(tm.M, tm.A.T)
    bx = tm.b - Ax @ ts.jdot_v
    lam_d = c.force_reference(0.0, tm.A, c.law)
    mu_f = -lam_d  # first sample, K_F = 0
    pred = -np.linalg.solve(S, bx)
    assert np.abs(lam + mu_f - pred).max() <= 1e-9 * max(1.0, np.abs(lam).max()), (lam + mu_f, pred)
    assert np.abs(pred).max() > 1e-6  # the curvature term is there (the unified law cancels it)
    # the motion directions: xdd - Lambda^-1 A_x^T (lam + mu_f) = Omega xdd*, with xdd* rebuilt here
    xdd = J @ qdd + ts.jdot_v
    ref = c.reference(0.0)
    qd, Jc = chart.psi(ref.pos), chart.jacobian(ref.pos)
    vd, ad = Jc @ ref.vel, Jc @ ref.acc + chart.jdot_phidot(ref.pos, ref.vel)
    td = c.task.evaluate(qd, vd, c.task.create_data())
    xdd_cmd = (td.J @ ad + td.jdot_v) - c.Kv @ (J @ v - td.J @ vd) - c.Kp @ c.task.error(ts.x, td.x)
    Qf = np.linalg.qr(Ax.T)[0]
    Om = np.eye(J.shape[0]) - Qf @ Qf.T
    lam_solve, m_solve = task_space_inertia(tm.M, J)
    Lam_inv_Axt = J @ m_solve(J.T @ Ax.T)
    got = xdd - Lam_inv_Axt @ (lam + mu_f)
    assert np.abs(got - Om @ xdd_cmd).max() <= 1e-8 * max(1.0, np.abs(xdd_cmd).max())
    assert np.abs(c.signals()["e_task"] - c.task.error(ts.x, td.x)).max() <= 1e-12


def test_null_space_posture_does_not_move_the_task():
    """The UR5 with a 3-D task (the tool's position) on the sphere: the posture servo, projected
    into the dynamically consistent null space, leaves the task acceleration as it was."""
    pytest.importorskip("pinocchio")
    from conmech.backends.pinocchio import FrameTask

    sc = builtin("ur5-sphere")
    b = build(sc)
    model, chart = b.model, b.chart
    task = FrameTask(model, "tool0", position_only=True)
    ref = b.controller.reference
    rng = np.random.default_rng(7)
    # the tool centre at the contact (x_f = y_f = 0, rates too): the contact row is then a pure
    # translation of the tool point, A = A_x J_x for the position task
    mask = np.array([1.0, 1.0, 0.0, 0.0, 1.0])
    phi = ref(0.0).pos + 0.01 * mask * rng.normal(size=chart.m)
    q, v = chart.psi(phi), chart.jacobian(phi) @ (0.2 * mask * rng.normal(size=chart.m))
    tm = model.terms(q, v)
    xdd = {}
    for kp in (1.0, 50.0):
        c = OperationalSpaceController(model, chart, task, 5.0, 10.0, 0.02, ref, lam_d=[2.0], null_kp=kp, null_kv=kp)
        tau = c(0.0, q, v, Measurement(0.0, np.zeros(model.n)))
        qdd, _ = _plant(tm, tau)
        ts = task.evaluate(q, v, task.create_data())
        xdd[kp] = (ts.J @ qdd + ts.jdot_v, qdd)
    assert np.abs(xdd[1.0][0] - xdd[50.0][0]).max() <= 1e-9 * max(1.0, np.abs(xdd[1.0][0]).max())
    assert np.abs(xdd[1.0][1] - xdd[50.0][1]).max() > 1e-3  # the joints do move differently


def test_task_space_inertia_and_singularity():
    rng = np.random.default_rng(0)
    X = rng.normal(size=(5, 5))
    M = X @ X.T + np.eye(5)
    J = rng.normal(size=(3, 5))
    lam_solve, m_solve = task_space_inertia(M, J)
    Lam = np.linalg.inv(J @ np.linalg.inv(M) @ J.T)  # the reference, dense (test only)
    z = rng.normal(size=3)
    assert np.allclose(lam_solve(z), Lam @ z, rtol=1e-10, atol=0)
    assert np.allclose(m_solve(z @ J), np.linalg.solve(M, z @ J), rtol=1e-12, atol=0)
    Js = np.vstack([J[:2], J[0] + 1e-12 * J[1]])
    with pytest.raises(ChartDomainError, match="task Jacobian is singular"):
        task_space_inertia(M, Js)


def test_task_must_carry_the_constraint():
    sc, b = _ellipse()
    with pytest.raises(ValueError, match="row space of the task Jacobian"):
        OperationalSpaceController(b.model, b.chart, LinearTask(np.array([[1.0, 0.0]])), 3.0, 3.0, 1.0,
                                   b.controller.reference, lam_d=[1.0])


@pytest.mark.slow
def test_joint_coordinate_invariance_on_ellipse_compare():
    """The operational-space law, like the unified law, is the same physical controller in every joint
    coordinate system of ``ellipse-compare`` (its task is the end point, x = T^-1 q')."""
    from conmech.examples.ellipse import comparison_runs, comparison_table

    sc = builtin("ellipse-compare", ["duration=2.0"])
    rows = [r for r in comparison_table(comparison_runs(sc)) if r["controller"] == "operational_space"]
    assert len(rows) == 3
    pe = [r["position_error_rms"] for r in rows]
    fe = [r["force_error_rms"] for r in rows]
    assert max(pe) - min(pe) <= 1e-10 and max(fe) - min(fe) <= 1e-10, rows
