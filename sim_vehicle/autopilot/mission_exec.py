"""Mission execution: one item at a time, MISSION_CURRENT on every change, MISSION_ITEM_REACHED for every item
(DO_ items too, as MAVSDK's mission progress expects), AUTO.LOITER at the end.

``MissionExecutor`` holds the mission and where it is in it; ``Autopilot`` owns one (``Autopilot.mission``) and
runs ``step`` once per control period in AUTO.MISSION. The executor flies through the autopilot's public
interface (its set-point, landed state, mode, parameters and message queue), passed to each call.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from controllers._jit import background
from controllers.smc import wrap_pi as _wrap_pi
from link.dialect import MAVLinkMessage, mav
from link.frames import geodetic_to_enu
from link.mission import MissionItem
from sim_vehicle.autopilot.modes import Mode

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
MS_NOT_STARTED, MS_ACTIVE, MS_COMPLETE, MS_NO_MISSION = (
    mav.MISSION_STATE_NOT_STARTED, mav.MISSION_STATE_ACTIVE, mav.MISSION_STATE_COMPLETE, mav.MISSION_STATE_NO_MISSION)
GLOBAL_FRAMES_REL = (mav.MAV_FRAME_GLOBAL_RELATIVE_ALT, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT)
GLOBAL_FRAMES_AMSL = (mav.MAV_FRAME_GLOBAL, mav.MAV_FRAME_GLOBAL_INT)


def item_to_enu(item: MissionItem, pos_enu: np.ndarray, home: tuple[float, float, float],
                sp_alt_m: float) -> np.ndarray:
    """Position of a mission item in ENU metres around ``home``: zero lat/lon means here (``pos_enu``), a
    non-finite altitude the set-point's (``sp_alt_m``)."""
    if item.frame in GLOBAL_FRAMES_REL + GLOBAL_FRAMES_AMSL:
        if item.x == 0 and item.y == 0:
            e, n = pos_enu[0], pos_enu[1]
        else:
            e, n, _ = geodetic_to_enu(item.x * 1e-7, item.y * 1e-7, home[2], home)
        z = item.z if item.frame in GLOBAL_FRAMES_REL else item.z - home[2]
        if not math.isfinite(z):
            z = sp_alt_m
        return np.array([e, n, z])
    if item.frame in (mav.MAV_FRAME_LOCAL_NED,):
        return np.array([item.y * 1e-4, item.x * 1e-4, -item.z])
    return np.array([pos_enu[0], pos_enu[1], item.z])


