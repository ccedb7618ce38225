"""Grasping (the paper's third class): the grasp matrix and hand Jacobian, the internal forces, the
manipulation law and the dual-arm scene on conmech's plant and on MuJoCo."""

import warnings

import numpy as np
import pytest

import conmech
from conmech.control.grasp import friction_cone_margins, grasp_law, grasp_matrices, split_forces
from conmech.errors import NonFiniteError, ShapeError


def _law(M, h, A, a, act, lam_d, *, lam_meas=None, integral=None, KI=None, dt=0.0):
    n, k = M.shape[0], A.shape[0]
    act = np.asarray(act, np.int64)
    pas = np.setdiff1d(np.arange(n), act).astype(np.int64)
    tau_a, lam, lam_int, newint = np.empty(act.size), np.empty(k), np.empty(k), np.empty(k)
    E, info = np.empty((k, k)), np.empty(5)
    grasp_law(M, h, A, a, act, pas, lam_d, lam_d, lam_d if lam_meas is None else lam_meas,
              np.zeros(k) if integral is None else integral, np.zeros((k, k)) if KI is None else KI, dt, 1e-12,
              tau_a, lam, lam_int, newint, E, info)
    assert np.allclose(E[:, :int(info[2])] @ (E[:, :int(info[2])].T @ lam), lam_int, atol=1e-12)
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
    big = friction_cone_margins(f, 1e200 * nrm, 0.5)  # the normals are scaled before their length is formed
    assert np.allclose(big, [5.0, 0.0, -0.5], atol=1e-15)


# -- three point fingers holding a ball's centre: friction cones, the controller's boundary ---------
MB, MF, GRAV, R_BALL, MU = 1.0, 0.2, 9.81, 0.05, 0.5
AZ = 2 * np.pi * np.arange(3) / 3
OFFSETS = R_BALL * np.column_stack((np.cos(AZ), np.sin(AZ), np.zeros(3)))  # finger minus ball centre


@pytest.fixture(scope="module")
def point_grasp():
    """Three actuated point masses (9 coordinates) holding a point object (3 passive coordinates)
    by 3-D point contacts at 120 degrees in a horizontal plane: k = 9, 6 internal forces, among
    them the radial squeeze; gravity along -z is held by friction alone."""
    import sympy as sp

    q = sp.symbols("x1 y1 z1 x2 y2 z2 x3 y3 z3 xb yb zb")
    X = sp.symbols("X Y Z")
    M = sp.diag(*([MF] * 9 + [MB] * 3))
    V = GRAV * (MF * (q[2] + q[5] + q[8]) + MB * q[11])
    H = [q[3 * i + j] - q[9 + j] - float(OFFSETS[i, j]) for i in range(3) for j in range(3)]
    sys_ = conmech.SymbolicSystem(q, mass_matrix=M, potential=V, holonomic=H, name="three point fingers")
    psi = [X[j] + float(OFFSETS[i, j]) for i in range(3) for j in range(3)] + list(X)
    chart = conmech.SymbolicChart(X, psi, q=q, inverse=q[9:], name="object position")
    return sys_, chart


def _normals(q):
    return -OFFSETS / R_BALL  # inward, constant for a translating object


def _grasp_ctrl(point_grasp, s0=1.0, **kw):
    from conmech.control.grasp import FrictionCones, GraspController
    from conmech.control.reference import ConstantReference

    sys_, chart = point_grasp
    lam_d = (s0 * OFFSETS / R_BALL).ravel()  # lam = -f: a radial push of s0 [N] on the object per finger
    return GraspController(sys_, chart, 100.0, 20.0, ConstantReference([0.0, 0.0, 0.0]), internal_force=lam_d,
                           actuated=list(range(9)), cones=FrictionCones(_normals, MU, min_margin=0.1), **kw)


def test_least_squeeze_keeps_the_contacts_in_their_cones(point_grasp):
    """At rest each contact carries m_b g / 3 of tangential force: a radial squeeze s0 has margin
    mu s0 - m_b g / 3 < 0.1 N, and the controller scales it by the closed form
    1 + s = (m_b g / 3 + 0.1) / (mu s0); the torques realize the scaled force on eq. 4."""
    from conmech.control.interface import Measurement
    from conmech.errors import FrictionConeError, FrictionConeWarning

    sys_, chart = point_grasp
    q, v = chart.psi(np.zeros(3)), np.zeros(12)
    meas = Measurement(0.0, np.zeros(12))
    ctrl = _grasp_ctrl(point_grasp)
    tau = ctrl(0.0, q, v, meas)
    sig = ctrl.signals()
    s_exact = (MB * GRAV / 3 + 0.1) / (MU * 1.0) - 1.0
    assert abs(sig["squeeze"] - s_exact) < 1e-7 * s_exact
    assert np.all(np.abs(sig["cone_margin"] - 0.1) < 1e-6)
    tm = sys_.terms(q, v)
    fd = conmech.constrained_dynamics(tm.M, tm.C + tm.N, tm.A, tm.b, tau)
    assert np.abs(fd.qdd).max() < 1e-9  # the object and fingers stay at rest
    assert np.abs(fd.lam - sig["lam_cmd"]).max() < 1e-9
    f_obj = -fd.lam.reshape(3, 3)
    radial = np.einsum("ij,ij->i", f_obj, _normals(q))
    assert np.allclose(radial, (1 + s_exact) * 1.0, atol=1e-7) and np.allclose(f_obj[:, 2], MB * GRAV / 3)
    # a squeeze inside the cones is left alone
    firm = _grasp_ctrl(point_grasp, s0=10.0)
    firm(0.0, q, v, meas)
    assert firm.signals()["squeeze"] == 0.0 and np.all(firm.signals()["cone_margin"] > 0.1)
    # refused, warned (once per excursion), or unreachable within max_squeeze
    with pytest.raises(FrictionConeError, match="friction cone"):
        _grasp_ctrl(point_grasp, on_cone="raise")(0.0, q, v, meas)
    warn = _grasp_ctrl(point_grasp, on_cone="warn")
    with pytest.warns(FrictionConeWarning, match="contact"):
        warn(0.0, q, v, meas)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        warn(0.001, q, v, Measurement(0.001, np.zeros(12)))
        assert warn.signals()["cone_margin"].min() < 0.0
    short = _grasp_ctrl(point_grasp, max_squeeze=2.0)
    with pytest.warns(FrictionConeWarning, match="no squeeze up to 2"):
        short(0.0, q, v, meas)
    assert short.signals()["squeeze"] == 0.0


