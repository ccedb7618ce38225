"""Contact between any two conmech surfaces: the compiled common-normal solve, the contact rows and
biases, the body constraints and the contact-coordinate chart.

The recomputation check integrates Montana's equations for eta together with the finger's pose
(scipy's DOP853, the twist from the sliding (eq. 26) or rolling (eq. 32) inverse) and recomputes
eta from the pose alone with the solve, for every pair of built-in surfaces; rows and biases are
checked against finite differences along body motions, on and off the contact.
"""

import zlib

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import conmech as cm
from conmech.contact.charts import SurfaceContactChart
from conmech.contact.constraints import SurfaceContact, SurfaceRolling
from conmech.contact.montana import ContactPair
from conmech.contact.surfaces import cylinder, plane, sphere, spheroid, torus
from conmech.control.analysis import linear_error_response
from conmech.control.reference import FunctionReference
from conmech.dynamics.rigid_body import RigidBody
from conmech.errors import ChartDomainError
from conmech.geometry.se3 import quat_to_rot, rot_to_quat, so3_exp
from test_contact import _integrate

SURFACES = {"plane": plane(), "sphere": sphere(0.125), "spheroid": spheroid(0.12, 0.08), "cylinder": cylinder(0.1),
            "torus": torus(0.3, 0.1)}
#: Pairs whose contact is not isolated at any eta (K_f + R_psi K_o R_psi singular).
NOT_ISOLATED = {("plane", "plane"), ("plane", "cylinder"), ("cylinder", "plane")}
PAIRS = [(o, f) for o in SURFACES for f in SURFACES]
ETA0 = np.array([0.2, 0.3, -0.1, 0.25, 0.6])


def _wrap(d):
    d = np.array(d, float)
    d[4] = (d[4] + np.pi) % (2 * np.pi) - np.pi
    return d


def _recompute(pair, X, eta0):
    """Largest difference between the integrated eta and eta recomputed from the integrated pose,
    and the largest |gap|."""
    worst, gap, seed = 0.0, 0.0, eta0.copy()
    for x in X[::5]:
        R = quat_to_rot(x[3:7] / np.linalg.norm(x[3:7]))
        cs = pair.contact(R, x[:3], seed=seed)
        seed = cs.eta
        worst = max(worst, np.abs(_wrap(cs.eta - x[7:])).max())
        gap = max(gap, abs(cs.gap))
    return worst, gap


@pytest.mark.parametrize("obj,finger", PAIRS)
def test_recomputation_check_for_every_pair_of_surfaces(obj, finger):
    """Sliding and rolling motions of every pair: eta recomputed from the pose equals the integrated
    eta to 1e-9 and the gap stays below 1e-10 m; pairs whose contact is never isolated are refused."""
    pair = ContactPair(SURFACES[obj], SURFACES[finger])
    if (obj, finger) in NOT_ISOLATED:
        with pytest.raises(ChartDomainError, match="not isolated"):
            pair.contact(*pair.finger_pose(ETA0), seed=ETA0)
        return
    rng = np.random.default_rng(zlib.crc32(f"{obj}/{finger}".encode()))
    a, w = rng.choice([-1, 1], size=5) * rng.uniform(0.2, 0.4, size=5), rng.uniform(0.5, 2.0, size=5)
    X = _integrate(pair, ETA0, lambda t, eta: a * np.cos(w * t), pair.sliding_twist, T=1.0)
    worst, gap = _recompute(pair, X, ETA0)
    assert worst <= 1e-9 and gap <= 1e-10
    assert np.ptp(X[:, 7:], axis=0).min() > 1e-2  # every coordinate moved

    b, wr = rng.uniform(0.5, 1.0, size=2), rng.uniform(0.5, 2.0, size=2)

    def rolling_rates(t, eta):
        return pair.rates(eta, pair.rolling_twist(eta, b * np.cos(wr * t)))

    X = _integrate(pair, ETA0, rolling_rates, lambda eta, ed: pair.rolling_twist(eta, ed[2:4]), T=1.0)
    worst, gap = _recompute(pair, X, ETA0)
    assert worst <= 1e-9 and gap <= 1e-10
    assert np.ptp(X[:, 9:11], axis=0).min() > 1e-2


def _body_motion(q, V, t):
    """``q exp(t V)`` for a constant body twist (exact on SE(3))."""
    R = quat_to_rot(q[3:7])
    w, v = V[3:] * t, V[:3] * t
    th = np.linalg.norm(w)
    W = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])
    Jl = np.eye(3) + (1 - np.cos(th)) / th**2 * W + (th - np.sin(th)) / th**3 * W @ W if th > 0 else np.eye(3)
    return np.concatenate((q[:3] + R @ Jl @ v, rot_to_quat(R @ so3_exp(w))))


@pytest.mark.parametrize("obj,finger", [("sphere", "plane"), ("torus", "spheroid"), ("cylinder", "sphere"),
                                        ("spheroid", "torus"), ("plane", "sphere")])
def test_rows_and_biases_against_finite_differences(obj, finger):
    """On the body twist: ``dH/dt = A_0 V`` and ``d/dt (A V) = b`` for all four rows along
    ``q exp(t V)``, at the contact and 3 mm off it (object frame turned and moved)."""
    rng = np.random.default_rng(5)
    Ro, po = so3_exp(np.array([0.3, -0.2, 0.5])), np.array([0.1, -0.2, 0.3])
    con = SurfaceContact(SURFACES[obj], SURFACES[finger], rotation=Ro, position=po, seed=ETA0)
    roll = SurfaceRolling(SURFACES[obj], SURFACES[finger], rotation=Ro, position=po, seed=ETA0)
    R, p = con.pair.finger_pose(ETA0)
    for off in (0.0, 3e-3):
        Rw = Ro @ R
        pw = Ro @ p + po + off * (Ro @ SURFACES[obj].frame(ETA0[:2])[:, 2])
        q = np.concatenate((pw, rot_to_quat(Rw)))
        assert con.residual(q)[0] == pytest.approx(off, abs=1e-12)
        V = rng.normal(size=6)
        h = 1e-5
        qp, qm = _body_motion(q, V, h), _body_motion(q, V, -h)
        dH = (con.residual(qp)[0] - con.residual(qm)[0]) / (2 * h)
        assert dH == pytest.approx(float((con.rows(q) @ V)[0]), abs=1e-8)
        for c in (con, roll):
            dAV = (c.rows(qp) @ V - c.rows(qm) @ V) / (2 * h)
            assert np.abs(dAV - c.bias(q, V)).max() <= 1e-6 * max(1.0, np.abs(dAV).max())


