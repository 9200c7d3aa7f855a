"""``gcs tui``'s ``--forward URL`` (repeatable) and ``--replay FILE.mcap [--rate X]``: arguments and their checks.

Every check runs before the TUI starts: a forward URL that does not parse or whose output cannot be opened (a
port in use, no such serial device), ``--replay`` with ``--connect``, ``--sim``, ``--forward``, ``--record`` or a
signing key, a replay file that is missing or not a readable MCAP recording (or holds no received frame), and a
``--rate`` that is not a finite number > 0 each print one ``gcs tui: error: …`` line and exit 2.
"""

from __future__ import annotations

import argparse
import asyncio
import math
from pathlib import Path

from link.errors import TransportError


def add_share_args(tui: argparse.ArgumentParser) -> None:
    tui.add_argument("--forward", metavar="URL", action="append", default=[],
                     help="share the link: forward every frame to URL and its answers to the vehicle (repeatable;"
                          " e.g. udpout://127.0.0.1:14551 for a MAVSDK script or QGroundControl)")
    tui.add_argument("--replay", metavar="FILE.mcap", type=Path, default=None,
                     help="replay a recording instead of a link (nothing is sent)")
    tui.add_argument("--rate", metavar="X", type=float, default=None, help="replay rate (default 1: real time)")


async def _probe(urls: list[str]) -> None:
    from gcs.client.forward import Forwarder

    fwd = await Forwarder.open(urls, lambda data: None)
    await fwd.close()


def check_forward(args: argparse.Namespace, parser: argparse.ArgumentParser) -> tuple[str, ...]:
    """The forward URLs, each opened once (and closed) to prove it can be; parser.error otherwise."""
    urls = list(args.forward)
    if urls:
        try:
            asyncio.run(_probe(urls))
        except TransportError as exc:
            parser.error(f"--{exc}")
    return tuple(urls)


def check_replay(args: argparse.Namespace, parser: argparse.ArgumentParser) -> tuple[object | None, float]:
    """(the loaded ``ReplaySource`` or None, the rate); parser.error for a bad combination, file or rate."""
    if args.replay is None:
        if args.rate is not None:
            parser.error("--rate needs --replay")
        return None, 1.0
    for flag, given in (("--connect", args.connect is not None), ("--sim", args.sim), ("--forward", args.forward),
                        ("--record", args.record is not None),
                        ("--signing-key/--signing-passphrase", getattr(args, "signing_key", None) is not None
                         or getattr(args, "signing_passphrase", None) is not None)):
        if given:
            parser.error(f"--replay and {flag} exclude each other (a replay reads a file and sends nothing)")
    rate = 1.0 if args.rate is None else args.rate
    if not (math.isfinite(rate) and rate > 0):
        parser.error(f"--rate must be a finite number > 0, got {rate!r}")
    from gcs.client.replay import ReplayFileError, ReplaySource

    try:
        source = ReplaySource.load(args.replay)
    except ReplayFileError as exc:
        parser.error(f"--replay: {exc}")
    return source, rate
