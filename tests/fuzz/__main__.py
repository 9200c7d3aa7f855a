"""``python -m tests.fuzz [--count N] [--seed S] [--out DIR]``: the full client fuzz (default 100 000
datagrams) against a real sim-vehicle; prints the report and exits 1 if the client did not hold up."""

from __future__ import annotations

import argparse
import asyncio
import tempfile
from pathlib import Path

from tests.fuzz.client_fuzz import fuzz_client


def main() -> int:
    ap = argparse.ArgumentParser(prog="python -m tests.fuzz", description=__doc__)
    ap.add_argument("--count", type=int, default=100_000)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--out", type=Path, default=None, help="directory for the recording (default: a temp dir)")
    args = ap.parse_args()
    out = args.out or Path(tempfile.mkdtemp(prefix="gcs-fuzz-"))
    out.mkdir(parents=True, exist_ok=True)
    rep = asyncio.run(fuzz_client(args.count, args.seed, out))
    for k, v in vars(rep).items():
        if k == "analyse_out":
            v = " | ".join(v.splitlines()[:4])
        print(f"{k}: {v}")
    problems = rep.problems()
    print("result:", "held up" if not problems else "; ".join(problems))
    return 1 if problems else 0


if __name__ == "__main__":
    raise SystemExit(main())
