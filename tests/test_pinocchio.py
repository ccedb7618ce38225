"""Pinocchio backend: agreement with pinocchio.constraintDynamics / KKT forwardDynamics and
finite-difference checks of the constraint biases (classical vs spatial acceleration)."""

import threading

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio")

import conmech as cm  # noqa: E402
from conmech.backends.pinocchio import (  # noqa: E402
    FrameWelded,
    PinocchioSystem,
    PointFixed,
    PointOnSphere,
    example_robot_data_dir,
    load_example_robot,
)

FRAMES = {"ur5": "tool0", "panda": "panda_hand_tcp"}


def ur5_file():
    """The shipped ur5-sphere scenario (the task's sphere, gains, references and lambda_d)."""
    from conmech.scenario import builtin

    return builtin("ur5-sphere")


def ur5_law(arm, chart, **kw):
    """The ur5-sphere controller of the shipped file (eq. 20: its gains, reference, lambda_d) on an
    arm and chart built by hand."""
    from conmech.control.hybrid import HybridPositionForceController
    from conmech.examples.ur5_sphere import ur5_reference

    sc = ur5_file()
    return HybridPositionForceController(arm, chart, sc["controller.kp"], sc["controller.kv"], sc["controller.ki"],
                                         ur5_reference(sc), lam_d=list(sc["force.newtons"]), **kw)


def ur5_sphere_chart():
    """The sphere's contact chart of the shipped ur5-sphere file."""
    from conmech.contact.charts import FingerOnSphereChart

    sc = ur5_file()
    return FingerOnSphereChart(sc["constraints[0].radius"], center=sc.array("constraints[0].center"))


def test_example_robot_data_is_found_from_the_install():
    d = example_robot_data_dir()
    assert (d / "ur_description/urdf/ur5_robot.urdf").exists()
    assert load_example_robot("panda").nv == 7 and load_example_robot("ur5").nv == 6


def _pin_constraint_dynamics(model, frame, ctype, q, v, tau):
    data = model.createData()
    f = model.frames[model.getFrameId(frame)]
    cmod = pin.RigidConstraintModel(ctype, model, f.parentJoint, f.placement, pin.ReferenceFrame.LOCAL)
    cms = [cmod]
    cds = [c.createData() for c in cms]
    pin.initConstraintDynamics(model, data, cms, cds)
    a = pin.constraintDynamics(model, data, q, v, tau, cms, cds, pin.ProximalSettings(1e-12, 0.0, 1))
    return np.array(a), np.array(data.lambda_c)


@pytest.mark.parametrize("robot", ["ur5", "panda"])
@pytest.mark.parametrize("kind", ["3d", "6d"])
def test_agreement_with_constraint_dynamics(robot, kind):
    model = load_example_robot(robot)
    frame = FRAMES[robot]
    con = PointFixed(frame, np.zeros(3)) if kind == "3d" else FrameWelded(frame, pin.SE3.Identity())
    sys_ = PinocchioSystem(model, [con])
    ctype = pin.ContactType.CONTACT_3D if kind == "3d" else pin.ContactType.CONTACT_6D
    rng = np.random.default_rng(0)
    worst = 0.0
    for _ in range(5):
        q = pin.randomConfiguration(model)
        v, tau = rng.normal(size=model.nv), rng.normal(size=model.nv) * 5
        a_ref, lam_ref = _pin_constraint_dynamics(model, frame, ctype, q, v, tau)
        dyn = cm.system_dynamics(sys_, q, v, tau)
        worst = max(worst, np.abs(dyn.qdd - a_ref).max() / np.abs(a_ref).max(),
                    np.abs(dyn.lam - lam_ref).max() / np.abs(lam_ref).max())
    assert worst <= 1e-9


def test_frame_weld_target_from_six_floats():
    """FrameWelded takes a pin.SE3 or (x, y, z, roll, pitch, yaw) — the scenario files' form — and
    refuses anything else with a ShapeError."""
    model = load_example_robot("ur5")
    x = [0.4, 0.1, 0.3, 0.2, -0.3, 1.1]
    con = FrameWelded("tool0", x)
    assert np.abs(con.target.rotation - pin.rpy.rpyToMatrix(*x[3:])).max() == 0.0
    assert np.abs(con.target.translation - x[:3]).max() == 0.0
    q = pin.randomConfiguration(model)
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    X = data.oMf[model.getFrameId("tool0")]
    xyz_rpy = np.concatenate((X.translation, pin.rpy.matrixToRpy(X.rotation)))
    sys_ = PinocchioSystem(model, [FrameWelded("tool0", xyz_rpy)])
    assert np.abs(sys_.constraint_residual(q)).max() <= 1e-12
    with pytest.raises(cm.ShapeError, match="roll, pitch, yaw"):
        FrameWelded("tool0", [0.4, 0.1, 0.3])
    # the scenario kind (a passive UR5 held by its tool)
    from conmech import scenario as S
    from conmech.scenario.build import build

    sc = S.loads(f'name = "weld"\nduration = 0.01\n[system]\nrobot = "ur5"\nq0 = {q.tolist()}\n[[constraints]]\n'
                 f'kind = "frame-welded"\nframe = "tool0"\ntarget = {xyz_rpy.tolist()}\n')
    con = build(sc).model.constraints[0]
    assert isinstance(con, FrameWelded) and np.abs(con.target.homogeneous - X.homogeneous).max() <= 1e-12


def test_one_dimensional_constraint_agrees_with_kkt_forward_dynamics():
    model = load_example_robot("ur5")
    rng = np.random.default_rng(1)
    q = pin.randomConfiguration(model)
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    p = data.oMf[model.getFrameId("tool0")].translation.copy()
    sys_ = PinocchioSystem(model, [PointOnSphere("tool0", p - np.array([0.0, 0.0, 0.125]), 0.125)])
    v, tau = rng.normal(size=6), rng.normal(size=6)
    t = sys_.terms(q, v)
    dyn = cm.constrained_dynamics(t.M, t.C + t.N, t.A, t.b, tau)
    pin.computeAllTerms(model, data, q, v)
    a = np.array(pin.forwardDynamics(model, data, tau, t.A, t.b, 1e-14))
    assert np.abs(dyn.qdd - a).max() <= 1e-9 * np.abs(a).max()
    assert abs(sys_.constraint_residual(q)[0]) < 1e-15


def _frame_pose(model, data, q, fid):
    pin.framesForwardKinematics(model, data, q)
    return data.oMf[fid].copy()


