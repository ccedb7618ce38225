"""FrameTaskChart: a chart of any arm's constraint manifold from task coordinates (finite
differences, the manifold identities, the singularity monitor, eq. 22 on the UR5 on a table), and
the URDF-arm tutorial as Python and as a scenario file."""

from __future__ import annotations

import runpy
from pathlib import Path

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio")

import conmech as cm  # noqa: E402
from conmech.backends.frame_chart import FrameTaskChart  # noqa: E402
from conmech.backends.pinocchio import PinocchioSystem, PlanarContact, PointOnSphere, load_example_robot  # noqa: E402
from conmech.control.analysis import linear_error_response  # noqa: E402

SEED = np.array([0.0, -1.2, 1.5, -1.9, -1.57, 0.0])
TUTORIAL = Path(__file__).parents[1] / "docs" / "tutorials" / "ur5_table.py"


@pytest.fixture(scope="module")
def table():
    arm = PinocchioSystem(load_example_robot("ur5"), [PlanarContact("tool0", [0.0, 0.0, 1.0], 0.25)])
    return arm, FrameTaskChart(arm, ["tool0.x", "tool0.y", "q5"], seed=SEED)


@pytest.mark.parametrize("case", ["plane", "sphere"])
def test_psi_jacobian_and_curvature_term_match_finite_differences(table, case):
    if case == "plane":
        arm, chart = table
        phi = np.array([0.57, 0.08, 0.3])
    else:  # a 1-row constraint and five coordinates, two of them frame components
        arm = PinocchioSystem(load_example_robot("ur5"), [PointOnSphere("tool0", [0.6, 0.1, 0.0], 0.3)])
        chart = FrameTaskChart(arm, ["tool0.x", "tool0.y", "q3", "q4", "q5"], seed=SEED)
        phi = np.array([0.55, 0.12, -1.9, -1.57, 0.2])
    q = chart.psi(phi)
    assert np.abs(arm.constraint_residual(q)).max() < 1e-12
    assert np.abs(chart.inverse(q) - phi).max() < 1e-12
    J = chart.jacobian(phi)
    assert np.abs(arm.constraint_jacobian(q) @ J).max() < 1e-13  # J spans the free velocities
    h = 1e-4
    E = np.eye(chart.m)
    Jfd = np.column_stack([(chart.psi(phi + h * e) - chart.psi(phi - h * e)) / (2 * h) for e in E])
    assert np.abs(J - Jfd).max() < 1e-6 * max(1.0, np.abs(J).max())
    pd = np.linspace(0.1, -0.2, chart.m)
    jd = chart.jdot_phidot(phi, pd)
    jd_fd = (chart.jacobian(phi + h * pd) - chart.jacobian(phi - h * pd)) @ pd / (2 * h)
    assert np.abs(jd - jd_fd).max() < 1e-6 * max(1.0, np.abs(jd).max())
    st = chart.evaluate(q, J @ pd)  # the controller's one call agrees with the separate maps
    assert np.allclose(st.phidot, pd, atol=1e-12) and np.allclose(st.jdot_phidot, jd, atol=1e-10)


def test_the_singularity_monitor_and_the_checks_of_the_coordinates(table):
    arm, _ = table
    # the tool height is what the plane constrains: (x, z, q5) are not coordinates of Q
    bad = FrameTaskChart(arm, ["tool0.x", "tool0.z", "q5"], seed=SEED)
    with pytest.raises(cm.ChartDomainError, match=r"singular.*cond"):
        bad.psi(np.array([0.55, 0.25, 0.0]))
    with pytest.raises(ValueError, match="leave 3 free coordinates"):
        FrameTaskChart(arm, ["tool0.x", "tool0.y"])
    with pytest.raises(ValueError, match="no frame 'tool9'.*tool0"):
        FrameTaskChart(arm, ["tool9.x", "tool0.y", "q5"])
    with pytest.raises(ValueError, match="neither"):
        FrameTaskChart(arm, ["tool0.x", "tool0.y", "q7"])


