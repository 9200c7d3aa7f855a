"""Mission execution: one item at a time, MISSION_CURRENT on every change, MISSION_ITEM_REACHED for
every item (DO_ items too, docs/clients.md §3D-24), AUTO.LOITER at the end."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from controllers._jit import background
from controllers.smc import wrap_pi as _wrap_pi
from link.dialect import mav

if TYPE_CHECKING:
    from sim_vehicle.autopilot.autopilot import Autopilot

wrap_pi = background(_wrap_pi)  # never compiles on the vehicle's thread
NAV_WAYPOINT = mav.MAV_CMD_NAV_WAYPOINT
NAV_TAKEOFF = mav.MAV_CMD_NAV_TAKEOFF
NAV_LAND = mav.MAV_CMD_NAV_LAND
NAV_LOITER_TIME = mav.MAV_CMD_NAV_LOITER_TIME
NAV_RTL = mav.MAV_CMD_NAV_RETURN_TO_LAUNCH
DO_CHANGE_SPEED = mav.MAV_CMD_DO_CHANGE_SPEED
YAW_ACCEPT_RAD = math.radians(12.0)  # PX4's MIS_YAW_ERR
SUPPORTED_ITEMS = (NAV_WAYPOINT, NAV_TAKEOFF, NAV_LAND, NAV_LOITER_TIME, NAV_RTL, DO_CHANGE_SPEED)


class MissionMixin:
    """Methods of ``Autopilot`` that fly the uploaded mission (self is the Autopilot)."""

    def _reached(self: Autopilot, seq: int) -> None:
        self.messages.append(mav.MAVLink_mission_item_reached_message(seq))
        self.mission_last = seq

    def _advance(self: Autopilot) -> None:
        self._reached(self.mission_seq)
        self.mission_seq += 1
        self._item_phase = 0
        self._hold_until = math.inf
        if self.mission_seq >= len(self.mission):
            self.mission_seq = len(self.mission) - 1
            self.mission_state = mav.MISSION_STATE_COMPLETE
            self._queue_current()
            self.say("Mission finished")
            if self.in_air:
                self._enter_after_mission()
            return
        self._queue_current()

    def _enter_after_mission(self: Autopilot) -> None:
        from sim_vehicle.autopilot.modes import Mode

        self._enter(Mode.LOITER)

    def mission_step(self: Autopilot) -> None:
        """Advance the mission state machine once per control period."""
        if self.mission_state != mav.MISSION_STATE_ACTIVE or not self.mission:
            return
        item = self.mission[self.mission_seq]
        cmd = item.command
        if cmd == DO_CHANGE_SPEED:
            if math.isfinite(item.param2) and item.param2 > 0.0:
                self.cruise_m_s = float(min(item.param2, 10.0))
            self._advance()
            return
        if cmd not in SUPPORTED_ITEMS:
            self.say(f"Mission item {item.seq}: command {cmd} not supported, skipped", mav.MAV_SEVERITY_WARNING)
            self._advance()
            return
        if cmd == NAV_RTL:
            self._mission_rtl()
            return
        if cmd == NAV_LAND:
            self._mission_land(item)
            return
        if self._item_phase == 0:
            target = self.item_to_enu(item)
            if cmd == NAV_TAKEOFF:
                target[:2] = self.sp.pos[:2]
                if self.landed_state == mav.MAV_LANDED_STATE_ON_GROUND and not self.armed:
                    return
            if not np.all(np.isfinite(target)):
                self.say(f"Mission item {item.seq}: invalid position, skipped", mav.MAV_SEVERITY_WARNING)
                self._advance()
                return
            if not self.in_air:
                self.landed_state = mav.MAV_LANDED_STATE_TAKEOFF
            self.sp.target = target
            if cmd == NAV_WAYPOINT and math.isfinite(item.param4):
                self.yaw_target = math.radians(90.0 - item.param4)  # NED heading (deg) -> ENU yaw
            self._item_phase = 1
            return
        if self._item_phase == 1:
            radius = item.param2 if (cmd == NAV_WAYPOINT and math.isfinite(item.param2) and item.param2 > 0) \
                else self.param("NAV_ACC_RAD")
            close = float(np.linalg.norm(self.pos - self.sp.target)) <= max(radius, 0.05)
            if cmd == NAV_WAYPOINT and math.isfinite(item.param4):  # PX4: the heading must be reached too
                close = close and abs(wrap_pi(float(self.x_meas[5]) - self.yaw_target)) <= YAW_ACCEPT_RAD
            if close and self.sp.arrived(tol_m=max(radius, 0.05)):
                if self.landed_state == mav.MAV_LANDED_STATE_TAKEOFF:
                    self.landed_state = mav.MAV_LANDED_STATE_IN_AIR
                hold = item.param1 if cmd in (NAV_WAYPOINT, NAV_LOITER_TIME) else 0.0
                self._hold_until = self.t_s + (hold if math.isfinite(hold) and hold > 0 else 0.0)
                self._item_phase = 2
            return
        if self.t_s >= self._hold_until:
            self._advance()

    def _mission_land(self: Autopilot, item: object) -> None:
        from sim_vehicle.autopilot.modes import Mode

        if self._item_phase == 0:
            target = self.item_to_enu(item)  # type: ignore[arg-type]
            self.sp.target = np.array([target[0], target[1], self.sp.pos[2]])
            self._item_phase = 1
        elif self._item_phase == 1 and self.sp.arrived(0.05):
            self._item_phase = 2
            self.landed_state = mav.MAV_LANDED_STATE_LANDING
            self.sp.target = np.array([self.sp.target[0], self.sp.target[1], -1.0])
        elif self._item_phase == 2 and self.landed_state == mav.MAV_LANDED_STATE_ON_GROUND:
            self._advance()
            self.mode = Mode.LOITER

    def _mission_rtl(self: Autopilot) -> None:
        from sim_vehicle.autopilot.modes import Mode

        if self._item_phase == 0:
            self._rtl_phase = 0
            self._item_phase = 1
        if self.rtl_step():
            self._advance()
            self.mode = Mode.LOITER
