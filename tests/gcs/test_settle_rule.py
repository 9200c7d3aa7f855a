"""The settle rule of ``gcs experiment`` (gcs.experiment.settle), sans-IO: synthetic 50 Hz LOCAL_POSITION_NED
streams on a fake vehicle clock, with uniform loss, bursts of loss, silences, a frozen clock, non-finite
samples and a reboot. A hover at the objective settles whatever the loss; a stream that carries no news
(frozen, stopped, too sparse) never does."""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator

import numpy as np
import pytest

from gcs.experiment.settle import HOLD_S, SettleRule

OBJ = (1.0, 1.0, 1.0)
RATE_HZ = 50.0
NOISE_M = 0.01  # the vehicle's position noise, as sim-vehicle's (docs/paper.md §6)


def hover(t_s: float, rng: np.random.Generator, offset_m: float = 0.0) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """A hover at OBJ (+ offset east) with sensor noise and a small limit cycle (2 cm, 0.5 Hz)."""
    cyc = 0.02 * math.sin(math.pi * t_s)
    pos = tuple(o + cyc + float(rng.normal(0, NOISE_M)) for o in OBJ)
    pos = (pos[0] + offset_m, pos[1], pos[2])
    v = 0.02 * math.pi * math.cos(math.pi * t_s)
    vel = tuple(v + float(rng.normal(0, 0.02)) for _ in range(3))
    return pos, vel


def stream(t_end_s: float, keep: Callable[[int, float], bool], seed: int = 0,
           offset_m: float = 0.0) -> Iterator[tuple[float, tuple[float, ...], tuple[float, ...]]]:
    rng = np.random.default_rng(seed)
    for k in range(int(t_end_s * RATE_HZ) + 1):
        t = k / RATE_HZ
        pos, vel = hover(t, rng, offset_m)
        if keep(k, t):
            yield t, pos, vel


def settle_time(samples: Iterator[tuple[float, tuple[float, ...], tuple[float, ...]]]) -> float | None:
    """Vehicle time of the first sample at which the rule says settled (None if never)."""
    rule = SettleRule()
    rule.track(OBJ)
    for t, pos, vel in samples:
        rule.add(t, pos, vel)  # type: ignore[arg-type]
        if rule.settled:
            return t
    return None


def test_a_full_stream_settles_after_the_hold() -> None:
    t = settle_time(stream(20.0, lambda k, t: True))
    assert t is not None and HOLD_S + 0.4 <= t <= HOLD_S + 1.1, t  # first valid window at 0.5 s, then 2 s


@pytest.mark.parametrize("loss", [0.1, 0.5, 0.8, 0.9])
def test_a_hover_settles_under_uniform_loss(loss: float) -> None:
    for seed in range(5):
        keep = np.random.default_rng(100 + seed).random(2000) >= loss
        t = settle_time(stream(20.0, lambda k, t, keep=keep: bool(keep[k]), seed=seed))
        assert t is not None and t < 8.0, (loss, seed, t)


@pytest.mark.parametrize(("burst_s", "period_s"), [(0.2, 0.4), (0.35, 0.5), (0.4, 0.5), (0.6, 1.0), (0.7, 1.0)])
def test_a_hover_settles_through_bursts_of_loss(burst_s: float, period_s: float) -> None:
    """Runs of lost samples (a starved receiver) of up to 0.7 s, dropping up to 80 % of the stream."""
    t = settle_time(stream(30.0, lambda k, t: (t % period_s) >= burst_s))
    assert t is not None and t < 12.0, t


def test_silences_longer_than_a_window_never_settle() -> None:
    """The documented limit: 1.1-s silences every 2 s leave whole windows unknown, and each restarts the hold."""
    assert settle_time(stream(60.0, lambda k, t: (t % 2.0) >= 1.1)) is None


def test_random_bursts_like_a_loaded_machine() -> None:
    """Bursts of 5-40 lost samples at random places, about 60 % loss over all."""
    rng = np.random.default_rng(7)
    keep = np.ones(2000, dtype=bool)
    k = 0
    while k < keep.size:
        run = int(rng.integers(5, 40))
        keep[k:k + run] = False
        k += run + int(rng.integers(3, 20))
    assert 0.5 < 1 - keep.mean() < 0.8
    t = settle_time(stream(30.0, lambda k, t: bool(keep[k])))
    assert t is not None and t < 10.0, t


def test_a_frozen_clock_never_settles() -> None:
    """The same time_boot_ms over and over (a stream that repeats itself): no vehicle time passes."""
    rng = np.random.default_rng(1)
    rule = SettleRule()
    rule.track(OBJ)
    for _ in range(5000):
        pos, vel = hover(3.0, rng)
        rule.add(3.0, pos, vel)  # type: ignore[arg-type]
        assert not rule.settled


def test_a_stopped_stream_never_settles_and_a_silence_restarts_the_hold() -> None:
    rule = SettleRule()
    rule.track(OBJ)
    samples = list(stream(1.5, lambda k, t: True))
    for t, pos, vel in samples:  # 1.5 s in: the hold runs, not yet settled
        rule.add(t, pos, vel)  # type: ignore[arg-type]
    assert rule.inside_since is not None and not rule.settled
    # the stream stops: the rule has no clock of its own, nothing changes however long one waits
    assert not rule.settled
    # one sample 3 s later: nothing is known of the silence, the windows and the hold start over
    rng = np.random.default_rng(2)
    pos, vel = hover(4.5, rng)
    rule.add(4.5, pos, vel)  # type: ignore[arg-type]
    assert not rule.settled and rule.inside_since is None and rule.restarts == 1
    for t in np.arange(4.52, 6.0, 0.02):  # 1.5 s more: still short of a fresh hold
        pos, vel = hover(float(t), rng)
        rule.add(float(t), pos, vel)  # type: ignore[arg-type]
        assert not rule.settled


