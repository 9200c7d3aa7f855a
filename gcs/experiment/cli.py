"""``gcs experiment [--laws csmc,tsta,astrl] [--objective E,N,U] [--gust MIN:MAX] [--duration S] [--speed X]
[--seed N] [--preset NAME|FILE] [--out DIR] [--json PATH] [--plot DIR] [--connect URL]
[--signing-key FILE | --signing-passphrase TEXT]``.

Exit status: 0 when every law flew and scored; 1 when at least one law failed (the table says why, the
others still ran); 2 with one line on stderr for bad arguments (nothing flies), also when the first vehicle
refuses its arguments (a preset it cannot use); 130 after Ctrl+C (vehicles stopped, files closed and readable).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import sys
from asyncio import CancelledError
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from link.profile import LAW_NAMES, GustCommand, GustError

DEFAULT_LAWS = "csmc,tsta,astrl"
PROG = "gcs experiment"
DEFAULT_SPEED = 10.0  # x real time, the vehicles gcs experiment starts
DEFAULT_SEED = 0


def parse_laws(text: str) -> tuple[str, ...]:
    names = tuple(s.strip().lower() for s in text.split(","))
    bad = [n for n in names if n not in LAW_NAMES]
    if bad or not names:
        raise argparse.ArgumentTypeError(f"unknown law {','.join(bad)!r} in {text!r}; choose from "
                                         f"{', '.join(LAW_NAMES)}")
    if len(set(names)) != len(names):
        raise argparse.ArgumentTypeError(f"a law is listed twice in {text!r}")
    return names


def parse_objective(text: str) -> tuple[float, float, float]:
    from gcs.analysis.cli import parse_objective as parse

    e, n, u = parse(text)
    if not 0.3 <= u <= 100.0:
        raise argparse.ArgumentTypeError(f"objective height U must be 0.3 .. 100 m (a takeoff height), "
                                         f"got {u:g}")
    return e, n, u


def parse_gust(text: str) -> tuple[float, float]:
    """``MIN:MAX`` m/s within the gust limits of ``link.profile.GustCommand`` (the one validation)."""
    parts = text.split(":")
    try:
        vals = tuple(float(p) for p in parts)
    except ValueError:
        vals = ()
    if len(vals) != 2:
        raise argparse.ArgumentTypeError(f"expected MIN:MAX m/s, got {text!r}")
    try:
        GustCommand(vals[0], vals[1], 0.0)
    except GustError as exc:
        raise argparse.ArgumentTypeError(f"{exc} (MIN:MAX {text!r})") from None
    if not vals[1] > 0.5:
        raise argparse.ArgumentTypeError(f"gust MAX must be above 0.5 m/s (the gust window's threshold), "
                                         f"got {text!r}")
    return vals[0], vals[1]


def _positive(what: str) -> Any:
    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            v = math.nan
        if not (math.isfinite(v) and v > 0):
            raise argparse.ArgumentTypeError(f"{what} must be a number > 0, got {text!r}")
        return v

    return parse


def parse_seed(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        v = -1
    if v < 0:
        raise argparse.ArgumentTypeError(f"seed must be a non-negative integer, got {text!r}")
    return v


def parse_preset(text: str) -> str:
    """``--preset NAME|FILE``: an existing path must be a readable JSON object (a preset file; returned as an
    absolute path, as the vehicles get it); anything else is a preset name, which the vehicle checks (it refuses
    an unknown one at start). gcs does not read the gains: that is the vehicle's (sim_vehicle.presets)."""
    path = Path(text)
    try:
        exists = bool(text) and path.exists()
    except OSError:
        exists = False
    if not exists:
        if not text.strip():
            raise argparse.ArgumentTypeError("expected a preset name or a preset file, got ''")
        return text
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise argparse.ArgumentTypeError(f"preset file {text}: {exc.strerror or exc}") from None
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
        raise argparse.ArgumentTypeError(f"preset file {text}: not JSON ({exc})") from None
    if not isinstance(doc, dict):
        raise argparse.ArgumentTypeError(f"preset file {text}: not a JSON object (a preset file is "
                                         '{"format": ..., "laws": {law: gains}})')
    return str(path.resolve())


def parse_url(text: str) -> str:
    from link.errors import TransportError
    from link.transport import parse_url as parse

    try:
        parse(text)
    except TransportError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return text


def register(sub: Any) -> None:
    """Add the ``experiment`` subparser to ``gcs``'s subparsers (``func=run``)."""
    p = sub.add_parser("experiment", help="fly the paper's Experiment I per law over MAVLink and compare",
                       description="Experiment I end to end over MAVLink: per law a seeded sim-vehicle "
                                   "(--preset, default default), takeoff, goto the objective, settle, gust, land, one "
                                   "MCAP per law; then the hover scores side by side.")
    p.add_argument("--laws", type=parse_laws, default=parse_laws(DEFAULT_LAWS), metavar="L[,L...]",
                   help=f"control laws to fly, of {', '.join(LAW_NAMES)} (default {DEFAULT_LAWS})")
    p.add_argument("--objective", type=parse_objective, default=(1.0, 1.0, 1.0), metavar="E,N,U",
                   help="objective point, m ENU from home (default 1,1,1)")
    p.add_argument("--gust", type=parse_gust, default=(3.0, 5.0), metavar="MIN:MAX",
                   help="gust speed range, m/s, from 225° (toward +x,+y) (default 3:5)")
    p.add_argument("--duration", type=_positive("duration"), default=25.0, metavar="S",
                   help="gust duration, s of vehicle time (default 25)")
    p.add_argument("--speed", type=_positive("speed"), default=None, metavar="X",
                   help="vehicle speed, x real time (default 10; 1 = real time; not with --connect)")
    p.add_argument("--seed", type=parse_seed, default=None, metavar="N",
                   help="vehicle seed (default 0; not with --connect)")
    p.add_argument("--preset", type=parse_preset, default=None, metavar="NAME|FILE",
                   help="the vehicles' gains: a preset name or a preset file (default default; not with --connect)")
    p.add_argument("--out", type=Path, default=None, metavar="DIR",
                   help="directory for <law>.mcap (default experiments/<UTC time>/)")
    p.add_argument("--json", type=Path, default=None, metavar="PATH", help="write the results as JSON")
    p.add_argument("--plot", type=Path, default=None, metavar="DIR",
                   help="write Figure 12/13-style PNGs into DIR")
    p.add_argument("--connect", type=parse_url, default=None, metavar="URL",
                   help="fly an already running vehicle at URL instead of starting one per law")
    from gcs.signing_cli import add_signing_args

    add_signing_args(p, what="the link signs and checks, and the vehicles started get the same key")
    p.set_defaults(func=run, parser=p)


