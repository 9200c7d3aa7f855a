"""``gcs analyse FILE... [--objective E,N,U] [--window T0:T1] [--json PATH|-] [--plot DIR] [--signing-key FILE]``.

Text report on stdout (unless ``--json -``), JSON and PNGs on request. A directory stands for the ``*.mcap``
files in it. Each input that cannot be analysed (missing, unreadable, not a regular file, a directory without
``*.mcap``, not MCAP, no position data, a window outside the flight) gets one ``gcs analyse: error: ...`` line
on stderr and the others are still analysed; exit 0 when all were, 1 when some were, 2 when none was (and for
a malformed option). A truncated file, or one with undecodable or malformed messages, is analysed and the
report has a ``recovered: ...`` line that says what was skipped (on stderr with ``--json -``).

``--workers N``, ``--scheduler ADDR`` or ``--summary PATH.parquet`` analyse the files on Dask, one task per file
(``gcs.analysis.cluster``), and add the per-law comparison table (``gcs.analysis.fleet``); without them the files
are analysed one after the other in this process, as before. A glob (quoted, ``'logs/*.mcap'``) is expanded here.

Ctrl+C (SIGINT) stops the analysis (on Dask: cancels the tasks and ends the local workers), writes nothing and
exits with 130 after one ``gcs analyse: interrupted: ...`` line on stderr; also when started with SIGINT ignored
(a shell's background job), as ``sim-vehicle campaign``.
"""

from __future__ import annotations

import argparse
import glob
import logging
import math
import signal
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

PROGRESS_MIN_BYTES = 16 * 1024 * 1024
EXIT_INTERRUPTED = 130

log = logging.getLogger(__name__)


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


def parse_workers(text: str) -> int:
    """``"N"`` -> a worker count N >= 1. Raises argparse.ArgumentTypeError."""
    try:
        n = int(text)
    except ValueError:
        n = 0
    if n < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number of workers >= 1, got {text!r}")
    return n


def register(sub: Any) -> None:
    """Add the ``analyse`` subparser to ``gcs``'s subparsers (``func=run``)."""
    p = sub.add_parser("analyse", help="analyse MCAP flight logs (hover score, controller, link, summary)",
                       description="Offline analysis of MCAP flight logs recorded by gcs.")
    p.add_argument("files", nargs="+", type=Path, metavar="FILE",
                   help="MCAP recordings (finished or truncated), directories of them (*.mcap), or globs")
    p.add_argument("--objective", type=parse_objective, metavar="E,N,U", default=None,
                   help="objective point, m ENU (default: last objective event, else 1,1,1)")
    p.add_argument("--window", type=parse_window, metavar="T0:T1", default=None,
                   help="hover window, s of vehicle time (default: the gust seen in WIND_COV, else all)")
    p.add_argument("--json", metavar="PATH", default=None, help="write the JSON report to PATH ('-' = stdout)")
    p.add_argument("--plot", metavar="DIR", type=Path, default=None, help="write PNG figures into DIR")
    p.add_argument("--summary", metavar="PATH", type=Path, default=None,
                   help="write one row per file to this parquet file (analyses on Dask)")
    p.add_argument("--workers", metavar="N", type=parse_workers, default=None,
                   help="analyse on a local Dask cluster of N worker processes (default: the core count)")
    p.add_argument("--scheduler", metavar="ADDR", default=None,
                   help="analyse on the Dask cluster of this scheduler (tcp://host:8786)")
    from gcs.signing_cli import add_signing_args

    add_signing_args(p, what="verify every received frame's signature offline (in this process only)")
    p.set_defaults(func=run, parser=p)


def _load(path: Path, stderr: IO[str], signing_key: bytes | None = None) -> Any:
    """Load one flight, with a transient rich progress bar on a TTY stderr for files of 16 MiB or more."""
    from gcs.analysis.load import load_flight

    if not stderr.isatty() or path.stat().st_size < PROGRESS_MIN_BYTES:
        return load_flight(path, signing_key=signing_key)
    from rich.console import Console
    from rich.progress import Progress

    with Progress(console=Console(file=stderr), transient=True) as progress:
        return load_flight(path, signing_key=signing_key,
                           wrap=lambda f, size: progress.wrap_file(f, total=size, description=f"reading {path.name}"))