def test_point_bias_is_the_classical_acceleration_not_the_spatial_one():
    model = load_example_robot("ur5")
    data = model.createData()
    fid = model.getFrameId("tool0")
    rng = np.random.default_rng(2)
    q = pin.randomConfiguration(model)
    v, qdd = rng.normal(size=6), rng.normal(size=6)
    h = 1e-4
    P = [_frame_pose(model, data, pin.integrate(model, q, s * h * v + 0.5 * (s * h) ** 2 * qdd), fid).translation
         for s in (-1, 0, 1)]
    pdd_fd = (P[2] - 2 * P[1] + P[0]) / h**2  # world acceleration of the tool point
    sys_ = PinocchioSystem(model, [PointFixed("tool0", np.zeros(3))])
    t = sys_.terms(q, v)
    R = _frame_pose(model, data, q, fid).rotation
    pdd = R @ (t.A @ qdd + t.b)  # classical: exact
    assert np.allclose(pdd, pdd_fd, atol=1e-5 * (1 + np.abs(pdd).max()))
    pin.computeAllTerms(model, data, q, v)
    pin.updateFramePlacements(model, data)
    spatial = np.array(pin.getFrameAcceleration(model, data, fid, pin.ReferenceFrame.LOCAL).linear)
    wrong = R @ (t.A @ qdd + spatial)
    assert np.abs(wrong - pdd_fd).max() > 1e-2 * np.abs(pdd_fd).max()  # O(1): omega x v is missing


def test_weld_bias_is_jdot_v_by_differences():
    model = load_example_robot("panda")
    data = model.createData()
    fid = model.getFrameId("panda_hand_tcp")
    rng = np.random.default_rng(3)
    q = pin.randomConfiguration(model)
    v = rng.normal(size=7)
    sys_ = PinocchioSystem(model, [FrameWelded("panda_hand_tcp", pin.SE3.Identity())])
    h = 1e-6

    def J(qq):
        pin.computeJointJacobians(model, data, qq)
        pin.updateFramePlacements(model, data)
        return np.array(pin.getFrameJacobian(model, data, fid, pin.ReferenceFrame.LOCAL))

    fd = (J(pin.integrate(model, q, h * v)) - J(pin.integrate(model, q, -h * v))) @ v / (2 * h)
    assert np.allclose(sys_.terms(q, v).b, fd, atol=1e-6 * (1 + np.abs(fd).max()))


def test_sphere_bias_by_differences():
    """b = Adot v = d^2/ds^2 H(q + s v) for v tangent, by central differences at seeded
    configurations (h = 1e-4: truncation ~1e-8, round-off ~1e-8; over 200 seeds the worst error was
    2.5 % of the tolerance)."""
    model = load_example_robot("ur5")
    sys_ = PinocchioSystem(model, [PointOnSphere("tool0", np.array([0.3, 0.1, 0.2]), 0.125)])
    for seed in range(10):
        rng = np.random.default_rng(seed)
        q = rng.uniform(-np.pi, np.pi, model.nq)
        P = cm.projections(sys_.mass_matrix(q), sys_.constraint_jacobian(q))
        v = P.tangent @ rng.normal(size=5)
        h = 1e-4
        Hs = [sys_.constraint_residual(q + s * h * v)[0] for s in (-1, 0, 1)]
        assert sys_.terms(q, v).b[0] == pytest.approx((Hs[2] - 2 * Hs[1] + Hs[0]) / h**2, rel=1e-4, abs=1e-6)


def test_flat_tool_on_sphere_rows_and_bias_by_differences():
    from conmech.examples import ur5_sphere as ex

    arm, chart, ctrl, q0, _ = ex.ur5_scenario()
    assert abs(arm.constraint_residual(q0)[0]) < 1e-12
    P = cm.projections(arm.mass_matrix(q0), arm.constraint_jacobian(q0))
    rng = np.random.default_rng(5)
    v = P.tangent @ rng.normal(size=5)
    h = 1e-5
    Hs = [arm.constraint_residual(q0 + s * h * v)[0] for s in (-1, 0, 1)]
    assert abs((Hs[2] - Hs[0]) / (2 * h)) < 1e-8  # tangent
    assert arm.terms(q0, v).b[0] == pytest.approx((Hs[2] - 2 * Hs[1] + Hs[0]) / h**2, rel=1e-4, abs=1e-6)


def test_arm_contact_chart(rng):
    from conmech.examples import ur5_sphere as ex

    arm, chart, ctrl, q0, _ = ex.ur5_scenario()
    st = chart.evaluate(q0, np.zeros(6))
    assert np.allclose(st.phi, ex.ur5_reference()(0.0).pos + ur5_file().array("task.offset"), atol=1e-10)
    eta_dot = rng.normal(size=5) * 0.1
    v = st.J @ eta_dot
    assert np.abs(arm.constraint_jacobian(q0) @ st.J).max() < 1e-12  # J spans ker A
    st2 = chart.evaluate(q0, v)
    assert np.allclose(st2.phidot, eta_dot, atol=1e-12)
    # Jdot eta' by differences along q(t) = q0 + t v (v = J eta')
    h = 1e-6
    # Jdot eta' = d/dt J(q(t)) eta' along qdot = v = J eta' (first order: q0 + t v)
    Jp = chart.evaluate(q0 + h * v, np.zeros(6)).J
    Jm = chart.evaluate(q0 - h * v, np.zeros(6)).J
    fd = (Jp - Jm) / (2 * h) @ eta_dot
    assert np.allclose(st2.jdot_phidot, fd, atol=1e-6 * (1 + np.abs(fd).max()))
    assert np.abs(fd).max() > 1e-4
    assert 1 < chart.last_condition < 100
    q_sing = q0.copy()
    q_sing[2] = 0.0  # elbow stretched: a UR5 singularity
    with pytest.raises(cm.ChartDomainError, match="arm singularity: cond"):
        chart.evaluate(q_sing, np.zeros(6))
    chart.cond_max = 2.0  # the check is the one that fires, at any threshold
    with pytest.raises(cm.ChartDomainError, match="arm singularity"):
        chart.evaluate(q0, np.zeros(6))


def test_ur5_sphere_closed_loop():
    from conmech.control.analysis import linear_error_response
    from conmech.examples import ur5_sphere as ex

    arm, chart, ctrl, q0, v0 = ex.ur5_scenario()
    r = cm.simulate(arm, ctrl, q0, v0, 1.0)
    e, ed = r.signals["e"], r.signals["edot"]
    sc = ur5_file()
    e_an, _ = linear_error_response(sc["controller.kp"], sc["controller.kv"], e[0], ed[0], r.t)
    assert np.abs(e[0]).max() > 0.02
    assert np.max(np.abs(e - e_an)) < 1e-3  # zero-order hold at 1 ms only
    assert r.metrics()["constraint_violation_max"] < 1e-12
    assert np.abs(r.lam - r.signals["lam_d"]).max() < 1e-3


def test_se3_log_is_pinocchios_log6():
    """The compiled tree's log6 (the FrameWelded residual): Pinocchio's log6 to 1e-12 over rotation
    angles from 0 to pi (near pi the axis's sign is free: there exp6 of it gives the placement back
    to 1e-12)."""
    from conmech._jit.tree import se3_log

    rng = np.random.default_rng(5)
    for th in (0.0, 1e-9, 1e-5, 1e-3, 0.02, 0.5, 2.0, 3.0, np.pi - 1e-3, np.pi - 1e-6, np.pi):
        for _ in range(10):
            u = rng.normal(size=3)
            M = pin.SE3(pin.exp3(th * u / np.linalg.norm(u)), rng.normal(size=3))
            out = np.empty(6)
            se3_log(np.ascontiguousarray(M.rotation), np.ascontiguousarray(M.translation), out)
            assert np.abs(pin.exp6(pin.Motion(out)).homogeneous - M.homogeneous).max() <= 1e-12
            if th < 3.0:
                assert np.abs(out - pin.log6(M).vector).max() <= 1e-12


