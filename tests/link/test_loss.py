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


# ------------------------------------------------------------------ with the sender's clock

def feed_stamped(counter: LossCounter, keep: list[bool], rx_time: list[float], rate_hz: float = RATE_HZ) -> None:
    """Frame k is stamped k / rate by the sender and received at ``rx_time[k]``."""
    for k, ok in enumerate(keep):
        if ok:
            counter.add(k % 256, rx_time[k], k / rate_hz)


def test_receiver_stall_is_not_loss() -> None:
    """The receiver is busy for 1.5 s: 450 frames wait in its socket and arrive at once. On the receive clock
    alone that looks like 256 lost; on the sender's clock it is none."""
    n = 3000
    rx = [k / RATE_HZ for k in range(n)]
    for k in range(600, 1050):
        rx[k] = 1050 / RATE_HZ + (k - 600) * 1e-5
    plain, stamped = LossCounter(), LossCounter()
    feed(plain, [True] * n)  # (no stall: the reference)
    for k in range(n):
        stamped.add(k % 256, rx[k], k / RATE_HZ)
    assert plain.stats().lost == 0 and stamped.stats().lost == 0
    rx_only = LossCounter()
    for k in range(n):
        rx_only.add(k % 256, rx[k])
    assert rx_only.stats().lost > 0  # what the sender's clock is for


def test_burst_dropped_while_the_queue_was_full() -> None:
    """300 frames dropped by a full socket queue: received back to back (no silence on the receive clock),
    counted whole from the sender's clock."""
    n = 3000
    keep = [True] * n
    rx = [k / RATE_HZ for k in range(n)]
    for k in range(1000, 1300):
        keep[k] = False
    for k in range(1300, 1400):
        rx[k] = rx[999] + (k - 1299) * 1e-5
    c = LossCounter()
    feed_stamped(c, keep, rx)
    s = c.stats()
    assert (s.lost, s.bursts, s.longest_burst) == (300, 1, 300)


def test_one_bogus_sender_stamp_is_not_loss() -> None:
    c = LossCounter()
    for k in range(2000):
        stamp = k / RATE_HZ + (3600.0 if k == 1000 else 0.0)  # one frame an hour ahead
        c.add(k % 256, k / RATE_HZ, stamp)
    for k in range(2000, 2400):
        stamp = k / RATE_HZ - (5000.0 if k == 2100 else 0.0)  # one far behind
        c.add(k % 256, k / RATE_HZ, stamp)
    assert c.stats().lost == 0


def test_sender_restart_then_long_gap() -> None:
    """The sender's clock restarts (a reboot) and later 600 frames are lost in a 2-s gap."""
    c = LossCounter()
    k = 0
    for j in range(1500):
        c.add(k % 256, k / RATE_HZ, 100.0 + j / RATE_HZ)
        k += 1
    for j in range(3000):
        if not 1000 <= j < 1600:
            c.add(k % 256, k / RATE_HZ, j / RATE_HZ)
        k += 1
    assert c.stats().lost == 600


def test_messages_without_a_stamp_carry_the_clock() -> None:
    """Every third frame (a HEARTBEAT, say) has no timestamp; a 700-frame burst is still counted."""
    c = LossCounter()
    for k in range(4000):
        if 2000 <= k < 2700:
            continue
        c.add(k % 256, k / RATE_HZ, None if k % 3 == 0 else k / RATE_HZ)
    assert c.stats().lost == 700


def test_unstamped_frame_after_a_receiver_stall_is_not_loss() -> None:
    """The first frame read after a 1-s stall is a HEARTBEAT (no stamp): it must not be decided on the receive
    clock (that said ~300 lost, and fed the rate: a runaway)."""
    c = LossCounter()
    n = 6000
    for k in range(n):
        stalled = 1000 <= k < 1300 or 4000 <= k < 4300
        rx = (1300 if k < 1300 else 4300) / RATE_HZ + k * 1e-6 if stalled else k / RATE_HZ
        c.add(k % 256, rx, None if k % 7 in (0, 1) or k in (1000, 4000) else k / RATE_HZ)
    s = c.stats()
    assert (s.lost, s.bursts) == (0, 0)


def test_long_run_with_stalls_unstamped_frames_and_bursts_is_exact() -> None:
    """Random receiver stalls (frames held, then read at once), a third of the frames unstamped, bursts of
    1..900 lost: the total is exact."""
    rng = random.Random(3)
    c = LossCounter()
    n = 60_000
    keep = [True] * n
    k = 100
    while k < n - 1000:
        if rng.random() < 0.003:
            run = rng.randint(1, 900)
            keep[k:k + run] = [False] * run
            k += run
        k += 1
    rx = [j / RATE_HZ for j in range(n)]
    for _ in range(40):  # stalls: everything sent in [a, a + T) is read at a + T
        a = rng.randrange(n - 600)
        end = a + rng.randint(30, 450)
        for j in range(a, end):
            rx[j] = end / RATE_HZ + (j - a) * 1e-6
    for j in range(n):
        if keep[j]:
            c.add(j % 256, rx[j], None if j % 3 == 0 else j / RATE_HZ)
    assert c.stats().lost == keep.count(False)


def test_a_gap_longer_than_the_jump_limit_counts_whole() -> None:
    """A receiver blocked while the sender's clock ran 25 s (a 2.5-s stall at --speed 10): every frame the
    kernel dropped is counted, from the stamps; a stamp that far ahead is confirmed by the next frame."""
    c = LossCounter()
    keep = [True] * 20_000
    keep[3000:3000 + 7500] = [False] * 7500
    for k, ok in enumerate(keep):
        if ok:
            c.add(k % 256, k / (10 * RATE_HZ) if k < 3000 else 3000 / (10 * RATE_HZ) + (k - 10_500) * 1e-6
                  if k < 11_000 else k / (10 * RATE_HZ), None if k % 4 == 0 else k / RATE_HZ)
    s = c.stats()
    assert s.lost == 7500
    # the first frame after the gap has no stamp: the sequence places it 76 frames on, and the stamped frame
    # after it adds the 7,424 the time says; one burst counted as two
    assert (s.bursts, s.longest_burst) == (2, 7424)