def test_eq22_on_the_ur5_on_a_table():
    """On the exact model the chart error follows e'' + K_v e' + K_p e = 0 (eq. 22) up to the
    zero-order hold (the deviation halves with the control period: first order in T), and the
    tool stays on the table to round-off while pressing 10 N."""
    ns = runpy.run_path(str(TUTORIAL))
    dev = {}
    for T in (1e-3, 5e-4):
        res = ns["main"](1.5, T)
        e, ed = res.signals["e"], res.signals["edot"]
        e_an, _ = linear_error_response(100.0, 20.0, e[0], ed[0], res.t)
        dev[T] = np.abs(e - e_an).max() / np.abs(e[0]).max()
        assert res.metrics()["constraint_violation_max"] < 1e-12
        assert res.lam[-1, 0] == pytest.approx(10.0, abs=0.01)
    assert dev[1e-3] < 5e-3  # measured 2.5e-3
    assert 0.4 < dev[5e-4] / dev[1e-3] < 0.6


def test_the_tutorial_scenario_file_is_the_same_run():
    from conmech.examples import run_example

    ns = runpy.run_path(str(TUTORIAL))
    py = ns["main"](0.5)
    out = run_example(str(TUTORIAL.with_suffix(".toml")), duration=0.5)
    sc = out.results["main"]
    assert np.abs(sc.q - py.q).max() < 1e-10 and np.abs(sc.lam - py.lam).max() < 1e-7


def test_any_example_robot_data_robot_loads_by_name_and_gets_a_frame_chart():
    """Every URDF of example-robot-data loads by name (44 here); an unknown name lists them; the
    frame chart puts eq. 20's chart on another arm (the 7-DOF xArm with its tool point on a plane:
    six coordinates) without writing one."""
    from conmech.backends.pinocchio import PointOnSurface, example_robots
    from conmech.contact.surfaces import plane

    robots = example_robots()
    assert {"ur5", "ur10", "panda", "z1", "xarm7", "so100"} <= set(robots)
    with pytest.raises(KeyError, match="example-robot-data has: .*ur10"):
        load_example_robot("ur7")
    model = load_example_robot("xarm7")
    frame = model.frames[-1].name
    q = np.array([0.0, 0.3, 0.0, 0.9, 0.0, 0.6, 0.0])
    d = model.createData()
    pin.framesForwardKinematics(model, d, q)
    z = float(d.oMf[model.getFrameId(frame)].translation[2])
    arm = PinocchioSystem(model, [PointOnSurface(frame, plane(), position=(0.0, 0.0, z))])
    chart = FrameTaskChart(arm, [f"{frame}.x", f"{frame}.y", "q2", "q4", "q5", "q6"], seed=q)
    phi = chart.inverse(q)
    qq = chart.psi(phi + np.array([0.01, -0.01, 0.0, 0.0, 0.0, 0.0]))
    assert abs(arm.constraint_residual(qq)[0]) < 1e-12
    assert np.abs(arm.constraint_jacobian(qq) @ chart.jacobian(chart.inverse(qq))).max() < 1e-12