def test_squeeze_does_not_wind_up_the_integral(point_grasp):
    """With K_I > 0 and the cones squeezing, the measured internal force (the plant's, on the exact
    model at rest) is what the squeezed command asked for: the integral stays zero and the squeeze
    constant over the samples, and the reported desired internal force includes it."""
    from conmech.control.interface import Measurement

    sys_, chart = point_grasp
    q, v = chart.psi(np.zeros(3)), np.zeros(12)
    ctrl = _grasp_ctrl(point_grasp, KI=50.0)
    f, squeezes = np.zeros(12), []
    for i in range(20):
        t = 0.001 * i
        tau = ctrl(t, q, v, Measurement(t, f))
        tm = sys_.terms(q, v)
        fd = conmech.constrained_dynamics(tm.M, tm.C + tm.N, tm.A, tm.b, tau)
        f = tm.A.T @ fd.lam  # an exact force sensor on the exact plant
        squeezes.append(ctrl.signals()["squeeze"])
    assert np.abs(ctrl.integral).max() < 1e-9
    assert max(squeezes) - min(squeezes) < 1e-9 and squeezes[0] > 1.0
    sig = ctrl.signals()
    assert np.abs(sig["lam_int_error"]).max() < 1e-9
    assert np.allclose(np.einsum("ij,ij->i", sig["lam_int_d"].reshape(3, 3), OFFSETS / R_BALL),
                       1.0 + squeezes[-1], atol=1e-8)


def test_friction_cones_validate_at_construction(point_grasp):
    from conmech.control.grasp import FrictionCones

    with pytest.raises(ValueError, match="mu"):
        FrictionCones(_normals, -0.5)
    with pytest.raises(ValueError, match="3 apart"):
        FrictionCones(_normals, 0.5, rows=(0, 2, 6))
    with pytest.raises(ValueError, match="an int"):
        FrictionCones(_normals, 0.5, rows=(0.0, 3.5, 6.0))
    with pytest.raises(ShapeError, match="mu"):
        _grasp_ctrl_with(point_grasp, FrictionCones(_normals, (0.5, 0.5)))
    with pytest.raises(ValueError, match="within the 9 constraint rows"):
        _grasp_ctrl_with(point_grasp, FrictionCones(_normals, 0.5, rows=(0, 3, 7)))
    cones = FrictionCones(_normals, [0.5, 0.6, 0.7], rows=[0, 3, 6])
    assert cones.mu == (0.5, 0.6, 0.7) and cones.rows == (0, 3, 6)  # stored immutable
    lam = np.zeros(9)
    lam[[2, 5, 8]] = -1.0  # 1 N along z on the object at each contact
    assert np.allclose(cones.margins(None, lam, np.tile([0.0, 0.0, 1.0], (3, 1))), [0.5, 0.6, 0.7], atol=1e-15)
    lam[4] = np.nan  # a non-finite force is an error, not a NaN margin that passes every test
    with pytest.raises(NonFiniteError, match="not finite"):
        cones.margins(None, lam, np.tile([0.0, 0.0, 1.0], (3, 1)))
    with pytest.raises(ShapeError, match="vector"):
        cones.margins(None, np.zeros((9, 1)), np.tile([0.0, 0.0, 1.0], (3, 1)))


def _grasp_ctrl_with(point_grasp, cones):
    from conmech.control.grasp import GraspController
    from conmech.control.reference import ConstantReference

    sys_, chart = point_grasp
    return GraspController(sys_, chart, 100.0, 20.0, ConstantReference([0.0, 0.0, 0.0]),
                           internal_force=np.zeros(9), actuated=list(range(9)), cones=cones)


