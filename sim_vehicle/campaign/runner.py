"""Fly a campaign: chunks of runs as Dask tasks (or in this process), each returning one row per run.

A task flies one chunk: runs of one law and one parameter combination, many seeds. exp1 goes through the
compiled batch kernel (``simulate_batch``, all the chunk's vehicles stepped at once; its draws and its steps
are a single run's, bit for bit); sim2 is a continuous-time scenario and square's metrics need the attitude,
so those fly the single runner (``simulate``), as ``reproduce`` does. The metrics are ``reproduce``'s own
functions, so a row holds the numbers ``sim-vehicle reproduce --json`` writes for the same law and seed.

``run_campaign(spec, client)`` is the function other commands (``sim-vehicle tune``) call.
"""

from __future__ import annotations

import logging
import math
import sys
from collections.abc import Callable
from dataclasses import dataclass
from itertools import groupby, zip_longest
from typing import Any

import numpy as np

from controllers._jit import needs_compiling
from controllers.params import ControlParams
from sim_vehicle.campaign.spec import CampaignSpec, Run
from sim_vehicle.paper.reproduce import exp1_metrics, sim2_metrics
from sim_vehicle.paper.scenarios import Scenario
from sim_vehicle.paper.simulate import BatchResult, Trajectory, simulate, simulate_batch
from sim_vehicle.physics import kernel

log = logging.getLogger(__name__)

Row = dict[str, Any]
Progress = Callable[[int, int], None]  # (runs done, runs total)

#: Most runs in one task: big enough that the batch kernel steps many vehicles at once, small enough that
#: the progress bar moves and Ctrl+C loses little.
MAX_CHUNK_RUNS = 64
#: Tasks per worker aimed at, so that the workers stay busy to the end.
TASKS_PER_WORKER = 3


@dataclass(frozen=True)
class CampaignResult:
    """The rows of the runs that finished (in run-list order), how many runs there were, and whether the
    campaign was interrupted (Ctrl+C) before all finished."""

    rows: list[Row]
    total: int
    interrupted: bool = False


def _partial_trajectory(batch: BatchResult, i: int) -> Trajectory:
    """Vehicle ``i`` of a batch as a Trajectory: positions and inputs; what the batch does not keep is NaN."""
    n = batch.t_s.size
    x = np.full((n, 12), np.nan)
    x[:, :3] = batch.pos_enu_m[i]
    empty = np.full((n, 0), np.nan)
    return Trajectory(t_s=batch.t_s, x=x, u=batch.u[i], u_act=empty, w=empty, sigma=empty, e=empty,
                      e_dot=empty, L=empty, att_d_rad=empty, wind_m_s=empty)


def _exp1(sc: Scenario, p: ControlParams, seeds: list[int], duration_s: float | None) -> list[Row]:
    batch = simulate_batch(sc, p, seeds, duration_s=duration_s)
    rows = []
    for i in range(len(seeds)):
        m = exp1_metrics(sc, _partial_trajectory(batch, i), p)
        rows.append(dict(m["hover"]) | {"u_on_limit_fraction": m["u_on_limit_fraction"]})
    return rows


def _tracking(sc: Scenario, p: ControlParams, seeds: list[int], duration_s: float | None) -> list[Row]:
    rows = []
    for s in seeds:
        m = sim2_metrics(sc, simulate(sc, p, seed=s, duration_s=duration_s))
        # the 3-D RMS of the position error, from reproduce's per-axis RMS (the same figure as exp1's)
        m["rms_3d_m"] = math.sqrt(sum(v * v for v in m["rms_m"]))
        rows.append(m)
    return rows


#: Scenario -> how one chunk of it is flown and scored.
FLY: dict[str, Callable[[Scenario, ControlParams, list[int], float | None], list[Row]]] = {
    "exp1": _exp1, "sim2": _tracking, "square": _tracking,
}
#: The metric the paired comparison ranks by (lower is better), per scenario.
PRIMARY_METRIC = "rms_3d_m"


#: Scenario -> the compiled kernel its runs spend their time in (what a cold cache compiles at the first task).
KERNEL: dict[str, Callable[..., Any]] = {"exp1": kernel.run_batch, "sim2": kernel.run, "square": kernel.run}
COMPILE_NOTICE = "compiling the flight kernels once (about 60 s on a cold cache; `make compile` does it ahead)"
#: Simulated seconds of the run that compiles the kernels (its types are a campaign run's, its length is not).
COMPILE_RUN_S = 0.05


def kernels_cold(scenario: str) -> bool:
    """True when numba's cache (of this process's machine and ``NUMBA_CACHE_DIR``) lacks ``scenario``'s kernel."""
    return needs_compiling(KERNEL[scenario])


def compile_kernels(spec: CampaignSpec, params: ControlParams) -> None:
    """Compile ``spec``'s kernel into numba's cache (or load it), by one short run of the types a task uses."""
    sc = spec.scenario_obj()
    if spec.scenario == "exp1":
        simulate_batch(sc, params, [0], duration_s=COMPILE_RUN_S)
    else:
        simulate(sc, params, seed=0, duration_s=COMPILE_RUN_S)


