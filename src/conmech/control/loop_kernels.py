"""Controllers' samples in the form the compiled closed loop calls
(:func:`conmech.simulation.closed_loop.closed_loop`'s ``loop_control``): the controller's own
one-kernel sample, its inputs for a chunk of samples packed in one tuple, its signals written
into the run's log rows.
"""

from __future__ import annotations

import math

from ..compile import kernel

__all__ = ["hybrid_loop", "NON_FINITE_TAU"]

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
