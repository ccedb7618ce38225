"""3-D closed chains: loop closures between frames, inverse dynamics with passive joints
(eqs. 36-38), and a Delta robot checked against MuJoCo's <connect> constraints."""

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio")

import conmech as cm  # noqa: E402
from conmech.backends.delta import (  # noqa: E402
    DELTA_ACTUATED,
    DeltaGeometry,
    DeltaRobot,
    delta_configuration,
)
from conmech.backends.pinocchio import LoopConnect, LoopWeld, PinocchioSystem, loop_closures_from_mjcf  # noqa: E402

GEOM = DeltaGeometry()
P0 = np.array([0.0, 0.0, -GEOM.height0])


@pytest.fixture(scope="module")
def delta():
    return DeltaRobot(GEOM)


@pytest.fixture(scope="module")
def mjcf(delta, tmp_path_factory):
    path = tmp_path_factory.mktemp("delta") / "delta.xml"
    path.write_text(delta.mjcf)
    return path


def _tangent(system, q, rng):
    """A random velocity in ker A(q) (from the SVD of A, an independent route)."""
    A = system.constraint_jacobian(q)
    _, s, Vt = np.linalg.svd(A)
    N = Vt[int(np.sum(s > 1e-10 * s[0])):].T
    return N @ rng.normal(size=N.shape[1])


def _fd_check(system, q, v, a, h=1e-4):
    """First and second central differences of H(q(t)), q(t) = q + v t + a t^2 / 2, against
    A v and A a + b (eq. 3)."""
    H = lambda t: system.constraint_residual(q + v * t + 0.5 * a * t * t)  # noqa: E731
    t = system.terms(q, v)
    d1 = (H(h) - H(-h)) / (2 * h)
    d2 = (H(h) - 2 * H(0.0) + H(-h)) / (h * h)
    return np.abs(d1 - t.A @ v).max(), np.abs(d2 - (t.A @ a + t.b)).max()


def test_connect_rows_and_bias_match_finite_differences(delta):
    """LoopConnect's A and b are the exact first and second derivatives of H anywhere (on or
    off the manifold)."""
    rng = np.random.default_rng(1)
    for _ in range(4):
        q, v, a = 0.3 * rng.normal(size=12), rng.normal(size=12), rng.normal(size=12)
        e1, e2 = _fd_check(delta, q, v, a)
        assert e1 < 1e-7 and e2 < 1e-5, (e1, e2)


def test_compiled_tree_loop_closures_match_pinocchio(delta):
    """The compiled tree's LOOP_CONNECT rows, biases and residuals (the simulator's plant) equal
    the Pinocchio path's to round-off; a loop to the world has no compiled form."""
    from conmech._jit import tree

    p = delta.tree_parameters()
    assert p is not None
    rng = np.random.default_rng(6)
    for _ in range(4):
        q, v = 0.3 * rng.normal(size=12), rng.normal(size=12)
        for a, b in zip(delta.dynamics_terms(q, v), delta.pinocchio_dynamics_terms(q, v)):
            assert np.abs(a - b).max() <= 1e-12 * max(1.0, np.abs(b).max())
        H = np.empty(9)
        tree.tree_residual(q, p, H)
        assert np.abs(H - delta.constraint_residual(q)).max() < 1e-14
    for a, b in (("fore1", "universe"), ("universe", "fore1")):  # a loop to the world: the Pinocchio path
        assert PinocchioSystem(delta.model, [LoopConnect(a, b)]).tree_parameters() is None


def test_weld_rows_match_finite_differences_on_the_manifold():
    """LoopWeld between two links of the UR5 (closed at q0): A v and A a + b are dH/dt and
    d^2H/dt^2 where H = 0."""
    from conmech.backends.pinocchio import load_example_robot

    model = load_example_robot("ur5")
    rng = np.random.default_rng(2)
    q0 = rng.uniform(-1, 1, model.nq)
    d = model.createData()
    pin.framesForwardKinematics(model, d, q0)
    fa, fb = model.getFrameId("forearm_link"), model.getFrameId("wrist_3_link")
    weld = LoopWeld("forearm_link", "wrist_3_link", d.oMf[fa].actInv(d.oMf[fb]))
    system = PinocchioSystem(model, [weld], compiled=False)
    assert np.abs(system.constraint_residual(q0)).max() < 1e-12
    v, a = rng.normal(size=(2, model.nv))
    e1, e2 = _fd_check(system, q0, v, a)
    assert e1 < 1e-7 and e2 < 1e-5, (e1, e2)


