"""Non-finite and absurd values (NaN, ±inf, float32 max) never reach the client's state as positions, and the
TUI's track plot draws whatever it is given: sans-IO state folding, the plot's pure limits and ticks, and the
real plotext widget rendered in a headless Textual app."""

from __future__ import annotations

import math

import pytest

from gcs.client.state import State, apply
from gcs.tui.track import TrackPlot, TrackView, nice_ticks, plot_limits
from link.dialect import mav

BAD = [math.inf, -math.inf, math.nan]


def _lpos(x: float, y: float = 0.0, z: float = -1.0, vx: float = 0.0, t_ms: int = 1000) -> object:
    return mav.MAVLink_local_position_ned_message(t_ms, x, y, z, vx, 0.0, 0.0)


@pytest.mark.parametrize("bad", BAD)
@pytest.mark.parametrize("field", range(6))
def test_a_non_finite_local_position_is_counted_not_stored(bad: float, field: int) -> None:
    s = State()
    assert apply(s, _lpos(1.0, 2.0, -3.0))
    vals = [1.5, 2.5, -3.5, 0.0, 0.0, 0.0]
    vals[field] = bad
    apply(s, mav.MAVLink_local_position_ned_message(1020, *vals))
    assert s.position_ned == (1.0, 2.0, -3.0) and s.position_enu == (2.0, 1.0, 3.0)
    assert s.velocity_ned == (0.0, 0.0, 0.0)
    assert s.nonfinite == {"LOCAL_POSITION_NED": 1}
    apply(s, _lpos(4.0, t_ms=1040))  # the next good sample is applied
    assert s.position_ned == (4.0, 0.0, -1.0) and s.snapshot().nonfinite == {"LOCAL_POSITION_NED": 1}


def test_non_finite_attitude_and_wind_are_counted_not_stored() -> None:
    s = State()
    apply(s, mav.MAVLink_attitude_message(10, 0.1, 0.2, 0.3, 0, 0, 0))
    apply(s, mav.MAVLink_wind_cov_message(10_000, 1.0, 0.0, 0.0, 0, 0, 0, 0, 0))
    before = (s.attitude_deg, s.wind)
    apply(s, mav.MAVLink_attitude_message(20, math.nan, 0.2, 0.3, 0, 0, 0))
    apply(s, mav.MAVLink_wind_cov_message(20_000, math.inf, 0.0, 0.0, 0, 0, 0, 0, 0))
    assert (s.attitude_deg, s.wind) == before
    assert s.nonfinite == {"ATTITUDE": 1, "WIND_COV": 1}
    # CTL is kept raw (a diagnostic array), but a non-finite or absurd law index is not a law
    ctl = [0.0] * 58
    ctl[37] = math.inf
    apply(s, mav.MAVLink_debug_float_array_message(1, b"CTL", 1, ctl))
    ctl[37] = 3.0e38
    apply(s, mav.MAVLink_debug_float_array_message(2, b"CTL", 1, ctl))
    assert s.law is None and s.ctl is not None and s.ctl[37] == pytest.approx(3.0e38, rel=1e-6)


@pytest.mark.parametrize("lo,hi", [(-math.inf, 1.0), (0.0, math.inf), (math.nan, 1.0), (-1.7e308, 1.7e308)])
def test_nice_ticks_of_non_finite_limits_are_empty(lo: float, hi: float) -> None:
    assert nice_ticks(lo, hi) == []


def test_plot_limits_leave_out_non_finite_and_absurd_points() -> None:
    good = [(0.0, 0.0), (1.0, 1.0)]
    want = plot_limits(good, 80, 24)
    for bad in ([(math.inf, 0.0)], [(0.0, math.nan)], [(-math.inf, math.inf)], [(3.4e38, 1.0)]):
        got = plot_limits(good + bad, 80, 24)
        assert got == want and all(math.isfinite(v) for lim in got for v in lim)


@pytest.mark.parametrize("bad", [*BAD, 3.4e38])
def test_the_track_plot_renders_non_finite_values(bad: float) -> None:
    """One LOCAL_POSITION_NED with x = +inf killed gcs tui (OverflowError in nice_ticks; NaN limits in plotext)."""
    import asyncio

    from textual.app import App, ComposeResult

    class Plot(App[None]):
        def compose(self) -> ComposeResult:
            yield TrackPlot()

    async def main() -> str:
        app = Plot()
        async with app.run_test(size=(80, 24)) as pilot:
            plot = app.query_one(TrackPlot)
            plot.show(TrackView(east_m=[0.0, 0.5, bad, 1.0], north_m=[0.0, bad, 0.5, 1.0],
                                objective_en_m=(bad, 1.0), waypoints_en_m=[(bad, 0.0), (1.0, 1.0)],
                                wind_toward_en_m_s=(bad, 1.0), current_waypoint=0))
            await pilot.pause()
            plot.show(TrackView(east_m=[bad], north_m=[bad]))  # nothing finite at all
            await pilot.pause()
            return plot.plt.build()

    text = asyncio.run(main())
    assert "E m" in text
