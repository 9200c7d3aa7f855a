"""``sim-vehicle campaign``: many realizations of a scenario per law on Dask (argv is parsed by
``sim_vehicle.cli``)."""

from __future__ import annotations

import argparse
import contextlib
import logging
import math
import os
import signal
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any, TextIO

from sim_vehicle.campaign.spec import CampaignError

log = logging.getLogger(__name__)

#: How long connecting to ``--scheduler`` may take before the campaign gives up (exit 2).
CONNECT_TIMEOUT_S = 5.0
EXIT_INTERRUPTED = 130
#: How long the LocalCluster may take to close gracefully before its worker processes are ended.
CLOSE_TIMEOUT_S = 3.0
#: From this many finished runs, an interrupted campaign says that its report's bootstrap takes a while.
SLOW_REPORT_RUNS = 2000
#: Dask's per-worker statistical profiler, switched off in our workers (config key and environment variable).
PROFILE_KEY = "distributed.worker.profile.enabled"
PROFILE_ENV = "DASK_DISTRIBUTED__WORKER__PROFILE__ENABLED"


def _seed_range(text: str) -> tuple[int, int]:
    try:
        a, b = (int(v) for v in text.split(":"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"seeds must be A:B (integers, half-open A <= seed < B), got {text!r}") \
            from None
    if not 0 <= a < b:
        raise argparse.ArgumentTypeError(f"empty seed range {text}: need 0 <= A < B (half-open A <= seed < B)")
    return a, b


def _gust(text: str) -> tuple[float, float]:
    try:
        lo, hi = (float(v) for v in text.split(":"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"gust must be MIN:MAX in m/s, got {text!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 <= lo <= hi):
        raise argparse.ArgumentTypeError(f"gust must be MIN:MAX with 0 <= MIN <= MAX m/s, got {text}")
    return lo, hi


def _param(text: str) -> tuple[str, tuple[float, ...]]:
    name, sep, rest = text.partition("=")
    try:
        values = tuple(float(v) for v in rest.split(","))
    except ValueError:
        values = ()
    if not sep or not name.strip() or not values or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"param must be NAME=V1,V2,... (numbers), got {text!r}")
    return name.strip(), values


def _workers(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        v = -1
    if v < 0:
        raise argparse.ArgumentTypeError(f"workers must be an integer >= 0 (0 = in this process), got {text!r}")
    return v


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add the ``campaign`` subcommand to the subparsers ``sub``; it runs :func:`run`."""
    from sim_vehicle.campaign.spec import AIRFRAME_NAMES, CAMPAIGN_SCENARIOS
    from sim_vehicle.cli import _duration, _laws
    from sim_vehicle.presets import preset_arg

    p = sub.add_parser("campaign", help="many seeds per law on Dask: parquet of runs, CIs, paired differences",
                       description="Fly SCENARIO for every law x seed x parameter value (the compiled batch "
                       "kernel, no MAVLink), on a Dask LocalCluster or --scheduler; write DIR/runs.parquet and "
                       "DIR/report.json (bootstrap 95 % CIs, paired differences over common seeds).")
    p.add_argument("scenario", choices=CAMPAIGN_SCENARIOS)
    p.add_argument("--laws", type=_laws, required=True, help="comma list of laws (csmc, tsta, astrl, pid) or all")
    p.add_argument("--seeds", type=_seed_range, required=True, metavar="A:B", help="seeds A <= seed < B")
    p.add_argument("--preset", type=preset_arg, default=None, metavar="NAME|FILE",
                   help="gain set: a preset name or a preset file (default: the scenario's, as reproduce)")
    p.add_argument("--airframe", choices=AIRFRAME_NAMES, default="mambo", help="plant (default mambo)")
    p.add_argument("--duration", type=_duration, default=None, metavar="S", help="run length (default: scenario's)")
    p.add_argument("--gust", type=_gust, default=None, metavar="MIN:MAX", help="gust speed range, m/s (exp1)")
    p.add_argument("--param", type=_param, action="append", default=[], metavar="NAME=V1,V2,...",
                   help="sweep a gain (alpha, k1 = all six, k1[2] = one entry); repeatable: every combination")
    p.add_argument("--scheduler", default=None, metavar="ADDR", help="Dask scheduler, e.g. tcp://host:8786 "
                   "(default: a LocalCluster on this machine)")
    p.add_argument("--workers", type=_workers, default=os.cpu_count() or 1, metavar="N",
                   help="LocalCluster worker processes (default: the core count; 0 = in this process)")
    p.add_argument("--out", type=Path, default=Path("campaign"), metavar="DIR",
                   help="output directory for runs.parquet and report.json (default ./campaign)")
    p.add_argument("--json", type=Path, default=None, metavar="PATH", help="also write report.json here")
    p.add_argument("--plot", type=Path, default=None, metavar="DIR", help="write the distribution plots here")
    p.set_defaults(func=run)


class ProgressLine:
    """``campaign  12/40 runs  3.1 runs/s  ETA 9 s``, redrawn in place with ``\\r`` on ``stream``."""

    def __init__(self, stream: TextIO | None = None) -> None:
        self.stream = sys.stderr if stream is None else stream
        self.t0_s = time.monotonic()

    def __call__(self, done: int, total: int) -> None:
        if done == 0:  # the runs start now (after the cluster's start-up and any compilation): rates from here
            self.t0_s = time.monotonic()
        elapsed_s = time.monotonic() - self.t0_s
        rate = done / elapsed_s if elapsed_s > 0 and done else 0.0
        eta = f"{(total - done) / rate:.0f} s" if rate > 0 else "?"
        self.stream.write(f"\rcampaign {done:6d}/{total} runs  {rate:6.2f} runs/s  ETA {eta:8s}")
        if done >= total:
            self.stream.write("\n")
        self.stream.flush()


@contextlib.contextmanager
def dask_client(scheduler: str | None, workers: int) -> Iterator[tuple[Any, int | None]]:
    """(client, numba threads per task): the --scheduler's cluster, a LocalCluster of ``workers`` processes
    (one Dask thread and one numba thread each), or (None, None) for 0 workers."""
    if scheduler is None and workers == 0:
        yield None, None
        return
    import dask
    from distributed import Client, LocalCluster

    logging.getLogger("distributed").setLevel(logging.ERROR)  # its INFO lines would bury the progress line
    if scheduler is not None:
        try:
            client = Client(scheduler, timeout=CONNECT_TIMEOUT_S)
        except (OSError, TimeoutError, ValueError, TypeError) as exc:
            first = (str(exc) or type(exc).__name__).splitlines()[0]
            raise CampaignError(f"cannot reach scheduler {scheduler}: {first}") from None
        try:
            yield client, 1  # one dask thread per worker process is the README's set-up
        finally:
            client.close(timeout=2)
        return
    # One numba thread per worker: workers x threads <= cores whenever workers <= cores, and the batch kernel's
    # prange synchronises its threads every step, so on 2 shared cores one thread stepped a chunk faster than
    # two (bench/campaign_speed.py; README "sim-vehicle campaign"). More cores: more workers.
    # Dask's statistical profiler is off in the workers: its thread samples every task's stack every 10 ms,
    # and a task inside the compiled kernel ran 15-30 % slower with it on (bench/campaign_speed.py).
    threads = 1
    with dask.config.set({PROFILE_KEY: False}):
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                               dashboard_address=None, silence_logs=logging.ERROR,
                               env={"NUMBA_NUM_THREADS": str(threads), PROFILE_ENV: "False"})
    client = Client(cluster)
    try:
        yield client, threads
    finally:
        with contextlib.suppress(TimeoutError, OSError):
            client.close(timeout=2)
        try:
            cluster.close(timeout=CLOSE_TIMEOUT_S)
        except (TimeoutError, OSError):  # a loaded machine: the results are in, end the workers
            log.info("LocalCluster did not close within %.0f s; ending its workers", CLOSE_TIMEOUT_S)
            kill_local_workers(client)
            with contextlib.suppress(TimeoutError, OSError):
                cluster.close(timeout=CLOSE_TIMEOUT_S)


def kill_local_workers(client: Any) -> None:
    """End the LocalCluster's worker processes at once (after Ctrl+C: a worker inside a compiled kernel
    answers a graceful close only when its task ends); their tasks are cancelled or done, nothing is lost."""
    cluster = getattr(client, "cluster", None)
    for nanny in getattr(cluster, "workers", {}).values():
        pid = getattr(getattr(nanny, "process", None), "pid", None)
        if pid is not None:
            with contextlib.suppress(OSError):
                os.kill(pid, signal.SIGKILL)


def _check_outputs(args: argparse.Namespace) -> None:
    for d in (args.out, args.plot):
        if d is None:
            continue
        try:
            d.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise CampaignError(f"cannot create directory {d}: {exc.strerror}") from None
        if not os.access(d, os.W_OK):
            raise CampaignError(f"directory {d} is not writable")
    if args.json is not None:
        parent = args.json.resolve().parent
        if args.json.is_dir() or not parent.is_dir() or not os.access(parent, os.W_OK):
            raise CampaignError(f"cannot write JSON to {args.json}: not a writable file path")


def run(args: argparse.Namespace) -> int:
    """Validate, fly the campaign, write its files and print its table. Exit 0, 2 (bad input) or 130."""
    from sim_vehicle.campaign.report import build_report, format_report, write_parquet
    from sim_vehicle.campaign.runner import run_campaign
    from sim_vehicle.campaign.spec import CampaignSpec
    from sim_vehicle.paper.reproduce import to_json_text

    spec = CampaignSpec(scenario=args.scenario, laws=tuple(args.laws), seeds=args.seeds, preset=args.preset,
                        airframe=args.airframe, duration_s=args.duration, gust_m_s=args.gust,
                        params=tuple(args.param)).validate()
    _check_outputs(args)
    import pyarrow.parquet  # type: ignore[import-untyped]  # noqa: F401 - imported now, not after a Ctrl+C
    import scipy.stats  # noqa: F401 - (the report must be quick then)
    # Ctrl+C / SIGINT cancels and writes what finished, also when started where SIGINT is ignored (a shell's
    # background job, nohup'ed CI): Python installs no KeyboardInterrupt handler then
    signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with dask_client(args.scheduler, args.workers) as (client, threads):
            result = run_campaign(spec, client, progress=ProgressLine(), numba_threads=threads)
            if result.interrupted and client is not None:
                kill_local_workers(client)
    except KeyboardInterrupt:  # before any run finished (e.g. while the cluster started)
        print("\nsim-vehicle campaign: interrupted before any run finished; nothing written", file=sys.stderr)
        return EXIT_INTERRUPTED
    # the runs first: they are what a second Ctrl+C or a kill during the report's bootstrap must not lose
    write_parquet(result.rows, spec, args.out / "runs.parquet")  # also with no rows: no stale file left
    if result.interrupted and len(result.rows) >= SLOW_REPORT_RUNS:
        print(f"\nsim-vehicle campaign: interrupted: {args.out / 'runs.parquet'} written; computing the report of "
              f"{len(result.rows)} runs (bootstrap CIs, about {len(result.rows) / 2000:.0f} s)", file=sys.stderr)
    doc = build_report(result.rows, spec)
    text = to_json_text(doc)
    (args.out / "report.json").write_text(text)
    if args.json is not None:
        args.json.write_text(text)
    print(format_report(doc, result.total, len(result.rows)))
    print(f"wrote {args.out / 'runs.parquet'} and {args.out / 'report.json'}")
    if args.plot is not None and result.rows:
        from sim_vehicle.campaign.plots import write_plots

        for path in write_plots(result.rows, spec, args.plot):
            print(f"wrote {path}")
    if result.interrupted:
        print(f"\nsim-vehicle campaign: interrupted: {len(result.rows)} of {result.total} runs finished and "
              "written", file=sys.stderr)
        return EXIT_INTERRUPTED
    return 0