def test_rolling_rows_vanish_on_the_rolling_inverse():
    """The twist of eq. 32 satisfies all four rows; the sliding twist of eq. 26 only the first."""
    pair = ContactPair(SURFACES["torus"], SURFACES["spheroid"])
    R, p = pair.finger_pose(ETA0)
    rng = np.random.default_rng(2)
    Vr = pair.contact_to_body(ETA0) @ pair.rolling_twist(ETA0, rng.normal(size=2))
    ed = rng.normal(size=5)
    Vs = pair.contact_to_body(ETA0) @ pair.sliding_twist(ETA0, ed)
    assert np.abs(pair.contact(R, p, seed=ETA0).rows @ Vr).max() <= 1e-13
    A = pair.contact(R, p, seed=ETA0).rows
    assert abs(A[0] @ Vs) <= 1e-13 and np.abs(A[1:] @ Vs).max() > 1e-2
    cs = pair.contact(R, p, Vs, seed=ETA0)
    assert np.abs(cs.eta_dot - ed).max() <= 1e-12 * max(1.0, np.abs(ed).max())  # the solve's rates: eq. 26 inverted


def test_solve_errors_name_the_problem():
    pair = ContactPair(SURFACES["sphere"], SURFACES["plane"])
    R, p = pair.finger_pose(ETA0)
    with pytest.raises(ChartDomainError, match="far side"):  # a start on the sphere's far side
        pair.contact(R, p, seed=[-0.2, 0.3 + np.pi, -0.1, 0.25])
    with pytest.raises(cm.ShapeError):
        pair.contact(R[:2], p)
    warm = ETA0[:4] + 0.01
    pair.contact(R, p, warm=warm)
    assert np.allclose(warm, ETA0[:4], atol=1e-14)  # the warm start holds the solution


def test_rigid_body_slides_and_rolls_on_a_torus():
    """A spheroid fingertip body on a torus under gravity: sliding keeps |H| <= 1e-8 m over 0.5 s
    (projection stabilization), rolling keeps the contact point's velocity <= 1e-8 m/s; the
    recomputed eta stays in the domain; two runs of the same body are bitwise equal."""
    obj, fin = SURFACES["torus"], SURFACES["spheroid"]
    Ro = so3_exp(np.array([0.0, np.pi / 2 - 0.3, 0.0]))  # the contact region tilted against gravity
    seed = np.array([0.0, 0.0, 0.0, 0.0, 0.2])
    pair = ContactPair(obj, fin)
    R, p = pair.finger_pose(seed)
    q0 = np.concatenate((Ro @ p, rot_to_quat(Ro @ R)))
    for rolling in (False, True):
        cons = [SurfaceContact(obj, fin, rotation=Ro, seed=seed)]
        if rolling:
            cons.append(SurfaceRolling(obj, fin, rotation=Ro, seed=seed))
        body = RigidBody(0.2, [2e-4, 2e-4, 1e-4], constraints=cons)
        runs = [cm.simulate(body, None, q0, np.zeros(6), 0.5, control_period=1e-3) for _ in range(2)]
        res = runs[0]
        assert np.array_equal(res.q, runs[1].q)
        gaps = [abs(cons[0].residual(q)[0]) for q in res.q[::25]]
        assert max(gaps) <= 1e-8
        moved = np.linalg.norm(res.q[-1, :3] - q0[:3])
        assert moved > 1e-3  # it did move under gravity
        if rolling:
            slip = max(np.abs(cons[1].rows(q) @ v).max() for q, v in zip(res.q[::25], res.v[::25]))
            assert slip <= 1e-8


CHART_PAIRS = [("torus", "spheroid"), ("cylinder", "sphere"), ("sphere", "plane")]


@pytest.mark.parametrize("obj,finger", CHART_PAIRS)
def test_surface_chart_maps_and_derivatives(obj, finger):
    """``inverse(psi(eta)) = eta``; ``J`` against central differences of ``psi`` (as body twists);
    ``Jdot eta'`` against differences of ``J``; ``evaluate`` gives ``J eta' = V`` on the contact."""
    Ro, po = so3_exp(np.array([0.2, 0.4, -0.1])), np.array([0.05, 0.0, -0.1])
    ch = SurfaceContactChart(SURFACES[obj], SURFACES[finger], rotation=Ro, position=po, seed=ETA0)
    data = ch.create_data()
    view = ch.with_data(data)
    rng = np.random.default_rng(4)
    for _ in range(3):
        eta = ETA0 + rng.uniform(-0.05, 0.05, 5)
        q = ch.psi(eta)
        assert np.abs(_wrap(view.inverse(q) - eta)).max() <= 1e-12
        assert np.allclose(data.alpha, eta[:4], atol=1e-12)  # the warm start followed
        J = ch.jacobian(eta)
        h = 1e-6
        for i in range(5):
            e = np.zeros(5)
            e[i] = h
            qp, qm = ch.psi(eta + e), ch.psi(eta - e)
            Rp, Rm = quat_to_rot(qp[3:]), quat_to_rot(qm[3:])
            R = quat_to_rot(q[3:])
            col = np.concatenate((R.T @ (qp[:3] - qm[:3]), Rotation.from_matrix(Rm.T @ Rp).as_rotvec())) / (2 * h)
            assert np.abs(col - J[:, i]).max() <= 1e-7 * max(1.0, np.abs(J).max())
        ed = rng.normal(size=5)
        dJ = (ch.jacobian(eta + h * ed) - ch.jacobian(eta - h * ed)) / (2 * h) @ ed
        assert np.abs(dJ - ch.jdot_phidot(eta, ed)).max() <= 1e-6 * max(1.0, np.abs(dJ).max())
        V = J @ ed
        st = view.evaluate(q, V)
        assert np.abs(st.phidot - ed).max() <= 1e-10 * max(1.0, np.abs(ed).max())
        assert np.allclose(st.J, J, atol=1e-14) and np.allclose(st.jdot_phidot, ch.jdot_phidot(eta, ed), atol=1e-12)
    q = ch.psi(ETA0)
    q[:3] += 1e-3 * (Ro @ SURFACES[obj].frame(ETA0[:2])[:, 2])
    with pytest.raises(ChartDomainError, match="gap_tolerance"):
        ch.evaluate(q, np.zeros(6))


