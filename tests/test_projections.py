"""Lemma 1–2 identities of the projections (Section II.A), property-based, batched and not."""

import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import conmech as cm
from conftest import random_full_rank, random_spd

TOL = 1e-12


def mx(a):
    return float(np.max(np.abs(a), initial=0.0))

dims = st.tuples(st.integers(1, 8), st.integers(0, 7)).filter(lambda nk: nk[1] <= nk[0])


def _check_identities(P, M, A, W=None):
    W = M if W is None else W
    n = M.shape[-1]
    k = A.shape[-2]
    eye = np.eye(n)
    s = max(1.0, np.linalg.norm(P.Pw, axis=(-2, -1)).max(), np.linalg.norm(P.PT, axis=(-2, -1)).max())
    sw = np.linalg.norm(W, axis=(-2, -1)).max()
    assert mx(P.Pw @ P.Pw - P.Pw) <= TOL * s**2
    assert mx(P.PT @ P.PT - P.PT) <= TOL * s**2
    assert mx(P.Pw @ W - W @ P.PT) <= TOL * s * sw
    AT = np.swapaxes(A, -1, -2)
    sa = max(1.0, mx(A))
    assert mx(P.Pw @ AT) <= TOL * s * sa
    assert mx(A @ P.PT) <= TOL * s * sa
    assert mx(P.PT - np.swapaxes(P.Pw, -1, -2)) <= TOL * s
    # (I - Pw) f = f for f in range A^T; P_T v = v for v in ker A
    if k:
        lam = np.random.default_rng(1).normal(size=A.shape[:-2] + (k, 1))
        f = AT @ lam
        assert mx((eye - P.Pw) @ f - f) <= TOL * s * max(1, mx(f))
    V = P.tangent
    assert mx(P.PT @ V - V) <= TOL * s
    assert mx(A @ V) <= TOL * sa * n
    # M-orthogonality (P_T x)^T W (I - P_T) y = 0
    rng = np.random.default_rng(2)
    x = rng.normal(size=M.shape[:-1] + (1,))
    y = rng.normal(size=M.shape[:-1] + (1,))
    val = np.swapaxes(P.PT @ x, -1, -2) @ W @ ((eye - P.PT) @ y)
    assert mx(val) <= TOL * s**2 * sw * (1 + mx(x) * mx(y)) * n
    # bases: T*Q = W TQ annihilates TQ⊥; dimensions
    assert P.tangent.shape[-1] == n - k and P.tangent_perp.shape[-1] == k
    if k:
        assert mx(np.swapaxes(P.cotangent, -1, -2) @ P.tangent_perp) <= TOL * sw * n


@settings(max_examples=60, deadline=None)
@given(dims, st.integers(0, 2**31 - 1))
def test_lemma_identities_unbatched(nk, seed):
    n, k = nk
    rng = np.random.default_rng(seed)
    M = random_spd(rng, n)
    A = random_full_rank(rng, k, n)
    _check_identities(cm.projections(M, A), M, A)


@settings(max_examples=30, deadline=None)
@given(dims, st.integers(1, 6), st.integers(0, 2**31 - 1))
def test_lemma_identities_batched_and_equal_to_loop(nk, B, seed):
    n, k = nk
    rng = np.random.default_rng(seed)
    M = random_spd(rng, n, (B,))
    A = random_full_rank(rng, k, n, (B,))
    P = cm.projections(M, A)
    _check_identities(P, M, A)
    for i in range(B):
        Pi = cm.projections(M[i], A[i])
        assert mx(Pi.Pw - P.Pw[i]) <= 1e-13 * max(1, np.abs(Pi.Pw).max())


@settings(max_examples=30, deadline=None)
@given(dims, st.integers(0, 2**31 - 1))
def test_other_metric_remark3(nk, seed):
    n, k = nk
    rng = np.random.default_rng(seed)
    M, W = random_spd(rng, n), random_spd(rng, n)
    A = random_full_rank(rng, k, n)
    P = cm.projections(M, A, metric=W)
    _check_identities(P, M, A, W)
    if k and n > k:
        # a different metric gives a different P_T in general (the test can fail)
        assert mx(P.PT - cm.projections(M, A).PT) > 1e-8