def test_mjcf_reader_and_its_errors(tmp_path, delta):
    """The three <connect> equalities become LoopConnect; unsupported equalities are named."""
    assert [type(c) for c in delta.constraints] == [LoopConnect] * 3 and delta.k == 9 and delta.n == 12
    assert np.abs(delta.constraint_residual(np.zeros(12))).max() < 1e-15  # closed at qpos0
    bad = tmp_path / "bad.xml"
    bad.write_text('<mujoco><equality><joint name="j" joint1="a" joint2="b"/></equality></mujoco>')
    with pytest.raises(ValueError, match="joint name='j'"):
        loop_closures_from_mjcf(bad)
    with pytest.raises(KeyError, match="its frames"):
        PinocchioSystem(delta.model, [LoopConnect("fore1", "platfrom")])


def test_closed_form_configuration_closes_the_loops(delta):
    for x in ([0.05, -0.03, -0.05], [-0.1, 0.08, 0.06], [0.0, 0.12, 0.0]):
        q = delta_configuration(GEOM, P0 + np.array(x))
        assert np.abs(delta.constraint_residual(q)).max() < 1e-14
    with pytest.raises(ValueError, match="out of reach"):
        delta_configuration(GEOM, P0 + np.array([0.0, 0.0, -1.0]))


def test_inverse_dynamics_inverts_forward_dynamics_with_passive_joints(delta):
    """Torques on the 3 actuated hinges only -> forward dynamics (eq. 4) -> inverse dynamics
    returns those torques (unique: n_a = m = 3) and the same loop forces; with a redundant
    fourth actuator the returned torque is the minimal-norm one and reproduces the motion."""
    rng = np.random.default_rng(3)
    q = delta_configuration(GEOM, P0 + np.array([0.04, -0.02, 0.03]))
    v = _tangent(delta, q, rng)
    tau = np.zeros(12)
    tau[list(DELTA_ACTUATED)] = rng.normal(size=3)
    fd = delta.forward_dynamics(q, v, tau)
    inv = cm.inverse_dynamics(delta, q, v, fd.qdd, actuated=DELTA_ACTUATED)
    assert np.abs(inv.tau - tau).max() < 1e-9 * max(1.0, np.abs(tau).max())
    assert np.abs(inv.lam - fd.lam).max() < 1e-8 * max(1.0, np.abs(fd.lam).max())
    assert 0.0 < inv.sigma_ratio <= 1.0 and inv.residual < 1e-9
    act4 = (*DELTA_ACTUATED, 4)
    red = cm.inverse_dynamics(delta, q, v, fd.qdd, actuated=act4)
    again = delta.forward_dynamics(q, v, red.tau)
    assert np.abs(again.qdd - fd.qdd).max() < 1e-8 * max(1.0, np.abs(fd.qdd).max())
    assert np.linalg.norm(red.tau_a) < np.linalg.norm(tau[list(act4)])  # another solution, not minimal
    with pytest.raises(cm.ConstraintError, match="violates the constraints"):
        cm.inverse_dynamics(delta, q, v, fd.qdd + 0.1, actuated=DELTA_ACTUATED)
    with pytest.raises(cm.ActuatorSingularityError):
        cm.inverse_dynamics(delta, q, v, fd.qdd, actuated=(0, 1))  # 2 actuators for 3 DOF


mujoco = pytest.importorskip("mujoco")