def test_hybrid_control_on_a_torus_follows_eq22():
    """Eq. 20 on a rigid body whose spheroid fingertip slides on a torus, in the library's contact
    chart (no hand-written chart): the chart error follows eq. 22 up to the zero-order hold (its
    deviation halves with the control period), the normal force converges to 2 N and the contact
    holds."""
    obj, fin = SURFACES["torus"], SURFACES["spheroid"]
    seed = np.array([0.3, 0.1, 0.1, -0.1, 0.5])
    body = RigidBody(0.3, [3e-4, 3e-4, 2e-4], constraints=[SurfaceContact(obj, fin, seed=seed)])
    chart = SurfaceContactChart(obj, fin, seed=seed)
    a, w = np.array([0.2, 0.3, 0.05, 0.05, 0.4]), 2.0
    ref = FunctionReference(lambda t: seed + a * np.sin(w * t), lambda t: a * w * np.cos(w * t),
                            lambda t: -a * w * w * np.sin(w * t))
    Kp, Kv = 40.0, 12.0
    eta0 = seed + np.array([0.02, -0.02, 0.01, 0.01, 0.05])
    devs = []
    for period in (1e-3, 5e-4):
        ctrl = cm.HybridPositionForceController(body, chart, Kp, Kv, 5.0, ref, lam_d=[-2.0])
        res = cm.simulate(body, ctrl, chart.psi(eta0), np.zeros(6), 1.0, control_period=period)
        e, ed = res.signals["e"], res.signals["edot"]
        e_an, _ = linear_error_response(Kp, Kv, e[0], ed[0], res.t)
        devs.append(np.abs(e - e_an).max() / np.abs(e[0]).max())
        assert abs(res.lam[-1, 0] + 2.0) <= 1e-3
        assert max(abs(body.constraint_residual(q)[0]) for q in res.q[::50]) <= 1e-8
    # the only departure from eq. 22 is the zero-order hold: it halves with the control period
    assert devs[0] <= 1e-2 and 0.4 <= devs[1] / devs[0] <= 0.6


def _ur5_on_torus():
    """The UR5 at a configuration q, a spheroid fingertip on its tool frame and a torus placed so
    that the two touch at the contact coordinates ``seed``: ``(model, q, obj, finger, seed,
    rotation, position)`` (the torus frame's placement)."""
    pin = pytest.importorskip("pinocchio")
    from conmech.backends.pinocchio import load_example_robot

    model = load_example_robot("ur5")
    q = np.array([0.1, -1.2, 1.4, -0.8, 1.2, 0.3])
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    X = data.oMf[model.getFrameId("tool0")]
    obj, fin = SURFACES["torus"], SURFACES["spheroid"]
    seed = np.array([0.2, -0.4, 0.1, 0.2, 0.7])
    R, p = ContactPair(obj, fin).finger_pose(seed)  # the finger's pose in the torus frame
    Ro = X.rotation @ R.T  # place the torus so that the tool's spheroid touches it at seed
    return model, q, obj, fin, seed, Ro, X.translation - Ro @ p


def test_arm_finger_on_any_surface():
    """A spheroid fingertip on the UR5's tool frame, on a torus placed so that it touches: the
    sliding row is dH/dq (first differences, on and off the tangent space), its bias the second
    difference along a tangent motion; the rolling rows' bias is d/dt (A v) along q + t v; a 0.2 s
    fall keeps |H| <= 1e-8 m and, rolling, the contact point's velocity <= 1e-8 m/s."""
    from conmech.backends.pinocchio import PinocchioSystem, RollingOnSurface, SurfaceOnSurface

    model, q, obj, fin, seed, Ro, po = _ur5_on_torus()
    slide = SurfaceOnSurface("tool0", obj, fin, seed, rotation=Ro, position=po)
    sys_ = PinocchioSystem(model, [slide])
    assert abs(sys_.constraint_residual(q)[0]) <= 1e-12
    rng = np.random.default_rng(3)
    P = cm.projections(sys_.mass_matrix(q), sys_.constraint_jacobian(q))
    vt = P.tangent @ rng.normal(size=5)
    h = 1e-5
    d1 = (sys_.constraint_residual(q + h * vt)[0] - sys_.constraint_residual(q - h * vt)[0]) / (2 * h)
    assert abs(d1) <= 1e-8
    vn = rng.normal(size=6)
    d1 = (sys_.constraint_residual(q + h * vn)[0] - sys_.constraint_residual(q - h * vn)[0]) / (2 * h)
    assert d1 == pytest.approx((sys_.constraint_jacobian(q) @ vn)[0], abs=1e-8)
    h2 = 1e-4
    H2 = [sys_.constraint_residual(q + s_ * h2 * vt)[0] for s_ in (-1, 0, 1)]
    fd2 = (H2[2] - 2 * H2[1] + H2[0]) / h2**2
    assert sys_.dynamics_terms(q, vt).b[0] == pytest.approx(fd2, rel=1e-4, abs=1e-6) and abs(fd2) > 1e-3
    roll = PinocchioSystem(model, [slide, RollingOnSurface("tool0", obj, fin, seed, rotation=Ro, position=po)])
    v = rng.normal(size=6)
    dAv = (roll.constraint_jacobian(q + h * v) @ v - roll.constraint_jacobian(q - h * v) @ v) / (2 * h)
    b = roll.dynamics_terms(q, v).b
    assert np.abs(dAv - b).max() <= 1e-6 * max(1.0, np.abs(dAv).max())
    for system in (sys_, roll):
        res = cm.simulate(system, None, q, np.zeros(6), 0.2, control_period=1e-3)
        assert max(abs(system.constraint_residual(x)[0]) for x in res.q[::20]) <= 1e-8
        assert np.abs(res.q[-1] - q).max() > 1e-3
        if system is roll:
            slip = max(np.abs(roll.constraint_jacobian(x)[1:] @ w).max() for x, w in zip(res.q[::20], res.v[::20]))
            assert slip <= 1e-8