def test_refused_samples_leave_no_trace(point_grasp):
    """A sample refused by the friction-cone check (on_cone='raise') changes neither the integral
    nor the clock: the next sample may be earlier than the refused one."""
    from conmech.control.interface import Measurement
    from conmech.errors import FrictionConeError

    sys_, chart = point_grasp
    q, v = chart.psi(np.zeros(3)), np.zeros(12)
    f = sys_.constraint_jacobian(q).T @ np.ones(9)
    firm = _grasp_ctrl(point_grasp, s0=10.0, KI=5.0, on_cone="raise")
    firm(0.0, q, v, Measurement(0.0, f))
    firm(0.01, q, v, Measurement(0.01, f))
    before = firm.integral.copy()
    assert np.abs(before).max() > 0.0
    # a sensed squeeze 50 times the desired one: the integral turns the command into a pull
    lam_d = (10.0 * OFFSETS / R_BALL).ravel()
    with pytest.raises(FrictionConeError):
        firm(1.0, q, v, Measurement(1.0, sys_.constraint_jacobian(q).T @ (50.0 * lam_d)))
    assert np.array_equal(firm.integral, before)
    firm(0.02, q, v, Measurement(0.02, f))  # the clock is still at 0.01 s


def test_grasp_controller_raises_or_warns_on_a_weak_grasp():
    """Two hands on a line hold an object with two coordinates; the second hand touches it through
    eps * y_b. eps = 1e-9: the grasp is near-singular (|R_ll| / |R_00| ~ 1e-9 < conditioning_tol);
    eps = 0: A_p has lost rank and a commanded motion in y cannot be produced (the residual test)."""
    import sympy as sp

    from conmech.control.grasp import GraspController
    from conmech.control.interface import Measurement
    from conmech.control.reference import FunctionReference
    from conmech.errors import ActuatorSingularityError, ActuatorSingularityWarning

    ref = FunctionReference(lambda t: np.array([0.0, 0.01 * t * t]), lambda t: np.array([0.0, 0.02 * t]),
                            lambda t: np.array([0.0, 0.02]))
    x1, x2, xb, yb = q = sp.symbols("x1 x2 xb yb")
    X, Y = sp.symbols("X Y")
    for eps, match in ((1e-9, "near-singular"), (0.0, "cannot produce")):
        sys_ = conmech.SymbolicSystem(q, mass_matrix=sp.eye(4), holonomic=[x1 - xb, x2 - xb - eps * yb])
        chart = conmech.SymbolicChart([X, Y], [X, X + eps * Y, X, Y], q=q, inverse=[xb, yb])
        kw = dict(internal_force=np.zeros(2), actuated=[0, 1], conditioning_tol=1e-6)
        qq, v = chart.psi(np.zeros(2)), np.zeros(4)
        with pytest.raises(ActuatorSingularityError, match=match):
            GraspController(sys_, chart, 1.0, 2.0, ref, **kw)(0.0, qq, v, Measurement(0.0, np.zeros(4)))
        weak = GraspController(sys_, chart, 1.0, 2.0, ref, on_singular="warn", **kw)
        with pytest.warns(ActuatorSingularityWarning, match=match):
            weak(0.0, qq, v, Measurement(0.0, np.zeros(4)))
        assert weak.signals()["grasp_conditioning"] < 1e-6
    ok = GraspController(sys_, chart, 1.0, 2.0, ref, internal_force=lambda t, c=np.zeros(2): c, actuated=[0, 1],
                         on_singular="warn")  # a closure with a default: called as f(t)
    assert ok.describe()["conditioning_tol"] == 1e-8


def test_grasp_controller_refuses_bad_input_at_the_boundary(point_grasp):
    """Wrong shapes and non-finite values of the internal-force function or the sensed force, and
    a clock that runs backwards, are refused with the argument named; a refused sample changes
    neither the integral nor the clock."""
    from conmech.control.grasp import GraspController
    from conmech.control.interface import Measurement
    from conmech.control.reference import ConstantReference
    from conmech.errors import NonFiniteError

    sys_, chart = point_grasp
    q, v = chart.psi(np.zeros(3)), np.zeros(12)
    lam_d = (10.0 * OFFSETS / R_BALL).ravel()

    def ctrl(f, **kw):
        return GraspController(sys_, chart, 100.0, 20.0, ConstantReference([0.0, 0.0, 0.0]), internal_force=f,
                               actuated=list(range(9)), **kw)

    with pytest.raises(ShapeError, match="internal_force"):
        ctrl(np.ones(8))
    late = ctrl(lambda t: lam_d if t < 0.5 else np.ones(8))
    late(0.0, q, v, Measurement(0.0, np.zeros(12)))
    with pytest.raises(ShapeError, match="internal_force at t = 0.6"):
        late(0.6, q, v, Measurement(0.6, np.zeros(12)))
    nan = ctrl(lambda t, q: lam_d * (np.nan if t > 0.5 else 1.0))  # a function of (t, q)
    with pytest.raises(NonFiniteError, match="internal_force"):
        nan(0.6, q, v, Measurement(0.6, np.zeros(12)))
    c = ctrl(lam_d, KI=5.0)
    with pytest.raises(ShapeError, match="measurement.force"):
        c(0.0, q, v, Measurement(0.0, np.zeros(9)))
    with pytest.raises(NonFiniteError, match="measurement.force"):
        c(0.0, q, v, Measurement(0.0, np.full(12, np.nan)))
    f = sys_.constraint_jacobian(q).T @ np.ones(9)
    c(0.0, q, v, Measurement(0.0, f))
    c(0.01, q, v, Measurement(0.01, f))
    before = c.integral.copy()
    with pytest.raises(ValueError, match="earlier than the previous sample"):
        c(0.005, q, v, Measurement(0.005, f))
    assert np.array_equal(c.integral, before)
    c.reset()
    c(0.0, q, v, Measurement(0.0, f))  # a new run after reset
    with pytest.raises(ValueError, match="conditioning_tol"):
        ctrl(lam_d, conditioning_tol=1.5)


