"""Missions on the sans-IO vehicle, in memory (``vehicle_harness``): uploaded through link's sans-IO
``MissionClient``, started with MAV_CMD_MISSION_START and flown by stepping the vehicle, watched as a ground
station sees it: MISSION_CURRENT on every change, MISSION_ITEM_REACHED once per item (DO_ items too), hold
times, DO_CHANGE_SPEED, and the landing at the end."""

from __future__ import annotations

import math

import numpy as np
import pytest

from link.dialect import mav
from link.frames import enu_to_geodetic
from link.mission import MissionItem
from sim_vehicle.vehicle.core import VehicleConfig
from tests.sim_vehicle.vehicle_harness import AUTO_MISSION, NAN, GroundLink, Received

ACCEPTED = mav.MAV_RESULT_ACCEPTED
REL_ALT = mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
HOME = VehicleConfig().home
ALT_M = 2.0
WP1_NED = (3.0, 0.0, -ALT_M)  # 3 m north of home
WP2_NED = (3.0, 4.0, -ALT_M)  # then 4 m east


def item(seq: int, command: int, *, ned: tuple[float, float, float] | None = None, p1: float = 0.0,
         p2: float = 0.0, z: float = 0.0, frame: int = REL_ALT) -> MissionItem:
    """A MISSION_ITEM_INT; ``ned`` a position (m from home; x/y 0 means 'here')."""
    x = y = 0
    if ned is not None:
        lat, lon, _ = enu_to_geodetic(np.array([ned[1], ned[0], -ned[2]]), HOME)
        x, y, z = round(lat * 1e7), round(lon * 1e7), -ned[2]
    return MissionItem(seq=seq, frame=frame, command=command, current=int(seq == 0), autocontinue=1,
                       param1=p1, param2=p2, param3=0.0, param4=NAN, x=x, y=y, z=z)


def survey() -> list[MissionItem]:
    return [
        item(0, mav.MAV_CMD_NAV_TAKEOFF, z=ALT_M),
        item(1, mav.MAV_CMD_NAV_WAYPOINT, ned=WP1_NED, p1=1.0, p2=0.3),  # hold 1 s there
        item(2, mav.MAV_CMD_DO_CHANGE_SPEED, p2=1.0, frame=mav.MAV_FRAME_MISSION),  # 1 m/s from now on
        item(3, mav.MAV_CMD_NAV_WAYPOINT, ned=WP2_NED, p2=0.3),
        item(4, mav.MAV_CMD_NAV_LAND),  # here
    ]


def fly(link: GroundLink, items: list[MissionItem], *, max_s: float = 60.0) -> Received:
    """Upload, arm, MISSION_START; step until MISSION_CURRENT says the mission is complete."""
    assert link.upload_mission(items) == mav.MAV_MISSION_ACCEPTED
    assert link.arm() == ACCEPTED
    assert link.command(mav.MAV_CMD_MISSION_START, 0, len(items) - 1) == ACCEPTED
    return link.step_until(lambda r: r.name == "MISSION_CURRENT"
                           and r.msg.mission_state == mav.MISSION_STATE_COMPLETE, max_s=max_s,
                           what="MISSION_CURRENT with mission_state COMPLETE")


def reached(link: GroundLink, since: int = 0) -> list[Received]:
    return link.received("MISSION_ITEM_REACHED", since)


def current_seqs(link: GroundLink, since: int = 0) -> list[int]:
    """MISSION_CURRENT's seq as it changed (the 1-Hz stream repeats it in between)."""
    seqs: list[int] = []
    for r in link.received("MISSION_CURRENT", since):
        if not seqs or seqs[-1] != r.msg.seq:
            seqs.append(int(r.msg.seq))
    return seqs


def positions(link: GroundLink, t0_s: float, t1_s: float) -> np.ndarray:
    """LOCAL_POSITION_NED (x, y, z, vx, vy, vz) sent in [t0_s, t1_s] of simulation time."""
    return np.array([[r.msg.x, r.msg.y, r.msg.z, r.msg.vx, r.msg.vy, r.msg.vz]
                     for r in link.received("LOCAL_POSITION_NED") if t0_s <= r.t_s <= t1_s])


def test_upload_through_the_mission_client_announces_the_mission() -> None:
    link = GroundLink()
    link.step(1)
    mark = len(link.log)
    assert link.upload_mission(survey()) == mav.MAV_MISSION_ACCEPTED
    cur = link.received("MISSION_CURRENT", mark)[-1].msg
    assert (cur.seq, cur.total, cur.mission_state) == (0, 5, mav.MISSION_STATE_NOT_STARTED)