def test_delta_matches_mujoco_model_and_passive_accelerations(mjcf, delta):
    """The one MJCF file: MuJoCo's mass matrix and bias equal Pinocchio's; at a state on the
    loops, MuJoCo's constrained qacc (impedance 0.9999: nearly hard) equals conmech's eq. 4 for
    every joint, passive ones included."""
    from conmech.backends.mujoco import mass_matrix

    m = mujoco.MjModel.from_xml_path(str(mjcf))
    d = mujoco.MjData(m)
    rng = np.random.default_rng(4)
    for x in ([0.03, 0.02, -0.04], [-0.06, 0.05, 0.05]):
        q = delta_configuration(GEOM, P0 + np.array(x))
        v = _tangent(delta, q, rng)
        tau = np.zeros(12)
        tau[list(DELTA_ACTUATED)] = rng.normal(size=3)
        d.qvel[:], d.ctrl[:] = v, tau[list(DELTA_ACTUATED)]
        Mm = mass_matrix(m, d, q)  # sets q and runs mj_forward
        t = delta.terms(q, v)
        assert np.abs(Mm - t.M).max() < 1e-12 and np.abs(d.qfrc_bias - (t.C + t.N)).max() < 1e-12
        qdd = delta.forward_dynamics(q, v, tau).qdd
        assert np.abs(d.qacc - qdd).max() < 2e-3 * np.abs(qdd).max(), (d.qacc, qdd)


def test_mjcf_plant_reads_the_loop_forces_and_refuses_other_equalities(delta):
    """MjcfPlant's equality rows at a state on the loops: the forces equal conmech's lam (to the
    softness of MuJoCo's constraints), the gaps are zero, the generalized force is A^T lam."""
    from conmech.backends.mujoco import MjcfPlant

    plant = MjcfPlant(delta.mjcf)
    assert (plant.n, plant.k) == (12, 9)
    rng = np.random.default_rng(5)
    q = delta_configuration(GEOM, P0 + np.array([0.02, -0.04, 0.03]))
    v = _tangent(delta, q, rng)
    tau = np.zeros(12)
    tau[list(DELTA_ACTUATED)] = rng.normal(size=3)
    plant.acceleration(q, v, tau)
    c = plant.contact()
    fd = delta.forward_dynamics(q, v, tau)
    assert c.n_contacts == 9 and np.abs(c.residual).max() < 1e-12
    assert np.abs(c.lam - fd.lam).max() < 2e-3 * np.abs(fd.lam).max()
    assert np.abs(c.force - delta.constraint_jacobian(q).T @ c.lam).max() < 1e-12
    with pytest.raises(ValueError, match="neither a connect nor a weld"):
        MjcfPlant('<mujoco><worldbody><body name="a"><joint name="j" type="hinge"/><geom size="0.1"/></body>'
                  '<body name="b"><joint name="k" type="hinge"/><geom size="0.1"/></body></worldbody>'
                  '<equality><joint joint1="j" joint2="k"/></equality></mujoco>')


def test_inverse_dynamics_feedforward_carries_the_platform_open_loop(delta):
    """The open-loop torques of eqs. 36-38 along a path, started on it: on conmech's exact plant
    the platform stays on the path up to the zero-order hold; the passive joints get no torque."""
    from conmech.backends.delta import DELTA_TASK
    from conmech.backends.frame_chart import FrameTaskChart

    chart = FrameTaskChart(delta, DELTA_TASK)
    w = np.pi
    ref = cm.FunctionReference(lambda t: P0 + 0.05 * np.array([np.sin(w * t), 1 - np.cos(w * t), 0.0]),
                               lambda t: 0.05 * w * np.array([np.cos(w * t), np.sin(w * t), 0.0]),
                               lambda t: 0.05 * w * w * np.array([-np.sin(w * t), np.cos(w * t), 0.0]))
    ff = cm.InverseDynamicsFeedforward(delta, chart, ref)
    q0, v0, _ = ff.desired_state(0.0)
    res = cm.simulate(delta, ff, q0, v0, 0.3, control_period=1e-3)
    err = np.linalg.norm(res.signals["e"], axis=1)
    assert err.max() < 1e-4 and err[-1] > 0.0  # held to the path; not identically (a real run)
    assert np.all(res.tau[:, ~delta.actuated] == 0.0)


