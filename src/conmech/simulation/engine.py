"""Closed loop against an external physics engine (e.g. :class:`conmech.backends.mujoco.MujocoPlant`).

The loop is the one of :func:`conmech.simulate` with the engine in place of conmech's
integrator: at each sample ``t_k`` the plant reports its state and contact (under the torque
held from the previous period), the sensor turns the generalized contact force into the
measurement, the controller returns ``tau_k``, and the engine is stepped over the control
period (a whole number of its own steps) with ``tau_k`` held.

An engine plant provides ``n``, ``nq``, ``k``, ``reset(q, v)``, ``state() -> (q, v)``,
``steps_per_period(T) -> int``, ``advance(tau, steps)`` and ``contact()`` returning a record
with ``force`` (n,), ``lam`` (k,), ``residual`` (k,), ``residual_rate`` (k,) and
``n_contacts``; optionally ``describe()``.
"""

from __future__ import annotations

import time
from typing import Any, Protocol, runtime_checkable

import numpy as np

from ._loop import check_timing, controller_torque, record_signals
from .result import SimulationResult
from .sensors import ForceSensor

__all__ = ["EnginePlant", "simulate_engine"]


@runtime_checkable
class EnginePlant(Protocol):
    """The interface :func:`simulate_engine` drives (structural typing)."""

    n: int
    nq: int
    k: int

    def reset(self, q, v) -> None: ...

    def state(self) -> tuple[np.ndarray, np.ndarray]: ...

    def steps_per_period(self, period: float) -> int: ...

    def advance(self, tau, steps: int) -> None: ...

    def contact(self) -> Any: ...


def simulate_engine(plant: EnginePlant, controller, q0, v0, duration: float, *, control_period: float = 1e-3,
                    sensor: ForceSensor | None = None, t0: float = 0.0, progress: bool = False,
                    description: str = "simulating") -> SimulationResult:
    """Run ``controller`` in closed loop with an engine plant.

    Parameters
    ----------
    plant : EnginePlant
    controller : callable or None
        ``tau = controller(t, q, v, measurement)`` exactly as for :func:`conmech.simulate`.
    q0, v0 : array_like (n,)
    duration, control_period : float
        Simulated time and the zero-order-hold period [s]; the period must be a whole
        multiple of the engine's timestep.
    sensor : ForceSensor, optional
        Applied to the engine's generalized contact force.

    Returns
    -------
    SimulationResult
        ``lam`` is the engine's contact force coordinates (``contact().lam``),
        ``constraint_violation`` ``|residual|`` (e.g. the tool's gap to the object: penetration
        or separation), ``velocity_violation`` ``|residual_rate|``; the signals add
        ``plant_residual`` (signed) and ``plant_contacts`` (active contact count).
    """
    steps = check_timing(control_period, duration)
    n, k = plant.n, plant.k
    per = plant.steps_per_period(control_period)
    plant.reset(q0, v0)
    sensor = sensor or ForceSensor()
    sense = sensor.start(n, control_period)
    if hasattr(controller, "reset"):
        controller.reset()
    N = steps + 1
    T, Q, V, TAU = np.empty(N), np.empty((N, plant.nq)), np.empty((N, n)), np.empty((N, n))
    LAM, FM, HV, VV = np.empty((N, k)), np.empty((N, n)), np.empty(N), np.empty(N)
    RES, NC = np.empty((N, k)), np.empty(N)
    sig: dict[str, np.ndarray] = {}
    has_signals = hasattr(controller, "signals")
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=steps, desc=description, delay=1.0, unit="step", leave=False)
    tau = np.zeros(n)
    wall0 = time.perf_counter()
    for i in range(N):
        t = t0 + i * control_period
        q, v = plant.state()
        c = plant.contact()
        meas = sense(t, c.force, c.lam)
        if controller is not None:
            tau = controller_torque(controller, t, q, v, meas, n)
        T[i], Q[i], V[i], TAU[i], LAM[i], FM[i] = t, q, v, tau, c.lam, meas.force
        RES[i], NC[i] = c.residual, c.n_contacts
        HV[i] = np.abs(c.residual).max() if k else 0.0
        VV[i] = np.abs(c.residual_rate).max() if k else 0.0
        if has_signals:
            record_signals(controller, sig, i, N)
        if i == steps:
            break
        plant.advance(tau, per)
        if bar is not None:
            bar.update(1)
    wall = time.perf_counter() - wall0
    if bar is not None:
        bar.close()
    sig["plant_residual"], sig["plant_contacts"] = RES, NC
    info: dict[str, Any] = {
        "control_period": control_period, "integrator": "engine", "engine_steps_per_period": per,
        "wall_time": wall, "steps": steps, "passive": controller is None,
        "sensor": {"noise_std": np.asarray(sensor.noise_std).tolist(), "bias": np.asarray(sensor.bias).tolist(),
                   "cutoff_hz": sensor.cutoff_hz, "delay_steps": sensor.delay_steps, "seed": sensor.seed},
    }
    if hasattr(plant, "describe"):
        info["plant"] = plant.describe()
    if hasattr(controller, "describe"):
        info["controller"] = controller.describe()
    return SimulationResult(t=T, q=Q, v=V, tau=TAU, lam=LAM, force_measured=FM, constraint_violation=HV,
                            velocity_violation=VV, energy=None, signals=sig, info=info)
