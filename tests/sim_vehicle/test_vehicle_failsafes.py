"""The ground-station failsafes of the sans-IO vehicle, on a fake wall clock (``vehicle_harness``), no
sleeping: GCS heartbeat loss -> hold after COM_DL_LOSS_T -> land after COM_DLL_LAND_T more, and offboard
set-point loss -> hold after COM_OF_LOSS_T. These timers run on wall time, so the tests run the fake wall
clock at a different rate from simulation time and check each rule fires on the first control period past
its wall-time threshold."""

from __future__ import annotations

import math

import pytest

from link.codec import Codec
from link.dialect import mav
from tests.sim_vehicle.vehicle_harness import (
    AUTO_LAND,
    AUTO_LOITER,
    MAIN_OFFBOARD,
    MAIN_POSCTL,
    OFFBOARD,
    POSCTL,
    GroundLink,
    Received,
    position_ned,
)

ACCEPTED = mav.MAV_RESULT_ACCEPTED
EPS = 1e-9


def fires_first_tick_after(link: GroundLink, event: Received, since_wall_s: float,
                           threshold_s: float) -> None:
    """``event`` came in the first control period whose wall time is more than ``threshold_s`` after
    ``since_wall_s`` (one period of the fake wall clock, ``link.tick_wall_s``, is the resolution)."""
    waited_s = event.wall_s - since_wall_s
    assert threshold_s < waited_s <= threshold_s + link.tick_wall_s + EPS, (
        f"fired {waited_s:.4f} s of wall time after the reference; expected in ({threshold_s}, "
        f"{threshold_s + link.tick_wall_s:.4f}]")


def hovering(speed: float, **params: float) -> GroundLink:
    """Hovering in POSCTL (not hold, to see the switch), GCS heartbeats at 1 Hz wall, ``params`` set."""
    link = GroundLink(speed=speed, heartbeat_period_s=1.0)
    for name, value in params.items():
        assert link.set_param(name, value) == pytest.approx(value)
    link.fly_to_hover()
    assert link.set_mode(MAIN_POSCTL) == ACCEPTED
    assert link.heartbeat().custom_mode == POSCTL
    return link


@pytest.mark.parametrize("speed", [2.0, 0.5])  # simulation at 2x / 0.5x wall time: the timers follow the wall
def test_gcs_heartbeat_loss_holds_after_com_dl_loss_t_then_lands_after_com_dll_land_t(speed: float) -> None:
    link = hovering(speed, COM_DL_LOSS_T=2.0, COM_DLL_LAND_T=3.0)
    mark = len(link.log)
    link.step(round(3.0 / link.tick_wall_s))  # 3 s of wall time with heartbeats: longer than COM_DL_LOSS_T
    assert not [t for t in link.statustexts(mark) if "GCS" in t]
    assert link.heartbeat().custom_mode == POSCTL

    link.heartbeat_period_s = None  # the ground station falls silent
    t_last_wall_s = link.last_heartbeat_wall_s
    assert t_last_wall_s is not None
    lost = link.until_text("GCS connection lost", max_s=10.0)
    fires_first_tick_after(link, lost, t_last_wall_s, 2.0)
    assert lost.msg.severity <= mav.MAV_SEVERITY_WARNING
    hb = link.heartbeat()
    assert hb.custom_mode == AUTO_LOITER
    assert hb.system_status == mav.MAV_STATE_CRITICAL  # armed, in a failsafe
    assert link.landed_state() == mav.MAV_LANDED_STATE_IN_AIR

    land = link.until_text("GCS still lost: landing", max_s=10.0)
    fires_first_tick_after(link, land, lost.wall_s, 3.0)
    assert link.heartbeat().custom_mode == AUTO_LAND
    link.until_text("Landed", max_s=15.0)
    assert link.landed_state() == mav.MAV_LANDED_STATE_ON_GROUND


def test_heartbeats_in_time_keep_the_failsafe_off() -> None:
    link = hovering(1.0, COM_DL_LOSS_T=1.0)
    link.heartbeat_period_s = 0.9  # just inside COM_DL_LOSS_T
    mark = len(link.log)
    link.step_s(5.0)
    assert not [t for t in link.statustexts(mark) if "GCS" in t]
    assert link.heartbeat().system_status == mav.MAV_STATE_ACTIVE