@pytest.mark.slow
def test_delta_robot_example_meets_its_targets(tmp_path):
    """The shipped example at its full duration: every target (loops held, platform converged on
    both plants, MuJoCo's accelerations, the open-loop drift) met."""
    from conmech.examples import run_example

    out = run_example("delta-robot", out=tmp_path, plot=False)
    t = out.metrics["targets"]
    assert all(v["pass"] for v in t.values()), {k: v for k, v in t.items() if not v["pass"]}
    assert out.metrics["plants_platform_difference_max"] < 1e-6


def test_mjcf_reader_welds_world_bodies_and_refusals(tmp_path):
    """<weld> with and without relpose, body1/body2 = world, inactive equalities, and the
    refusals: site-based equalities, a weld with relpose and anchor, a joint with a ref."""
    def doc(eqs, joint_extra=""):
        return (f'<mujoco><worldbody><body name="root"><body name="a"><joint name="j" type="hinge" axis="0 0 1"'
                f'{joint_extra}/><geom size="0.1"/><body name="b" pos="0.3 0 0"><joint name="k" type="hinge" '
                f'axis="0 1 0"/><geom size="0.1"/></body></body></body></worldbody><equality>{eqs}</equality>'
                f'</mujoco>')

    got = loop_closures_from_mjcf(doc('<weld body1="a" body2="b"/><weld body1="a" body2="b" relpose="0.3 0 0 1 0 0 0"/>'
                                      '<connect body1="world" body2="b" anchor="0.3 0 0"/>'
                                      '<connect body1="a" body2="b" anchor="0 0 0" active="false"/>'))
    assert [type(c) for c in got] == [LoopWeld, LoopWeld, LoopConnect]
    assert got[0].placement is None and np.allclose(got[1].placement.translation, [0.3, 0, 0])
    assert got[2].frame == "universe" and got[2].other == "b"
    path = tmp_path / "m.xml"
    path.write_text(doc('<weld body1="a" body2="b"/>'))
    sys_ = PinocchioSystem(pin.buildModelFromMJCF(str(path)), loop_closures_from_mjcf(path), compiled=False)
    assert np.abs(sys_.constraint_residual(np.zeros(2))).max() < 1e-15  # closed at qpos0
    for eqs, extra, match in (('<connect site1="s" site2="t"/>', "", "body-based"),
                              ('<weld body1="a" body2="b" relpose="0 0 0 1 0 0 0" anchor="0.1 0 0"/>', "", "anchor"),
                              ('<connect body1="a" body2="b" anchor="0 0 0"/>', ' ref="0.1"', "ref")):
        with pytest.raises(ValueError, match=match):
            loop_closures_from_mjcf(doc(eqs, extra))


def test_inverse_dynamics_minimal_norm_equals_the_pseudo_inverse_and_takes_a_mask(delta):
    """With a redundant actuator the torque is pinv(P_a) P_w (M a + h) (an explicit reference);
    a boolean mask names the same actuators as indices; bad arguments name themselves."""
    rng = np.random.default_rng(7)
    q = delta_configuration(GEOM, P0 + np.array([-0.03, 0.02, 0.02]))
    v = _tangent(delta, q, rng)
    tau = np.zeros(12)
    tau[list(DELTA_ACTUATED)] = rng.normal(size=3)
    a = delta.forward_dynamics(q, v, tau).qdd
    act = [3, 4, 6, 9]
    red = cm.inverse_dynamics(delta, q, v, a, actuated=act)
    t = delta.terms(q, v)
    Mi = np.linalg.inv(t.M)
    Pw = np.eye(12) - t.A.T @ np.linalg.solve(t.A @ Mi @ t.A.T, t.A @ Mi)
    want = np.linalg.pinv(Pw[:, act]) @ (Pw @ (t.M @ a + t.C + t.N))
    assert np.abs(red.tau_a - want).max() < 1e-9 * np.abs(want).max()
    mask = np.zeros(12, bool)
    mask[act] = True
    assert np.array_equal(cm.inverse_dynamics(delta, q, v, a, actuated=mask).tau_a, red.tau_a)
    with pytest.raises(cm.ShapeError):
        cm.inverse_dynamics(delta, q, v, a, actuated=np.ones(3, bool))
    with pytest.raises(ValueError, match="distinct"):
        cm.inverse_dynamics(delta, q, v, a, actuated=[3, 3, 6])
    with pytest.raises(ValueError, match="tol"):
        cm.inverse_dynamics(delta, q, v, a, actuated=act, tol=float("nan"))
    with pytest.raises(cm.ShapeError, match="anchor"):
        LoopConnect("fore1", "platform", anchor=(0.0, 1.0))


