"""``gcs analyse FILE... [--objective E,N,U] [--window T0:T1] [--json PATH|-] [--plot DIR]``.

Text report on stdout (unless ``--json -``), JSON and PNGs on request. Bad input (a missing file, not
MCAP, no position data, a malformed ``--objective`` / ``--window``, a window outside the flight): one line
on stderr, exit 2. A truncated file is analysed and the report says how much was recovered.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import IO, Any

PROGRESS_MIN_BYTES = 16 * 1024 * 1024


def parse_objective(text: str) -> tuple[float, float, float]:
    """``"E,N,U"`` (m, ENU) -> three finite floats. Raises argparse.ArgumentTypeError."""
    parts = text.split(",")
    try:
        vals = tuple(float(p) for p in parts)
    except ValueError:
        vals = ()
    if len(vals) != 3 or not all(math.isfinite(v) for v in vals):
        raise argparse.ArgumentTypeError(f"expected E,N,U (three finite numbers, m ENU), got {text!r}")
    return vals[0], vals[1], vals[2]


def parse_window(text: str) -> tuple[float, float]:
    """``"T0:T1"`` (s of vehicle time) -> (T0, T1) finite with T0 < T1. Raises argparse.ArgumentTypeError."""
    parts = text.split(":")
    try:
        vals = tuple(float(p) for p in parts)
    except ValueError:
        vals = ()
    if len(vals) != 2 or not all(math.isfinite(v) for v in vals) or not vals[0] < vals[1]:
        raise argparse.ArgumentTypeError(f"expected T0:T1 (finite vehicle seconds, T0 < T1), got {text!r}")
    return vals[0], vals[1]


def register(sub: Any) -> None:
    """Add the ``analyse`` subparser to ``gcs``'s subparsers (``func=run``)."""
    p = sub.add_parser("analyse", help="analyse MCAP flight logs (hover score, controller, link, summary)",
                       description="Offline analysis of MCAP flight logs recorded by gcs.")
    p.add_argument("files", nargs="+", type=Path, metavar="FILE", help="MCAP recordings (finished or truncated)")
    p.add_argument("--objective", type=parse_objective, metavar="E,N,U", default=None,
                   help="objective point, m ENU (default: last objective event, else 1,1,1)")
    p.add_argument("--window", type=parse_window, metavar="T0:T1", default=None,
                   help="hover window, s of vehicle time (default: the gust seen in WIND_COV, else all)")
    p.add_argument("--json", metavar="PATH", default=None, help="write the JSON report to PATH ('-' = stdout)")
    p.add_argument("--plot", metavar="DIR", type=Path, default=None, help="write PNG figures into DIR")
    p.set_defaults(func=run, parser=p)


def _load(path: Path, stderr: IO[str]) -> Any:
    """Load one flight, with a transient rich progress bar on a TTY stderr for files of 16 MiB or more."""
    from gcs.analysis.load import load_flight

    if not stderr.isatty() or path.stat().st_size < PROGRESS_MIN_BYTES:
        return load_flight(path)
    from rich.console import Console
    from rich.progress import Progress

    with Progress(console=Console(file=stderr), transient=True) as progress:
        return load_flight(path, wrap=lambda f, size: progress.wrap_file(f, total=size,
                                                                        description=f"reading {path.name}"))


def _fail(message: str) -> int:
    print(f"gcs analyse: error: {message}", file=sys.stderr)
    return 2


def _check_outputs(args: argparse.Namespace) -> str | None:
    if args.plot is not None and args.plot.exists() and not args.plot.is_dir():
        return f"--plot: {args.plot} is not a directory"
    if args.json not in (None, "-") and not Path(args.json).parent.is_dir():
        return f"--json: directory {Path(args.json).parent} does not exist"
    return None


def run(args: argparse.Namespace) -> int:
    """Analyse every file; exit status 0, or 2 on bad input (one line on stderr)."""
    from gcs.analysis.errors import AnalysisError
    from gcs.analysis.report import analyse_flight
    from gcs.recorder.reader import RecordingReadError

    problem = _check_outputs(args)
    if problem is not None:
        return _fail(problem)
    done = []
    for path in args.files:
        if not path.is_file():
            return _fail(f"{path}: no such file")
        try:
            flight = _load(path, sys.stderr)
            done.append((flight, analyse_flight(flight, objective=args.objective, window=args.window)))
        except (AnalysisError, RecordingReadError) as exc:
            return _fail(" ".join(str(exc).split()) or type(exc).__name__)
        except OSError as exc:
            return _fail(f"{path}: {exc.strerror or exc}")
    _outputs(args, done)
    return 0


def _outputs(args: argparse.Namespace, done: list[Any]) -> None:
    from gcs.analysis.report import render_text

    info = sys.stderr if args.json == "-" else sys.stdout
    if args.json != "-":
        print("\n\n".join(render_text(r) for _f, r in done))
    if args.json is not None:
        _write_json(args.json, [r for _f, r in done])
    if args.plot is not None:
        from gcs.analysis.plots import write_plots

        args.plot.mkdir(parents=True, exist_ok=True)
        for k, (flight, r) in enumerate(done):
            prefix = f"{k}_{Path(r.path).stem}" if len(done) > 1 else Path(r.path).stem
            for png in write_plots(flight, r, args.plot, prefix=prefix):
                print(f"wrote {png}", file=info)


def _write_json(target: str, reports: list[Any]) -> None:
    import json

    from gcs.recorder.schemas import json_safe

    text = json.dumps({"files": [json_safe(r.to_dict()) for r in reports]}, indent=2, allow_nan=False)
    if target == "-":
        sys.stdout.write(text + "\n")
    else:
        Path(target).write_text(text + "\n")
