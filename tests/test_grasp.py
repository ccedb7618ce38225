"""Grasping (the paper's third class): the grasp matrix and hand Jacobian, the internal forces, the
manipulation law and the dual-arm scene on conmech's plant and on MuJoCo."""

import numpy as np
import pytest

import conmech
from conmech.control.grasp import friction_cone_margins, grasp_law, grasp_matrices, split_forces
from conmech.errors import ShapeError


def _law(M, h, A, a, act, lam_d, *, lam_meas=None, integral=None, KI=None, dt=0.0):
    n, k = M.shape[0], A.shape[0]
    act = np.asarray(act, np.int64)
    pas = np.setdiff1d(np.arange(n), act).astype(np.int64)
    tau_a, lam, newint, E, info = np.empty(act.size), np.empty(k), np.empty(k), np.empty((k, k)), np.empty(4)
    grasp_law(M, h, A, a, act, pas, lam_d, lam_d if lam_meas is None else lam_meas,
              np.zeros(k) if integral is None else integral, np.zeros((k, k)) if KI is None else KI, dt, 1e-12,
              tau_a, lam, newint, E, info)
    return tau_a, lam, newint, E[:, :int(info[2])], info


def test_two_hands_squeezing_a_block_on_a_line_closed_form():
    """Two hands x1, x2 holding a block xb on a line (x1 - xb = 0, x2 - xb = 0): G = [1, 1], the
    internal force is the squeeze (1, -1)/sqrt(2), and the torques are the closed form of
    m_i a + lam_i = tau_i, -lam_1 - lam_2 = m_b (a + g) with lam_1 - lam_2 set by the command."""
    m1, m2, mb, g, a, s = 1.5, 2.5, 3.0, 9.81, 0.7, 20.0
    M = np.diag([m1, m2, mb])
    h = np.array([0.0, 0.0, mb * g])
    A = np.array([[1.0, 0.0, -1.0], [0.0, 1.0, -1.0]])
    lam_d = np.array([-s, s])  # the block gets +s from hand 1, -s from hand 2
    tau_a, lam, _, E, info = _law(M, h, A, np.full(3, a), [0, 1], lam_d)
    fb = mb * (a + g)
    lam_exact = np.array([-fb / 2 - s, -fb / 2 + s])
    assert np.allclose(lam, lam_exact, rtol=0, atol=1e-12)
    assert np.allclose(tau_a, [m1 * a - lam_exact[0], m2 * a - lam_exact[1]], rtol=0, atol=1e-12)
    assert int(info[0]) == 1 and int(info[2]) == 1 and info[1] < 1e-12
    assert np.allclose(np.abs(E[:, 0]), [2 ** -0.5, 2 ** -0.5], atol=1e-15) and E[0, 0] * E[1, 0] < 0
    gm = grasp_matrices(A, [2])
    assert np.allclose(gm.G, [[1.0, 1.0]]) and np.allclose(gm.J_h, A[:, :2]) and gm.rank == 1
    man, internal = split_forces(gm, lam_exact)
    assert np.allclose(internal, [-s, s], atol=1e-12) and abs(gm.G @ internal).max() < 1e-13
    assert np.allclose(man + internal, lam_exact, atol=1e-14)


def test_law_integral_and_the_python_backend():
    """The internal-force integral moves the command by -K_I int E E^T (lam_meas - lam_d) dt (the
    manipulating part of the measured error is not integrated), and the same source run as plain
    Python gives the same numbers."""
    rng = np.random.default_rng(3)
    n, k = 5, 3
    B = rng.normal(size=(n, n))
    M = B @ B.T + n * np.eye(n)
    h, a = rng.normal(size=n), rng.normal(size=n)
    A = rng.normal(size=(k, n))
    act = [0, 1, 2]  # 2 passive coordinates, 3 rows: one internal direction
    lam_d, lam_meas = rng.normal(size=k), rng.normal(size=k)
    KI = 4.0 * np.eye(k)
    out = _law(M, h, A, a, act, lam_d, lam_meas=lam_meas, KI=KI, dt=0.01)
    E = out[3]
    assert E.shape == (k, 1)
    assert np.allclose(out[2], E @ E.T @ (lam_meas - lam_d) * 0.01, atol=1e-14)
    base = _law(M, h, A, a, act, lam_d)
    assert np.allclose(out[1] - base[1], -E @ E.T @ (KI @ out[2]), atol=1e-13)
    with conmech.backend("python"):
        py = _law(M, h, A, a, act, lam_d, lam_meas=lam_meas, KI=KI, dt=0.01)
    for x, y in zip(out[:3], py[:3]):
        assert np.allclose(x, y, rtol=0, atol=1e-12)
    tau = np.zeros(n)
    tau[act] = out[0]
    assert np.allclose(M @ a + h, tau + A.T @ out[1], atol=1e-11)  # the pair (a, lam) solves eq. 4