def test_axis_alignment_rows_exact_and_a_hinge_to_the_world_holds_unstabilized():
    """AxisAlignment's rows and bias are the exact derivatives of H anywhere (two moving frames,
    and a frame against the world); the UR5 hung on a 5-row hinge (LoopConnect + AxisAlignment
    to the world) falls under gravity with no stabilization and keeps H at integration error,
    turning only about the hinge axis (the tool's x), and conserves its energy."""
    from conmech.backends.pinocchio import AxisAlignment, load_example_robot

    model = load_example_robot("ur5")
    rng = np.random.default_rng(8)
    pair = PinocchioSystem(model, [AxisAlignment("forearm_link", "wrist_3_link", (0.3, -0.2, 0.9), (0.0, 1.0, 0.0))],
                           compiled=False)
    for _ in range(3):
        q, v, a = rng.uniform(-2, 2, 6), rng.normal(size=6), rng.normal(size=6)
        e1, e2 = _fd_check(pair, q, v, a)
        assert e1 < 1e-6 and e2 < 1e-4, (e1, e2)  # O(h^2) truncation; a wrong term is O(|v|^2)
    q0 = np.array([0.3, -1.2, 1.5, -1.9, -1.57, 0.4])
    d = model.createData()
    pin.framesForwardKinematics(model, d, q0)
    X = d.oMf[model.getFrameId("tool0")].copy()
    hinge = PinocchioSystem(model, [LoopConnect("tool0", "universe", (0.0, 0.0, 0.0), X.translation),
                                    AxisAlignment("tool0", "universe", (1, 0, 0), X.rotation[:, 0])])
    assert hinge.k == 5 and np.abs(hinge.constraint_residual(q0)).max() < 1e-15
    e1, e2 = _fd_check(hinge, q0 + 0.1, rng.normal(size=6), rng.normal(size=6))
    assert e1 < 1e-6 and e2 < 1e-4, (e1, e2)  # O(h^2) truncation; a wrong term is O(|v|^2)
    res = cm.simulate(hinge, None, q0, np.zeros(6), 0.3, control_period=1e-3, stabilization="none")
    assert np.abs(res.constraint_violation).max() < 1e-9
    E = [0.5 * v @ hinge.mass_matrix(q) @ v + hinge.potential_energy(q) for q, v in zip(res.q[::50], res.v[::50])]
    assert np.ptp(E) < 1e-6 * max(1.0, abs(E[0]))
    assert np.abs(res.q[-1] - q0).max() > 1e-3  # it moved: about the hinge axis only
    pin.framesForwardKinematics(model, d, res.q[-1])
    Y = d.oMf[model.getFrameId("tool0")]
    assert np.abs(Y.rotation[:, 0] - X.rotation[:, 0]).max() < 1e-8  # the hinge axis kept its direction
    assert np.abs(Y.translation - X.translation).max() < 1e-8
    assert np.abs(Y.rotation[:, 2] - X.rotation[:, 2]).max() > 1e-3


def test_compiled_axis_alignment_matches_the_pinocchio_path():
    """AXIS_ALIGNMENT in the compiled tree (two moving frames; a frame against the world, with a
    PointFixed: a compiled hinge to the world) equals the Pinocchio path to round-off."""
    from conmech._jit import tree
    from conmech.backends.pinocchio import AxisAlignment, PointFixed, load_example_robot

    model = load_example_robot("ur5")
    rng = np.random.default_rng(9)
    for cons in ([AxisAlignment("forearm_link", "wrist_3_link", (0.3, -0.2, 0.9), (0.0, 1.0, 0.0))],
                 [PointFixed("tool0", [0.4, 0.1, 0.3]), AxisAlignment("tool0", "universe", (1, 0, 0), (0, 0.6, 0.8))]):
        system = PinocchioSystem(model, cons)
        assert system.tree_parameters() is not None
        for _ in range(4):
            q, v = rng.uniform(-2, 2, 6), rng.normal(size=6)
            for a, b in zip(system.dynamics_terms(q, v), system.pinocchio_dynamics_terms(q, v)):
                assert np.abs(a - b).max() <= 1e-12 * max(1.0, np.abs(b).max())
            H = np.empty(system.k)
            tree.tree_residual(q, system.tree_parameters(), H)
            assert np.abs(H - system.constraint_residual(q)).max() < 1e-14


