"""MAVLink 2 message signing, sans-IO: keys, timestamps, signing, verifying, and the acceptance policy.

Not wired into the vehicle, the bridge or the client yet (issue 15): this is the pure core they will share. No I/O
and no clock of its own: the caller reads key files and passes ``now_unix_s``.

The signature (MAVLink devguide "Message Signing"): a signed MAVLink 2 frame has bit 0x01 of ``incompat_flags``
set (so its CRC covers that bit) and 13 bytes appended after the CRC: ``link_id`` (1 byte), ``timestamp`` (6 bytes,
little-endian, 10 µs units since 2015-01-01 00:00:00 UTC) and the first 6 bytes of
SHA-256(key ‖ header ‖ payload ‖ CRC ‖ link_id ‖ timestamp). pymavlink's ``MAVLink_message.sign_packet`` computes
the same; the tests check both directions against it.

Keys: 32 bytes; ``key_from_passphrase`` is SHA-256 of the UTF-8 passphrase, as MAVProxy's ``signing setup`` /
``signing key`` (``passphrase_to_key`` in MAVProxy/modules/mavproxy_signing.py) and QGroundControl derive it.

The policy (:class:`SigningPolicy`), per frame, in this order:

1. unsigned (MAVLink 1 frames are always unsigned): ``unsigned_allowed`` if its message id is in the allow-list,
   else ``unsigned``;
2. signed but the signature does not verify (another key, or the frame was damaged): ``bad_signature``;
3. the timestamp is more than ``window_s`` (60 s) ahead of our clock: ``future`` (our addition: the spec has no
   upper bound; a key holder with a wrong clock would otherwise push the stream's timestamp far ahead);
4. a stream seen before and the timestamp is not newer than the last one accepted on it: ``replay``;
5. a new stream whose timestamp is more than ``window_s`` behind our clock: ``stale_stream`` (the spec);
6. else ``ok``, and only now is the stream's timestamp updated. pymavlink's ``check_signature`` stores the
   timestamp before it checks the signature, so a forged frame with a huge timestamp locks the real sender out;
   we never store a timestamp from a frame that did not verify.

A stream is (signature ``link_id``, sysid, compid), shared by every local link, as the C library's
``signing_streams`` (PX4 keeps one global table for all its MAVLink instances): a signed frame captured on one of
our links and replayed on another is still a replay. The ``link`` argument of :meth:`SigningPolicy.check` only
labels the per-link counters. Senders tell their channels apart by the ``link_id`` byte (the spec's purpose for it).

The unsigned allow-list is RADIO_STATUS (109) only: the spec's one example (SiK / 3DR radios inject it and cannot
sign). PX4 v1.18 (``mavlink_sign_control.cpp``'s ``unsigned_messages[]``, docs/px4-sitl.md "Signing") also lets
HEARTBEAT, ADSB_VEHICLE and COLLISION through, ArduPilot's ``GCS_Signing.cpp`` RADIO (166); our vehicle uses no
traffic avoidance, so accepting those would only widen what an attacker may inject. HEARTBEAT is deliberately not
allowed: an unsigned heartbeat could pose as a ground station and hold off the GCS-loss failsafe (issue 15, item 5;
in PX4 it can). Secure-link exceptions (ArduPilot's channel 0; PX4 before v1.18 had ``MAV_SIGN_CFG`` = 1 "non-USB
only") are the caller's choice of which links to check.
"""

from __future__ import annotations

import hashlib
import hmac
import stat
from collections.abc import Hashable, Iterable, Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Literal, NamedTuple

from link.dialect import mav
from link.errors import LocalProtocolError, SigningError

KEY_LEN = 32
SIGNATURE_LEN = 13  # link_id 1 + timestamp 6 + signature 6
IFLAG_SIGNED = 0x01
_V2, _V1 = 0xFD, 0xFE
_V2_HEADER = 10
_CRC_LEN = 2

#: 2015-01-01 00:00:00 UTC as a Unix time: the signing timestamp's epoch.
SIGNING_EPOCH_UNIX_S = 1_420_070_400
TIMESTAMP_UNITS_PER_S = 100_000  # 10 µs units
TIMESTAMP_MAX = (1 << 48) - 1

