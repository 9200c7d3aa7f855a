"""Link health of one vehicle: loss from sequence gaps, message and byte rates, heartbeat age, RTT.

All times are the client's monotonic wall clock (s), the one the ground station runs its timers on.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

from link.heartbeat import PeerInfo

#: s without a vehicle HEARTBEAT before the link counts as lost (QGroundControl's threshold).
LOST_AFTER_S = 3.5
#: s; width of the sliding window of the rates.
RATE_WINDOW_S = 2.0


@dataclass(frozen=True)
class LinkHealth:
    """A snapshot of the link to one vehicle.

    Attributes:
        received_frames: frames received from the vehicle's system (every component).
        lost_frames: frames missing from sequence gaps.
        loss_fraction: lost / (received + lost).
        message_rates_hz: frames per second per message name, over the last 2 s.
        bytes_per_s: received bytes per second, over the last 2 s.
        since_heartbeat_s: s since the autopilot's last HEARTBEAT (None before the first).
        rtt_s: round-trip time of the last command answered without a resend (None before one).
        lost: True from 3.5 s without HEARTBEAT until heartbeats return.
    """

    received_frames: int
    lost_frames: int
    loss_fraction: float
    message_rates_hz: dict[str, float]
    bytes_per_s: float
    since_heartbeat_s: float | None
    rtt_s: float | None
    lost: bool


class HealthMonitor:
    """Keeps the windows behind ``LinkHealth``; fed by the client, never does I/O."""

    def __init__(self) -> None:
        self._msg_times: dict[str, deque[float]] = {}
        self._bytes: deque[tuple[float, int]] = deque()
        self.last_heartbeat_s: float | None = None
        self.rtt_s: float | None = None
        self.lost = False

    def on_datagram(self, nbytes: int, now_s: float) -> None:
        self._bytes.append((now_s, nbytes))
        self._trim(now_s)

    def on_message(self, name: str, now_s: float) -> None:
        self._msg_times.setdefault(name, deque()).append(now_s)

    def on_heartbeat(self, now_s: float) -> bool:
        """Record an autopilot HEARTBEAT; True if this ends a lost link."""
        self.last_heartbeat_s = now_s
        regained, self.lost = self.lost, False
        return regained

    def check(self, now_s: float) -> bool:
        """Update ``lost``; True when the link has just become lost."""
        if self.lost or self.last_heartbeat_s is None:
            return False
        if now_s - self.last_heartbeat_s > LOST_AFTER_S:
            self.lost = True
            return True
        return False

    def snapshot(self, peers: list[PeerInfo], now_s: float) -> LinkHealth:
        self._trim(now_s)
        received = sum(p.received for p in peers)
        lost = sum(p.lost for p in peers)
        total = received + lost
        rates = {name: len(ts) / RATE_WINDOW_S for name, ts in self._msg_times.items() if ts}
        since = None if self.last_heartbeat_s is None else now_s - self.last_heartbeat_s
        return LinkHealth(received_frames=received, lost_frames=lost,
                          loss_fraction=lost / total if total else 0.0,
                          message_rates_hz=rates,
                          bytes_per_s=sum(n for _, n in self._bytes) / RATE_WINDOW_S,
                          since_heartbeat_s=since, rtt_s=self.rtt_s, lost=self.lost)

    def _trim(self, now_s: float) -> None:
        lo = now_s - RATE_WINDOW_S
        while self._bytes and self._bytes[0][0] <= lo:
            self._bytes.popleft()
        for ts in self._msg_times.values():
            while ts and ts[0] <= lo:
                ts.popleft()