def test_arm_surface_pairs_in_the_compiled_tree():
    """SurfaceOnSurface and RollingOnSurface run in conmech's compiled tree (the pair's solve bound
    into it): its rows, biases and eq. 4 equal the per-call Pinocchio path's to round-off, on and
    off the contact; a rolling motion of 0.5 s on the compiled plant equals the per-call run to
    1e-9 and repeats bitwise, with |H| <= 1e-9 m and no slip; the system's parameters stay
    unwritten. Two different pairs on one model run compiled too (each pair's kernels in its own
    slot of the tree), equal to the per-call path; a third pair runs per call."""
    from conmech._jit.tree import tree_terms
    from conmech.backends.pinocchio import PinocchioSystem, RollingOnSurface, SurfaceOnSurface

    model, q, obj, fin, seed, Ro, po = _ur5_on_torus()
    cons = [SurfaceOnSurface("tool0", obj, fin, seed, rotation=Ro, position=po),
            RollingOnSurface("tool0", obj, fin, seed, rotation=Ro, position=po)]
    fast, slow = PinocchioSystem(model, cons), PinocchioSystem(model, cons, compiled=False)
    assert fast.tree_parameters() is not None and fast.plant_model() is not None and slow.plant_model() is None
    packed = fast.tree_parameters().copy()
    rng = np.random.default_rng(11)
    for off in (0.0, 3e-3):  # on the contact, then off it (|H| of a few mm)
        x, v, tau = q + off * rng.normal(size=6), rng.normal(size=6), rng.normal(size=6)
        b = slow.dynamics_terms(x, v)
        M, h, A, bb = np.empty((6, 6)), np.empty(6), np.empty((4, 6)), np.empty(4)
        for warm in (False, True):  # the tree itself (dynamics_terms would fall back on NaN rows)
            fast.tree_kernel(tree_terms, warm=warm)(x, v, packed.copy(), M, h, A, bb)
            assert np.abs(A - b.A).max() <= 1e-12 * np.abs(b.A).max()
            assert np.abs(bb - b.b).max() <= 1e-12 * max(1.0, np.abs(b.b).max())
        da, db = fast.forward_dynamics(x, v, tau), slow.forward_dynamics(x, v, tau)
        assert np.abs(da.qdd - db.qdd).max() <= 1e-10 * max(1.0, np.abs(db.qdd).max())
        assert np.abs(da.lam - db.lam).max() <= 1e-10 * max(1.0, np.abs(db.lam).max())
    # roll: the tool's joint velocity on the rolling manifold (the null space of all four rows)
    A = slow.constraint_jacobian(q)
    v0 = 2.0 * np.linalg.svd(A)[2][-1]
    runs = [cm.simulate(s_, None, q, v0, 0.5, control_period=1e-3) for s_ in (fast, fast, slow)]
    assert runs[0].info["compiled"] and not runs[2].info["compiled"]
    assert np.array_equal(runs[0].q, runs[1].q)
    assert np.abs(runs[0].q - runs[2].q).max() <= 1e-9 and np.abs(runs[0].lam - runs[2].lam).max() <= 1e-7
    assert np.abs(runs[0].q[-1] - q).max() > 0.05
    assert runs[0].constraint_violation.max() <= 1e-9
    slip = max(np.abs(slow.constraint_jacobian(x)[1:] @ w).max() for x, w in zip(runs[0].q[::25], runs[0].v[::25]))
    assert slip <= 1e-8
    assert np.array_equal(fast.tree_parameters(), packed)
    # a second pair: the wrist's sphere on the same torus moved to touch it (and a third: per call)
    pin = pytest.importorskip("pinocchio")
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    Xw = data.oMf[model.getFrameId("wrist_2_link")]
    R2, p2 = ContactPair(obj, SURFACES["sphere"]).finger_pose(seed)
    Ro2 = Xw.rotation @ R2.T
    other = SurfaceOnSurface("wrist_2_link", obj, SURFACES["sphere"], seed, rotation=Ro2,
                             position=Xw.translation - Ro2 @ p2)
    two = [cons[0], other]
    fast2, slow2 = PinocchioSystem(model, two), PinocchioSystem(model, two, compiled=False)
    assert fast2.tree_parameters() is not None
    for off in (0.0, 3e-3):
        x, v = q + off * rng.normal(size=6), rng.normal(size=6)
        b = slow2.dynamics_terms(x, v)
        M, h, A, bb = np.empty((6, 6)), np.empty(6), np.empty((2, 6)), np.empty(2)
        fast2.tree_kernel(tree_terms)(x, v, fast2.tree_parameters().copy(), M, h, A, bb)
        assert np.abs(A - b.A).max() <= 1e-12 * np.abs(b.A).max()
        assert np.abs(bb - b.b).max() <= 1e-12 * max(1.0, np.abs(b.b).max())
        assert np.abs(fast2.constraint_residual(x) - slow2.constraint_residual(x)).max() <= 1e-14
    assert abs(slow2.constraint_residual(q)).max() <= 1e-12 and np.abs(A[0] - A[1]).max() > 0.1  # two rows
    runs = [cm.simulate(s_, None, q, np.zeros(6), 0.2, control_period=1e-3) for s_ in (fast2, slow2)]
    assert runs[0].info["compiled"] and not runs[1].info["compiled"]
    assert np.abs(runs[0].q - runs[1].q).max() <= 1e-9 and runs[0].constraint_violation.max() <= 1e-9
    third = SurfaceOnSurface("tool0", obj, SURFACES["plane"], seed, rotation=Ro, position=po)
    assert PinocchioSystem(model, [cons[0], other, third]).tree_parameters() is None
    # two pairs on one frame that differ only in the finger's shape: two solves, not one (the slot)
    thinner = SurfaceOnSurface("tool0", obj, spheroid(0.10, 0.07), seed, rotation=Ro, position=po)
    fast3, slow3 = PinocchioSystem(model, [cons[0], thinner]), PinocchioSystem(model, [cons[0], thinner],
                                                                                 compiled=False)
    x, v = q + 2e-3 * rng.normal(size=6), rng.normal(size=6)
    ref = slow3.dynamics_terms(x, v)
    M, h, A, bb = np.empty((6, 6)), np.empty(6), np.empty((2, 6)), np.empty(2)
    fast3.tree_kernel(tree_terms)(x, v, fast3.tree_parameters().copy(), M, h, A, bb)
    assert np.abs(ref.A[0] - ref.A[1]).max() > 1e-3  # (the two fingers' rows differ)
    assert np.abs(A - ref.A).max() <= 1e-12 * np.abs(ref.A).max() and np.abs(bb - ref.b).max() <= 1e-10


