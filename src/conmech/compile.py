"""One source, two backends: numba-compiled or plain Python.

Every numerical algorithm of conmech is written once, as a function in the subset of Python
that numba compiles, and decorated with :func:`kernel`. The decorated object runs either

- the numba-compiled machine code (backend ``"numba"``, the default), or
- the very same function as ordinary Python (backend ``"python"``), e.g. to step through it
  in a debugger or to check the compiled code against its own source.

The choice is read at every call, so it can change at any time::

    import conmech
    conmech.backend()                  # "numba"
    with conmech.backend("python"):
        conmech.constrained_dynamics(M, h, A, b, tau)   # the same source, not compiled

``CONMECH_BACKEND=python`` (or the older ``CONMECH_JIT=0``) makes ``"python"`` the process
default; :func:`set_backend` changes the default, ``with backend(name)`` overrides it for the
current thread.

Kernels call each other by their module-level names. For the compiled form those names are
rebound to the callees' compiled forms, so a kernel compiles together with everything it
calls; in the Python form they stay the :class:`Kernel` objects, which run Python. A generic
kernel that needs a model's functions (an integrator needs the model's terms, a chart kernel its
geometry) calls them by a placeholder name, and :meth:`Kernel.specialize` binds the name to the
model's kernel — a new kernel, compiled and cached like any other. :meth:`Kernel.bind` binds
the same names to plain Python functions instead (a system that has only numpy methods), and
gives the kernel's Python form: the same source, the rest of its callees still compiled.
"""

from __future__ import annotations

import hashlib
import marshal
import os
import threading
import types
from collections.abc import Callable
from typing import Any, Literal

__all__ = ["Kernel", "kernel", "backend", "set_backend", "BACKENDS", "overridden_hook"]

BackendName = Literal["numba", "python"]
BACKENDS: tuple[str, ...] = ("numba", "python")


def _env_default() -> str:
    name = os.environ.get("CONMECH_BACKEND", "").strip().lower()
    if name in BACKENDS:
        return name
    if os.environ.get("CONMECH_JIT", "1") == "0":
        return "python"
    return "numba"


_default = [_env_default()]
_local = threading.local()


def _current() -> str:
    stack = getattr(_local, "stack", None)
    return stack[-1] if stack else _default[0]


def _check_name(name: str) -> str:
    if name not in BACKENDS:
        raise ValueError(f"unknown backend {name!r}; choose one of {list(BACKENDS)}")
    return name


class _BackendScope:
    """Context manager returned by ``backend(name)``."""

    def __init__(self, name: str):
        self.name = _check_name(name)

    def __enter__(self) -> str:
        stack = getattr(_local, "stack", None)
        if stack is None:
            stack = _local.stack = []
        stack.append(self.name)
        return self.name

    def __exit__(self, *exc) -> None:
        _local.stack.pop()

    def __repr__(self) -> str:
        return f"backend({self.name!r})"


def backend(name: str | None = None):
    """The current backend, or a context manager that selects one.

    Parameters
    ----------
    name : {"numba", "python"}, optional
        Without it, return the backend in force in this thread. With it, return a context
        manager under which every kernel call of this thread uses that backend.

    Returns
    -------
    str or context manager

    Examples
    --------
    >>> import conmech
    >>> conmech.backend()
    'numba'
    >>> with conmech.backend("python"):
    ...     conmech.backend()
    'python'
    """
    if name is None:
        return _current()
    return _BackendScope(name)


def set_backend(name: str) -> None:
    """Set the process-wide default backend.

    Parameters
    ----------
    name : {"numba", "python"}
        The backend every thread uses outside a ``with backend(...)`` block.
    """
    _default[0] = _check_name(name)


