import numpy as np
import pytest


def random_spd(rng, n, batch=(), cond=100.0):
    X = rng.normal(size=batch + (n, n))
    Q, _ = np.linalg.qr(X)
    ev = np.exp(rng.uniform(0, np.log(cond), size=batch + (n,)))
    return (Q * ev[..., None, :]) @ np.swapaxes(Q, -1, -2)


def random_full_rank(rng, k, n, batch=(), cond=10.0, scale=None):
    """k x n matrix of full row rank with singular values in [s, s*cond] (s random in
    [0.1, 10] unless given): the round-off of the identities scales with cond."""
    if k == 0:
        return np.zeros(batch + (0, n))
    U, _ = np.linalg.qr(rng.normal(size=batch + (k, k)))
    V, _ = np.linalg.qr(rng.normal(size=batch + (n, k)))
    s0 = scale if scale is not None else 10 ** rng.uniform(-1, 1)
    sv = s0 * np.exp(rng.uniform(0, np.log(cond), size=batch + (k,)))
    return (U * sv[..., None, :]) @ np.swapaxes(V, -1, -2)


def rel(a, b):
    """max |a - b| / max(1, max |b|)"""
    a, b = np.asarray(a), np.asarray(b)
    return float(np.max(np.abs(a - b)) / max(1.0, float(np.max(np.abs(b))))) if a.size else 0.0


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


_SLOW_LEFT_OUT = pytest.StashKey[int]()


def pytest_addoption(parser):
    parser.addoption("--runslow", action="store_true", help="also run the tests marked slow")


def pytest_collection_modifyitems(config, items):
    """A default run leaves out the tests marked ``slow``; ``--runslow``, a ``-m`` expression (``-m
    slow`` runs only those), ``-k``, ``--lf`` or a test named by its node id keeps them."""
    if (config.getoption("--runslow") or config.option.markexpr or config.option.keyword or config.option.lf
            or any("::" in a for a in config.args)):
        return
    keep, slow = [], []
    for item in items:
        (slow if item.get_closest_marker("slow") else keep).append(item)
    if slow:
        config.hook.pytest_deselected(items=slow)
        items[:] = keep
        config.stash[_SLOW_LEFT_OUT] = len(slow)


def pytest_report_collectionfinish(config, start_path, items):
    n = config.stash.get(_SLOW_LEFT_OUT, 0)
    return f"{n} slow tests left out (run them with -m slow, or all with --runslow)" if n else None
