"""Shared figure helpers for the examples (matplotlib, Agg backend)."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def figure(nrows=1, ncols=1, **kw):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(nrows, ncols, figsize=kw.pop("figsize", (6.4 * ncols, 3.2 * nrows)), squeeze=False, **kw)
    return fig, ax


def save(fig, path: Path) -> Path:
    """Write ``fig`` (PNG, 110 dpi) and close it. Tick labels are plain numbers: no offset
    notation (which would show lambda_d = 2 N as "0" with "+2" in a corner)."""
    import matplotlib.pyplot as plt
    from matplotlib.ticker import ScalarFormatter

    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis, getattr(ax, "zaxis", None)):
            fmt = axis.get_major_formatter() if axis is not None else None
            if isinstance(fmt, ScalarFormatter):
                fmt.set_useOffset(False)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def semilog_violation(ax, t, y, label):
    ax.semilogy(t, np.maximum(np.abs(y), 1e-18), label=label)
    ax.set_xlabel("t [s]")
    ax.grid(True, which="both", alpha=0.3)


def joint_torques(ax, res, title: str = "joint torques"):
    """The joint torques of a run, one line per joint [N m], against time.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    res : SimulationResult
    title : str
    """
    for i in range(res.tau.shape[1]):
        ax.plot(res.t, res.tau[:, i], label=f"joint {i + 1}", lw=0.9)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("tau [N m]")
    ax.set_title(title)
    ax.legend(fontsize=7, ncol=2)


def wrap_periodic(values, period=None):
    """Wrap the columns of ``values`` (N, m) whose ``period`` entry is set into
    ``[-p/2, p/2)`` (all columns by 2 pi when ``period`` is ``"all"``), for plotting angles."""
    a = np.array(values, dtype=float)
    if period == "all":
        return (a + np.pi) % (2 * np.pi) - np.pi
    if period is None:
        return a
    for i, p in enumerate(period):
        if p:
            a[..., i] = (a[..., i] + 0.5 * p) % p - 0.5 * p
    return a


def chart_response(ax_pos, ax_err, res, names, period=None):
    """Chart coordinates ``phi`` with ``phi_d`` dotted (periodic ones wrapped) and the error ``e``."""
    t = res.t
    phi, phi_d = wrap_periodic(res.signals["phi"], period), wrap_periodic(res.signals["phi_d"], period)
    for i, nm in enumerate(names):
        ax_pos.plot(t, phi[:, i], label=nm)
        ax_pos.plot(t, phi_d[:, i], "k:", lw=0.8)
        ax_err.plot(t, res.signals["e"][:, i], label=nm)
