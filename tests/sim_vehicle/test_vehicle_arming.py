"""Arming and disarming of the sans-IO vehicle, in memory with a fake wall clock (``vehicle_harness``):
the pre-arm checks, the ACK each request gets, what HEARTBEAT / SYS_STATUS / SERVO_OUTPUT_RAW then say,
and the auto-disarm after landing (COM_DISARM_LAND, simulation time)."""

from __future__ import annotations

import math

import pytest

from link.dialect import mav
from tests.sim_vehicle.vehicle_harness import H_S, NAN, GroundLink

ACCEPTED, DENIED = mav.MAV_RESULT_ACCEPTED, mav.MAV_RESULT_DENIED
ARM = mav.MAV_CMD_COMPONENT_ARM_DISARM
PREARM_OK = mav.MAV_SYS_STATUS_PREARM_CHECK


def prearm_healthy(link: GroundLink) -> bool:
    return bool(link.request(mav.MAVLINK_MSG_ID_SYS_STATUS).onboard_control_sensors_health & PREARM_OK)


def test_arm_on_the_ground_is_accepted_and_reported() -> None:
    link = GroundLink()
    link.step(5)
    hb = link.heartbeat()
    assert not hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED
    assert hb.system_status == mav.MAV_STATE_STANDBY
    assert prearm_healthy(link)
    mark = len(link.log)

    assert link.arm() == ACCEPTED
    assert "Armed" in link.statustexts(mark)
    hb = link.heartbeat()
    assert hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED
    assert hb.system_status == mav.MAV_STATE_ACTIVE
    assert link.landed_state() == mav.MAV_LANDED_STATE_ON_GROUND
    link.step(20)  # armed on the ground: rotors at idle, above the disarmed 900 µs
    servo = link.last("SERVO_OUTPUT_RAW").msg
    pwm = [servo.servo1_raw, servo.servo2_raw, servo.servo3_raw, servo.servo4_raw]
    assert all(1000 <= v < 1500 for v in pwm), pwm


def test_arm_when_armed_and_disarm_when_disarmed_are_accepted_without_a_change() -> None:
    link = GroundLink()
    link.step(1)
    mark = len(link.log)
    assert link.arm(False) == ACCEPTED
    assert link.statustexts(mark) == []  # nothing happened
    assert link.arm() == ACCEPTED
    assert link.arm() == ACCEPTED
    assert link.statustexts(mark) == ["Armed"]
    assert link.armed()


@pytest.mark.parametrize("p1", [0.5, 2.0, -1.0, NAN, math.inf, -math.inf])
def test_arm_with_a_param1_that_is_neither_0_nor_1_is_denied(p1: float) -> None:
    link = GroundLink()
    link.step(1)
    assert link.command(ARM, p1, 0.0) == DENIED
    assert not link.armed()


def test_disarm_on_the_ground_is_accepted() -> None:
    link = GroundLink()
    link.step(1)
    assert link.arm() == ACCEPTED
    link.step(10)
    mark = len(link.log)
    assert link.arm(False) == ACCEPTED
    assert "Disarmed" in link.statustexts(mark)
    assert not link.armed()
    assert link.heartbeat().system_status == mav.MAV_STATE_STANDBY


def test_disarm_in_flight_is_denied_unless_forced() -> None:
    link = GroundLink()
    link.fly_to_hover()
    mark = len(link.log)
    assert link.arm(False) == DENIED
    assert "Disarming denied: flying" in link.statustexts(mark)
    assert link.armed()
    assert link.landed_state() == mav.MAV_LANDED_STATE_IN_AIR
    assert link.arm(False, force=True) == ACCEPTED
    assert not link.armed()
    assert link.landed_state() == mav.MAV_LANDED_STATE_ON_GROUND


def test_arming_is_refused_during_a_failsafe_until_the_ground_station_is_back() -> None:
    link = GroundLink(heartbeat_period_s=1.0)
    assert link.set_param("COM_DL_LOSS_T", 1.0) == 1.0
    link.fly_to_hover()
    link.heartbeat_period_s = None  # the ground station falls silent
    link.until_text("GCS connection lost", max_s=3.0)
    assert link.arm(False, force=True) == ACCEPTED  # the pilot kills the motors; the failsafe stays
    link.step(5)
    assert not prearm_healthy(link)
    mark = len(link.log)
    assert link.arm() == DENIED
    assert "Arming denied: failsafe active (gcs)" in link.statustexts(mark)
    assert not link.armed()

    link.heartbeat_period_s = 1.0  # heartbeats again
    link.until_text("GCS connection regained", max_s=1.0)
    assert prearm_healthy(link)
    assert link.arm() == ACCEPTED


def test_forced_arm_overrides_a_failed_prearm_check() -> None:
    link = GroundLink(heartbeat_period_s=1.0)
    link.set_param("COM_DL_LOSS_T", 1.0)
    link.fly_to_hover()
    link.heartbeat_period_s = None
    link.until_text("GCS connection lost", max_s=3.0)
    link.arm(False, force=True)
    link.step(2)
    assert link.arm() == DENIED
    assert link.arm(force=True) == ACCEPTED
    assert link.armed()


def _land_and_wait_touchdown(link: GroundLink) -> float:
    assert link.command(mav.MAV_CMD_NAV_LAND) == ACCEPTED
    return link.until_text("Landed", max_s=15.0).t_s


def test_auto_disarm_follows_touchdown_by_com_disarm_land_of_simulation_time() -> None:
    link = GroundLink(speed=3.0)  # wall time 3x slower than simulation time: the delay is simulation time
    assert link.set_param("COM_DISARM_LAND", 1.0) == 1.0
    link.fly_to_hover()
    t_landed_s = _land_and_wait_touchdown(link)
    assert link.armed()
    disarm = link.until_text("Auto-disarm after landing", max_s=3.0)
    assert 1.0 - 1e-6 <= disarm.t_s - t_landed_s <= 1.0 + H_S + 1e-6, disarm.t_s - t_landed_s
    assert not link.armed()


def test_negative_com_disarm_land_keeps_the_vehicle_armed_after_landing() -> None:
    link = GroundLink()
    assert link.set_param("COM_DISARM_LAND", -1.0) == -1.0
    link.fly_to_hover()
    _land_and_wait_touchdown(link)
    mark = len(link.log)
    link.step_s(4.0)
    assert "Auto-disarm after landing" not in link.statustexts(mark)
    assert link.armed()
    assert link.landed_state() == mav.MAV_LANDED_STATE_ON_GROUND
