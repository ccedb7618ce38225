"""The whole sampled-data loop in one compiled call per chunk of control periods.

When the plant is one of conmech's compiled systems (:class:`~conmech.simulation.plants.SystemPlant`
on its kernels) and the controller offers a compiled sample for the loop
(``controller.loop_control(...)``, e.g. :class:`~conmech.HybridPositionForceController`), every
period — the plant's sample (eq. 4 under the held torque), the sensor, the control law, the RK4
period with its stabilization and the log — runs inside :func:`closed_loop`, for a chunk of
periods per call (the progress bar, the wall-time limit and Ctrl-C act between chunks). The
kernels are the very ones the per-sample loop of :func:`conmech.simulate` calls one by one, on the
same arrays, so both loops give the same result; the loop returns to Python at a sample where any
of them reports a problem (a failed solve, a chart leaving its domain, dependent constraint rows
met for the first time), and the per-sample path runs that sample — it names the problem, or the
controller's per-call path takes over — before the compiled loop resumes.
"""

from __future__ import annotations

import time

import numpy as np

from ..compile import kernel
from ..linalg import copy_into, matvec_t_into
from .sensors import Measurement, sense_into

__all__ = ["closed_loop", "CompiledLoop", "compiled_loop", "passive_control", "PassiveLoop", "CHUNK"]

#: Control periods per compiled call.
CHUNK = 256


@kernel
def loop_sample(nh, q, v, p, t, tslot, tau_prev, mode, alpha, beta, rcond, allow, M, h, A, b, qdd, lam, info, pws):
    """Placeholder: the plant's sample kernel (:func:`conmech.simulation.kernels.plant_sample`, specialized)."""
    raise NotImplementedError("bind the plant's sample kernel with specialize(loop_sample=...)")


@kernel
def loop_advance(nh, q, v, p, t0, tslot, tau, hstep, substeps, mode, alpha, beta, tol, maxit, rcond, allow, qout,
                 vout, lam0, Mf, Af, M0, h0, A0, b0, reuse, pws):
    """Placeholder: the plant's period kernel (:func:`conmech.simulation.kernels.rk4_period`, specialized)."""
    raise NotImplementedError("bind the plant's period kernel with specialize(loop_advance=...)")


@kernel
def loop_control(i, r, t, dt, q, v, y, cargs, tau):
    """Placeholder: a controller's loop sample — ``tau`` from the state and the measured force ``y``
    at sample ``i`` (row ``r`` of the chunk's precomputed references), its signals logged in row
    ``i``; returns 0 or a status (the per-sample path then runs the sample)."""
    raise NotImplementedError("bind a controller's loop sample with specialize(loop_control=...)")


