"""Seeded hostile MAVLink datagrams, for fuzzing anything that listens on UDP (the client library, ``gcs tui``).

``Fuzzer(seed).datagram()`` returns ``(kind, bytes)``; the same seed gives the same sequence. Kinds
(``KINDS``): random bytes, bit flips of valid frames, truncated frames, a valid CRC over a wrong length,
MAVLink 1 frames, junk signatures, unknown message ids, out-of-range enums, NaN / ±inf / float32-max values,
huge datagrams (up to 65 507 bytes, the largest IPv4 UDP payload), STATUSTEXT with terminal escapes, Rich
markup and bad UTF-8, STATUSTEXT chunk floods, spoofed sysids and compids, ``time_boot_ms`` going
backwards, several frames and junk in one datagram, and the empty datagram. Frames that claim to be the
vehicle use ``sysid``/``compid`` (default 1/1), so they pass every sysid filter.

``send(port, count, seed)`` sends them to ``127.0.0.1:port`` from a socket of its own and returns the count
per kind. ``python -m tests.fuzz`` runs the full client fuzz (tests/fuzz/__main__.py).
"""

from __future__ import annotations

import random
import socket
import struct
import time
from collections import Counter
from collections.abc import Callable, Iterator

from pymavlink.generator.mavcrc import x25crc

from link.dialect import MAVLinkMessage, mav

MAX_UDP = 65_507
F32_MAX = 3.4028234663852886e38
HOSTILE_FLOATS = (float("nan"), float("inf"), float("-inf"), F32_MAX, -F32_MAX, 1e-45, -0.0, 1e30)
HOSTILE_TEXTS = (
    b"\x1b[2J\x1b[H\x1b[31mscreen cleared",
    b"[/]", b"[/bold]", b"[link=https://evil.example]click me[/link]", b"[bold red]PWNED[/]",
    b"\x1b]8;;https://evil.example\x07link\x1b]8;;\x07", b"\x1b[6n\x1b[?1049h\x1b[?25l",
    b"\xff\xfe\xc3\x28 not utf-8 \xed\xa0\x80", b"nul\x00inside", b"\r\n\r\nnew lines\x08\x08\x07",
    b"[" * 50, b"\\[escaped] [dim]", b"%s%n%x {0} {!r}",
)


def _hostile_float(rng: random.Random) -> float:
    return rng.choice(HOSTILE_FLOATS) if rng.random() < 0.5 else rng.uniform(-1e4, 1e4)


