"""The TUI's pure models alone: track, live hover score, mission plan, form parsing, plot geometry."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from controllers.metrics import hover_score
from gcs.client.state import Home
from gcs.tui.flight import parse_gust
from gcs.tui.mission import parse_waypoint
from gcs.tui.models import (
    SCORE_PERIOD_S,
    LiveHover,
    MissionPlan,
    TrackHistory,
    Waypoint,
    parse_number,
    parse_triple,
)
from gcs.tui.params import matches, parse_param_value
from gcs.tui.session import Session
from gcs.tui.status import hover_lines
from gcs.tui.track import nice_ticks, plot_limits
from link.dialect import mav
from link.profile import GustCommand

HOME = Home(37.4, 127.1, 50.0)


def test_track_keeps_30_s_and_thins() -> None:
    tr = TrackHistory()
    for i in range(4000):  # 80 s at 50 Hz
        tr.add(i * 0.02, float(i), -float(i))
    e, n = tr.east_north(max_points=10_000)
    assert len(e) == len(tr) == 1501 and e[0] == 2499.0 and e[-1] == 3999.0 and n[-1] == -3999.0
    e, n = tr.east_north(max_points=300)
    assert len(e) <= 300 and e[-1] == 3999.0  # the newest point is always drawn
    tr.add(1.0, 7.0, 8.0)  # time went backwards: a reboot, the track starts afresh
    assert tr.east_north() == ([7.0], [8.0])


def test_live_hover_is_the_offline_score_on_the_same_samples() -> None:
    rng = np.random.default_rng(3)
    t = np.arange(0.0, 40.0, 0.02)
    pos = np.column_stack([1 + 0.05 * np.sin(t), 1 + 0.03 * np.cos(2 * t), 1 + rng.normal(0, 0.01, t.size)])
    wind_t = np.arange(0.0, 40.0, 0.1)
    wind = np.where((wind_t > 10) & (wind_t < 30), 4.0, 0.0)
    live = LiveHover((1.0, 1.0, 1.0))
    for w_t, w in zip(wind_t, wind, strict=True):
        live.add_wind(float(w_t), float(w))
    for ti, p in zip(t, pos, strict=True):
        live.add_position(float(ti), *map(float, p))
    got = live.update()
    want = hover_score(t, pos, (1.0, 1.0, 1.0), wind_t_s=wind_t, wind_h_speed_m_s=wind)
    assert got == want
    assert 10.0 <= got.window_s[0] <= 10.2 and 29.8 <= got.window_s[1] <= 30.0
    assert live.update() is None  # no new vehicle time yet
    live.add_position(40.0 + SCORE_PERIOD_S, 1.0, 1.0, 1.0)
    assert live.update() is not None and len(live.history) == 2


def test_live_hover_restarts_on_a_new_objective() -> None:
    live = LiveHover()
    for i in range(100):
        live.add_position(i * 0.1, 0.0, 0.0, 0.0)
    assert live.update() is not None
    assert live.score.rms_3d_m == pytest.approx(math.sqrt(3))  # type: ignore[union-attr]
    live.set_objective((0.0, 0.0, 0.0))
    assert live.score is None and live.samples == 0 and not live.history
    live.add_position(20.0, 0.0, 0.0, 0.1)
    assert live.update().rms_3d_m == pytest.approx(0.1)  # type: ignore[union-attr]


def test_mission_plan_edits() -> None:
    plan = MissionPlan()
    assert plan.add() == 0 and plan.waypoints == [Waypoint(0.0, 0.0, 2.5)]
    assert plan.add() == 1 and plan.waypoints[1] == Waypoint(1.0, 0.0, 2.5)
    plan.set(1, n_m=3.0, hold_s=2.0)
    assert plan.add(after=0) == 1 and plan.waypoints[1] == Waypoint(1.0, 0.0, 2.5)
    assert [w.n_m for w in plan.waypoints] == [0.0, 0.0, 3.0]
    assert plan.move(2, -5) == 0 and plan.waypoints[0].n_m == 3.0
    plan.remove(0)
    assert len(plan.waypoints) == 2
    with pytest.raises(ValueError, match="height must be in"):
        plan.set(0, u_m=-1.0)
    with pytest.raises(ValueError, match="east must be in"):
        plan.set(0, e_m=math.nan)
    with pytest.raises(ValueError, match="unknown waypoint fields"):
        plan.set(0, speed=3.0)
    with pytest.raises(IndexError, match="no waypoint 5"):
        plan.remove(5)
    assert plan.waypoints == [Waypoint(0.0, 0.0, 2.5), Waypoint(1.0, 0.0, 2.5)]  # failed edits changed nothing


def test_mission_items_round_trip_through_home() -> None:
    plan = MissionPlan([Waypoint(0.0, 0.0, 2.0), Waypoint(10.0, 0.0, 2.5, 3.0), Waypoint(10.0, -20.0, 4.0)])
    items = plan.to_items(HOME)
    assert [i.seq for i in items] == [0, 1, 2] and [i.current for i in items] == [1, 0, 0]
    assert all(i.frame == mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT and i.command == mav.MAV_CMD_NAV_WAYPOINT
               for i in items)
    assert items[0].x == round(HOME.lat_deg * 1e7) and items[0].y == round(HOME.lon_deg * 1e7)
    assert items[1].y > items[0].y and items[2].x < items[0].x  # east = +lon, south = −lat
    assert [i.z for i in items] == [2.0, 2.5, 4.0] and items[1].param1 == 3.0
    back = MissionPlan.from_items(items, HOME).waypoints
    for w, b in zip(plan.waypoints, back, strict=True):
        assert (b.e_m, b.n_m, b.u_m, b.hold_s) == pytest.approx((w.e_m, w.n_m, w.u_m, w.hold_s), abs=0.02)


@pytest.mark.parametrize(("text", "err"), [("1,2", "expected three"), ("1,x,3", "not a number"),
                                            ("1,nan,3", "must be finite"), ("", "expected three")])
def test_parse_triple_refuses(text: str, err: str) -> None:
    with pytest.raises(ValueError, match=err):
        parse_triple(text, "objective")


def test_form_parsers() -> None:
    assert parse_triple(" 1, 2 3 ", "o") == (1.0, 2.0, 3.0)
    assert parse_number("-2.5", "x") == -2.5
    want = GustCommand(3.0, 5.0, 225.0, 25.0)
    assert parse_gust({"min": "3", "max": "5", "from": "225", "duration": "25"}) == want
    # the profile's one validation: a direction is any angle, normalised (400 deg is 40 deg)
    assert parse_gust({"min": "1", "max": "3", "from": "400", "duration": "1"}).from_deg == 40.0
    for texts, err in (({"min": "5", "max": "3", "from": "0", "duration": "1"}, "min <= max"),
                       ({"min": "1", "max": "31", "from": "0", "duration": "1"}, "<= 30 m/s"),
                       ({"min": "1", "max": "3", "from": "0", "duration": "-1"}, "duration"),
                       ({"min": "1", "max": "inf", "from": "0", "duration": "1"}, "finite"),
                       ({"min": "1", "max": "x", "from": "0", "duration": "1"}, "not a number")):
        with pytest.raises(ValueError, match=err):
            parse_gust(texts)
    assert parse_waypoint({"e": "1", "n": "2", "u": "3", "hold": "4"}) == Waypoint(1.0, 2.0, 3.0, 4.0)
    with pytest.raises(ValueError, match="height"):
        parse_waypoint({"e": "1", "n": "2", "u": "500", "hold": "0"})
    assert parse_param_value("3", mav.MAV_PARAM_TYPE_INT32) == 3.0
    assert parse_param_value("0.25", mav.MAV_PARAM_TYPE_REAL32) == 0.25
    with pytest.raises(ValueError, match="whole number"):
        parse_param_value("1.5", mav.MAV_PARAM_TYPE_INT32)
    with pytest.raises(ValueError, match="not a number"):
        parse_param_value("fast", mav.MAV_PARAM_TYPE_REAL32)
    assert matches("CTL_LAW", "law") and not matches("MIS_TAKEOFF_ALT", "law")


def test_plot_geometry() -> None:
    assert nice_ticks(-5.5, 6.5, 4) == [-5.0, 0.0, 5.0]
    assert nice_ticks(-1.01, 1.99, 2) == [-1.0, 0.0, 1.0]
    (x0, x1), (y0, y1) = plot_limits([(0.0, 0.0), (10.0, 1.0)], 48, 11)
    assert x0 < 0.0 and x1 > 10.0 and y0 < 0.0 and y1 > 1.0
    per_dot_x = (x1 - x0) / (2 * (48 - 6))
    per_dot_y = (y1 - y0) / (4 * (11 - 4))
    assert per_dot_x == pytest.approx(per_dot_y)  # equal scale: a circle looks round
    (x0, x1), _ = plot_limits([], 48, 11)
    assert x1 - x0 >= 3.0  # never narrower than ±1.5 m


def test_hover_panel_text() -> None:
    live = LiveHover((1.0, 1.0, 1.0))
    assert hover_lines(live, None) == ["obj 1, 1, 1 m (default)", "RMS -- m", "no samples yet", "not recording (s)"]
    live.set_objective((1.0, 1.0, 1.0))
    assert hover_lines(live, None)[0] == "obj 1, 1, 1 m"
    for i in range(50):
        live.add_position(i * 0.1, 1.0, 1.05, 1.0)
    live.update()
    lines = hover_lines(live, Path("/tmp/x/flight.mcap"))
    assert lines[1].startswith("RMS 0.050 m") and "100 %" in lines[2] and lines[-1] == "REC flight.mcap"
    assert all(len(line) <= 28 for line in lines)


def test_session_record_paths(tmp_path: Path) -> None:
    s = Session(tmp_path / "a.mcap")
    assert s.start_recording() == tmp_path / "a.mcap"
    with pytest.raises(RuntimeError, match="already recording"):
        s.start_recording()
    assert s.stop_recording() == tmp_path / "a.mcap" and s.recorder is None
    assert s.start_recording() == tmp_path / "a-2.mcap"
    s.stop_recording()
    assert (tmp_path / "a.mcap").stat().st_size > 0 and (tmp_path / "a-2.mcap").exists()
    assert Session().next_record_path().parent == Path("flights")