def test_friction_cone_margins():
    f = np.array([[0.0, 0.0, 10.0], [3.0, 4.0, 10.0], [0.0, 0.0, -1.0]])
    nrm = np.array([[0.0, 0.0, 2.0], [0.0, 0.0, 1.0], [0.0, 0.0, 1.0]])
    assert np.allclose(friction_cone_margins(f, nrm, 0.5), [5.0, 0.0, -0.5], atol=1e-15)
    assert np.allclose(friction_cone_margins(f, nrm, [0.8, 0.6, 0.0]), [8.0, 1.0, 0.0], atol=1e-15)
    with pytest.raises(ValueError, match="mu"):
        friction_cone_margins(f, nrm, -0.1)
    with pytest.raises(ValueError, match="non-zero"):
        friction_cone_margins(f, np.zeros((3, 3)), 0.5)
    with pytest.raises(ShapeError):
        friction_cone_margins(f, nrm[:2], 0.5)


# -- the dual-arm scene (Pinocchio and MuJoCo) --------------------------------------------------
@pytest.fixture(scope="module")
def scene():
    pytest.importorskip("pinocchio")
    pytest.importorskip("mujoco")
    from conmech.backends.dual_arm import DUAL_ARM_TASK, DualArmBox
    from conmech.backends.frame_chart import FrameTaskChart

    s = DualArmBox()
    return s, FrameTaskChart(s, DUAL_ARM_TASK, seed=s.posture)


PHI = np.array([0.05, -0.1, 0.08, 0.1, -0.05, 0.2])
SQUEEZE = np.array([-30.0, 0, 0, 0, 0, 0, 30.0, 0, 0, 0, 0, 0])


def test_grasp_matrix_and_hand_jacobian_against_finite_differences(scene):
    """G = -dH/dq_box^T and J_h = dH/dq_arms by central differences of the welds' residual at a
    grasped configuration; J_h qdot_h = G^T nu along the chart's velocities; 6 internal forces,
    orthonormal, doing no work on the box (G E = 0), the squeeze among them."""
    s, ch = scene
    q = ch.psi(PHI)
    g = grasp_matrices(s.constraint_jacobian(q), s.object_coordinates)
    eps = 1e-6
    D = np.column_stack([(s.constraint_residual(q + eps * e) - s.constraint_residual(q - eps * e)) / (2 * eps)
                         for e in np.eye(s.n)])
    assert np.abs(g.G + D[:, s.object_coordinates].T).max() < 1e-8
    assert np.abs(g.J_h - D[:, g.hand_coordinates]).max() < 1e-8
    v = ch.jacobian(PHI) @ np.random.default_rng(0).normal(size=6)
    assert np.abs(g.J_h @ v[g.hand_coordinates] - g.G.T @ v[s.object_coordinates]).max() < 1e-12
    E = g.internal
    assert E.shape == (12, 6) and g.rank == 6
    assert np.abs(E.T @ E - np.eye(6)).max() < 1e-13
    assert np.abs(g.G @ E).max() < 1e-13
    _, internal = split_forces(g, SQUEEZE)
    assert np.abs(internal - SQUEEZE).max() < 1e-12


