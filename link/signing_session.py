"""One endpoint's MAVLink 2 signing: the key (or none yet), our outgoing signer, the incoming policy, counters.

A :class:`SigningSession` is what a :class:`link.codec.Codec` is given: while it has a key (``active``), the codec
signs every frame it encodes and hands back only the frames the policy accepts (``link.signing``); without a key it
passes everything through, and a SETUP_SIGNING over a trusted link can give it one. No I/O: the clock is injected
(``clock``, Unix seconds: pass ``time.time``) and persistence is the caller's (``generation`` tells it when the
key changed, ``timestamp`` what to store).

SETUP_SIGNING (:meth:`SigningSession.setup`): the caller says whether the frame came over a trusted link (ours: a
serial link or a loopback peer by default, never a network peer; the command-line option ``--signing-setup-link``
names others). An all-zero key turns signing off, as the spec says. A session whose key was fixed on the command
line (``fixed``) refuses SETUP_SIGNING: the key file is the source of truth.

Rejections are reported, at most once per ``REPORT_EVERY_S`` (10 s), as one line naming the counts by reason and the
last offender (:meth:`SigningSession.report_due`): the vehicle sends it as a STATUSTEXT.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable, Hashable, Iterable
from dataclasses import dataclass

from link.signing import (
    DEFAULT_ALLOW_UNSIGNED,
    KEY_LEN,
    REASONS,
    Reason,
    Signer,
    SigningPolicy,
    Verdict,
    _check_key,
    timestamp_from_unix,
)

REPORT_EVERY_S = 10.0  # s between two rejection reports (STATUSTEXT) at most
REJECT_REASONS: tuple[Reason, ...] = tuple(r for r in REASONS if r not in ("ok", "unsigned_allowed"))
#: The vehicle's signing counters, as NAMED_VALUE_INT names (at most 10 characters), by reason.
COUNTER_NAMES: dict[Reason, str] = {"ok": "SIGN_OK", "unsigned": "SIGN_UNSIG", "bad_signature": "SIGN_BAD",
                                    "replay": "SIGN_RPLAY", "stale_stream": "SIGN_STALE", "future": "SIGN_FUTUR"}


def key_id(key: bytes) -> str:
    """A short, safe name for a key: the first 8 hex digits of SHA-256(key) (never the key itself)."""
    return hashlib.sha256(key).hexdigest()[:8]


@dataclass(frozen=True)
class SetupResult:
    """What a SETUP_SIGNING did: ``accepted`` (the key changed or signing turned off) and a line for the log."""

    accepted: bool
    text: str


class SigningSession:
    """Signing state of one MAVLink endpoint (see the module docstring).

    Args:
        key: the 32-byte key, or None (signing off until a SETUP_SIGNING on a trusted link).
        link_id: the signature's link-id byte we send with (0..255).
        initial_timestamp: where our timestamps resume (a stored state's); they never go back.
        fixed: the key came from the command line: SETUP_SIGNING is refused.
        clock: Unix time in seconds.
    """

    def __init__(self, key: bytes | None = None, *, clock: Callable[[], float], link_id: int = 0,
                 initial_timestamp: int = 0, fixed: bool = False,
                 allow_unsigned: Iterable[int] = DEFAULT_ALLOW_UNSIGNED, window_s: float = 60.0) -> None:
        self.clock = clock
        self.fixed = fixed
        self.link_id = link_id
        self._allow = frozenset(allow_unsigned)
        self._window_s = window_s
        self._signer: Signer | None = None
        self._policy: SigningPolicy | None = None
        self._timestamp = initial_timestamp
        #: incremented whenever the key is set, rotated or cleared (the caller persists on change)
        self.generation = 0
        #: per reason, over every key this session has had
        self.counts: dict[Reason, int] = dict.fromkeys(REASONS, 0)
        self.counts_by_link: dict[Hashable, dict[Reason, int]] = {}
        self.last_rejected: Verdict | None = None
        self._reported: dict[Reason, int] = dict.fromkeys(REASONS, 0)
        self._next_report_s = -float("inf")
        if key is not None:
            self._install(key, initial_timestamp)

    # ------------------------------------------------------------------ key
    @property
    def active(self) -> bool:
        """True while there is a key: we sign and check."""
        return self._signer is not None

    @property
    def key(self) -> bytes | None:
        return None if self._signer is None else self._signer.key

    @property
    def key_id(self) -> str | None:
        return None if self._signer is None else key_id(self._signer.key)

    @property
    def timestamp(self) -> int:
        """Our last timestamp used (or the newest verified one received): what a restart resumes from."""
        return self._signer.timestamp if self._signer is not None else self._timestamp

    def set_key(self, key: bytes, initial_timestamp: int = 0) -> None:
        """Install or rotate the key: streams start afresh (the old key's frames no longer verify anyway)."""
        self._install(key, max(initial_timestamp, self.timestamp))

    def clear(self) -> None:
        """Signing off: frames go out unsigned and every frame is accepted."""
        self._timestamp = self.timestamp
        self._signer = self._policy = None
        self.generation += 1

    def _install(self, key: bytes, initial_timestamp: int) -> None:
        key = _check_key(key)
        self._signer = Signer(key, link_id=self.link_id, initial_timestamp=initial_timestamp)
        self._policy = SigningPolicy(key, allow_unsigned=self._allow, window_s=self._window_s)
        self.generation += 1

    def setup(self, secret_key: bytes | Iterable[int], initial_timestamp: int, *, trusted: bool) -> SetupResult:
        """A received SETUP_SIGNING (its key and timestamp) over a trusted link or not."""
        if not trusted:
            return SetupResult(False, "SETUP_SIGNING refused: not a trusted link")
        if self.fixed:
            return SetupResult(False, "SETUP_SIGNING refused: key fixed by --signing-key")
        key = bytes(secret_key)
        if len(key) != KEY_LEN:
            return SetupResult(False, f"SETUP_SIGNING refused: key of {len(key)} bytes")
        if not any(key):
            self.clear()
            return SetupResult(True, "Signing off (SETUP_SIGNING with a zero key)")
        self.set_key(key, int(initial_timestamp))
        return SetupResult(True, f"Signing on, key {key_id(key)}")

    # ------------------------------------------------------------------ frames
    def sign(self, frame: bytes) -> bytes:
        """``frame`` signed when active, else as it is."""
        if self._signer is None:
            return frame
        return self._signer.sign(frame, self.clock())

    def check(self, raw: bytes, link: Hashable = None) -> Verdict | None:
        """The policy's verdict for a received frame; None when signing is off (every frame is accepted).

        A verified frame newer than our own timestamp moves ours forward (the spec: a system without a clock
        learns the time from its peers); the policy's ``future`` bound keeps that within a minute of our clock."""
        policy = self._policy
        if policy is None:
            return None
        verdict = policy.check(raw, link, self.clock())
        self.counts[verdict.reason] += 1
        per_link = self.counts_by_link.setdefault(link, dict.fromkeys(REASONS, 0))
        per_link[verdict.reason] += 1
        if verdict.reason == "ok" and verdict.timestamp is not None and self._signer is not None:
            self._signer.timestamp = max(self._signer.timestamp, verdict.timestamp)
        elif not verdict.accepted:
            self.last_rejected = verdict
        return verdict

    def accept_anyway(self, verdict: Verdict, link: Hashable = None) -> None:
        """Count a refused frame the caller takes after all (an unsigned SETUP_SIGNING over a trusted link) as
        ``unsigned_allowed``, so that no report says it was refused."""
        for counts in (self.counts, self.counts_by_link.setdefault(link, dict.fromkeys(REASONS, 0))):
            counts[verdict.reason] -= 1
            counts["unsigned_allowed"] += 1

    @property
    def rejected(self) -> int:
        return sum(self.counts[r] for r in REJECT_REASONS)

    def report_due(self, now_s: float) -> str | None:
        """One line on the frames rejected since the last report, at most once per REPORT_EVERY_S of ``now_s``
        (any monotonic clock), or None."""
        new = {r: self.counts[r] - self._reported[r] for r in REJECT_REASONS}
        if not any(new.values()) or now_s < self._next_report_s:
            return None
        self._reported = dict(self.counts)
        self._next_report_s = now_s + REPORT_EVERY_S
        parts = ", ".join(f"{n} {r}" for r, n in new.items() if n)
        last = self.last_rejected
        who = f" (last {last.sysid}/{last.compid} msg {last.msg_id})" if last is not None else ""
        return f"Signing: refused {parts}{who}"

    def now_timestamp(self) -> int:
        return timestamp_from_unix(self.clock())
