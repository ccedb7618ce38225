"""The single-source core: one kernel per algorithm, two backends, the rank decision, one loop."""

import threading
import warnings
from fractions import Fraction
from pathlib import Path

import numba
import numpy as np
import pytest
import sympy as sp

import conmech as cm
from conmech.control.laws import LawData
from conmech.examples import ellipse as ex
from conmech.examples.spherical_pendulum import initial_state
from conmech.linalg import lower_solve
from conmech.models import spherical_pendulum
from conmech.models.rolling_disk import rolling_disk
from conmech.scenario import builtin
from conmech.scenario.build import make_controller
from conmech.simulation import Baumgarte, Projection

ELLIPSE = builtin("ellipse")

# -- the backend switch ---------------------------------------------------------------------------
def test_backend_switch_is_scoped_and_validated():
    assert cm.backend() == "numba"
    with cm.backend("python"):
        assert cm.backend() == "python"
        with cm.backend("numba"):
            assert cm.backend() == "numba"
        assert cm.backend() == "python"
    assert cm.backend() == "numba"
    with pytest.raises(ValueError, match="unknown backend"):
        cm.backend("fortran")


def test_python_backend_really_runs_the_python_source():
    """Exact rational arithmetic goes through the plain-Python form (numba cannot type it)."""
    L = np.array([[Fraction(2), Fraction(0)], [Fraction(1), Fraction(3)]], dtype=object)
    x = np.array([Fraction(4), Fraction(5)], dtype=object)
    with cm.backend("python"):
        lower_solve(L, x)
    assert list(x) == [Fraction(2), Fraction(1)]
    with pytest.raises(numba.core.errors.TypingError):  # the compiled form cannot run object arrays
        lower_solve(L, np.array([Fraction(4), Fraction(5)], dtype=object))


def test_generated_model_terms_agree_with_sympy_in_both_backends(rng):
    """A SymbolicSystem's generated kernel equals direct SymPy evaluation of its matrices."""
    sc = ex.hybrid_scenario(chart="s")
    for sys_ in (sc.plant, spherical_pendulum(), rolling_disk(k=2.0, c=0.3)):
        syms = list(sys_.q_sym) + list(sys_.v_sym) + list(sys_.param_sym)
        ref = sp.lambdify(syms, [sys_.M_sym, sys_.C_sym, sys_.N_sym, sys_.A_sym, sys_.b_sym], "numpy")
        for _ in range(2):
            q, v = rng.normal(size=sys_.n), rng.normal(size=sys_.n)
            want = ref(*q, *v, *sys_.parameters.values())
            for backend in ("numba", "python"):
                with cm.backend(backend):
                    got = sys_.terms(q, v)
                for x, y in zip(got, want):
                    y = np.asarray(y, float).reshape(np.shape(x))
                    assert np.allclose(x, y, rtol=1e-13, atol=1e-13)


# -- the rank decision ----------------------------------------------------------------------------
def test_ill_conditioned_independent_rows_are_accurate():
    """cond(A) = 2e8 and 1e10: accepted as full rank, qdd to 1e-6 relative (exact solution known)."""
    for eps in (1e-8, 1e-10):
        A = np.array([[1.0, 0.0, 0.0], [1.0, eps, 0.0]])
        b = np.array([0.3, -0.2])
        tau = np.array([1.0, 2.0, 3.0])
        r = cm.constrained_dynamics(np.eye(3), np.zeros(3), A, b, tau)
        exact = np.array([-b[0], (b[0] - b[1]) / eps, tau[2]])  # A qdd = -b, the free part tau
        assert r.rank == 2
        assert np.abs(r.qdd - exact).max() <= 1e-6 * np.abs(exact).max()
        assert np.isfinite(r.lam).all()
        P = cm.projections(np.eye(3), A)
        assert np.allclose(P.Pw, np.diag([0.0, 0.0, 1.0]), atol=1e-6)
        Pw = LawData(3, 2).force_projection(np.eye(3), A)  # the controller's path: no NaN
        assert np.allclose(Pw, np.diag([0.0, 0.0, 1.0]), atol=1e-6)