@kernel
def closed_loop(i0, i1, times, nh, q, v, p, tslot, mode, alpha, beta, tol, maxit, rcond, allow, hstep, substeps,
                M, h, A, b, qdd, lam, info, qn, vn, lam_adv, Mf, Af, warned, force, pws,
                noise, bias, salpha, sstate, ring, count, y, cargs, dt0, tau,
                T, Q, V, TAU, LAM, FM, HV, VV, KIN, RANK, stop):
    """Samples ``i0 .. i1 - 1`` of the closed loop, each followed by its control period.

    Per sample ``i`` at ``t = times[i - i0]`` (the times the caller evaluated the references at;
    the force integral's first rectangle is ``dt0``, the others ``t - t_prev``): the plant's sample
    under the held torque ``tau`` (the multipliers ``lam`` and ``force = A^T lam``), the sensor
    (:func:`~conmech.simulation.sensors.sense_into` on row ``i - i0`` of ``noise``), the
    controller (``tau`` replaced), the period's integration into ``qn, vn`` (then copied into
    ``q, v``) and row ``i`` of the log: ``T, Q, V, TAU``, ``LAM`` (the multipliers at the sample
    under the new torque), ``FM`` (the measurement), ``HV, VV, KIN`` (the residual, the rate and
    the kinetic energy) and ``RANK`` (the rank of ``A``).

    ``stop`` (3,) receives ``(i, stage, status)``: the sample at which the loop returned and what
    it had done there — stage 0: all samples run (``i = i1``); 1: nothing (the plant's sample
    reported ``status``, or the first rank-deficient ``A`` when ``warned`` is false); 2: the sample
    and the sensor (the controller reported ``status``); 3: the sample, the sensor and the
    controller (the integration reported ``status``).
    """
    k = A.shape[0]
    nq = q.shape[0]
    n = v.shape[0]
    tprev = times[0]
    for i in range(i0, i1):
        t = times[i - i0]
        st = loop_sample(nh, q, v, p, t, tslot, tau, mode, alpha, beta, rcond, allow, M, h, A, b, qdd, lam, info, pws)
        rank = int(info[3])
        if st != 0 or (rank < k and not warned):
            stop[0], stop[1], stop[2] = i, 1, st
            return
        matvec_t_into(A, lam, force)
        sense_into(force, noise[i - i0], bias, salpha, sstate, ring, count, y)
        dt = dt0 if i == i0 else t - tprev
        st = loop_control(i, i - i0, t, dt, q, v, y, cargs, tau)
        if st != 0:
            stop[0], stop[1], stop[2] = i, 2, st
            return
        st = loop_advance(nh, q, v, p, t, tslot, tau, hstep, substeps, mode, alpha, beta, tol, maxit, rcond, allow,
                          qn, vn, lam_adv, Mf, Af, M, h, A, b, True, pws)  # the first stage: the sample's terms
        if st != 0:
            stop[0], stop[1], stop[2] = i, 3, st
            return
        T[i] = t
        for j in range(nq):
            Q[i, j] = q[j]
        for j in range(n):
            V[i, j] = v[j]
            TAU[i, j] = tau[j]
            FM[i, j] = y[j]
        for j in range(k):
            LAM[i, j] = lam_adv[j]
        HV[i] = info[0]
        VV[i] = info[1]
        KIN[i] = info[2]
        RANK[i] = rank
        copy_into(qn, q)
        copy_into(vn, v)
        tprev = t
    stop[0], stop[1], stop[2] = i1, 0, 0


@kernel
def passive_control(i, r, t, dt, q, v, y, cargs, tau):
    """No controller: zero torque (a passive run)."""
    for j in range(tau.shape[0]):
        tau[j] = 0.0
    return 0


class PassiveLoop:
    """The :class:`~conmech.control.interface.LoopControl` of a run without a controller."""

    kernel = passive_control

    def __init__(self):
        self.signals: dict[str, np.ndarray] = {}

    def prepare(self, i0, times, q, v):
        return (0,), 0.0

    def finish(self, done, t_last):
        return None


