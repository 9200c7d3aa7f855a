"""Loss accounting for one MAVLink source (sysid, compid), sans-IO: feed each frame's sequence number and
receive time, read lost frames, bursts and the longest silence. Used by ``gcs analyse`` (receive order as
recorded) and by the client's live ``LinkHealth``.

Why time too: the sequence number has 8 bits, so a burst of 300 lost frames looks like a step of 45 and one of
200 like a step back. Each source's send rate R (frames/s) is measured from the sequence itself: the advance
of the last RATE_STEPS forward steps (lost frames included) over the time they spanned, so frames that wait in
a socket while the receiver is busy and then arrive at once do not bias it. Only steps the sequence decides
alone (no possible wrap) measure it, so a decision taken from the time never feeds back into the rate. A step
of d = (seq − previous) mod 256 after a silence of dt s could be d − 1 + 256·k lost frames for any k ≥ 0 (or,
for d = 0 / d > 128, a duplicate / a late frame, none lost); the candidate nearest the dt·R − 1 the time says
is taken. Without a rate yet (the first frames of a source) the plain rule holds: 1 < d ≤ 128 counts d − 1,
d = 0 is a duplicate, d > 128 a late frame.

Which clock: the receive time can lie about the sender. A receiver that stalls (a busy UI loop, a full socket
queue) gets a second of frames at once, so the first of them follows a long silence with no loss, and a burst
dropped while the queue was full shows no silence at all. So when frames carry the sender's own clock
(``time_boot_ms`` / ``time_usec``, :func:`sender_time_s`), the gap up to a stamped frame is measured on it
(the frames counted since the previous stamped frame taken off; a frame without a stamp is decided by its
sequence number alone, and the next stamped frame makes up for a wrap it hid; one whose step is backwards or
over 128 waits, received, for the next stamped frame to place it); a sender-clock step back of more than 1 s
or forward of more than SENDER_JUMP_S waits, received, for the next stamped frame: if that one continues from
it, a forward jump was a long gap (counted whole) and a backward one a restart (counted by the sequence
alone); if not, the far-off stamp was bogus and is ignored.

A late frame that fills a gap counted as lost takes that loss back (as ``link.heartbeat.PeerInfo``). A silence
in which the source sent nothing (a paused simulator, a reboot) cannot be told from loss at the receiver: it
counts as loss at the rate the source had before; the longest silence is reported beside it.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import Any

#: A forward step above this, with no time to say otherwise, is a late frame, not a loss.
MAX_STEP = 128
#: Recent unambiguous steps the send rate is measured over.
RATE_STEPS = 256
#: Steps summed into one entry of the rate's window (also the steps needed before the rate is trusted).
RATE_GROUP = 8
#: s; before a rate is known, only steps shorter than this count towards it (a longer one could hide a wrap).
RATE_FIRST_MAX_S = 2.0
#: s of sender time; a larger forward step of the sender's clock waits for confirmation by the next frame.
SENDER_JUMP_S = 10.0
#: s; a sender-clock step back larger than this is a restart (or a bogus stamp), not jitter.
SENDER_BACK_S = 1.0
#: _sender_step's answer (negative: no real step is) for a stamp that waits for the next one.
PENDING = -1.0


def sender_time_s(msg: Any) -> float | None:
    """The sender's clock in a MAVLink message, s: ``time_boot_ms`` / 1e3 or ``time_usec`` / 1e6 (None when
    the message has neither or the value is not a number)."""
    try:
        v = getattr(msg, "time_boot_ms", None)
        if v is not None:
            return float(v) / 1e3
        v = getattr(msg, "time_usec", None)
        return None if v is None else float(v) / 1e6
    except (TypeError, ValueError):
        return None


class _Rate:
    """Frames per second over the last RATE_STEPS steps: their advance over the time they spanned. Steps are
    summed in groups of RATE_GROUP (the window moves by a group: cheaper than by a step, same figure)."""

    def __init__(self) -> None:
        self._groups: deque[tuple[float, int]] = deque(maxlen=RATE_STEPS // RATE_GROUP)
        self._dt_s = 0.0
        self._adv = 0
        self._acc_dt_s, self._acc_adv, self._acc_n = 0.0, 0, 0
        self.hz: float | None = None  # None before the first RATE_GROUP steps

    def add(self, dt_s: float, adv: int) -> None:
        self._acc_dt_s += dt_s
        self._acc_adv += adv
        self._acc_n += 1
        if self._acc_n < RATE_GROUP:
            return
        groups = self._groups
        if len(groups) == groups.maxlen:
            old_dt, old_adv = groups[0]
            self._dt_s -= old_dt
            self._adv -= old_adv
        groups.append((self._acc_dt_s, self._acc_adv))
        self._dt_s += self._acc_dt_s
        self._adv += self._acc_adv
        self._acc_dt_s, self._acc_adv, self._acc_n = 0.0, 0, 0
        if self._dt_s > 0.0:
            self.hz = self._adv / self._dt_s


@dataclass(frozen=True)
class LossStats:
    """What a :class:`LossCounter` has counted.

    Attributes:
        received: frames fed (duplicates and late frames included).
        lost: frames missing (sequence and time, see the module docstring), late arrivals taken back.
        bursts: runs of consecutive missing frames (one per gap, counted on arrival; a gap whose first frame
            after it has no timestamp counts as two: what the sequence says, then what the next stamp adds).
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
        self._rx = _Rate()  # on the receive clock
        self._tx = _Rate()  # on the sender's clock
        self._tx_ref: float | None = None  # the sender clock's running maximum
        self._tx_pending: float | None = None  # an untrusted new sender-clock origin
        self._tx_adv = 0  # sequence advance since the last stamped frame
        self._tx_clean = True  # ... all of it decided by the sequence alone
        self._deferred = 0  # unstamped frames received but not placed yet (see add)
        self._pos = 0  # frames the sequence has advanced in all (lost ones included)
        self._missing: dict[int, int] = {}  # seq -> its _pos, of frames counted lost (late ones come back)
        self.received = 0
        self.lost = 0
        self.bursts = 0
        self.longest_burst = 0
        self.longest_silence_s = 0.0
        self.duplicates = 0
        self.late = 0

    @property
    def rate_hz(self) -> float | None:
        """Measured send rate on the receive clock, frames/s; None before RATE_GROUP steps."""
        return self._rx.hz

    def _sender_step(self, sender_t_s: float) -> float | None:
        """Sender-clock time since the previous stamped frame, s; None when it cannot be trusted for this step;
        PENDING when this stamp is far off and the next stamped frame must say whether it was real."""
        ref = self._tx_ref
        if ref is None:
            self._tx_ref = sender_t_s
            return None
        d = sender_t_s - ref
        if -SENDER_BACK_S <= d <= SENDER_JUMP_S:
            self._tx_pending = None  # (a far-off stamp before this one was bogus)
            if d > 0.0:
                self._tx_ref = sender_t_s
                return d
            return 0.0
        pending = self._tx_pending
        if pending is not None and -SENDER_BACK_S <= sender_t_s - pending <= SENDER_JUMP_S:
            self._tx_ref, self._tx_pending = max(pending, sender_t_s), None  # confirmed: the clock went there
            return d if d > 0.0 else None  # forward: a long gap, the whole of it; back: a restart, unknown
        self._tx_pending = sender_t_s
        return PENDING

    def add(self, seq: int, t_s: float, sender_t_s: float | None = None) -> int:
        """Count one frame with sequence number ``seq`` (0..255) received at ``t_s`` (s, any monotonic-ish
        clock; a step back counts as 0 s), stamped ``sender_t_s`` by the sender (s, its own clock; None when
        the message carries no timestamp). Returns the frames this step counted as lost (−1: a late frame
        took one back)."""
        seq &= 0xFF
        self.received += 1
        stamped = sender_t_s is not None and sender_t_s == sender_t_s  # (not NaN)
        dt_tx = self._sender_step(sender_t_s) if stamped else None  # type: ignore[arg-type]
        if self._last_seq is None:
            self._last_seq, self._last_t_s = seq, t_s
            return 0
        if dt_tx is not None and dt_tx < 0.0:  # PENDING: placed with the next stamped frame
            self._deferred += 1
            self._tx_adv += 1
            return 0
        dt_s = t_s - self._last_t_s
        if dt_s > 0.0:
            self._last_t_s = t_s
            if dt_s > self.longest_silence_s:
                self.longest_silence_s = dt_s
        else:
            dt_s = 0.0
        d = (seq - self._last_seq) % 256
        rate_tx, rate_rx = self._tx.hz, self._rx.hz
        if dt_tx is not None and rate_tx is not None:
            want: float | None = dt_tx * rate_tx - 1.0 - self._tx_adv
        elif rate_tx is not None:  # no stamp here, but the source has a clock: the next stamped frame says it
            want = None
        else:
            want = None if rate_rx is None else dt_s * rate_rx - 1.0
        if not stamped and rate_tx is not None and d > MAX_STEP:
            # a step back or a wrap, and no stamp to tell: wait for the next stamped frame to decide
            self._deferred += 1
            self._tx_adv += 1
            return 0
        lost = self._decide(d, want)
        placed = self._deferred if lost is not None else 0  # the waiting frames fall in this step's gap
        if placed and lost is not None:  # placed is 0 when there is no advance
            lost = max(lost - placed, 0)
        if stamped and dt_tx is None:
            self._tx_adv, self._tx_clean = 0, False  # an untrusted stamp: the sender clock starts over here
        if lost is None:  # no advance: a duplicate or a late frame
            if d == 0:
                self.duplicates += 1
                return 0
            self.late += 1
            at = self._missing.pop(seq, None)
            if at is not None and 0 < self._pos - at < MAX_STEP:
                self.lost -= 1
                return -1
            return 0
        self._advance(seq, d, lost)
        self._tx_adv += lost + 1
        # Only steps the sequence alone decides (no wrap) measure the rates: a decision from time never feeds
        # the rate it came from, so one wrong call cannot grow into a runaway.
        plain = d <= MAX_STEP and lost == d - 1 and not placed
        self._deferred = 0
        self._tx_clean = self._tx_clean and plain
        if plain and (want is not None or rate_tx is not None or dt_s < RATE_FIRST_MAX_S):
            self._rx.add(dt_s, d)
        if dt_tx is not None:
            if self._tx_clean:
                self._tx.add(dt_tx, self._tx_adv)
            self._tx_adv, self._tx_clean = 0, True
        return lost

    def _decide(self, d: int, want: float | None) -> int | None:
        """Frames lost for a step of ``d`` when time says ``want`` were (None: no rate yet); None for no
        advance (a duplicate or a late frame)."""
        stays = d == 0 or d > MAX_STEP  # a duplicate or a late frame, if time does not say otherwise
        if want is None:
            return None if stays else d - 1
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
            if lost == d - 1:  # remember the numbers skipped (at most 127) for a late arrival
                missing, base = self._missing, self._pos
                for j in range(1, d):
                    missing[(seq - d + j) % 256] = base + j  # seq - d: the last seq
                if len(missing) > 4 * MAX_STEP:  # forget the old ones now and then
                    self._missing = {q: at for q, at in missing.items() if self._pos + d - at < MAX_STEP}
        self._pos += lost + 1
        self._last_seq = seq

    def stats(self) -> LossStats:
        """A snapshot of the counts."""
        return LossStats(received=self.received, lost=self.lost, bursts=self.bursts,
                         longest_burst=self.longest_burst, longest_silence_s=self.longest_silence_s,
                         duplicates=self.duplicates, late=self.late, rate_hz=self.rate_hz or 0.0)
