"""The vehicle's boot clock in receive order: restarts (a reboot, a new simulator) apart from bogus samples.

Rule, for ``time_boot_ms`` values v in receive order, with B = ``back_ms`` and K = ``confirm``:

* a sample more than B below the last accepted value is a *step back*;
* if it continues the timeline from before the last accepted value (≥ the accepted value before that − B),
  the last accepted value was one bogus sample ahead: it is dropped and the step back is accepted;
* else if it and the K − 1 samples after it are all more than B below the last accepted value and go forward
  among themselves (no step back of more than B), the clock *restarted* at it: a sustained restart;
* else it is one bogus sample: dropped, and the last accepted value stays the reference.

So one bogus ``time_boot_ms`` (even 1 s or an hour off, either way) costs that one sample; a reboot is K
samples that continue from a new origin. A restart in the last K − 1 samples of a file cannot be confirmed:
those samples are dropped as bogus.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: ms; a step back of more than this is either a restart or a bogus sample.
RESTART_BACK_MS = 1000.0
#: samples from the new origin on that make a step back a restart.
RESTART_CONFIRM = 5


@dataclass(frozen=True)
class ClockSegments:
    """``restarts``: index of the first sample after each restart; ``bogus``: bool mask of dropped samples."""

    restarts: list[int]
    bogus: np.ndarray


def clock_segments(boot_ms: np.ndarray, *, back_ms: float = RESTART_BACK_MS,
                   confirm: int = RESTART_CONFIRM) -> ClockSegments:
    """Apply the module's rule to ``boot_ms`` (shape (N,), receive order). NaN samples are bogus."""
    v = np.asarray(boot_ms, dtype=float)
    bogus = ~np.isfinite(v)
    restarts: list[int] = []
    good = np.flatnonzero(~bogus)
    if good.size == 0:
        return ClockSegments(restarts, bogus)
    last, before = int(good[0]), -1  # indices of the last two accepted samples
    for i in good[1:].tolist():
        if v[i] >= v[last] - back_ms:
            before, last = last, i
            continue
        if before >= 0 and v[i] >= v[before] - back_ms:  # v[last] was one bogus sample ahead
            bogus[last] = True
            last = i
            continue
        run = v[i:i + confirm]
        run = run[np.isfinite(run)]
        sustained = (run.size == confirm and bool(np.all(run < v[last] - back_ms))
                     and bool(np.all(np.diff(run) >= -back_ms)))
        if sustained:
            restarts.append(i)
            before, last = -1, i
        else:
            bogus[i] = True
    return ClockSegments(restarts, bogus)
