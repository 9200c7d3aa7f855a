"""The one place that decides whether the control math is compiled, and when.

The control laws and the plant are written once, as small scalar functions that numba can compile.
When numba is installed (it is a runtime dependency) every function decorated with :func:`njit` is
compiled to machine code and cached on disk. Small helpers that take arrays use :func:`njit_inline`:
they are inlined into their callers at numba-IR level, because a real call passes each array with a
reference-count increment and decrement (atomic operations) that cost more than the helper's own
arithmetic. IR inlining costs compile time, so the large functions (the laws, the step functions)
stay ordinary calls. Without numba the same functions run as plain Python, so the math stays
importable and testable on any interpreter.

Where the cache cannot be written (a read-only install: no writable ``__pycache__``, no cache
directory) numba refuses ``cache=True`` at decoration time; the functions are then compiled uncached
(every run compiles again) after ONE warning.

A real-time caller (the vehicle) must never wait for a compilation: :func:`background` wraps a
compiled entry point so that, until its machine code is ready, every call runs the plain-Python
version of the same function (:func:`pure_python`, the whole call tree in Python) while one worker
thread compiles (or loads from the cache) in the background; the switch is seamless because both give
the same numbers.
"""

from __future__ import annotations

import atexit
import logging
import os
import queue
import subprocess
import threading
import time
import types
from collections.abc import Callable
from typing import Any, TypeVar

import numpy as np

F = TypeVar("F", bound=Callable[..., Any])
log = logging.getLogger(__name__)

try:  # pragma: no cover - depends on the environment
    import numba as _numba
    from numba.core.dispatcher import Dispatcher as _Dispatcher
except ImportError:  # pragma: no cover
    _numba = None  # type: ignore[assignment]  # numba is optional: the kernels then run as plain Python
    _Dispatcher = None  # type: ignore[assignment,misc]

HAVE_NUMBA = _numba is not None


def num_threads() -> int:
    """The threads the parallel kernels use now (``numba.get_num_threads()``; 1 without numba): what a caller
    set with ``numba.set_num_threads`` or ``NUMBA_NUM_THREADS``, e.g. one per Dask worker."""
    return int(_numba.get_num_threads()) if _numba is not None else 1

# error_model="numpy": float division by zero gives inf/nan instead of raising, as numpy does; the
# callers guard every division that matters (U1 floor, cos φ cos θ floor).
_OPTIONS: dict[str, Any] = {"cache": True, "nogil": True, "error_model": "numpy"}
_uncached_warned = False
PRECOMPILE_TIMEOUT_S = 900.0


def _compile(func: F, **extra: Any) -> F:
    """``numba.njit`` with our options; uncached (one warning per process) where no cache can be written."""
    global _uncached_warned
    assert _numba is not None
    opts = {**_OPTIONS, **extra}
    if opts["cache"]:
        try:
            return _numba.njit(**opts)(func)  # type: ignore[no-any-return]
        except RuntimeError as exc:  # "cannot cache function 'sgn': no locator available for file ..."
            if "cannot cache" not in str(exc):
                raise
            if not _uncached_warned:
                _uncached_warned = True
                log.warning("numba cannot write its cache here (%s); compiling uncached: every run compiles "
                            "again (set NUMBA_CACHE_DIR to a writable directory to cache)", exc)
    opts["cache"] = False
    return _numba.njit(**opts)(func)  # type: ignore[no-any-return]


def njit(func: F) -> F:
    """Compile ``func`` with numba (nopython, cached) when available, else return it unchanged."""
    if _numba is None:  # pragma: no cover
        return func
    return _compile(func)


def njit_inline(func: F) -> F:
    """Like :func:`njit`, and inlined into compiled callers at numba-IR level (small array helpers)."""
    if _numba is None:  # pragma: no cover
        return func
    return _compile(func, inline="always")


def njit_parallel(func: F) -> F:
    """Like :func:`njit` but a parallel entry point (``prange`` loops use all cores), not inlined."""
    if _numba is None:  # pragma: no cover
        return func
    return _compile(func, parallel=True)


#: ``numba.prange`` when compiled (numba recognises the object itself), the built-in ``range`` otherwise.
prange = _numba.prange if _numba is not None else range


# ---------------------------------------------------------------------- plain Python, compiled later
_PURE: dict[int, Callable[..., Any]] = {}


def _is_dispatcher(obj: object) -> bool:
    return _Dispatcher is not None and isinstance(obj, _Dispatcher)


def _global_names(code: types.CodeType) -> set[str]:
    names = set(code.co_names)
    for const in code.co_consts:
        if isinstance(const, types.CodeType):
            names |= _global_names(const)
    return names


