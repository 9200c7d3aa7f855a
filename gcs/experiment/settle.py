"""The settle rule of ``gcs experiment``, sans-IO: fed (vehicle time, position, velocity) samples, it says
whether the vehicle has settled at the objective. No clock of its own: only the samples' vehicle time counts,
so a stream that stops (or whose clock stands still) never settles.

**Windows.** The position and the velocity are averaged over the last ``AVERAGE_S`` (1 s) of vehicle time,
time-weighted: a sample stands for the time since the previous sample, but for at most ``SAMPLE_SPAN_S``
(0.25 s). A lost sample thus widens its successor's weight instead of leaving a hole that fails the window,
and a long silence is not filled with a stale value. A window is *valid* when its samples cover at least
``MIN_COVERAGE`` (50 %) of it.

**Verdict at each sample** (once an objective is set): *in* when the window is valid, the mean position is
within ``RADIUS_M`` (0.1 m, 3-D) of the objective and the mean velocity's magnitude is below ``SPEED_M_S``
(0.1 m/s); *out* when the window is valid and either fails; *unknown* when the window is not valid (too few
samples). *Out* restarts the hold; *unknown* neither counts for it nor restarts it.

**Settled**: at least ``HOLD_S`` (2 s) of vehicle time since the first *in* verdict of the current hold, and
the samples with an *in* verdict cover at least ``MIN_COVERAGE`` of that time.

**Or held still** (a vehicle that hovers on GPS): the same hold, on a second verdict, *still*: the window is
valid, its mean position is within ``GPS_RADIUS_M`` (0.5 m, EKF2's GPS position noise) of the objective, its
mean speed below ``SPEED_M_S``, and the mean position has stayed within ``STILL_M`` (0.1 m) of where it was
when the hold began. PX4 flying our Iris on its EKF holds its *estimate* 0.05-0.3 m off the objective as the
estimator fuses the GPS's slow error (measured), so the absolute 0.1 m never held for 2 s in 40 s; a vehicle
that has stopped where its estimator puts the objective is as settled as it gets. A vehicle on ground truth
(ours) meets the 0.1 m rule first, so its Experiment I is unchanged. ``settled_by`` says which rule fired:
``"radius"`` or ``"still"`` (the experiment reports it, with the distance). A silence longer than
``AVERAGE_S`` (nothing is known of a whole window) or vehicle time going back (a reboot) restarts the
windows and the hold. A sample with a non-finite time, position or velocity is ignored, as if lost.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

RADIUS_M = 0.1
SPEED_M_S = 0.1
GPS_RADIUS_M = 0.5  # m: how far from the objective a still vehicle may settle (EKF2_GPS_P_NOISE, 0.5 m)
STILL_M = 0.1  # m: how far the window's mean position may wander during a "still" hold
HOLD_S = 2.0
AVERAGE_S = 1.0
SAMPLE_SPAN_S = 0.25  # vehicle s one sample may stand for (50 Hz stream: 12 lost samples in a row)
MIN_COVERAGE = 0.5  # fraction of a window (and of the hold) that the samples must cover

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class _Sample:
    t_s: float
    span_s: float  # vehicle s this sample stands for, ending at t_s
    pos: Vec3
    vel: Vec3


class SettleRule:
    """Time-weighted 1-s windows with a minimum coverage, and the 2-s hold (module docstring).

    ``add(t_s, pos, vel)`` per sample (any frame, ENU or NED, as long as both agree with ``objective``);
    ``track(objective)`` starts (or restarts) the rule against a point; ``settled`` the verdict."""

    def __init__(self, *, radius_m: float = RADIUS_M, speed_m_s: float = SPEED_M_S, hold_s: float = HOLD_S,
                 average_s: float = AVERAGE_S, sample_span_s: float = SAMPLE_SPAN_S,
                 min_coverage: float = MIN_COVERAGE, gps_radius_m: float = GPS_RADIUS_M,
                 still_m: float = STILL_M) -> None:
        self.radius_m, self.speed_m_s, self.hold_s = radius_m, speed_m_s, hold_s
        self.gps_radius_m, self.still_m = gps_radius_m, still_m
        self.still_since: float | None = None  # vehicle s of the "still" hold's first verdict
        self._still_from: Vec3 | None = None  # the window's mean position when that hold began
        self._still_covered_s = 0.0
        self.average_s, self.sample_span_s, self.min_coverage = average_s, sample_span_s, min_coverage
        self._win: deque[_Sample] = deque()
        self.t_s: float | None = None  # vehicle time of the latest sample
        self.objective: Vec3 | None = None
        self.inside_since: float | None = None  # vehicle s of the hold's first *in* verdict
        self._in_covered_s = 0.0  # vehicle s covered by *in* samples since inside_since
        self.mean_pos: Vec3 | None = None  # of the latest window (None before any sample)
        self.mean_vel: Vec3 | None = None
        self.coverage = 0.0  # of the latest window, 0..1
        self.restarts = 0  # windows restarted (a silence longer than a window, time going back)
        self.skipped = 0  # samples ignored for a non-finite time, position or velocity

    # ------------------------------------------------------------------ feeding

    def track(self, objective: Vec3) -> None:
        """Judge against ``objective`` from the next sample on (the windows keep their samples)."""
        self.objective = objective
        self._reset_hold()

    def add(self, t_s: float, pos: Vec3, vel: Vec3) -> None:
        """One sample at vehicle time ``t_s`` (s)."""
        if not all(math.isfinite(x) for x in (t_s, *pos, *vel)):
            self.skipped += 1  # as if lost: the next sample's span covers its time
            return
        prev = self.t_s
        if prev is not None and t_s == prev:
            return  # the same instant again (a duplicate): nothing new
        if prev is not None and (t_s < prev or t_s - prev > self.average_s):
            # time went back (a reboot), or nothing is known of a whole window: start over
            self._restart()
            prev = None
        self.t_s = t_s
        span = 0.0 if prev is None else min(t_s - prev, self.sample_span_s)
        sample = _Sample(t_s, span, pos, vel)
        self._win.append(sample)
        lo = t_s - self.average_s
        while self._win and self._win[0].t_s <= lo:
            self._win.popleft()
        self._update_means(lo)
        if self.objective is not None:
            self._judge(sample)

    # ------------------------------------------------------------------ verdict

    @property
    def window_valid(self) -> bool:
        return self.coverage >= self.min_coverage

    @property
    def mean_distance_m(self) -> float:
        """Distance of the window's mean position to the objective (nan without either)."""
        if self.objective is None or self.mean_pos is None:
            return math.nan
        return math.dist(self.mean_pos, self.objective)

    @property
    def mean_speed_m_s(self) -> float:
        """|window's mean velocity| (nan before any sample)."""
        return math.nan if self.mean_vel is None else math.hypot(*self.mean_vel)

    @property
    def held_s(self) -> float:
        """Vehicle s since the hold began (0 without one)."""
        if self.inside_since is None or self.t_s is None:
            return 0.0
        return self.t_s - self.inside_since

    @property
    def settled(self) -> bool:
        return self.settled_by is not None

    @property
    def settled_by(self) -> str | None:
        """``"radius"`` (within RADIUS_M for HOLD_S), ``"still"`` (held still within GPS_RADIUS_M for HOLD_S), or
        None (not settled)."""
        held = self.held_s
        if (self.inside_since is not None and held >= self.hold_s
                and self._in_covered_s >= self.min_coverage * held):
            return "radius"
        if self.still_since is not None and self.t_s is not None:
            still = self.t_s - self.still_since
            if still >= self.hold_s and self._still_covered_s >= self.min_coverage * still:
                return "still"
        return None

    # ------------------------------------------------------------------ internals

    def _update_means(self, lo: float) -> None:
        wsum = 0.0
        psum, vsum = [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]
        for s in self._win:
            w = min(s.span_s, s.t_s - lo)  # the part of the sample's span inside (lo, t]
            if w <= 0.0:
                continue
            wsum += w
            for i in range(3):
                psum[i] += w * s.pos[i]
                vsum[i] += w * s.vel[i]
        self.coverage = wsum / self.average_s
        if wsum > 0.0:
            self.mean_pos = (psum[0] / wsum, psum[1] / wsum, psum[2] / wsum)
            self.mean_vel = (vsum[0] / wsum, vsum[1] / wsum, vsum[2] / wsum)
        else:  # the first sample after a (re)start: it stands for no time yet, but it is all we know
            last = self._win[-1]
            self.mean_pos, self.mean_vel = last.pos, last.vel

    def _judge(self, sample: _Sample) -> None:
        if not self.window_valid:
            return  # unknown: neither counts for the hold nor restarts it
        slow = self.mean_speed_m_s < self.speed_m_s
        if self.mean_distance_m <= self.radius_m and slow:
            if self.inside_since is None:
                self.inside_since = sample.t_s
                self._in_covered_s = 0.0
            else:
                self._in_covered_s += sample.span_s
        else:
            self.inside_since, self._in_covered_s = None, 0.0
        assert self.mean_pos is not None  # a valid window has a mean
        near = self.mean_distance_m <= self.gps_radius_m and slow
        if near and self._still_from is not None and math.dist(self.mean_pos, self._still_from) <= self.still_m:
            self._still_covered_s += sample.span_s
        elif near:  # (re)start the still hold here
            self.still_since, self._still_from, self._still_covered_s = sample.t_s, self.mean_pos, 0.0
        else:
            self.still_since, self._still_from, self._still_covered_s = None, None, 0.0

    def _reset_hold(self) -> None:
        self.inside_since = None
        self._in_covered_s = 0.0
        self.still_since, self._still_from, self._still_covered_s = None, None, 0.0

    def _restart(self) -> None:
        self._win.clear()
        self.coverage = 0.0
        self.restarts += 1
        self._reset_hold()
