"""What the signing report costs ``gcs analyse``: the same file read with and without the ``/mavlink/raw`` sink.

Since the signing report (issue 15) the analysis also reads every ``/mavlink/raw`` record (counted as it is read by
``gcs.analysis.signing.SigningCounter``, never kept). The file is ``bench/analyse_speed.py``'s synthetic flight of
``--minutes`` minutes; each repeat reads it with ``gcs.recorder.reader.read_filtered`` over the analysis' topics
without the sink (what the analysis read before), then with it, then runs the whole ``analyse_file``. Prints the best
of ``-r`` of each and the ratio with/without (not asserted).

Usage: python bench/analyse_signing_cost.py [--minutes M] [-r REPEATS]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from bench.analyse_speed import write_log  # noqa: E402
from gcs.analysis.load import needed_topic  # noqa: E402
from gcs.analysis.report import analyse_file  # noqa: E402
from gcs.analysis.signing import SigningCounter  # noqa: E402
from gcs.recorder.reader import read_filtered  # noqa: E402
from gcs.recorder.writer import RAW_TOPIC  # noqa: E402


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--minutes", type=float, default=5.0)
    p.add_argument("-r", "--repeats", type=int, default=5)
    args = p.parse_args()
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "flight.mcap"
        write_log(path, args.minutes)
        plain, sink, whole = [], [], []
        counter = SigningCounter()
        for _ in range(args.repeats):
            t = time.perf_counter()
            read_filtered(path, topics=needed_topic)
            plain.append(time.perf_counter() - t)
            counter = SigningCounter()
            t = time.perf_counter()
            read_filtered(path, topics=needed_topic, sinks={RAW_TOPIC: counter.add})
            sink.append(time.perf_counter() - t)
            t = time.perf_counter()
            analyse_file(path)
            whole.append(time.perf_counter() - t)
        r = counter.report()
        n = r.rx["frames"] + r.tx["frames"]
        extra = min(sink) - min(plain)
        print(f"{args.minutes:g} min flight: {n:,} /mavlink/raw records, best of {args.repeats}")
        print(f"read without the signing sink: {min(plain):.2f} s")
        print(f"read with the signing sink   : {min(sink):.2f} s  (ratio {min(sink) / min(plain):.2f}, "
              f"+{extra:.2f} s, {1e6 * extra / n:.1f} us per raw record)")
        share = 100 * extra / min(whole)
        print(f"whole analysis (with it)     : {min(whole):.2f} s  (the sink is {share:.0f} % of it)")


if __name__ == "__main__":
    main()