@pytest.mark.slow
def test_a_scenario_file_puts_any_surface_pair_on_an_arm(tmp_path):
    """docs/tutorials/ur5_torus.toml: a UR5 with a spheroid fingertip sliding on a torus, eq. 20 in
    the library's eta-chart, from a scenario file alone. The system runs compiled, H stays at
    round-off, the chart error follows eq. 22 (2 % of |e(0)|: the zero-order hold) and the normal
    force is 3 N to 1 %; the surface's roll-pitch-yaw is R_z R_y R_x."""
    pytest.importorskip("pinocchio")
    from pathlib import Path

    from conmech import scenario as S
    from conmech.examples.registry import run_example
    from conmech.scenario.build import build

    path = Path(__file__).parents[1] / "docs" / "tutorials" / "ur5_torus.toml"
    out = run_example(str(path), out=tmp_path / "run", duration=1.5, plot=False)
    res = out.results["main"]
    assert res.info["compiled"] and out.metrics["constraint_violation_max"] <= 1e-12
    e, ed = res.signals["e"], res.signals["edot"]
    kp, kv = 40.0, 12.0
    e_an, _ = linear_error_response(kp, kv, e[0], ed[0], res.t)
    assert np.abs(e - e_an).max() <= 2e-2 * np.abs(e[0]).max()
    assert np.abs(res.lam[:, 0] - 3.0).max() <= 3e-2
    sc = S.resolve(str(path), ["constraints[0].rotation=[0.1, -0.2, 0.3]"])
    con = build(sc).model.constraints[0]
    R = Rotation.from_euler("xyz", [0.1, -0.2, 0.3]).as_matrix()
    assert np.abs(con.contact.rotation - R).max() <= 1e-15
    for bad in ("[0.1, 0.2]", "0.5"):
        with pytest.raises(S.ScenarioError, match="rotation"):
            build(S.resolve(str(path), [f"constraints[0].rotation={bad}"]))
    with pytest.raises(S.ScenarioError, match=r"constraints\[0\]\.seed"):  # task.start is not eta here
        build(S.resolve(str(path), ["task.chart=frame"]))


def test_a_scenario_file_rolls_an_arm_on_a_torus_under_eq21(tmp_path):
    """docs/tutorials/ur5_torus_rolling.toml: the UR5's spheroid fingertip rolling on a torus under
    eq. 21 on the library's velocity basis of the arm, from a scenario file alone: plant and control
    samples compiled (one pair: the sliding and rolling constraints share their surfaces), the
    velocity error follows (u - u_d)' + K_p (u - u_d) = 0 (3 % of |e(0)|: the zero-order hold), the
    contact holds (|H|, the rolling rows' velocity at round-off) and the normal force reaches 3 N;
    `frame-velocity` with the same coordinates is the same basis, and a wrong count names the key."""
    pytest.importorskip("pinocchio")
    from pathlib import Path

    from conmech import scenario as S
    from conmech.backends.frame_chart import FrameVelocityBasis
    from conmech.examples.registry import run_example
    from conmech.scenario.build import build

    path = Path(__file__).parents[1] / "docs" / "tutorials" / "ur5_torus_rolling.toml"
    built = build(S.resolve(str(path), ["duration=1.0"]))
    assert isinstance(built.basis, FrameVelocityBasis) and built.basis.coordinate_names == ("tool0.wx", "tool0.wy")
    assert built.controller.compiled_sample and built.model.tree_parameters() is not None
    out = run_example(str(path), out=tmp_path / "run", duration=1.0, plot=False)
    res = out.results["main"]
    assert res.info["compiled"]
    m = out.metrics
    assert m["constraint_violation_max"] <= 1e-12 and m["velocity_violation_max"] <= 1e-9
    e = res.signals["e_u"]
    predicted = np.outer(np.exp(-20.0 * (res.t[:len(e)] - res.t[0])), e[0])
    assert np.abs(e - predicted).max() <= 3e-2 * np.abs(e[0]).max()
    assert abs(res.lam[-1, 0] - 3.0) <= 3e-2
    same = build(S.resolve(str(path), ["task.basis=frame-velocity", 'task.coordinates=["tool0.wx", "tool0.wy"]']))
    q = built.q0
    assert np.abs(same.basis.jacobian(q) - built.basis.jacobian(q)).max() <= 1e-14
    with pytest.raises(S.ScenarioError, match=r"task\.coordinates.*leave 2 free velocities"):
        build(S.resolve(str(path), ['task.coordinates=["tool0.wx"]']))
    with pytest.raises(S.ScenarioError, match=r"task\.coordinates.*is needed"):
        build(S.resolve(str(path), ["task.basis=frame-velocity"]))
    with pytest.raises(S.ScenarioError, match=r"task\.chart.*velocity basis, not a chart"):
        build(S.resolve(str(path), ["task.chart=rolling", *(f"constraints[{i}].seed=[2.5, 1.2, 0.0, 0.0, 0.0]"
                                                           for i in (0, 1))]))
    with pytest.raises(S.ScenarioError, match=r"task\.basis.*must be one of"):
        build(S.resolve(str(path), ["task.basis=contact"]))