def _fail(message: str) -> int:
    print(f"{PROG}: error: {message}", file=sys.stderr)
    return 2


def _check_outputs(args: argparse.Namespace) -> str | None:
    """Check option combinations and create --out (and --plot); None if fine, else the one-line reason."""
    from gcs.signing_cli import SigningError, key_from_args

    try:
        args.key = key_from_args(args)
    except SigningError as exc:
        return str(exc)
    if args.connect is not None:
        given = [opt for opt, v in (("--speed", args.speed), ("--seed", args.seed), ("--preset", args.preset))
                 if v is not None]
        if given:
            return (f"{', '.join(given)} {'is' if len(given) == 1 else 'are'} for the vehicles gcs experiment "
                    "starts; with --connect the running vehicle flies its own speed, seed and gains (set them "
                    "where you start the vehicle)")
    args.speed = DEFAULT_SPEED if args.speed is None else args.speed
    args.seed = DEFAULT_SEED if args.seed is None else args.seed
    if args.out is None:
        args.out = Path("experiments") / datetime.now(UTC).strftime("%Y-%m-%dT%H-%M-%SZ")
    args.created_dirs = []  # removed again if the first vehicle refuses its arguments (nothing flew)
    for opt, d in (("--out", args.out), ("--plot", args.plot)):
        if d is None:
            continue
        try:
            if not d.exists():
                args.created_dirs.append(d)
            d.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            return f"{opt}: cannot create {d}: {exc.strerror or exc}"
    if args.json is not None and args.json.is_dir():
        return f"--json: {args.json} is a directory"
    if args.json is not None and not args.json.parent.is_dir():
        return f"--json: directory {args.json.parent} does not exist"
    return None


def run(args: argparse.Namespace) -> int:
    """Fly, score, print, write. Exit 0 all ok, 1 a law failed, 2 bad arguments, 130 interrupted."""
    from gcs.experiment.telemetry import VehicleRefused

    try:
        problem = _check_outputs(args)
        if problem is not None:
            return _fail(problem)
        return _run(args)
    except VehicleRefused as exc:  # nothing flew; its recording and log are removed (runner.fly_law)
        for d in reversed(args.created_dirs):
            with contextlib.suppress(OSError):
                d.rmdir()  # only if still empty
        return _fail(f"the vehicle refused its arguments: {exc}")
    except (KeyboardInterrupt, CancelledError):  # SIGINT: asyncio.run's or run_experiment's handler
        from gcs.experiment.runner import stop_all

        stop_all()
        if args.connect is None:
            print(f"{PROG}: interrupted; vehicles stopped, recordings closed in {args.out}", file=sys.stderr)
        else:
            print(f"{PROG}: interrupted; the vehicle at {args.connect} was left as it is (if it is flying it "
                  f"holds its position: land it from a ground station), its telemetry rates set back; "
                  f"recordings closed in {args.out}", file=sys.stderr)
        return 130


def _run(args: argparse.Namespace) -> int:
    import asyncio

    from gcs.experiment.progress import Progress
    from gcs.experiment.runner import DEFAULT_PRESET, Config, LawResult, run_experiment
    from gcs.experiment.table import best_law, document, render_link, render_table, score_results, write_json

    cfg = Config(laws=args.laws, objective_enu_m=args.objective, gust_min_m_s=args.gust[0],
                 gust_max_m_s=args.gust[1], duration_s=args.duration, speed=args.speed, seed=args.seed,
                 out=args.out, connect=args.connect, preset=args.preset or DEFAULT_PRESET, signing_key=args.key)
    results: list[LawResult] = []
    with Progress(cfg.laws) as progress:
        asyncio.run(run_experiment(cfg, progress, results))
    scored = score_results(results, cfg.duration_s)
    print(render_table(results))
    for line in render_link(results):
        print(line)
    for r in results:
        for w in r.warnings:
            print(f"warning: {r.law}: {w}")
    best = best_law(results)
    if best is not None:
        print(f"lowest rms_3d_m: {best}")
    for r in results:
        print(f"{r.law}: {r.file}")
    if args.json is not None:
        write_json(args.json, document(cfg, results))
        print(f"wrote {args.json}")
    if args.plot is not None and scored:
        from gcs.experiment.plots import write_plots

        for png in write_plots(scored, cfg, args.plot):
            print(f"wrote {png}")
    return 0 if all(r.status == "ok" for r in results) else 1
