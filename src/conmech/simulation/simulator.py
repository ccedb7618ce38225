"""Closed-loop simulation of a ``ConstrainedSystem`` with a sampled controller.

The controller ``tau = controller(t, q, v, measurement)`` is called at the control period
``T`` (zero-order hold, like the paper's 1 kHz loop); between samples the plant
``M qdd + C + N = tau + A^T lam``, ``A qdd + b = 0`` is integrated by fixed-step RK4
(``substeps`` per period) or an adaptive SciPy method, with the chosen constraint
stabilization. The sensor sees the plant's constraint force ``A^T lam`` at ``t_k`` under
the torque held from the previous period (so a force loop is causal).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np
from scipy.integrate import solve_ivp
from scipy.linalg import lapack

from ..dynamics.constrained import constrained_dynamics
from ..dynamics.system import ConstrainedSystem
from ..errors import NonFiniteError, SimulationError
from ..linalg import OnDependent, cholesky_spd, screen_threshold
from ._loop import check_timing, controller_torque, record_signals
from .engine import EnginePlant, simulate_engine
from .result import SimulationResult
from .sensors import ForceSensor
from .stabilization import Baumgarte, NoStabilization, Projection, Stabilization, make_stabilization

__all__ = ["simulate", "INTEGRATORS", "plant_dynamics"]

#: Integrators by name: fixed-step RK4 and SciPy's adaptive methods.
INTEGRATORS = {"rk4": "rk4", "rk45": "RK45", "dop853": "DOP853", "radau": "Radau"}


def plant_dynamics(M, h, A, b, tau, on_dependent: OnDependent = "raise"):
    """Unbatched constrained dynamics for the integration hot path (eq. 4).

    Same mathematics as :func:`conmech.constrained_dynamics` on LAPACK directly
    (``potrf``/``trtrs``/``potrs``) to avoid per-call overhead. The inputs are the
    system's own outputs, so only factorization failures are checked here: a failed
    Cholesky of M defers to the validating routine for its error, and when the Cholesky
    of ``A M^-1 A^T`` is poorly conditioned the rank is decided by SVD.

    Parameters
    ----------
    tau : ndarray (n,) or (n, p)
        One torque, or ``p`` torques as columns (the factorizations are shared).

    Returns
    -------
    qdd : ndarray (n,) or (n, p)
    lam : ndarray (k,) or (k, p)
    """
    k, n = A.shape
    if tau.ndim == 1 and k:
        K = _kernels()
        if K:  # compiled kernel (same mathematics); failures fall through to the LAPACK path
            qdd, lam = np.empty(n), np.empty(k)
            if K.dynamics(M, h, A, b, tau, qdd, lam, screen_threshold(k, n)) == 0:
                return qdd, lam
    L = fast_cholesky(M)
    rhs = (tau.T - h).T
    if k == 0:
        x, _ = lapack.dpotrs(L, rhs, lower=1)
        return x, np.zeros((0,) + tau.shape[1:])
    Y, _ = lapack.dtrtrs(L, np.column_stack((A.T, rhs)), lower=1)
    YA = Y[:, :k]
    yf = Y[:, k:] if tau.ndim == 2 else Y[:, k]
    Lg, info = lapack.dpotrf(YA.T @ YA, lower=1, clean=1)
    if info == 0:
        d = np.abs(np.diagonal(Lg))
        info = int(d.min() <= screen_threshold(k, n) * d.max())
    if info != 0:  # not certified full rank: the validating routine decides (SVD) and solves
        r = constrained_dynamics(M, h, A, b, tau.T, on_dependent=on_dependent)
        return r.qdd.T, r.lam.T
    lam, _ = lapack.dpotrs(Lg, (-(YA.T @ yf).T - b).T, lower=1)
    qdd, _ = lapack.dtrtrs(L, yf + YA @ lam, lower=1, trans=1)
    return qdd, lam


def _kernels():
    from ..control._fast import _kernels as k

    return k()


def fast_cholesky(M: np.ndarray) -> np.ndarray:
    """Lower Cholesky factor by LAPACK ``potrf``; on failure defer to
    :func:`conmech.linalg.cholesky_spd` for the descriptive :class:`NotSPDError`."""
    L, info = lapack.dpotrf(M, lower=1, clean=1)
    if info != 0:
        cholesky_spd(M)  # raises NotSPDError naming the smallest eigenvalue
        raise np.linalg.LinAlgError(f"Cholesky of M failed (info={info})")  # pragma: no cover
    return L


def _compiled_plant(plant, integrator, stab, on_dependent):
    """The plant's compiled kernels with the stabilization settings, or None."""
    if integrator != "rk4" or on_dependent != "raise" or not hasattr(plant, "compiled_kernels"):
        return None
    if type(stab) is NoStabilization:
        mode, alpha, beta, tol, maxit = 0, 0.0, 0.0, 0.0, 0
    elif type(stab) is Baumgarte:
        mode, alpha, beta, tol, maxit = 1, float(stab.alpha), float(stab.beta), 0.0, 0
    elif type(stab) is Projection:
        mode, alpha, beta, tol, maxit = 2, 0.0, 0.0, float(stab.tol), int(stab.max_iter)
    else:
        return None
    kern = plant.compiled_kernels()
    if kern is None:
        return None
    from .._jit.kernels import dynamics

    return dict(kern, dynamics=dynamics, mode=mode, alpha=alpha, beta=beta, tol=tol, maxit=maxit)