def test_weld_and_sphere_constraints_simulate_compiled():
    """FrameWelded, PointOnSphere and ToolAxisAlongNormal run in the compiled tree: a passive Panda
    with its hand welded where it is (the elbow's self-motion free), and a UR5 with its tool point on
    a sphere and the tool axis along the normal, each 0.3 s at 1 ms, equal the per-call Pinocchio
    runs to 1e-9 with the residuals at round-off."""
    from conmech.backends.pinocchio import ToolAxisAlongNormal

    panda = load_example_robot("panda")
    qp = np.array([0.1, -0.5, 0.2, -2.0, 0.1, 1.6, 0.8])  # away from the wrist's singularity
    dp = panda.createData()
    pin.framesForwardKinematics(panda, dp, qp)
    model = load_example_robot("ur5")
    qu = np.array([0.1, -1.2, 1.4, -0.8, 1.2, 0.3])
    data = model.createData()
    pin.framesForwardKinematics(model, data, qu)
    tool = data.oMf[model.getFrameId("tool0")]
    c = tool.translation - 0.2 * tool.rotation[:, 2]  # the tool axis along the sphere's normal at qu
    for m, q, cons in ((panda, qp, [FrameWelded(FRAMES["panda"], dp.oMf[panda.getFrameId(FRAMES["panda"])])]),
                       (model, qu, [PointOnSphere("tool0", c, 0.2), ToolAxisAlongNormal("tool0", c)])):
        fast, slow = PinocchioSystem(m, cons), PinocchioSystem(m, cons, compiled=False)
        assert np.abs(slow.constraint_residual(q)).max() <= 1e-12
        v0 = 0.5 * np.linalg.svd(slow.constraint_jacobian(q))[2][-1]  # on the velocity constraint
        runs = [cm.simulate(s_, None, q, v0, 0.3, control_period=1e-3) for s_ in (fast, slow)]
        assert runs[0].info["compiled"] and not runs[1].info["compiled"]
        assert np.abs(runs[0].q - runs[1].q).max() <= 1e-9 and np.abs(runs[0].q[-1] - q).max() > 1e-2
        assert runs[0].constraint_violation.max() <= 1e-10


@pytest.mark.parametrize("make", ["planar", "axis", "flat", "sphere+axis"])
def test_composed_constraints_rows_and_bias_by_differences(make):
    from conmech.backends.pinocchio import FlatToolOnSphere, PlanarContact, ToolAxisAlongNormal

    model = load_example_robot("ur5")
    rng = np.random.default_rng(7)
    q = pin.randomConfiguration(model)
    cons = {"planar": [PlanarContact("tool0", [0.2, -0.1, 1.0], 0.3)],
            "axis": [ToolAxisAlongNormal("tool0", [0.4, 0.1, 0.1])],
            "flat": [FlatToolOnSphere("tool0", [0.4, 0.1, 0.1], 0.125)],
            "sphere+axis": [PointOnSphere("tool0", [0.4, 0.1, 0.1], 0.3),
                            ToolAxisAlongNormal("tool0", [0.4, 0.1, 0.1])]}
    sys_ = PinocchioSystem(model, cons[make])
    v = rng.normal(size=6)
    h = 1e-4
    Hs = [sys_.constraint_residual(q + s * h * v) for s in (-1, 0, 1)]
    t = sys_.terms(q, v)
    assert t.A.shape == (sys_.k, 6)
    # first derivative: A v; second derivative along the straight line (qdd = 0): b
    assert np.allclose(t.A @ v, (Hs[2] - Hs[0]) / (2 * h), rtol=1e-5, atol=1e-7)
    assert np.allclose(t.b, (Hs[2] - 2 * Hs[1] + Hs[0]) / h**2, rtol=1e-4, atol=1e-4)


@pytest.mark.parametrize("robot", ["ur5", "panda"])
def test_compiled_tree_matches_pinocchio(robot):
    """conmech's compiled tree algorithms (the simulator's and the controller's fast path) give
    Pinocchio's M, h, A, b and residuals to round-off, and their constrained dynamics agree with
    pinocchio.constraintDynamics."""
    from conmech._jit import tree
    from conmech.backends.pinocchio import FlatToolOnSphere, PlanarContact, ToolAxisAlongNormal

    model = load_example_robot(robot)
    frame = FRAMES[robot]
    rng = np.random.default_rng(11)
    weld = pin.SE3(pin.exp3(rng.normal(size=3)), rng.normal(size=3))
    for cons in ([PointFixed(frame, rng.normal(size=3))], [FlatToolOnSphere(frame, [0.5, 0.1, 0.2], 0.125)],
                 [PointFixed(frame, np.zeros(3)), FlatToolOnSphere(frame, [0.5, 0.1, 0.2], 0.125)],
                 [PlanarContact(frame, [0.2, -0.1, 1.0], 0.3)], [FrameWelded(frame, weld)],
                 [PointOnSphere(frame, [0.4, 0.1, 0.1], 0.3), ToolAxisAlongNormal(frame, [0.4, 0.1, 0.1])]):
        sys_ = PinocchioSystem(model, cons)
        assert sys_.tree_parameters() is not None
        for _ in range(5):
            q = pin.randomConfiguration(model)
            v = rng.normal(size=model.nv)
            fast, ref = sys_.dynamics_terms(q, v), sys_.pinocchio_dynamics_terms(q, v)
            for a, b in zip(fast, ref):
                assert np.abs(a - b).max() <= 1e-12 * max(1.0, np.abs(b).max())
            assert tree.tree_potential(q, sys_.tree_parameters()) == pytest.approx(
                pin.computePotentialEnergy(model, model.createData(), q), rel=1e-12, abs=1e-12)
            H = np.empty(sys_.k)
            tree.tree_residual(q, sys_.tree_parameters(), H)
            np.testing.assert_allclose(H, sys_.constraint_residual(q), atol=1e-13)
        Q = np.array([pin.randomConfiguration(model) for _ in range(7)])  # a run's energy log: one call
        np.testing.assert_array_equal(sys_.potential_energies(Q), [sys_.potential_energy(q) for q in Q])
    sys_ = PinocchioSystem(model, [PointFixed(frame, np.zeros(3))])
    for _ in range(5):
        q = pin.randomConfiguration(model)
        v, tau = rng.normal(size=model.nv), rng.normal(size=model.nv) * 5
        a_ref, lam_ref = _pin_constraint_dynamics(model, frame, pin.ContactType.CONTACT_3D, q, v, tau)
        fd = sys_.forward_dynamics(q, v, tau)
        qdd, lam = fd.qdd, fd.lam
        assert np.abs(qdd - a_ref).max() <= 1e-9 * np.abs(a_ref).max()
        assert np.abs(lam - lam_ref).max() <= 1e-9 * np.abs(lam_ref).max()
    with pytest.raises(cm.ShapeError):
        sys_.forward_dynamics(np.zeros(3), np.zeros(model.nv), np.zeros(model.nv))
    class MyWeld(FrameWelded):  # a user's subclass may change the rows: it runs on the Pinocchio path
        pass

    weld = PinocchioSystem(model, [MyWeld(frame, pin.SE3.Identity())])
    assert weld.tree_parameters() is None
    q = pin.randomConfiguration(model)
    np.testing.assert_allclose(weld.forward_dynamics(q, np.zeros(model.nv), np.zeros(model.nv)).qdd,
                               cm.system_dynamics(weld, q, np.zeros(model.nv), np.zeros(model.nv)).qdd, atol=1e-9)