def _fail(message: str) -> int:
    print(f"gcs analyse: error: {message}", file=sys.stderr)
    return 2


def _check_outputs(args: argparse.Namespace) -> str | None:
    if args.plot is not None and args.plot.exists() and not args.plot.is_dir():
        return f"--plot: {args.plot} is not a directory"
    if args.json not in (None, "-") and not Path(args.json).parent.is_dir():
        return f"--json: directory {Path(args.json).parent} does not exist"
    if args.summary is not None and not args.summary.parent.is_dir():
        return f"--summary: directory {args.summary.parent} does not exist"
    if args.summary is not None and args.summary.is_dir():
        return f"--summary: {args.summary} is a directory"
    if args.workers is not None and args.scheduler is not None:
        return "--workers is for the local cluster; with --scheduler the cluster has its own workers"
    from gcs.signing_cli import SigningError, key_from_args

    try:
        args.key = key_from_args(args)
    except SigningError as exc:
        return str(exc)
    if args.key is not None and (args.summary is not None or args.workers is not None or args.scheduler is not None):
        return ("--signing-key/--signing-passphrase verify in this process only (the key is not sent to Dask "
                "workers): leave out --summary, --workers and --scheduler")
    return None


def _expand(path: Path) -> tuple[list[Path], str | None]:
    """(files, None) for one input (a directory: its ``*.mcap`` files, sorted; a glob that names no existing path:
    what it matches, sorted, directories expanded), or ([], the error)."""
    text = str(path)
    if glob.has_magic(text) and not path.exists():
        matches = sorted(glob.glob(text))
        if not matches:
            return [], f"{path}: no file matches"
        found: list[Path] = []
        for m in matches:
            got, _error = _expand(Path(m))
            found += [p for p in got if p not in found]
        return (found, None) if found else ([], f"{path}: matches no *.mcap file")
    try:
        if path.is_dir():
            found = sorted(p for p in path.glob("*.mcap") if p.is_file())
            return (found, None) if found else ([], f"{path}: a directory without *.mcap files")
        if not path.exists():
            return [], f"{path}: no such file or directory"
        if not path.is_file():
            return [], f"{path}: not a regular file"
    except OSError as exc:
        return [], f"{path}: {exc.strerror or exc}"
    return [path], None


def _analyse_one(path: Path, args: argparse.Namespace) -> tuple[Any, str | None]:
    """((flight, report), None) or (None, the error line's message)."""
    return analyse_path(path, objective=args.objective, window=args.window, signing_key=getattr(args, "key", None))


def analyse_path(path: Path, *, objective: Any = None, window: Any = None,
                 signing_key: bytes | None = None) -> tuple[Any, str | None]:
    """((flight, report), None) or (None, the error line's message): one file, never an exception."""
    from gcs.analysis.errors import AnalysisError
    from gcs.analysis.report import analyse_flight
    from gcs.recorder.reader import RecordingReadError

    try:
        with open(path, "rb"):  # unreadable: say so before anything else
            pass
        flight = _load(path, sys.stderr, signing_key)
        return (flight, analyse_flight(flight, objective=objective, window=window)), None
    except (AnalysisError, RecordingReadError) as exc:
        return None, " ".join(str(exc).split()) or type(exc).__name__
    except OSError as exc:
        return None, f"{path}: {exc.strerror or exc}"
    except MemoryError:
        return None, f"{path}: out of memory reading it"
    except Exception as exc:  # a file damaged in a way no check foresaw: one line, never a traceback
        log.debug("analysing %s failed", path, exc_info=True)
        return None, f"{path}: cannot be analysed ({type(exc).__name__}: {' '.join(str(exc).split())[:200]})"