def test_heartbeats_from_other_than_a_ground_station_do_not_count() -> None:
    link = hovering(1.0, COM_DL_LOSS_T=1.5)
    t_last_gcs_wall_s = link.last_heartbeat_wall_s
    assert t_last_gcs_wall_s is not None
    link.heartbeat_type = mav.MAV_TYPE_ONBOARD_CONTROLLER  # a companion computer keeps beating
    lost = link.until_text("GCS connection lost", max_s=5.0)
    fires_first_tick_after(link, lost, t_last_gcs_wall_s, 1.5)


def test_gcs_back_during_the_hold_ends_the_failsafe_and_the_vehicle_keeps_holding() -> None:
    link = hovering(1.0, COM_DL_LOSS_T=1.0, COM_DLL_LAND_T=5.0)
    link.heartbeat_period_s = None
    lost = link.until_text("GCS connection lost", max_s=3.0)
    link.step_s(1.0)
    link.heartbeat_period_s = 1.0
    back = link.until_text("GCS connection regained", max_s=1.0)
    assert back.wall_s == pytest.approx(link.last_heartbeat_wall_s)  # the very tick the heartbeat came
    hb = link.heartbeat()
    assert hb.system_status == mav.MAV_STATE_ACTIVE
    assert hb.custom_mode == AUTO_LOITER
    mark = len(link.log)
    link.step_s(6.0 - (link.wall_s - lost.wall_s))  # past the time the landing would have come
    assert "GCS still lost: landing" not in link.statustexts(mark)
    assert link.landed_state() == mav.MAV_LANDED_STATE_IN_AIR


def test_no_ground_station_ever_heard_means_no_heartbeat_failsafe() -> None:
    link = GroundLink()  # flies without a GCS heartbeat at all (a MAVSDK script may not send one)
    link.set_param("COM_DL_LOSS_T", 1.0)
    link.fly_to_hover()
    mark = len(link.log)
    link.step_s(4.0)
    assert not [t for t in link.statustexts(mark) if "GCS" in t]
    assert link.heartbeat().custom_mode == AUTO_LOITER


def test_heartbeat_loss_on_the_ground_does_not_trigger_the_failsafe() -> None:
    link = GroundLink(heartbeat_period_s=1.0)
    link.set_param("COM_DL_LOSS_T", 1.0)
    link.step(2)
    assert link.arm() == ACCEPTED
    link.heartbeat_period_s = None
    mark = len(link.log)
    link.step_s(1.5)  # less than COM_DISARM_LAND: still armed on the ground
    assert not [t for t in link.statustexts(mark) if "GCS" in t]
    assert link.heartbeat().system_status == mav.MAV_STATE_ACTIVE


class OtherStation:
    """A second ground station (or someone spoofing one) on the same link: its own sysid/compid, GCS HEARTBEATs
    every ``period_s`` of wall time while ``on``."""

    def __init__(self, sysid: int, compid: int = 190, period_s: float = 0.5) -> None:
        self.codec = Codec(sysid=sysid, compid=compid)
        self.period_s, self.on, self.last_wall_s = period_s, True, None

    def __call__(self, link: GroundLink) -> None:
        if self.on and (self.last_wall_s is None or link.wall_s - self.last_wall_s >= self.period_s - EPS):
            hb = mav.MAVLink_heartbeat_message(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3)
            link.vehicle.receive(self.codec.encode(hb), link.wall_s)
            self.last_wall_s = link.wall_s

    def command(self, link: GroundLink, command: int, *params: float) -> int:
        p = list(params) + [math.nan] * (7 - len(params))
        out = link.vehicle.receive(self.codec.encode(mav.MAVLink_command_long_message(1, 1, command, 0, *p)),
                                   link.wall_s)
        acks = [f.msg for d in out for f in Codec(sysid=self.codec.sysid, compid=9).decode_datagram(d)
                if f.name == "COMMAND_ACK"]
        assert len(acks) == 1
        return int(acks[0].result)


