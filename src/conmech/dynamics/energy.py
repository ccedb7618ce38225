"""Energies of many configurations in one compiled call (a run's energy log)."""

from __future__ import annotations

from ..compile import kernel

__all__ = ["potential", "potential_rows"]


@kernel
def potential(q, p):
    """Placeholder: a model's potential-energy kernel ``V(q)`` from its parameters ``p``
    (``potential_rows.specialize(potential=...)``)."""
    raise NotImplementedError("bind a model's potential kernel with specialize(potential=...)")


@kernel
def potential_rows(Q, p, out):
    """``out[i] = V(Q[i])`` for the rows of ``Q`` (N, nq)."""
    for i in range(Q.shape[0]):
        out[i] = potential(Q[i], p)