def test_closed_form_against_explicit_inverse(rng):
    M = random_spd(rng, 6)
    A = rng.normal(size=(3, 6))
    Minv = np.linalg.inv(M)
    Lam = np.linalg.inv(A @ Minv @ A.T)
    P = cm.projections(M, A)
    assert np.allclose(P.Pw, np.eye(6) - A.T @ Lam @ A @ Minv, atol=1e-12)
    assert np.allclose(P.PT, np.eye(6) - Minv @ A.T @ Lam @ A, atol=1e-12)
    assert np.allclose(P.Lam, Lam, rtol=1e-10)


def test_no_constraints_is_identity(rng):
    M = random_spd(rng, 3)
    P = cm.projections(M, np.zeros((0, 3)))
    assert np.array_equal(P.Pw, np.eye(3)) and P.rank == 0 and P.tangent.shape == (3, 3)


# -- bad inputs ------------------------------------------------------------------------

def test_shape_errors_say_expected_and_got(rng):
    M = random_spd(rng, 3)
    with pytest.raises(cm.ShapeError, match=r"expected \(\.\.\., r, 3\), got \(2, 4\)"):
        cm.projections(M, np.ones((2, 4)))
    with pytest.raises(cm.ShapeError, match="square"):
        cm.projections(np.ones((3, 2)), np.ones((1, 2)))
    with pytest.raises(ValueError):
        cm.projections(np.ones(3), np.ones((1, 3)))


def test_non_finite_is_rejected(rng):
    M = random_spd(rng, 3)
    A = np.array([[1.0, np.nan, 0.0]])
    with pytest.raises(cm.NonFiniteError, match=r"A contains a non-finite value nan at index \(0, 1\)"):
        cm.projections(M, A)


def test_non_spd_and_asymmetric_mass_matrix_name_M_and_eigenvalue(rng):
    A = np.ones((1, 3))
    M = np.diag([1.0, -2.0, 3.0])
    with pytest.raises(cm.NotSPDError, match=r"M is not positive definite: its smallest eigenvalue is -2") as ei:
        cm.projections(M, A)
    assert ei.value.name == "M" and ei.value.min_eigenvalue == pytest.approx(-2.0)
    M = random_spd(rng, 3)
    M[0, 1] += 1e-3
    with pytest.raises(cm.NotSPDError, match="M is not symmetric"):
        cm.projections(M, A)
    with pytest.raises(ValueError, match="metric is not positive definite"):
        cm.projections(random_spd(rng, 3), A, metric=-np.eye(3))


def test_dependent_rows_raise_with_rank_rows_and_remedy(rng):
    M = random_spd(rng, 4)
    A = rng.normal(size=(2, 4))
    A = np.vstack([A, A[0]])  # duplicated row
    with pytest.raises(cm.RankDeficientError, match=r"rank 2 < k = 3; rows \[.*\] depend") as ei:
        cm.projections(M, A)
    assert ei.value.rank == 2 and ei.value.k == 3 and len(ei.value.dependent_rows) == 1
    assert ei.value.dependent_rows[0] in (0, 2)
    assert "on_dependent='min_norm'" in str(ei.value)


def test_dependent_rows_min_norm_gives_exact_projection(rng):
    M = random_spd(rng, 4)
    A2 = rng.normal(size=(2, 4))
    A = np.vstack([A2, A2[0] + 2 * A2[1]])
    with pytest.warns(cm.RankDeficiencyWarning, match="minimum-norm"):
        P = cm.projections(M, A, on_dependent="min_norm")
    ref = cm.projections(M, A2)
    assert mx(P.Pw - ref.Pw) < 1e-12
    assert mx(P.PT - ref.PT) < 1e-12
    assert P.rank == 2 and P.tangent.shape == (4, 2)


def test_dependent_row_in_one_batch_entry_names_it(rng):
    M = random_spd(rng, 3, (3,))
    A = rng.normal(size=(3, 2, 3))
    A[1, 1] = 3 * A[1, 0]
    with pytest.raises(cm.RankDeficientError, match=r"batch entry 1: "):
        cm.projections(M, A)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        cm.projections(M[[0, 2]], A[[0, 2]])
