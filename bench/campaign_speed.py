"""Campaign throughput: simulated seconds per wall second of `sim-vehicle campaign` against one
`sim-vehicle reproduce` process and the bare batch kernel, on the same Experiment I runs, in one invocation.

Prints, for N Experiment I runs (ASTRL, seeds 0..N-1, 30 s each):
  1. reproduce: one `sim-vehicle reproduce exp1 --law astrl` process: its whole-process rate (30 sim-s over the
     process's wall time) and its marginal rate ((T(1500 s run) - T(30 s run)) / 1470 s, start-up excluded);
  2. bare batch: `simulate_batch` on all N seeds at once in this process (numba on every core, no metrics);
  3. campaign with --workers 1 and 2: the runs on a warm LocalCluster (`run_campaign`, cluster started and the
     kernels loaded before the clock starts), and a whole `sim-vehicle campaign` process (start-up included);
and the ratios against the targets (campaign >= 2x reproduce, >= 80 % of bare batch).

Usage: PYTHONPATH=. python bench/campaign_speed.py [--runs N] [--json PATH]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

BIN = Path(sys.executable).parent / "sim-vehicle"
RUN_S = 30.0  # exp1's default duration


def process_time(*args: str) -> float:
    t0 = time.perf_counter()
    subprocess.run([str(BIN), *args], check=True, capture_output=True, timeout=1800)
    return time.perf_counter() - t0


def reproduce_rates(repeats: int = 3) -> tuple[float, float]:
    """(whole-process sim-s/wall-s of a 30 s run, marginal sim-s/wall-s without start-up: from a 1500 s run)."""
    base = ("reproduce", "exp1", "--law", "astrl")
    short = min(process_time(*base) for _ in range(repeats))
    long = min(process_time(*base, "--duration", "1500") for _ in range(repeats))
    return RUN_S / short, 1470.0 / (long - short)


def bare_batch_rate(n: int) -> float:
    from controllers.presets import preset
    from sim_vehicle.paper.scenarios import exp1
    from sim_vehicle.paper.simulate import simulate_batch

    p, sc = preset("default", "astrl"), exp1()
    simulate_batch(sc, p, [0, 1], duration_s=1.0)  # warm-up: loads the cached kernels
    best = 0.0
    for _ in range(3):  # the best of three, as for the campaign
        t0 = time.perf_counter()
        res = simulate_batch(sc, p, list(range(n)))
        wall = time.perf_counter() - t0
        assert np.all(np.isfinite(res.pos_enu_m))
        best = max(best, n * RUN_S / wall)
    return best


def _load_kernels() -> None:
    """Run on every worker before the clock starts: load the cached kernels (a worker that loads them inside
    the timed campaign spends a second or two of it on that)."""
    from controllers.presets import preset
    from sim_vehicle.paper.scenarios import exp1
    from sim_vehicle.paper.simulate import simulate_batch

    simulate_batch(exp1(), preset("default", "astrl"), [0, 1], duration_s=1.0)


def campaign_rate(n: int, workers: int, repeats: int = 3) -> float:
    """The best of ``repeats`` campaigns of the N runs on one warm LocalCluster (as reproduce_rates takes the
    fastest of its runs: the other sessions on the machine only ever slow a run down)."""
    from sim_vehicle.campaign import CampaignSpec, run_campaign
    from sim_vehicle.campaign.cli import dask_client

    best = 0.0
    with dask_client(None, workers) as (client, threads):
        client.run(_load_kernels)
        run_campaign(CampaignSpec("exp1", ("astrl",), (0, 2 * workers), duration_s=1.0), client,
                     numba_threads=threads)  # warm-up: the campaign path (metrics, transfer) once
        for _ in range(repeats):
            t0 = time.perf_counter()
            result = run_campaign(CampaignSpec("exp1", ("astrl",), (0, n)), client, numba_threads=threads)
            wall = time.perf_counter() - t0
            assert len(result.rows) == n
            best = max(best, n * RUN_S / wall)
    return best


def campaign_process_rate(n: int, workers: int) -> float:
    with tempfile.TemporaryDirectory() as d:
        wall = process_time("campaign", "exp1", "--laws", "astrl", "--seeds", f"0:{n}", "--workers", str(workers),
                            "--out", d)
    return n * RUN_S / wall


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", type=int, default=256, help="Experiment I runs (seeds 0..N-1), default 256")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()
    n = args.runs
    print(f"{n} Experiment I runs (ASTRL, 30 s each) on {os.cpu_count()} cores; sim-s per wall-s")
    whole, marginal = reproduce_rates()
    print(f"  reproduce, one process: whole {whole:8.0f}   marginal (start-up excluded) {marginal:8.0f}")
    bare = bare_batch_rate(n)
    print(f"  bare batch kernel, all {n} at once: {bare:8.0f}")
    out: dict[str, float] = {"runs": n, "reproduce_whole": whole, "reproduce_marginal": marginal, "bare_batch": bare}
    for w in (1, 2):
        warm, proc = campaign_rate(n, w), campaign_process_rate(n, w)
        out[f"campaign_w{w}"], out[f"campaign_process_w{w}"] = warm, proc
        print(f"  campaign --workers {w}: warm cluster {warm:8.0f}  ({warm / marginal:4.1f}x reproduce marginal, "
              f"{warm / whole:5.1f}x whole; {100 * warm / bare:4.0f} % of bare batch)   whole process {proc:8.0f} "
              f"({proc / whole:5.1f}x reproduce whole, {100 * proc / bare:4.0f} % of bare batch)")
    print("  targets: campaign >= 2x reproduce, >= 80 % of bare batch")
    if args.json:
        args.json.write_text(json.dumps(out, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