def _flat_tool_body_rows(center, R, p, V):
    """Independent reference (explicit numpy) of Example 3's body row on the twist ``V = (v, w)``:
    ``A_b = [-e_z, e_z x d]``, ``Adot_b V = (e_z x ddot) . w`` with ``d = R^T (c - p)``,
    ``ddot = -w x d - v``."""
    ez = np.array([0.0, 0.0, 1.0])
    d = R.T @ (np.asarray(center) - p)
    v, w = V[:3], V[3:]
    return np.concatenate((-ez, np.cross(ez, d)))[None, :], np.cross(ez, -np.cross(w, d) - v) @ w


@pytest.mark.parametrize("backend", ["numba", "python"])
def test_flat_tool_kernel_rows_match_the_body_rows(backend):
    """The flat-tool row kernel (both backends; the arm's FlatToolOnSphere and the rigid body's
    FlatFingerOnSphere both call it) equals an explicit numpy body row mapped through
    Pinocchio's frame Jacobian."""
    from conmech.backends.pinocchio import FlatToolOnSphere
    from conmech.contact.constraints import FlatFingerOnSphere

    model = load_example_robot("ur5")
    con = FlatToolOnSphere("tool0", [0.5, 0.1, 0.2], 0.125)
    PinocchioSystem(model, [con])  # binds the frame
    body = FlatFingerOnSphere([0.5, 0.1, 0.2], 0.125)
    fid = model.getFrameId("tool0")
    rng = np.random.default_rng(2)
    for _ in range(5):
        q, v = pin.randomConfiguration(model), rng.normal(size=6)
        data = model.createData()
        pin.computeAllTerms(model, data, q, v)
        pin.updateFramePlacements(model, data)
        with cm.backend(backend):
            A, b = con.rows_bias(model, data, v)
        J = pin.getFrameJacobian(model, data, fid, pin.ReferenceFrame.LOCAL)
        a = pin.getFrameAcceleration(model, data, fid, pin.ReferenceFrame.LOCAL).vector
        R, p = data.oMf[fid].rotation, data.oMf[fid].translation
        Ab, bb = _flat_tool_body_rows([0.5, 0.1, 0.2], R, p, J @ v)
        np.testing.assert_allclose(A, Ab @ J, atol=1e-14)
        np.testing.assert_allclose(b, Ab @ a + bb, atol=1e-13)
        assert np.abs(b).max() > 1e-3  # the bias is not trivially zero here
        with cm.backend(backend):
            np.testing.assert_allclose(body.rows_at(R, p), Ab, atol=1e-15)
            np.testing.assert_allclose(body.bias_at(R, p, J @ v), [bb], atol=1e-14)


def test_compiled_arm_chart_and_plant_match_the_pinocchio_paths(rng):
    """The eta-chart on the compiled tree equals an independent composition (Pinocchio's frame
    kinematics, the contact chart, two solves), and a closed-loop ur5-sphere run on the compiled
    plant equals the all-Pinocchio run."""
    from conmech.backends.arm_chart import ArmContactChart
    from conmech.examples import ur5_sphere as ex

    arm, chart, ctrl, q0, v0 = ex.ur5_scenario(gap_tolerance=1e-3)
    for _ in range(10):
        q = q0 + rng.normal(size=6) * 1e-4  # off the sphere by up to ~0.1 mm: inside the tolerance
        v = rng.normal(size=6) * 0.5
        q7, J, acc, cond = chart.tool_kinematics(q, v)
        st = chart.contact.evaluate(q7, J @ v)
        ref = (st.phi, st.phidot, np.linalg.solve(J, st.J), np.linalg.solve(J, st.jdot_phidot - acc))
        for x, y in zip(chart.evaluate(q, v), ref):
            assert np.abs(x - y).max() <= 1e-12 * max(1.0, np.abs(y).max())
        assert chart.last_condition == pytest.approx(cond, rel=1e-9)
    slow_arm = PinocchioSystem(arm.model, [pin_flat()], compiled=False)
    assert slow_arm.tree_parameters() is None
    slow_chart = ArmContactChart(arm.model, "tool0", ur5_sphere_chart(), compiled=False)
    slow_ctrl = ur5_law(slow_arm, slow_chart)
    fast = cm.simulate(arm, ctrl, q0, v0, 0.3)
    slow = cm.simulate(slow_arm, slow_ctrl, q0, v0, 0.3)
    assert fast.info["compiled"] and not slow.info["compiled"]
    assert np.abs(fast.q - slow.q).max() < 1e-11
    assert np.abs(fast.tau - slow.tau).max() < 1e-9
    assert np.abs(fast.lam - slow.lam).max() < 1e-9
    q_sing = q0.copy()
    q_sing[2] = 0.0  # stretched elbow: the controller's chart raises
    with pytest.raises(cm.ChartDomainError, match="arm singularity"):
        ctrl.step(1.0, q_sing, np.zeros(6), cm.Measurement(1.0, np.zeros(6)))


def pin_flat():
    """The flat-tool-on-sphere constraint of the shipped ur5-sphere file."""
    from conmech.backends.pinocchio import FlatToolOnSphere

    sc = ur5_file()
    return FlatToolOnSphere(sc["constraints[0].frame"], sc.array("constraints[0].center"),
                            sc["constraints[0].radius"])