def test_mission_start_without_a_mission_is_denied() -> None:
    link = GroundLink()
    link.step(1)
    assert link.arm() == ACCEPTED
    assert link.command(mav.MAV_CMD_MISSION_START, 0, 0) == mav.MAV_RESULT_DENIED


def test_survey_mission_reaches_every_item_in_order_and_lands() -> None:
    link = GroundLink()
    link.step(1)
    mark = len(link.log)
    done = fly(link, survey())
    assert link.heartbeat().custom_mode != AUTO_MISSION  # the mission is over

    hits = reached(link, mark)
    assert [int(r.msg.seq) for r in hits] == [0, 1, 2, 3, 4]
    assert current_seqs(link, mark) == [0, 1, 2, 3, 4]
    assert (done.msg.seq, done.msg.total) == (4, 5)
    assert "Mission finished" in link.statustexts(mark)
    assert link.landed_state() == mav.MAV_LANDED_STATE_ON_GROUND
    t = {int(r.msg.seq): r.t_s for r in hits}
    assert t[0] < t[1] <= t[2] < t[3] < t[4]

    # takeoff: at its altitude when reached
    z_takeoff = positions(link, t[0] - 0.05, t[0])[-1, 2]
    assert z_takeoff == pytest.approx(-ALT_M, abs=0.2)
    # waypoint 1: reached within its acceptance radius and held there for its 1 s before the next item
    held = positions(link, t[1] - 1.0 + 0.02, t[1])
    assert len(held) >= 40
    assert np.all(np.linalg.norm(held[:, :3] - np.array(WP1_NED), axis=1) <= 0.35), held[:, :3]
    # leg 1 at MPC_XY_CRUISE (2 m/s), leg 2 after DO_CHANGE_SPEED at 1 m/s
    leg1 = positions(link, t[0], t[1])
    leg2 = positions(link, t[2], t[3])
    cruise2 = positions(link, t[2] + 1.5, t[3] - 1.5)  # the middle of the 4 m leg: at its cruise speed
    assert np.median(np.hypot(cruise2[:, 3], cruise2[:, 4])) == pytest.approx(1.0, abs=0.15)
    assert np.max(np.hypot(leg2[:, 3], leg2[:, 4])) < 1.5 < np.max(np.hypot(leg1[:, 3], leg1[:, 4]))
    end = positions(link, t[3] - 0.05, t[3])[-1, :3]
    assert np.linalg.norm(end - np.array(WP2_NED)) <= 0.35
    # landed where the land item said ('here': at waypoint 2)
    link.step(1)
    x, y, z = positions(link, link.t_s - 0.05, link.t_s)[-1, :3]
    assert math.hypot(x - WP2_NED[0], y - WP2_NED[1]) <= 0.3 and abs(z) <= 0.1


def test_unsupported_item_is_skipped_but_still_reached() -> None:
    items = [item(0, mav.MAV_CMD_NAV_TAKEOFF, z=1.5),
             item(1, mav.MAV_CMD_DO_SET_SERVO, p1=1.0, p2=1500.0, frame=mav.MAV_FRAME_MISSION),
             item(2, mav.MAV_CMD_NAV_WAYPOINT, ned=(1.0, 0.0, -1.5), p2=0.3)]
    link = GroundLink()
    link.step(1)
    mark = len(link.log)
    fly(link, items)
    assert [int(r.msg.seq) for r in reached(link, mark)] == [0, 1, 2]
    assert any("Mission item 1" in t and "not supported" in t for t in link.statustexts(mark))
    assert link.landed_state() == mav.MAV_LANDED_STATE_IN_AIR  # no land item: it holds at the end


def test_mission_start_at_a_later_item_skips_the_ones_before() -> None:
    items = [item(0, mav.MAV_CMD_NAV_TAKEOFF, z=1.5),
             item(1, mav.MAV_CMD_NAV_WAYPOINT, ned=(2.0, 0.0, -1.5), p2=0.3),
             item(2, mav.MAV_CMD_NAV_WAYPOINT, ned=(0.0, 1.0, -1.5), p2=0.3)]
    link = GroundLink()
    link.step(1)
    assert link.upload_mission(items) == mav.MAV_MISSION_ACCEPTED
    assert link.arm() == ACCEPTED
    mark = len(link.log)
    assert link.command(mav.MAV_CMD_MISSION_START, 2, 2) == ACCEPTED  # first item 2: it takes off toward it
    link.step_until(lambda r: r.name == "MISSION_ITEM_REACHED", max_s=20.0, what="MISSION_ITEM_REACHED")
    assert [int(r.msg.seq) for r in reached(link, mark)] == [2]
    assert current_seqs(link, mark) == [2]