class Kernel:
    """A numerical function with a compiled and a plain-Python form (see the module notes).

    Parameters
    ----------
    fn : callable
        The function, written in numba's subset of Python.
    cache : bool
        Cache the machine code on disk (numba's ``cache=True``).
    error_model : {"numpy", "python"}
        numba's division semantics; ``"numpy"`` (the default) gives inf/NaN instead of raising
        (the kernels check their pivots themselves) and lets loops vectorize.
    inline : {"never", "always"}
        numba's IR-level inlining into callers (for small helpers that take workspace tuples).
    fastmath : bool or sequence of str
        numba's ``fastmath`` flags; default ``("contract",)`` (fused multiply-add only: no
        reassociation, so results stay reproducible).
    nogil : bool
        Release the GIL while the compiled form runs (batch loops that
        :func:`conmech.linalg.split_batch` runs on several threads).

    Attributes
    ----------
    py_func : callable
        The Python function itself.
    """

    def __init__(self, fn: Callable, *, cache: bool = True, error_model: str = "numpy", fastmath=("contract",),
                 inline: str = "never", nogil: bool = False):
        self.py_func = fn
        self._options = {"cache": cache, "error_model": error_model,
                         "fastmath": set(fastmath) if isinstance(fastmath, (tuple, list, set, frozenset)) else fastmath,
                         "inline": inline}
        if nogil:
            self._options["nogil"] = True
        self._compiled = None
        self._lock = threading.Lock()
        self.__name__ = fn.__name__
        self.__qualname__ = fn.__qualname__
        self.__module__ = fn.__module__
        self.__doc__ = fn.__doc__
        self.__wrapped__ = fn

    def callees(self) -> dict[str, Kernel]:
        """The kernels this one calls by module-level name."""
        glb = self.py_func.__globals__
        return {name: glb[name] for name in self.py_func.__code__.co_names if isinstance(glb.get(name), Kernel)}

    @property
    def fingerprint(self) -> str:
        """A hash of this kernel's code and, recursively, of every kernel it calls: part of the
        on-disk cache key, so a change anywhere below a kernel recompiles it (numba alone keys
        its cache on the caller's own source file)."""
        fp = self.__dict__.get("_fingerprint")
        if fp is None:
            h = hashlib.sha1(marshal.dumps(self.py_func.__code__))
            h.update(repr(sorted(self._options.items(), key=str)).encode())
            for name, callee in sorted(self.callees().items()):
                h.update(name.encode() + callee.fingerprint.encode())
            fp = self.__dict__["_fingerprint"] = h.hexdigest()[:12]
        return fp

    @property
    def compiled(self):
        """The numba dispatcher (built on first use, callees rebound to their compiled forms)."""
        if self._compiled is None:
            with self._lock:
                if self._compiled is None:
                    import numba

                    fn = self.py_func
                    glb = dict(fn.__globals__)
                    for name, callee in self.callees().items():
                        glb[name] = callee.compiled
                    g = types.FunctionType(fn.__code__, glb, fn.__name__, fn.__defaults__, fn.__closure__)
                    g.__qualname__ = f"{fn.__qualname__}__{self.fingerprint}"
                    g.__module__, g.__doc__ = fn.__module__, fn.__doc__
                    self._compiled = numba.njit(**self._options)(g)
        return self._compiled

    def uses(self, names) -> bool:
        """Whether this kernel, or a kernel it calls, refers to one of the global ``names``."""
        code_names = set(self.py_func.__code__.co_names)
        if code_names & set(names):
            return True
        return any(c.uses(names) for c in self.callees().values())

    def specialize(self, **bindings: Kernel) -> Kernel:
        """This kernel with global names bound to other kernels — e.g. a generic integrator with
        a model's ``terms`` — recursively through every callee that uses them.

        The result is an ordinary kernel (its own fingerprint and on-disk cache entry); the
        placeholders it replaces are module-level kernels of the same names.
        """
        for name, val in bindings.items():
            if not isinstance(val, Kernel):
                raise TypeError(f"specialize({name}=...) needs a conmech kernel, got {type(val).__name__}")
        key = tuple(sorted((name, id(val)) for name, val in bindings.items()))
        cache = self.__dict__.setdefault("_specialized", {})
        if key in cache:
            return cache[key]
        g = _rebound(self.py_func, bindings, lambda callee: callee.specialize(**bindings))
        out = Kernel(g)
        out._options = dict(self._options)
        cache[key] = out
        return out

    def bind(self, **hooks: Callable) -> Callable:
        """This kernel's plain-Python form with global names bound to Python callables.

        The hooks replace the placeholders of :meth:`specialize` — but with ordinary Python
        functions (a system's numpy methods, a user's stabilization), so the result is a plain
        function, never compiled. Callees that use a hook are bound recursively; every other
        callee stays a :class:`Kernel` and still runs compiled under the ``"numba"`` backend.
        This is how a system without a compiled model runs the very source the compiled path
        runs (one RK4 tableau, one stabilization, one eq. 4), its own methods supplying the terms.

        Parameters
        ----------
        **hooks : callable
            Global names of this kernel (or of a kernel it calls) and the Python functions to
            call in their place, e.g. ``terms=``, ``hfun=``, ``stab_correct=``.

        Returns
        -------
        callable
            A plain function with this kernel's signature.
        """
        return _rebound(self.py_func, hooks, lambda callee: callee.bind(**hooks))

    def __call__(self, *args: Any):
        stack = getattr(_local, "stack", None)
        if (stack[-1] if stack else _default[0]) == "numba":
            return (self._compiled or self.compiled)(*args)
        return self.py_func(*args)

    def __repr__(self) -> str:
        return f"<conmech kernel {self.__module__}.{self.__qualname__}>"