#: Message ids accepted unsigned (see the module docstring for why only this one).
DEFAULT_ALLOW_UNSIGNED: frozenset[int] = frozenset({mav.MAVLINK_MSG_ID_RADIO_STATUS})

Reason = Literal["ok", "unsigned_allowed", "unsigned", "bad_signature", "replay", "stale_stream", "future"]
REASONS: tuple[Reason, ...] = ("ok", "unsigned_allowed", "unsigned", "bad_signature", "replay", "stale_stream",
                               "future")
_ACCEPTED: frozenset[str] = frozenset({"ok", "unsigned_allowed"})


# --- keys -----------------------------------------------------------------------------------------------------------

def _check_key(key: bytes) -> bytes:
    if len(key) != KEY_LEN:
        raise SigningError(f"a MAVLink signing key is {KEY_LEN} bytes, got {len(key)}")
    if not any(key):
        raise SigningError("an all-zero signing key means 'signing off' in MAVLink (SETUP_SIGNING); refusing it")
    return bytes(key)


def key_from_bytes(data: bytes) -> bytes:
    """A key from a key file's content: exactly 32 raw bytes, or 64 hex characters (surrounding whitespace allowed).

    Raises:
        SigningError: any other length, non-hex text, an all-zero key, or 32 hex characters (a 16-byte key written
            in hex, which would otherwise be taken silently as 32 raw ASCII bytes).
    """
    raw = bytes(data)
    if len(raw) == KEY_LEN:
        if all(c in b"0123456789abcdefABCDEF" for c in raw):
            raise SigningError("key is 32 hex characters (16 bytes); a MAVLink key is 32 bytes (64 hex characters)")
        return _check_key(raw)
    text = raw.strip()
    if len(text) != 2 * KEY_LEN:
        hex_text = bool(text) and all(c in b"0123456789abcdefABCDEF" for c in text)
        got = f"{len(text)} hex characters" if hex_text else f"{len(raw)} bytes"  # a hex key one digit short
        raise SigningError(f"key must be {KEY_LEN} raw bytes or {2 * KEY_LEN} hex characters, got {got}")
    try:
        key = bytes.fromhex(text.decode("ascii"))
    except (UnicodeDecodeError, ValueError):
        raise SigningError(f"key of {2 * KEY_LEN} characters is not hexadecimal") from None
    return _check_key(key)


def key_from_passphrase(passphrase: str) -> bytes:
    """SHA-256 of the UTF-8 passphrase (MAVProxy's ``signing setup``, QGroundControl). Raises SigningError if empty."""
    if not passphrase:
        raise SigningError("the signing passphrase is empty")
    return hashlib.sha256(passphrase.encode("utf-8")).digest()


def load_key_file(path_stat_mode: int, data: bytes, *, name: str = "key file") -> bytes:
    """A key from a file the caller has stat'ed and read (``os.stat(path).st_mode``, its bytes).

    Refuses, as ssh refuses a loose private key, a file readable or writable by group or others
    (``mode & 0o077``), and anything that is not a regular file when the mode carries a file type.

    Raises:
        SigningError: one line naming ``name`` and what is wrong.
    """
    fmt = stat.S_IFMT(path_stat_mode)
    if fmt and not stat.S_ISREG(path_stat_mode):
        raise SigningError(f"{name}: not a regular file")
    perms = stat.S_IMODE(path_stat_mode)
    if perms & 0o077:
        raise SigningError(f"{name}: permissions 0{perms:03o} are too open (group/others may access it); "
                           f"chmod 600 it")
    try:
        return key_from_bytes(data)
    except SigningError as exc:
        raise SigningError(f"{name}: {exc}") from None


# --- timestamps -----------------------------------------------------------------------------------------------------

