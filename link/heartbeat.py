"""Who is on the link: per-peer statistics from every frame, HEARTBEAT building and PX4 custom modes.

``PeerTracker`` is fed every decoded frame. Per (sysid, compid) it counts frames, losses from
sequence-number gaps (mod 256), the receive rate and the peer's HEARTBEAT identity. A jump of more
than 128 is a restart or a late (reordered) frame, never loss; a late frame that fills an earlier gap
takes its loss back (``PeerInfo._record`` has the rules).

PX4 packs its flight mode into ``HEARTBEAT.custom_mode`` as ``main_mode << 16 | sub_mode << 24``
(docs/clients.md §3A-3): AUTO (4) . LOITER (3) is 0x03040000.
"""

from __future__ import annotations

import logging
from collections import deque
from dataclasses import dataclass, field

from link.codec import Frame
from link.dialect import MAVLinkMessage, mav
from link.errors import LocalProtocolError
from link.service import Output

log = logging.getLogger(__name__)

#: s; width of the sliding window of ``PeerInfo.rate_hz``.
RATE_WINDOW_S = 2.0
#: A forward sequence jump above this is a restart or reordering, not loss.
_MAX_GAP = 128
#: Peers tracked at most; a new one beyond this evicts the one with the fewest frames (the least recently
#: seen among those), so spoofed or noisy (sysid, compid) pairs cannot grow memory or push out a real peer.
MAX_PEERS = 64


@dataclass(frozen=True)
class PeerAppeared:
    """Tracker event: the first frame from (sysid, compid)."""

    sysid: int
    compid: int


@dataclass
class PeerInfo:
    """What we know of one (sysid, compid). Times are the caller's ``now_s`` clock, in s."""

    sysid: int
    compid: int
    first_seen_s: float
    last_seen_s: float
    received: int = 0
    lost: int = 0
    last_seq: int = 0
    mav_type: int | None = None
    autopilot: int | None = None
    last_heartbeat_s: float | None = None
    address: object | None = None
    _times_s: deque[float] = field(default_factory=deque, init=False, repr=False, compare=False)
    _missing: set[int] = field(default_factory=set, init=False, repr=False, compare=False)
    _restart_seq: int | None = field(default=None, init=False, repr=False, compare=False)

    @property
    def loss_fraction(self) -> float:
        """lost / (received + lost); 0.0 before anything was lost."""
        total = self.received + self.lost
        return self.lost / total if total else 0.0

    def rate_hz(self, now_s: float) -> float:
        """Frames per second received in the last ``RATE_WINDOW_S`` (the window (now − 2 s, now])."""
        lo = now_s - RATE_WINDOW_S
        return sum(1 for t in self._times_s if lo < t <= now_s) / RATE_WINDOW_S

    def _record(self, seq: int, now_s: float) -> None:
        """Count one frame with sequence number ``seq`` received at ``now_s``.

        A forward step of 1..128 counts the skipped numbers as lost. A frame filling an earlier gap
        takes one loss back. Any other jump is remembered as a possible restart point: if the next frame
        continues from it (1..128 ahead) the peer restarted and counting goes on from there; otherwise
        it was a stray (e.g. an old frame repeated over a second link) and is only counted as received.
        """
        if self.received == 0:
            self.last_seq = seq
        else:
            gap = (seq - self.last_seq) % 256
            if gap == 0:
                pass  # a duplicate (the same frame over two links)
            elif seq in self._missing:  # late frame that we had counted lost
                self._missing.discard(seq)
                self.lost -= 1
            elif gap <= _MAX_GAP:
                self._advance(seq, gap)
            elif self._restart_seq is not None and 0 < (seq - self._restart_seq) % 256 <= _MAX_GAP:
                start = self._restart_seq
                log.debug("peer %d/%d restarted its sequence at %d", self.sysid, self.compid, start)
                self._missing.clear()
                self.last_seq = start
                self._advance(seq, (seq - start) % 256)
            else:
                self._restart_seq = seq
        self.received += 1
        self.last_seen_s = now_s
        self._times_s.append(now_s)
        while self._times_s and self._times_s[0] <= now_s - RATE_WINDOW_S:
            self._times_s.popleft()

    def _advance(self, seq: int, gap: int) -> None:
        """Move last_seq forward by ``gap`` (1..128) to ``seq``, counting the numbers skipped as lost."""
        skipped = {(self.last_seq + k) % 256 for k in range(1, gap)}
        self.lost += len(skipped)
        self.last_seq = seq
        self._restart_seq = None
        # Remember gaps less than _MAX_GAP back only: a frame d behind is also 256 - d ahead, so this
        # keeps "late frame" and "forward step" (1.._MAX_GAP) apart.
        self._missing = {s for s in self._missing | skipped if 0 < (seq - s) % 256 < _MAX_GAP}


