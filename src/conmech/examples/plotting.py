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
    import matplotlib.pyplot as plt

    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def semilog_violation(ax, t, y, label):
    ax.semilogy(t, np.maximum(np.abs(y), 1e-18), label=label)
    ax.set_xlabel("t [s]")
    ax.grid(True, which="both", alpha=0.3)