def test_compiled_axis_alignment_and_loops_on_prismatic_branches_and_rotated_frames():
    """A branched tree of prismatic and unaligned joints with randomly placed (rotated) frames,
    a frame on the world among them: the compiled AXIS_ALIGNMENT, LOOP_CONNECT and LOOP_WELD equal
    the Pinocchio path (and the first two finite differences of H anywhere; a weld's rows are
    its derivatives only where H = 0)."""
    from conmech._jit import tree
    from conmech.backends.pinocchio import AxisAlignment

    pin.seed(3)
    rng = np.random.default_rng(3)
    m = pin.Model()

    def unit(x):
        return np.asarray(x, float) / np.linalg.norm(x)

    joints = [(0, pin.JointModelPZ()), (1, pin.JointModelRevoluteUnaligned(unit([0.3, -0.5, 0.8]))),
              (2, pin.JointModelPrismaticUnaligned(unit([0.0, 0.6, 0.8]))), (3, pin.JointModelRX()),
              (1, pin.JointModelRevoluteUnaligned(unit([-0.7, 0.2, 0.4]))), (5, pin.JointModelPY())]
    for i, (parent, jm) in enumerate(joints):
        j = m.addJoint(parent, jm, pin.SE3.Random(), f"j{i + 1}")
        m.appendBodyToJoint(j, pin.Inertia.Random(), pin.SE3.Identity())
        m.addFrame(pin.Frame(f"f{i + 1}", j, pin.SE3.Random(), pin.FrameType.OP_FRAME))
    m.addFrame(pin.Frame("f_world", 0, pin.SE3.Random(), pin.FrameType.OP_FRAME))
    for cons in ([AxisAlignment("f3", "f6", (0.3, -0.2, 0.9), (0.1, 1.0, 0.2))],
                 [AxisAlignment("f4", "f1", (1, 0, 0), (0, 0.6, 0.8))],
                 [AxisAlignment("f1", "f5", (0, 0, 1), (1, 1, 0))],
                 [AxisAlignment("f4", "f_world", (0, 1, 0), (0.3, 0.3, 0.9))],
                 [LoopConnect("f4", "f6", (0.1, 0.0, -0.2)), AxisAlignment("f4", "f6", (1, 0, 0), (0, 1, 0))],
                 [LoopWeld("f3", "f6", pin.SE3.Random())]):
        system = PinocchioSystem(m, cons)
        p = system.tree_parameters()
        assert p is not None
        for _ in range(5):
            q, v, a = rng.normal(size=6), 2.0 * rng.normal(size=6), rng.normal(size=6)
            for x, y in zip(system.dynamics_terms(q, v), system.pinocchio_dynamics_terms(q, v)):
                assert np.abs(x - y).max() <= 1e-12 * max(1.0, np.abs(y).max())
            H = np.empty(system.k)
            tree.tree_residual(q, p, H)
            assert np.abs(H - system.constraint_residual(q)).max() < 1e-14
            if not isinstance(cons[0], LoopWeld):
                e1, e2 = _fd_check(system, q, v, a)
                assert e1 < 1e-5 and e2 < 1e-4, (e1, e2)


def test_rotation_log_of_the_tree_kernels_inverts_the_exponential():
    """The compiled weld residual's rotation log: exp(log R) = R from 0 to pi (near-pi branch
    included), |log R| = the angle."""
    from conmech._jit.tree import rotation_log

    u = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    for th in (0.0, 1e-7, 1e-3, 0.3, 2.0, 3.0, np.pi - 1e-5, np.pi):
        R = pin.exp3(th * u)
        w = np.empty(3)
        rotation_log(R, w)
        assert np.abs(pin.exp3(w) - R).max() < 1e-9 and abs(np.linalg.norm(w) - th) < 1e-6