def test_grasp_law_is_exact_on_the_model(scene):
    """The torques of the law, applied to eq. 4 at a moving state: the box accelerates as commanded
    (the pose error obeys eq. 22 sample by sample) and the plant's internal force is the squeeze;
    the box's joints get no torque."""
    from conmech.control.grasp import GraspController
    from conmech.control.interface import Measurement
    from conmech.control.reference import HarmonicReference

    s, ch = scene
    ref = HarmonicReference(PHI, [0.05, 0.05, 0.05, 0.1, 0.1, 0.1], [1.0, 2.0, 1.5, 1.0, 0.5, 2.0], np.zeros(6))
    ctrl = GraspController(s, ch, 100.0, 20.0, ref, internal_force=SQUEEZE)
    slow = GraspController(s, ch, 100.0, 20.0, ref, internal_force=SQUEEZE, compiled=False)
    assert ctrl.compiled_sample and not slow.compiled_sample
    q = ch.psi(PHI + 0.01)
    v = ch.jacobian(PHI + 0.01) @ np.full(6, 0.2)
    f = s.constraint_jacobian(q).T @ np.random.default_rng(1).normal(size=12)
    meas = Measurement(0.0, f)
    tau = ctrl(0.0, q, v, meas)
    assert np.abs(tau - slow(0.0, q, v, meas)).max() < 1e-9 * np.abs(tau).max()
    assert np.all(tau[s.object_coordinates] == 0.0)
    fd = s.forward_dynamics(q, v, tau)
    cs = ch.evaluate(q, v)
    r = ref(0.0)
    acc = r.acc - 20.0 * (cs.phidot - r.vel) - 100.0 * (cs.phi - r.pos)
    a = cs.J @ acc + cs.jdot_phidot
    assert np.abs(fd.qdd - a).max() < 1e-8 * np.abs(a).max()
    g = grasp_matrices(s.constraint_jacobian(q), s.object_coordinates)
    assert np.abs(split_forces(g, fd.lam)[1] - SQUEEZE).max() < 1e-8


def test_mjcf_plant_reads_the_welds(scene):
    """MuJoCo's generalized weld force at a grasped state equals conmech's A^T lam under the same
    torques up to MuJoCo's weld softness — the difference shrinks tenfold from impedance 0.999 to
    0.9999 (MuJoCo's largest: 1.8 % left, A M^-1 A^T has condition 1.9e3 here) — and its weld
    errors vanish there."""
    from conmech.backends.dual_arm import dual_arm_box_mjcf
    from conmech.backends.mujoco import MjcfPlant

    s, ch = scene
    q = ch.psi(PHI)
    v = ch.jacobian(PHI) @ np.full(6, 0.1)
    tau = np.zeros(18)
    tau[s.actuated] = np.random.default_rng(2).normal(size=12)
    fd = s.forward_dynamics(q, v, tau)
    conmech_force = s.constraint_jacobian(q).T @ fd.lam
    errors = []
    for d in (0.999, 0.9999):
        plant = MjcfPlant(dual_arm_box_mjcf(solimp=(d, d, 0.001, 0.5, 2.0)))
        assert plant.k == 12
        plant.acceleration(q, v, tau)
        c = plant.contact()
        assert c.n_contacts == 12 and np.abs(c.residual).max() < 1e-12
        errors.append(np.abs(c.force - conmech_force).max() / np.abs(conmech_force).max())
    assert errors[1] < 3e-2 and 5.0 < errors[0] / errors[1] < 15.0


def test_box_error_follows_eq22_as_the_period_shrinks():
    """On conmech's plant, the box's pose error from a 1 cm offset at rest follows eq. 22 up to the
    zero-order hold: the deviation is proportional to the control period."""
    pytest.importorskip("pinocchio")
    pytest.importorskip("mujoco")
    from conmech.examples.base import eq22_deviation
    from conmech.scenario import builtin
    from conmech.scenario.build import simulate_scenario

    devs = []
    for period in (0.001, 0.0005):
        sc = builtin("dual-arm-box").with_overrides(["duration=0.3", f"control.period={period!r}"])
        res = simulate_scenario(sc)
        devs.append(eq22_deviation(sc, res)[1])
        assert res.metrics()["constraint_violation_max"] < 1e-10
    assert devs[0] < 2e-2 and 1.9 < devs[0] / devs[1] < 2.1


@pytest.mark.slow
def test_dual_arm_box_example_meets_its_targets(tmp_path):
    pytest.importorskip("pinocchio")
    pytest.importorskip("mujoco")
    from conmech.examples import run_example

    out = run_example("dual-arm-box", out=tmp_path, plot=False)
    m = out.metrics
    failed = {k: v for k, v in m["targets"].items() if not v["pass"]}
    assert not failed, failed
    assert m["internal_force_dimension"] == 6
    assert abs(m["mujoco_squeeze_force_mean_after_transient"] - 30.0) < 0.3