@dataclass
class Count:
    """How far a run got, for the line after Ctrl+C: files analysed (or failed) of ``total`` (None: not known
    yet), and whether the outputs were being written."""

    done: int = 0
    total: int | None = None
    writing: bool = False

    def interrupted_line(self) -> str:
        if self.writing:
            return "gcs analyse: interrupted while writing the outputs; they may be incomplete"
        of = "" if self.total is None else f" of {self.total}"
        return f"gcs analyse: interrupted: {self.done}{of} files analysed; no report, JSON or summary written"


def run(args: argparse.Namespace) -> int:
    """Analyse every input; exit status 0 (all analysed), 1 (some), 2 (none, or a bad option), 130 (Ctrl+C)."""
    problem = _check_outputs(args)
    if problem is not None:
        return _fail(problem)
    count = Count()
    try:  # Ctrl+C raises KeyboardInterrupt also where SIGINT was ignored at start (a background job)
        previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    except ValueError:  # not the main thread (an embedding caller): its own handling stays
        previous = None
    try:
        if args.summary is not None or args.workers is not None or args.scheduler is not None:
            from gcs.analysis.fleet_cli import run_fleet

            return run_fleet(args, count)
        return _run_here(args, count)
    except KeyboardInterrupt:
        print(("\n" if sys.stderr.isatty() else "") + count.interrupted_line(), file=sys.stderr)
        return EXIT_INTERRUPTED
    finally:
        if previous is not None:
            signal.signal(signal.SIGINT, previous)


def _run_here(args: argparse.Namespace, count: Count) -> int:
    """The files one after the other in this process."""
    done, failed = [], 0
    for given in args.files:
        files, error = _expand(given)
        if error is not None:
            failed += _fail(error) // 2
        for path in files:
            got, error = _analyse_one(path, args)
            count.done += 1
            if error is not None:
                failed += _fail(error) // 2
            else:
                done.append(got)
    if not done:
        return 2
    count.writing = True
    _outputs(args, done)
    return 1 if failed else 0


def print_reports(args: argparse.Namespace, reports: list[Any]) -> None:
    """The text reports on stdout, or with ``--json -`` only their ``recovered:`` lines, as warnings on stderr."""
    from gcs.analysis.report import render_text

    if args.json != "-":
        print("\n\n".join(render_text(r) for r in reports))
    else:
        for r in reports:
            for line in render_text(r).splitlines():
                if line.startswith("recovered:"):
                    print(f"gcs analyse: warning: {r.path}: {line}", file=sys.stderr)


def _outputs(args: argparse.Namespace, done: list[Any]) -> None:
    from gcs.analysis.compare import comparison, render_comparison

    info = sys.stderr if args.json == "-" else sys.stdout
    reports = [r for _f, r in done]
    print_reports(args, reports)
    table = comparison(reports)
    if table is not None:
        print(("\n" if info is sys.stdout else "") + render_comparison(table), file=info)
    if args.json is not None:
        write_json(args.json, reports, None if table is None else {"comparison": table})
    if args.plot is not None:
        from gcs.analysis.plots import write_plots

        args.plot.mkdir(parents=True, exist_ok=True)
        for k, (flight, r) in enumerate(done):
            prefix = f"{k}_{Path(r.path).stem}" if len(done) > 1 else Path(r.path).stem
            for png in write_plots(flight, r, args.plot, prefix=prefix):
                print(f"wrote {png}", file=info)


def write_json(target: str, reports: list[Any], extra: dict[str, Any] | None = None) -> None:
    """``{"files": [report.to_dict(), ...], **extra}`` to ``target`` ('-' = stdout)."""
    import json

    from gcs.recorder.schemas import json_safe

    doc = {"files": [json_safe(r.to_dict()) for r in reports], **{k: json_safe(v) for k, v in (extra or {}).items()}}
    text = json.dumps(doc, indent=2, allow_nan=False)
    if target == "-":
        sys.stdout.write(text + "\n")
    else:
        Path(target).write_text(text + "\n")
