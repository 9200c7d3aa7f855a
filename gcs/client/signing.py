"""The ground station's side of MAVLink 2 signing: our session (key, link id), what was received, and a snapshot.

``Vehicle.connect(url, signing_key=KEY)`` gives its codec a ``link.signing_session.SigningSession`` with the key:
every frame we send is signed, and every frame the policy refuses (unsigned, another key, replayed, a stale or
future stream: ``link.signing``) is dropped before the services and the state see it, counted here by reason and
recorded raw with its verdict. Without a key nothing is checked; the frames are still counted as signed or not, so
the user can see that the vehicle signs (and that it will refuse our unsigned commands).

The link id: each connection draws its own at random (0..255, :func:`new_link_id`), so that two of our ground
stations with the same key and the same sysid/compid (255/190) are two streams to the vehicle, not one whose
timestamps interleave and look replayed. Two connections draw the same id with probability 1/256; pass
``signing_link_id=`` to choose one.

Sans-IO: the client feeds frames in; :meth:`SigningMonitor.snapshot` is a frozen :class:`SigningHealth` that a user
interface may read from any thread.
"""

from __future__ import annotations

import dataclasses
import secrets
import time
from collections.abc import Callable
from dataclasses import dataclass, field

from link.codec import Frame
from link.signing import IFLAG_SIGNED, Verdict
from link.signing_session import COUNTER_NAMES, REJECT_REASONS, SigningSession

#: the vehicle's NAMED_VALUE_INT signing counters (``link.signing_session.COUNTER_NAMES``) -> the reason each counts
VEHICLE_COUNTERS: dict[str, str] = {name: reason for reason, name in COUNTER_NAMES.items()}


def new_link_id() -> int:
    """A random signature link id, 0..255 (one per connection: see the module docstring)."""
    return secrets.randbelow(256)


def is_signed(raw: bytes) -> bool:
    """True for a MAVLink 2 frame whose signed flag is set (its signature is not checked here)."""
    return len(raw) >= 3 and raw[0] == 0xFD and bool(raw[2] & IFLAG_SIGNED)


def signature_link_id(raw: bytes) -> int | None:
    """The link id byte of a signed MAVLink 2 frame (13th byte from the end), None when unsigned."""
    return raw[-13] if is_signed(raw) and len(raw) >= 25 else None


@dataclass(frozen=True)
class SigningHealth:
    """What the link's signing looks like now (every count over the whole connection).

    Attributes:
        key_id: the first 8 hex digits of SHA-256(key) (``SigningSession.key_id``; never the key), None without a key.
        link_id: the link id we sign with (None without a key).
        verified: received frames whose signature verified (reason ``ok``); 0 without a key.
        unsigned_allowed: received unsigned frames the policy lets through (RADIO_STATUS).
        rejected: received frames refused and dropped, per reason (``unsigned``, ``bad_signature``, ``replay``,
            ``stale_stream``, ``future``); all 0 without a key.
        last_rejected: ``"unsigned 1/1 msg 76"``: the reason, sender and message id of the last refused frame.
        signed_in, unsigned_in: received frames that carry a signature / do not (with or without a key).
        peer_link_ids: the link ids seen on received signed frames (at most 16, in the order seen).
        vehicle: the vehicle's own counters of what it received (its NAMED_VALUE_INT ``SIGN_*``, by reason:
            ``ok``, ``unsigned``…), empty until it sends them (a vehicle without a key sends none).
    """

    key_id: str | None = None
    link_id: int | None = None
    verified: int = 0
    unsigned_allowed: int = 0
    rejected: dict[str, int] = field(default_factory=dict)
    last_rejected: str | None = None
    signed_in: int = 0
    unsigned_in: int = 0
    peer_link_ids: tuple[int, ...] = ()
    vehicle: dict[str, int] = field(default_factory=dict)

    @property
    def active(self) -> bool:
        """We have a key: we sign and check."""
        return self.key_id is not None

    @property
    def rejected_total(self) -> int:
        return sum(self.rejected.values())


class SigningMonitor:
    """The connection's signing session (or None) and the counts behind :class:`SigningHealth`."""

    MAX_LINK_IDS = 16

    def __init__(self, key: bytes | None, link_id: int | None = None, *,
                 clock: Callable[[], float] = time.time) -> None:
        self.session: SigningSession | None = None
        if key is not None:
            self.session = SigningSession(key, clock=clock, link_id=new_link_id() if link_id is None else link_id)
        self.signed_in = 0
        self.unsigned_in = 0
        self._link_ids: list[int] = []
        self.vehicle: dict[str, int] = {}

    @property
    def active(self) -> bool:
        return self.session is not None and self.session.active

    def verdict(self, frame: Frame) -> str | None:
        """The live verdict of an accepted frame: ``ok`` (signed and verified) or ``unsigned_allowed``; None
        without a key (not verified). The policy accepts a signed frame only when it verified, an unsigned one
        only when it is allow-listed, so that is all an accepted frame can be."""
        self._count(frame.raw)
        if not self.active:
            return None
        return "ok" if is_signed(frame.raw) else "unsigned_allowed"

    def refused(self, frame: Frame, verdict: Verdict) -> str:
        """A frame the policy refused (already counted by the session): its reason."""
        self._count(frame.raw)
        return verdict.reason

    def _count(self, raw: bytes) -> None:
        if is_signed(raw):
            self.signed_in += 1
            lid = signature_link_id(raw)
            if lid is not None and lid not in self._link_ids and len(self._link_ids) < self.MAX_LINK_IDS:
                self._link_ids.append(lid)
        else:
            self.unsigned_in += 1

    def why_silent(self) -> str:
        """What signing says about a connection that found no vehicle: ``" (signing: dropped 120 unsigned)"``
        when our policy refused frames, else ''."""
        s = self.session
        if s is None or not s.rejected:
            return ""
        return " (signing: dropped " + ", ".join(f"{s.counts[r]} {r}" for r in REJECT_REASONS if s.counts[r]) + ")"

    def on_named_int(self, frame: Frame) -> bool:
        """The vehicle's NAMED_VALUE_INT: keep its ``SIGN_*`` counters (True: the frame goes on)."""
        m = frame.msg
        name = m.name.decode(errors="replace") if isinstance(m.name, bytes) else str(m.name)
        reason = VEHICLE_COUNTERS.get(name.rstrip("\x00"))
        if reason is not None:
            self.vehicle[reason] = int(m.value)
        return True

    def snapshot(self) -> SigningHealth:
        s = self.session
        seen = SigningHealth(signed_in=self.signed_in, unsigned_in=self.unsigned_in,
                             peer_link_ids=tuple(self._link_ids), vehicle=dict(self.vehicle))
        if s is None or not s.active:
            return seen
        last = s.last_rejected
        return dataclasses.replace(seen, key_id=s.key_id, link_id=s.link_id, verified=s.counts["ok"],
                                   unsigned_allowed=s.counts["unsigned_allowed"],
                                   rejected={r: s.counts[r] for r in REJECT_REASONS},
                                   last_rejected=None if last is None else
                                   f"{last.reason} {last.sysid}/{last.compid} msg {last.msg_id}")
