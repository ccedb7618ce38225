"""Optional compiled (numba) kernels for the hot paths, with the numpy code as reference.

Everything here is used only when numba imports and ``CONMECH_JIT`` is not ``"0"``;
the pure-numpy/LAPACK paths stay the reference implementation and the tests check that
both agree. Generated model functions are compiled once per distinct source per process.
"""

from __future__ import annotations

import os

__all__ = ["enabled"]


def enabled() -> bool:
    """Whether the compiled kernels are available and not disabled by ``CONMECH_JIT=0``."""
    if os.environ.get("CONMECH_JIT", "1") == "0":
        return False
    try:
        import numba  # noqa: F401
    except ImportError:  # pragma: no cover - depends on the install
        return False
    return True
