"""SymPy expressions to kernels (:mod:`conmech.compile`) that fill preallocated arrays.

The model functions of a :class:`~conmech.SymbolicSystem` or a symbolic chart are generated
from its SymPy expressions (common-subexpression elimination, one assignment per entry) and
written as real modules into a cache folder (``$CONMECH_CACHE_DIR``, else
``$XDG_CACHE_HOME/conmech/jit``, else ``~/.cache/conmech/jit``; a temporary folder when
none is writable) and compiled with ``numba.njit(cache=True)``, so a second process loads
the machine code instead of compiling again. Module names carry a hash of their source.
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path

import sympy as sp
from sympy.printing.pycode import PythonCodePrinter

_MODULES: dict[str, object] = {}
_HEADER = "import math\n\nimport numpy as np\n\nfrom conmech.compile import kernel\n\n"
_DECORATOR = "@kernel(error_model='numpy')\n"


class _Printer(PythonCodePrinter):
    def _print_Float(self, expr):
        return repr(float(expr))


def cache_dir() -> Path:
    """The folder that holds generated modules (created if needed)."""
    candidates = []
    if os.environ.get("CONMECH_CACHE_DIR"):
        candidates.append(Path(os.environ["CONMECH_CACHE_DIR"]))
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    candidates += [Path(base) / "conmech" / "jit", Path(tempfile.gettempdir()) / "conmech-jit"]
    for c in candidates:
        try:
            c.mkdir(parents=True, exist_ok=True)
            probe = c / ".write-test"
            probe.write_text("ok")
            probe.unlink()
            return c
        except OSError:
            continue
    raise OSError("no writable folder for conmech's generated kernels; set CONMECH_CACHE_DIR")


def compile_module(tag: str, source: str):
    """Write ``source`` as ``<cache>/<tag>_<hash>.py`` (once) and import it."""
    key = hashlib.sha1(source.encode()).hexdigest()[:20]
    name = f"conmech_jit_{tag}_{key}"
    if name in _MODULES:
        return _MODULES[name]
    path = cache_dir() / f"{name}.py"
    if not path.exists() or path.read_text() != source:
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(source)
        os.replace(tmp, path)
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    _MODULES[name] = mod
    return mod


def filler_source(name: str, groups: Sequence[tuple[str, Sequence[sp.Symbol]]],
                  outputs: Sequence[tuple[str, sp.Matrix]], scalar_return: sp.Expr | None = None) -> str:
    """Source of ``def name(<groups>, <outputs>)`` writing each output Matrix entry in place.

    Parameters
    ----------
    groups : sequence of (argument name, symbols)
        Input arrays and the symbols bound to their entries.
    outputs : sequence of (argument name, Matrix)
        Arrays to fill; a column Matrix fills a 1-D array, otherwise a 2-D array.
    scalar_return : Expr, optional
        A scalar the function returns (otherwise it returns 0).
    """
    sub = {}
    lines = []
    for gname, syms in groups:
        for i, s in enumerate(syms):
            sub[s] = sp.Symbol(f"_{gname}{i}")
            lines.append(f"    _{gname}{i} = {gname}[{i}]")
    exprs, targets = [], []
    for oname, mat in outputs:
        mat = sp.Matrix(mat)
        vec = mat.shape[1] == 1
        for i in range(mat.shape[0]):
            for j in range(mat.shape[1]):
                exprs.append(mat[i, j])
                targets.append(f"{oname}[{i}]" if vec else f"{oname}[{i}, {j}]")
    if scalar_return is not None:
        exprs.append(sp.sympify(scalar_return))
    exprs = [sp.sympify(e).xreplace(sub) for e in exprs]
    repl, reduced = sp.cse(exprs, symbols=sp.numbered_symbols("_x"), optimizations="basic")
    pr = _Printer({"standard": "python3", "fully_qualified_modules": True})
    for s, e in repl:
        lines.append(f"    {s} = {pr.doprint(e)}")
    body_out = reduced[:-1] if scalar_return is not None else reduced
    for tgt, e in zip(targets, body_out):
        lines.append(f"    {tgt} = {pr.doprint(e)}")
    lines.append(f"    return {pr.doprint(reduced[-1])}" if scalar_return is not None else "    return 0")
    args = [g for g, _ in groups] + [o for o, _ in outputs]
    return f"def {name}({', '.join(args)}):\n" + "\n".join(lines) + "\n"


def compile_fillers(tag: str, sources: Sequence[str]):
    """One module of :func:`filler_source` functions, each a kernel (numba's division semantics:
    inf/NaN instead of exceptions); returns the module."""
    src = _HEADER + "\n\n".join(_DECORATOR + s for s in sources)
    return compile_module(tag, src)


def compile_filler(name: str, groups, outputs, scalar_return=None):
    """A single :func:`filler_source` kernel (see :func:`compile_fillers`)."""
    return getattr(compile_fillers(name, [filler_source(name, groups, outputs, scalar_return)]), name)