def test_numerically_dependent_rows_are_named_not_solved():
    A = np.array([[2e-8, 0.0, 0.0], [1.0, 2e-8, 0.0]])  # numerical rank 1
    with pytest.raises(cm.RankDeficientError, match=r"rows \[0\]") as ei:
        cm.constrained_dynamics(np.eye(3), np.zeros(3), A, np.zeros(2), np.ones(3))
    assert ei.value.rank == 1 and ei.value.dependent_rows == (0,)
    with pytest.raises(cm.RankDeficientError):
        cm.projections(np.eye(3), A)
    with pytest.raises(cm.RankDeficientError):
        LawData(3, 2).force_projection(np.eye(3), A)
    with pytest.raises(cm.RankDeficientError):
        cm.constraint_force_coordinates(A, np.ones(3))
    with pytest.warns(cm.RankDeficiencyWarning):
        r = cm.constrained_dynamics(np.eye(3), np.zeros(3), A, np.zeros(2), np.ones(3), on_dependent="min_norm")
    assert np.isfinite(r.lam).all() and np.abs(A @ r.qdd).max() < 1e-12


def test_min_norm_simulation_warns_once():
    """A loop with a duplicated row: one RankDeficiencyWarning for the whole run."""
    q, v = sp.symbols("x y"), sp.symbols("xd yd")
    sys_ = cm.SymbolicSystem(q, v, kinetic=(v[0] ** 2 + v[1] ** 2) / 2, potential=9.81 * q[1],
                             holonomic=[q[0] ** 2 + q[1] ** 2 - 1, 2 * (q[0] ** 2 + q[1] ** 2 - 1)])
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        res = cm.simulate(sys_, None, [1.0, 0.0], [0.0, 0.0], 0.1, on_dependent="min_norm")
    hits = [w for w in rec if issubclass(w.category, cm.RankDeficiencyWarning)]
    assert len(hits) == 1 and ("rows [0]" in str(hits[0].message) or "rows [1]" in str(hits[0].message))
    assert res.info["rank_min"] == 1 and res.constraint_violation.max() < 1e-12
    with pytest.raises(cm.RankDeficientError):
        cm.simulate(sys_, None, [1.0, 0.0], [0.0, 0.0], 0.01)


# -- one loop, compiled or per stage ----------------------------------------------------------------
@pytest.mark.parametrize("stab", ["projection", "none", Baumgarte(alpha=20.0, beta=20.0)])
def test_compiled_plant_equals_per_stage_plant(stab):
    p = spherical_pendulum()
    q0, v0 = initial_state()
    a = cm.simulate(p, None, q0 * (1 + 1e-7), v0, 1.0, stabilization=stab, compiled=True, initial_tol=np.inf)
    b = cm.simulate(p, None, q0 * (1 + 1e-7), v0, 1.0, stabilization=stab, compiled=False, initial_tol=np.inf)
    assert a.info["compiled"] and not b.info["compiled"]
    assert np.max(np.abs(a.q - b.q)) < 1e-12 and np.max(np.abs(a.lam - b.lam)) < 1e-10
    assert np.max(np.abs(a.constraint_violation - b.constraint_violation)) < 1e-12


def test_python_backend_closed_loop_equals_numba():
    sc = ex.hybrid_scenario()
    fast = cm.simulate(sc.plant, sc.controller, sc.q0, sc.v0, 0.1)
    sc2 = ex.hybrid_scenario()
    with cm.backend("python"):
        slow = cm.simulate(sc2.plant, sc2.controller, sc2.q0, sc2.v0, 0.1)
    assert fast.info["compiled"] and not slow.info["compiled"]
    assert np.max(np.abs(fast.q - slow.q)) < 1e-12
    assert np.max(np.abs(fast.tau - slow.tau)) < 1e-10
    assert np.max(np.abs(fast.signals["e"] - slow.signals["e"])) < 1e-12


def test_user_stabilization_subclass_is_run_or_refused_with_a_reason():
    calls = []

    class Logged(Projection):
        def correct(self, system, q, v):
            calls.append(1)
            return super().correct(system, q, v)

    p = spherical_pendulum()
    q0, v0 = initial_state()
    res = cm.simulate(p, None, q0, v0, 0.01, stabilization=Logged())
    assert calls and not res.info["compiled"]
    with pytest.raises(ValueError, match="overrides correct"):
        cm.simulate(p, None, q0, v0, 0.01, stabilization=Logged(), compiled=True)


