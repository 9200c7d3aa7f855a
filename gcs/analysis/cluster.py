"""Run :func:`gcs.analysis.fleet.analyse_task` over many files on Dask: one task per file, on an embedded
``distributed.LocalCluster`` (``workers`` processes, one thread each, loopback only, no dashboard: the
scheduler's HTTP endpoint on a free loopback port) or on the cluster whose scheduler is at ``scheduler`` (its
workers must run this package and see the same paths).

A task that fails anyway (its worker died, the cluster lost it) becomes that file's error; the others go on.
Ctrl+C (KeyboardInterrupt) cancels every task not finished, ends the LocalCluster's worker processes at once (a
worker busy with a file would answer a graceful close only when its file is done; the cluster's scheduler is
ours, a remote cluster's workers are left running, their tasks cancelled) and raises KeyboardInterrupt again.
"""

from __future__ import annotations

import contextlib
import logging
import os
import signal
from collections.abc import Callable, Sequence
from contextlib import ExitStack
from typing import Any

from gcs.analysis.fleet import TaskResult, analyse_task

log = logging.getLogger(__name__)

#: How long to wait for a remote scheduler before giving up, s.
CONNECT_TIMEOUT_S = 10.0


class SchedulerError(RuntimeError):
    """The scheduler given by ``--scheduler`` cannot be reached (or is not a Dask scheduler)."""


def default_workers() -> int:
    """The machine's core count (at least 1)."""
    return max(1, os.cpu_count() or 1)


def _client(stack: ExitStack, workers: int | None, scheduler: str | None) -> Any:
    from distributed import Client, LocalCluster

    if scheduler is not None:
        try:
            return stack.enter_context(Client(scheduler, timeout=CONNECT_TIMEOUT_S))
        except (OSError, TimeoutError, ValueError, TypeError) as exc:
            why = " ".join(str(exc).split())[:200] or type(exc).__name__
            raise SchedulerError(f"--scheduler {scheduler}: cannot reach a Dask scheduler there ({why})") from exc
    cluster = stack.enter_context(LocalCluster(n_workers=workers or default_workers(), threads_per_worker=1,
                                               processes=True, host="127.0.0.1", dashboard_address=None,
                                               scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
                                               silence_logs=logging.ERROR))
    return stack.enter_context(Client(cluster))


def kill_local_workers(client: Any) -> None:
    """End the LocalCluster's worker processes at once (SIGKILL; after Ctrl+C their tasks are cancelled)."""
    cluster = getattr(client, "cluster", None)
    for nanny in getattr(cluster, "workers", {}).values():
        pid = getattr(getattr(nanny, "process", None), "pid", None)
        if pid is not None:
            with contextlib.suppress(OSError):
                os.kill(pid, signal.SIGKILL)


def run_tasks(paths: Sequence[str], *, workers: int | None = None, scheduler: str | None = None,
              objective: Sequence[float] | None = None, window: Sequence[float] | None = None,
              plot_dir: str | None = None, plot_prefixes: Sequence[str] | None = None,
              progress: Callable[[int, int], None] | None = None) -> list[TaskResult]:
    """One :class:`TaskResult` per path, in the order given; ``progress(done, total)`` after each file.
    Raises :class:`SchedulerError`, and KeyboardInterrupt after cancelling (module docstring)."""
    from distributed import as_completed

    if not paths:
        return []
    prefixes = list(plot_prefixes) if plot_prefixes is not None else [None] * len(paths)
    results: list[TaskResult | None] = [None] * len(paths)
    client: Any = None
    futures: list[Any] = []
    previous: Any = None
    try:
        with ExitStack() as stack:
            try:
                client = _client(stack, workers, scheduler)
                futures = [client.submit(analyse_task, p, objective, window, plot_dir, pre, pure=False)
                           for p, pre in zip(paths, prefixes, strict=True)]
                index = {f.key: k for k, f in enumerate(futures)}
                for done, fut in enumerate(as_completed(futures), start=1):
                    k = index[fut.key]
                    results[k] = _result(fut, paths[k])
                    fut.release()
                    if progress is not None:
                        progress(done, len(paths))
            except KeyboardInterrupt:
                with contextlib.suppress(ValueError):  # not the main thread: no handler to change
                    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)  # a second Ctrl+C: no half clean-up
                _cancel(client, futures, local=scheduler is None)
                raise
    finally:
        if previous is not None:
            signal.signal(signal.SIGINT, previous)
    return [r for r in results if r is not None]


def _cancel(client: Any, futures: list[Any], *, local: bool) -> None:
    """After Ctrl+C: cancel what is not finished and, on our LocalCluster, end the workers."""
    if client is None:
        return
    log.info("interrupted: cancelling %d tasks", sum(not f.done() for f in futures))
    with contextlib.suppress(Exception):
        client.cancel(futures, force=True)
    if local:
        kill_local_workers(client)


def _result(fut: Any, path: str) -> TaskResult:
    if fut.status == "finished":
        return fut.result()  # type: ignore[no-any-return]
    exc = fut.exception()
    log.debug("task for %s failed", path, exc_info=exc)
    return TaskResult(path=path, report=None, error=f"{path}: the Dask task failed ({type(exc).__name__}: "
                                                    f"{' '.join(str(exc).split())[:200]})")
