"""The ground station's signing options (``gcs tui``, ``gcs experiment``, ``gcs analyse``): ``--signing-key FILE``
(32 raw bytes or 64 hex characters, mode 0600) or ``--signing-passphrase TEXT`` (the key is SHA-256 of TEXT, as
MAVProxy and QGroundControl derive it), read by ``link.signing_store.load_key``."""

from __future__ import annotations

import argparse
from pathlib import Path

from link.errors import SigningError
from link.signing_store import load_key


def add_signing_args(p: argparse.ArgumentParser, *, what: str) -> None:
    """``--signing-key`` and ``--signing-passphrase``; ``what`` ends their help (what the key is used for)."""
    g = p.add_argument_group("MAVLink 2 signing")
    g.add_argument("--signing-key", type=Path, default=None, metavar="FILE",
                   help=f"the signing key: 32 raw bytes or 64 hex characters, mode 0600; {what}")
    g.add_argument("--signing-passphrase", default=None, metavar="TEXT",
                   help="the key is SHA-256 of TEXT (MAVProxy's `signing setup`, QGroundControl); TEXT is visible "
                        "to other users in ps: prefer --signing-key")


def key_from_args(args: argparse.Namespace) -> bytes | None:
    """The key of the parsed options, or None. Raises SigningError (one line)."""
    return load_key(key_file=args.signing_key, passphrase=args.signing_passphrase)


__all__ = ["SigningError", "add_signing_args", "key_from_args"]
