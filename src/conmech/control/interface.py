"""What a controller receives and what it must provide (the loop's declared interface).

A controller is called at every control sample as ``tau = controller(t, q, v, measurement)``
with ``q`` (nq,), ``v`` (n,) and a :class:`Measurement`; it returns ``tau`` (n,). Optional
methods the simulator uses: ``reset()`` (before a run), ``signals()`` (a dict of arrays logged
after each sample; :meth:`conmech.SimulationResult.metrics` reads the ones a ``signal_roles`` attribute
declares, see :data:`SIGNAL_ROLES`) and ``describe()`` (JSON-ready settings).
"""

from __future__ import annotations

from typing import Any, NamedTuple, Protocol, runtime_checkable

import numpy as np

__all__ = ["Measurement", "Controller", "SIGNAL_ROLES", "own_views"]


class Measurement(NamedTuple):
    """What the controller sees at a control sample (immutable).

    Attributes
    ----------
    t : float
        Sample time.
    force : ndarray (n,)
        Measured generalized constraint force.
    lam_plant : ndarray (k,) or None
        The plant's true multipliers, given only by an ideal sensor created with
        ``ForceSensor(expose_plant_lambda=True)``; ``None`` otherwise.
    """

    t: float
    force: np.ndarray
    lam_plant: np.ndarray | None = None



@runtime_checkable
class Controller(Protocol):
    """The controller interface of :func:`conmech.simulate` (structural typing)."""

    def __call__(self, t: float, q: np.ndarray, v: np.ndarray, measurement: Measurement) -> np.ndarray: ...


#: The roles a controller may declare for its signals (``signal_roles = {role: signal name}``);
#: :meth:`conmech.SimulationResult.metrics` reads these and nothing else.
SIGNAL_ROLES: dict[str, str] = {
    "position_error": "position error in chart coordinates (m, rad or the chart's units): final, RMS, max",
    "velocity_error": "quasi-velocity error of a velocity controller: final, RMS, max",
    "force_reference": "desired multipliers lam_d [N]: the force error |lam - lam_d|",
}


def own_views(model, chart=None) -> tuple[Any, Any]:
    """A controller's own views of its model and chart, on fresh data objects
    (``model.with_data(model.create_data())``; the chart's data shares the model view's
    kinematics where it reads them). Controllers call it in ``reset()``: a run never shares a
    cache, warm start or IK seed with a plant, another controller or an earlier run.

    Parameters
    ----------
    model : ConstrainedSystem
    chart : Chart, optional

    Returns
    -------
    (ConstrainedSystem, Chart or None)
    """
    m = model.with_data(model.create_data())
    if chart is None:
        return m, None
    return m, chart.with_data(chart.create_data(m))