def timestamp_from_unix(unix_s: float) -> int:
    """Signing timestamp (10 µs units since 2015-01-01 UTC, 48 bits) of a Unix time; 0 for times before 2015."""
    ts = int((unix_s - SIGNING_EPOCH_UNIX_S) * TIMESTAMP_UNITS_PER_S)
    if ts > TIMESTAMP_MAX:
        raise LocalProtocolError(f"unix time {unix_s} is beyond the 48-bit signing timestamp")
    return max(ts, 0)


# --- frames ---------------------------------------------------------------------------------------------------------

class FrameInfo(NamedTuple):
    """What the policy reads of a frame's header and signature (``link_id``/``timestamp`` None when unsigned)."""

    msg_id: int
    sysid: int
    compid: int
    signed: bool
    link_id: int | None
    timestamp: int | None
    complete: bool  # the frame's length agrees with its header


def frame_info(raw: bytes) -> FrameInfo:
    """Parse a MAVLink 1 or 2 frame's header and signature. Raises LocalProtocolError if it is not a frame."""
    if len(raw) >= 6 and raw[0] == _V1:
        return FrameInfo(raw[5], raw[3], raw[4], False, None, None, len(raw) == raw[1] + 8)
    if len(raw) < _V2_HEADER or raw[0] != _V2:
        raise LocalProtocolError("not a MAVLink frame")
    msg_id = int.from_bytes(raw[7:10], "little")
    signed = bool(raw[2] & IFLAG_SIGNED)
    size = raw[1] + _V2_HEADER + _CRC_LEN + (SIGNATURE_LEN if signed else 0)
    if not signed or len(raw) < size:
        return FrameInfo(msg_id, raw[5], raw[6], signed, None, None, len(raw) == size)
    sig = raw[size - SIGNATURE_LEN:size]
    return FrameInfo(msg_id, raw[5], raw[6], True, sig[0], int.from_bytes(sig[1:7], "little"), len(raw) == size)


def _digest(key: bytes, signed_part: bytes) -> bytes:
    return hashlib.sha256(key + signed_part).digest()[:6]


def sign(frame: bytes, key: bytes, link_id: int, timestamp: int) -> bytes:
    """Sign an unsigned MAVLink 2 frame: set the signed flag, recompute its CRC, append the 13 signature bytes.

    Raises:
        LocalProtocolError: not a complete unsigned MAVLink 2 frame of our dialect, or link_id/timestamp out of
            range (our own mistake: we only sign frames we encoded).
    """
    if not (0 <= link_id <= 255 and 0 <= timestamp <= TIMESTAMP_MAX):
        raise LocalProtocolError(f"link_id must be 0..255 and timestamp 0..2^48-1, got {link_id}, {timestamp}")
    if len(frame) < _V2_HEADER + _CRC_LEN or frame[0] != _V2 or len(frame) != frame[1] + _V2_HEADER + _CRC_LEN:
        raise LocalProtocolError("sign() takes one complete MAVLink 2 frame")
    if frame[2] & IFLAG_SIGNED:
        raise LocalProtocolError("frame is already signed")
    msg_id = int.from_bytes(frame[7:10], "little")
    cls = mav.mavlink_map.get(msg_id)
    if cls is None:
        raise LocalProtocolError(f"message id {msg_id} is not in our dialect: cannot recompute its CRC")
    body = bytearray(frame[:-_CRC_LEN])
    body[2] |= IFLAG_SIGNED
    crc = mav.x25crc(body[1:])
    crc.accumulate(bytes((cls.crc_extra,)))
    crc_value: int = crc.crc
    out = bytes(body) + crc_value.to_bytes(2, "little") + bytes((link_id,)) + timestamp.to_bytes(6, "little")
    return out + _digest(key, out)


def verify(frame: bytes, key: bytes) -> bool:
    """True iff ``frame`` is a complete signed MAVLink 2 frame whose signature is right for ``key``."""
    try:
        info = frame_info(frame)
    except LocalProtocolError:
        return False
    if not (info.signed and info.complete):
        return False
    return hmac.compare_digest(_digest(key, frame[:-6]), frame[-6:])


