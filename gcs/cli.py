"""Command line of ``gcs``: ``gcs tui [--connect URL] [--sim] [--record PATH] [--signing-key FILE |
--signing-passphrase TEXT] [--forward URL ...] [--replay FILE.mcap [--rate X]]`` and the subcommands of
``SUBCOMMANDS``.

Each module in ``SUBCOMMANDS`` has ``register(sub)``: it adds its parser to the subparsers ``sub`` (built
with one-line errors) and sets ``func=run`` where ``run(args) -> int`` is the exit status. Modules keep
their heavy imports inside ``run`` so that ``gcs --help`` stays fast.
Bad arguments print one line to stderr and exit 2. A closed stdout (``gcs analyse F | head -1``) ends the
command quietly (exit 0).
"""

from __future__ import annotations

import argparse
import importlib
import sys
from pathlib import Path
from typing import NoReturn

from gcs.share_cli import add_share_args, check_forward, check_replay
from gcs.signing_cli import SigningError, add_signing_args, key_from_args
from link.errors import TransportError
from link.transport import parse_url

DEFAULT_URL = "udpin://0.0.0.0:14550"

#: Modules that each register one subcommand (see the module docstring).
SUBCOMMANDS: tuple[str, ...] = (
    "gcs.analysis.cli",  # gcs analyse
    "gcs.convert.cli",  # gcs convert
    "gcs.experiment",  # gcs experiment
    "gcs.files.cli_params",  # gcs params save|load|diff
    "gcs.files.cli_mission",  # gcs mission save|load|convert
    "gcs.plot.cli",  # gcs plot
)


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (no usage block), exit status 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message}\n")


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog="gcs", description="Ground station for the simulated ASTRL vehicle.")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    tui = sub.add_parser("tui", help="the Textual flight screen")
    tui.add_argument("--connect", metavar="URL", default=None,
                     help=f"MAVLink URL to listen on or connect to (default {DEFAULT_URL})")
    tui.add_argument("--sim", action="store_true",
                     help="start a sim-vehicle subprocess and connect to it (stopped on exit)")
    tui.add_argument("--record", metavar="PATH", type=Path, default=None, help="record the session to MCAP")
    tui.add_argument("--sim-speed", type=float, default=1.0, help=argparse.SUPPRESS)
    add_signing_args(tui, what="sign what we send and drop what fails the check (--sim: the vehicle gets it too)")
    add_share_args(tui)
    tui.set_defaults(func=_run_tui, parser=tui)
    for name in SUBCOMMANDS:
        importlib.import_module(name).register(sub)
    return p


def main(argv: list[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    if args.command is None:
        parser.error("missing command (expected: tui, analyse, convert, experiment, params, mission or plot)")
    try:
        return int(args.func(args))
    except BrokenPipeError:  # `gcs analyse F | head -1`: the reader is gone; end quietly
        _silence_stdout()
        return 0


def _silence_stdout() -> None:
    """Point stdout at /dev/null so that the interpreter's final flush does not fail again."""
    import os

    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError):
        pass


def _run_tui(args: argparse.Namespace) -> int:
    parser = args.parser
    if args.sim and args.connect is not None:
        parser.error("--sim and --connect exclude each other")
    replay, rate = check_replay(args, parser)
    url = DEFAULT_URL if args.connect is None else args.connect
    try:
        parse_url(url)
    except TransportError as exc:
        parser.error(str(exc))
    if args.record is not None and not args.record.parent.is_dir():
        parser.error(f"--record: directory {args.record.parent} does not exist")
    if not args.sim_speed > 0:
        parser.error("--sim-speed must be > 0")
    try:
        key = key_from_args(args)
    except SigningError as exc:
        parser.error(str(exc))
    forward = check_forward(args, parser)

    from gcs.tui import GcsApp

    app = GcsApp(url=url, sim=args.sim, record=args.record, sim_speed=args.sim_speed, signing_key=key,
                 forward=forward, replay=replay, replay_rate=rate)  # type: ignore[arg-type]
    try:
        app.run()
    finally:
        if app.sim is not None:
            app.sim.stop()
    return int(app.return_code or 0)


if __name__ == "__main__":
    sys.exit(main())