def test_a_compiled_controller_follows_the_contact_far_from_its_seed():
    """The compiled control sample warm-starts the model's contact solve and the contact chart's in
    the controller's own copies of the parameters (made afresh by reset()): along a passive slide
    that takes the contact up to 2 rad from the seed, eq. 20 in a FrameTaskChart and in the
    library's eta-chart runs compiled at every sample checked (seed-started, the solves fail or land
    on the torus's far side beyond about 1.5 rad) and gives the per-call controller's torques to
    1e-10, and a reset controller repeats its first run bitwise."""
    from conmech.backends.arm_chart import ArmContactChart
    from conmech.backends.frame_chart import FrameTaskChart
    from conmech.backends.pinocchio import PinocchioSystem, SurfaceOnSurface

    model, q, obj, fin, seed, Ro, po = _ur5_on_torus()
    slide = SurfaceOnSurface("tool0", obj, fin, seed, rotation=Ro, position=po)
    system = PinocchioSystem(model, [slide])
    V = np.linalg.svd(system.constraint_jacobian(q))[2]
    run = cm.simulate(system, None, q, 3.0 * (V[-1] + V[-2]), 0.8, control_period=1e-3)
    warm = slide.create_data()  # followed along the run
    far = max(np.abs(_wrap(slide.contact.contact_at(*_tool_pose(model, x), None, warm).eta - seed)).max()
              for x in run.q[::20])
    assert far > 1.8  # how far the contact went [rad]
    contact = SurfaceContactChart(obj, fin, rotation=Ro, position=po, seed=seed)
    for chart in (FrameTaskChart(system, ["tool0.x", "tool0.y", "q3", "q4", "q5"], seed=q),
                  ArmContactChart(model, "tool0", contact, system=system, seed=q)):  # no chart solve / one
        ref = FunctionReference(lambda t, phi0=chart.inverse(q): phi0, lambda t: np.zeros(5), lambda t: np.zeros(5))
        ctrls = [cm.HybridPositionForceController(system, chart, 10.0, 5.0, 1.0, ref, lam_d=[-2.0], compiled=c)
                 for c in (True, False)]
        assert ctrls[0].compiled_sample and not ctrls[1].compiled_sample

        def taus(ctrl):
            out = []
            for i in range(0, len(run.t), 20):
                f = system.constraint_jacobian(run.q[i]).T @ np.array([-2.0])
                out.append(ctrl.step(run.t[i], run.q[i], run.v[i], cm.Measurement(run.t[i], f)).tau)
            return np.array(out)

        fast, slow = taus(ctrls[0]), taus(ctrls[1])
        assert ctrls[0].fallbacks == 0  # every sample ran compiled
        assert np.abs(fast - slow).max() <= 1e-10 * np.abs(slow).max()
        ctrls[0].reset()
        assert np.array_equal(taus(ctrls[0]), fast)


def _tool_pose(model, q):
    """(R, p) of the UR5's tool0 at q."""
    import pinocchio as pin

    d = model.createData()
    pin.framesForwardKinematics(model, d, q)
    X = d.oMf[model.getFrameId("tool0")]
    return X.rotation, X.translation


def test_hybrid_control_of_an_arm_on_a_torus_in_the_library_chart():
    """Eq. 20 on the UR5 whose spheroid fingertip slides on a torus, with the eta-chart the library
    builds (ArmContactChart over SurfaceContactChart: no hand-written chart): the chart error
    follows eq. 22 up to the zero-order hold (it halves with the control period), the normal
    force reaches its 3 N and |H| stays below 1e-8 m."""
    from conmech.backends.arm_chart import ArmContactChart
    from conmech.backends.pinocchio import PinocchioSystem, SurfaceOnSurface

    model, q0, obj, fin, seed, Ro, po = _ur5_on_torus()
    system = PinocchioSystem(model, [SurfaceOnSurface("tool0", obj, fin, seed, rotation=Ro, position=po)])
    contact = SurfaceContactChart(obj, fin, rotation=Ro, position=po, seed=seed)
    chart = ArmContactChart(model, "tool0", contact, system=system, seed=q0)
    assert np.abs(_wrap(chart.inverse(q0) - seed)).max() <= 1e-12
    a, w = np.array([0.1, 0.15, 0.05, 0.05, 0.3]), 2.0
    ref = FunctionReference(lambda t: seed + a * np.sin(w * t), lambda t: a * w * np.cos(w * t),
                            lambda t: -a * w * w * np.sin(w * t))
    Kp, Kv = 40.0, 12.0
    eta0 = seed + np.array([0.01, -0.01, 0.01, 0.01, 0.03])
    q_start = chart.psi(eta0)
    devs = []
    for period in (1e-3, 5e-4):
        ctrl = cm.HybridPositionForceController(system, chart, Kp, Kv, 5.0, ref, lam_d=[-3.0])
        res = cm.simulate(system, ctrl, q_start, np.zeros(6), 0.6, control_period=period)
        e, ed = res.signals["e"], res.signals["edot"]
        e_an, _ = linear_error_response(Kp, Kv, e[0], ed[0], res.t)
        devs.append(np.abs(e - e_an).max() / np.abs(e[0]).max())
        assert abs(res.lam[-1, 0] + 3.0) <= 1e-2
        assert max(abs(system.constraint_residual(q)[0]) for q in res.q[::30]) <= 1e-8
    assert devs[0] <= 2e-2 and 0.4 <= devs[1] / devs[0] <= 0.6


@pytest.mark.parametrize("obj,finger", [("spheroid", "plane"), ("torus", "sphere")])
def test_surface_rolling_basis(obj, finger):
    """range B = ker of the four contact rows; ``E u`` are Montana's rates of the rolling twist;
    ``Bdot u`` against central differences of ``B`` along ``eta +- h E u``."""
    from conmech.contact.bases import SurfaceRollingBasis

    Ro = so3_exp(np.array([0.1, -0.3, 0.2]))
    basis = SurfaceRollingBasis(SURFACES[obj], SURFACES[finger], rotation=Ro, seed=ETA0)
    chart = SurfaceContactChart(SURFACES[obj], SURFACES[finger], rotation=Ro, seed=ETA0)
    basis = basis.with_data(basis.create_data())
    rng = np.random.default_rng(6)
    for _ in range(3):
        eta = ETA0 + rng.uniform(-0.05, 0.05, 5)
        q = chart.psi(eta)
        B = basis.jacobian(q)
        rows = basis.contact.contact(q).rows
        assert np.abs(rows @ B).max() <= 1e-13 * max(1.0, np.abs(B).max())
        assert np.linalg.svd(B, compute_uv=False)[-1] > 1e-3
        u = rng.normal(size=2)
        pair = basis.pair
        ed = basis.eta_rate(q, u)
        assert np.allclose(ed, pair.rates(eta, pair.rolling_twist(eta, u)), atol=1e-12)
        h = 1e-6
        dB = (basis.jacobian(chart.psi(eta + h * ed)) - basis.jacobian(chart.psi(eta - h * ed))) / (2 * h) @ u
        assert np.abs(dB - basis.jdot_u(q, u)).max() <= 1e-6 * max(1.0, np.abs(dB).max())
        assert np.allclose(basis.quasi_velocity(q, B @ u), u, atol=1e-12)