def test_a_user_stabilization_runs_inside_the_same_rk4_kernel():
    """A Stabilization written by a user in numpy (Baumgarte's bias restated here as the
    independent reference; a post-step hook that only counts) is bound into the plant's RK4
    kernel and reproduces the compiled Baumgarte run."""
    calls = []

    class MyBaumgarte(cm.simulation.Stabilization):
        name = "my-baumgarte"

        def bias(self, system, q, v, A, b):
            return b + 2 * 20.0 * (A @ v) + 20.0**2 * np.concatenate(
                (system.constraint_residual(q), np.zeros(system.k - system.n_holonomic)))

        def correct(self, system, q, v):
            calls.append(1)
            return q, v

    p = spherical_pendulum()
    q0, v0 = initial_state()
    mine = cm.simulate(p, None, q0 * (1 + 1e-7), v0, 0.5, stabilization=MyBaumgarte(), initial_tol=np.inf)
    ref = cm.simulate(p, None, q0 * (1 + 1e-7), v0, 0.5, stabilization=Baumgarte(alpha=20.0, beta=20.0),
                      compiled=True, initial_tol=np.inf)
    assert len(calls) == 500 and not mine.info["compiled"] and ref.info["compiled"]
    assert ref.constraint_violation[-1] < 1e-3 * ref.constraint_violation[0]  # Baumgarte did act
    assert np.max(np.abs(mine.q - ref.q)) < 1e-12 and np.max(np.abs(mine.lam - ref.lam)) < 1e-10


def test_builtin_stabilization_methods_and_a_subclass_overriding_one_of_them():
    """Baumgarte.bias called directly adds 2 alpha A v + beta^2 H; a Baumgarte subclass that only
    overrides correct() runs (Python path, its inherited bias) and equals compiled Baumgarte."""
    p = spherical_pendulum()
    q, v = np.array([0.6, 0.0, -0.8]) * 1.001, np.array([0.0, 0.5, 0.1])
    A, b = p.constraint_jacobian(q), np.array([0.3])
    got = Baumgarte(alpha=2.0, beta=3.0).bias(p, q, v, A, b)
    assert got == pytest.approx(b + 4.0 * (A @ v) + 9.0 * p.constraint_residual(q), rel=1e-14)

    class Counted(Baumgarte):
        calls = 0

        def correct(self, system, q, v):
            Counted.calls += 1
            return q, v

    q0, v0 = initial_state()
    mine = cm.simulate(p, None, q0 * (1 + 1e-7), v0, 0.2, stabilization=Counted(alpha=20.0, beta=20.0),
                       initial_tol=np.inf)
    ref = cm.simulate(p, None, q0 * (1 + 1e-7), v0, 0.2, stabilization=Baumgarte(alpha=20.0, beta=20.0),
                      initial_tol=np.inf)
    assert Counted.calls == 200 and not mine.info["compiled"] and ref.info["compiled"]
    assert np.max(np.abs(mine.q - ref.q)) < 1e-12


def test_plant_failures_raise_the_descriptive_errors():
    q, v = sp.symbols("x y"), sp.symbols("xd yd")
    sys_ = cm.SymbolicSystem(q, v, mass_matrix=sp.Matrix([[1, 0], [0, q[0]]]), holonomic=[q[1]])
    with pytest.raises(cm.NotSPDError, match="not positive definite"):
        cm.simulate(sys_, None, [-1.0, 0.0], [0.0, 0.0], 0.01)


def test_a_failed_evaluation_is_named_not_blamed_on_the_metric():
    """A kernel status for terms that a failed evaluation left non-finite names the first bad entry
    (not numpy's LinAlgError from the eigenvalues of a NaN metric)."""
    from conmech.linalg import NOT_SPD, raise_status

    A = np.zeros((2, 3))
    A[1, 2] = np.nan
    with pytest.raises(cm.NonFiniteError, match=r"rows A has a non-finite entry at \(1, 2\)") as info:
        raise_status(NOT_SPD, M=np.eye(3), A=A, where="at t = 0.5 s: ")
    assert info.value.name == "A" and info.value.index == (1, 2)
    with pytest.raises(cm.NonFiniteError, match="M has a non-finite entry"):
        raise_status(NOT_SPD, M=np.full((2, 2), np.nan))


