"""The vehicle's geofence, in memory (``vehicle_harness``): a fence upload is refused whole when bad (an error
MISSION_ACK, the previous fence kept), a stored fence is active at once, a breach is announced once with
PX4's texts and GF_ACTION taken (1 warn, 2 hold, 3 RTL, 4 terminate, 5 land), SYS_STATUS's GEOFENCE bits say
present / enabled / healthy, RTL returns to the closest rally point, GF_MAX_HOR_DIST is a fence of its own."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import replace

import pytest

from link.dialect import mav
from link.frames import DEFAULT_HOME, enu_to_geodetic
from link.mission import FENCE, RALLY, MissionClient, MissionDownloadDone, MissionItem, MissionUploadDone
from link.mission.fence import Circle, Polygon, RallyPoint, fence_items, rally_items
from tests.sim_vehicle.vehicle_harness import (
    AUTO_LAND,
    AUTO_LOITER,
    GCS_COMPID,
    GCS_SYSID,
    MAIN_OFFBOARD,
    OFFBOARD,
    GroundLink,
    position_ned,
)

ACCEPTED = mav.MAV_RESULT_ACCEPTED
AUTO_RTL = 4 << 16 | 5 << 24
GEOFENCE = mav.MAV_SYS_STATUS_GEOFENCE
BREACH = "Geofence: approaching or outside geofence"


def latlon(e_m: float, n_m: float) -> tuple[float, float]:
    lat, lon, _ = enu_to_geodetic([e_m, n_m, 0.0], DEFAULT_HOME)  # type: ignore[arg-type]
    return lat, lon


def circle(e_m: float, n_m: float, r_m: float, inclusion: bool = True) -> Circle:
    return Circle(*latlon(e_m, n_m), r_m, inclusion)


def transfer(link: GroundLink, start: object) -> object:
    """Run one sans-IO MissionClient operation to its end event (each message one datagram)."""
    client: MissionClient = start[0]  # type: ignore[index]
    pending = list(start[1].messages)  # type: ignore[index]
    for _ in range(1000):
        if not pending:
            break
        for r in link.send(pending.pop(0)):
            out = client.handle(r.frame, link.wall_s)
            pending.extend(out.messages)
            for ev in out.events:
                if isinstance(ev, (MissionUploadDone, MissionDownloadDone)):
                    return ev
    raise AssertionError("mission operation did not finish")


def client() -> MissionClient:
    return MissionClient(sysid=GCS_SYSID, compid=GCS_COMPID, target_system=1, target_component=1)


def upload(link: GroundLink, items: Sequence[MissionItem], mission_type: int = FENCE) -> int:
    c = client()
    ev = transfer(link, (c, c.upload(items, link.wall_s, mission_type)))
    assert isinstance(ev, MissionUploadDone)
    return int(ev.result)


def download(link: GroundLink, mission_type: int = FENCE) -> list[MissionItem]:
    c = client()
    ev = transfer(link, (c, c.download(link.wall_s, mission_type)))
    assert isinstance(ev, MissionDownloadDone) and ev.result == mav.MAV_MISSION_ACCEPTED
    return list(ev.items)


def fence_bits(link: GroundLink) -> tuple[bool, bool, bool]:
    """SYS_STATUS GEOFENCE (present, enabled, healthy)."""
    m = link.request(mav.MAVLINK_MSG_ID_SYS_STATUS)
    return (bool(m.onboard_control_sensors_present & GEOFENCE), bool(m.onboard_control_sensors_enabled & GEOFENCE),
            bool(m.onboard_control_sensors_health & GEOFENCE))


def hover_in_offboard(link: GroundLink, target_ne: list[float]) -> None:
    """Take off, then fly OFFBOARD to ``target_ne`` (north, east m), streamed every period."""
    link.fly_to_hover()
    link.before_tick.append(lambda g: g.offboard_setpoint(target_ne[0], target_ne[1], -2.5))
    link.step(5)
    assert link.set_mode(MAIN_OFFBOARD) == ACCEPTED
    assert link.heartbeat().custom_mode == OFFBOARD


# --- bad input: refused whole, nothing half-stored -------------------------------------------------
def _bad_uploads() -> list[tuple[str, list[MissionItem], int]]:
    good = fence_items([circle(0, 0, 5.0)])
    poly = fence_items([Polygon((latlon(-5, -5), latlon(5, -5), latlon(5, 5), latlon(-5, 5)))])
    return [
        ("polygon of 2 vertices", [replace(it, param1=2.0) for it in poly[:2]], mav.MAV_MISSION_INVALID_PARAM1),
        ("radius 0", [replace(good[0], param1=0.0)], mav.MAV_MISSION_INVALID_PARAM1),
        ("radius < 0", [replace(good[0], param1=-3.0)], mav.MAV_MISSION_INVALID_PARAM1),
        ("radius NaN", [replace(good[0], param1=math.nan)], mav.MAV_MISSION_INVALID_PARAM1),
        ("count says 5, 4 sent", [replace(it, param1=5.0) for it in poly], mav.MAV_MISSION_INVALID_PARAM1),
        ("counts disagree", [*poly[:3], replace(poly[3], param1=3.0)], mav.MAV_MISSION_INVALID_PARAM1),
        ("local frame", [replace(good[0], frame=mav.MAV_FRAME_LOCAL_NED)], mav.MAV_MISSION_UNSUPPORTED_FRAME),
        ("latitude 91", [replace(good[0], x=910000000)], mav.MAV_MISSION_INVALID_PARAM5_X),
        ("a waypoint", [replace(good[0], command=mav.MAV_CMD_NAV_WAYPOINT)], mav.MAV_MISSION_UNSUPPORTED),
    ]


@pytest.mark.parametrize(("what", "items", "result"), _bad_uploads(), ids=[b[0] for b in _bad_uploads()])
def test_a_bad_fence_is_refused_whole_with_a_reason_and_the_stored_fence_stays(
        what: str, items: list[MissionItem], result: int) -> None:
    link = GroundLink()
    stored = fence_items([circle(0, 0, 20.0)])
    assert upload(link, stored) == mav.MAV_MISSION_ACCEPTED
    mark = len(link.log)
    assert upload(link, items) == result
    texts = link.statustexts(mark)
    assert any(t.startswith("Geofence refused: item") for t in texts), texts
    assert download(link) == stored  # the previous fence, whole
    assert fence_bits(link) == (True, True, True)


def test_a_rally_point_with_a_bad_position_is_refused() -> None:
    link = GroundLink()
    good = rally_items([RallyPoint(*latlon(3, 3), 0.0)])
    assert upload(link, good, RALLY) == mav.MAV_MISSION_ACCEPTED
    bad = [replace(good[0], y=1900000000)]  # longitude 190
    assert upload(link, bad, RALLY) == mav.MAV_MISSION_INVALID_PARAM5_X
    assert download(link, RALLY) == good


# --- SYS_STATUS and activation -----------------------------------------------------------------
def test_sys_status_reports_no_fence_then_a_stored_enforced_one_then_a_cleared_one() -> None:
    link = GroundLink()
    assert fence_bits(link) == (False, False, True)  # nothing stored: not present, not enabled, no breach
    assert upload(link, fence_items([circle(0, 0, 10.0)])) == mav.MAV_MISSION_ACCEPTED
    assert fence_bits(link) == (True, True, True)
    assert link.set_param("GF_ACTION", 0) == 0
    assert fence_bits(link) == (True, False, True)  # stored, not enforced
    assert upload(link, []) == mav.MAV_MISSION_ACCEPTED
    assert fence_bits(link) == (False, False, True)


def test_a_fence_that_leaves_home_out_is_stored_but_not_enforced() -> None:
    link = GroundLink()
    mark = len(link.log)
    items = fence_items([circle(50, 0, 10.0)])
    assert upload(link, items) == mav.MAV_MISSION_ACCEPTED
    assert "Geofence invalid, doesn't contain Home position" in link.statustexts(mark)
    assert download(link) == items
    assert fence_bits(link) == (True, False, True)


# --- breaches ------------------------------------------------------------------------------------
@pytest.mark.parametrize(("action", "mode_after", "action_text"), [
    (1, OFFBOARD, None), (2, AUTO_LOITER, "Hold"), (3, AUTO_RTL, "RTL"), (4, None, "Terminate"),
    (5, AUTO_LAND, "Land")])
def test_flying_out_of_an_inclusion_circle_announces_once_and_takes_gf_action(
        action: int, mode_after: int | None, action_text: str | None) -> None:
    link = GroundLink(heartbeat_period_s=1.0)
    assert link.set_param("GF_ACTION", action) == action
    assert upload(link, fence_items([circle(0, 0, 3.0)])) == mav.MAV_MISSION_ACCEPTED
    hover_in_offboard(link, [0.0, 8.0])  # 8 m east, 5 m beyond the fence
    assert fence_bits(link) == (True, True, True)
    mark = len(link.log)
    link.until_text(BREACH, max_s=15.0)
    e_at_breach = position_ned(link)[1]
    assert 2.5 < e_at_breach < 4.5, e_at_breach
    link.step_s(3.0)
    texts = link.statustexts(mark)
    assert texts.count(BREACH) == 1, texts  # once per breach, not every check
    failsafe = [t for t in texts if t.startswith("Failsafe activated")]
    assert failsafe == ([] if action_text is None else [f"Failsafe activated: switching to {action_text}"])
    present, enabled, healthy = fence_bits(link)
    hb = link.heartbeat()
    if action == 4:
        assert not hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED  # terminated: motors off
        return
    assert hb.custom_mode == mode_after
    if action == 2:  # held where it was: stopped short of the offboard target
        assert position_ned(link)[1] < 6.0
        assert (present, enabled, healthy) == (True, True, False)
        assert hb.system_status == mav.MAV_STATE_CRITICAL
    if action == 1:  # warned only: it flew on to the target
        assert position_ned(link)[1] > 6.0 and not healthy
    if action == 3:  # back inside on the way home: healthy again, and it lands at home
        link.until_text("Landed", max_s=30.0)
        n, e, _ = position_ned(link)
        assert math.hypot(n, e) < 1.0
        assert fence_bits(link) == (True, True, True)


def test_back_inside_and_out_again_is_a_second_breach() -> None:
    link = GroundLink(heartbeat_period_s=1.0)
    assert link.set_param("GF_ACTION", 1) == 1
    assert upload(link, fence_items([circle(0, 0, 3.0)])) == mav.MAV_MISSION_ACCEPTED
    target = [0.0, 6.0]
    hover_in_offboard(link, target)
    mark = len(link.log)
    link.until_text(BREACH, max_s=15.0)
    target[1] = 0.0  # back home
    link.step_s(6.0)
    assert fence_bits(link)[2]
    target[1] = -6.0  # out to the west
    link.until_text(BREACH, max_s=15.0)
    assert link.statustexts(mark).count(BREACH) == 2


def test_rtl_returns_to_the_closest_rally_point() -> None:
    link = GroundLink(heartbeat_period_s=1.0)
    assert link.set_param("RTL_RETURN_ALT", 3.0) == 3.0
    assert upload(link, rally_items([RallyPoint(*latlon(6, 2), 0.0), RallyPoint(*latlon(-30, 0), 0.0)]),
                  RALLY) == mav.MAV_MISSION_ACCEPTED
    hover_in_offboard(link, [2.0, 8.0])
    link.step_s(6.0)
    assert link.command(mav.MAV_CMD_NAV_RETURN_TO_LAUNCH) == ACCEPTED
    link.until_text("Landed", max_s=40.0)
    n, e, _ = position_ned(link)
    assert math.hypot(n - 2.0, e - 6.0) < 1.0, (n, e)  # the rally point 6 m E 2 m N, not home nor the far one


def test_max_horizontal_distance_is_a_fence_without_items() -> None:
    link = GroundLink(heartbeat_period_s=1.0)
    assert fence_bits(link) == (False, False, True)
    assert link.set_param("GF_MAX_HOR_DIST", 4.0) == 4.0
    assert fence_bits(link) == (True, True, True)
    hover_in_offboard(link, [0.0, 8.0])
    mark = len(link.log)
    link.until_text("Geofence: exceeding maximum distance to Home", max_s=15.0)
    link.step_s(1.0)
    assert "Failsafe activated: switching to Hold" in link.statustexts(mark)
    assert link.heartbeat().custom_mode == AUTO_LOITER


def test_an_exclusion_circle_is_enforced() -> None:
    link = GroundLink(heartbeat_period_s=1.0)
    assert upload(link, fence_items([circle(6, 0, 2.0, inclusion=False)])) == mav.MAV_MISSION_ACCEPTED
    hover_in_offboard(link, [0.0, 8.0])
    link.until_text(BREACH, max_s=15.0)
    assert 3.5 < position_ned(link)[1] < 5.0