@pytest.mark.parametrize("spoofed", [(254, 190), (255, 191)])  # another sysid; the same sysid, another compid
def test_another_stations_heartbeat_does_not_silence_the_failsafe_of_the_station_in_control(
        spoofed: tuple[int, int]) -> None:
    link = hovering(1.0, COM_DL_LOSS_T=1.5)  # our station (255/190) armed it and holds control
    spoofer = OtherStation(*spoofed)
    link.before_tick.append(spoofer)
    link.step_s(2.0)
    link.heartbeat_period_s = None  # the station in control falls silent; the other one keeps beating
    t_last = link.last_heartbeat_wall_s
    assert t_last is not None
    lost = link.until_text("GCS connection lost", max_s=5.0)
    fires_first_tick_after(link, lost, t_last, 1.5)
    assert link.heartbeat().custom_mode == AUTO_LOITER
    assert spoofer.last_wall_s is not None and spoofer.last_wall_s > lost.wall_s - 0.5  # it was beating all along


def test_before_anyone_holds_control_any_ground_stations_heartbeat_counts_and_control_moves_with_commands() -> None:
    link = GroundLink(heartbeat_period_s=None)
    other = OtherStation(254)
    link.before_tick.append(other)
    link.set_param("COM_DL_LOSS_T", 1.5)
    link.step(2)
    assert other.command(link, mav.MAV_CMD_COMPONENT_ARM_DISARM, 1.0, 0.0) == ACCEPTED  # 254 takes control
    assert other.command(link, mav.MAV_CMD_NAV_TAKEOFF) == ACCEPTED
    link.until_text("Takeoff complete", max_s=15.0)
    link.heartbeat_period_s = 1.0  # our station beats but only asks for data: 254 keeps control
    mark = len(link.log)
    link.step_s(3.0)
    assert not [t for t in link.statustexts(mark) if "GCS" in t]
    other.on = False  # the station in control goes; ours still beats
    assert other.last_wall_s is not None
    lost = link.until_text("GCS connection lost", max_s=5.0)
    fires_first_tick_after(link, lost, other.last_wall_s, 1.5)
    took_wall_s = link.wall_s
    assert link.set_mode(MAIN_POSCTL) == ACCEPTED  # our station takes control: its (recent) heartbeat counts now
    back = link.until_text("GCS connection regained", max_s=2.0)
    assert back.wall_s <= took_wall_s + link.tick_wall_s + EPS  # at the next control period


# ------------------------------------------------------------------ offboard
class SetpointStream:
    """SET_POSITION_TARGET_LOCAL_NED every ``period_s`` of wall time while ``on``."""

    def __init__(self, ned_m: tuple[float, float, float], period_s: float = 0.1) -> None:
        self.ned_m, self.period_s = ned_m, period_s
        self.on = True
        self.last_wall_s: float | None = None

    def __call__(self, link: GroundLink) -> None:
        if self.on and (self.last_wall_s is None or link.wall_s - self.last_wall_s >= self.period_s - EPS):
            link.offboard_setpoint(*self.ned_m)
            self.last_wall_s = link.wall_s


def test_offboard_needs_set_points_first() -> None:
    link = GroundLink()
    link.fly_to_hover()
    mark = len(link.log)
    assert link.set_mode(MAIN_OFFBOARD) == mav.MAV_RESULT_TEMPORARILY_REJECTED
    assert "Offboard refused: no recent set-points" in link.statustexts(mark)
    assert link.heartbeat().custom_mode == AUTO_LOITER


@pytest.mark.parametrize("speed", [0.5, 2.0])
def test_offboard_set_point_loss_holds_after_com_of_loss_t(speed: float) -> None:
    link = GroundLink(speed=speed)
    assert link.set_param("COM_OF_LOSS_T", 0.5) == 0.5
    link.fly_to_hover()
    stream = SetpointStream((1.0, 0.0, -2.5))  # 1 m north at the takeoff height
    link.before_tick.append(stream)
    link.step(1)
    assert link.set_mode(MAIN_OFFBOARD) == ACCEPTED
    link.step_s(4.0)
    assert link.heartbeat().custom_mode == OFFBOARD
    north, east, _ = position_ned(link)
    assert north == pytest.approx(1.0, abs=0.2) and east == pytest.approx(0.0, abs=0.2)

    stream.on = False
    assert stream.last_wall_s is not None
    lost = link.until_text("Offboard set-points lost: holding", max_s=5.0)
    fires_first_tick_after(link, lost, stream.last_wall_s, 0.5)
    assert link.heartbeat().custom_mode == AUTO_LOITER
    here = position_ned(link)
    link.step_s(2.0)
    assert position_ned(link) == pytest.approx(here, abs=0.2)  # holds where it was