def test_the_compiled_chart_path_equals_the_python_path(table):
    """One kernel for the model terms and the chart (frame_task_model_and_chart on conmech's tree)
    and the per-call path (Pinocchio's kinematics, the same frame_task_solve) give one trajectory."""
    from conmech.control.reference import HarmonicReference

    arm, chart = table
    ref = HarmonicReference([0.55, 0.11, 0.0], [0.05, 0.025, 0.0], [np.pi / 3, 2 * np.pi / 3, 0.0])
    q0 = chart.psi(ref(0.0).pos + np.array([0.005, -0.005, 0.02]))
    ctrls = [cm.HybridPositionForceController(arm, chart, 100.0, 20.0, 5.0, ref, lam_d=[10.0, 0, 0], compiled=c)
             for c in (True, False)]
    assert [c.compiled_sample for c in ctrls] == [True, False]  # the two paths do differ
    runs = [cm.simulate(arm, c, q0, np.zeros(6), 0.3) for c in ctrls]
    assert np.abs(runs[0].q - runs[1].q).max() < 1e-12 and np.abs(runs[0].tau - runs[1].tau).max() < 1e-9
    kern, cp = chart.model_and_chart_kernel(arm)
    from conmech._jit.tree import CYLINDER

    # cond_max, 0 (a chart, not a velocity basis), then per coordinate: kind, axis/joint, the frame's
    # 14-float block, room for a cylinder's parameters
    assert cp.shape == (2 + 3 * (16 + CYLINDER),) and cp[0] == chart.cond_max and cp[1] == 0.0
    assert chart.model_and_chart_kernel(None) is None


def test_an_unknown_frame_lists_the_frames_that_exist():
    from conmech.backends.pinocchio import PinocchioSystem, PointFixed, load_example_robot

    model = load_example_robot("ur5")
    with pytest.raises(KeyError, match=r"frame 'tool9' is not in the model 'ur5'; did you mean 'tool0'\? its frames: "
                                       r"world, .*wrist_3_link, .*tool0"):
        PinocchioSystem(model, [PointFixed("tool9", [0.3, 0.1, 0.4])])


def test_a_task_chart_on_an_unconstrained_arm_is_its_inverse_kinematics():
    """With no constraint (k = 0) a FrameTaskChart is the arm's inverse kinematics (m = n): psi
    inverts s(q), and eq. 20 is task-space computed torque — the error from 1 cm off follows eq. 22's
    critically damped closed form within 1 % of its start (the 1 ms zero-order hold)."""
    from conmech.control.hybrid import HybridPositionForceController
    from conmech.control.reference import HarmonicReference

    arm = PinocchioSystem("ur5")
    q0 = np.array([0.3, -1.2, 1.5, -1.8, -1.5, 0.2])
    chart = FrameTaskChart(arm, ["tool0.x", "tool0.y", "tool0.z", "wrist_1_joint", "wrist_2_joint", "wrist_3_joint"],
                           seed=q0)
    assert arm.constraint_residual(q0).shape == (0,)
    phi0 = chart.inverse(q0)
    assert np.abs(chart.inverse(chart.psi(phi0 + 0.01)) - phi0 - 0.01).max() < 1e-12
    ref = HarmonicReference(phi0, amplitude=0.05, omega=2.0)
    ctrl = HybridPositionForceController(arm, chart, 100.0, 20.0, 0.0, ref, lam_d=np.zeros(0))
    res = cm.simulate(arm, ctrl, chart.psi(ref(0.0).pos + 0.01), np.zeros(6), 0.6, control_period=1e-3)
    e = res.signals["e"]
    t = res.t[: len(e), None]
    e0, ed0 = e[0], -ref(0.0).vel
    closed = (e0 + (ed0 + 10.0 * e0) * t) * np.exp(-10.0 * t)
    assert np.abs(e0).max() > 9e-3 and np.abs(e - closed).max() < 1e-2 * np.abs(e0).max()