class PeerTracker:
    """Per-peer link statistics from every received frame; our own echoes are ignored.

    Args:
        own_sysid: our system id.
        own_compid: our component id.
    """

    def __init__(self, *, own_sysid: int, own_compid: int, max_peers: int = MAX_PEERS) -> None:
        self.own_sysid = own_sysid
        self.own_compid = own_compid
        self.max_peers = max_peers
        self.peers: dict[tuple[int, int], PeerInfo] = {}
        self.evicted = 0  # peers dropped to stay within max_peers

    def handle(self, frame: Frame, now_s: float, address: object | None = None) -> Output:
        """Count ``frame`` for its sender; ``address`` is the transport address it came from, if known.

        Returns:
            ``events=[PeerAppeared]`` for a sender's first frame, otherwise an empty Output.
        """
        key = (frame.src_system, frame.src_component)
        if key == (self.own_sysid, self.own_compid):
            return Output()
        out = Output()
        peer = self.peers.get(key)
        if peer is None:
            if len(self.peers) >= self.max_peers:
                self._evict()
            peer = PeerInfo(sysid=key[0], compid=key[1], first_seen_s=now_s, last_seen_s=now_s)
            self.peers[key] = peer
            out.events.append(PeerAppeared(sysid=key[0], compid=key[1]))
            log.log(logging.INFO if self.evicted == 0 else logging.DEBUG, "new peer %d/%d", *key)
        peer._record(frame.seq, now_s)
        if address is not None:
            peer.address = address
        if frame.name == "HEARTBEAT":
            peer.mav_type = int(frame.msg.type)
            peer.autopilot = int(frame.msg.autopilot)
            peer.last_heartbeat_s = now_s
        return out

    def _evict(self) -> None:
        victim = min(self.peers.values(), key=lambda p: (p.received, p.last_seen_s))
        del self.peers[(victim.sysid, victim.compid)]
        self.evicted += 1
        if self.evicted == 1:
            log.warning("more than %d peers on the link: the ones with the fewest frames are forgotten",
                        self.max_peers)

    def gcs_last_heartbeat_s(self) -> float | None:
        """Newest HEARTBEAT time of any peer whose HEARTBEAT says MAV_TYPE_GCS; None if none."""
        times = [p.last_heartbeat_s for p in self.peers.values()
                 if p.mav_type == mav.MAV_TYPE_GCS and p.last_heartbeat_s is not None]
        return max(times) if times else None

    def alive(self, now_s: float, timeout_s: float = 3.0) -> list[PeerInfo]:
        """Peers that sent any frame in the last ``timeout_s`` seconds, in order of appearance."""
        return [p for p in self.peers.values() if now_s - p.last_seen_s <= timeout_s]


def heartbeat_message(*, mav_type: int, autopilot: int, base_mode: int, custom_mode: int,
                      system_status: int) -> MAVLinkMessage:
    """A HEARTBEAT with mavlink_version 3."""
    return mav.MAVLink_heartbeat_message(type=mav_type, autopilot=autopilot, base_mode=base_mode,
                                         custom_mode=custom_mode, system_status=system_status,
                                         mavlink_version=3)


def px4_custom_mode(main_mode: int, sub_mode: int = 0) -> int:
    """PX4 ``custom_mode``: ``main_mode << 16 | sub_mode << 24`` (each 0..255).

    Raises:
        LocalProtocolError: a mode outside 0..255.
    """
    if not (0 <= main_mode <= 255 and 0 <= sub_mode <= 255):
        raise LocalProtocolError(f"PX4 main/sub mode must be 0..255, got {main_mode}/{sub_mode}")
    return (main_mode << 16) | (sub_mode << 24)


def px4_mode_from_custom(custom_mode: int) -> tuple[int, int]:
    """``(main_mode, sub_mode)`` from a PX4 ``custom_mode``."""
    return (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF
