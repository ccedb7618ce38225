"""Code generation helpers: SymPy expressions to numpy functions with CSE."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import sympy as sp


class Vec:
    """Marks a column Matrix to be returned as a 1-D array."""

    def __init__(self, m):
        self.m = sp.Matrix(m)


def lambdify(args: Sequence, exprs, name: str = "f"):
    """Compile ``exprs`` (a Matrix, a :class:`Vec`, an expression or a list of them) to a
    numpy function of the argument groups ``args`` with common-subexpression elimination.

    The returned function returns float arrays of the expressions' shapes (a ``Vec`` as
    a 1-D array; constants are broadcast to full arrays).
    """
    single = not isinstance(exprs, (list, tuple))
    items = [exprs] if single else list(exprs)
    shapes = []
    flat = []
    vec = []
    for e in items:
        vec.append(isinstance(e, Vec))
        if isinstance(e, Vec):
            e = e.m
        if isinstance(e, sp.MatrixBase):
            shapes.append(e.shape)
            flat.extend(list(e))
        else:
            shapes.append(())
            flat.append(sp.sympify(e))
    f = sp.lambdify(args, flat, modules="numpy", cse=True, docstring_limit=0)
    sizes = [int(np.prod(s)) for s in shapes]

    # Column vectors (n, 1) are returned as 1-D arrays of length n.
    out_shapes = [(s[0] * s[1],) if v else s for s, v in zip(shapes, vec)]

    def compiled(*a):
        vals = np.array(f(*a), dtype=float)
        outs = []
        i = 0
        for sz, sh in zip(sizes, out_shapes):
            outs.append(vals[i:i + sz].reshape(sh))
            i += sz
        return outs[0] if single else outs

    compiled.__name__ = name
    return compiled


def as_symbol_list(x, name: str) -> list[sp.Symbol]:
    xs = list(x) if not isinstance(x, sp.Symbol) else [x]
    for s in xs:
        if not isinstance(s, sp.Symbol):
            raise TypeError(f"{name} must be SymPy symbols, got {s!r} ({type(s).__name__})")
    return xs


def as_column(exprs, name: str) -> sp.Matrix:
    if exprs is None:
        return sp.zeros(0, 1)
    if isinstance(exprs, sp.MatrixBase):
        m = sp.Matrix(exprs)
        return m.reshape(len(m), 1) if m.shape[1] != 1 else m
    if isinstance(exprs, sp.Expr):
        return sp.Matrix([exprs])
    return sp.Matrix(list(exprs))


class TimeParameter:
    """The time of a symbolic object with moving constraints (Remark 2): the last entry of its
    parameter array ``_p`` at ``time_slot`` when ``time_sym`` is given. :meth:`at_time` is a copy
    (the object stays immutable) without the caches named in ``_time_caches``."""

    time_sym: sp.Symbol | None = None
    time_slot: int = -1
    _time_caches: tuple[str, ...] = ()

    def _add_time(self, time, params, forbidden) -> None:
        """Append the time symbol to ``param_sym`` and ``_p`` (after the ordinary parameters)."""
        self.time_sym, self.time_slot = time, -1
        if time is None:
            return
        if not isinstance(time, sp.Symbol) or time in params or time in forbidden:
            raise ValueError(f"time must be a Symbol that is neither a parameter nor a coordinate, got {time!r}")
        self.param_sym.append(time)
        self._p = np.append(self._p, 0.0)
        self.time_slot = len(self.param_sym) - 1

    @property
    def is_rheonomic(self) -> bool:
        """True when the object depends on time (``time=`` was given)."""
        return self.time_sym is not None

    @property
    def time(self) -> float:
        """The time it is evaluated at (0 when it does not depend on time)."""
        return float(self._p[self.time_slot]) if self.is_rheonomic else 0.0

    def _build_shared(self) -> None:
        """Build the lazily generated functions the copies of :meth:`at_time` must share (a copy
        would otherwise generate its own, at every sample)."""

    def at_time(self, t: float):
        """This object at time ``t``: a copy sharing the compiled functions (itself when it does
        not depend on time)."""
        if not self.is_rheonomic:
            return self
        self._build_shared()
        new = object.__new__(type(self))
        new.__dict__.update(self.__dict__)
        for name in self._time_caches:
            new.__dict__.pop(name, None)
        new._p = self._p.copy()
        new._p[self.time_slot] = float(t)
        return new

