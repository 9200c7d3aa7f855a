"""Failsafes that watch the ground station (docs/architecture.md "Vehicle behaviour"; params on wall time):
GCS heartbeat loss (COM_DL_LOSS_T, then COM_DLL_LAND_T) and offboard set-point loss (COM_OF_LOSS_T)."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

import pytest

from tests.interop.mavclient import (
    AUTO_LAND,
    AUTO_LOITER,
    IN_AIR,
    MAIN_OFFBOARD,
    MAIN_POSCTL,
    OFFBOARD,
    ON_GROUND,
    POSCTL,
    Client,
    mavlink,
)

pytestmark = pytest.mark.timeout(60)

SPEED = "4"
ACCEPTED = mavlink.MAV_RESULT_ACCEPTED
# position only: ignore velocity (0x38), acceleration (0x1C0) and yaw rate (0x800); yaw is used
POSITION_MASK = 0x38 | 0x1C0 | 0x800


def _hovering(vehicle_process: Callable[..., Any]) -> tuple[Client, Any]:
    vp = vehicle_process(speed=SPEED)
    c = Client(vp.port)
    c.connect()
    return c, vp


def _statustext(c: Client, needle: str, timeout: float) -> tuple[Any, float]:
    msg = c.expect(
        "STATUSTEXT", lambda m: needle.lower() in m.text.lower(), timeout, f"STATUSTEXT '{needle}'"
    )
    return msg, time.monotonic()


def test_gcs_heartbeat_loss_holds_then_lands(vehicle_process: Callable[..., Any]) -> None:
    c, vp = _hovering(vehicle_process)
    try:
        c.set_param("COM_DL_LOSS_T", 2.0)
        c.set_param("COM_DLL_LAND_T", 2.0)
        beats: list[float] = []

        def beat() -> None:
            c.send_gcs_heartbeat()
            beats.append(time.monotonic())

        c.every("gcs-heartbeat", 1.0, beat)  # type 6 at 1 Hz of wall time
        c.fly_to_hover()
        assert c.set_mode(MAIN_POSCTL).result == ACCEPTED  # any mode but hold, to see the switch
        c.wait_mode(POSCTL, 2.0)
        c.pump(3.0)  # heartbeats flowing for longer than COM_DL_LOSS_T: no failsafe
        assert not [t for t in c.statustexts if "GCS" in t], c.statustexts
        assert c.heartbeat().custom_mode == POSCTL

        c.stop("gcs-heartbeat")
        t_stop = beats[-1]  # the last heartbeat sent
        msg, t_lost = _statustext(c, "GCS connection lost", 5.0)
        assert msg.severity <= mavlink.MAV_SEVERITY_WARNING
        hb = c.wait_mode(AUTO_LOITER, 1.0)
        assert hb.system_status == mavlink.MAV_STATE_CRITICAL  # armed, in a failsafe
        # Not before COM_DL_LOSS_T (2 s) of silence; the wait above bounds the late side. The exact timing is
        # tested in memory against a fake wall clock (tests/sim_vehicle/test_vehicle_failsafes.py): here a
        # loaded machine may delay any step, so no upper window is asserted on wall time.
        assert t_lost - t_stop >= 1.9, f"hold {t_lost - t_stop:.2f} s wall after the last heartbeat"
        assert c.expect("EXTENDED_SYS_STATE").landed_state == IN_AIR

        msg, t_land = _statustext(c, "landing", 5.0)
        c.wait_mode(AUTO_LAND, 1.0)
        assert t_land - t_lost >= 1.9, f"land after {t_land - t_lost:.2f} s wall in hold (COM_DLL_LAND_T 2)"
        print(
            f"GCS loss: hold {t_lost - t_stop:.2f} s after the last heartbeat, "
            f"land {t_land - t_lost:.2f} s later"
        )
        c.wait_landed(ON_GROUND, 20.0)

        # heartbeats back: the failsafe clears
        c.every("gcs-heartbeat", 1.0, c.send_gcs_heartbeat)
        _statustext(c, "regained", 3.0)
        assert vp.proc.poll() is None
    finally:
        c.close()


def test_offboard_setpoints_then_loss_holds(vehicle_process: Callable[..., Any]) -> None:
    c, vp = _hovering(vehicle_process)
    try:
        c.fly_to_hover()
        c.wait_sim(1.0)
        x0, y0, z0 = c.position(0.2)
        # OFFBOARD without any set-point: refused, mode unchanged
        ack = c.set_mode(MAIN_OFFBOARD, 0)
        assert ack.result != ACCEPTED, "OFFBOARD accepted without set-points"
        assert c.heartbeat().custom_mode == AUTO_LOITER

        yaw = c.expect("ATTITUDE").yaw  # keep the heading
        target = (x0 + 1.5, y0 - 1.0, z0)  # NED: 1.5 m north, 1 m west, same height
        sent: list[float] = []

        def setpoint() -> None:
            c.m.mav.set_position_target_local_ned_send(
                0, 1, 1, mavlink.MAV_FRAME_LOCAL_NED, POSITION_MASK, *target, 0, 0, 0, 0, 0, 0, yaw, 0
            )
            sent.append(time.monotonic())

        c.every("offboard", 0.1, setpoint)  # 10 Hz of wall time
        # > 3 s of vehicle time, so that the vehicle's command de-duplication (same command and params
        # within 3 s count as a retry, whatever `confirmation` says) does not hand back the refusal above
        c.pump(1.0)
        ack = c.set_mode(MAIN_OFFBOARD, 0, base=1)  # DO_SET_MODE(1, 6, 0)
        assert ack.result == ACCEPTED
        c.wait_mode(OFFBOARD, 1.0)
        c.expect(
            "LOCAL_POSITION_NED",
            lambda p: math.dist((p.x, p.y, p.z), target) < 0.1,
            10.0,
            "vehicle at the offboard set-point",
        )
        c.wait_sim(1.0)
        assert math.dist(c.position(0.2), target) < 0.1
        assert c.heartbeat().custom_mode == OFFBOARD

        c.stop("offboard")
        t_last = sent[-1]
        _, t_lost = _statustext(c, "offboard", 3.0)
        c.wait_mode(AUTO_LOITER, 1.0)
        t_hold = time.monotonic()
        # not before COM_OF_LOSS_T (1 s); the waits bound the late side (exact timing: in memory, see above)
        assert t_lost - t_last >= 0.9, f"loss noticed {t_lost - t_last:.2f} s wall after the last set-point"
        assert t_hold >= t_lost
        print(
            f"offboard loss: STATUSTEXT {t_lost - t_last:.2f} s, "
            f"AUTO.LOITER {t_hold - t_last:.2f} s after the last set-point"
        )
        c.wait_sim(1.0)
        assert math.dist(c.position(0.2), target) < 0.15, "not holding where the set-points left it"
        assert c.expect("EXTENDED_SYS_STATE").landed_state == IN_AIR
        assert vp.proc.poll() is None
    finally:
        c.close()
