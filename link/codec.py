"""MAVLink 2 codec: our sequence numbers, robust decoding, counters. No I/O, no clock of its own.

``Codec.encode(msg)`` packs a message from our system/component with the next sequence number
(pymavlink only advances it inside ``send()``, which we never call). ``Codec.decode(data)`` accepts any
bytes — partial frames are kept until the rest arrives — and returns the good frames; bad CRCs,
garbage and unknown message ids are counted and dropped.

Signing: given a ``link.signing_session.SigningSession`` with a key, ``encode`` signs every frame and ``decode``
returns only the frames its policy accepts; the others are in ``rejected_frames`` (with the verdict) until the next
call, counted in ``stats.rejected``. Without a key (or without a session) nothing changes.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

from link.dialect import MAVLinkMessage, mav
from link.signing import Verdict
from link.signing_session import SigningSession

log = logging.getLogger(__name__)

_V2, _V1 = 0xFD, 0xFE  # frame markers
_V2_OVERHEAD = 12  # header 10 + CRC 2
_V1_OVERHEAD = 8  # header 6 + CRC 2
_SIGNATURE_LEN = 13
_IFLAG_SIGNED = 0x01


def _next_marker(buf: bytes | bytearray, start: int) -> int:
    """Index of the next MAVLink 1 or 2 frame marker at or after ``start``; -1 if none."""
    a, b = buf.find(b"\xfd", start), buf.find(b"\xfe", start)
    return a if b < 0 else b if a < 0 else min(a, b)


@dataclass(frozen=True)
class Frame:
    """One decoded message and its header. ``raw`` is the frame's bytes as received."""

    msg: MAVLinkMessage
    src_system: int
    src_component: int
    seq: int
    msg_id: int
    raw: bytes

    @property
    def name(self) -> str:
        return str(self.msg.get_type())


@dataclass
class CodecStats:
    """Counters: frames decoded, frames dropped for a bad CRC or garbage, unknown message ids."""

    frames_in: int = 0
    frames_out: int = 0
    bad: int = 0
    unknown: int = 0
    bytes_in: int = 0
    rejected: int = 0  # frames the signing policy refused (``Codec.rejected_frames``)
    dropped_by_id: dict[int, int] = field(default_factory=dict)


