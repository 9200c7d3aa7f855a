"""``sim-vehicle tune``: held-out gain tuning of one law with Optuna, each trial a campaign on Dask (argv is
parsed by ``sim_vehicle.cli``)."""

from __future__ import annotations

import argparse
import os
import signal
import sys
from pathlib import Path

from sim_vehicle.tune.space import TuneError
from sim_vehicle.tune.tuner import TrialRecord

EXIT_INTERRUPTED = 130


def _trials(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        v = 0
    if v < 1:
        raise argparse.ArgumentTypeError(f"trials must be an integer >= 1, got {text!r}")
    return v


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add the ``tune`` subcommand to the subparsers ``sub``; it runs :func:`run`."""
    from sim_vehicle.campaign.cli import _seed_range, _workers
    from sim_vehicle.campaign.spec import AIRFRAME_NAMES
    from sim_vehicle.cli import _duration, _one_law, _seed
    from sim_vehicle.presets import preset_arg

    p = sub.add_parser("tune", help="tune one law's gains with Optuna on training seeds, score on held-out seeds",
                       description="Optuna's TPE sampler proposes gain multipliers for LAW (trial 0 = --start); "
                       "each trial is a campaign on the training seeds (objective: mean rms_3d_m; constraint: no "
                       "input on a limit more than 5 % of the hover window); the best feasible gains and the "
                       "start are then flown on the test seeds. Writes DIR/preset.json (a complete preset for "
                       "--preset) and DIR/report.json.")
    p.add_argument("--law", type=_one_law, required=True, help="the law tuned: csmc, tsta, astrl or pid")
    p.add_argument("--scenario", required=True, metavar="exp1", help="the scenario (exp1 only, for now)")
    p.add_argument("--airframe", choices=AIRFRAME_NAMES, default="mambo", help="plant (default mambo)")
    p.add_argument("--train-seeds", type=_seed_range, default=(0, 32), metavar="A:B",
                   help="training seeds A <= seed < B (default 0:32)")
    p.add_argument("--test-seeds", type=_seed_range, default=(1000, 1032), metavar="C:D",
                   help="held-out test seeds, not overlapping the training ones (default 1000:1032)")
    p.add_argument("--trials", type=_trials, default=40, metavar="N", help="trials, the start included (default 40)")
    p.add_argument("--start", type=preset_arg, default="default", metavar="NAME|FILE",
                   help="start gains: a preset name or a preset file (default: default); trial 0 flies them")
    p.add_argument("--same-c", action="store_true",
                   help="csmc only: fix its attitude slopes c[3..5] to the start's astrl ones (one c for all laws)")
    p.add_argument("--seed", type=_seed, default=0, help="the TPE sampler's seed (default 0)")
    p.add_argument("--duration", type=_duration, default=None, metavar="S", help="run length (default: scenario's)")
    p.add_argument("--scheduler", default=None, metavar="ADDR", help="Dask scheduler, e.g. tcp://host:8786 "
                   "(default: a LocalCluster on this machine)")
    p.add_argument("--workers", type=_workers, default=os.cpu_count() or 1, metavar="N",
                   help="LocalCluster worker processes (default: the core count; 0 = in this process)")
    p.add_argument("--out", type=Path, default=Path("tune"), metavar="DIR",
                   help="output directory for preset.json and report.json (default ./tune)")
    p.set_defaults(func=run)


def _check_out(out: Path) -> None:
    if out.exists() and not out.is_dir():
        raise TuneError(f"cannot write to {out}: not a directory")
    parent = next((d for d in (out, *out.resolve().parents) if d.exists()), None)
    if parent is None or not os.access(parent, os.W_OK):
        raise TuneError(f"directory {out} cannot be created or written")


class TrialLine:
    """One line per trial on stderr: ``tune astrl trial  3 ( 4/40)  train  0.03121 m  on-limit 0.000  feasible
    best 0.02981 m (trial 1)`` (trial numbers count from 0, as in report.json)."""

    def __init__(self, law: str) -> None:
        self.law = law

    def __call__(self, rec: TrialRecord, total: int, best: TrialRecord | None) -> None:
        s = rec.score
        mean = "—" if s.mean_rms_3d_m is None else f"{s.mean_rms_3d_m:.5f} m"
        on = "—" if s.max_on_limit_fraction is None else f"{s.max_on_limit_fraction:.3f}"
        state = "feasible" if s.feasible else "infeasible"
        b = "none feasible" if best is None else f"{best.score.mean_rms_3d_m:.5f} m (trial {best.number})"
        width = len(str(total))
        print(f"tune {self.law} trial {rec.number:{width}d} ({rec.number + 1:{width}d}/{total})  train {mean:>10s}  "
              f"on-limit {on:>5s}  {state:10s}  best {b}", file=sys.stderr, flush=True)


def run(args: argparse.Namespace) -> int:
    """Validate, tune, write preset.json and report.json, print the table. Exit 0, 2 (bad input) or 130."""
    from sim_vehicle.campaign.cli import dask_client, kill_local_workers
    from sim_vehicle.tune.report import build_report, format_table, write_outputs
    from sim_vehicle.tune.tuner import TuneConfig, run_tune

    config = TuneConfig(law=args.law, scenario=args.scenario, airframe=args.airframe,
                        train_seeds=args.train_seeds, test_seeds=args.test_seeds, trials=args.trials,
                        start=args.start, duration_s=args.duration, same_c=args.same_c, seed=args.seed).validate()
    _check_out(args.out)
    import optuna  # noqa: F401 - imported now, not after a Ctrl+C
    import scipy.stats  # noqa: F401 - (the report must be quick then)
    # Ctrl+C / SIGINT stops and writes what finished, also when started where SIGINT is ignored (as campaign)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with dask_client(args.scheduler, args.workers) as (client, threads):
            result = run_tune(config, client, numba_threads=threads, progress=TrialLine(config.law))
            if result.interrupted and client is not None:
                kill_local_workers(client)
    except KeyboardInterrupt:  # before run_tune could catch it (e.g. while the cluster started)
        print("\nsim-vehicle tune: interrupted before any trial finished; nothing written", file=sys.stderr)
        return EXIT_INTERRUPTED
    if not result.trials:
        print("sim-vehicle tune: interrupted before any trial finished; nothing written", file=sys.stderr)
        return EXIT_INTERRUPTED
    preset_path, report_path = write_outputs(result, args.out)
    print(format_table(build_report(result)))
    print(f"wrote {preset_path} and {report_path}")
    if result.interrupted:
        print(f"\nsim-vehicle tune: interrupted: {len(result.trials)} of {config.trials} trials finished and "
              "written", file=sys.stderr)
        return EXIT_INTERRUPTED
    return 0
