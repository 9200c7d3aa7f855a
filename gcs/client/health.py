"""Link health of one vehicle: loss, bursts and silences (``link.loss``), message and byte rates, heartbeat
age, RTT, and the codec's counters of the whole link.

Loss is counted per component of the vehicle's system by a ``link.loss.LossCounter`` (sequence numbers plus
the time between frames against the component's measured send rate), so a burst longer than the 8-bit
sequence counts whole. All times are the client's monotonic wall clock (s), the one the ground station runs
its timers on. Sans-IO: the client feeds it frames and times.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

from gcs.client.signing import SigningHealth
from link.codec import CodecStats, Frame
from link.heartbeat import PeerInfo
from link.loss import LossCounter, sender_time_s

#: s without a vehicle HEARTBEAT before the link counts as lost (QGroundControl's threshold).
LOST_AFTER_S = 3.5
#: s; width of the sliding window of the rates.
RATE_WINDOW_S = 2.0


@dataclass(frozen=True)
class LinkHealth:
    """A snapshot of the link to one vehicle.

    Attributes:
        received_frames: frames received from the vehicle's system (every component).
        lost_frames: frames missing (``link.loss``: sequence numbers and time, bursts longer than 256 included).
        loss_fraction: lost / (received + lost).
        message_rates_hz: frames per second per message name, over the last 2 s.
        bytes_per_s: received bytes per second, over the last 2 s.
        since_heartbeat_s: s since the autopilot's last HEARTBEAT (None before the first).
        rtt_s: round-trip time of the last command answered without a resend (None before one).
        lost: True once more than 3.5 s (``LOST_AFTER_S``) passed since the autopilot's last HEARTBEAT; never
            before the first one.
        bursts: runs of consecutive lost frames from the vehicle's system; longest_burst: frames in the
            longest run.
        longest_silence_s: the longest time between two frames of one component of the vehicle, s.
        frames_in, bad_frames, unknown_ids, bytes_in: the codec's counters for the whole link (every system):
            frames decoded, frames dropped for a bad CRC / header or garbage, frames of message ids the
            dialect does not know, bytes received.
        signing: MAVLink 2 signing of the whole link (``gcs.client.signing.SigningHealth``): our key id, frames
            verified, refused by reason (dropped), signed / unsigned frames seen, the vehicle's own counters.
    """

    received_frames: int
    lost_frames: int
    loss_fraction: float
    message_rates_hz: dict[str, float]
    bytes_per_s: float
    since_heartbeat_s: float | None
    rtt_s: float | None
    lost: bool
    bursts: int = 0
    longest_burst: int = 0
    longest_silence_s: float = 0.0
    frames_in: int = 0
    bad_frames: int = 0
    unknown_ids: int = 0
    bytes_in: int = 0
    signing: SigningHealth = SigningHealth()


class HealthMonitor:
    """Keeps the windows behind ``LinkHealth``; fed by the client, never does I/O."""

    def __init__(self) -> None:
        self._msg_times: dict[str, deque[float]] = {}
        self._bytes: deque[tuple[float, int]] = deque()
        self.last_heartbeat_s: float | None = None
        self.rtt_s: float | None = None
        self.lost = False
        self._loss: dict[int, LossCounter] = {}  # per component of the vehicle's system

    def on_datagram(self, nbytes: int, now_s: float) -> None:
        self._bytes.append((now_s, nbytes))
        self._trim(now_s)

    def on_message(self, name: str, now_s: float) -> None:
        self._msg_times.setdefault(name, deque()).append(now_s)

    def on_frame(self, frame: Frame, now_s: float) -> None:
        """A frame from the vehicle's system, in receive order: its rate and its place in the loss count."""
        self.on_message(frame.name, now_s)
        counter = self._loss.get(frame.src_component)
        if counter is None:
            counter = self._loss[frame.src_component] = LossCounter()
        counter.add(frame.seq, now_s, sender_time_s(frame.msg))

    def on_heartbeat(self, now_s: float) -> bool:
        """Record an autopilot HEARTBEAT; True if this ends a lost link."""
        self.last_heartbeat_s = now_s
        regained, self.lost = self.lost, False
        return regained

    def is_lost(self, now_s: float) -> bool:
        """More than LOST_AFTER_S since the last autopilot HEARTBEAT (False before the first)."""
        return self.last_heartbeat_s is not None and now_s - self.last_heartbeat_s > LOST_AFTER_S

    def check(self, now_s: float) -> bool:
        """Update ``lost``; True when the link has just become lost."""
        if self.lost or not self.is_lost(now_s):
            return False
        self.lost = True
        return True

    def snapshot(self, peers: list[PeerInfo], now_s: float, codec: CodecStats | None = None,
                 signing: SigningHealth | None = None) -> LinkHealth:
        """The link now. ``peers``: the vehicle's components as the peer tracker sees them (used for the counts
        when no frame went through :meth:`on_frame`); ``codec``: the codec's counters; ``signing``: the signing
        monitor's snapshot."""
        self._trim(now_s)
        if self._loss:
            stats = [c.stats() for c in self._loss.values()]
            received, lost = sum(x.received for x in stats), sum(x.lost for x in stats)
            bursts, longest = sum(x.bursts for x in stats), max(x.longest_burst for x in stats)
            silence = max(x.longest_silence_s for x in stats)
        else:
            received, lost = sum(p.received for p in peers), sum(p.lost for p in peers)
            bursts, longest, silence = 0, 0, 0.0
        total = received + lost
        rates = {name: len(ts) / RATE_WINDOW_S for name, ts in self._msg_times.items() if ts}
        since = None if self.last_heartbeat_s is None else now_s - self.last_heartbeat_s
        cs = codec if codec is not None else CodecStats()
        return LinkHealth(received_frames=received, lost_frames=lost,
                          loss_fraction=lost / total if total else 0.0,
                          message_rates_hz=rates,
                          bytes_per_s=sum(n for _, n in self._bytes) / RATE_WINDOW_S,
                          since_heartbeat_s=since, rtt_s=self.rtt_s, lost=self.is_lost(now_s),
                          bursts=bursts, longest_burst=longest, longest_silence_s=silence,
                          frames_in=cs.frames_in, bad_frames=cs.bad, unknown_ids=cs.unknown, bytes_in=cs.bytes_in,
                          signing=signing if signing is not None else SigningHealth())

    def _trim(self, now_s: float) -> None:
        lo = now_s - RATE_WINDOW_S
        while self._bytes and self._bytes[0][0] <= lo:
            self._bytes.popleft()
        for ts in self._msg_times.values():
            while ts and ts[0] <= lo:
                ts.popleft()