def test_point_on_any_surface():
    """PointOnSurface: on a sphere it is PointOnSphere (residual, row and bias, also off the surface);
    on a torus and a spheroid its row and bias match finite differences of H(q(t))."""
    from conmech.backends.pinocchio import PointOnSurface
    from conmech.contact.surfaces import sphere, spheroid, torus
    from conmech.geometry.se3 import so3_exp

    model = load_example_robot("ur5")
    rng = np.random.default_rng(8)
    pin.seed(8)  # Pinocchio's own generator: the configuration must not depend on the tests run before
    q = pin.randomConfiguration(model)
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    p = data.oMf[model.getFrameId("tool0")].translation.copy()
    # a sphere through (near) the tool point: centre 0.125 m away along a random direction
    u = rng.normal(size=3)
    u /= np.linalg.norm(u)
    c = p - 0.13 * u
    ref = PinocchioSystem(model, [PointOnSphere("tool0", c, 0.125)])
    alpha0 = (np.arcsin(u[2]) * 0.9, np.arctan2(-u[1], u[0]) * 0.9)
    gen = PinocchioSystem(model, [PointOnSurface("tool0", sphere(0.125), alpha0, position=c)])
    v = rng.normal(size=6)
    np.testing.assert_allclose(gen.constraint_residual(q), ref.constraint_residual(q), atol=1e-12)
    a, b = gen.dynamics_terms(q, v), ref.dynamics_terms(q, v)
    np.testing.assert_allclose(a.A, b.A, atol=1e-12)
    np.testing.assert_allclose(a.b, b.b, atol=1e-10)
    for surf, alpha in ((torus(0.3, 0.1), (0.4, -0.7)), (spheroid(0.2, 0.1), (0.3, 0.5))):
        R = so3_exp(rng.normal(size=3))
        con = PointOnSurface("tool0", surf, alpha, rotation=R)
        S = con.surface
        # place the surface so that the tool point lies on it at alpha
        con.p0 = p - R @ S.point(np.array(alpha))
        sys_ = PinocchioSystem(model, [con])
        assert abs(sys_.constraint_residual(q)[0]) < 1e-12
        P = cm.projections(sys_.mass_matrix(q), sys_.constraint_jacobian(q))
        vt = P.tangent @ rng.normal(size=5)
        h = 1e-5
        Hs = [sys_.constraint_residual(q + s_ * h * vt)[0] for s_ in (-1, 0, 1)]
        assert abs((Hs[2] - Hs[0]) / (2 * h)) < 1e-8  # A vt = 0: the row is dH/dq
        h2 = 1e-4  # the second difference: round-off ~1e-16 / h2^2, truncation ~h2^2
        H2 = [sys_.constraint_residual(q + s_ * h2 * vt)[0] for s_ in (-1, 0, 1)]
        fd2 = (H2[2] - 2 * H2[1] + H2[0]) / h2**2
        assert sys_.pinocchio_dynamics_terms(q, vt).b[0] == pytest.approx(fd2, rel=1e-4, abs=1e-6)
        assert abs(fd2) > 1e-3  # curvature matters here
        vn = rng.normal(size=6)  # off-tangent: the row against the first difference
        d1 = (sys_.constraint_residual(q + h * vn)[0] - sys_.constraint_residual(q - h * vn)[0]) / (2 * h)
        assert sys_.constraint_jacobian(q)[0] @ vn == pytest.approx(d1, rel=1e-6, abs=1e-9)


def test_compiled_tree_on_prismatic_and_unaligned_joints():
    """The tree kernels on a chain of a prismatic (z), an unaligned revolute and an unaligned
    prismatic joint (UR5 and Panda have only aligned revolute joints) equal Pinocchio."""
    model = pin.Model()
    axis = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    rng = np.random.default_rng(13)
    pin.seed(13)
    j = model.addJoint(0, pin.JointModelPZ(), pin.SE3.Random(), "slide")
    model.appendBodyToJoint(j, pin.Inertia.Random(), pin.SE3.Identity())
    j = model.addJoint(j, pin.JointModelRevoluteUnaligned(axis), pin.SE3.Random(), "hinge")
    model.appendBodyToJoint(j, pin.Inertia.Random(), pin.SE3.Identity())
    j = model.addJoint(j, pin.JointModelPrismaticUnaligned(np.array([0.0, 0.6, 0.8])), pin.SE3.Random(), "slide2")
    model.appendBodyToJoint(j, pin.Inertia.Random(), pin.SE3.Identity())
    model.addFrame(pin.Frame("tip", j, pin.SE3.Random(), pin.FrameType.OP_FRAME))
    sys_ = PinocchioSystem(model, [PointFixed("tip", np.zeros(3))])
    assert sys_.tree_parameters() is not None
    for _ in range(5):
        q, v = rng.normal(size=3), rng.normal(size=3)
        for a, b in zip(sys_.dynamics_terms(q, v), sys_.pinocchio_dynamics_terms(q, v)):
            assert np.abs(a - b).max() <= 1e-12 * max(1.0, np.abs(b).max())


def test_one_kernel_controller_step_equals_the_per_call_step():
    """hybrid_step (model terms, chart, measured lambda, integral, law in one call) gives the
    per-call ControlStep along a closed-loop run, and the same force integral; outside the chart's
    domain the per-call path raises."""
    from conmech.examples import ur5_sphere as ex

    arm, chart, ctrl, q0, v0 = ex.ur5_scenario()
    res = cm.simulate(arm, ctrl, q0, v0, 0.5)
    gen = ur5_law(arm, chart, compiled=False)
    ctrl.reset()
    gen.reset()
    for i in range(0, res.t.shape[0], 7):
        meas = cm.Measurement(float(res.t[i]), res.force_measured[i] + 0.1)  # a force error: the integral moves
        a = ctrl.step(float(res.t[i]), res.q[i], res.v[i], meas)
        b = gen.step(float(res.t[i]), res.q[i], res.v[i], meas)
        for name in a._fields:
            x, y = np.asarray(getattr(a, name)), np.asarray(getattr(b, name))
            assert np.abs(x - y).max() <= 1e-12 * max(1.0, np.abs(y).max()), name
    assert abs(ctrl.integral[0]) > 1e-3 and ctrl.integral[0] == pytest.approx(gen.integral[0], rel=1e-12)


def test_python_backend_runs_the_same_ur5_loop():
    """The whole ur5-sphere loop (tree kernels, chart kernels, one-kernel controller step, RK4
    plant) under backend("python") equals the compiled run."""
    from conmech.examples import ur5_sphere as ex

    arm, _, ctrl, q0, v0 = ex.ur5_scenario()
    fast = cm.simulate(arm, ctrl, q0, v0, 0.02)
    arm2, _, ctrl2, _, _ = ex.ur5_scenario()
    with cm.backend("python"):
        slow = cm.simulate(arm2, ctrl2, q0, v0, 0.02)
    assert fast.info["compiled"] and not slow.info["compiled"]
    assert np.abs(fast.q - slow.q).max() < 1e-13 and np.abs(fast.tau - slow.tau).max() < 1e-10