def test_yaw_pitch_roll_task_coordinates_are_the_frames_orientation():
    """``FRAME.yaw|pitch|roll`` (R = R_z R_y R_x): on the unconstrained UR5 the full pose of tool0 is a
    chart (its inverse kinematics); the angles equal Pinocchio's ``matrixToRpy``, psi inverts them
    (yaw wrapping past pi), J and Jdot phidot match finite differences of psi, and the compiled
    controller sample (the chart's kernel rows) gives the per-call path's trajectory."""
    from conmech.control.hybrid import HybridPositionForceController
    from conmech.control.reference import HarmonicReference

    arm = PinocchioSystem("ur5")
    names = ["tool0.x", "tool0.y", "tool0.z", "tool0.yaw", "tool0.pitch", "tool0.roll"]
    q0 = np.array([0.3, -1.2, 1.5, -1.8, -1.5, 0.2])
    chart = FrameTaskChart(arm, names, seed=q0)
    assert chart.period == (None, None, None, 2 * np.pi, None, 2 * np.pi)
    rng = np.random.default_rng(3)
    data = pin.Data(arm.model)
    fid = arm.model.getFrameId("tool0")
    for q in [q0] + [rng.uniform(-2.5, 2.5, 6) for _ in range(4)]:
        pin.framesForwardKinematics(arm.model, data, q)
        rpy = pin.rpy.matrixToRpy(data.oMf[fid].rotation)
        s = chart.inverse(q)
        assert np.abs(s[3:] - rpy[::-1]).max() < 1e-13 and np.abs(s[:3] - data.oMf[fid].translation).max() < 1e-15
    phi0 = chart.inverse(q0)
    for dphi in (np.array([0.01, -0.02, 0.01, 0.2, -0.1, 0.3]), np.array([0.0, 0.0, 0.0, 0.0, 0.0, 2.0])):
        back = chart.inverse(chart.psi(phi0 + dphi))
        wrapped = (back - phi0 - dphi + np.pi) % (2 * np.pi) - np.pi  # roll past pi comes back as roll - 2 pi
        assert np.abs(wrapped).max() < 1e-12
    phi = phi0 + np.array([0.02, 0.01, -0.01, 0.3, 0.2, -0.1])
    J = chart.jacobian(phi)
    h = 1e-5
    Jfd = np.column_stack([(chart.psi(phi + h * e) - chart.psi(phi - h * e)) / (2 * h) for e in np.eye(6)])
    assert np.abs(J - Jfd).max() < 1e-6 * np.abs(J).max()
    pd = np.array([0.1, -0.05, 0.08, 0.6, -0.4, 0.9])
    jd = chart.jdot_phidot(phi, pd)
    jd_fd = (chart.jacobian(phi + h * pd) - chart.jacobian(phi - h * pd)) @ pd / (2 * h)
    assert np.abs(jd).max() > 0.1 and np.abs(jd - jd_fd).max() < 1e-6 * np.abs(jd).max()
    # on the table (3 rows): the tool's yaw about the normal as the third coordinate, compiled
    table = PinocchioSystem(load_example_robot("ur5"), [PlanarContact("tool0", [0.0, 0.0, 1.0], 0.25)])
    on_table = FrameTaskChart(table, ["tool0.x", "tool0.y", "tool0.yaw"], seed=SEED)
    yaw0 = on_table.inverse(on_table.psi(np.array([0.55, 0.11, 0.0])))[2]
    ref = HarmonicReference([0.55, 0.11, yaw0], [0.05, 0.025, 0.4], [np.pi / 3, 2 * np.pi / 3, 2.0])
    ctrls = [HybridPositionForceController(table, on_table, 100.0, 20.0, 5.0, ref, lam_d=[10.0, 0, 0], compiled=c)
             for c in (True, False)]
    assert [c.compiled_sample for c in ctrls] == [True, False]
    q_start = on_table.psi(ref(0.0).pos + np.array([0.005, -0.005, 0.05]))
    runs = [cm.simulate(table, c, q_start, np.zeros(6), 0.3, control_period=1e-3) for c in ctrls]
    assert np.abs(runs[0].q - runs[1].q).max() < 1e-11 and ctrls[0].fallbacks == 0
    e = runs[0].signals["e"]
    t = runs[0].t[: len(e), None]
    closed = (e[0] + (-ref(0.0).vel + 10.0 * e[0]) * t) * np.exp(-10.0 * t)  # eq. 22, critically damped
    assert np.abs(e[0]).max() > 0.04 and np.abs(e - closed).max() < 1e-2 * np.abs(e[0]).max()
    with pytest.raises(ValueError, match="no frame 'tool9'"):
        FrameTaskChart(arm, names[:5] + ["tool9.roll"])
