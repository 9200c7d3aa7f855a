"""What ``gcs params`` and ``gcs mission`` share: the connection options and opening the vehicle."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

DEFAULT_URL = "udpin://0.0.0.0:14550"


def add_connect_args(p: argparse.ArgumentParser) -> None:
    from gcs.signing_cli import add_signing_args

    p.add_argument("--connect", metavar="URL", default=DEFAULT_URL,
                   help=f"the vehicle's MAVLink URL (default {DEFAULT_URL})")
    p.add_argument("--timeout", type=float, default=10.0, metavar="S",
                   help="seconds to wait for the vehicle's heartbeat (default 10)")
    add_signing_args(p, what="sign what we send and drop what fails the check")


def check_connect_args(args: argparse.Namespace) -> str | None:
    """One-line reason the connection options are bad, or None; sets ``args.key``."""
    from gcs.signing_cli import SigningError, key_from_args
    from link.errors import TransportError
    from link.transport import parse_url

    try:
        parse_url(args.connect)
    except TransportError as exc:
        return f"--connect: {exc}"
    if not args.timeout > 0:
        return "--timeout must be > 0"
    try:
        args.key = key_from_args(args)
    except SigningError as exc:
        return str(exc)
    return None


async def connect(args: argparse.Namespace) -> Any:
    from gcs.client import Vehicle

    return await Vehicle.connect(args.connect, timeout_s=args.timeout, signing_key=args.key)


def emit_json(target: str, doc: dict[str, Any]) -> None:
    """Write ``doc`` to ``target`` (``-`` = stdout)."""
    text = json.dumps(doc, indent=2, allow_nan=False) + "\n"
    if target == "-":
        sys.stdout.write(text)
    else:
        from gcs.files.errors import write_text_atomic

        write_text_atomic(target, text)


def json_target_problem(target: str | None) -> str | None:
    from pathlib import Path

    if target in (None, "-"):
        return None
    p = Path(target)
    if p.is_dir():
        return f"--json: {p} is a directory"
    if not p.parent.is_dir():
        return f"--json: directory {p.parent} does not exist"
    return None


def fail(parser: argparse.ArgumentParser, message: str) -> int:
    """Bad input: one line on stderr, exit status 2."""
    parser.exit(2, f"{parser.prog}: error: {message}\n")
    return 2  # pragma: no cover (exit raises)
