"""Command line of ``sim-vehicle`` (argv is read here only, then passed down)."""

from __future__ import annotations

import argparse
import importlib
import logging
import math
import os
import sys
from pathlib import Path

from controllers.errors import ControllerError
from controllers.params import LAW_NAMES
from controllers.presets import PRESET_NAMES
from sim_vehicle.errors import SimVehicleError
from sim_vehicle.presets import preset_arg

EXIT_USAGE = 2


class _Parser(argparse.ArgumentParser):
    """argparse that reports a usage error in one line and exits with 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message}\n")


def _laws(text: str) -> tuple[str, ...]:
    names = tuple(LAW_NAMES) if text == "all" else tuple(s.strip() for s in text.split(",") if s.strip())
    bad = [n for n in names if n not in LAW_NAMES]
    if bad or not names:
        raise argparse.ArgumentTypeError(f"unknown law {','.join(bad) or text!r}; "
                                         f"choose from {', '.join(LAW_NAMES)} or all")
    return names


def _duration(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"duration must be a number of seconds, got {text!r}") from None
    if not (math.isfinite(v) and v > 0.0):
        raise argparse.ArgumentTypeError(f"duration must be a positive number of seconds, got {text}")
    return v


def _seed(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"seed must be a non-negative integer, got {text!r}") from None
    if v < 0:
        raise argparse.ArgumentTypeError(f"seed must be a non-negative integer, got {v}")
    return v


def _speed(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"speed must be a number (0 = as fast as possible), got {text!r}") from None
    if not (math.isfinite(v) and v >= 0.0):
        raise argparse.ArgumentTypeError(f"speed must be >= 0 (0 = as fast as possible), got {text}")
    return v


def _home(text: str) -> tuple[float, float, float]:
    try:
        lat, lon, alt = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"home must be LAT,LON,ALT in degrees and metres, got {text!r}") from None
    if not (all(math.isfinite(v) for v in (lat, lon, alt)) and -90 <= lat <= 90 and -180 <= lon <= 180):
        raise argparse.ArgumentTypeError(f"home out of range: {text}")
    return lat, lon, alt


def _url(text: str) -> str:
    from link.errors import TransportError
    from link.transport import parse_url

    try:
        parse_url(text)
    except TransportError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return text


def _url_of(*schemes: str):  # noqa: ANN202 - an argparse type
    """An argparse type: a link URL whose scheme is one of ``schemes``."""

    def check(text: str) -> str:
        from link.transport import parse_url

        url = _url(text)
        scheme = parse_url(url).scheme
        if scheme not in schemes:
            raise argparse.ArgumentTypeError(f"{text!r}: a {scheme}:// link cannot be used here; use "
                                             + " or ".join(f"{s}://" for s in schemes))
        return url

    return check


def _models(text: str) -> tuple:  # type: ignore[type-arg]  # tuple[ModelSpec, ...]; heavy import only when given
    from sim_vehicle.paper.sim1_models import parse_models

    try:
        return parse_models(text)
    except SimVehicleError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _one_law(text: str) -> str:
    if text not in LAW_NAMES:
        raise argparse.ArgumentTypeError(f"unknown law {text!r}; choose from {', '.join(LAW_NAMES)}")
    return text


#: Modules that each register one more subcommand: ``register(sub)`` adds its parser to the subparsers
#: ``sub`` and sets ``func=run`` (``run(args) -> int``, heavy imports inside).
SUBCOMMANDS: tuple[str, ...] = (
    "sim_vehicle.hil.simulator.cli",  # sim-vehicle hil
    "sim_vehicle.hil.fc.cli",  # sim-vehicle autopilot
    "sim_vehicle.campaign.cli",  # sim-vehicle campaign
    "sim_vehicle.tune.cli",  # sim-vehicle tune
)


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="sim-vehicle", description="Simulated Parrot-Mambo quadrotor with the paper's controllers. "
                "Without a sub-command: the MAVLink 2 vehicle (PX4 profile, sysid 1, compid 1).")
    p.add_argument("--law", type=_one_law, default="astrl", help="control law at start (default astrl)")
    p.add_argument("--preset", type=preset_arg, default="default", metavar="NAME|FILE",
                   help=f"gain set: {', '.join(PRESET_NAMES)} or a preset file (default: default)")
    p.add_argument("--out", type=_url, action="append", default=None, metavar="URL",
                   help="output link, repeatable; replaces udpout://127.0.0.1:14550 and udpout://127.0.0.1:14540")
    p.add_argument("--speed", type=_speed, default=1.0, help="simulation speed, x real time (0 = as fast as possible)")
    p.add_argument("--seed", type=_seed, default=0, help="random seed for noise and wind (default 0)")
    p.add_argument("--home", type=_home, default=None, metavar="LAT,LON,ALT",
                   help="home position (default 37.2939,126.9754,60)")
    p.add_argument("--no-pack", action="store_true",
                   help="one frame per UDP datagram (default: a tick's telemetry packed into <= 1472 B datagrams)")
    p.add_argument("-v", "--verbose", action="store_true", help="log at INFO level")
    from sim_vehicle.signing import add_signing_args

    add_signing_args(p)
    p.add_argument("--signing-clear", action="store_true",
                   help="delete the signing state (a key set by SETUP_SIGNING) and exit")
    sub = p.add_subparsers(dest="command", parser_class=_Parser)
    r = sub.add_parser("reproduce", help="re-run the paper's Simulation I, II or Experiment I in pure simulation")
    r.add_argument("scenario", choices=("sim1", "sim2", "exp1", "all"), help="a scenario, or all three")
    r.add_argument("--law", type=_laws, default=None,
                   help="law or comma list: csmc, tsta, astrl, pid, all (default: csmc,tsta,astrl)")
    r.add_argument("--preset", type=preset_arg, default=None, metavar="NAME|FILE",
                   help=f"gain set: {', '.join(PRESET_NAMES)} or a preset file (default: paper-sim1 for sim1, "
                   "paper-sim2 for sim2, default for exp1)")
    r.add_argument("--seed", type=_seed, default=0, help="random seed for noise and wind (default 0)")
    r.add_argument("--duration", type=_duration, default=None, help="run length in s (default: the scenario's)")
    r.add_argument("--model", type=_models, action="append", default=None, metavar="NAME[=V][,...]",
                   help="sim1 only: fly Simulation I under these model variants (repeatable or a comma list; "
                   "README 'Simulation I model variants'), each against Table 3")
    r.add_argument("--json", type=Path, default=None, metavar="PATH",
                   help="write the figures as JSON here ('-': stdout, the table then goes to stderr)")
    r.add_argument("--plot", type=Path, default=None, metavar="DIR", help="write one PNG per figure into DIR")
    r.add_argument("--report", type=Path, default=None, metavar="DIR",
                   help="write the reproduction report (DIR/report.md, report.json and the figures beside them)")
    for name in SUBCOMMANDS:
        importlib.import_module(name).register(sub)
    return p


def _check_writable(args: argparse.Namespace) -> None:
    """Fail before simulating when an output cannot be written (SimVehicleError: one line, exit 2)."""
    if args.json is not None and str(args.json) != "-":
        parent = args.json.resolve().parent
        if args.json.is_dir() or not parent.is_dir() or not os.access(parent, os.W_OK):
            raise SimVehicleError(f"cannot write JSON to {args.json}: not a writable file path")
    if args.plot is not None:
        try:
            args.plot.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise SimVehicleError(f"cannot create plot directory {args.plot}: {exc.strerror}") from None
        if not os.access(args.plot, os.W_OK):
            raise SimVehicleError(f"plot directory {args.plot} is not writable")
    if args.report is not None:
        from sim_vehicle.paper.report import check_report_dir

        check_report_dir(args.report)


def _reproduce(args: argparse.Namespace) -> int:
    from sim_vehicle.paper.plots import FIGURES
    from sim_vehicle.paper.reproduce import DEFAULT_LAWS, format_table, reproduce, to_json_text
    from sim_vehicle.paper.scenarios import SCENARIOS

    _check_writable(args)
    laws = args.law or DEFAULT_LAWS
    if args.report is not None or args.scenario == "all":
        from sim_vehicle.paper.report_cli import reproduce_report

        return reproduce_report(args, laws)
    if args.model is not None:
        return _reproduce_models(args, laws)
    doc, runs = reproduce(args.scenario, laws, preset_name=args.preset, seed=args.seed, duration_s=args.duration)
    to_stdout = args.json is not None and str(args.json) == "-"
    print(format_table(doc), file=sys.stderr if to_stdout else sys.stdout)
    if to_stdout:
        sys.stdout.write(to_json_text(doc))
    elif args.json is not None:
        args.json.write_text(to_json_text(doc))
        print(f"wrote {args.json}")
    if args.plot is not None:
        for path in FIGURES[args.scenario](SCENARIOS[args.scenario](), runs, args.plot):
            print(f"wrote {path}", file=sys.stderr if to_stdout else sys.stdout)
    return 0


def check_models(args: argparse.Namespace) -> None:
    """``--model`` is Simulation I's (``all`` includes it)."""
    if args.model is not None and args.scenario not in ("sim1", "all"):
        raise SimVehicleError(f"--model applies to sim1 only (Simulation I's Table 3), not {args.scenario}")


