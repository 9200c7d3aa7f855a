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
also the wall time of each step (for planning the full run; no speed claim). For the paper's Section 5 claims
(README "Experiment I"), each row also carries, over the same test seeds: the mean |e_z| (the z error) with its
CI, the largest |e| of any run, and the inputs' total variation per second over the window (``chatter_index``,
from a second, in-process flight of the same seeds through the batch kernel: campaign rows carry no inputs);
and per preset the paired differences of rms_3d_m between the laws.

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
from types import SimpleNamespace
from typing import Any

import numpy as np

from controllers import metrics
from controllers.params import LAW_NAMES, ControlParams
from controllers.presets import preset
from sim_vehicle.campaign import CampaignSpec, run_campaign
from sim_vehicle.campaign.cli import _seed_range, _workers, dask_client
from sim_vehicle.paper.reproduce import metric_window, to_json_text
from sim_vehicle.paper.scenarios import SCENARIOS
from sim_vehicle.paper.simulate import simulate_batch
from sim_vehicle.presets import load_tunings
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


def _finite(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and bool(np.isfinite(v))


def _stat(x: list[float]) -> dict[str, Any]:
    a = np.array([v for v in x if _finite(v)], dtype=float)
    return {"n": int(a.size), "mean": float(np.mean(a)) if a.size else None, "ci95": metrics.ci95_of_mean(a)}


def claims_figures(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """The z error (mean |e_z| over the window, per run) and the largest |e| of any run (None if one is not
    finite): what the claims "CSMC keeps a steady z error" and "every law's error stays bounded" are read on."""
    z = [r["mean_abs_m"][2] if r.get("mean_abs_m") else None for r in rows]
    peaks = [r.get("max_abs_m") for r in rows]
    return {"z_mean_abs_m": _stat(z),
            "max_abs_m": max(float(v) for v in peaks) if peaks and all(_finite(v) for v in peaks) else None}


def chatter(params: ControlParams, seeds: tuple[int, int], duration_s: float | None) -> dict[str, Any]:
    """Total variation per second of U1..U4 over the hover window, mean and CI over the seeds (in process)."""
    sc = SCENARIOS["exp1"]()
    batch = simulate_batch(sc, params, list(range(*seeds)), duration_s=duration_s)
    t0, t1 = metric_window(SimpleNamespace(t_s=batch.t_s), sc.h_s, *sc.window_s)  # type: ignore[arg-type]  # only t_s is read
    tv = np.array([metrics.chatter_index(batch.t_s, batch.u[i], t0, t1) for i in range(batch.u.shape[0])])
    stats = [_stat(list(tv[:, j])) for j in range(4)]
    return {"mean": [s["mean"] for s in stats], "ci95": [s["ci95"] for s in stats]}


def paired(by_law: dict[str, list[dict[str, Any]]]) -> dict[str, Any]:
    """a − b of rms_3d_m over the seeds both finished: mean, CI, share of seeds where a is lower."""
    out: dict[str, Any] = {}
    for a, b in (("astrl", "tsta"), ("tsta", "csmc"), ("astrl", "csmc"), ("astrl", "pid")):
        ra = {r["seed"]: r["rms_3d_m"] for r in by_law.get(a, []) if _finite(r.get("rms_3d_m"))}
        rb = {r["seed"]: r["rms_3d_m"] for r in by_law.get(b, []) if _finite(r.get("rms_3d_m"))}
        common = sorted(set(ra) & set(rb))
        d = np.array([ra[s] - rb[s] for s in common], dtype=float)
        out[f"{a}-{b}"] = {"n": len(common), "mean_diff": float(np.mean(d)) if d.size else None,
                           "ci95": metrics.ci95_of_mean(d),
                           "fraction_won": float(np.mean(d < 0)) if d.size else None}
    return out


def _fmt(s: dict[str, Any]) -> str:
    ci = "—" if s["ci95"] is None else f"[{s['ci95'][0]:.4f}, {s['ci95'][1]:.4f}]"
    mean = "—" if s["mean"] is None else f"{s['mean']:.4f}"
    on = "—" if s["max_on_limit_fraction"] is None else f"{s['max_on_limit_fraction']:.3f}"
    z = s["z_mean_abs_m"]["mean"]
    peak = "—" if s["max_abs_m"] is None else f"{s['max_abs_m']:.3f}"
    tv = " ".join(f"{v:.2f}" for v in s["chatter_index"]["mean"])
    return (f"{s['n']:5d} {mean:>9s} {ci:>20s} {on:>9s} {'—' if z is None else f'{z:.4f}':>8s} {peak:>8s}  {tv}")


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
    t0 = time.perf_counter()
    table: list[dict[str, Any]] = []
    tv = {name: {law: chatter(load_tunings(name)[law], args.test_seeds, args.duration) for law in LAW_NAMES}
          for name in by_preset}
    tv_same_c = {"default, same c": chatter(same_c_start, args.test_seeds, args.duration),
                 "tuned, same c": chatter(load_tunings(str(args.out / "tuned-csmc-same-c.json"))["csmc"],
                                          args.test_seeds, args.duration)}
    log.append(f"chatter flights (in process): {time.perf_counter() - t0:.1f} s")
    for law in LAW_NAMES:
        for name, label in (("default", "default"), ("paper-exp1", "paper-exp1 (Table 5)"),
                            (str(args.out / "tuned.json"), "tuned")):
            rows = by_preset[name][law]
            table.append({"law": law, "preset": label, **summary(rows), **claims_figures(rows),
                          "chatter_index": tv[name][law]})
        tuned_test = tunes[law]["report"]["tuned"]["test"]
        assert tuned_test["mean"] == table[-1]["mean"], (law, tuned_test, table[-1])  # the file flies as tuned
        if tunes[law]["report"]["best_trial"] is None:
            table[-1]["preset"] += " (none feasible: start)"
        if law == "csmc":
            kept = tunes["csmc same-c"]["report"]["best_trial"] is None  # no feasible trial: the start is kept
            table += [{"law": "csmc", "preset": label + (" (none feasible: default)" if kept and "tuned" in label
                                                         else ""), **summary(rows), **claims_figures(rows),
                       "chatter_index": tv_same_c[label]}
                      for label, rows in same_c.items()]
    print(f"\nExperiment I, held-out test seeds {args.test_seeds[0]}:{args.test_seeds[1]}; tuned on "
          f"{args.train_seeds[0]}:{args.train_seeds[1]} with {args.trials} trials per law; rms_3d_m in m")
    print(f"  {'law':6s} {'preset':40s} {'n':>5s} {'mean':>9s} {'ci95':>20s} {'on-limit':>9s} {'|e_z|':>8s} "
          f"{'max|e|':>8s}  TV/s U1 U2 U3 U4")
    for row in table:
        print(f"  {row['law']:6s} {row['preset']:40s} {_fmt(row)}")
    pairs = {label: paired(by_preset[name]) for name, label in (("default", "default"), ("paper-exp1", "paper-exp1"),
                                                                (str(args.out / "tuned.json"), "tuned"))}
    for label, pp in pairs.items():
        print(f"  paired rms_3d_m, {label}: " + "; ".join(
            f"{k} {v['mean_diff']:+.4f} {v['ci95']} won {v['fraction_won']:.2f}" for k, v in pp.items()
            if v["mean_diff"] is not None))
    for line in log:
        print(f"  {line}")
    print(f"  total wall time {wall_all:.1f} s ({args.workers} workers)")
    doc = {"config": {k: (list(v) if isinstance(v, tuple) else v) for k, v in common.items()} | camp
           | {"workers": args.workers}, "table": table, "paired": pairs,
           "tune": {k: v["report"] for k, v in tunes.items()},
           "wall_s": {"total": wall_all, **{k: v["wall_s"] for k, v in tunes.items()}}}
    path = args.out / "heldout_exp1.json"
    path.write_text(to_json_text(doc))
    print(f"wrote {path}, {args.out / 'tuned.json'} and {args.out / 'tuned-csmc-same-c.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