def test_two_threads_on_one_system_are_bitwise_equal_to_sequential_runs():
    """Model and data apart: plant, controller and integrator workspaces are per run."""
    sc = ex.hybrid_scenario()  # one plant, one model, one chart shared by every run

    def run(out, i):
        # a controller holds its own state: each thread builds its own from the shipped scenario
        ctrl = make_controller(ELLIPSE, sc.model, sc.chart, None, sc.reference, sc.lam_d)
        out[i] = cm.simulate(sc.plant, ctrl, sc.q0, sc.v0, 0.3)

    seq = [None, None]
    run(seq, 0)
    run(seq, 1)
    par = [None, None]
    threads = [threading.Thread(target=run, args=(par, i)) for i in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for a, b in zip(seq, par):
        assert np.array_equal(a.q, b.q) and np.array_equal(a.tau, b.tau) and np.array_equal(a.lam, b.lam)


def test_user_integrator_subclass_is_run_or_refused_with_a_reason():
    from conmech.simulation import RK4

    calls = []

    class Counting(RK4):
        def advance(self, system, accel, t, q, v, period, stab):
            calls.append(1)
            return super().advance(system, accel, t, q, v, period, stab)

    p = spherical_pendulum()
    q0, v0 = initial_state()
    res = cm.simulate(p, None, q0, v0, 0.01, integrator=Counting())
    assert len(calls) == 10 and not res.info["compiled"]
    with pytest.raises(ValueError, match="overrides RK4.advance"):
        cm.simulate(p, None, q0, v0, 0.01, integrator=Counting(), compiled=True)


@pytest.mark.parametrize("backend", ["numba", "python"])
def test_min_norm_solutions_equal_the_pseudo_inverse_reference(backend):
    """Random rank-deficient A (rank r < k, consistent bias): the rank found, lam, qdd and Lambda
    equal the explicit pseudo-inverse solution (numpy pinv of A M^-1 A^T)."""
    rng = np.random.default_rng(3)
    worst = 0.0
    with warnings.catch_warnings(), cm.backend(backend):
        warnings.simplefilter("ignore", cm.RankDeficiencyWarning)
        for _ in range(30 if backend == "numba" else 8):
            n = int(rng.integers(3, 9))
            k = int(rng.integers(2, n + 2))
            r = int(rng.integers(1, min(k, n)))
            X = rng.normal(size=(n, n))
            M = X @ X.T + np.eye(n)
            A = rng.normal(size=(k, r)) @ rng.normal(size=(r, n))
            h, tau, v = rng.normal(size=n), rng.normal(size=n), rng.normal(size=n)
            b = A @ v  # a consistent bias
            res = cm.constrained_dynamics(M, h, A, b, tau, on_dependent="min_norm")
            P = cm.projections(M, A, on_dependent="min_norm")
            Mi = np.linalg.inv(M)
            Gp = np.linalg.pinv(A @ Mi @ A.T, rcond=1e-10)
            lam = Gp @ (-b + A @ Mi @ (h - tau))
            qdd = Mi @ (tau - h + A.T @ lam)
            assert res.rank == r and P.rank == r
            for got, want in ((res.lam, lam), (res.qdd, qdd), (P.Lam, Gp)):
                worst = max(worst, np.abs(got - want).max() / max(1.0, np.abs(want).max()))
    assert worst < 1e-10


def test_boundary_errors_for_batches_rcond_and_mixed_ranks(rng):
    """Non-broadcasting batches raise ShapeError naming the arguments; a bad rcond raises
    ValueError; the reported tolerance is the one used; bases of a batch with mixed ranks are
    refused instead of being cut at the smallest rank."""
    M3, A2 = np.stack([np.eye(4)] * 3), np.stack([np.ones((2, 4))] * 2)
    with pytest.raises(cm.ShapeError, match=r"M \(3,\), A \(2,\)"):
        cm.constrained_dynamics(M3, np.zeros(4), A2, np.zeros(2), np.zeros(4))
    with pytest.raises(cm.ShapeError):
        cm.projections(M3, A2)
    with pytest.raises(cm.ShapeError):
        cm.constraint_force_coordinates(A2, np.zeros((3, 4)))
    for bad in (np.nan, -1.0, 2.0):
        with pytest.raises(ValueError, match="rcond must be"):
            cm.constrained_dynamics(np.eye(4), np.zeros(4), np.ones((2, 4)), np.zeros(2), np.ones(4), rcond=bad)
    with pytest.raises(cm.RankDeficientError, match="rank tolerance 1.0e-03"):
        cm.constrained_dynamics(np.eye(4), np.zeros(4), np.ones((2, 4)), np.zeros(2), np.ones(4), rcond=1e-3)
    X = rng.normal(size=(4, 4))
    M = X @ X.T + 4 * np.eye(4)
    A = rng.normal(size=(2, 4))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", cm.RankDeficiencyWarning)
        P = cm.projections(np.stack([M, M]), np.stack([A, np.vstack([A[0], A[0]])]), on_dependent="min_norm")
    assert P.rank == 1
    with pytest.raises(cm.RankDeficientError, match="different ranks"):
        P.tangent  # noqa: B018
    P2 = cm.projections(np.stack([M, M]), np.stack([A, A]))
    assert P2.tangent.shape == (2, 4, 2) and np.abs(A @ P2.tangent[0]).max() < 1e-12


@pytest.mark.parametrize("backend", ["numba", "python"])
def test_jacobi_svd_matches_lapack(backend, rng):
    """The one SVD kernel (one-sided Jacobi, no Gram matrix): singular values to ~eps relative of
    the largest, orthogonal V, A = U S V^T; also for tall, square and rank-deficient matrices."""
    from conmech.linalg import svd_jacobi

    cases = [rng.normal(size=(6, 6)), rng.normal(size=(7, 3)), rng.normal(size=(5, 1))]
    low = rng.normal(size=(6, 2)) @ rng.normal(size=(2, 4))  # rank 2
    graded = rng.normal(size=(6, 6)) @ np.diag(10.0 ** -np.arange(6))  # cond ~ 1e5
    with cm.backend(backend):
        for A in cases + [low, graded]:
            n, c = A.shape
            U, s, V = np.empty((n, c)), np.empty(c), np.empty((c, c))
            assert svd_jacobi(A, U, s, V) >= 0
            ref = np.linalg.svd(A, compute_uv=False)
            assert np.abs(s - ref).max() <= 1e-14 * ref[0]
            assert np.all(np.diff(s) <= 0)
            assert np.abs(V.T @ V - np.eye(c)).max() < 1e-14
            assert np.abs((U * s) @ V.T - A).max() < 1e-14 * ref[0]
        U, s, V = np.empty((6, 4)), np.empty(4), np.empty((4, 4))
        svd_jacobi(low, U, s, V)
        assert np.abs(s[2:]).max() < 1e-14 * s[0]  # the rank shows
        U, s, V = np.empty((6, 6)), np.empty(6), np.empty((6, 6))
        svd_jacobi(graded, U, s, V)
        assert abs(s[-1] / np.linalg.svd(graded, compute_uv=False)[-1] - 1) < 1e-9  # small ones keep accuracy


@pytest.mark.parametrize("backend", ["numba", "python"])
def test_jacobi_svd_converges_where_a_bound_of_eps_stalled(backend):
    """G = [J_s; A] (18 x 18) of go1's trunk chart at a state of a closed loop, on which the compiled
    Jacobi SVD (FMA contraction) never met the orthogonality bound eps (the computed dot product
    hovers at it) and reported no convergence after 60 sweeps, so the chart's monitor called a
    regular G (cond 173) singular; with the bound n eps it converges, to LAPACK's values."""
    from conmech.linalg import svd_jacobi

    G = np.load(Path(__file__).parent / "data" / "jacobi_stall_go1.npy")
    U, s, V = np.empty((18, 18)), np.empty(18), np.empty((18, 18))
    with cm.backend(backend):
        assert 0 <= svd_jacobi(G, U, s, V) < 20
    ref = np.linalg.svd(G, compute_uv=False)
    assert np.abs(s - ref).max() <= 1e-14 * ref[0] and abs(s[0] / s[-1] / (ref[0] / ref[-1]) - 1) < 1e-12
    assert np.abs(V.T @ V - np.eye(18)).max() < 1e-14 and np.abs((U * s) @ V.T - G).max() < 1e-14 * ref[0]


def test_minimal_norm_torque_kernel_equals_the_pseudo_inverse_in_both_backends(rng):
    """Eq. 38 is one kernel: both methods and both backends give numpy's pinv torque."""
    n, na, m = 7, 4, 3
    Pa = rng.normal(size=(n, m)) @ rng.normal(size=(m, na))
    tt = Pa @ rng.normal(size=na)
    ref = np.linalg.pinv(Pa) @ tt
    for backend in ("numba", "python"):
        with cm.backend(backend):
            for method in ("pinv", "paper"):
                sol = cm.minimal_norm_torque(Pa, tt, m, method=method)
                assert np.abs(sol.tau_a - ref).max() < 1e-12 * np.abs(ref).max(), (backend, method)
                assert sol.residual < 1e-12 and sol.null_space.shape == (na, na - m)
                assert np.abs(Pa @ sol.null_space).max() < 1e-12
    with pytest.raises(cm.ShapeError, match="tau_tilde"):
        cm.minimal_norm_torque(Pa, np.ones(3), m)


def test_boundary_checks_of_the_new_kernels(rng):
    """Validation at the public boundaries of the eq. 38 kernel, the SVD kernel, the rigid body's
    compiled form and the timing."""
    from conmech.contact.constraints import FlatFingerOnSphere
    from conmech.dynamics.rigid_body import RigidBody
    from conmech.linalg import svd_jacobi

    Pa = rng.normal(size=(5, 3))
    with pytest.raises(ValueError, match="singular_tol"):
        cm.minimal_norm_torque(Pa, Pa @ np.ones(3), 2, singular_tol=-1.0)
    with pytest.raises(ValueError, match="integer"):
        cm.minimal_norm_torque(Pa, Pa @ np.ones(3), 2.5)
    with pytest.raises(ValueError, match="method"):
        cm.minimal_norm_torque(Pa, Pa @ np.ones(3), 2, method="svd")
    for scale in (1e200, 1e-200):  # the SVD runs on the scaled matrix: no overflow, no underflow
        A = rng.normal(size=(6, 4)) * scale
        U, s, V = np.empty((6, 4)), np.empty(4), np.empty((4, 4))
        assert svd_jacobi(A, U, s, V) >= 0
        ref = np.linalg.svd(A / scale, compute_uv=False) * scale
        assert np.abs(s / ref - 1).max() < 1e-13
    assert svd_jacobi(np.ones((3, 4)), np.empty((3, 4)), np.empty(4), np.empty((4, 4))) == -1  # n < c

    class MyFinger(FlatFingerOnSphere):
        def rows(self, q):  # a user override: the compiled form would not run it
            return 2.0 * super().rows(q)

    assert RigidBody(1.0, (1.0, 1.0, 1.0), constraints=[FlatFingerOnSphere(np.zeros(3), 0.1)]).plant_model()
    assert RigidBody(1.0, (1.0, 1.0, 1.0), constraints=[MyFinger(np.zeros(3), 0.1)]).plant_model() is None
    with pytest.raises(ValueError, match="shorter than one control period"):
        cm.simulate(spherical_pendulum(), None, *initial_state(), 0.7e-3)


def test_controllers_refuse_a_chart_of_another_configuration_space():
    """A rigid-body chart (q of size 7) on a 6-joint arm, and too few actuators for T*Q, are refused
    when the controller is built."""
    pytest.importorskip("pinocchio")
    from conmech.contact.charts import FingerOnSphereChart
    from conmech.examples import closed_chains as cc
    from conmech.examples import ur5_sphere as ur

    arm = ur.ur5_scenario()[0]
    with pytest.raises(cm.ShapeError, match="nq"):
        cm.HybridPositionForceController(arm, FingerOnSphereChart(ur.RHO), ur.KP, ur.KV, ur.KI, ur.ur5_reference(),
                                         lam_d=[ur.LAM_D])
    mech = cc.parallel_planar()
    chart = cc.endpoint_chart(mech, (1, 1, 1))
    one = np.zeros(mech.n, dtype=bool)
    one[0] = True
    with pytest.raises(cm.ActuatorSingularityError, match="cannot span"):
        cm.MinimalNormTorqueController(mech, chart, 1.0, 1.0, np.zeros(2), actuated=one)
    with pytest.raises(ValueError, match="method"):
        cm.MinimalNormTorqueController(mech, chart, 1.0, 1.0, np.zeros(2), method="Paper")