def test_integral_compiled_and_per_call_agree(point_grasp):
    """With K_I > 0 over several samples of a moving state, the compiled sample and the per-call
    path give the same torques and integrals (the compiled path here: the symbolic model's kernel)."""
    from conmech.control.grasp import GraspController
    from conmech.control.interface import Measurement
    from conmech.control.reference import FunctionReference

    sys_, chart = point_grasp
    ref = FunctionReference(lambda t: 0.01 * np.array([np.sin(t), np.cos(t), t]),
                            lambda t: 0.01 * np.array([np.cos(t), -np.sin(t), 1.0]),
                            lambda t: 0.01 * np.array([-np.sin(t), -np.cos(t), 0.0]))
    lam_d = (10.0 * OFFSETS / R_BALL).ravel()
    kw = dict(internal_force=lam_d, actuated=list(range(9)), KI=3.0)
    fast = GraspController(sys_, chart, 100.0, 20.0, ref, **kw)
    slow = GraspController(sys_, chart, 100.0, 20.0, ref, compiled=False, **kw)
    assert fast.compiled_sample and not slow.compiled_sample
    rng = np.random.default_rng(5)
    for i in range(5):
        t = 0.01 * i
        q = chart.psi(ref(t).pos + 1e-3 * rng.normal(size=3))
        v = chart.jacobian(ref(t).pos) @ rng.normal(size=3) * 0.1
        f = sys_.constraint_jacobian(q).T @ (lam_d + rng.normal(size=9))
        a, b = fast(t, q, v, Measurement(t, f)), slow(t, q, v, Measurement(t, f))
        assert np.abs(a - b).max() < 1e-10 * np.abs(a).max()
    assert np.abs(fast.integral).max() > 1e-3
    assert np.abs(fast.integral - slow.integral).max() < 1e-12
    E = grasp_matrices(sys_.constraint_jacobian(q), list(range(9, 12))).internal
    assert np.abs(E @ (E.T @ fast.integral) - fast.integral).max() < 1e-12  # integral stays internal