def test_compiled_and_per_call_paths_agree():
    """The rigid body with surface constraints runs on the compiled plant kernels, and they give the
    per-call path's trajectory (the same solve, called from Python) to 1e-11 over 0.3 s; the
    velocity/force controller's one-kernel sample equals its per-call step at a state."""
    obj, fin = SURFACES["spheroid"], SURFACES["plane"]
    seed = np.array([0.5, 0.0, 0.0, 0.0, 0.0])
    cons = [SurfaceContact(obj, fin, seed=seed), SurfaceRolling(obj, fin, seed=seed)]
    body = RigidBody(0.91, [0.0025, 0.0025, 0.005], constraints=cons)
    assert body.plant_model() is not None
    chart = SurfaceContactChart(obj, fin, seed=seed)
    from conmech.contact.bases import SurfaceRollingBasis

    basis = SurfaceRollingBasis(obj, fin, seed=seed)
    q0 = chart.psi(seed)
    v0 = basis.jacobian(q0) @ np.array([0.02, -0.01])
    runs = [cm.simulate(body, None, q0, v0, 0.3, control_period=1e-3, compiled=c) for c in (True, False)]
    assert runs[0].info["compiled"] and not runs[1].info["compiled"]
    assert np.abs(runs[0].q - runs[1].q).max() <= 1e-11 and np.abs(runs[0].lam - runs[1].lam).max() <= 1e-8
    ref = FunctionReference(lambda t: np.array([0.01, 0.0]), lambda t: np.zeros(2), lambda t: np.zeros(2))
    steps = []
    q, v = runs[0].q[100], runs[0].v[100]
    f = body.constraint_jacobian(q).T @ runs[0].lam[100]  # the sensed generalized constraint force
    for compiled in (True, False):
        ctrl = cm.HybridVelocityForceController(body, basis, 5.0, 0.02, ref, lam_d=[2.0, 0.1, 0.0, 0.0],
                                                compiled=compiled)
        steps.append(ctrl.step(0.0, q, v, cm.Measurement(0.0, f)))
    assert np.abs(steps[0].tau - steps[1].tau).max() <= 1e-10 * max(1.0, np.abs(steps[1].tau).max())
    assert np.abs(steps[0].tau).max() > 1e-3
    with pytest.raises(cm.ShapeError, match="measurement.force"):  # multipliers where the force goes
        ctrl.step(0.0, q, v, cm.Measurement(0.0, runs[0].lam[100]))


def test_a_solve_failing_in_the_compiled_plant_says_so():
    """A flat finger rolled over a sphere's pole (where its parametrization ends) stops the compiled
    run with an error that names the contact solve as a cause."""
    obj, fin = SURFACES["sphere"], SURFACES["plane"]
    seed = np.array([1.3, 0.0, 0.0, 0.0, 0.0])
    con = SurfaceContact(obj, fin, seed=seed)
    body = RigidBody(0.2, [1e-3, 1e-3, 1e-3], gravity=0.0, constraints=[con])
    R, p = ContactPair(obj, fin).finger_pose(seed)
    q0 = np.concatenate((p, rot_to_quat(R)))
    v0 = np.array([0.0, 0.0, 0.0, 0.0, -2.0, 0.0])  # a body twist that rolls the finger towards the pole
    assert abs(con.rows(q0) @ v0).max() <= 1e-12
    with pytest.raises(cm.SimulationError, match="iterative solve failed"):
        cm.simulate(body, None, q0, v0, 1.0, control_period=1e-3)


def test_long_excursions_and_domain_errors():
    """With its data the chart follows the contact once around a torus (v_o over 2 pi: the
    coordinate wraps, the period is declared) and the warm start follows; a contact past a
    sphere's pole is refused by the compiled kernel (a domain error, not a root in the wrong
    parametrization); bad warm starts are refused before the kernel writes into them."""
    obj, fin = SURFACES["torus"], SURFACES["sphere"]
    ch = SurfaceContactChart(obj, fin, seed=np.array([0.0, 0.0, 0.0, 0.0, 0.3]))
    assert ch.period == (2 * np.pi, 2 * np.pi, None, 2 * np.pi, 2 * np.pi)
    view = ch.with_data(ch.create_data())
    for v_o in np.linspace(0.0, 2 * np.pi + 0.5, 60):
        eta = np.array([0.4, v_o, 0.1, -0.2, 0.3])
        got = view.inverse(ch.psi(eta))
        d = got - eta
        d[[0, 1, 3, 4]] = (d[[0, 1, 3, 4]] + np.pi) % (2 * np.pi) - np.pi
        assert np.abs(d).max() <= 1e-10
    sph = SurfaceContactChart(SURFACES["sphere"], SURFACES["plane"], seed=np.array([1.2, 0.0, 0.0, 0.0, 0.0]))
    q = sph.psi(np.array([1.2, 0.0, 0.0, 0.0, 0.0]))
    past = ContactPair(SURFACES["sphere"], SURFACES["plane"]).finger_pose(np.array([1.45, 0.0, 0.0, 0.0, 0.0]))
    from conmech.geometry.se3 import rot_to_quat as r2q

    q_pole = np.concatenate((past[1], r2q(past[0])))
    # the same pose, reached from the other side of the pole: u > pi/2 is outside the domain
    sph.evaluate(q, np.zeros(6))
    flipped = SurfaceContactChart(SURFACES["sphere"], SURFACES["plane"], seed=np.array([1.7, np.pi, 0.0, 0.0, 0.0]))
    with pytest.raises(ChartDomainError, match="domain"):
        flipped.evaluate(q_pole, np.zeros(6))
    con = SurfaceContact(SURFACES["sphere"], SURFACES["plane"])
    with pytest.raises(cm.ShapeError, match="warm"):
        con.pair.contact(np.eye(3), np.array([0.0, 0.0, 0.2]), warm=np.zeros(2))
    with pytest.raises(cm.ShapeError, match="data"):
        RigidBody(1.0, [1.0, 1.0, 1.0], constraints=[con]).with_data((np.zeros(3),))
    with pytest.raises(cm.ShapeError, match="seed"):
        SurfaceContact(SURFACES["sphere"], SURFACES["plane"], seed=np.zeros(7))


