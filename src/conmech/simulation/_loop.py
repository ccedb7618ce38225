"""Pieces shared by the simulator's loops (conmech's own plants and external engines)."""

from __future__ import annotations

import warnings

import numpy as np

from ..errors import ShapeError, SimulationError, TimingWarning


def check_timing(control_period: float, duration: float) -> int:
    """Validate the loop's timing; returns the number of control periods."""
    if not (control_period > 0 and np.isfinite(control_period)):
        raise ValueError(f"control_period must be a positive number of seconds, got {control_period}")
    if not (duration >= 0 and np.isfinite(duration)):
        raise ValueError(f"duration must be a non-negative number of seconds, got {duration}")
    steps = int(round(duration / control_period))
    if 0 < duration < control_period * (1 - 1e-9):
        raise ValueError(f"duration {duration:g} s is shorter than one control period ({control_period:g} s): nothing "
                         f"would be simulated; give at least {control_period:g} s")
    if abs(steps * control_period - duration) > 1e-9 * max(duration, control_period):
        warnings.warn(f"duration {duration:g} s is not a whole number of control periods ({control_period:g} s); "
                      f"simulating {steps} periods = {steps * control_period:g} s", TimingWarning, stacklevel=3)
    return steps


def controller_torque(controller, t: float, q, v, meas, n: int) -> np.ndarray:
    """``tau = controller(t, q, v, meas)``, checked: shape (n,) and finite. An exception from the
    controller (e.g. a chart leaving its domain) gets a note with the sample time."""
    try:
        tau = np.asarray(controller(t, q, v, meas), dtype=float)
    except Exception as exc:
        exc.add_note(f"at t = {t:.6g} s")
        raise
    if tau.shape != (n,):
        raise ShapeError(f"controller returned tau of shape {tau.shape}; expected ({n},)")
    if not np.isfinite(tau).all():
        j = int(np.flatnonzero(~np.isfinite(tau))[0])
        raise SimulationError(f"controller returned non-finite tau[{j}] = {tau[j]!r} at t = {t:.6g} s",
                              time=t, coordinate=f"tau[{j}]")
    return tau


def record_signals(controller, arrays: dict, i: int, samples: int) -> None:
    """Store ``controller.signals()`` as row i of per-signal arrays (created at i = 0 unless the
    compiled loop made them)."""
    for name, val in controller.signals().items():
        if name not in arrays:
            if i:
                raise KeyError(f"controller signal {name!r} first appeared at sample {i}: signals() must give the "
                               f"same names at every sample")
            arrays[name] = np.empty((samples,) + np.shape(val))
        arrays[name][i] = val