class Fuzzer:
    """Seeded generator of hostile datagrams (module docstring)."""

    def __init__(self, seed: int, *, sysid: int = 1, compid: int = 1, target_sysid: int = 255,
                 target_compid: int = 190) -> None:
        self.rng = random.Random(seed)
        self.sysid, self.compid = sysid, compid
        self.target = (target_sysid, target_compid)
        self._mav = mav.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        self._seq = 0
        self.kinds: dict[str, Callable[[], bytes]] = {
            "random_bytes": self._random_bytes, "bit_flip": self._bit_flip, "truncated": self._truncated,
            "wrong_length": self._wrong_length, "mavlink1": self._mavlink1, "junk_signature": self._signature,
            "unknown_id": self._unknown_id, "bad_enum": self._bad_enum, "nonfinite": self._nonfinite,
            "huge": self._huge, "statustext": self._statustext, "chunk_flood": self._chunk_flood,
            "spoofed": self._spoofed, "time_back": self._time_back, "mixed": self._mixed,
            "empty": lambda: b"",
        }
        self._weights = {"huge": 0.2, "empty": 0.3, "chunk_flood": 0.5}

    # ------------------------------------------------------------------ API

    def datagram(self) -> tuple[str, bytes]:
        names = list(self.kinds)
        kind = self.rng.choices(names, weights=[self._weights.get(n, 1.0) for n in names])[0]
        data = self.kinds[kind]()
        return kind, data[:MAX_UDP]

    def __iter__(self) -> Iterator[tuple[str, bytes]]:
        while True:
            yield self.datagram()

    # ------------------------------------------------------------------ frames

    def _pack(self, msg: MAVLinkMessage, sysid: int | None = None, compid: int | None = None) -> bytes:
        self._mav.srcSystem = self.sysid if sysid is None else sysid
        self._mav.srcComponent = self.compid if compid is None else compid
        self._mav.seq = self._seq
        self._seq = (self._seq + 1) % 256
        return bytes(msg.pack(self._mav))

    def _v2(self, msg_id: int, payload: bytes, crc_extra: int, *, incompat: int = 0, length: int | None = None,
            signature: bytes = b"") -> bytes:
        """A MAVLink 2 frame with a correct CRC over whatever header ``length`` says (default the payload's)."""
        n = len(payload) if length is None else length
        hdr = struct.pack("<BBBBBBB", 0xFD, n & 0xFF, incompat, 0, self.rng.randrange(256), self.sysid,
                          self.compid) + msg_id.to_bytes(3, "little")
        crc = x25crc(hdr[1:] + payload)
        crc.accumulate(bytes([crc_extra]))
        return hdr + payload + struct.pack("<H", crc.crc) + signature

    def _telemetry(self) -> MAVLinkMessage:
        """A telemetry message the client folds into its state, with plausible or hostile values."""
        r = self.rng
        f = (lambda: _hostile_float(r)) if r.random() < 0.5 else (lambda: r.uniform(-50, 50))
        t_ms = r.randrange(2**32)
        pick = r.randrange(8)
        if pick == 0:
            return mav.MAVLink_local_position_ned_message(t_ms, f(), f(), f(), f(), f(), f())
        if pick == 1:
            return mav.MAVLink_attitude_message(t_ms, f(), f(), f(), f(), f(), f())
        if pick == 2:
            return mav.MAVLink_wind_cov_message(t_ms * 1000, f(), f(), f(), f(), f(), f(), f(), f())
        if pick == 3:
            return mav.MAVLink_debug_float_array_message(t_ms, b"CTL", 1, [f() for _ in range(58)])
        if pick == 4:
            return mav.MAVLink_global_position_int_message(t_ms, r.randrange(-2**31, 2**31), r.randrange(
                -2**31, 2**31), r.randrange(-2**31, 2**31), r.randrange(-2**31, 2**31), 0, 0, 0, r.randrange(65536))
        if pick == 5:
            return mav.MAVLink_home_position_message(r.randrange(-2**31, 2**31), r.randrange(-2**31, 2**31),
                                                     r.randrange(-2**31, 2**31), f(), f(), f(), [f()] * 4, f(), f(),
                                                     f(), r.randrange(2**63))
        if pick == 6:
            return self._enum_message()
        return mav.MAVLink_heartbeat_message(mav.MAV_TYPE_QUADROTOR, mav.MAV_AUTOPILOT_PX4, r.randrange(256),
                                             r.randrange(2**32), r.randrange(256), 3)

    def _enum_message(self) -> MAVLinkMessage:
        r = self.rng
        pick = r.randrange(6)
        if pick == 0:
            return mav.MAVLink_heartbeat_message(r.randrange(256), r.randrange(256), r.randrange(256),
                                                 r.randrange(2**32), r.randrange(256), r.randrange(256))
        if pick == 1:
            return mav.MAVLink_extended_sys_state_message(r.randrange(256), r.randrange(256))
        if pick == 2:
            return mav.MAVLink_mission_current_message(r.randrange(65536), r.randrange(65536), r.randrange(256),
                                                       r.randrange(256))
        if pick == 3:
            return mav.MAVLink_battery_status_message(r.randrange(256), r.randrange(256), r.randrange(256),
                                                      r.randrange(-32768, 32768), [r.randrange(65536)] * 10,
                                                      r.randrange(-32768, 32768), r.randrange(-2**31, 2**31),
                                                      r.randrange(-2**31, 2**31), r.randrange(-128, 128))
        if pick == 4:
            return mav.MAVLink_command_ack_message(r.randrange(65536), r.randrange(256), r.randrange(256),
                                                   r.randrange(-2**31, 2**31), *self.target)
        return mav.MAVLink_sys_status_message(*(r.randrange(2**32) for _ in range(3)), r.randrange(65536),
                                              r.randrange(65536), r.randrange(-32768, 32768),
                                              r.randrange(-128, 128), *(r.randrange(65536) for _ in range(6)))

    def _valid(self) -> bytes:
        return self._pack(self._telemetry())

    # ------------------------------------------------------------------ kinds

    def _random_bytes(self) -> bytes:
        r = self.rng
        data = bytearray(r.randbytes(r.randrange(1, 600)))
        if r.random() < 0.5:  # frame markers in the noise, so the codec's resync is exercised
            for _ in range(r.randrange(1, 8)):
                data[r.randrange(len(data))] = r.choice((0xFD, 0xFE))
        return bytes(data)

    def _bit_flip(self) -> bytes:
        data = bytearray(self._valid())
        for _ in range(self.rng.randrange(1, 9)):
            data[self.rng.randrange(len(data))] ^= 1 << self.rng.randrange(8)
        return bytes(data)

    def _truncated(self) -> bytes:
        data = self._valid()
        return data[:self.rng.randrange(1, len(data))]

    def _wrong_length(self) -> bytes:
        """A known id with a CRC that is right for the bytes sent, but a payload shorter or longer than the
        message's (MAVLink 2 zero-truncation makes short ones legal; long ones must be refused)."""
        r = self.rng
        cls = r.choice([mav.MAVLink_local_position_ned_message, mav.MAVLink_statustext_message,
                        mav.MAVLink_heartbeat_message, mav.MAVLink_command_ack_message,
                        mav.MAVLink_debug_float_array_message])
        n = r.choice([0, 1, r.randrange(1, 255), 255])
        payload = r.randbytes(n)
        return self._v2(cls.id, payload, cls.crc_extra)

    def _mavlink1(self) -> bytes:
        r = self.rng
        msg = self._telemetry()
        if msg.id > 255:
            msg = mav.MAVLink_attitude_message(r.randrange(2**32), *(_hostile_float(r) for _ in range(6)))
        payload = bytes(msg.pack(self._mav))[10:-2]  # the MAVLink 2 payload (possibly zero-truncated)
        payload = payload.ljust(msg.unpacker.size, b"\x00")[:255] if r.random() < 0.7 else payload
        hdr = struct.pack("<BBBBBB", 0xFE, len(payload), r.randrange(256), self.sysid, self.compid, msg.id)
        crc = x25crc(hdr[1:] + payload)
        crc.accumulate(bytes([msg.crc_extra]))
        return hdr + payload + struct.pack("<H", crc.crc)

    def _signature(self) -> bytes:
        """Signed frames (incompat flag 1) with a junk 13-byte signature, or a junk incompat flag."""
        r = self.rng
        msg = self._telemetry()
        payload = bytes(msg.pack(self._mav))[10:-2]
        flags = 1 if r.random() < 0.7 else r.randrange(2, 256)
        return self._v2(msg.id, payload, msg.crc_extra, incompat=flags,
                        signature=r.randbytes(13 if r.random() < 0.8 else r.randrange(0, 40)))

    def _unknown_id(self) -> bytes:
        r = self.rng
        mid = r.choice([r.randrange(2**24), 0xFFFFFF, 50_000, 299, 12_345])
        while mid in mav.mavlink_map:
            mid = r.randrange(2**24)
        return self._v2(mid, r.randbytes(r.randrange(0, 256)), r.randrange(256))

    def _bad_enum(self) -> bytes:
        return self._pack(self._enum_message())

    def _nonfinite(self) -> bytes:
        r = self.rng
        bad = lambda: r.choice(HOSTILE_FLOATS)  # noqa: E731
        t_ms = r.randrange(2**32)
        msg = r.choice([
            lambda: mav.MAVLink_local_position_ned_message(t_ms, bad(), bad(), bad(), bad(), bad(), bad()),
            lambda: mav.MAVLink_local_position_ned_message(t_ms, float("inf"), 0.0, -1.0, 0.0, 0.0, 0.0),
            lambda: mav.MAVLink_attitude_message(t_ms, bad(), bad(), bad(), bad(), bad(), bad()),
            lambda: mav.MAVLink_wind_cov_message(t_ms, bad(), bad(), bad(), bad(), bad(), bad(), bad(), bad()),
            lambda: mav.MAVLink_debug_float_array_message(t_ms, b"CTL", 1, [bad() for _ in range(58)]),
        ])()
        return self._pack(msg)

    def _huge(self) -> bytes:
        r = self.rng
        if r.random() < 0.5:
            return r.randbytes(MAX_UDP)
        out = bytearray()
        while len(out) < MAX_UDP - 300:
            out += self._valid() if r.random() < 0.7 else self._random_bytes()[:100]
        return bytes(out)

    def _statustext(self) -> bytes:
        r = self.rng
        text = r.choice(HOSTILE_TEXTS) if r.random() < 0.8 else r.randbytes(50)
        return self._pack(mav.MAVLink_statustext_message(r.randrange(256), text[:50], r.randrange(65536),
                                                         r.randrange(256)))

    def _chunk_flood(self) -> bytes:
        """A datagram full of STATUSTEXT chunks of multi-chunk texts that never complete."""
        r = self.rng
        out = bytearray()
        for _ in range(r.randrange(10, 200)):
            out += self._pack(mav.MAVLink_statustext_message(r.randrange(8), r.randbytes(50), r.randrange(1, 65536),
                                                             r.randrange(256)))
        return bytes(out)

    def _spoofed(self) -> bytes:
        r = self.rng
        sysid = r.choice([0, 1, 255, r.randrange(256)])
        compid = r.choice([0, 1, 25, 190, r.randrange(256)])
        return self._pack(self._telemetry(), sysid, compid)

    def _time_back(self) -> bytes:
        """Plausible telemetry from the vehicle whose ``time_boot_ms`` is far in the past (or 0)."""
        r = self.rng
        t_ms = r.choice([0, 1, r.randrange(1000)])
        return self._pack(mav.MAVLink_local_position_ned_message(t_ms, r.uniform(-1, 1), r.uniform(-1, 1),
                                                                 r.uniform(-2, 0), 0.0, 0.0, 0.0))

    def _mixed(self) -> bytes:
        r = self.rng
        parts = [r.choice([self._valid, self._truncated, self._bit_flip, self._unknown_id, self._signature,
                           lambda: r.randbytes(r.randrange(1, 20))])() for _ in range(r.randrange(2, 12))]
        return b"".join(parts)


def send(port: int, count: int, seed: int, *, host: str = "127.0.0.1", burst: int = 50,
         pause_s: float = 0.002, fuzzer: Fuzzer | None = None,
         stop: Callable[[], bool] = lambda: False) -> Counter[str]:
    """Send ``count`` fuzz datagrams to ``host:port`` (``burst`` at a time, ``pause_s`` between bursts);
    returns the count per kind. A send the kernel refuses (a full buffer) is counted as ``send_failed``."""
    fz = fuzzer or Fuzzer(seed)
    sent: Counter[str] = Counter()
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 1 << 20)
        for i in range(count):
            kind, data = fz.datagram()
            try:
                sock.sendto(data, (host, port))
                sent[kind] += 1
            except OSError:
                sent["send_failed"] += 1
            if (i + 1) % burst == 0:
                if stop():
                    break
                time.sleep(pause_s)
    return sent