def _reproduce_models(args: argparse.Namespace, laws: tuple[str, ...]) -> int:
    """``reproduce sim1 --model ...``: the Table 3 investigation (sim_vehicle/paper/sim1_table3.py)."""
    from sim_vehicle.paper.plots import FIGURES
    from sim_vehicle.paper.reproduce import to_json_text
    from sim_vehicle.paper.scenarios import SCENARIOS
    from sim_vehicle.paper.sim1_table3 import format_models, reproduce_models

    check_models(args)
    models = tuple(m for group in args.model for m in group)
    doc, runs = reproduce_models(models, laws, preset_name=args.preset, seed=args.seed, duration_s=args.duration)
    to_stdout = args.json is not None and str(args.json) == "-"
    out = sys.stderr if to_stdout else sys.stdout
    print(format_models(doc), file=out)
    if to_stdout:
        sys.stdout.write(to_json_text(doc))
    elif args.json is not None:
        args.json.write_text(to_json_text(doc))
        print(f"wrote {args.json}", file=out)
    if args.plot is not None:
        for label, model_runs in runs.items():
            if any(doc["models"][label]["laws"][r.law]["diverged_at_s"] is not None for r in model_runs):
                print(f"{label}: not drawn (a law diverged)", file=out)
                continue
            sub = args.plot / label
            sub.mkdir(exist_ok=True)
            for path in FIGURES["sim1"](SCENARIOS["sim1"](), model_runs, sub):
                print(f"wrote {path}", file=out)
    return 0