def test_grasp_law_reports_the_conditioning_of_the_grasp():
    """info[4] = |R_rr| / |R_00| of the pivoted QR of A_p: 1e-9 for a nearly-free object direction,
    and the manipulating force grows as its inverse."""
    M, h, a = np.eye(4), np.zeros(4), np.array([0.0, 0.0, 1.0, 1.0])
    A = np.array([[1.0, 0.0, -1.0, 0.0], [0.0, 1.0, 0.0, -1e-9]])
    _, lam, _, _, info = _law(M, h, A, a, [0, 1], np.zeros(2))
    assert int(info[0]) == 2 and abs(info[4] - 1e-9) < 1e-15
    assert abs(lam[1] + 1e9) < 1e-3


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
    """G = -dH/dv_box^T and J_h = dH/dq_arms by central differences of the welds' residual at a
    grasped configuration (along each velocity coordinate: the box's free flyer moves by the SE(3)
    exponential of its twist); J_h qdot_h = G^T nu along the chart's velocities; 6 internal forces,
    orthonormal, doing no work on the box (G E = 0), the squeeze among them."""
    s, ch = scene
    q = ch.psi(PHI)
    assert q.shape == (19,) and s.n == 18
    g = grasp_matrices(s.constraint_jacobian(q), s.object_coordinates)
    eps = 1e-6
    D = np.column_stack([(s.constraint_residual(s.retract(q, eps * e)) - s.constraint_residual(s.retract(q, -eps * e)))
                         / (2 * eps) for e in np.eye(s.n)])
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
    errors vanish there; the plant reports the welds' multipliers in LoopWeld's convention."""
    from conmech.backends.dual_arm import dual_arm_box_mjcf
    from conmech.backends.mujoco import MjcfPlant

    s, ch = scene
    q = ch.psi(PHI)
    v = ch.jacobian(PHI) @ np.full(6, 0.1)
    tau = np.zeros(18)
    tau[s.actuated] = np.random.default_rng(2).normal(size=12)
    fd = s.forward_dynamics(q, v, tau)
    conmech_force = s.constraint_jacobian(q).T @ fd.lam
    errors, lam_errors, qdd_errors = [], [], []
    for d in (0.999, 0.9999):
        plant = MjcfPlant(dual_arm_box_mjcf(solimp=(d, d, 0.001, 0.5, 2.0)))
        assert plant.k == 12 and (plant.nq, plant.n) == (19, 18)
        # the box's free joint in Pinocchio's conventions (quaternion x y z w, twist in its axes)
        qdd_errors.append(np.abs(plant.acceleration(q, v, tau) - fd.qdd).max() / np.abs(fd.qdd).max())
        q_back, v_back = plant.state()
        assert np.abs(q_back - q).max() < 1e-15 and np.abs(v_back - v).max() < 1e-14
        c = plant.contact()
        assert c.n_contacts == 12 and np.abs(c.residual).max() < 1e-12
        errors.append(np.abs(c.force - conmech_force).max() / np.abs(conmech_force).max())
        # the multipliers in LoopWeld's convention: the same generalized force, and conmech's lam
        assert np.abs(s.constraint_jacobian(q).T @ c.lam - c.force).max() < 1e-9 * np.abs(c.force).max()
        lam_errors.append(np.abs(c.lam - fd.lam).max() / np.abs(fd.lam).max())
    assert errors[1] < 3e-2 and 5.0 < errors[0] / errors[1] < 15.0
    assert lam_errors[1] < 3e-2 and 5.0 < lam_errors[0] / lam_errors[1] < 15.0
    assert qdd_errors[1] < 3e-2 and 5.0 < qdd_errors[0] / qdd_errors[1] < 15.0


def test_the_replay_draws_the_free_box_where_pinocchio_puts_it(scene):
    """The replay's MuJoCo geoms at a turned box: the configuration (Pinocchio's quaternion order)
    goes to MuJoCo's qpos through qpos_from_pinocchio, and the box geom's pose is Pinocchio's
    placement of the box frame (it differed by up to 1.9 per rotation entry read unconverted)."""
    import mujoco

    from conmech.backends.mujoco import qpos_from_pinocchio
    from conmech.viewer import mujoco_bodies

    s, ch = scene
    q = ch.psi(PHI)
    mj = mujoco.MjModel.from_xml_string(s.mjcf)
    box = next(b for b in mujoco_bodies(mj, qpos_from_pinocchio(mj, q)[None, :]) if b.name == "box_geom")
    X = s.frame_placements(q).oMf[s.model.getFrameId("box")]
    assert np.abs(box.poses[0][:3, :3] - X.rotation).max() < 1e-12
    assert np.abs(box.poses[0][:3, 3] - X.translation).max() < 1e-12


def test_the_dual_arm_replay_draws_the_ur5_meshes_on_their_bases(tmp_path):
    """The example's replay: the box from MuJoCo's geoms and the two UR5s from example-robot-data's
    visual meshes, each on its base — a wrist mesh at its link's placement in the scene's model, at
    every frame, to 1e-9."""
    pytest.importorskip("meshcat")
    from conmech.backends.dual_arm import DualArmBox
    from conmech.examples import run_example
    from conmech.viewer import frame_indices

    out = run_example("dual-arm-box", out=tmp_path, duration=0.05, plot=False)
    scene, res, s = out.scene(), out.results["main"], DualArmBox()
    names = {b.name for b in scene.bodies}
    assert "box_geom" in names and {"left_wrist_3_link_0", "right_wrist_3_link_0"} <= names
    for side in ("left", "right"):
        body = next(b for b in scene.bodies if b.name == f"{side}_wrist_3_link_0")
        for f, i in enumerate(frame_indices(res.t)):
            X = s.frame_placements(res.q[i]).oMf[s.model.getFrameId(f"{side}_wrist_3_link")].homogeneous
            assert np.abs(body.poses[f] - X).max() < 1e-9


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


# -- the three-finger hand (the shipped URDF) on Pinocchio and MuJoCo -------------------------------
def test_rolling_spheres_rows_against_finite_differences():
    """RollingSpheres on the hand: along a motion with the ball's velocity and acceleration
    arbitrary and the fingers' from the contact rows (A v = 0, A a + b = 0), d/dt (A v) = 0 by
    central differences (the bias is right; without it the rate is of the size of |b|), and the
    sticking model of the same grasp has the same rows there."""
    pytest.importorskip("pinocchio")
    pytest.importorskip("mujoco")
    import pinocchio as pin

    from conmech.backends.three_finger import ThreeFingerGrasp

    s = ThreeFingerGrasp()
    assert s.k == 9 and s.n_holonomic == 0 and not s.is_holonomic
    q = s.posture.copy()
    rng = np.random.default_rng(0)
    A = s.constraint_jacobian(q)
    act, pas = np.flatnonzero(s.actuated), s.object_coordinates
    vb = 0.2 * rng.normal(size=6)
    v = np.zeros(s.n)
    v[pas], v[act] = vb, np.linalg.solve(A[:, act], -A[:, pas] @ vb)
    tm = s.terms(q, v)
    ab = rng.normal(size=6)

    def accel(b):
        a = np.zeros(s.n)
        a[pas], a[act] = ab, np.linalg.solve(tm.A[:, act], -tm.A[:, pas] @ ab - b)
        return a

    def rate(a, h=1e-5):
        def Av(t):
            qt = pin.integrate(s.model, q, v * t + 0.5 * a * t * t)
            return s.constraint_jacobian(qt) @ (v + a * t)
        return np.abs((Av(h) - Av(-h)) / (2 * h)).max()

    assert np.abs(tm.b).max() > 0.1
    assert rate(accel(tm.b)) < 1e-7 and rate(accel(0.0 * tm.b)) > 0.5 * np.abs(tm.b).max()
    stick = ThreeFingerGrasp(contact="sticking")
    assert np.abs(stick.constraint_jacobian(q) - A).max() < 1e-7  # at the grasp the points coincide (IK to 4e-9 m)
    data = s.kinematics(q, np.zeros(s.n))
    assert max(abs(c.gap(data)) for c in s.constraints) < 1e-8
    # away from the grasp (gaps of millimetres), any v and a: A a + b = d/dt (A v), every term of b at work
    q1 = s.retract(q, 0.05 * rng.normal(size=s.n))  # (the ball's quaternion stays a unit one)
    v1, a1 = rng.normal(size=s.n), rng.normal(size=s.n)
    t1 = s.terms(q1, v1)

    def Av(t):
        return s.constraint_jacobian(pin.integrate(s.model, q1, v1 * t + 0.5 * a1 * t * t)) @ (v1 + a1 * t)

    fd = (Av(1e-5) - Av(-1e-5)) / 2e-5
    assert np.abs(fd - (t1.A @ a1 + t1.b)).max() < 1e-6 * max(1.0, np.abs(fd).max())


@pytest.mark.parametrize("contact", ["rolling", "soft-finger"])
def test_rolling_spheres_in_the_compiled_tree(contact):
    """RollingSpheres in conmech's compiled tree (kind 14): its rows and biases, called directly (not
    through dynamics_terms), equal the per-call path on Pinocchio's kinematics at random states away
    from the grasp, also for a sphere fixed in the world (a frame on the universe); a short passive
    run of the compiled plant is the per-call run's to 1e-9."""
    pytest.importorskip("pinocchio")
    pytest.importorskip("mujoco")
    import pinocchio as pin

    from conmech._jit.tree import tree_terms
    from conmech.backends.pinocchio import PinocchioSystem, RollingSpheres
    from conmech.backends.three_finger import ThreeFingerGrasp

    s = ThreeFingerGrasp(contact=contact)
    model = s.model.copy()  # a second ball fixed in the world, under the first fingertip
    model.addFrame(pin.Frame("table_ball", 0, 0, pin.SE3(np.eye(3), np.array([0.02, -0.01, 0.05])),
                             pin.FrameType.OP_FRAME))
    fixed = PinocchioSystem(model, [RollingSpheres("f1_tip", 0.012, "table_ball", 0.05, spin=contact == "rolling")])
    rng = np.random.default_rng(3)
    for sys_ in (s, fixed):
        p = sys_.tree_parameters()
        assert p is not None
        n, k = sys_.n, sys_.k
        for _ in range(3):
            q, v = s.retract(s.posture, 0.05 * rng.normal(size=n)), rng.normal(size=n)
            ref = sys_.pinocchio_dynamics_terms(q, v)
            M, h, A, b = np.empty((n, n)), np.empty(n), np.empty((k, n)), np.empty(k)
            tree_terms(q, v, p, M, h, A, b)
            assert np.abs(A - ref.A).max() <= 1e-12 * np.abs(ref.A).max()
            assert np.abs(b - ref.b).max() <= 1e-12 * max(1.0, np.abs(ref.b).max())
            assert np.abs(M - ref.M).max() <= 1e-12 * np.abs(ref.M).max()
    v0 = np.zeros(s.n)
    runs = [conmech.simulate(s, None, s.posture, v0, 0.05, control_period=1e-3, compiled=c) for c in (True, False)]
    assert runs[0].info["compiled"] and not runs[1].info["compiled"]
    assert np.abs(runs[0].q - runs[1].q).max() <= 1e-9 and np.abs(runs[0].lam - runs[1].lam).max() <= 1e-7
    assert np.abs(runs[0].q[-1] - runs[0].q[0]).max() > 1e-4  # the ball falls in the fingers' grip


