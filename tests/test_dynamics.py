"""Constrained forward dynamics (eq. 4), force coordinates, projected residuals (eqs. 6, 8)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import conmech as cm
from conftest import random_full_rank, random_spd
from conmech.control.laws import LawData

dims = st.tuples(st.integers(1, 9), st.integers(0, 6)).filter(lambda nk: nk[1] < nk[0])


def _problem(rng, n, k, batch=()):
    M = random_spd(rng, n, batch)
    A = random_full_rank(rng, k, n, batch)
    h = rng.normal(size=batch + (n,))
    b = rng.normal(size=batch + (k,))
    tau = rng.normal(size=batch + (n,))
    return M, h, A, b, tau


@settings(max_examples=60, deadline=None)
@given(dims, st.integers(0, 2**31 - 1), st.sampled_from([(), (4,), (2, 3)]))
def test_equations_of_motion_residuals(nk, seed, batch):
    n, k = nk
    rng = np.random.default_rng(seed)
    M, h, A, b, tau = _problem(rng, n, k, batch)
    r = cm.constrained_dynamics(M, h, A, b, tau)
    assert r.qdd.shape == batch + (n,) and r.lam.shape == batch + (k,)
    mv = lambda X, x: np.einsum("...ij,...j->...i", X, x)  # noqa: E731
    scale = 1 + np.abs(mv(M, r.qdd)).max() + np.abs(h).max() + np.abs(tau).max()
    eom = mv(M, r.qdd) + h - tau - np.einsum("...ji,...j->...i", A, r.lam)
    assert np.abs(eom).max() <= 1e-12 * scale
    con = mv(A, r.qdd) + b
    sa, sb = np.max(np.abs(A), initial=0), np.max(np.abs(b), initial=0)
    assert np.max(np.abs(con), initial=0) <= 1e-12 * (1 + sa * np.abs(r.qdd).max() + sb)
    assert np.allclose(r.constraint_force, np.einsum("...ji,...j->...i", A, r.lam))


def test_batched_equals_loop(rng):
    M, h, A, b, tau = _problem(rng, 6, 3, (5,))
    r = cm.constrained_dynamics(M, h, A, b, tau)
    for i in range(5):
        ri = cm.constrained_dynamics(M[i], h[i], A[i], b[i], tau[i])
        assert np.allclose(ri.qdd, r.qdd[i], rtol=1e-13, atol=1e-13)
        assert np.allclose(ri.lam, r.lam[i], rtol=1e-13, atol=1e-13)


def test_broadcast_shared_mass_matrix(rng):
    M, h, A, b, tau = _problem(rng, 4, 2)
    taus = rng.normal(size=(7, 4))
    r = cm.constrained_dynamics(M, h, A, b, taus)
    assert r.qdd.shape == (7, 4)
    assert np.allclose(r.qdd[3], cm.constrained_dynamics(M, h, A, b, taus[3]).qdd)


def test_cartesian_pendulum_closed_form_lambda():
    # planar pendulum in Cartesian coordinates: M = m I, N = (0, m g), H = (x^2 + y^2 - l^2)/2
    m, g, l = 2.0, 9.81, 1.5
    for ang, speed in [(0.3, 0.0), (-1.1, 2.0), (2.5, -0.7)]:
        q = l * np.array([np.sin(ang), -np.cos(ang)])
        v = speed * np.array([np.cos(ang), np.sin(ang)])
        A = q[None, :]
        b = np.array([v @ v])
        r = cm.constrained_dynamics(m * np.eye(2), np.array([0, m * g]), A, b, np.zeros(2))
        lam = (m / l**2) * (-(v @ v) + g * q[1])  # tension along -q: A^T lam = lam q
        assert r.lam[0] == pytest.approx(lam, rel=1e-13)
        # rod tension (positive when pulling towards the pivot) = m v^2 / l + m g cos(ang)
        assert -r.lam[0] * l == pytest.approx(m * speed**2 / l + m * g * np.cos(ang), rel=1e-12)


def test_duplicated_row_raises_or_gives_min_norm(rng):
    M, h, A, b, tau = _problem(rng, 5, 2)
    A3 = np.vstack([A, A[1]])
    b3 = np.append(b, b[1])
    with pytest.raises(cm.RankDeficientError, match=r"rank 2 < k = 3"):
        cm.constrained_dynamics(M, h, A3, b3, tau)
    with pytest.warns(cm.RankDeficiencyWarning):
        r3 = cm.constrained_dynamics(M, h, A3, b3, tau, on_dependent="min_norm")
    r = cm.constrained_dynamics(M, h, A, b, tau)
    assert np.allclose(r3.qdd, r.qdd, atol=1e-12)
    assert np.allclose(r3.constraint_force, r.constraint_force, atol=1e-12)
    # the duplicated row shares the multiplier equally (minimum norm)
    assert np.allclose(r3.lam, [r.lam[0], r.lam[1] / 2, r.lam[1] / 2], atol=1e-12)
    assert r3.rank == 2


def test_bad_inputs(rng):
    M, h, A, b, tau = _problem(rng, 3, 1)
    with pytest.raises(cm.ShapeError, match=r"h has the wrong shape: expected \(\.\.\., 3\), got \(4,\)"):
        cm.constrained_dynamics(M, np.ones(4), A, b, tau)
    with pytest.raises(cm.ShapeError, match=r"b has the wrong shape"):
        cm.constrained_dynamics(M, h, A, np.ones(2), tau)
    with pytest.raises(cm.NonFiniteError, match="tau"):
        cm.constrained_dynamics(M, h, A, b, np.array([0, np.inf, 0]))
    with pytest.raises(cm.NotSPDError, match="M is not positive definite"):
        cm.constrained_dynamics(-M, h, A, b, tau)


def test_force_coordinates_and_residual(rng):
    A = random_full_rank(rng, 2, 5)
    lam = np.array([0.7, -1.3])
    w = rng.normal(size=5)
    w -= A.T @ np.linalg.lstsq(A.T, w, rcond=None)[0]  # Euclidean-orthogonal to range A^T
    fc = cm.constraint_force_coordinates(A, A.T @ lam + w)
    assert np.allclose(fc.lam, lam, atol=1e-12)
    assert np.allclose(fc.residual, w, atol=1e-12)
    assert np.allclose(fc.force, A.T @ lam, atol=1e-12)
    # batched, and equal to (A A^T)^{-1} A f
    Ab = random_full_rank(rng, 3, 6, (4,))
    f = rng.normal(size=(4, 6))
    fcb = cm.constraint_force_coordinates(Ab, f)
    ref = np.stack([np.linalg.solve(Ab[i] @ Ab[i].T, Ab[i] @ f[i]) for i in range(4)])
    assert np.allclose(fcb.lam, ref, rtol=1e-11)
    assert np.allclose(LawData(6, 3).force_coordinates(Ab[0], f[0]), ref[0], rtol=1e-11)
    with pytest.warns(cm.RankDeficiencyWarning):
        fd = cm.constraint_force_coordinates(np.vstack([A, A[0]]), A.T @ lam, on_dependent="min_norm")
    assert np.allclose(np.vstack([A, A[0]]).T @ fd.lam, A.T @ lam, atol=1e-12)


def test_projected_residuals_vanish_at_solution_and_not_elsewhere(rng):
    n, k = 6, 2
    M, _, A, b, tau = _problem(rng, n, k)
    C, N = rng.normal(size=n), rng.normal(size=n)
    r = cm.constrained_dynamics(M, C + N, A, b, tau)
    res = cm.projected_residuals(M, C, N, A, tau, r.qdd, r.lam, b)
    assert np.abs(res.tangential).max() < 1e-12 * 10
    assert np.abs(res.normal).max() < 1e-12 * 10
    assert np.abs(res.constraint).max() < 1e-12 * 10
    bad = cm.projected_residuals(M, C, N, A, tau, r.qdd + 1e-3 * rng.normal(size=n), r.lam, b)
    assert np.abs(bad.tangential).max() > 1e-6 and np.abs(bad.normal).max() > 1e-6
    # eq. 5: M qdd + A^T Lambda b + P_w C + P_w N = P_w tau
    P = cm.projections(M, A)
    eq5 = M @ r.qdd + A.T @ P.Lam @ b + P.Pw @ (C + N) - P.Pw @ tau
    assert np.abs(eq5).max() < 1e-11


def test_second_fundamental_form_equals_normal_part(rng):
    n, k = 5, 2
    M, _, A, b, _ = _problem(rng, n, k)
    C = rng.normal(size=n)
    v = cm.projections(M, A).tangent @ rng.normal(size=n - k)
    S = cm.second_fundamental_form(M, C, A, b, v)
    r = cm.constrained_dynamics(M, C, A, b, rng.normal(size=n))  # any tau: S does not depend on it
    split = cm.levi_civita_split(M, C, A, r.qdd)
    assert np.allclose(S, split.curvature, atol=1e-12)
    assert np.allclose(split.induced + split.curvature, split.nabla)
    with pytest.raises(ValueError, match="not tangent"):
        cm.second_fundamental_form(M, C, A, b, v + A[0])


def _explicit_inverse(M, h, A, b, tau):
    """Independent reference: eq. 4 with explicit inverses."""
    Mi = np.linalg.inv(M)
    if A.shape[0] == 0:
        return Mi @ (tau - h), np.zeros(0)
    lam = np.linalg.inv(A @ Mi @ A.T) @ (-b + A @ Mi @ (h - tau))
    return Mi @ (tau - h + A.T @ lam), lam


@pytest.mark.parametrize("backend", ["numba", "python"])
def test_both_backends_agree_with_an_explicit_inverse_reference(rng, backend):
    for n, k in [(2, 1), (6, 1), (6, 3), (7, 6), (12, 0)]:
        M, h, A, b, tau = _problem(rng, n, k)
        with cm.backend(backend):
            r = cm.constrained_dynamics(M, h, A, b, tau)
            law = LawData(n, k)
            Pw = law.force_projection(M, A) if k else None
        qdd, lam = _explicit_inverse(M, h, A, b, tau)
        assert np.allclose(r.qdd, qdd, rtol=1e-10, atol=1e-10) and np.allclose(r.lam, lam, rtol=1e-10, atol=1e-10)
        if k:
            Mi = np.linalg.inv(M)
            assert np.allclose(Pw, np.eye(n) - A.T @ np.linalg.inv(A @ Mi @ A.T) @ A @ Mi, atol=1e-10)


def test_controller_kernels_report_dependent_rows_and_bad_mass_matrices(rng):
    M, h, A, b, tau = _problem(rng, 4, 2)
    A3 = np.vstack([A, A[0]])
    law = LawData(4, 3)
    with pytest.raises(cm.RankDeficientError, match=r"rows \[(0|2)\]"):
        law.force_projection(M, A3)
    with pytest.raises(cm.RankDeficientError):
        law.force_coordinates(A3, rng.normal(size=4))
    with pytest.raises(cm.NotSPDError):
        LawData(4, 2).force_projection(-M, A)


def test_batched_compiled_kernel_agrees_and_reports(rng):
    B, n, k = 200, 6, 3
    M = random_spd(rng, n, (B,))
    A = random_full_rank(rng, k, n, (B,))
    h, b, tau = rng.normal(size=(B, n)), rng.normal(size=(B, k)), rng.normal(size=(B, n))
    out = cm.batched_constrained_dynamics(M, h, A, b, tau)
    qdd, lam, Pw = out.qdd, out.lam, out.Pw
    ref = cm.constrained_dynamics(M, h, A, b, tau)
    assert np.allclose(qdd, ref.qdd, rtol=1e-11, atol=1e-11) and np.allclose(lam, ref.lam, rtol=1e-11, atol=1e-11)
    assert np.allclose(Pw, cm.projections(M, A).Pw, atol=1e-12)
    A2 = A.copy()
    A2[17, 2] = 2 * A2[17, 0]
    with pytest.raises(cm.RankDeficientError, match="batch entry 17"):
        cm.batched_constrained_dynamics(M, h, A2, b, tau)
    M2 = M.copy()
    M2[5] = -M2[5]
    with pytest.raises(cm.NotSPDError, match="batch entry 5: M is not positive definite"):
        cm.batched_constrained_dynamics(M2, h, A, b, tau)
    with pytest.raises(cm.ShapeError):
        cm.batched_constrained_dynamics(M, h[:5], A, b, tau)
    h2 = h.copy()
    h2[9, 1] = np.nan
    with pytest.raises(cm.NonFiniteError, match="batch entry 9: h contains a non-finite value nan"):
        cm.batched_constrained_dynamics(M, h2, A, b, tau)


def test_batches_split_over_threads_equal_one_thread_bitwise(rng, monkeypatch):
    """The batch kernels run in contiguous pieces on a thread pool (CONMECH_NUM_THREADS); each
    state is independent, so the split changes nothing — and the error names the global entry."""
    B, n, k = 3 * 2048, 6, 3
    M, h, A, b, tau = _problem(rng, n, k, (B,))
    runs = {}
    for threads in ("1", "3"):
        monkeypatch.setenv("CONMECH_NUM_THREADS", threads)
        runs[threads] = (cm.constrained_dynamics(M, h, A, b, tau), cm.batched_constrained_dynamics(M, h, A, b, tau),
                         cm.projections(M, A), cm.constraint_force_coordinates(A, tau))
    one, three = runs["1"], runs["3"]
    for x, y in ((one[0].qdd, three[0].qdd), (one[0].lam, three[0].lam), (one[1].qdd, three[1].qdd),
                 (one[1].Pw, three[1].Pw), (one[2].Pw, three[2].Pw), (one[3].lam, three[3].lam)):
        assert np.array_equal(x, y)
    A2 = A.copy()
    A2[5000] = A2[5000, [0, 0, 2]]  # two equal rows, in the last of three pieces
    with pytest.raises(cm.RankDeficientError, match="batch entry 5000"):
        cm.batched_constrained_dynamics(M, h, A2, b, tau)
    monkeypatch.setenv("CONMECH_NUM_THREADS", "two")
    with pytest.raises(ValueError, match="CONMECH_NUM_THREADS"):
        cm.constrained_dynamics(M, h, A, b, tau)


def test_batches_from_many_threads_and_a_forked_child(rng, monkeypatch):
    """Callers on several threads with batch sizes that need different pools all get the
    one-thread results; a process forked after the pool exists still computes (no dead pool)."""
    import multiprocessing
    import threading

    monkeypatch.setenv("CONMECH_NUM_THREADS", "4")
    M, h, A, b, tau = _problem(rng, 6, 3, (8192,))
    sizes = (4096, 6144, 8192)  # 2, 3 and 4 pieces
    monkeypatch.setenv("CONMECH_NUM_THREADS", "1")
    ref = {B: cm.constrained_dynamics(M[:B], h[:B], A[:B], b[:B], tau[:B]).qdd for B in sizes}
    monkeypatch.setenv("CONMECH_NUM_THREADS", "4")
    got, errors = {}, []

    def work(i):
        try:
            B = sizes[i % 3]
            got[i] = (B, cm.constrained_dynamics(M[:B], h[:B], A[:B], b[:B], tau[:B]).qdd)
        except Exception as exc:  # pragma: no cover - reported below
            errors.append(exc)

    threads = [threading.Thread(target=work, args=(i,)) for i in range(9)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors and all(np.array_equal(q, ref[B]) for B, q in got.values())
    ctx = multiprocessing.get_context("fork")
    queue = ctx.Queue()
    child = ctx.Process(target=lambda: queue.put(cm.constrained_dynamics(M, h, A, b, tau).qdd.sum()))
    child.start()
    child.join(60)
    assert not child.is_alive() and queue.get(timeout=5) == pytest.approx(ref[8192].sum(), rel=1e-12)
    monkeypatch.setenv("CONMECH_NUM_THREADS", "0")
    with pytest.raises(ValueError, match="positive integer"):
        cm.constrained_dynamics(M, h, A, b, tau)
