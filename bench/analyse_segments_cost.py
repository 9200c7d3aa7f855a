"""What the law segments (issue 17 item 9) cost ``gcs analyse``: one synthetic log (bench/analyse_speed.py's, CTL at
50 Hz), loaded once, then ``analyse_flight`` with the segments and with them switched off, in the same run.

    python bench/analyse_segments_cost.py [--minutes 5] [-r 5]

Prints the best time of each and the ratio; the load (reading the MCAP) is timed once beside them, since a
user waits for both.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.analyse_speed import write_log  # noqa: E402
from gcs.analysis import load_flight, report  # noqa: E402


def _off(_flight: object, _hover: object) -> list[object]:
    return []


def interleaved(flight: object, repeats: int) -> tuple[float, float]:
    """Best (with, without) seconds, the two runs alternating so that a change of the machine's load hits both."""
    real = report.law_segments
    report.analyse_flight(flight)  # warm: the CTL columns and the message lists are decoded once per flight
    times: dict[bool, list[float]] = {True: [], False: []}
    try:
        for _ in range(repeats):
            for on in (True, False):
                report.law_segments = real if on else _off  # type: ignore[assignment]
                t = time.perf_counter()
                report.analyse_flight(flight)
                times[on].append(time.perf_counter() - t)
    finally:
        report.law_segments = real  # type: ignore[assignment]
    return min(times[True]), min(times[False])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=5.0, help="vehicle time of the synthetic flight")
    ap.add_argument("-r", "--repeats", type=int, default=5)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "flight.mcap"
        write_log(path, args.minutes)
        t = time.perf_counter()
        flight = load_flight(path)
        load_s = time.perf_counter() - t
        with_segments, without = interleaved(flight, args.repeats)
        r = report.analyse_flight(flight)
        segs = r.segments or []
        alone = []
        for _ in range(args.repeats):
            t = time.perf_counter()
            report.law_segments(flight, r.hover)
            alone.append(time.perf_counter() - t)
    print(f"{args.minutes:g} min log, {flight.messages:,} MCAP messages, {len(segs)} law segment(s); "
          f"load {load_s:.2f} s")
    print(f"analyse_flight without segments: {without:.3f} s, with: {with_segments:.3f} s "
          f"(best of {args.repeats}, alternating)")
    print(f"law_segments alone (CTL columns already decoded, as after the controller report): {min(alone):.4f} s")
    print(f"ratio with/without: {with_segments / without:.3f}x; segments add {with_segments - without:.3f} s, "
          f"{100 * (with_segments - without) / (load_s + without):.1f} % of load + analysis")


if __name__ == "__main__":
    main()