def test_compiled_min_norm_step_on_the_delta_equals_the_per_call_step(delta):
    """The min-norm controller's one-kernel sample on the Delta (the compiled tree with its loop
    closures and the frame chart in one pass) gives the per-call path's torques."""
    from conmech.backends.delta import DELTA_TASK
    from conmech.backends.frame_chart import FrameTaskChart
    from conmech.control.redundant import MinimalNormTorqueController

    chart = FrameTaskChart(delta, DELTA_TASK)
    ref = cm.ConstantReference(P0 + np.array([0.01, -0.02, 0.03]))
    fast = MinimalNormTorqueController(delta, chart, 100.0, 20.0, ref)
    slow = MinimalNormTorqueController(delta, FrameTaskChart(delta, DELTA_TASK), 100.0, 20.0, ref, compiled=False)
    assert fast.describe()["compiled_sample"] and not slow.describe()["compiled_sample"]
    rng = np.random.default_rng(10)
    for x in ([0.02, 0.01, -0.03], [-0.05, 0.04, 0.02]):
        q = delta_configuration(GEOM, P0 + np.array(x))
        v = _tangent(delta, q, rng)
        a, b = fast(0.0, q, v), slow(0.0, q, v)
        assert np.abs(a - b).max() <= 1e-10 * max(1.0, np.abs(b).max()) and np.abs(b).max() > 0.1


def test_compiled_psi_is_the_per_call_newton(delta):
    """FrameTaskChart.psi on the Delta: the Newton iteration (one kernel, frame_task_psi) on the
    compiled tree and its Python form on Pinocchio's terms reach the same configuration along the
    platform's workspace (1e-10), on the loop closures (|H| <= 1e-11) with s(q) = phi, and at the
    closed-form configuration (delta_configuration) where it is unique; both refuse a
    platform position out of reach with a ChartDomainError."""
    from conmech.backends.delta import DELTA_TASK
    from conmech.backends.frame_chart import FrameTaskChart
    from conmech.errors import ChartDomainError, NonFiniteError

    q0 = delta_configuration(GEOM, P0)
    fast = FrameTaskChart(delta, DELTA_TASK, seed=q0)
    slow = FrameTaskChart(delta, DELTA_TASK, seed=q0, compiled=False)
    phi0 = fast.inverse(q0)
    for d in ([0.0, 0.0, 0.0], [0.03, -0.02, 0.01], [-0.05, 0.04, -0.03], [0.0, 0.06, 0.02]):
        phi = phi0 + np.array(d)
        qf, qs = fast.psi(phi), slow.psi(phi)
        assert np.abs(qf - qs).max() <= 1e-10
        assert np.abs(delta.constraint_residual(qf)).max() <= 1e-11
        assert np.abs(fast.inverse(qf) - phi).max() <= 1e-11
        assert np.abs(qf - delta_configuration(GEOM, P0 + np.array(d))).max() <= 1e-9
    for chart in (fast, slow):
        with pytest.raises(ChartDomainError):
            chart.psi(phi0 + np.array([0.0, 0.0, -5.0]))  # 5 m below: no configuration reaches it
        with pytest.raises(NonFiniteError, match="phi"):
            chart.psi(phi0 + np.array([0.0, 0.0, np.nan]))
    from conmech._jit.tree import tree_retract
    from conmech.backends.frame_chart import frame_task_newton_tree, frame_task_psi

    # a NaN anywhere in the residual sticks (the kernel alone, past the boundary's check)
    kern = delta.tree_kernel(frame_task_psi.specialize(task_newton_terms=frame_task_newton_tree,
                                                       task_retract=tree_retract))
    cp = fast.model_and_chart_kernel(delta)[1]  # (cond_max, 0, the task rows)
    for bad in range(3):
        phi = phi0.copy()
        phi[bad] = np.nan
        q, info = q0.copy(), np.empty(2)
        st = kern(q, phi, delta.n, delta.tree_parameters(), cp, np.zeros(3), 1e-12, 50, info)
        assert st != 0 and np.isnan(info[1])