class Signer:
    """Signs our outgoing frames with timestamps that never repeat and never go back.

    Each frame's timestamp is max(last + 1, timestamp_from_unix(now_unix_s)), so a clock step backwards or many
    frames within 10 µs still give strictly increasing timestamps. ``initial_timestamp`` (from SETUP_SIGNING or a
    stored state) is where the count resumes.
    """

    def __init__(self, key: bytes, *, link_id: int = 0, initial_timestamp: int = 0) -> None:
        self.key = _check_key(key)
        if not 0 <= link_id <= 255:
            raise LocalProtocolError(f"link_id must be 0..255, got {link_id}")
        self.link_id = link_id
        self.timestamp = initial_timestamp  # the last one used

    def next_timestamp(self, now_unix_s: float) -> int:
        self.timestamp = max(self.timestamp + 1, timestamp_from_unix(now_unix_s))
        return self.timestamp

    def sign(self, frame: bytes, now_unix_s: float) -> bytes:
        return sign(frame, self.key, self.link_id, self.next_timestamp(now_unix_s))


# --- policy ---------------------------------------------------------------------------------------------------------

StreamKey = tuple[int, int, int]  # (signature link_id, sysid, compid)


@dataclass(frozen=True)
class Verdict:
    """The policy's answer for one frame. ``accepted`` is True for ``ok`` and ``unsigned_allowed``."""

    reason: Reason
    msg_id: int
    sysid: int
    compid: int
    link_id: int | None = None
    timestamp: int | None = None

    @property
    def accepted(self) -> bool:
        return self.reason in _ACCEPTED


class SigningPolicy:
    """Decides, frame by frame, whether a received frame may act (see the module docstring for the rules).

    Args:
        key: the 32-byte secret key.
        allow_unsigned: message ids accepted unsigned (default: RADIO_STATUS only).
        window_s: how far behind (a new stream) or ahead (any frame) of our clock a timestamp may be.
    """

    def __init__(self, key: bytes, *, allow_unsigned: Iterable[int] = DEFAULT_ALLOW_UNSIGNED,
                 window_s: float = 60.0) -> None:
        self._key = _check_key(key)
        self.allow_unsigned = frozenset(allow_unsigned)
        if not window_s > 0:
            raise ValueError(f"window_s must be > 0, got {window_s}")
        self._window = int(window_s * TIMESTAMP_UNITS_PER_S)
        self._streams: dict[StreamKey, int] = {}
        self.counts: dict[Reason, int] = dict.fromkeys(REASONS, 0)
        self.counts_by_link: dict[Hashable, dict[Reason, int]] = {}

    @property
    def streams(self) -> Mapping[StreamKey, int]:
        """The last accepted timestamp of each stream (read-only view)."""
        return MappingProxyType(self._streams)

    def check(self, raw: bytes, link: Hashable, now_unix_s: float) -> Verdict:
        """Judge one frame received on ``link`` (any hashable label) at ``now_unix_s``; count it by reason.

        Raises:
            LocalProtocolError: ``raw`` is not a MAVLink frame (the codec gives whole frames only).
        """
        info = frame_info(raw)
        reason = self._judge(info, raw, timestamp_from_unix(now_unix_s))
        self.counts[reason] += 1
        per_link = self.counts_by_link.setdefault(link, dict.fromkeys(REASONS, 0))
        per_link[reason] += 1
        return Verdict(reason, info.msg_id, info.sysid, info.compid, info.link_id, info.timestamp)

    def _judge(self, info: FrameInfo, raw: bytes, now_ts: int) -> Reason:
        if not info.signed:
            return "unsigned_allowed" if info.msg_id in self.allow_unsigned else "unsigned"
        if (info.link_id is None or info.timestamp is None or not info.complete
                or not hmac.compare_digest(_digest(self._key, raw[:-6]), raw[-6:])):
            return "bad_signature"
        ts = info.timestamp
        if ts > now_ts + self._window:
            return "future"
        stream = (info.link_id, info.sysid, info.compid)
        last = self._streams.get(stream)
        if last is not None and ts <= last:
            return "replay"
        if last is None and ts + self._window < now_ts:
            return "stale_stream"
        self._streams[stream] = ts
        return "ok"
