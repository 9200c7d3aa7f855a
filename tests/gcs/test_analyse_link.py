"""``gcs analyse`` link figures that bursts cannot hide (issue 11, part 3), the mode timeline's heartbeat gaps,
and one bogus ``time_boot_ms`` that is not a reboot. Synthetic flights from tests/gcs/analyse_logs.py."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from gcs.analysis import analyse_file, render_text
from gcs.analysis.clock import clock_segments
from tests.gcs.analyse_logs import SynthFlight, constant, write_flight


def test_a_five_second_blackout_counts_every_frame(tmp_path: Path) -> None:
    """5 s without any frame: ~530 frames. The 8-bit sequence alone said 530 mod 256 - 1 = 17 (or 0)."""
    f = SynthFlight(pos=constant((0.0, 0.0, 0.0)), duration_s=30.0, gust_s=None, drop_s=(10.0, 15.0))
    r = analyse_file(write_flight(tmp_path / "blackout.mcap", f))
    src = next(s for s in r.link.sources if (s["sysid"], s["compid"]) == (1, 1))
    assert f.dropped > 500
    assert src["lost"] == f.dropped
    assert (src["bursts"], src["longest_burst"]) == (1, f.dropped)
    assert src["longest_silence_s"] == pytest.approx(5.0, abs=0.03)
    assert r.link.longest_silence_s == src["longest_silence_s"]
    gaps = r.summary.heartbeat_gaps
    assert len(gaps) == 1 and gaps[0]["duration_s"] == pytest.approx(6.0, abs=0.05)  # beats at 9 s and 15 s
    assert gaps[0]["t_s"] == pytest.approx(9.0, abs=0.05) and gaps[0]["end_t_s"] == pytest.approx(15.0, abs=0.05)
    text = render_text(r)
    assert "[no heartbeat 9.0-15.0s" in text and f"{f.dropped:,} lost" in text and "in 1 burst(s)" in text


def test_short_blackout_timeline_counts_but_does_not_draw(tmp_path: Path) -> None:
    """2 s: one heartbeat missing: a gap in the JSON, counted in the text, not drawn (the client's LOST is 3.5 s)."""
    f = SynthFlight(pos=constant((0.0, 0.0, 0.0)), duration_s=20.0, gust_s=None, drop_s=(10.5, 11.5))
    r = analyse_file(write_flight(tmp_path / "short.mcap", f))
    assert len(r.summary.heartbeat_gaps) == 1 and r.summary.heartbeat_gaps[0]["duration_s"] == pytest.approx(2.0)
    text = render_text(r)
    assert "[no heartbeat" not in text and "heartbeats missing: 1 gap(s)" in text


def test_one_bogus_time_boot_ms_is_not_a_reboot(tmp_path: Path) -> None:
    """One position sample says time_boot_ms = 0 (25 s back): it is dropped, nothing before it is."""
    f = SynthFlight(pos=constant((0.0, 0.0, 0.0)), duration_s=30.0, gust_s=None, bogus_boot_s=20.0)
    r = analyse_file(write_flight(tmp_path / "bogus.mcap", f))
    assert r.clock_restarts == 0 and r.bogus_timestamps == 1
    assert r.summary.duration_s == pytest.approx(30.0)
    assert "bogus time_boot_ms" in render_text(r)


def test_a_real_reboot_is_still_one(tmp_path: Path) -> None:
    f = SynthFlight(pos=constant((0.0, 0.0, 0.0)), duration_s=30.0, gust_s=None, restart_s=20.0)
    r = analyse_file(write_flight(tmp_path / "reboot.mcap", f))
    assert r.clock_restarts == 1 and r.bogus_timestamps == 0
    assert r.summary.duration_s == pytest.approx(10.0)


@pytest.mark.parametrize(("boot_ms", "restarts", "bogus"), [
    ([1000, 1020, 1040, 0, 1060, 1080, 1100], [], [3]),  # one sample far back
    ([1000, 1020, 1040, 900_000, 1060, 1080, 1100], [], [3]),  # one sample far ahead
    ([5000, 5020, 5040, 0, 20, 40, 60, 80, 100], [3], []),  # a reboot: 5 samples from the new origin
    ([5000, 5020, 5040, 0, 20, 40, 60], [], [3, 4, 5, 6]),  # 4 at the end of the file: not confirmed
    ([5000, 5020, 0, 5040, 0, 20, 40, 60, 80], [4], [2]),  # a bogus one, then a reboot
    ([5000, 4500, 5040, 5060], [], []),  # 0.5 s back is jitter, not a restart
])
def test_clock_rule(boot_ms: list[int], restarts: list[int], bogus: list[int]) -> None:
    seg = clock_segments(np.array(boot_ms, dtype=float))
    assert seg.restarts == restarts and np.flatnonzero(seg.bogus).tolist() == bogus
