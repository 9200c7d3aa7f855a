"""The one place that decides whether the control math is compiled.

The control laws and the plant are written once, as small scalar functions that numba can compile.
When numba is installed (it is a runtime dependency) every function decorated with :func:`njit` is
compiled to machine code and cached on disk. Small helpers that take arrays use :func:`njit_inline`:
they are inlined into their callers at numba-IR level, because a real call passes each array with a
reference-count increment and decrement (atomic operations) that cost more than the helper's own
arithmetic. IR inlining costs compile time, so the large functions (the laws, the step functions)
stay ordinary calls. Without numba the same functions run as plain Python, so the math stays
importable and testable on any interpreter.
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

# error_model="numpy": float division by zero gives inf/nan instead of raising, as numpy does; the
# callers guard every division that matters (U1 floor, cos φ cos θ floor).
_OPTIONS: dict[str, Any] = {"cache": True, "nogil": True, "error_model": "numpy"}


def njit(func: F) -> F:
    """Compile ``func`` with numba (nopython, cached) when available, else return it unchanged."""
    if _numba is None:  # pragma: no cover
        return func
    return _numba.njit(**_OPTIONS)(func)  # type: ignore[return-value]


def njit_inline(func: F) -> F:
    """Like :func:`njit`, and inlined into compiled callers at numba-IR level (small array helpers)."""
    if _numba is None:  # pragma: no cover
        return func
    return _numba.njit(inline="always", **_OPTIONS)(func)  # type: ignore[return-value]


def njit_parallel(func: F) -> F:
    """Like :func:`njit` but a parallel entry point (``prange`` loops use all cores), not inlined."""
    if _numba is None:  # pragma: no cover
        return func
    return _numba.njit(parallel=True, **_OPTIONS)(func)  # type: ignore[return-value]


#: ``numba.prange`` when compiled (numba recognises the object itself), the built-in ``range`` otherwise.
prange = _numba.prange if _numba is not None else range
