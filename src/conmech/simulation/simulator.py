"""Closed-loop simulation: one sampled-data loop for every plant.

The controller ``tau = controller(t, q, v, measurement)`` is called at the control period
``T`` (zero-order hold, like the paper's 1 kHz loop); between samples the plant integrates
``M qdd + C + N = tau + A^T lam``, ``A qdd + b = 0`` (eq. 4) — conmech's own integrators with
a constraint stabilization (:class:`~conmech.simulation.plants.SystemPlant`), or an external
engine (:class:`~conmech.simulation.plants.EngineAdapter`). The sensor sees the plant's
constraint force ``A^T lam`` at ``t_k`` under the torque held from the previous period (so a
force loop is causal).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from contextvars import ContextVar
from typing import Any

import numpy as np

from ..dynamics.system import ConstrainedSystem
from ..errors import SimulationTimeout
from ..linalg import OnDependent
from ._loop import check_timing, controller_torque, record_signals
from .closed_loop import CHUNK, compiled_loop
from .plants import INTEGRATORS, EngineAdapter, EnginePlant, Plant, SystemPlant
from .result import SimulationResult
from .sensors import ForceSensor
from .stabilization import Stabilization

__all__ = ["simulate", "INTEGRATORS", "as_plant", "projecting_initial_states", "wall_time_limit"]

_PROJECT_INITIAL: ContextVar[bool] = ContextVar("conmech_project_initial", default=False)
#: (deadline on ``time.perf_counter``, the limit [s]) of :func:`wall_time_limit`, or None.
_DEADLINE: ContextVar[tuple[float, float] | None] = ContextVar("conmech_deadline", default=None)


@contextmanager
def wall_time_limit(seconds: float | None) -> Iterator[None]:
    """Within the block, :func:`simulate` raises :class:`~conmech.errors.SimulationTimeout` once
    ``seconds`` of wall-clock time have passed since the block began — over all the simulations
    in it (an example's several runs share one budget). Checked once per control period (once per
    chunk of periods in the compiled closed loop), so a single period that never ends is not caught.
    ``conmech sweep --timeout`` sets it per run.

    Parameters
    ----------
    seconds : float or None
        The budget [s]; None: no limit.

    Raises
    ------
    ValueError
        If ``seconds`` is not a positive number.
    """
    if seconds is not None and not (seconds > 0 and np.isfinite(seconds)):
        raise ValueError(f"the wall-time limit must be a positive number of seconds, got {seconds}")
    token = _DEADLINE.set(None if seconds is None else (time.perf_counter() + float(seconds), float(seconds)))
    try:
        yield
    finally:
        _DEADLINE.reset(token)


@contextmanager
def projecting_initial_states(on: bool = True) -> Iterator[None]:
    """Within the block, :func:`simulate` calls that do not pass ``project_initial`` project an
    initial state off the constraints instead of refusing it (``conmech run --project-initial``).

    Parameters
    ----------
    on : bool
        The default of ``project_initial`` in the block (per thread and task: a ``ContextVar``).
    """
    token = _PROJECT_INITIAL.set(bool(on))
    try:
        yield
    finally:
        _PROJECT_INITIAL.reset(token)


def as_plant(plant, *, control_period: float, **options) -> Plant:
    """The :class:`~conmech.simulation.plants.Plant` for a system, an engine or a plant."""
    if isinstance(plant, ConstrainedSystem):
        return SystemPlant(plant, period=control_period, **options)
    if isinstance(plant, EnginePlant):
        return EngineAdapter(plant, period=control_period)
    if isinstance(plant, Plant):
        return plant
    raise TypeError(f"plant must be a ConstrainedSystem, an EnginePlant or a Plant, got {type(plant).__name__}")


def simulate(
    plant: ConstrainedSystem | EnginePlant | Plant,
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
    compiled: bool | None = None,
    project_initial: bool | None = None,
    initial_tol: float = 1e-8,
) -> SimulationResult:
    """Simulate ``plant`` in closed loop with ``controller``.

    Parameters
    ----------
    plant : ConstrainedSystem, EnginePlant or Plant
        The system integrated (may differ from the controller's model: mismatch), or an
        external engine such as :class:`conmech.backends.mujoco.MujocoPlant` (the integrator,
        stabilization and compilation options are then the engine's and are not used).
    controller : callable or None
        ``tau = controller(t, q, v, measurement)`` with ``q`` (nq,), ``v`` (n,) and a
        :class:`~conmech.simulation.sensors.Measurement`; returns ``tau`` (n,). Optional
        methods: ``reset()`` (called at the start), ``signals()`` (dict of arrays logged
        each sample), ``describe()`` (dict stored in ``info['controller']``). ``None``
        applies zero torque.
    q0, v0 : array_like (nq,), (n,)
        Initial state.
    duration : float
        Simulated time [s]; ``round(duration / control_period)`` periods are run.
    control_period : float
        Sampling period T of the zero-order-hold loop [s] (default 1 ms).
    integrator : str or Integrator
        A name of :data:`INTEGRATORS` — fixed-step ``"rk4"`` with ``substeps`` steps per
        period, or SciPy's ``"rk45"``, ``"dop853"``, ``"radau"`` restarted at each sample
        (``rtol``, ``atol``) — or an :class:`~conmech.simulation.plants.Integrator`.
    substeps, rtol, atol
        Integrator options.
    stabilization : {"projection", "baumgarte", "none"} or Stabilization
    sensor : ForceSensor, optional
        Measurement model of the constraint force; ideal when omitted.
    on_dependent : {"raise", "min_norm"}
        Dependent constraint rows of the plant: raise, or minimum-norm multipliers with one
        :class:`~conmech.errors.RankDeficiencyWarning` per simulation.
    t0 : float
        Start time [s].
    progress : bool
        Show a progress bar when the run takes longer than about a second.
    description : str
        The progress bar's label.
    compiled : bool or None
        Whole RK4 periods in one compiled call when the plant offers a compiled model
        (:class:`~conmech.SymbolicSystem`, supported :class:`PinocchioSystem`) and the
        stabilization is a built-in one (None, the default); True requires it and says why
        it is unavailable; False uses the per-stage path (the same kernels per stage).
    project_initial : bool, optional
        For conmech's own plants: an initial state off the constraints (``max |H(q0)|`` or
        ``max |A(q0) v0|`` above ``initial_tol``) raises :class:`~conmech.errors.InitialStateError`
        when False; True projects it onto them and reports the change in
        ``info['initial_projection']``. None (the default): False, or True inside
        :func:`projecting_initial_states`.
    initial_tol : float
        The tolerance of that check (``np.inf`` starts from any state as given, e.g. to study how a
        stabilization removes an initial drift).

    Returns
    -------
    SimulationResult
        ``info["wall_time"]`` is the loop's wall-clock time [s] and ``info["timing"]`` its split
        [s]: ``compiled_loop_s`` (the periods run in the compiled closed loop, see the notes), and
        for the periods run one by one ``plant_s`` (the plant's samples and integration, the sensor),
        ``controller_s``, ``logging_s``; ``other_s`` is the rest (set-up and result).
        ``info["compiled_loop"]`` says whether the compiled loop ran, ``info["compiled_loop_path"]``
        why not.

    Raises
    ------
    InitialStateError
        If the initial state is off the constraints (unless ``project_initial``).
    SimulationError
        If the state becomes non-finite (names the time and the coordinate).
    StabilizationError
        If the stabilization cannot work with this step.

    Notes
    -----
    With a compiled plant (``info["compiled"]``) and no controller or one whose sample is one kernel
    (``controller.loop_control(...)``: :class:`~conmech.HybridPositionForceController`,
    :class:`~conmech.HybridVelocityForceController`, :class:`~conmech.MinimalNormTorqueController`),
    every period — the plant's sample, the
    sensor, the control law, the RK4 period and the log — runs inside one compiled call for each
    chunk of :data:`~conmech.simulation.closed_loop.CHUNK` periods
    (:mod:`conmech.simulation.closed_loop`). It calls the same kernels as the per-sample loop, so the
    result is the same bit for bit; a sample any kernel reports a problem at (a failed solve, a chart
    leaving its domain) runs on the per-sample path, which names it. The progress bar and the
    wall-time limit act between chunks. Another controller (a Python callable, a baseline) runs per
    sample.

    Examples
    --------
    The spherical pendulum (Example 1) for one second, passive: the projection keeps the bob
    on the sphere to round-off and the energy is conserved.

    >>> import numpy as np, conmech as cm
    >>> from conmech.models import spherical_pendulum
    >>> res = cm.simulate(spherical_pendulum(), None, [0.5, 0.0, -np.sqrt(0.75)], [0.0, 0.8, 0.0], 1.0)
    >>> res.t.shape, bool(res.constraint_violation.max() < 1e-12)
    ((1001,), True)
    >>> bool(abs(res.energy[-1] - res.energy[0]) < 1e-9)
    True
    """
    steps = check_timing(control_period, duration)
    if project_initial is None:
        project_initial = _PROJECT_INITIAL.get()
    p = as_plant(plant, control_period=control_period, integrator=integrator, substeps=substeps, rtol=rtol,
                 atol=atol, stabilization=stabilization, on_dependent=on_dependent, compiled=compiled,
                 project_initial=project_initial, initial_tol=initial_tol)
    sensor = sensor or ForceSensor()
    sense = sensor.start(p.n, control_period)
    if hasattr(controller, "reset"):
        controller.reset()
    p.start(q0, v0, t0)
    log = _Log(steps + 1, p.nq, p.n, p.k, progress=progress, description=description)
    loop, why_not_loop = (None, "no period to run") if not steps else compiled_loop(p, controller, sense, log)
    stopped = None
    tau = np.zeros(p.n)
    clock = time.perf_counter
    t_plant = t_ctrl = t_log = 0.0
    deadline = _DEADLINE.get()
    i = 0
    while i <= steps:
        if loop is not None and i < steps:  # a chunk of periods in one compiled call
            j, stage = loop.run(i, min(steps, i + CHUNK), t0, control_period, tau)
            log.advance(j - i - (1 if i == 0 < j else 0))  # (row 0 is the start, not a period)
            i = j
            if deadline is not None and i and clock() > deadline[0]:
                _timeout(log, t0 + (i - 1) * control_period, duration, deadline)
            if stage in (2, 3):  # the sample and the sensor ran; the per-sample path takes the rest
                t = t0 + i * control_period
                c0 = clock()
                s = p.last_sample()
                meas = loop.measured(t, s.lam)
                c1 = clock()
                if stage == 2:  # a copy: the next chunk writes the held torque in place
                    tau = np.array(controller_torque(controller, t, s.q, s.v, meas, p.n), dtype=float)
                c2 = clock()
                lam = p.apply(t, tau, True)  # stage 3: names the integration's problem
                c3 = clock()
                log.record(i, t, s, tau, lam, meas.force, controller if stage == 2 else None)
                t_plant += (c1 - c0) + (c3 - c2)
                t_ctrl += c2 - c1
                t_log += clock() - c3
                i += 1
            if stage != 1:
                continue
        t = t0 + i * control_period
        c0 = clock()
        s = p.sample(t, tau)
        meas = sense(t, s.force, s.lam)
        c1 = clock()
        if controller is not None:
            tau = np.array(controller_torque(controller, t, s.q, s.v, meas, p.n), dtype=float)
        c2 = clock()
        lam = p.apply(t, tau, i < steps)
        c3 = clock()
        log.record(i, t, s, tau, lam, meas.force, controller)
        t_plant += (c1 - c0) + (c3 - c2)
        t_ctrl += c2 - c1
        t_log += clock() - c3
        if deadline is not None and c3 > deadline[0]:
            _timeout(log, t, duration, deadline)
        if loop is not None and loop.inputs_failed_at == i:  # inputs that fail only in a chunk (not per sample)
            loop, stopped = None, loop
        i += 1
    timing = {"plant_s": t_plant, "controller_s": t_ctrl, "logging_s": t_log}
    if loop is None and stopped is not None:
        why_not_loop = (f"stopped at t = {t0 + stopped.inputs_failed_at * control_period:.6g} s: the controller's "
                        f"inputs for a chunk of samples failed where its per-sample call did not")
    if (loop or stopped) is not None:
        timing["compiled_loop_s"] = (loop or stopped).wall
    info = {"control_period": control_period, **p.info(), "steps": steps, "passive": controller is None,
            "sensor": sensor.describe(),
            "timing": timing, "compiled_loop": loop is not None,
            "compiled_loop_path": "one compiled call per chunk" if loop is not None else why_not_loop}
    if hasattr(controller, "describe"):
        info["controller"] = controller.describe()
    info["signal_roles"] = dict(getattr(controller, "signal_roles", {}))
    return log.result(info, getattr(p, "extra_signals", dict)())


def _timeout(log, t, duration, deadline):
    log.close()
    raise SimulationTimeout(f"the run passed its wall-time limit of {deadline[1]:g} s at t = {t:.4g} s of "
                            f"{duration:g} s simulated; raise the limit (--timeout) or shorten the run",
                            time=t, limit=deadline[1])


class _Log:
    """Preallocated arrays of one run, and the progress bar."""

    def __init__(self, N: int, nq: int, n: int, k: int, *, progress: bool, description: str):
        self.T, self.Q, self.V, self.TAU = np.empty(N), np.empty((N, nq)), np.empty((N, n)), np.empty((N, n))
        self.LAM, self.FM, self.HV, self.VV = np.empty((N, k)), np.empty((N, n)), np.empty(N), np.empty(N)
        self.EN, self.N, self.kin_max, self.sig = np.empty(N), N, 0.0, {}
        self.bar = None
        if progress:
            from tqdm import tqdm

            self.bar = tqdm(total=N - 1, desc=description, delay=1.0, unit="step", leave=False)
        self.wall0 = time.perf_counter()

    def record(self, i, t, s, tau, lam, force_measured, controller):
        self.T[i], self.Q[i], self.V[i], self.TAU[i], self.LAM[i], self.FM[i] = t, s.q, s.v, tau, lam, force_measured
        self.HV[i], self.VV[i], self.EN[i] = s.residual, s.rate, s.energy
        if s.kinetic == s.kinetic:
            self.kin_max = max(self.kin_max, s.kinetic)
        if hasattr(controller, "signals"):
            record_signals(controller, self.sig, i, self.N)
        if i:
            self.advance(1)

    def advance(self, rows: int) -> None:
        """Move the progress bar by ``rows`` periods."""
        if self.bar is not None and rows:
            self.bar.update(rows)

    def close(self) -> None:
        """Close the progress bar."""
        if self.bar is not None:
            self.bar.close()

    def result(self, info: dict, extra: dict) -> SimulationResult:
        self.close()
        info = {**info, "wall_time": time.perf_counter() - self.wall0, "kinetic_energy_max": self.kin_max}
        timing = info["timing"]
        timing["other_s"] = (info["wall_time"] - timing["plant_s"] - timing["controller_s"] - timing["logging_s"]
                             - timing.get("compiled_loop_s", 0.0))
        energy = None if np.isnan(self.EN).all() else self.EN
        return SimulationResult(t=self.T, q=self.Q, v=self.V, tau=self.TAU, lam=self.LAM, force_measured=self.FM,
                                constraint_violation=self.HV, velocity_violation=self.VV, energy=energy,
                                signals={**self.sig, **extra}, info=info)