def test_soft_fingers_agree_with_mujoco_and_refuse_a_turn_they_cannot_make():
    """Soft fingers (RollingSpheres(spin=False), MuJoCo's condim 4): the 4 rows against finite
    differences away from the grasp; holding the ball with a squeeze against a torque about its z
    and y axes, MuJoCo's multipliers — the torques about the normals included — are
    conmech's to 2e-4 at impedance 0.999 (1e-2 at 0.99). Three 3-DOF fingers that may not spin on
    the ball cannot follow an arbitrary turn of it: the chart-free controller refuses."""
    pytest.importorskip("pinocchio")
    pytest.importorskip("mujoco")
    import pinocchio as pin

    from conmech.backends.mujoco import MjcfPlant
    from conmech.backends.three_finger import ThreeFingerGrasp
    from conmech.control.grasp import FrictionCones, GraspController
    from conmech.control.interface import Measurement
    from conmech.control.reference import ConstantReference, FunctionReference
    from conmech.errors import ActuatorSingularityError

    s = ThreeFingerGrasp(contact="soft-finger")
    assert s.k == 12 and s.contact_rows == (0, 4, 8)
    rng = np.random.default_rng(7)
    q1 = s.retract(s.posture, 0.05 * rng.normal(size=s.n))
    v1, a1 = rng.normal(size=s.n), rng.normal(size=s.n)
    t1 = s.terms(q1, v1)

    def Av(t):
        return s.constraint_jacobian(pin.integrate(s.model, q1, v1 * t + 0.5 * a1 * t * t)) @ (v1 + a1 * t)

    fd_rate = (Av(2e-6) - Av(-2e-6)) / 4e-6  # the difference's error falls as h^2 (1.3e-5 at h = 1e-5)
    assert np.abs(fd_rate - (t1.A @ a1 + t1.b)).max() < 1e-6 * max(1.0, np.abs(fd_rate).max())
    q, v = s.posture, np.zeros(s.n)
    errors = {}
    for d in (0.99, 0.999):
        sd = ThreeFingerGrasp(contact="soft-finger", mjcf_options=dict(solimp=(d, d, 0.001, 0.5, 2.0)))
        hold = GraspController(sd, None, 400.0, 40.0, ConstantReference(np.zeros(6)),
                               internal_force=lambda t, q, sd=sd: sd.squeeze(q, 3.0),
                               cones=FrictionCones(sd.contact_normals, 0.8, rows=sd.contact_rows))
        tau = hold(0.0, q, v, Measurement(0.0, np.zeros(s.n)))
        tau[14] += 0.003  # N m on the ball about its z and y axes: the fingers resist by torsion too
        tau[13] += 0.002
        fd = sd.forward_dynamics(q, v, tau)
        plant = MjcfPlant(sd.mjcf, contact_pairs=sd.contact_pairs)
        assert plant.k == 12
        plant.acceleration(q, v, tau)
        c = plant.contact()
        assert c.n_contacts == 12 and np.abs(fd.lam[[3, 7, 11]]).min() > 5e-4
        assert np.abs(sd.constraint_jacobian(q).T @ c.lam - c.force).max() < 1e-7 * np.abs(c.force).max()
        errors[d] = np.abs(c.lam - fd.lam).max() / np.abs(fd.lam).max()
    assert errors[0.999] < 2e-4 and errors[0.99] > 10 * errors[0.999]
    w = 2 * np.pi
    turn = FunctionReference(lambda t: np.array([0, 0, 0, 0.3 * (1 - np.cos(w * t)), 0, 0]),
                             lambda t: np.array([0, 0, 0, 0.3 * w * np.sin(w * t), 0, 0]),
                             lambda t: np.array([0, 0, 0, 0.3 * w * w * np.cos(w * t), 0, 0]))
    ctrl = GraspController(s, None, 400.0, 40.0, turn, internal_force=lambda t, q: s.squeeze(q, 3.0))
    with pytest.raises(ActuatorSingularityError, match="hands cannot follow"):
        ctrl(0.0, q, v, Measurement(0.0, np.zeros(s.n)))


