"""Closed-loop analysis helpers: the ideal error dynamics of eq. 22."""

from __future__ import annotations

import numpy as np
from scipy.linalg import expm

__all__ = ["linear_error_response", "first_order_error_response"]


def linear_error_response(Kp, Kv, e0, edot0, t) -> tuple[np.ndarray, np.ndarray]:
    """Solution of ``edd + Kv edot + Kp e = 0`` (eq. 22) at the uniformly spaced times ``t``.

    Propagated by the exact transition matrix ``expm(F dt)`` of
    ``F = [[0, I], [-Kp, -Kv]]``.

    Returns
    -------
    e, edot : ndarray (len(t), m)
    """
    e0 = np.atleast_1d(np.asarray(e0, float))
    m = e0.shape[0]
    Kp = np.asarray(Kp, float) * (np.eye(m) if np.ndim(Kp) == 0 else 1)
    Kv = np.asarray(Kv, float) * (np.eye(m) if np.ndim(Kv) == 0 else 1)
    F = np.block([[np.zeros((m, m)), np.eye(m)], [-Kp, -Kv]])
    t = np.asarray(t, float)
    dts = np.diff(t)
    x = np.concatenate((e0, np.atleast_1d(edot0)))
    out = np.empty((t.shape[0], 2 * m))
    out[0] = x
    if t.shape[0] > 1:
        if np.allclose(dts, dts[0], rtol=1e-9):
            Phi = expm(F * dts[0])
            for i in range(1, t.shape[0]):
                x = Phi @ x
                out[i] = x
        else:
            for i in range(1, t.shape[0]):
                out[i] = expm(F * (t[i] - t[0])) @ out[0]
    return out[:, :m], out[:, m:]


def first_order_error_response(K, e0, t) -> np.ndarray:
    """Solution of ``edot + K e = 0`` at times ``t`` (velocity and force error dynamics)."""
    e0 = np.atleast_1d(np.asarray(e0, float))
    m = e0.shape[0]
    K = np.asarray(K, float) * (np.eye(m) if np.ndim(K) == 0 else 1)
    t = np.asarray(t, float)
    return np.stack([expm(-K * (ti - t[0])) @ e0 for ti in t])
