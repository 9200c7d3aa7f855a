"""Held-out Experiment I numbers: every law tuned with the same budget (`sim-vehicle tune`), then `default`,
`paper-exp1` (Table 5) and the tuned gains flown on the held-out test seeds, per law, with 95 % CIs.

1. Tune csmc, tsta, astrl, pid in turn, each with the same trials, seeds and constraint, chaining `--start`
   (default -> csmc tuned -> ... -> pid tuned), so that the last file, OUT/tuned.json, is ONE complete preset
   holding every law's tuned gains.
2. Tune csmc once more with `--same-c` (attitude slopes c[3..5] fixed to the start's ASTRL ones, the paper's
   one c for all laws), from `default`, into its own file OUT/tuned-csmc-same-c.json.
3. A campaign on the test seeds for each of `default`, `paper-exp1` and OUT/tuned.json (all four laws), plus
   csmc's same-c start (`default` with ASTRL's c[3..5]) and OUT/tuned-csmc-same-c.json.

Prints the table (law, preset, n, mean rms_3d_m, ci95, max on-limit fraction) and writes OUT/heldout_exp1.json;
also the wall time of each step (for planning the full run; no speed claim).

Usage: PYTHONPATH=. python bench/heldout_exp1.py [--trials 40] [--train-seeds 0:32] [--test-seeds 1000:1032]
       [--workers N] [--seed 0] [--duration S] [--out DIR]
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import time
from pathlib import Path
from typing import Any

from controllers.params import LAW_NAMES
from controllers.presets import preset
from sim_vehicle.campaign import CampaignSpec, run_campaign
from sim_vehicle.campaign.cli import _seed_range, _workers, dask_client
from sim_vehicle.paper.reproduce import to_json_text
from sim_vehicle.tune import TuneConfig, build_report, run_tune, write_outputs
from sim_vehicle.tune.objective import GainsSpec, summary
from sim_vehicle.tune.space import with_same_c


def _tune(cfg: TuneConfig, client: Any, threads: int | None, out: Path, log: list[str]) -> dict[str, Any]:
    t0 = time.perf_counter()
    result = run_tune(cfg, client, numba_threads=threads)
    if result.interrupted:
        raise KeyboardInterrupt
    write_outputs(result, out)
    doc = build_report(result)
    wall = time.perf_counter() - t0
    runs = len(result.trials) * (cfg.train_seeds[1] - cfg.train_seeds[0])
    log.append(f"tune {cfg.law}{' --same-c' if cfg.same_c else ''}: {len(result.trials)} trials, best "
               f"{doc['best_trial']}, feasible {doc['feasible_trials']}, {wall:.1f} s ({runs / wall:.1f} runs/s)")
    print(log[-1], file=sys.stderr, flush=True)
    return {"report": doc, "wall_s": wall}


def _rows_by_law(spec: CampaignSpec, client: Any, threads: int | None) -> dict[str, list[dict[str, Any]]]:
    result = run_campaign(spec, client, numba_threads=threads)
    if result.interrupted:
        raise KeyboardInterrupt
    return {law: [r for r in result.rows if r["law"] == law] for law in spec.laws}


def _fmt(s: dict[str, Any]) -> str:
    ci = "—" if s["ci95"] is None else f"[{s['ci95'][0]:.4f}, {s['ci95'][1]:.4f}]"
    mean = "—" if s["mean"] is None else f"{s['mean']:.4f}"
    on = "—" if s["max_on_limit_fraction"] is None else f"{s['max_on_limit_fraction']:.3f}"
    return f"{s['n']:5d} {mean:>9s} {ci:>20s} {on:>9s}"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--trials", type=int, default=40)
    ap.add_argument("--train-seeds", type=_seed_range, default=(0, 32))
    ap.add_argument("--test-seeds", type=_seed_range, default=(1000, 1032))
    ap.add_argument("--workers", type=_workers, default=os.cpu_count() or 1)
    ap.add_argument("--seed", type=int, default=0, help="the TPE sampler's seed")
    ap.add_argument("--duration", type=float, default=None, help="run length in s (default: exp1's 30 s)")
    ap.add_argument("--out", type=Path, default=Path("heldout_exp1"))
    args = ap.parse_args()
    common = {"train_seeds": args.train_seeds, "test_seeds": args.test_seeds, "trials": args.trials,
              "duration_s": args.duration, "seed": args.seed}
    for law in LAW_NAMES:  # every configuration is checked before anything flies
        TuneConfig(law=law, **common).validate()
    args.out.mkdir(parents=True, exist_ok=True)
    log: list[str] = []
    tunes: dict[str, dict[str, Any]] = {}
    t_all = time.perf_counter()
    with dask_client(None, args.workers) as (client, threads):
        start = "default"
        for law in LAW_NAMES:  # chained: each law starts from the file holding the laws tuned before it
            tunes[law] = _tune(TuneConfig(law=law, start=start, **common), client, threads, args.out / law, log)
            start = str(args.out / law / "preset.json")
        shutil.copyfile(start, args.out / "tuned.json")
        tunes["csmc same-c"] = _tune(TuneConfig(law="csmc", same_c=True, **common), client, threads,
                                     args.out / "csmc-same-c", log)
        shutil.copyfile(args.out / "csmc-same-c" / "preset.json", args.out / "tuned-csmc-same-c.json")
        t0 = time.perf_counter()
        camp = {"law": LAW_NAMES, "seeds": args.test_seeds, "duration_s": args.duration}
        by_preset = {name: _rows_by_law(CampaignSpec("exp1", LAW_NAMES, args.test_seeds, preset=name,
                                                     duration_s=args.duration), client, threads)
                     for name in ("default", "paper-exp1", str(args.out / "tuned.json"))}
        same_c_start = with_same_c(preset("default", "csmc"), preset("default", "astrl"))
        same_c = {
            "default, same c": _rows_by_law(GainsSpec("exp1", ("csmc",), args.test_seeds, preset="default, same c",
                                                      duration_s=args.duration, gains=same_c_start),
                                            client, threads)["csmc"],
            "tuned, same c": _rows_by_law(CampaignSpec("exp1", ("csmc",), args.test_seeds,
                                                       preset=str(args.out / "tuned-csmc-same-c.json"),
                                                       duration_s=args.duration), client, threads)["csmc"],
        }
        log.append(f"test campaigns: {time.perf_counter() - t0:.1f} s")
    wall_all = time.perf_counter() - t_all
    table: list[dict[str, Any]] = []
    for law in LAW_NAMES:
        for name, label in (("default", "default"), ("paper-exp1", "paper-exp1 (Table 5)"),
                            (str(args.out / "tuned.json"), "tuned")):
            table.append({"law": law, "preset": label, **summary(by_preset[name][law])})
        tuned_test = tunes[law]["report"]["tuned"]["test"]
        assert tuned_test["mean"] == table[-1]["mean"], (law, tuned_test, table[-1])  # the file flies as tuned
        if tunes[law]["report"]["best_trial"] is None:
            table[-1]["preset"] += " (none feasible: start)"
        if law == "csmc":
            kept = tunes["csmc same-c"]["report"]["best_trial"] is None  # no feasible trial: the start is kept
            table += [{"law": "csmc", "preset": label + (" (none feasible: default)" if kept and "tuned" in label
                                                         else ""), **summary(rows)}
                      for label, rows in same_c.items()]
    print(f"\nExperiment I, held-out test seeds {args.test_seeds[0]}:{args.test_seeds[1]}; tuned on "
          f"{args.train_seeds[0]}:{args.train_seeds[1]} with {args.trials} trials per law; rms_3d_m in m")
    print(f"  {'law':6s} {'preset':40s} {'n':>5s} {'mean':>9s} {'ci95':>20s} {'on-limit':>9s}")
    for row in table:
        print(f"  {row['law']:6s} {row['preset']:40s} {_fmt(row)}")
    for line in log:
        print(f"  {line}")
    print(f"  total wall time {wall_all:.1f} s ({args.workers} workers)")
    doc = {"config": {k: (list(v) if isinstance(v, tuple) else v) for k, v in common.items()} | camp
           | {"workers": args.workers}, "table": table,
           "tune": {k: v["report"] for k, v in tunes.items()},
           "wall_s": {"total": wall_all, **{k: v["wall_s"] for k, v in tunes.items()}}}
    path = args.out / "heldout_exp1.json"
    path.write_text(to_json_text(doc))
    print(f"wrote {path}, {args.out / 'tuned.json'} and {args.out / 'tuned-csmc-same-c.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