def test_a_stream_too_sparse_to_judge_never_settles() -> None:
    """One sample every 0.8 s covers less than half of each window: every verdict is unknown."""
    t = settle_time(stream(60.0, lambda k, t: k % 40 == 0))
    assert t is None


def test_off_the_objective_or_moving_never_settles() -> None:
    assert settle_time(stream(30.0, lambda k, t: True, offset_m=0.6)) is None  # beyond GPS_RADIUS_M
    assert settle_time(
        (t, (OBJ[0] + 0.12 * t / 30.0 - 0.06, OBJ[1], OBJ[2]), (0.12, 0.0, 0.0))  # steady drift 0.12 m/s
        for t in np.arange(0.0, 30.0, 0.02)) is None


Sample = tuple[float, tuple[float, ...], tuple[float, ...]]


def _rule_after(samples: Iterator[Sample]) -> tuple[float | None, SettleRule]:
    rule = SettleRule()
    rule.track(OBJ)
    for t, pos, vel in samples:
        rule.add(t, pos, vel)  # type: ignore[arg-type]
        if rule.settled:
            return t, rule
    return None, rule


def test_a_still_hover_off_the_objective_settles_as_still() -> None:
    """0.15 m off (a GPS hover: the estimate held off the objective) but still: settled by the "still" rule
    after the hold, not by the 0.1 m radius; at the objective it is the radius rule."""
    t, rule = _rule_after(stream(30.0, lambda k, t: True, offset_m=0.15))
    assert t is not None and rule.settled_by == "still" and 0.1 < rule.mean_distance_m < 0.2
    assert HOLD_S <= t < HOLD_S + 2.0
    t, rule = _rule_after(stream(30.0, lambda k, t: True))
    assert t is not None and rule.settled_by == "radius"


def test_a_hover_that_wanders_more_than_still_m_never_settles() -> None:
    """0.3 m off and wandering ±0.25 m with a 3-s period (the reported velocity kept under SPEED_M_S, so only
    the stillness can fail): the 1-s mean moves by more than STILL_M within every 2-s hold, so it never settles;
    the same wander at ±0.04 m settles, as "still"."""
    def wander(amp_m: float) -> Iterator[Sample]:
        for t in np.arange(0.0, 40.0, 0.02):
            w = 2 * math.pi / 3.0
            x = OBJ[0] + 0.3 + amp_m * math.sin(w * t)
            yield float(t), (x, OBJ[1], OBJ[2]), (amp_m * w * math.cos(w * t) * 0.2, 0.0, 0.0)
    assert _rule_after(wander(0.25))[0] is None
    t, rule = _rule_after(wander(0.04))
    assert t is not None and rule.settled_by == "still"


def test_leaving_the_radius_restarts_the_hold() -> None:
    rule = SettleRule()
    rule.track(OBJ)
    rng = np.random.default_rng(3)
    for k in range(int(1.8 * RATE_HZ)):
        t = k / RATE_HZ
        pos, vel = hover(t, rng)
        rule.add(t, pos, vel)  # type: ignore[arg-type]
    assert rule.inside_since is not None
    for k in range(int(1.8 * RATE_HZ), int(3.0 * RATE_HZ)):  # 0.3 m away for 1.2 s
        t = k / RATE_HZ
        pos, vel = hover(t, rng, offset_m=0.3)
        rule.add(t, pos, vel)  # type: ignore[arg-type]
        assert not rule.settled
    assert rule.inside_since is None


def test_time_going_back_restarts_and_non_finite_samples_are_skipped() -> None:
    rule = SettleRule()
    rule.track(OBJ)
    rng = np.random.default_rng(4)
    for k in range(int(1.5 * RATE_HZ)):
        t = 10.0 + k / RATE_HZ
        pos, vel = hover(t, rng)
        rule.add(t, pos, vel)  # type: ignore[arg-type]
    assert rule.inside_since is not None
    pos, vel = hover(0.0, rng)
    rule.add(0.5, pos, vel)  # type: ignore[arg-type]  # a reboot
    assert rule.inside_since is None and rule.restarts == 1
    # every third sample non-finite (x = +inf, NaN velocity, ...): ignored as if lost, the hover settles
    bad = [(math.inf, 1.0, 1.0), (1.0, math.nan, 1.0), (1.0, 1.0, -math.inf)]
    settled_at = None
    for k in range(1, 300):
        t = 0.5 + k / RATE_HZ
        pos, vel = hover(t, rng)
        if k % 3 == 0:
            pos = bad[k % 9 // 3]
        rule.add(t, pos, vel)  # type: ignore[arg-type]
        assert rule.mean_pos is not None and all(math.isfinite(x) for x in rule.mean_pos)
        if rule.settled and settled_at is None:
            settled_at = t
    assert settled_at is not None and rule.skipped == 99
