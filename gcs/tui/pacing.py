"""``RedrawPacer``: how long a periodic redraw waits before its next run, given how the last ones went.

A redraw is a callback on the UI's event loop followed by Textual's layout and render of what it changed.
On an idle machine both take a few milliseconds; on a loaded one they can take longer than the period, and a
fixed-rate timer then keeps the loop (and the GIL, which the link thread needs) busy all the time. The pacer
measures, per run, how late the timer fired (the loop was busy: rendering, input, other timers) plus how
long the callback took, smooths it, and stretches the period so that redrawing takes at most about
``busy_fraction`` of the time, between the base period and ``max_slowdown`` times it. It comes back to the
base period as soon as the cost falls. Pure: times are passed in (s, any monotonic clock).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

#: the slowest a redraw gets: this many times its base period.
MAX_SLOWDOWN = 5.0
#: share of the time the redraws may take.
BUSY_FRACTION = 0.3
#: the shortest delay, as a share of the base period (never 0: a redraw always leaves the loop some time).
MIN_DELAY_FRACTION = 0.2
#: weight of the newest run in the smoothed cost.
SMOOTHING = 0.3


@dataclass
class RedrawPacer:
    """``delay = pacer.next_delay(due_s, started_s, ended_s)`` after each run; ``period_s`` is the current one."""

    base_period_s: float
    max_slowdown: float = MAX_SLOWDOWN
    busy_fraction: float = BUSY_FRACTION
    cost_s: float = 0.0
    period_s: float = field(init=False)
    peak_slowdown: float = field(init=False, default=1.0)  # the largest slowdown so far

    def __post_init__(self) -> None:
        if not self.base_period_s > 0:
            raise ValueError(f"base_period_s must be > 0, got {self.base_period_s!r}")
        self.period_s = self.base_period_s

    @property
    def slowdown(self) -> float:
        """period / base period (1.0: full rate)."""
        return self.period_s / self.base_period_s

    def next_delay(self, due_s: float, started_s: float, ended_s: float) -> float:
        """The run was due at ``due_s``, started at ``started_s`` and ended at ``ended_s``: the delay to the
        next run (s). Lateness beyond one period counts as one period (a suspended laptop is not load)."""
        late = min(max(started_s - due_s, 0.0), self.period_s)
        work = max(ended_s - started_s, 0.0)
        self.cost_s += SMOOTHING * (late + work - self.cost_s)
        want = self.cost_s / self.busy_fraction
        self.period_s = min(max(want, self.base_period_s), self.base_period_s * self.max_slowdown)
        self.peak_slowdown = max(self.peak_slowdown, self.slowdown)
        return max(self.period_s - work, MIN_DELAY_FRACTION * self.base_period_s)


def paced(screen: Any, redraw: Callable[[], None], hz: float) -> RedrawPacer:
    """Run ``redraw`` about ``hz`` times a second on ``screen``'s timers (a Textual ``Screen``: ``set_timer``,
    ``is_attached``) while it is attached, less often while redrawing is costly; the pacer (its
    ``peak_slowdown``) is returned. The one impure helper here: it reads the monotonic clock."""
    pacer = RedrawPacer(1.0 / hz)
    due = time.monotonic() + pacer.base_period_s

    def run() -> None:
        nonlocal due
        started = time.monotonic()
        try:
            redraw()
        finally:
            ended = time.monotonic()
            delay = pacer.next_delay(due, started, ended)
            due = ended + delay
            if screen.is_attached:
                screen.set_timer(delay, run)

    screen.set_timer(pacer.base_period_s, run)
    return pacer
