"""The one place that decides whether the control math is compiled.

The control laws are written once, as scalar functions that numba can compile. When numba is
installed (it is a runtime dependency) every function decorated with :func:`njit` is compiled to
machine code and cached on disk; without numba the same functions run as plain Python, so the
math stays importable and testable on any interpreter.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar

F = TypeVar("F", bound=Callable[..., Any])

try:  # pragma: no cover - depends on the environment
    import numba as _numba
except ImportError:  # pragma: no cover
    _numba = None

HAVE_NUMBA = _numba is not None


def njit(func: F) -> F:
    """Compile ``func`` with numba (nopython, cached) when available, else return it unchanged."""
    if _numba is None:  # pragma: no cover
        return func
    return _numba.njit(cache=True, nogil=True)(func)  # type: ignore[return-value]


def njit_parallel(func: F) -> F:
    """Like :func:`njit` but with ``parallel=True`` so ``prange`` loops use all cores."""
    if _numba is None:  # pragma: no cover
        return func
    return _numba.njit(cache=True, nogil=True, parallel=True)(func)  # type: ignore[return-value]


#: ``numba.prange`` when compiled (numba recognises the object itself), the built-in ``range`` otherwise.
prange = _numba.prange if _numba is not None else range