def test_plant_and_controller_hold_their_own_data():
    """Model and data apart (Pinocchio's createData pattern): a system and a chart are immutable;
    views from with_data(create_data()) carry the caches, the plant and the controller each make
    their own, so one system object as plant and model runs bitwise like two separate objects, and
    a controller run twice gives the same run (its IK seeds and caches start fresh at reset)."""
    from conmech.backends.arm_chart import ArmContactChart
    from conmech.examples import ur5_sphere as ex

    _, _, _, q0, v0 = ex.ur5_scenario()
    model = load_example_robot("ur5")

    def build():
        arm = PinocchioSystem(model, [pin_flat()], compiled=False)  # every term from Pinocchio's Data
        chart = ArmContactChart(model, "tool0", ur5_sphere_chart(), system=arm, compiled=False)
        return arm, ur5_law(arm, chart)

    arm, ctrl = build()
    shared = cm.simulate(arm, ctrl, q0, v0, 0.05)  # one object as plant and controller model
    again = cm.simulate(arm, ctrl, q0, v0, 0.05)
    plant, _ = build()
    _, ctrl2 = build()
    apart = cm.simulate(plant, ctrl2, q0, v0, 0.05)
    assert not shared.info["compiled"]
    threaded = [None, None]

    def run(i):  # two runs of the same system and chart objects at once
        c = ur5_law(arm, ctrl.chart)
        threaded[i] = cm.simulate(arm, c, q0, v0, 0.05)

    threads = [threading.Thread(target=run, args=(i,)) for i in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for r in (again, apart, *threaded):
        assert np.array_equal(shared.q, r.q) and np.array_equal(shared.tau, r.tau)
        assert np.array_equal(shared.lam, r.lam)
    d = arm.create_data()
    view = arm.with_data(d)
    assert view.kinematics(q0, v0) is d.pin and arm.data is not d.pin and view.model is arm.model
    np.testing.assert_array_equal(view.mass_matrix(q0), arm.mass_matrix(q0))
    with pytest.raises(TypeError, match="create_data"):
        PinocchioSystem(load_example_robot("ur5")).with_data(d)  # another model's data
    with pytest.raises(TypeError, match="create_data"):
        PinocchioSystem(model, []).with_data(d)  # the same model, other constraints
    chart = ctrl.chart
    cd = chart.create_data(view)
    assert cd.system is view  # the chart reads the controller view's kinematics
    cview = chart.with_data(cd)
    cview.evaluate(q0, v0)
    assert cd.condition == pytest.approx(chart.tool_kinematics(q0, v0)[3], rel=1e-9)
    assert np.isnan(chart.create_data().condition)


def _ur5_tool_point():
    """The UR5, a configuration and its tool0 origin there (world)."""
    model = load_example_robot("ur5")
    q = np.array([0.3, -1.2, 1.5, -0.4, 1.1, 0.2])
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    return model, q, data.oMf[model.getFrameId("tool0")].translation.copy()


def test_point_on_surface_warm_start_lives_in_the_data():
    """PointOnSurface keeps no state: its closest-point warm start is a slot of the system's data."""
    from conmech.backends.pinocchio import PointOnSurface
    from conmech.contact.surfaces import torus

    model, q, p = _ur5_tool_point()
    surf = torus(0.3, 0.1)
    con = PointOnSurface("tool0", surf, (0.4, -0.7), position=p - surf.point(np.array([0.4, -0.7])))
    sys_ = PinocchioSystem(model, [con])
    a, b = sys_.create_data(), sys_.create_data()
    np.testing.assert_array_equal(a.constraints[0], [0.4, -0.7])
    va, vb = sys_.with_data(a), sys_.with_data(b)
    va.constraint_residual(q + 0.01)  # moves a's warm start only
    assert not np.array_equal(a.constraints[0], b.constraints[0])
    np.testing.assert_array_equal(b.constraints[0], [0.4, -0.7])
    assert abs(va.constraint_residual(q)[0] - vb.constraint_residual(q)[0]) < 1e-15
    assert np.array_equal(con.closest(p)[0], con.closest(p)[0])  # no warm start: no history


def test_point_on_surface_in_the_compiled_tree():
    """PointOnSurface on a torus in conmech's compiled tree (the surface's kernel bound into the
    tree's): rows, biases and residual equal the per-call path's (the same kernel called from
    Python) to round-off and match finite differences; the simulator runs it compiled, with the
    closest point warm-started in its own copy of the parameters, and two runs repeat bitwise."""
    import conmech as cm
    from conmech._jit import tree
    from conmech.backends.pinocchio import PointOnSurface
    from conmech.contact.surfaces import torus

    model, q, p = _ur5_tool_point()
    surf = torus(0.3, 0.1)
    Rs = pin.rpy.rpyToMatrix(0.1, -0.2, 0.3)
    con = PointOnSurface("tool0", surf, (0.4, -0.7), position=p - Rs @ surf.point(np.array([0.4, -0.7])),
                         rotation=Rs)
    compiled, per_call = PinocchioSystem(model, [con]), PinocchioSystem(model, [con], compiled=False)
    packed = compiled.tree_parameters()
    assert packed is not None and compiled.plant_model().warm_terms is not None
    rng = np.random.default_rng(3)
    for _ in range(3):
        qs, v, a = q + 0.02 * rng.standard_normal(6), rng.standard_normal(6), rng.standard_normal(6)
        t = per_call.terms(qs, v)
        M, h, A, b, H = np.empty((6, 6)), np.empty(6), np.empty((1, 6)), np.empty(1), np.empty(1)
        compiled.tree_kernel(tree.tree_terms)(qs, v, packed, M, h, A, b)
        compiled.tree_kernel(tree.tree_residual)(qs, packed, H)
        assert np.abs(A - t.A).max() < 1e-12 and np.abs(b - t.b).max() < 1e-10
        assert abs(H[0] - per_call.constraint_residual(qs)[0]) < 1e-14
        eps = 1e-6
        Hd = (per_call.constraint_residual(qs + eps * v) - per_call.constraint_residual(qs - eps * v)) / (2 * eps)
        assert abs(Hd[0] - (t.A @ v)[0]) < 1e-8

        def rate(s, qs=qs, v=v, a=a):
            return per_call.terms(qs + s * v + 0.5 * s * s * a, v + s * a).A @ (v + s * a)

        assert abs((rate(eps) - rate(-eps))[0] / (2 * eps) - (t.A @ a + t.b)[0]) < 1e-6 * max(1.0, abs(t.b[0]))
    # a second surface on the same model (its kernel in the tree's second slot): the wrist's origin on
    # a spheroid, compiled equal to per call; a third surface runs per call
    from conmech.contact.surfaces import plane, spheroid

    d = model.createData()
    pin.framesForwardKinematics(model, d, q)
    pw = d.oMf[model.getFrameId("wrist_2_link")].translation.copy()
    oval = spheroid(0.12, 0.08)
    wrist = PointOnSurface("wrist_2_link", oval, (0.3, 0.5), position=pw - oval.point(np.array([0.3, 0.5])))
    two = [PinocchioSystem(model, [con, wrist]), PinocchioSystem(model, [con, wrist], compiled=False)]
    assert two[0].tree_parameters() is not None and two[1].plant_model() is None
    for _ in range(3):
        qs, v = q + 0.02 * rng.standard_normal(6), rng.standard_normal(6)
        t = two[1].terms(qs, v)
        M, h, A, b, H = np.empty((6, 6)), np.empty(6), np.empty((2, 6)), np.empty(2), np.empty(2)
        two[0].tree_kernel(tree.tree_terms)(qs, v, two[0].tree_parameters().copy(), M, h, A, b)
        two[0].tree_kernel(tree.tree_residual)(qs, two[0].tree_parameters().copy(), H)
        assert np.abs(A - t.A).max() < 1e-12 and np.abs(b - t.b).max() < 1e-10
        assert np.abs(H - two[1].constraint_residual(qs)).max() < 1e-14 and abs(H[1]) > 1e-4  # (off it)
    runs = [cm.simulate(s_, None, q, np.zeros(6), 0.1, control_period=1e-3) for s_ in two]
    assert runs[0].info["compiled"] and np.abs(runs[0].q - runs[1].q).max() <= 1e-9
    flat = PointOnSurface("wrist_3_link", plane(), (0.0, 0.0))
    assert PinocchioSystem(model, [con, wrist, flat]).tree_parameters() is None
    # far from alpha0: the tool point held on a sphere while joint 1 turns (no gravity) goes 2.6 rad
    # round a circle of latitude, where a solve started at alpha0 fails (beyond ~1.6 rad); the
    # compiled plant (its own copy of the parameters), the per-stage path on the compiled system (the
    # data's copy) and the per-call system (the data's warm start) all follow it, and the system's
    # own parameters are not written
    from conmech.contact.surfaces import sphere

    zero_g = model.copy()
    zero_g.gravity.linear[:] = 0.0
    rho = float(np.hypot(p[0], p[1])) / np.cos(1.0)
    ball = PointOnSurface("tool0", sphere(rho), (1.0, float(np.arctan2(-p[1], p[0]))),
                          position=(0.0, 0.0, p[2] - rho * np.sin(1.0)))
    fast, slow = PinocchioSystem(zero_g, [ball]), PinocchioSystem(zero_g, [ball], compiled=False)
    before = fast.tree_parameters().copy()
    v0 = np.zeros(6)
    v0[0] = 2 * np.pi
    runs = [cm.simulate(fast, None, q, v0, 0.6, control_period=1e-3) for _ in range(2)]
    runs += [cm.simulate(fast, None, q, v0, 0.6, control_period=1e-3, compiled=False),
             cm.simulate(slow, None, q, v0, 0.6, control_period=1e-3)]
    assert runs[0].info["compiled"] and not runs[2].info["compiled"] and np.array_equal(runs[0].q, runs[1].q)
    assert runs[0].q[-1, 0] - q[0] > 2.5
    for r in runs[1:]:
        assert np.abs(r.q - runs[0].q).max() < 1e-9 and r.constraint_violation.max() < 1e-12
    assert np.array_equal(fast.tree_parameters(), before)
    fresh = fast.with_data(fast.create_data())  # a data object that did not follow the path: says why
    with pytest.raises(cm.ChartDomainError, match="domain|converge"):
        fresh.dynamics_terms(runs[0].q[-1], runs[0].v[-1])


# -- FrameMotion: a frame constraint of any rank from its basis -------------------------------------
_I6 = np.eye(6)
FRAME_MOTIONS = {  # name: (basis, axes, holonomic)
    "weld": (_I6, "local", True), "hinge": (_I6[:5], "local", True), "plane": (_I6[[2, 3, 4]], "local", True),
    "slider": (_I6[1:], "local", True), "cylindrical": (_I6[[0, 1, 3, 4]], "local", True),
    "world-plane": (np.array([[0.0, 0.0, 1.0, 0.0, 0.0, 0.0]]), "world", True),
    "world-vertical-axis": (_I6[[3, 4]], "world", True),
    "knife-edge": (_I6[[1]], "local", False),
    "screw-free-mix": (np.array([[1.0, 0, 0, 0, 0, 0.1], [0, 0, 1.0, 0.2, 0, 0]]), "local", False),
}


def _ur5_at_tool():
    model = load_example_robot("ur5")
    q0 = np.array([0.3, -1.2, 1.4, -1.7, -1.57, 0.2])
    data = model.createData()
    pin.framesForwardKinematics(model, data, q0)
    return model, q0, data.oMf[model.getFrameId("tool0")].copy()


@pytest.mark.parametrize("name", sorted(FRAME_MOTIONS))
def test_frame_motion_rows_bias_residual_and_class(name):
    """FrameMotion of any basis: holonomic exactly when the free motions close under the bracket;
    d/dt (A v) = A a + b by central differences (away from the constraint: any q, v, a); the compiled
    tree's rows, biases and residuals (called directly) equal the per-call path to 1e-12; on the
    constraint (the target at q0) H = 0 and dH/dt = A v."""
    from conmech._jit.tree import tree_residual, tree_terms
    from conmech.backends.pinocchio import FrameMotion

    S, axes, holonomic = FRAME_MOTIONS[name]
    model, q0, X = _ur5_at_tool()
    con = FrameMotion("tool0", S, axes=axes, target=X)
    assert con.holonomic is holonomic and (con.defect <= 1e-12 if holonomic else con.defect > 0.05)
    s = PinocchioSystem(model, [con])
    assert s.n_holonomic == (len(S) if holonomic else 0)
    p = s.tree_parameters()
    assert p is not None
    rng = np.random.default_rng(len(name))
    q, v, a = q0 + 0.1 * rng.normal(size=6), rng.normal(size=6), rng.normal(size=6)
    ref = s.pinocchio_dynamics_terms(q, v)

    def Av(t):
        qt = q + v * t + 0.5 * a * t * t
        return s.constraint_jacobian(qt) @ (v + a * t)

    fd = (Av(1e-5) - Av(-1e-5)) / 2e-5
    assert np.abs(fd - (ref.A @ a + ref.b)).max() <= 1e-8 * max(1.0, np.abs(fd).max())
    assert np.abs(ref.b).max() > 1e-2  # (the bias matters)
    M, h, A, b = np.empty((6, 6)), np.empty(6), np.empty((s.k, 6)), np.empty(s.k)
    tree_terms(q, v, p, M, h, A, b)
    assert np.abs(A - ref.A).max() <= 1e-12 and np.abs(b - ref.b).max() <= 1e-12 * max(1.0, np.abs(ref.b).max())
    if holonomic:
        H = np.empty(s.n_holonomic)
        tree_residual(q, p, H)
        assert np.abs(H - s.constraint_residual(q)).max() <= 1e-14 and np.abs(H).max() > 1e-3
        assert np.abs(s.constraint_residual(q0)).max() <= 1e-14
        dH = (s.constraint_residual(q0 + 1e-6 * v) - s.constraint_residual(q0 - 1e-6 * v)) / 2e-6
        assert np.abs(dH - s.constraint_jacobian(q0) @ v).max() <= 1e-8
    else:
        assert s.constraint_residual(q).shape == (0,)


def test_frame_motion_is_the_named_constraints():
    """The identity basis is FrameWelded (rows, biases and residual to 1e-12); the rows (v_z, omega_x,
    omega_y) are PlanarContact and the hinge (5 rows) is PointFixed + AxisAlignment: the same row
    spaces, so the same eq. 4 accelerations (1e-10 relative) under the same torques."""
    from conmech.backends.pinocchio import AxisAlignment, FrameMotion, PlanarContact

    model, q0, X = _ur5_at_tool()
    rng = np.random.default_rng(5)
    weld, named = PinocchioSystem(model, [FrameMotion("tool0", _I6, target=X)]), PinocchioSystem(model, [
        FrameWelded("tool0", X)])
    q, v = q0 + 0.1 * rng.normal(size=6), rng.normal(size=6)
    t1, t2 = weld.pinocchio_dynamics_terms(q, v), named.pinocchio_dynamics_terms(q, v)
    assert np.abs(t1.A - t2.A).max() <= 1e-12 and np.abs(t1.b - t2.b).max() <= 1e-12
    assert np.abs(weld.constraint_residual(q) - named.constraint_residual(q)).max() <= 1e-12
    z = X.rotation[:, 2]
    pairs = [(FrameMotion("tool0", _I6[[2, 3, 4]], target=X), [PlanarContact("tool0", -z, -z @ X.translation)]),
             (FrameMotion("tool0", _I6[:5], target=X),
              [PointFixed("tool0", X.translation), AxisAlignment("tool0", "universe", other_axis=z)])]
    J = pin.computeFrameJacobian(model, model.createData(), q0, model.getFrameId("tool0"), pin.LOCAL)
    for fm, cons in pairs:
        a, b = PinocchioSystem(model, [fm]), PinocchioSystem(model, cons)
        assert np.abs(b.constraint_residual(q0)).max() <= 1e-12
        free = np.linalg.svd(fm.basis)[2][fm.size:]  # the free twists: move along them
        v = np.linalg.lstsq(J, free.T @ rng.normal(size=free.shape[0]), rcond=None)[0]
        tau = 5.0 * rng.normal(size=6)
        fa, fb = a.forward_dynamics(q0, v, tau), b.forward_dynamics(q0, v, tau)
        assert np.abs(fa.qdd - fb.qdd).max() <= 1e-10 * np.abs(fa.qdd).max()


def test_frame_motion_refusals_and_scenario_kind():
    """Bad bases, a holonomic motion without its target, and holonomic=True on a knife edge are
    refused naming the remedy; the scenario kind `frame-motion` builds a hinge (5 rows) whose
    passive compiled run equals the per-call run to 1e-9 with |H| at round-off, and a knife edge
    runs compiled with its rows held at velocity level."""
    from conmech.backends.pinocchio import FrameMotion

    model, q0, X = _ur5_at_tool()
    with pytest.raises(cm.ShapeError, match="1 to 6 finite rows"):
        FrameMotion("tool0", np.zeros((2, 5)))
    with pytest.raises(ValueError, match="dependent"):
        FrameMotion("tool0", [[1, 0, 0, 0, 0, 0], [2, 0, 0, 0, 0, 0]], target=X)
    with pytest.raises(ValueError, match="needs target"):
        FrameMotion("tool0", _I6[:5])
    with pytest.raises(ValueError, match="nonholonomic"):
        FrameMotion("tool0", _I6[[1]], holonomic=True)
    with pytest.raises(ValueError, match="'local'"):
        FrameMotion("tool0", _I6[:5], axes="body", target=X)
    assert not FrameMotion("tool0", _I6[:5], holonomic=False).holonomic  # velocity level: no target needed
    with pytest.raises(cm.ShapeError, match="basis must be"):
        FrameMotion("tool0", [[1, 0, 0], [0, 1, 0, 0, 0, 0]], target=X)  # ragged
    with pytest.raises(cm.ShapeError, match="target must be"):
        FrameMotion("tool0", _I6[[1]], target=[1.0, 2.0])  # checked whenever given
    data = model.createData()
    pin.framesForwardKinematics(model, data, q0)
    held = FrameMotion("tool0", _I6[:5], target=data.oMf[model.getFrameId("tool0")])
    pin.framesForwardKinematics(model, data, q0 + 0.3)  # the caller's data moves on: the target is a copy
    assert np.abs(PinocchioSystem(model, [held]).constraint_residual(q0)).max() <= 1e-14
    from conmech import scenario as S
    from conmech.scenario.build import build

    xyz_rpy = np.concatenate((X.translation, pin.rpy.matrixToRpy(X.rotation)))
    J = pin.computeFrameJacobian(model, model.createData(), q0, model.getFrameId("tool0"), pin.LOCAL)
    for basis, extra in (([r.tolist() for r in _I6[:5]], f"target = {xyz_rpy.tolist()}"), ([[0, 1, 0, 0, 0, 0]], "")):
        v0 = np.linalg.lstsq(J, np.array([0.05, 0, 0.02, 0.1, 0.2, 1.0]) * (np.abs(basis).sum(0) == 0), rcond=None)[0]
        sc = S.loads(f'name = "fm"\nduration = 0.2\n[system]\nrobot = "ur5"\nq0 = {q0.tolist()}\nv0 = {v0.tolist()}\n'
                     f'[[constraints]]\nkind = "frame-motion"\nframe = "tool0"\nbasis = {basis}\n{extra}\n')
        sys_ = build(sc).model
        assert isinstance(sys_.constraints[0], FrameMotion) and sys_.k == len(basis)
        slow = PinocchioSystem(model, sys_.constraints, compiled=False)
        runs = [cm.simulate(s_, None, q0, v0, 0.2, control_period=1e-3) for s_ in (sys_, slow)]
        assert runs[0].info["compiled"] and not runs[1].info["compiled"]
        assert np.abs(runs[0].q - runs[1].q).max() <= 1e-9 and np.abs(runs[0].q[-1] - q0).max() > 1e-2
        assert runs[0].velocity_violation.max() <= 1e-9
        if sys_.n_holonomic:
            assert runs[0].constraint_violation.max() <= 1e-10
            # far from the target on the constraint, dH/dq spans the rows of A (the log's Jacobian is not I)
            qe = runs[0].q[-1]
            Jh = np.column_stack([(sys_.constraint_residual(qe + 1e-6 * e) - sys_.constraint_residual(qe - 1e-6 * e))
                                  / 2e-6 for e in np.eye(6)])
            Ae = sys_.constraint_jacobian(qe)
            assert np.abs(Jh - (Jh @ np.linalg.pinv(Ae)) @ Ae).max() <= 1e-7
    bad = S.loads(f'name = "fm"\nduration = 0.2\n[system]\nrobot = "ur5"\nq0 = {q0.tolist()}\n'
                  f'[[constraints]]\nkind = "frame-motion"\nframe = "tool0"\nbasis = [[0, 0, 1, 0, 0, 0]]\n'
                  f'axes = "world"\n')  # a point on a world plane: holonomic
    with pytest.raises(S.ScenarioError, match=r"constraints\[0\].*needs target"):
        build(bad)