def test_hand_accelerations_are_the_minimal_norm_least_squares_solution():
    """The hands' accelerations of a chart-free grasp (one kernel on both paths) against numpy's SVD
    least squares: full-rank rows (a consistent system, residual 0), more hand joints than rows
    (the minimal-norm solution), and dependent, inconsistent rows (the least-squares solution and
    its residual)."""
    from conmech.control.grasp import hand_accelerations

    rng = np.random.default_rng(11)
    for k, na, dependent in ((4, 4, False), (3, 4, False), (4, 4, True), (5, 3, True), (3, 5, True), (4, 4, "col")):
        act, pas = np.arange(na, dtype=np.int64), np.array([na, na + 1], dtype=np.int64)
        A = rng.normal(size=(k, na + 2))
        if dependent is True and k <= na:
            A[k - 1, :na] = A[0, :na] + A[1, :na]  # the hands' rows are dependent: A_a a_h = rhs has no solution
        if dependent == "col":  # a joint no contact moves: rank 3 of 4 rows
            A[:, 2] = 0.0
        dependent = bool(dependent)  # (5 rows on 3 joints: tall, inconsistent)
        b, acc = rng.normal(size=k), rng.normal(size=2)
        a = np.empty(na + 2)
        res = hand_accelerations(A, b, act, pas, acc, 1e-10, a)
        rhs = -A[:, pas] @ acc - b
        ref = np.linalg.lstsq(A[:, act], rhs, rcond=None)[0]
        assert np.abs(a[act] - ref).max() < 1e-12 * max(1.0, np.abs(ref).max())
        assert np.array_equal(a[pas], acc)
        expect = np.linalg.norm(A[:, act] @ ref - rhs) / max(1.0, np.linalg.norm(rhs))
        assert abs(res - expect) < 1e-12 and ((res > 1e-3) == dependent)
    A[0, 0] = np.nan
    assert hand_accelerations(A, b, act, pas, acc, 1e-10, a) == -1.0  # refused, not NaN accelerations


def test_grasp_without_a_chart_runs_compiled():
    """Without a chart (rolling fingertips on a ball) a sample is one compiled kernel on the model's
    tree (:func:`grasp_object_step`); 0.2 s of the closed loop with the friction-cone check equal
    the per-call controller's to 1e-9, and a reset controller repeats its run bitwise."""
    pytest.importorskip("pinocchio")
    pytest.importorskip("mujoco")
    from conmech.backends.three_finger import ThreeFingerGrasp
    from conmech.control.grasp import FrictionCones, GraspController
    from conmech.control.reference import HarmonicReference

    s = ThreeFingerGrasp()
    ref = HarmonicReference(np.zeros(6), [0.01, 0.01, 0.01, 0.3, 0.1, 0.1], [np.pi / 2] * 2 + [np.pi] + [np.pi / 2]
                            + [np.pi] * 2, np.zeros(6))
    kw = dict(internal_force=lambda t, q: s.squeeze(q, 3.0), KI=10.0,
              cones=FrictionCones(s.contact_normals, 0.8, rows=s.contact_rows, min_margin=0.05))
    fast = GraspController(s, None, 400.0, 40.0, ref, **kw)
    slow = GraspController(s, None, 400.0, 40.0, ref, compiled=False, **kw)
    assert fast.compiled_sample and not slow.compiled_sample
    runs = [conmech.simulate(s, c, s.posture, np.zeros(s.n), 0.2, control_period=1e-3) for c in (fast, slow)]
    assert fast.fallbacks == 0  # every sample ran in the kernel
    assert np.abs(runs[0].q - runs[1].q).max() <= 1e-9
    assert np.abs(runs[0].tau - runs[1].tau).max() <= 1e-9 * np.abs(runs[1].tau).max()
    for key in ("e", "lam_int_error", "cone_margin", "hand_residual"):
        assert np.abs(runs[0].signals[key] - runs[1].signals[key]).max() <= 1e-9, key
    assert np.abs(runs[0].signals["e"][-1]).max() < 0.5 * np.abs(runs[0].signals["e"]).max()  # it tracks
    again = conmech.simulate(s, fast, s.posture, np.zeros(s.n), 0.2, control_period=1e-3)
    assert np.array_equal(again.q, runs[0].q) and np.array_equal(again.tau, runs[0].tau)
    # the free ball's yaw, pitch, roll are singular at pitch = pi/2: the compiled sample reports it
    # (POSE_SINGULAR), the per-call path then raises, naming it; nothing of the sample is kept
    from conmech.control.interface import Measurement

    locked = s.posture.copy()
    locked[12:16] = [0.0, np.sin(np.pi / 4), 0.0, np.cos(np.pi / 4)]  # a quarter turn about y
    fast.reset()
    with pytest.raises(conmech.ChartDomainError, match="pitch = 1.5708 rad"):
        fast(0.0, locked, np.zeros(s.n), Measurement(0.0, np.zeros(s.n)))
    assert fast.fallbacks == 1 and np.array_equal(fast.integral, np.zeros(s.k))