def test_the_compiled_plant_follows_a_contact_far_from_its_seed():
    """A ball (a sphere fingertip about its centre of mass, no gravity) slides twice around a
    cylinder: the compiled plant starts each solve where its last one ended (its own copy of the
    parameters), so the contact is followed through 4 pi from the seed with |H| <= 1e-9 m, the
    trajectory equals the per-call path's (which warm-starts from the body's data), and a second
    run repeats the first bitwise."""
    obj, fin = SURFACES["cylinder"], SURFACES["sphere"]
    seed = np.array([0.0, 0.0, 0.3, 0.0, 0.0])  # the ball touches the cylinder at u = 0
    con = SurfaceContact(obj, fin, seed=seed)
    body = RigidBody(0.2, [1e-3, 1e-3, 1e-3], gravity=0.0, constraints=[con])
    R, p = ContactPair(obj, fin).finger_pose(seed)
    w = 2 * np.pi  # rad/s about the cylinder's axis (z): a rigid rotation keeps the contact
    q0 = np.concatenate((p, rot_to_quat(R)))
    v0 = np.concatenate((R.T @ np.cross([0.0, 0.0, w], p), R.T @ np.array([0.0, 0.0, w])))
    assert abs(con.rows(q0) @ v0).max() < 1e-12
    runs = [cm.simulate(body, None, q0, v0, 2.0, control_period=2e-3, compiled=c) for c in (True, True, False)]
    assert runs[0].info["compiled"] and not runs[2].info["compiled"]
    assert np.array_equal(runs[0].q, runs[1].q)
    turned = np.unwrap(np.arctan2(runs[0].q[:, 1], runs[0].q[:, 0]))
    assert turned[-1] - turned[0] == pytest.approx(4 * np.pi, rel=1e-3)
    assert runs[0].constraint_violation.max() <= 1e-9
    assert np.abs(runs[0].q - runs[2].q).max() <= 1e-9


def test_a_velocity_basis_of_an_arm_rolling_on_a_torus():
    """FrameVelocityBasis on the UR5 with its spheroid fingertip rolling on a torus (the normal row
    and three rolling rows, nonholonomic; m = 2): with the tool frame's world angular velocity
    (wx, wy) as quasi-velocities, J spans ker A and u = J_s J u; Jdot u is the central difference of
    J along q' = J u; the compiled control sample (one pass of the tree with the pair's solve) gives
    the per-call torques; then eq. 21 on conmech's plant: the velocity error decays as
    exp(-K_p t) (the closed loop (u - u_d)' + K_p (u - u_d) = 0, up to the zero-order hold), the
    normal force's error decays to 1 % of lambda_d, the contact neither slips nor opens, and no
    sample falls back."""
    from conmech.backends.frame_chart import FrameVelocityBasis
    from conmech.backends.pinocchio import PinocchioSystem, RollingOnSurface, SurfaceOnSurface

    model, q, obj, fin, seed, Ro, po = _ur5_on_torus()
    arm = PinocchioSystem(model, [SurfaceOnSurface("tool0", obj, fin, seed, rotation=Ro, position=po),
                                  RollingOnSurface("tool0", obj, fin, seed, rotation=Ro, position=po)])
    basis = FrameVelocityBasis(arm, ["tool0.wx", "tool0.wy"])
    with pytest.raises(ValueError, match="leave 2 free velocities"):
        FrameVelocityBasis(arm, ["tool0.wx"])
    J = basis.jacobian(q)
    A = arm.constraint_jacobian(q)
    assert J.shape == (6, 2) and np.abs(A @ J).max() <= 1e-12 * np.abs(A).max()
    u = np.array([0.3, -0.2])
    assert np.abs(basis.quasi_velocity(q, J @ u) - u).max() <= 1e-12
    assert basis.last_condition < 1e3
    h = 1e-5
    v = J @ u
    fd = (basis.jacobian(q + h * v) - basis.jacobian(q - h * v)) @ u / (2 * h)
    jd = basis.jdot_u(q, u)
    assert np.abs(jd - fd).max() <= 1e-6 * max(1.0, np.abs(jd).max()) and np.abs(jd).max() > 1e-2
    ref = cm.ConstantReference(np.array([0.4, 0.1]))
    lam_d = [3.0, 0.0, 0.0, 0.0]
    steps = []
    for compiled in (True, False):
        ctrl = cm.HybridVelocityForceController(arm, basis, 20.0, 5.0, ref, lam_d=lam_d, compiled=compiled)
        assert ctrl.compiled_sample is compiled
        steps.append(ctrl.step(0.0, q, v, cm.Measurement(0.0, np.zeros(6))))
    assert np.abs(steps[0].tau - steps[1].tau).max() <= 1e-9 * max(1.0, np.abs(steps[1].tau).max())
    ctrl = cm.HybridVelocityForceController(arm, basis, 20.0, 5.0, ref, lam_d=lam_d)
    res = cm.simulate(arm, ctrl, q, v, 0.4, control_period=1e-3)
    assert ctrl.fallbacks == 0 and res.info["compiled"]
    e = res.signals["e_u"]
    t = res.t[:len(e)]
    predicted = np.outer(np.exp(-20.0 * (t - t[0])), e[0])
    assert np.abs(e - predicted).max() <= 0.03 * np.abs(e[0]).max()
    assert np.abs(e[-1]).max() <= 1e-3 * np.abs(e[0]).max()
    # the force error: the zero-order hold's during the velocity transient, then the integral's exp(-K_I t)
    err = np.abs(res.lam[:, 0] - 3.0)
    assert err[-1] <= 0.03 and err[-1] <= 0.3 * err.max() and res.constraint_violation.max() <= 1e-9
    slip = max(np.abs(arm.constraint_jacobian(x)[1:] @ w).max() for x, w in zip(res.q[::40], res.v[::40]))
    assert slip <= 1e-8
