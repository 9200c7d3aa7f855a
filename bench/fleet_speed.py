"""Fleet analysis on Dask: how long ``gcs analyse DIR --summary S.parquet --workers N`` takes for N = 1 and 2.

Data: ``--files`` (20) copies of one synthetic flight of ``--minutes`` (2) minutes, written as
``bench/analyse_speed.py`` writes its log (the same message mix and rates), in a temporary directory removed at the
end. Each run is the whole command in this process through ``gcs.cli.main``, stdout discarded: the LocalCluster's
start and stop included. Also the same files without Dask (the serial path, no ``--summary``) and the cluster's
start and stop alone, so that the overhead can be told from the analysis.

Usage: python bench/fleet_speed.py [--files N] [--minutes M] [--workers 1,2]
"""

from __future__ import annotations

import argparse
import contextlib
import io
import shutil
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from bench.analyse_speed import write_log  # noqa: E402
from gcs.cli import main as gcs_main  # noqa: E402


def timed(argv: list[str]) -> float:
    """Wall s of ``gcs <argv>`` in this process (stdout discarded); raises unless it exits 0."""
    t = time.perf_counter()
    with contextlib.redirect_stdout(io.StringIO()):
        code = gcs_main(argv)
    dt = time.perf_counter() - t
    if code != 0:
        raise SystemExit(f"gcs {' '.join(argv)} exited {code}")
    return dt


def cluster_overhead_s(workers: int) -> float:
    """Start and stop of the LocalCluster that ``gcs analyse --workers N`` uses, with no task."""
    from gcs.analysis import cluster

    t = time.perf_counter()
    with contextlib.ExitStack() as stack:
        cluster._client(stack, workers, None)
    return time.perf_counter() - t


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--files", type=int, default=20)
    ap.add_argument("--minutes", type=float, default=2.0, help="vehicle time of each synthetic flight")
    ap.add_argument("--workers", default="1,2", help="worker counts to time, comma-separated")
    args = ap.parse_args()
    counts = [int(w) for w in args.workers.split(",")]
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp) / "logs"
        d.mkdir()
        write_log(d / "f00.mcap", args.minutes)
        for k in range(1, args.files):
            shutil.copyfile(d / "f00.mcap", d / f"f{k:02d}.mcap")
        size_mb = sum(p.stat().st_size for p in d.iterdir()) / 1e6
        print(f"{args.files} files of {args.minutes:g} min ({size_mb:.0f} MB in all)")
        serial_s = timed(["analyse", str(d)])
        print(f"serial (no Dask)          : {serial_s:6.2f} s")
        times: dict[int, float] = {}
        for n in counts:
            times[n] = timed(["analyse", str(d), "--summary", str(Path(tmp) / f"s{n}.parquet"), "--workers", str(n)])
            over = cluster_overhead_s(n)
            print(f"--workers {n} (Dask, total) : {times[n]:6.2f} s   (cluster start+stop alone {over:.2f} s)")
    if 1 in times and 2 in times:
        print(f"ratio --workers 1 / --workers 2: {times[1] / times[2]:.2f}x")


if __name__ == "__main__":
    main()