def test_rolling_spheres_refusals():
    pytest.importorskip("pinocchio")
    pytest.importorskip("mujoco")
    from conmech.backends.pinocchio import LoopConnect, PinocchioSystem, RollingSpheres
    from conmech.backends.three_finger import ThreeFingerGrasp

    with pytest.raises(ValueError, match="radius"):
        RollingSpheres("f1_tip", -0.01, "ball", 0.035)
    s = ThreeFingerGrasp()
    with pytest.raises(ValueError, match="holonomic constraints first"):
        PinocchioSystem(s.model, [RollingSpheres("f1_tip", 0.012, "ball", 0.035), LoopConnect("f2_tip", "ball")])
    with pytest.raises(ValueError, match="chart=None"):
        from conmech.backends.frame_chart import FrameTaskChart
        from conmech.backends.three_finger import BALL_TASK
        from conmech.control.grasp import GraspController

        GraspController(s, FrameTaskChart(ThreeFingerGrasp(contact="sticking"), BALL_TASK), 1.0, 2.0,
                        np.zeros(6), internal_force=np.zeros(9))


@pytest.mark.parametrize("overrides, key", [
    (["force.newtons=[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]"], "force.squeeze"),
    (["task.offset=[0.01, 0.0, 0.0, 0.0, 0.0, 0.0]"], "task.offset"),
    (None, "force.squeeze"),  # a hybrid controller on the object's coordinates
])
def test_three_finger_scenario_refusals(overrides, key):
    """Settings the object-coordinate task or the squeeze cannot take are refused naming the key."""
    pytest.importorskip("pinocchio")
    pytest.importorskip("mujoco")
    from conmech.scenario import ScenarioError, builtin, from_settings, shipped_keys
    from conmech.scenario.build import build

    base = builtin("three-finger-grasp")
    if overrides is None:  # without the grasp's own keys (the schema refuses those first)
        d = base.to_dict()
        d.pop("example")
        d["controller"] = {"kind": "hybrid", "kp": 400.0, "kv": 40.0, "ki": 0.0}
        sc = from_settings(d)
    else:
        allowed = {**shipped_keys(base.to_dict()), "force.newtons": "vector", "task.offset": "vector"}
        sc = base.with_overrides(overrides, allowed=allowed)
    with pytest.raises(ScenarioError, match=key.replace(".", r"\.")):
        build(sc)


def test_grasp_without_a_chart_follows_eq22_as_the_period_shrinks():
    """On conmech's plant (the rolling contacts, eq. 4, RK4), the ball's error from the grasp at rest
    under the moving reference follows eq. 22 up to the zero-order hold: the deviation halves with
    the control period; the contacts' velocity rows hold to 1e-8."""
    pytest.importorskip("pinocchio")
    pytest.importorskip("mujoco")
    from conmech.control.analysis import linear_error_response
    from conmech.scenario import builtin
    from conmech.scenario.build import simulate_scenario

    devs = []
    for period in (0.001, 0.0005):
        sc = builtin("three-finger-grasp").with_overrides(["duration=0.3", f"control.period={period!r}"])
        res = simulate_scenario(sc)
        e, ed = res.signals["e"], res.signals["edot"]
        e_an, _ = linear_error_response(sc["controller.kp"], sc["controller.kv"], e[0], ed[0], res.t)
        devs.append(float(np.abs(e - e_an).max() / np.abs(e_an).max()))
        assert res.metrics()["velocity_violation_max"] < 1e-8
    assert devs[0] < 0.3 and 1.9 < devs[0] / devs[1] < 2.1  # 0.24 and 0.12 of the transient's peak


@pytest.mark.slow
def test_three_finger_grasp_example_meets_its_targets(tmp_path):
    pytest.importorskip("pinocchio")
    pytest.importorskip("mujoco")
    from conmech.examples import run_example

    out = run_example("three-finger-grasp", out=tmp_path, plot=False)
    m = out.metrics
    failed = {k: v for k, v in m["targets"].items() if not v["pass"]}
    assert not failed, failed
    assert m["mujoco_normal_force_range"][0] > 1.0  # every finger presses throughout
