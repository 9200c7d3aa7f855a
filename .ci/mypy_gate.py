"""The mypy gate of ``make lint``: strict packages clean, every other file at or under its baseline count.

mypy runs with the configuration in pyproject.toml ([tool.mypy]: strict on link/ and controllers/, the
rest non-strict). A file of a strict package may have no error at all. Any other file may have at most
as many errors as ``mypy-baseline.txt`` lists for it (a file not listed: none). Counts per file, not
lines, so that moving code does not trip the gate; a new error in a file that already has some is
caught as soon as the count goes up.

    python .ci/mypy_gate.py            # check (exit 0: passes, 1: a file is over its baseline)
    python .ci/mypy_gate.py --update   # rewrite the baseline with today's counts (review the diff)

When a file's count drops below its baseline the gate passes and says so: lower the baseline then
(``--update``), so that the errors fixed stay fixed.
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BASELINE = ROOT / "mypy-baseline.txt"
STRICT = ("link/", "controllers/")  # keep in step with [[tool.mypy.overrides]] strict = true
ERROR = re.compile(r"^(?P<path>[^:\s]+\.py):\d+(?::\d+)?: error: ")
HEADER = """\
# mypy errors per file allowed outside the strict packages (link/, controllers/ must have none).
# Checked by .ci/mypy_gate.py in `make lint`; a file's count may only go down. Regenerate with
# `python .ci/mypy_gate.py --update` after fixing errors, and review the diff.
# What is left after the mixins became composed services: mostly numpy and mcap typing at the edges
# (gcs/recorder/mcap_fast.py builds mcap records by hand; numpy scalars against float in the analysis).
"""


def run_mypy() -> tuple[Counter[str], str]:
    proc = subprocess.run([sys.executable, "-m", "mypy"], cwd=ROOT, capture_output=True, text=True, check=False)
    if proc.returncode not in (0, 1):  # 2: mypy itself failed (bad configuration, a crash)
        sys.exit(f"mypy_gate: mypy failed (exit {proc.returncode}):\n{proc.stdout}{proc.stderr}")
    counts: Counter[str] = Counter()
    for line in proc.stdout.splitlines():
        if m := ERROR.match(line):
            counts[m["path"]] += 1
    return counts, proc.stdout


def read_baseline(path: Path) -> dict[str, int]:
    allowed: dict[str, int] = {}
    for n, raw in enumerate(path.read_text().splitlines() if path.exists() else [], start=1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        parts = line.split()
        if len(parts) != 2 or not parts[1].isdigit():
            sys.exit(f"mypy_gate: {path.name}:{n}: expected '<file> <count>', got {raw!r}")
        allowed[parts[0]] = int(parts[1])
    return allowed


def write_baseline(path: Path, counts: Counter[str]) -> None:
    rows = [f"{p} {c}" for p, c in sorted(counts.items()) if not p.startswith(STRICT)]
    path.write_text(HEADER + "\n".join(rows) + "\n")


def check(counts: Counter[str], allowed: dict[str, int], output: str) -> int:
    over = [(p, c, 0 if p.startswith(STRICT) else allowed.get(p, 0)) for p, c in sorted(counts.items())]
    over = [(p, c, a) for p, c, a in over if c > a]
    under = [(p, allowed[p], counts.get(p, 0)) for p in sorted(allowed) if counts.get(p, 0) < allowed[p]]
    total = sum(counts.values())
    if over:
        print(output, end="")
        for p, c, a in over:
            what = "a strict package: no errors allowed" if p.startswith(STRICT) else f"baseline {a}"
            print(f"mypy_gate: {p}: {c} errors ({what})", file=sys.stderr)
        return 1
    for p, a, c in under:
        print(f"mypy_gate: {p}: {c} errors, baseline {a}: lower it (python .ci/mypy_gate.py --update)")
    print(f"mypy_gate: ok ({total} errors, all within mypy-baseline.txt; strict packages clean)")
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    ap.add_argument("--update", action="store_true", help="rewrite mypy-baseline.txt with the current counts")
    ap.add_argument("--baseline", type=Path, default=BASELINE, help="the baseline file (default: %(default)s)")
    args = ap.parse_args(argv)
    counts, output = run_mypy()
    if args.update:
        strict_errors = {p: c for p, c in counts.items() if p.startswith(STRICT)}
        if strict_errors:
            print(output, end="")
            sys.exit(f"mypy_gate: strict packages have errors, not baselined: {strict_errors}")
        write_baseline(args.baseline, counts)
        print(f"mypy_gate: wrote {args.baseline} ({sum(counts.values())} errors)")
        return 0
    return check(counts, read_baseline(args.baseline), output)


if __name__ == "__main__":
    sys.exit(main())
