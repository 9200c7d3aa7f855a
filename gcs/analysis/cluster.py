"""Run :func:`gcs.analysis.fleet.analyse_task` over many files on Dask: one task per file, on an embedded
``distributed.LocalCluster`` (``workers`` processes, one thread each, loopback only, no dashboard: the
scheduler's HTTP endpoint on a free loopback port) or on the cluster whose scheduler is at ``scheduler`` (its
workers must run this package and see the same paths).

A task that fails anyway (its worker died, the cluster lost it) becomes that file's error; the others go on.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Sequence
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


def run_tasks(paths: Sequence[str], *, workers: int | None = None, scheduler: str | None = None,
              objective: Sequence[float] | None = None, window: Sequence[float] | None = None,
              plot_dir: str | None = None, plot_prefixes: Sequence[str] | None = None) -> list[TaskResult]:
    """One :class:`TaskResult` per path, in the order given. Raises :class:`SchedulerError`."""
    from distributed import as_completed

    if not paths:
        return []
    prefixes = list(plot_prefixes) if plot_prefixes is not None else [None] * len(paths)
    results: list[TaskResult | None] = [None] * len(paths)
    with ExitStack() as stack:
        client = _client(stack, workers, scheduler)
        futures = [client.submit(analyse_task, p, objective, window, plot_dir, pre, pure=False)
                   for k, (p, pre) in enumerate(zip(paths, prefixes, strict=True))]
        index = {f.key: k for k, f in enumerate(futures)}
        for fut in as_completed(futures):
            k = index[fut.key]
            if fut.status == "finished":
                results[k] = fut.result()
            else:
                exc = fut.exception()
                log.debug("task for %s failed", paths[k], exc_info=exc)
                results[k] = TaskResult(path=paths[k], report=None,
                                        error=f"{paths[k]}: the Dask task failed ({type(exc).__name__}: "
                                              f"{' '.join(str(exc).split())[:200]})")
            fut.release()
    return [r for r in results if r is not None]
