"""RedrawPacer (gcs/tui/pacing.py) with a fake clock: full rate when redrawing is cheap, slower (bounded)
when it is costly or the loop is late, back to full rate when the cost falls; never a zero delay."""

from __future__ import annotations

import pytest

from gcs.tui.pacing import MAX_SLOWDOWN, MIN_DELAY_FRACTION, RedrawPacer


def _run(p: RedrawPacer, n: int, *, late_s: float, work_s: float, t: float = 0.0) -> tuple[float, list[float]]:
    delays = []
    due = t + p.base_period_s
    for _ in range(n):
        start = due + late_s
        end = start + work_s
        d = p.next_delay(due, start, end)
        assert d >= MIN_DELAY_FRACTION * p.base_period_s
        delays.append(d)
        due = end + d
    return due, delays


def test_cheap_redraws_keep_the_base_rate() -> None:
    p = RedrawPacer(0.1)
    _, delays = _run(p, 50, late_s=0.001, work_s=0.002)
    assert p.slowdown == pytest.approx(1.0)
    assert delays[-1] == pytest.approx(0.1 - 0.002)


def test_costly_redraws_slow_down_within_the_bound_and_recover() -> None:
    p = RedrawPacer(0.1)
    t, _ = _run(p, 50, late_s=0.05, work_s=0.03)  # 80 ms of a 100 ms period
    assert 2.0 < p.slowdown <= MAX_SLOWDOWN
    _run(p, 50, late_s=0.5, work_s=0.2, t=t)  # hopeless: capped
    assert p.slowdown == pytest.approx(MAX_SLOWDOWN)
    assert p.peak_slowdown == pytest.approx(MAX_SLOWDOWN)
    _run(p, 50, late_s=0.0, work_s=0.002, t=t)
    assert p.slowdown == pytest.approx(1.0)


def test_work_longer_than_the_period_still_leaves_a_delay() -> None:
    p = RedrawPacer(0.1)
    assert p.next_delay(0.0, 0.0, 5.0) == pytest.approx(MIN_DELAY_FRACTION * 0.1)


def test_bad_period() -> None:
    with pytest.raises(ValueError):
        RedrawPacer(0.0)