class CompiledLoop:
    """The closed loop of one run on :func:`closed_loop`, specialized to a plant and a controller.

    Parameters
    ----------
    plant : SystemPlant
        Started (its arrays are the loop's state).
    control : conmech.control.interface.LoopControl
        The controller's loop sample.
    sense : the sensor run of :meth:`ForceSensor.start`
    log : the simulator's preallocated log (``T, Q, V, TAU, LAM, FM, HV, VV`` and the signals)
    """

    def __init__(self, plant, control, sense, log):
        sample, advance = plant.loop_kernels()
        self.kernel = closed_loop.specialize(loop_sample=sample, loop_advance=advance, loop_control=control.kernel)
        self.plant, self.control, self.sense, self.log = plant, control, sense, log
        self.kin = np.full(log.N, np.nan)
        self.rank = np.zeros(log.N, dtype=np.int64)
        self.stop = np.zeros(3, dtype=np.int64)
        self.y = np.empty(plant.n)
        self.wall = 0.0
        #: The sample at which the controller's chunk inputs (``prepare``) last failed from its first row.
        self.inputs_failed_at = -1

    def run(self, i0: int, i1: int, t0: float, period: float, tau: np.ndarray) -> tuple[int, int]:
        """Run samples ``i0 .. i1 - 1`` (``tau``: the held torque, updated in place); returns
        ``(i, stage)`` of :func:`closed_loop`'s ``stop``. Rows ``i0 .. i - 1`` of the log are written,
        with their energies and the controller's signals."""
        c0 = time.perf_counter()
        L = i1 - i0
        ts = t0 + np.arange(i0, i1) * period
        short = False
        try:
            cargs, dt0 = self.control.prepare(i0, ts, self.plant.q, self.plant.v)
        except Exception:  # a time-only input (the reference, lam_d) fails in the chunk: run up to it
            L = _longest_prefix(lambda r: self.control.prepare(i0, ts[:r], self.plant.q, self.plant.v), L)
            if L == 0:
                self.wall += time.perf_counter() - c0
                self.inputs_failed_at = i0
                return i0, 1  # the per-sample path raises it, with the sample's time
            i1, ts, short = i0 + L, ts[:L], True
            cargs, dt0 = self.control.prepare(i0, ts, self.plant.q, self.plant.v)
        noise = np.ascontiguousarray(self.sense.noise_rows(L))
        s, lg = self.sense, self.log
        self.kernel(i0, i1, ts, *self.plant.loop_arguments(), noise, s.bias, s.alpha, s.state, s.ring, s.count,
                    self.y, cargs, dt0, tau, lg.T, lg.Q, lg.V, lg.TAU, lg.LAM, lg.FM, lg.HV, lg.VV, self.kin,
                    self.rank, self.stop)
        i, stage = int(self.stop[0]), int(self.stop[1])
        if short and stage == 0:  # the per-sample path runs the sample the chunk's inputs failed at
            stage, self.inputs_failed_at = 1, i
        if stage in (2, 3):
            self.plant.mark_sampled()  # the per-sample path's period starts from this sample's terms
        self.sense.used(i - i0 + (1 if stage in (2, 3) else 0))
        done = i - i0 + (1 if stage == 3 else 0)  # samples the controller completed
        self.control.finish(done, t0 + (i0 + done - 1) * period)
        if i > i0:
            rows = slice(i0, i)
            lg.EN[rows] = self.plant.energies(lg.Q[rows], self.kin[rows])
            kin = self.kin[rows]
            if np.isfinite(kin).any():
                lg.kin_max = max(lg.kin_max, float(np.nanmax(kin)))
            self.plant.loop_ranks(self.rank[rows])
        self.wall += time.perf_counter() - c0
        return i, stage

    def measured(self, t: float, lam: np.ndarray):
        """The measurement the loop sensed at a sample where it returned after the sensor."""
        return Measurement(t, self.y.copy(), lam.copy() if self.sense.expose_plant_lambda else None)


def _longest_prefix(ok, L: int) -> int:
    """The largest ``r < L`` for which ``ok(r)`` does not raise (``ok(L)`` raised; ``ok(0)`` is not tried)."""
    lo, hi = 0, L
    while hi - lo > 1:
        mid = (lo + hi) // 2
        try:
            ok(mid)
            lo = mid
        except Exception:
            hi = mid
    return lo


def compiled_loop(plant, controller, sense, log) -> tuple[CompiledLoop | None, str]:
    """The compiled closed loop for this plant, controller (None: a passive run) and sensor, or
    ``(None, why not)``."""
    kernels = getattr(plant, "loop_kernels", None)
    if kernels is None or kernels() is None:
        return None, "the plant has no compiled kernels"
    if controller is None:
        return CompiledLoop(plant, PassiveLoop(), sense, log), ""
    make = getattr(controller, "loop_control", None)
    if make is None:
        return None, f"{type(controller).__name__} offers no compiled loop sample (loop_control)"
    control = make(log.N, expose_plant_lambda=sense.expose_plant_lambda)
    if control is None:
        return None, getattr(controller, "why_no_loop_control", "the controller's sample is not compiled")
    log.sig.update(control.signals)
    return CompiledLoop(plant, control, sense, log), ""