class Codec:
    """Encoder/decoder for one local MAVLink component.

    Args:
        sysid: our system id (1..255).
        compid: our component id (0..255).
        signing: sign what we encode and check what we decode with it (while it has a key).
    """

    def __init__(self, *, sysid: int, compid: int, signing: SigningSession | None = None) -> None:
        if not (1 <= sysid <= 255 and 0 <= compid <= 255):
            raise ValueError(f"sysid must be 1..255 and compid 0..255, got {sysid}/{compid}")
        self.sysid = sysid
        self.compid = compid
        self._tx = mav.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        self._rx = mav.MAVLink(None)  # its decode() only: framing is ours (decode below)
        self._buf = bytearray()  # the start of a frame still incomplete
        self._resyncing = False  # after a bad frame: the bytes up to the next marker are part of it
        self._seq = 0
        self.stats = CodecStats()
        #: the frames of message ids the dialect does not know from the latest ``decode``/``decode_datagram``
        #: call (not returned with the others, whose consumers dispatch by name): their headers still count for
        #: the sender's sequence (a PX4 streams messages of its own dialect between common ones) and their
        #: bytes for a lossless log.
        self.unknown_frames: list[Frame] = []
        self.signing = signing
        #: the frames (known or unknown ids) the signing policy refused in the latest decode call, and why
        self.rejected_frames: list[tuple[Frame, Verdict]] = []

    def encode(self, msg: MAVLinkMessage) -> bytes:
        """Pack ``msg`` as MAVLink 2 from (sysid, compid) with our next sequence number."""
        self._tx.seq = self._seq
        data: bytes = msg.pack(self._tx)
        self._seq = (self._seq + 1) % 256
        self.stats.frames_out += 1
        signing = self.signing
        return data if signing is None else signing.sign(data)

    def decode(self, data: bytes, link: object = None) -> list[Frame]:
        """Feed received bytes; return the complete, valid frames they finish.

        Frames are cut from the stream here (MAVLink 1 and 2, signed or not: the length is in the header)
        and each is checked and unpacked by pymavlink's ``MAVLink.decode`` (CRC with the message's CRC_EXTRA,
        MAVLink 2 payload truncation); its byte-at-a-time ``parse_buffer`` costs more than the decoding on
        the HIL link's 500 frames/s. Bytes before a frame marker are garbage (one ``bad`` per run); a frame
        that fails its CRC or header check counts one ``bad`` and the search for the next frame resumes at
        the byte after its marker, so a frame that lost bytes does not swallow the good one behind it. An
        unknown message id is counted in ``unknown`` / ``dropped_by_id`` (and skipped whole) when a frame
        marker or the end of the data follows it. ``link`` labels the signing counters.
        """
        return self._checked(self._decode(data, final=False), link)

    def _checked(self, frames: list[Frame], link: object) -> list[Frame]:
        """The frames the signing policy accepts; the others into ``rejected_frames``."""
        self.rejected_frames = []
        signing = self.signing
        if signing is None or not signing.active:
            return frames
        out: list[Frame] = []
        for frame in frames:
            verdict = signing.check(frame.raw, link)
            if verdict is None or verdict.accepted:
                out.append(frame)
            else:
                self.rejected_frames.append((frame, verdict))
        if self.unknown_frames:
            kept = []
            for frame in self.unknown_frames:
                verdict = signing.check(frame.raw, link)
                if verdict is None or verdict.accepted:
                    kept.append(frame)
                else:
                    self.rejected_frames.append((frame, verdict))
            self.unknown_frames = kept
        self.stats.rejected += len(self.rejected_frames)
        return out

    def _decode(self, data: bytes, *, final: bool) -> list[Frame]:
        """``decode``; with ``final`` (the end of a datagram: nothing more will follow) a frame that the data
        ends inside is bad like a failed CRC, and the search resumes at the byte after its marker, so a stray
        marker byte does not swallow the frames behind it."""
        self.stats.bytes_in += len(data)
        self.unknown_frames = []
        buf = self._buf + data if self._buf else data
        n = len(buf)
        out: list[Frame] = []
        i = 0
        rx = self._rx
        while i < n:
            magic = buf[i]
            if magic != _V2 and magic != _V1:
                j = _next_marker(buf, i + 1)
                if not self._resyncing:
                    self.stats.bad += 1
                i = n if j < 0 else j
                continue
            if magic == _V2:
                flags = buf[i + 2] if n - i >= 3 else 0
                size = (buf[i + 1] + _V2_OVERHEAD + (_SIGNATURE_LEN if flags & _IFLAG_SIGNED else 0)
                        if n - i >= 3 else _V2_OVERHEAD)
            else:
                flags, size = 0, buf[i + 1] + _V1_OVERHEAD if n - i >= 2 else _V1_OVERHEAD
            if n - i < size:
                if not final:
                    break  # the rest of the frame may come in the next chunk
                if not self._resyncing:
                    self.stats.bad += 1
                self._resyncing = True
                i += 1
                continue
            raw = bytes(buf[i:i + size])
            try:
                if flags & ~_IFLAG_SIGNED:
                    raise mav.MAVError(f"unknown incompat_flags 0x{flags:02x}")
                m = rx.decode(bytearray(raw))
            except Exception as exc:  # MAVError, or a struct error pymavlink does not wrap
                log.debug("dropping a bad frame: %s", exc)
                self.stats.bad += 1
                self._resyncing = True
                i += 1
                continue
            mid = int.from_bytes(raw[7:10], "little") if magic == _V2 else raw[5]
            if m.get_type().startswith("UNKNOWN"):  # pymavlink's MAVLink_unknown: an id not in our dialect
                # Its CRC cannot be checked (no CRC_EXTRA): take it as a frame only if a frame or the end of
                # the data follows, else it may be noise that would swallow the good frame behind it.
                end = i + size
                if end < n and buf[end] != _V2 and buf[end] != _V1:
                    self.stats.bad += 1
                    self._resyncing = True
                    i += 1
                    continue
                self._resyncing = False
                i = end
                self.stats.unknown += 1
                self.stats.dropped_by_id[mid] = self.stats.dropped_by_id.get(mid, 0) + 1
                seq, sysid, compid = (raw[4], raw[5], raw[6]) if magic == _V2 else (raw[2], raw[3], raw[4])
                self.unknown_frames.append(Frame(msg=m, src_system=sysid, src_component=compid, seq=seq,
                                                 msg_id=mid, raw=raw))
                continue
            self._resyncing = False
            i += size
            self.stats.frames_in += 1
            h = m.get_header()
            out.append(Frame(msg=m, src_system=h.srcSystem, src_component=h.srcComponent, seq=h.seq, msg_id=mid,
                             raw=raw))
        self._buf = bytearray(buf[i:]) if i < n else bytearray()
        return out

    def decode_datagram(self, data: bytes, link: object = None) -> list[Frame]:
        """Decode one UDP datagram. MAVLink frames never span datagrams: a frame the datagram ends inside is
        counted bad, and the frames behind a stray marker byte are still found (``_decode`` with ``final``)."""
        if self.pending_bytes:  # left by decode() of a stream chunk: not part of this datagram
            self.stats.bad += 1
            self._reset_rx()
        frames = self._decode(data, final=True)
        self._resyncing = False  # the next datagram starts afresh
        return self._checked(frames, link)

    @property
    def pending_bytes(self) -> int:
        """Bytes held for an incomplete frame."""
        return len(self._buf)

    def _reset_rx(self) -> None:
        self._buf = bytearray()
        self._resyncing = False