def _rebound(fn: Callable, names: dict[str, Any], recurse: Callable[[Kernel], Any]) -> Callable:
    """``fn`` with the global ``names`` replaced, and every kernel it calls that uses one of them
    replaced by ``recurse(kernel)`` (what :meth:`Kernel.specialize` and :meth:`Kernel.bind` share)."""
    glb = dict(fn.__globals__)
    for name in fn.__code__.co_names:
        if name in names:
            glb[name] = names[name]
        elif isinstance(glb.get(name), Kernel) and glb[name].uses(names):
            glb[name] = recurse(glb[name])
    g = types.FunctionType(fn.__code__, glb, fn.__name__, fn.__defaults__, fn.__closure__)
    g.__qualname__, g.__module__, g.__doc__ = fn.__qualname__, fn.__module__, fn.__doc__
    return g


def kernel(fn: Callable | None = None, **options):
    """Decorator: make ``fn`` a :class:`Kernel` (``@kernel`` or ``@kernel(error_model="numpy")``)."""
    if fn is None:
        return lambda f: Kernel(f, **options)
    return Kernel(fn, **options)


def overridden_hook(obj, owner_attr: str, hooks) -> str | None:
    """Which of ``hooks`` a subclass overrides below the class that defines ``owner_attr`` (the
    attribute that offers a compiled form), or None.

    A class offers a compiled form of its Python methods (``compiled_settings``, ``packed``, a
    ``compiled`` flag); a user subclass that overrides one of those methods would silently lose
    its override on the compiled path, so callers take the Python path (or say why) instead.

    Parameters
    ----------
    obj : object
    owner_attr : str
        The attribute whose defining class owns the compiled form.
    hooks : iterable of str
        The methods the compiled form replaces.

    Returns
    -------
    str or None
        The first overridden hook, or None (also when no class defines ``owner_attr``).
    """
    mro = type(obj).__mro__
    owner = next((c for c in mro if owner_attr in c.__dict__), None)
    if owner is None:
        return None
    for hook in hooks:
        definer = next((c for c in mro if hook in c.__dict__), None)
        if definer is not None and definer is not owner and issubclass(definer, owner):
            return hook
    return None