def pure_python(func: Callable[..., Any]) -> Callable[..., Any]:
    """The plain-Python version of a numba function *and of every numba function it calls*.

    A dispatcher's ``py_func`` alone would call its compiled callees, and calling one from Python compiles
    it; here the function is rebuilt over a copy of its module's globals in which every dispatcher is
    replaced by its own plain-Python version (recursively). Module globals of numba code are compile-time
    constants to numba, so the snapshot has the same meaning.
    """
    if not _is_dispatcher(func):
        return func
    key = id(func)
    if key in _PURE:
        return _PURE[key]
    py = func.py_func  # type: ignore[attr-defined]
    g = dict(py.__globals__)
    new = types.FunctionType(py.__code__, g, py.__name__, py.__defaults__, py.__closure__)
    new.__kwdefaults__ = py.__kwdefaults__
    new.__doc__, new.__qualname__ = py.__doc__, py.__qualname__
    _PURE[key] = new  # before the recursion: a function may reach itself
    for name in _global_names(py.__code__):
        if _is_dispatcher(g.get(name)):
            g[name] = pure_python(g[name])
    return new


def _copy_arg(a: Any) -> Any:
    if isinstance(a, np.ndarray):
        return a.copy()
    if isinstance(a, tuple):
        return tuple(_copy_arg(x) for x in a)
    return a


def _restore(a: Any, saved: Any) -> None:
    if isinstance(a, np.ndarray):
        np.copyto(a, saved)
    elif isinstance(a, tuple):
        for x, s in zip(a, saved, strict=True):
            _restore(x, s)


class Background:
    """A compiled entry point that never makes its caller wait for numba.

    The first call queues a compilation (a call of the dispatcher on copies of the arguments, so numba
    compiles for exactly these types, or loads them from its cache) on the one worker thread, and every call
    until it is done runs :func:`pure_python`. Without numba, or once compiled, calls go straight through.
    """

    def __init__(self, func: Callable[..., Any]) -> None:
        self.func = func
        self.__name__ = getattr(func, "__name__", "kernel")
        self.__doc__ = func.__doc__
        self.ready = not _is_dispatcher(func)
        self.failed = False
        self.compile_s: float | None = None
        self._queued = False
        self._py_error_logged = False
        self._py = pure_python(func)

    def __call__(self, *args: Any) -> Any:
        if self.ready:
            return self.func(*args)
        snapshot = tuple(_copy_arg(a) for a in args)  # the in-place arguments, to undo a failed Python call
        if not self._queued and _cache_warm(self.func):
            # A warm cache only needs loading (tens of ms): do it now rather than fly the plain-Python path
            # (3-5x slower per tick) for the second or so the worker would take to get to it.
            self._queued = True
            self._compile_now(snapshot)
            if self.ready:
                return self.func(*args)
        if not self._queued:
            self._queued = True
            _WORKER.submit(self, snapshot)
            snapshot = tuple(_copy_arg(a) for a in args)
        try:
            return self._py(*args)
        except (ArithmeticError, ValueError) as exc:
            # Python raises where numba's numpy error model gives inf/nan (math.floor(nan), x / 0.0): undo what
            # the Python call changed and run the compiled code, which may mean waiting for it this once.
            if not self._py_error_logged:
                self._py_error_logged = True
                log.warning("plain-Python %s raised %s: %s; running the compiled code instead (compiling it now "
                            "if needed)", self.__name__, type(exc).__name__, exc)
            for a, saved in zip(args, snapshot, strict=True):
                _restore(a, saved)
            return self.func(*args)

    def _compile_now(self, args: tuple[Any, ...]) -> None:
        t0 = time.perf_counter()
        try:
            self.func(*args)
        except Exception:  # a kernel numba cannot compile: keep flying the Python path, say so
            self.failed = True
            log.exception("numba could not compile %s; it keeps running as plain Python", self.__name__)
            return
        self.compile_s = time.perf_counter() - t0
        self.ready = True
        log.info("%s ready (compiled, or loaded from the cache) in %.2f s; the compiled code runs from now on",
                 self.__name__, self.compile_s)


def _cache_warm(func: Callable[..., Any]) -> bool:
    """True when numba's on-disk cache holds a current entry for ``func`` (its index matches the source file's
    stamp); False when it does not, or cannot tell (numba's private cache API changed)."""
    try:
        return bool(func._cache._cache_file._load_index())  # type: ignore[attr-defined]
    except Exception:  # noqa: BLE001
        return False


def needs_compiling(func: Callable[..., Any]) -> bool:
    """True when ``func`` is a cached numba function whose on-disk cache holds nothing yet (a cold cache: the
    first call compiles, tens of seconds for a kernel); False without numba, when the cache is warm, or when
    ``func`` is compiled uncached (nothing a first call could share with other processes)."""
    if not _is_dispatcher(func) or type(getattr(func, "_cache", None)).__name__ == "NullCache":
        return False
    return not _cache_warm(func)


def _stop_child(proc: subprocess.Popen[str]) -> None:
    if proc.poll() is None:
        proc.kill()
        proc.wait(timeout=5.0)


