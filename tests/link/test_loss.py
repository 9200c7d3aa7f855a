"""link.loss: loss from sequence numbers and time, with fake clocks (no I/O, no wall time)."""

from __future__ import annotations

import random

import pytest

from link.loss import LossCounter

RATE_HZ = 300.0


def feed(counter: LossCounter, keep: list[bool], rate_hz: float = RATE_HZ, t0_s: float = 0.0) -> None:
    """The source sends frame k (seq k mod 256) at t0 + k / rate; ``keep[k]`` says whether it arrives."""
    for k, ok in enumerate(keep):
        if ok:
            counter.add(k % 256, t0_s + k / rate_hz)


def test_no_loss() -> None:
    c = LossCounter()
    feed(c, [True] * 2000)
    s = c.stats()
    assert (s.received, s.lost, s.bursts, s.longest_burst) == (2000, 0, 0, 0)
    assert s.longest_silence_s == pytest.approx(1 / RATE_HZ)
    assert s.rate_hz == pytest.approx(RATE_HZ)


@pytest.mark.parametrize("burst", [1, 5, 127, 128, 129, 200, 255, 256, 257, 300, 1000, 9461])
def test_one_burst_of_any_length(burst: int) -> None:
    """A burst of any length counts exactly: 256, 300, 9461 frames no longer look like 0, 44, 245."""
    keep = [True] * 500 + [False] * burst + [True] * 500
    c = LossCounter()
    feed(c, keep)
    s = c.stats()
    assert (s.received, s.lost, s.bursts, s.longest_burst) == (1000, burst, 1, burst)
    assert s.longest_silence_s == pytest.approx((burst + 1) / RATE_HZ)


def test_issue_case_83_percent_missing() -> None:
    """Like the issue's recording: ~11,340 sent, 1,879 received in bursts: loss ~83 %, not 31 %."""
    rng = random.Random(1)
    keep: list[bool] = []
    while len(keep) < 11_340:  # runs of 10-40 received, then 50-250 lost
        keep += [True] * rng.randint(10, 40) + [False] * rng.randint(50, 250)
    keep = keep[:11_339] + [True]
    c = LossCounter()
    feed(c, keep)
    s = c.stats()
    first = keep.index(True)
    assert s.received == sum(keep)
    assert s.lost == len(keep) - first - sum(keep)
    assert s.loss_fraction > 0.8


def test_random_loss_exact() -> None:
    """20 % independent loss: every lost frame counted, bursts = runs of consecutive losses."""
    rng = random.Random(7)
    keep = [True] * 20 + [rng.random() > 0.2 for _ in range(20_000)] + [True]
    c = LossCounter()
    feed(c, keep)
    runs = [0]
    for ok in keep:
        if ok:
            runs.append(0)
        else:
            runs[-1] += 1
    runs = [r for r in runs if r]
    s = c.stats()
    assert s.lost == keep.count(False)
    assert s.bursts == len(runs)
    assert s.longest_burst == max(runs)


def test_bursty_sender() -> None:
    """A sender that puts each tick's 6 frames on the wire at once (50 ticks/s): the rate is still right."""
    c = LossCounter()
    k, lost_from = 0, 3000
    for tick in range(1000):
        for _j in range(6):
            if not lost_from <= k < lost_from + 400:
                c.add(k % 256, tick / 50.0)
            k += 1
    s = c.stats()
    assert s.rate_hz == pytest.approx(300.0, rel=0.05)
    assert s.lost == 400


def test_late_frame_takes_its_loss_back() -> None:
    c = LossCounter()
    for k in range(20):
        c.add(k, k * 0.01)
    c.add(21, 0.21)  # 20 missing
    assert c.stats().lost == 1
    assert c.add(20, 0.211) == -1  # it arrives late
    s = c.stats()
    assert (s.lost, s.late) == (0, 1)
    assert c.add(22, 0.22) == 0


def test_duplicate_and_reordering_are_not_loss() -> None:
    c = LossCounter()
    for k in range(50):
        c.add(k, k * 0.01)
    c.add(49, 0.495)  # the same frame over a second link
    c.add(30, 0.496)  # an old frame repeated
    c.add(50, 0.50)
    s = c.stats()
    assert (s.lost, s.duplicates, s.late) == (0, 1, 1)


def test_first_frames_without_rate_use_the_sequence_only() -> None:
    c = LossCounter()
    c.add(0, 0.0)
    c.add(5, 0.1)
    c.add(250, 0.2)  # a step of 245 with no rate known yet: taken for a late frame
    s = c.stats()
    assert (s.lost, s.late) == (4, 1)


def test_slow_source_silence() -> None:
    """A 1 Hz source (a GCS heartbeat) silent for 10 s lost 9 frames."""
    c = LossCounter()
    for k in range(20):
        c.add(k, float(k))
    c.add(30, 30.0)
    s = c.stats()
    assert (s.lost, s.bursts) == (10, 1)
    assert s.longest_silence_s == pytest.approx(11.0)


def test_clock_step_back_is_zero_time() -> None:
    c = LossCounter()
    for k in range(30):
        c.add(k, k * 0.01)
    c.add(30, -100.0)  # the receive clock stepped back
    c.add(31, 0.31)
    assert c.stats().lost == 0
