"""Numba, when it is installed: :func:`compiled` compiles a function in nopython mode.

Each function is compiled for the one signature it is given, when its module is imported
(so import such a module lazily, where it is first needed: compiling costs seconds, loading
from the cache a fraction of one).  Compiled code is cached on disk (``cache=True``:
``__pycache__`` beside the source, else Numba's user-wide cache directory); where no cache
location is writable (a read-only install), or writing it fails, it is compiled in memory
instead.  No fast-math: the compiled arithmetic is the IEEE arithmetic of the Python code it
replaces, operation by operation.  :func:`inlined` marks small helpers that Numba inlines
into their callers (they cost no compilation of their own).  :data:`AVAILABLE` says whether
Numba can be imported (without importing it).
"""

from __future__ import annotations

from collections.abc import Callable
from importlib.util import find_spec
from typing import Any, TypeVar, cast

F = TypeVar("F", bound=Callable[..., Any])

AVAILABLE = find_spec("numba") is not None


def compiled(signature: str) -> Callable[[F], F]:
    """Compile the decorated function for ``signature`` (Numba's notation), nopython, GIL
    released, cached when a cache directory is writable."""
    import numba

    def decorate(fn: F) -> F:
        try:
            return cast(F, numba.njit(signature, cache=True, nogil=True)(fn))
        except (RuntimeError, OSError):  # no writable cache directory; a failed cache write
            return cast(F, numba.njit(signature, nogil=True)(fn))

    return decorate


def inlined(fn: F) -> F:
    """A small helper of compiled functions, inlined into each caller by Numba (it is not
    compiled on its own, nor callable from Python once compiled callers use it)."""
    import numba

    return cast(F, numba.njit(inline="always")(fn))