#: Set when this process exits (atexit): a compiling child ended then was ended by us, not a failure, and
#: nothing more is compiled.
_exiting = threading.Event()


def _at_exit(proc: subprocess.Popen[str] | None = None) -> None:
    _exiting.set()  # before the kill: the worker thread reads the child's exit code as soon as it is gone
    if proc is not None:
        _stop_child(proc)


class _Worker:
    """One daemon thread that compiles queued kernels in order (numba compiles one at a time anyway)."""

    def __init__(self) -> None:
        self._q: queue.Queue[tuple[Background, tuple[Any, ...]]] = queue.Queue()
        self._thread: threading.Thread | None = None
        self._lock = threading.Lock()
        self.pending = 0
        self.precompile_argv: list[str] | None = None
        self._precompiled = False
        self.go = threading.Event()  # cleared by hold(): queue, but compile nothing yet
        self.go.set()

    def _precompile(self, argv: list[str]) -> None:
        """Compile into the on-disk cache in a child process (its own GIL: the caller's Python thread is not
        slowed by numba's pure-Python compiler passes); the calls that follow then only load the cache."""
        t0 = time.perf_counter()
        try:
            proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        except OSError as exc:
            log.warning("compiling in a child process failed (%s); compiling in this process", exc)
            return
        atexit.register(_at_exit, proc)  # the child also exits by itself when its parent is gone
        try:
            _, err = proc.communicate(timeout=PRECOMPILE_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            _stop_child(proc)
            log.warning("compiling in a child process took over %.0f s; compiling in this process",
                        PRECOMPILE_TIMEOUT_S)
            return
        if _exiting.is_set():  # this process is exiting and ended the child: expected, and nothing to compile
            log.debug("compiling child process ended at exit (exit %d)", proc.returncode)
            return
        if proc.returncode != 0:
            log.warning("compiling in a child process failed (exit %d): %s; compiling in this process",
                        proc.returncode, (err.strip().splitlines() or ["no output"])[-1])
            return
        log.info("flight code compiled into the cache by a child process in %.1f s", time.perf_counter() - t0)

    def submit(self, kernel: Background, args: tuple[Any, ...]) -> None:
        with self._lock:
            self.pending += 1
            if self._thread is None:
                log.info("%s and the rest of the flight code run as plain Python until numba has compiled them "
                         "(or loaded them from its cache) in the background", kernel.__name__)
                self._thread = threading.Thread(target=self._run, name="numba-compile", daemon=True)
                atexit.register(_at_exit)  # no compilation starts while the interpreter shuts down
                self._thread.start()
        self._q.put((kernel, args))

    def _run(self) -> None:
        while True:
            kernel, args = self._q.get()
            self.go.wait()
            if self.precompile_argv is not None and not self._precompiled and not _cache_warm(kernel.func):
                self._precompiled = True  # once: it compiles every kernel of the vehicle
                if not _uncached_warned:  # no cache: the child's work could not be shared
                    self._precompile(self.precompile_argv)
            try:
                if not _exiting.is_set():  # at exit: nothing runs the compiled code any more
                    kernel._compile_now(args)
            finally:
                with self._lock:
                    self.pending -= 1
                self._q.task_done()


_WORKER = _Worker()


_BACKGROUND: dict[int, Background] = {}


def background(func: F) -> F:
    """``func`` wrapped in :class:`Background`, one wrapper per function (typed as ``func`` for its callers)."""
    if id(func) not in _BACKGROUND:
        _BACKGROUND[id(func)] = Background(func)
    return _BACKGROUND[id(func)]  # type: ignore[return-value]


def compile_in_child(argv: list[str]) -> None:
    """Before the first background compilation, run ``argv`` (a process that compiles the same kernels for the
    same types into numba's cache) and wait for it; skipped when the cache is not writable. Call before the
    first :class:`Background` call."""
    _WORKER.precompile_argv = list(argv)


def hold() -> None:
    """Queue compilations but start none until :func:`release` (a start-up that must send its first frame before
    anything else takes the CPU)."""
    _WORKER.go.clear()


def release() -> None:
    """Let the queued compilations run (see :func:`hold`)."""
    _WORKER.go.set()


def exit_with_parent() -> None:
    """In a compiling child: exit at once when the parent process is gone (checked every 0.5 s)."""
    parent = os.getppid()

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, name="parent-watch", daemon=True).start()


def compiling() -> int:
    """How many queued compilations are not finished yet."""
    return _WORKER.pending


def wait_compiled(timeout_s: float) -> bool:
    """Block until every queued compilation is done (True) or ``timeout_s`` passes (False)."""
    deadline = time.monotonic() + timeout_s
    while _WORKER.pending:
        if time.monotonic() >= deadline:
            return False
        time.sleep(0.01)
    return True