class MissionExecutor:
    """The uploaded mission (``items``), the current item ``seq``, the MISSION_STATE ``state``, the last item
    reached, and the current item's phase (0 start, 1 flying to it, 2 holding at it)."""

    def __init__(self) -> None:
        self.items: tuple[MissionItem, ...] = ()
        self.seq = 0
        self.state = MS_NO_MISSION
        self.last_reached = -1
        self.phase = 0
        self.hold_until_s = math.inf
        self.cruise_m_s: float | None = None  # DO_CHANGE_SPEED's, overriding MPC_XY_CRUISE

    # ------------------------------------------------------------------ state changes
    def load(self, items: tuple[MissionItem, ...]) -> None:
        """A new mission (the MISSION-type items of ``items``), not started."""
        self.items = tuple(i for i in items if i.mission_type == mav.MAV_MISSION_TYPE_MISSION)
        self.seq = 0
        self.state = MS_NOT_STARTED if self.items else MS_NO_MISSION
        self.last_reached = -1

    def set_current(self, seq: int) -> bool:
        """MISSION_SET_CURRENT: False (and nothing changes) for a seq outside the mission."""
        if not 0 <= seq < len(self.items):
            return False
        self.seq = seq
        self.phase = 0
        return True

    def rewind(self, first: int) -> None:
        """MISSION_START: from item ``first`` (0 when outside the mission), not started yet."""
        self.seq = first if 0 <= first < len(self.items) else 0
        self.state = MS_NOT_STARTED

    def activate(self) -> None:
        """Entering AUTO.MISSION: resume at the current item, or from the start of a finished mission."""
        if self.state in (MS_COMPLETE, MS_NO_MISSION) or self.seq >= len(self.items):
            self.seq = 0
        self.state = MS_ACTIVE
        self.phase = 0

    def current_message(self) -> MAVLinkMessage:
        return mav.MAVLink_mission_current_message(self.seq, len(self.items), self.state, 0)

    # ------------------------------------------------------------------ flying it
    def _advance(self, ap: Autopilot) -> None:
        ap.messages.append(mav.MAVLink_mission_item_reached_message(self.seq))
        self.last_reached = self.seq
        self.seq += 1
        self.phase = 0
        self.hold_until_s = math.inf
        if self.seq >= len(self.items):
            self.seq = len(self.items) - 1
            self.state = MS_COMPLETE
            ap.messages.append(self.current_message())
            ap.say("Mission finished")
            if ap.in_air:
                ap.enter(Mode.LOITER)
            return
        ap.messages.append(self.current_message())

    def step(self, ap: Autopilot) -> None:
        """Advance the mission state machine once per control period."""
        if self.state != MS_ACTIVE or not self.items:
            return
        item = self.items[self.seq]
        cmd = item.command
        sp = ap.loop.sp
        if cmd == DO_CHANGE_SPEED:
            if math.isfinite(item.param2) and item.param2 > 0.0:
                self.cruise_m_s = float(min(item.param2, 10.0))
            self._advance(ap)
            return
        if cmd not in SUPPORTED_ITEMS:
            ap.say(f"Mission item {item.seq}: command {cmd} not supported, skipped", mav.MAV_SEVERITY_WARNING)
            self._advance(ap)
            return
        if cmd == NAV_RTL:
            self._rtl(ap)
            return
        if cmd == NAV_LAND:
            self._land(ap, item)
            return
        if self.phase == 0:
            target = item_to_enu(item, ap.pos, ap.home, float(sp.pos[2]))
            if cmd == NAV_TAKEOFF:
                target[:2] = sp.pos[:2]
                if ap.landed_state == mav.MAV_LANDED_STATE_ON_GROUND and not ap.armed:
                    return
            if not np.all(np.isfinite(target)):
                ap.say(f"Mission item {item.seq}: invalid position, skipped", mav.MAV_SEVERITY_WARNING)
                self._advance(ap)
                return
            if not ap.in_air:
                ap.landed_state = mav.MAV_LANDED_STATE_TAKEOFF
            sp.target = target
            if cmd == NAV_WAYPOINT and math.isfinite(item.param4):
                ap.loop.yaw_target = math.radians(90.0 - item.param4)  # NED heading (deg) -> ENU yaw
            self.phase = 1
            return
        if self.phase == 1:
            radius = item.param2 if (cmd == NAV_WAYPOINT and math.isfinite(item.param2) and item.param2 > 0) \
                else ap.param("NAV_ACC_RAD")
            close = float(np.linalg.norm(ap.pos - sp.target)) <= max(radius, 0.05)
            if cmd == NAV_WAYPOINT and math.isfinite(item.param4):  # PX4: the heading must be reached too
                close = close and abs(wrap_pi(float(ap.x_meas[5]) - ap.loop.yaw_target)) <= YAW_ACCEPT_RAD
            if close and sp.arrived(tol_m=max(radius, 0.05)):
                if ap.landed_state == mav.MAV_LANDED_STATE_TAKEOFF:
                    ap.landed_state = mav.MAV_LANDED_STATE_IN_AIR
                hold = item.param1 if cmd in (NAV_WAYPOINT, NAV_LOITER_TIME) else 0.0
                self.hold_until_s = ap.t_s + (hold if math.isfinite(hold) and hold > 0 else 0.0)
                self.phase = 2
            return
        if ap.t_s >= self.hold_until_s:
            self._advance(ap)

    def _land(self, ap: Autopilot, item: MissionItem) -> None:
        sp = ap.loop.sp
        if self.phase == 0:
            target = item_to_enu(item, ap.pos, ap.home, float(sp.pos[2]))
            sp.target = np.array([target[0], target[1], sp.pos[2]])
            self.phase = 1
        elif self.phase == 1 and sp.arrived(0.05):
            self.phase = 2
            ap.landed_state = mav.MAV_LANDED_STATE_LANDING
            sp.target = np.array([sp.target[0], sp.target[1], -1.0])
        elif self.phase == 2 and ap.landed_state == mav.MAV_LANDED_STATE_ON_GROUND:
            self._advance(ap)
            ap.mode = Mode.LOITER

    def _rtl(self, ap: Autopilot) -> None:
        if self.phase == 0:
            ap.rtl.restart()
            self.phase = 1
        if ap.rtl.step(ap):
            self._advance(ap)
            ap.mode = Mode.LOITER
