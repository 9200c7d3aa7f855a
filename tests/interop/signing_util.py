"""What the signing interop tests share: keys as the clients derive them, frames packed by pymavlink with any key,
link id and timestamp (or none), and the vehicle's signing counters and reports as a client sees them.

The vehicle's reports (README, "Signing"): NAMED_VALUE_INT ``SIGN_OK``, ``SIGN_UNSIG``, ``SIGN_BAD``, ``SIGN_RPLAY``,
``SIGN_STALE``, ``SIGN_FUTUR`` (cumulative, on change at most once a second and every 10 s) and a STATUSTEXT
"Signing: refused 1 unsigned, 1 bad_signature ... (last SYS/COMP msg ID)" at most every 10 s, each counting the
frames refused since the one before.
"""

from __future__ import annotations

import hashlib
import re
import time
from collections.abc import Iterable
from typing import Any

from link.statustext import StatusTextJoiner
from tests.interop.mavclient import GCS_COMPID, GCS_SYSID, VEH_COMPID, VEH_SYSID, Client, mavlink

SIGNING_EPOCH_UNIX_S = 1_420_070_400  # 2015-01-01, the MAVLink signing epoch; timestamps count 10 us from it
COUNTERS = ("SIGN_OK", "SIGN_UNSIG", "SIGN_BAD", "SIGN_RPLAY", "SIGN_STALE", "SIGN_FUTUR")
REASON_COUNTER = {"unsigned": "SIGN_UNSIG", "bad_signature": "SIGN_BAD", "replay": "SIGN_RPLAY",
                  "stale_stream": "SIGN_STALE", "future": "SIGN_FUTUR"}
REPORT = re.compile(r"^Signing: refused (.+?)(?: \(last (\d+)/(\d+) msg (\d+)\))?$")


def passphrase_key(passphrase: str) -> bytes:
    """The key MAVProxy's ``signing setup``/``signing key`` and QGroundControl derive: SHA-256 of the passphrase."""
    return hashlib.sha256(passphrase.encode("ascii")).digest()


def signing_timestamp(offset_s: float = 0.0) -> int:
    """Now (plus ``offset_s``) in signing units, as MAVProxy's ``get_signing_timestamp`` computes it."""
    return int((time.time() + offset_s - SIGNING_EPOCH_UNIX_S) * 1e5)


def packer(key: bytes | None, *, link_id: int = 0, timestamp: int | None = None,
           sysid: int = GCS_SYSID, compid: int = GCS_COMPID) -> Any:
    """A pymavlink encoder that signs with ``key`` on ``link_id`` from ``timestamp`` (now when None), or not at
    all (``key`` None); ``frame(packer, msg)`` gives the bytes to send."""
    mav = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=compid)
    if key is not None:
        mav.signing.secret_key = key
        mav.signing.sign_outgoing = True
        mav.signing.link_id = link_id
        mav.signing.timestamp = signing_timestamp() if timestamp is None else timestamp
    return mav


def arm_frame(mav: Any, arm: bool = True) -> bytes:
    """COMMAND_LONG COMPONENT_ARM_DISARM to the vehicle, packed (and signed) by ``mav``."""
    msg = mav.command_long_encode(VEH_SYSID, VEH_COMPID, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0,
                                  1.0 if arm else 0.0, 0, 0, 0, 0, 0, 0)
    return bytes(msg.pack(mav))


def request_frame(mav: Any, msg_id: int = mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION) -> bytes:
    """COMMAND_LONG REQUEST_MESSAGE (a harmless command the vehicle ACKs), packed by ``mav``."""
    msg = mav.command_long_encode(VEH_SYSID, VEH_COMPID, mavlink.MAV_CMD_REQUEST_MESSAGE, 0,
                                  float(msg_id), 0, 0, 0, 0, 0, 0)
    return bytes(msg.pack(mav))


def setup_signing_frame(mav: Any, key: bytes, initial_timestamp: int | None = None) -> bytes:
    msg = mav.setup_signing_encode(VEH_SYSID, VEH_COMPID, list(key),
                                   signing_timestamp() if initial_timestamp is None else initial_timestamp)
    return bytes(msg.pack(mav))


def is_signed(msg: Any) -> bool:
    return bool(msg.get_header().incompat_flags & mavlink.MAVLINK_IFLAG_SIGNED)


class Watch:
    """Book-keeps, on a Client, the vehicle's latest signing counters and its rejection reports."""

    def __init__(self, client: Client) -> None:
        self.client = client
        self.counters: dict[str, int] = {}
        self.reports: list[str] = []
        self._joiner = StatusTextJoiner()  # a report longer than 50 characters comes in chunks
        client.hooks.append(self._see)

    def _see(self, msg: Any) -> None:
        kind = msg.get_type()
        if kind == "NAMED_VALUE_INT" and msg.name in COUNTERS:
            self.counters[msg.name] = int(msg.value)
        elif kind == "STATUSTEXT":
            text = self._joiner.feed(msg, (msg.get_srcSystem(), msg.get_srcComponent()))
            if text is not None and text.startswith("Signing: refused"):
                self.reports.append(text)

    def reported(self) -> dict[str, int]:
        """Per counter name, the refusals the STATUSTEXT reports added up."""
        total = dict.fromkeys(REASON_COUNTER.values(), 0)
        for text in self.reports:
            m = REPORT.match(text)
            assert m, f"unexpected signing report {text!r}"
            for part in m[1].split(", "):
                n, reason = part.split(" ", 1)
                total[REASON_COUNTER[reason]] += int(n)
        return total

    def wait_counters(self, want: dict[str, int], timeout: float = 5.0) -> dict[str, int]:
        """Read until every counter in ``want`` has exactly that value (or the wall deadline)."""
        self.client.wait_for("NAMED_VALUE_INT",
                             lambda _m: all(self.counters.get(k) == v for k, v in want.items()), timeout)
        return dict(self.counters)

    def wait_reported(self, want: dict[str, int], timeout: float = 15.0) -> dict[str, int]:
        """Read until the STATUSTEXT reports add up to ``want`` (they come at most every 10 s)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if all(self.reported()[k] == v for k, v in want.items()):
                break
            self.client.recv()
        return self.reported()


def acks_for(client: Client, command: int, since: int) -> list[Any]:
    """The COMMAND_ACKs for ``command`` the client has seen since index ``since`` of ``client.acks``."""
    return [a for a in client.acks[since:] if a.command == command]


def no_ack(client: Client, frames: Iterable[bytes], command: int, wait_s: float = 1.5) -> list[Any]:
    """Send ``frames`` as they are, read for ``wait_s`` s, and return the ACKs for ``command`` that came."""
    mark = len(client.acks)
    for f in frames:
        client.m.write(f)
    client.pump(wait_s)
    return acks_for(client, command, mark)


def send_and_ack(client: Client, frame: bytes, command: int, timeout: float = 3.0) -> Any | None:
    """Send ``frame``; the first COMMAND_ACK for ``command`` after it, or None."""
    mark = len(client.acks)
    client.m.write(frame)
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        got = acks_for(client, command, mark)
        if got:
            return got[0]
        client.recv()
    return None
