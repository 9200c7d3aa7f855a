"""Loss accounting for one MAVLink source (sysid, compid), sans-IO: feed each frame's sequence number and
receive time, read lost frames, bursts and the longest silence. Used by ``gcs analyse`` (receive order as
recorded) and by the client's live ``LinkHealth``.

Why time too: the sequence number has 8 bits, so a burst of 300 lost frames looks like a step of 45 and one of
200 like a step back. Each source's send rate R (frames/s) is measured from the sequence itself over recent
unambiguous steps (a small advance over a short time), so it counts the frames the source sent, lost ones
included, per second while it was sending. A step of d = (seq − previous) mod 256 after a silence of dt s
could be d − 1 + 256·k lost frames for any k ≥ 0 (or, for d = 0 / d > 128, a duplicate / a late frame, none
lost); the candidate nearest the dt·R − 1 the time says is taken. Without a rate yet (the first frames of a
source) the plain rule holds: 1 < d ≤ 128 counts d − 1, d = 0 is a duplicate, d > 128 a late frame.

A late frame that fills a gap counted as lost takes that loss back (as ``link.heartbeat.PeerInfo``). A silence
in which the source sent nothing (a paused simulator, a reboot) cannot be told from loss at the receiver: it
counts as loss at the rate the source had before; the longest silence is reported beside it.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

#: A forward step above this, with no time to say otherwise, is a late frame, not a loss.
MAX_STEP = 128
#: Recent unambiguous steps the send rate is measured over.
RATE_STEPS = 256
#: Steps needed before the rate is trusted.
RATE_MIN_STEPS = 8
#: A step counts towards the rate when its advance is small and dt·R stays below this (no wrap possible).
RATE_SAFE_FRAMES = 64.0
#: s; before a rate is known, only steps shorter than this count towards it.
RATE_FIRST_MAX_S = 2.0
_SMALL_ADVANCE = 4


@dataclass(frozen=True)
class LossStats:
    """What a :class:`LossCounter` has counted.

    Attributes:
        received: frames fed (duplicates and late frames included).
        lost: frames missing (sequence and time, see the module docstring), late arrivals taken back.
        bursts: runs of consecutive missing frames (one per gap, counted on arrival).
        longest_burst: frames in the longest run.
        longest_silence_s: longest time between two consecutive frames, s (receive clock).
        duplicates: frames with the sequence number of the previous one.
        late: frames that arrived after a later one (reordered), not counted as loss.
        rate_hz: the source's measured send rate, frames/s (0.0 before it is known).
    """

    received: int = 0
    lost: int = 0
    bursts: int = 0
    longest_burst: int = 0
    longest_silence_s: float = 0.0
    duplicates: int = 0
    late: int = 0
    rate_hz: float = 0.0

    @property
    def loss_fraction(self) -> float:
        """lost / (received + lost); 0.0 before anything was lost."""
        total = self.received + self.lost
        return self.lost / total if total else 0.0


class LossCounter:
    """Counts one source's frames; ``add(seq, t_s)`` per frame in receive order, ``stats()`` any time."""

    def __init__(self) -> None:
        self._last_seq: int | None = None
        self._last_t_s = 0.0
        self._steps: deque[tuple[float, int]] = deque(maxlen=RATE_STEPS)  # (dt_s, advance)
        self._sum_dt_s = 0.0
        self._sum_adv = 0
        self._missing: set[int] = set()
        self.received = 0
        self.lost = 0
        self.bursts = 0
        self.longest_burst = 0
        self.longest_silence_s = 0.0
        self.duplicates = 0
        self.late = 0

    @property
    def rate_hz(self) -> float | None:
        """Measured send rate, frames/s; None while fewer than RATE_MIN_STEPS steps were measured."""
        if len(self._steps) < RATE_MIN_STEPS or self._sum_dt_s <= 0.0:
            return None
        return self._sum_adv / self._sum_dt_s

    def add(self, seq: int, t_s: float) -> int:
        """Count one frame with sequence number ``seq`` (0..255) received at ``t_s`` (s, any monotonic-ish
        clock; a step back counts as 0 s). Returns the frames this step counted as lost (−1: a late frame
        took one back)."""
        seq &= 0xFF
        self.received += 1
        if self._last_seq is None:
            self._last_seq, self._last_t_s = seq, t_s
            return 0
        dt_s = max(t_s - self._last_t_s, 0.0)
        self._last_t_s = max(t_s, self._last_t_s)
        self.longest_silence_s = max(self.longest_silence_s, dt_s)
        d = (seq - self._last_seq) % 256
        rate = self.rate_hz
        lost = self._decide(d, dt_s, rate)
        if lost is None:  # no advance: a duplicate or a late frame
            if d == 0:
                self.duplicates += 1
                return 0
            self.late += 1
            if seq in self._missing:
                self._missing.discard(seq)
                self.lost -= 1
                return -1
            return 0
        self._advance(seq, d, lost)
        if d <= _SMALL_ADVANCE and lost == d - 1 and (
                dt_s * rate < RATE_SAFE_FRAMES if rate is not None else dt_s < RATE_FIRST_MAX_S):
            self._add_rate_step(dt_s, d)
        return lost

    def _decide(self, d: int, dt_s: float, rate: float | None) -> int | None:
        """Frames lost for a step of ``d`` after ``dt_s``; None for no advance (duplicate or late)."""
        stays = d == 0 or d > MAX_STEP  # a duplicate or a late frame, if time does not say otherwise
        if rate is None:
            return None if stays else d - 1
        want = dt_s * rate - 1.0  # frames lost, by time
        base = 255 if d == 0 else d - 1
        k = max(0, round((want - base) / 256.0))
        if stays and k == 0 and want < base / 2.0:
            return None
        return base + 256 * k

    def _advance(self, seq: int, d: int, lost: int) -> None:
        if lost > 0:
            self.lost += lost
            self.bursts += 1
            self.longest_burst = max(self.longest_burst, lost)
        skipped = {(self._last_seq + j) % 256 for j in range(1, d)} if 1 < d <= MAX_STEP and lost == d - 1 else set()
        self._missing = {s for s in self._missing | skipped if 0 < (seq - s) % 256 < MAX_STEP}
        self._last_seq = seq

    def _add_rate_step(self, dt_s: float, adv: int) -> None:
        if len(self._steps) == self._steps.maxlen:
            old_dt, old_adv = self._steps[0]
            self._sum_dt_s -= old_dt
            self._sum_adv -= old_adv
        self._steps.append((dt_s, adv))
        self._sum_dt_s += dt_s
        self._sum_adv += adv

    def stats(self) -> LossStats:
        """A snapshot of the counts."""
        return LossStats(received=self.received, lost=self.lost, bursts=self.bursts,
                         longest_burst=self.longest_burst, longest_silence_s=self.longest_silence_s,
                         duplicates=self.duplicates, late=self.late, rate_hz=self.rate_hz or 0.0)
