"""MAVLink 2 signing for our three MAVLink programs (``sim-vehicle``, ``sim-vehicle hil``, ``sim-vehicle
autopilot``): their command-line options, where the key comes from, which links may set it, and keeping its state.

Where the key comes from, in order: ``--signing-key FILE`` or ``--signing-passphrase TEXT`` (fixed: SETUP_SIGNING is
refused, nothing is stored); else the state file (``--signing-state FILE``, default
``$XDG_STATE_HOME/astrl-flight/signing-sysid<N>.json``) that an earlier SETUP_SIGNING over a trusted link left;
else none: unsigned until a SETUP_SIGNING over a trusted link arrives. The state (key and last timestamp) is written
when the key changes, at least once a minute while signing, and at exit (:class:`SigningKeeper`), so the same command
line restarted still signs and still refuses unsigned commands.

Trusted links for SETUP_SIGNING (:class:`TrustedLinks`): by default a serial link and a loopback peer (127.0.0.0/8,
::1), never a network peer; ``--signing-setup-link URL`` (repeatable) names the links that are instead, ``none`` for
no link at all.
"""

from __future__ import annotations

import argparse
import ipaddress
import logging
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from link.dialect import MAVLinkMessage, mav
from link.errors import SigningError
from link.signing_session import COUNTER_NAMES, SigningSession
from link.signing_store import SAVE_EVERY_S, SigningState, default_state_path, load_key
from sim_vehicle.errors import SimVehicleError

log = logging.getLogger(__name__)


def add_signing_args(p: argparse.ArgumentParser, *, links_help: str = "--out") -> None:
    """The signing options of a MAVLink program (``--signing-clear`` is ``sim-vehicle``'s own)."""
    g = p.add_argument_group("MAVLink 2 signing")
    g.add_argument("--signing-key", type=Path, default=None, metavar="FILE",
                   help="sign and require signatures with this key: 32 raw bytes or 64 hex characters, mode 0600")
    g.add_argument("--signing-passphrase", default=None, metavar="TEXT",
                   help="the key is SHA-256 of TEXT (as MAVProxy's `signing setup` and QGroundControl derive it)")
    g.add_argument("--signing-state", type=Path, default=None, metavar="FILE",
                   help="where a key set by SETUP_SIGNING is kept (default "
                   "$XDG_STATE_HOME/astrl-flight/signing-sysid<N>.json)")
    g.add_argument("--signing-setup-link", action="append", default=None, metavar="URL|none",
                   help=f"a link (one of {links_help}) whose peers may set the key by SETUP_SIGNING, repeatable; "
                   "default: serial links and loopback peers, never a network peer; none: no link")


class TrustedLinks:
    """Which (link, peer) may send SETUP_SIGNING: see the module docstring."""

    def __init__(self, urls: Sequence[str] | None, known: Sequence[str]) -> None:
        self.urls: frozenset[str] | None = None
        if urls is not None:
            names = [u for u in urls if u != "none"]
            unknown = [u for u in names if u not in known]
            if unknown:
                raise SimVehicleError(f"--signing-setup-link {unknown[0]!r} is not one of this program's links "
                                      f"({', '.join(known)})")
            self.urls = frozenset(names)

    def trusted(self, url: str, scheme: str, peer: object) -> bool:
        if self.urls is not None:
            return url in self.urls
        if scheme == "serial":
            return True
        if isinstance(peer, tuple) and peer:
            try:
                return ipaddress.ip_address(str(peer[0]).partition("%")[0]).is_loopback
            except ValueError:
                return False
        return False


@dataclass
class SigningKeeper:
    """The session and, when the key is not fixed, the state file it is kept in."""

    session: SigningSession
    state: SigningState | None
    _generation: int = -1
    _next_save_s: float = 0.0

    def poll(self, now_s: float) -> None:
        """Save when the key changed, and at least every SAVE_EVERY_S (monotonic ``now_s``) while signing."""
        if self.state is None:
            return
        changed = self.session.generation != self._generation
        if changed or (self.session.active and now_s >= self._next_save_s):
            self.save()
            self._next_save_s = now_s + SAVE_EVERY_S

    def save(self) -> None:
        if self.state is None:
            return
        self._generation = self.session.generation
        try:
            if self.session.active or self.state.path.exists():
                self.state.save(self.session.key, self.session.timestamp, time.time())
        except OSError as exc:
            log.error("cannot write the signing state %s: %s", self.state.path, exc)


class SigningCounters:
    """The session's counters as NAMED_VALUE_INT ``SIGN_<REASON>``: when one changed (at most once a second) and
    every 10 s, while signing. The vehicle and the bridge send them."""

    def __init__(self, session: SigningSession) -> None:
        self.session = session
        self._sent: tuple[int, ...] | None = None
        self._next_s = -math.inf

    def due(self, wall_s: float, time_boot_ms: int) -> list[MAVLinkMessage]:
        s = self.session
        if not s.active:
            return []
        counts = tuple(s.counts[r] for r in COUNTER_NAMES)
        if wall_s < self._next_s and counts == self._sent:
            return []
        if counts != self._sent and wall_s < self._next_s - 9.0:
            return []
        self._sent = counts
        self._next_s = wall_s + 10.0
        t_ms = time_boot_ms & 0xFFFFFFFF
        return [mav.MAVLink_named_value_int_message(t_ms, n.encode(), min(c, 2**31 - 1))
                for n, c in zip(COUNTER_NAMES.values(), counts, strict=True)]


def keeper_from_args(args: argparse.Namespace, sysid: int, *, state_path: Path | None = None) -> SigningKeeper:
    """The signing session of a program's parsed arguments; ``state_path``: the program's default state file
    (else ``default_state_path(sysid)``). Raises SimVehicleError (one line, exit 2)."""
    try:
        key = load_key(key_file=args.signing_key, passphrase=args.signing_passphrase)
        if key is not None:
            if args.signing_state is not None:
                raise SigningError("--signing-state is for a key set by SETUP_SIGNING; with --signing-key or "
                                   "--signing-passphrase nothing is stored")
            return SigningKeeper(SigningSession(key, fixed=True, clock=time.time), None)
        state = SigningState(args.signing_state or state_path or default_state_path(sysid), sysid)
        stored = state.load()
    except SigningError as exc:
        raise SimVehicleError(str(exc)) from None
    keeper = SigningKeeper(SigningSession(clock=time.time), state)
    if stored is not None:
        keeper.session.set_key(*stored)
        log.warning("signing with the key %s from %s (sim-vehicle --signing-clear removes it)",
                    keeper.session.key_id, state.path)
    keeper._generation = keeper.session.generation  # loaded: nothing new to save yet
    return keeper
