"""Controllers' samples in the form the compiled closed loop calls
(:func:`conmech.simulation.closed_loop.closed_loop`'s ``loop_control``): the controller's own
one-kernel sample, its inputs for a chunk of samples packed in one tuple, its signals written
into the run's log rows.
"""

from __future__ import annotations

import math

from ..compile import kernel
from ..linalg import norm2

__all__ = ["hybrid_loop", "min_norm_loop", "NON_FINITE_TAU", "SINGULARITY_WARNING"]

#: The status of a sample whose torque is not finite.
NON_FINITE_TAU = 90


@kernel
def hybrid_law_sample(q, v, mp, cp, pos_d, vel_d, acc_d, per, Kp, Kv, KI, integral, f_meas, lam_d, dt, rcond, W,
                      model_metric, tp, tf, Pw, e, ed, lam, phi, newint):
    """Placeholder: the hybrid controller's sample (:func:`conmech.control.laws.hybrid_step`, specialized)."""
    raise NotImplementedError("bind the controller's sample with specialize(hybrid_law_sample=...)")


@kernel(inline="always")
def _row_into(src, dst, i):
    """``dst[i, :] = src``."""
    for j in range(src.shape[0]):
        dst[i, j] = src[j]


@kernel
def hybrid_loop(i, r, t, dt, q, v, y, cargs, tau):
    """The unified controller's sample (eqs. 18–20) in the closed loop: at the sample's time in
    the model's and the chart's parameters (slots ``>= 0``, Remark 2), the reference and ``lam_d``
    from row ``r`` of the chunk's arrays, the force integral advanced in place, ``tau = tau_P +
    tau_F`` and the signals (``phi, phi_d, e, edot, lam_meas, lam_d, lam_int, tau_pos,
    tau_force``) in row ``i``. Returns the sample's status (0, :data:`NON_FINITE_TAU`, or the
    controller's; the caller then runs the controller's per-call path, and nothing of the sample is
    committed)."""
    (mp, cp, mslot, cslot, RP, RV, RA, LD, per, Kp, Kv, KI, integral, rcond, W, model_metric,
     tp, tf, Pw, e, ed, lam, phi, newint, sig) = cargs
    if mslot >= 0:
        mp[mslot] = t
    if cslot >= 0:
        cp[cslot] = t
    st = hybrid_law_sample(q, v, mp, cp, RP[r], RV[r], RA[r], per, Kp, Kv, KI, integral, y, LD[r], dt, rcond, W,
                           model_metric, tp, tf, Pw, e, ed, lam, phi, newint)
    if st != 0:
        return st
    for j in range(tau.shape[0]):
        if not math.isfinite(tp[j] + tf[j]):
            return NON_FINITE_TAU  # nothing committed: the per-sample path names it
    for j in range(integral.shape[0]):
        integral[j] = newint[j]
    for j in range(tau.shape[0]):
        tau[j] = tp[j] + tf[j]
    _row_into(phi, sig[0], i)
    _row_into(RP[r], sig[1], i)
    _row_into(e, sig[2], i)
    _row_into(ed, sig[3], i)
    _row_into(lam, sig[4], i)
    _row_into(LD[r], sig[5], i)
    _row_into(newint, sig[6], i)
    _row_into(tp, sig[7], i)
    _row_into(tf, sig[8], i)
    return 0


@kernel
def min_norm_sample(q, v, mp, cp, pos_d, vel_d, acc_d, per, Kp, Kv, act, m, k, singular_tol, paper, rcond,
                    tau_a, tau_tilde, e, ed, phi, info):
    """Placeholder: the minimal-norm controller's sample (:func:`conmech.control.redundant.min_norm_step`,
    specialized)."""
    raise NotImplementedError("bind the controller's sample with specialize(min_norm_sample=...)")


#: The status of a sample whose actuator-singularity ratio crosses the warning level (the per-sample
#: path warns).
SINGULARITY_WARNING = 91


@kernel
def min_norm_loop(i, r, t, dt, q, v, y, cargs, tau):
    """The minimal-norm torque controller's sample (eqs. 36–38) in the closed loop: the reference
    from row ``r``, ``tau`` with ``tau_a`` on the actuated coordinates, the signals (``phi, phi_d,
    e, edot, tau_a, tau_tilde`` and the scalars ``tau_norm, sigma_ratio, residual``) in row ``i``
    (the caller logs ``q_d``). The warning state ``warned`` (1,) clears when ``sigma_m / sigma_1`` is back above
    ``warn_ratio``; a sample that crosses below it while clear, one at the singularity (``<
    singular_tol``) or with a problem returns a status (the controller's own call then warns or
    raises), committing nothing."""
    (mp, cp, RP, RV, RA, per, Kp, Kv, act, m, k, singular_tol, paper, rcond, warn_ratio, warned,
     tau_a, tt, e, ed, phi, info, sig, sig1) = cargs
    st = min_norm_sample(q, v, mp, cp, RP[r], RV[r], RA[r], per, Kp, Kv, act, m, k, singular_tol, paper, rcond,
                         tau_a, tt, e, ed, phi, info)
    if st != 0:
        return st
    ratio = info[0]
    if not ratio >= singular_tol:
        return SINGULARITY_WARNING
    if ratio < warn_ratio and warned[0] == 0:
        return SINGULARITY_WARNING
    for j in range(tau_a.shape[0]):
        if not math.isfinite(tau_a[j]):
            return NON_FINITE_TAU
    if ratio >= warn_ratio:
        warned[0] = 0
    for j in range(tau.shape[0]):
        tau[j] = 0.0
    for j in range(act.shape[0]):
        tau[act[j]] = tau_a[j]
    _row_into(phi, sig[0], i)
    _row_into(RP[r], sig[1], i)
    _row_into(e, sig[2], i)
    _row_into(ed, sig[3], i)
    _row_into(tau_a, sig[4], i)
    _row_into(tt, sig[5], i)
    sig1[0][i] = norm2(tau_a)
    sig1[1][i] = ratio
    sig1[2][i] = info[2]
    return 0