def _compile_once(spec: CampaignSpec, params: ControlParams, client: Any) -> None:
    """On a cold cache: say so on stderr and compile the kernel once (in this process, or in one worker of
    ``client``), so that the tasks load it from the disk cache instead of every worker compiling it at once."""
    if client is None:
        if kernels_cold(spec.scenario):
            print(COMPILE_NOTICE, file=sys.stderr, flush=True)
            compile_kernels(spec, params)
        return
    fut = client.submit(kernels_cold, spec.scenario, pure=False)
    try:
        if fut.result():
            print(COMPILE_NOTICE, file=sys.stderr, flush=True)
            fut = client.submit(compile_kernels, spec, params, pure=False)
            fut.result()
    except KeyboardInterrupt:
        client.cancel([fut], force=True)
        raise


def _set_numba_threads(n: int | None) -> None:
    if n is None:
        return
    try:
        import numba
    except ImportError:  # the plain-Python fallback has no threads
        return
    numba.set_num_threads(max(1, min(n, int(numba.config.NUMBA_NUM_THREADS))))  # type: ignore[attr-defined]


def run_chunk(spec: CampaignSpec, runs: list[Run], params: ControlParams | None = None,
              numba_threads: int | None = None) -> list[Row]:
    """Fly ``runs`` and return one row per run, in order. ``params``: the gains of the chunk's runs when they
    are all of one law and parameter combination, resolved by the caller (a preset file is read where the
    campaign starts, not on a remote worker); None: resolved here from the spec."""
    _set_numba_threads(numba_threads)
    sc = spec.scenario_obj()
    rows: list[Row] = []
    groups = [(key, list(g)) for key, g in groupby(runs, key=lambda r: (r.law, r.values))]
    if params is not None and len(groups) != 1:
        raise ValueError("params are given for a chunk of one law and parameter combination only")
    for (law, values), group in groups:
        seeds = [r.seed for r in group]
        p = params if params is not None else spec.control_params(law, values)
        for seed, metrics in zip(seeds, FLY[spec.scenario](sc, p, seeds, spec.duration_s), strict=True):
            rows.append({"law": law, "seed": seed, "preset": spec.preset_name, "scenario": spec.scenario}
                        | dict(zip(spec.param_names, values, strict=True)) | metrics)
    return rows


def chunks(runs: list[Run], n_workers: int) -> list[list[Run]]:
    """Split the run list into tasks of consecutive runs of one law and parameter combination, in the order
    they are flown: the first seeds of every law and combination, then the next (round robin), so that a
    campaign stopped early (Ctrl+C) holds the same seeds of every law and its paired differences exist."""
    size = max(1, min(MAX_CHUNK_RUNS, math.ceil(len(runs) / max(1, TASKS_PER_WORKER * n_workers))))
    per_group: list[list[list[Run]]] = []
    for _, group in groupby(runs, key=lambda r: (r.law, r.values)):
        g = list(group)
        per_group.append([g[i : i + size] for i in range(0, len(g), size)])
    return [task for tasks in zip_longest(*per_group) for task in tasks if task is not None]


def _order(spec: CampaignSpec, rows: list[Row]) -> list[Row]:
    rank = {(r.law, r.values, r.seed): i for i, r in enumerate(spec.runs())}
    return sorted(rows, key=lambda row: rank[(row["law"], tuple(row[n] for n in spec.param_names), row["seed"])])


def run_campaign(spec: CampaignSpec, client: Any = None, *, progress: Progress | None = None,
                 numba_threads: int | None = None) -> CampaignResult:
    """Fly every run of ``spec``: on the Dask ``client`` (a ``distributed.Client``), or in this process when
    it is None. Ctrl+C (KeyboardInterrupt) cancels what has not finished and returns what has, with
    ``interrupted=True``. ``numba_threads``: the compiled batch kernel's threads in each task (None: leave)."""
    spec.validate()
    runs = spec.runs()
    n_workers = 1 if client is None else max(1, len(client.scheduler_info().get("workers", {})))
    tasks = chunks(runs, n_workers)
    gains = {(law, values): spec.control_params(law, values) for law in spec.laws for values in spec.param_grid()}
    rows: list[Row] = []
    report = progress or (lambda done, total: None)
    try:
        _compile_once(spec, next(iter(gains.values())), client)
    except KeyboardInterrupt:
        return CampaignResult([], len(runs), interrupted=True)
    report(0, len(runs))
    if client is None:
        try:
            for task in tasks:
                rows.extend(run_chunk(spec, task, gains[(task[0].law, task[0].values)], numba_threads))
                report(len(rows), len(runs))
        except KeyboardInterrupt:
            return CampaignResult(_order(spec, rows), len(runs), interrupted=True)
        return CampaignResult(_order(spec, rows), len(runs))
    from distributed import as_completed

    futures = [client.submit(run_chunk, spec, task, gains[(task[0].law, task[0].values)], numba_threads,
                             pure=False) for task in tasks]
    try:
        for fut in as_completed(futures):
            rows.extend(fut.result())
            report(len(rows), len(runs))
    except KeyboardInterrupt:
        log.info("interrupted: cancelling %d tasks", sum(not f.done() for f in futures))
        client.cancel(futures, force=True)
        return CampaignResult(_order(spec, rows), len(runs), interrupted=True)
    return CampaignResult(_order(spec, rows), len(runs))