def _vehicle(args: argparse.Namespace) -> int:
    import asyncio

    from controllers._jit import hold
    from link.frames import DEFAULT_HOME
    from link.profile import VEHICLE_SYSID
    from link.signing_store import SigningState, default_state_path
    from sim_vehicle.signing import TrustedLinks, keeper_from_args
    from sim_vehicle.vehicle.core import Vehicle, VehicleConfig
    from sim_vehicle.vehicle.runner import DEFAULT_OUTPUTS, VehicleRunner

    if args.verbose:
        logging.getLogger().setLevel(logging.INFO)
    if args.signing_clear:
        state = SigningState(args.signing_state or default_state_path(VEHICLE_SYSID), VEHICLE_SYSID)
        print(f"removed {state.path}" if state.clear() else f"no signing state at {state.path}")
        return 0
    outputs = tuple(args.out) if args.out else DEFAULT_OUTPUTS
    trusted = TrustedLinks(args.signing_setup_link, outputs)
    keeper = keeper_from_args(args, VEHICLE_SYSID)
    hold()  # no compilation before the first frame is out (VehicleRunner starts them, in a child process)
    vehicle = Vehicle(VehicleConfig(law=args.law, preset=args.preset, seed=args.seed, home=args.home or DEFAULT_HOME),
                      signing=keeper.session)
    runner = VehicleRunner(vehicle, outputs, args.speed, pack_telemetry=not args.no_pack, keeper=keeper,
                           trusted=trusted)
    asyncio.run(runner.run())
    return 0


def main(argv: list[str] | None = None) -> int:
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    parser = build_parser()
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    try:
        if args.command == "reproduce":
            return _reproduce(args)
        if args.command is not None:
            return int(args.func(args))
        return _vehicle(args)
    except (ControllerError, SimVehicleError) as exc:
        # prefixed as argparse prefixes the same command's usage errors: `sim-vehicle campaign: error: ...`
        prog = "sim-vehicle" if args.command is None else f"sim-vehicle {args.command}"
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE


if __name__ == "__main__":
    sys.exit(main())