def _where_nonfinite(t, q, v):
    for name, arr in (("q", q), ("v", v)):
        bad = np.flatnonzero(~np.isfinite(arr))
        if bad.size:
            i = int(bad[0])
            return SimulationError(
                f"non-finite state at t = {t:.6g} s: {name}[{i}] = {float(arr[i])!r}; the controller or model "
                f"diverged (lower the gains or the control period, or check the model)",
                time=t, coordinate=f"{name}[{i}]",
            )
    return None


def simulate(
    plant: ConstrainedSystem,
    controller: Callable[..., Any] | None,
    q0,
    v0,
    duration: float,
    *,
    control_period: float = 1e-3,
    integrator: str = "rk4",
    substeps: int = 1,
    rtol: float = 1e-10,
    atol: float = 1e-12,
    stabilization: str | Stabilization = "projection",
    sensor: ForceSensor | None = None,
    on_dependent: OnDependent = "raise",
    t0: float = 0.0,
    progress: bool = False,
    description: str = "simulating",
    compiled: bool = True,
) -> SimulationResult:
    """Simulate ``plant`` in closed loop with ``controller``.

    Parameters
    ----------
    plant : ConstrainedSystem or EnginePlant
        The system integrated (may differ from the controller's model: mismatch), or an
        external engine such as :class:`conmech.backends.mujoco.MujocoPlant`, which
        :func:`conmech.simulation.engine.simulate_engine` drives (the integrator,
        stabilization and compilation options are then the engine's and are not used).
    controller : callable or None
        ``tau = controller(t, q, v, measurement)`` with ``q, v`` of shape (n,) and a
        :class:`~conmech.simulation.sensors.Measurement`; returns ``tau`` (n,). Optional
        methods: ``reset()`` (called at the start), ``signals()`` (dict of arrays logged
        each sample), ``describe()`` (dict stored in ``info['controller']``). ``None``
        applies zero torque.
    q0, v0 : array_like (n,)
        Initial state.
    duration : float
        Simulated time [s]; ``round(duration / control_period)`` periods are run.
    control_period : float
        Sampling period T of the zero-order-hold loop [s] (default 1 ms).
    integrator : {"rk4", "rk45", "dop853", "radau"}
        Fixed-step RK4 with ``substeps`` steps per period, or a SciPy adaptive method
        restarted at each sample (``rtol``, ``atol``).
    stabilization : {"projection", "baumgarte", "none"} or Stabilization
    sensor : ForceSensor, optional
        Measurement model of the constraint force; ideal when omitted.
    on_dependent : {"raise", "min_norm"}
        Treatment of dependent constraint rows of the plant.
    progress : bool
        Show a progress bar when the run takes longer than about a second.
    compiled : bool
        Use the plant's compiled (numba) RK4 kernels when it has them (a
        :class:`~conmech.SymbolicSystem` with numba installed), the integrator is "rk4",
        the stabilization one of the built-in three and ``on_dependent="raise"``. The
        numpy/LAPACK path is the reference and takes over on any failure.

    Returns
    -------
    SimulationResult

    Raises
    ------
    SimulationError
        If the state becomes non-finite (names the time and the coordinate).
    StabilizationError
        If the stabilization cannot work with this step.
    """
    if not isinstance(plant, ConstrainedSystem) and isinstance(plant, EnginePlant):
        return simulate_engine(plant, controller, q0, v0, duration, control_period=control_period, sensor=sensor,
                               t0=t0, progress=progress, description=description)
    if integrator not in INTEGRATORS:
        raise ValueError(f"unknown integrator {integrator!r}; choose one of {sorted(INTEGRATORS)}")
    steps = check_timing(control_period, duration)
    if int(substeps) != substeps or substeps < 1:
        raise ValueError(f"substeps must be a positive integer, got {substeps}")
    n, k, nq = plant.n, plant.k, plant.nq
    q, v = plant.check_state(q0, v0)
    q, v = q.copy(), v.copy()
    stab = make_stabilization(stabilization)
    h = control_period / substeps
    stab.check(h, integrator)
    sensor = sensor or ForceSensor()
    sense = sensor.start(n, control_period)
    if hasattr(controller, "reset"):
        controller.reset()
    try:
        plant.potential_energy(q)
        has_energy = True
    except NotImplementedError:
        has_energy = False

    def deriv(q_, v_, tau_):
        tm = plant.dynamics_terms(q_, v_)
        qdd, lam = plant_dynamics(tm.M, tm.h, tm.A, stab.bias(plant, q_, v_, tm.A, tm.b), tau_, on_dependent)
        return qdd, lam, tm

    def sample(q_, v_, tau_prev_):
        """Terms at a sample and the multipliers under the held torque (for the sensor)."""
        tm = plant.dynamics_terms(q_, v_)
        bias = stab.bias(plant, q_, v_, tm.A, tm.b)
        _, lam_ = plant_dynamics(tm.M, tm.h, tm.A, bias, tau_prev_, on_dependent)
        return tm, bias, lam_

    def advance(t, q, v, qdd, tau):
        """Integrate one control period under the held torque; returns the new (q, v)."""
        if integrator == "rk4":
            for s in range(substeps):
                if s:
                    qdd, _, _ = deriv(q, v, tau)
                rate = plant.configuration_rate
                k1q, k1v = rate(q, v), qdd
                q2, v2 = q + 0.5 * h * k1q, v + 0.5 * h * k1v
                k2q, k2v = rate(q2, v2), deriv(q2, v2, tau)[0]
                q3, v3 = q + 0.5 * h * k2q, v + 0.5 * h * k2v
                k3q, k3v = rate(q3, v3), deriv(q3, v3, tau)[0]
                q4, v4 = q + h * k3q, v + h * k3v
                k4q, k4v = rate(q4, v4), deriv(q4, v4, tau)[0]
                q = plant.normalize(q + (h / 6.0) * (k1q + 2 * k2q + 2 * k3q + k4q))
                v = v + (h / 6.0) * (k1v + 2 * k2v + 2 * k3v + k4v)
                err = _where_nonfinite(t + (s + 1) * h, q, v)
                if err:
                    raise err
                q, v = stab.correct(plant, q, v)
            return q, v

        def fun(_t, x):
            if not np.all(np.isfinite(x)):
                return np.full(nq + n, np.nan)
            qq, vv = x[:nq], x[nq:]
            return np.concatenate((plant.configuration_rate(qq, vv), deriv(qq, vv, tau)[0]))

        sol = solve_ivp(fun, (t, t + control_period), np.concatenate((q, v)), method=ivp_method,
                        rtol=rtol, atol=atol)
        x = sol.y[:, -1]
        q, v = plant.normalize(x[:nq].copy()), x[nq:].copy()
        err = _where_nonfinite(t + control_period, q, v)
        if err:
            raise err
        if not sol.success:
            raise SimulationError(f"{ivp_method} failed at t = {t:.6g} s: {sol.message}", time=t, coordinate="x")
        return stab.correct(plant, q, v)

    T = np.empty(steps + 1)
    Q = np.empty((steps + 1, nq))
    V = np.empty((steps + 1, n))
    TAU = np.empty((steps + 1, n))
    LAM = np.empty((steps + 1, k))
    FM = np.empty((steps + 1, n))
    HV = np.zeros(steps + 1)
    VV = np.empty(steps + 1)
    EN = np.empty(steps + 1) if has_energy else None
    sig_arrays: dict[str, np.ndarray] = {}
    has_signals = hasattr(controller, "signals")
    tau_prev = np.zeros(n)
    kin_max = 0.0
    bar = None
    if progress:
        try:
            from tqdm import tqdm

            bar = tqdm(total=steps, desc=description, delay=1.0, unit="step", leave=False)
        except ImportError:  # pragma: no cover - tqdm is a declared dependency
            bar = None
    kern = _compiled_plant(plant, integrator, stab, on_dependent) if compiled else None
    if kern is not None:
        ksample, kadvance, kdyn, jp = kern["sample"], kern["advance"], kern["dynamics"], plant._p
        mode, alpha, beta, tol, maxit = kern["mode"], kern["alpha"], kern["beta"], kern["tol"], kern["maxit"]
        screen = screen_threshold(k, n) if k else 0.0
        bM, bC, bN, bA, bb = np.empty((n, n)), np.empty(n), np.empty(n), np.empty((k, n)), np.empty(k)
        bH, bh = np.empty(max(plant.n_holonomic, 1)), np.empty(n)
        bqdd, blam, blamp = np.empty(n), np.empty(k), np.empty(k)
        qn, vn = np.empty(n), np.empty(n)
        binfo = np.empty(3)
    nh = plant.n_holonomic
    wall0 = time.perf_counter()
    ivp_method = INTEGRATORS[integrator]
    for i in range(steps + 1):
        t = t0 + i * control_period
        if kern is not None and ksample(q, v, jp, tau_prev, mode, alpha, beta, screen, bM, bC, bN, bA, bb, bH, bh,
                                        bqdd, blamp, binfo) != 0:
            kern = None  # the reference path takes over (and raises the descriptive error)
        if kern is not None:
            M, A, hvec, bias, lam_prev = bM, bA, bh, bb, blamp
        else:
            tm, bias, lam_prev = sample(q, v, tau_prev)
            M, A, hvec = tm.M, tm.A, tm.h
        meas = sense(t, A.T @ lam_prev, lam_prev)
        if controller is None:
            tau = tau_prev
        else:
            tau = controller_torque(controller, t, q, v, meas, n)
        advanced = False
        if kern is not None:  # one compiled call: the period's RK4 step and lam at its start
            if i < steps:
                st = kadvance(q, v, jp, tau, h, substeps, mode, alpha, beta, tol, maxit, screen, qn, vn, blam)
                advanced = st == 0
            else:
                st = kdyn(M, hvec, A, bias, tau, bqdd, blam, screen)
            if st != 0:
                kern = None
        if kern is not None:
            lam = blam
        else:
            qdd, lam = plant_dynamics(M, hvec, A, bias, tau, on_dependent)
        T[i], Q[i], V[i], TAU[i], LAM[i], FM[i] = t, q, v, tau, lam, meas.force
        if kern is not None:  # the compiled sample computed the logged figures
            HV[i], VV[i], kin = binfo
        else:
            if nh:
                HV[i] = abs(plant.constraint_residual(q)).max()
            VV[i] = abs(A @ v).max() if k else 0.0
            kin = 0.5 * float(v @ M @ v)
        if has_energy:
            kin_max = max(kin_max, kin)
            EN[i] = kin + plant.potential_energy(q)
        if has_signals:
            record_signals(controller, sig_arrays, i, steps + 1)
        tau_prev = tau
        if i == steps:
            break
        if advanced:
            q, v = qn.copy(), vn.copy()
            if bar is not None:
                bar.update(1)
            continue
        qdd = np.array(qdd)
        try:
            with np.errstate(over="ignore", invalid="ignore"):
                q, v = advance(t, q, v, qdd, tau)
        except NonFiniteError as exc:  # a model term overflowed inside a stage: the state diverged
            coord = f"{exc.name}[{', '.join(map(str, exc.index))}]"
            raise SimulationError(f"non-finite model term during the step from t = {t:.6g} s: {exc}; the state "
                                  f"diverged (lower the gains or the control period, or check the model)",
                                  time=t, coordinate=coord) from None
        if bar is not None:
            bar.update(1)
    wall = time.perf_counter() - wall0
    if bar is not None:
        bar.close()
    info: dict[str, Any] = {
        "control_period": control_period,
        "integrator": integrator,
        "substeps": substeps,
        "stabilization": stab.name,
        "wall_time": wall,
        "steps": steps,
        "kinetic_energy_max": kin_max,
        "passive": controller is None,
        "sensor": {"noise_std": np.asarray(sensor.noise_std).tolist(), "bias": np.asarray(sensor.bias).tolist(),
                   "cutoff_hz": sensor.cutoff_hz, "delay_steps": sensor.delay_steps, "seed": sensor.seed},
    }
    if hasattr(controller, "describe"):
        info["controller"] = controller.describe()
    signals = sig_arrays
    return SimulationResult(t=T, q=Q, v=V, tau=TAU, lam=LAM, force_measured=FM, constraint_violation=HV,
                            velocity_violation=VV, energy=EN, signals=signals, info=info)
