"""The autopilot: arming, modes, takeoff/land/RTL/mission/offboard, failsafes and the control law.

``Autopilot.step(t_s, x_meas, wall_s)`` runs once per 10 ms of simulation time and returns the squared
rotor-speed commands. The vehicle (``sim_vehicle.vehicle.core``) decodes MAVLink commands and calls ``arm``,
``set_mode``, ``start_takeoff``, ``reposition``, ..., each of which returns a MAV_RESULT. Flight timers
run on simulation time; the two ground-station timers (heartbeat loss, offboard set-point loss) on wall
time. All positions are ENU metres around home.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from controllers.interface import REF_SIZE
from controllers.params import D_SIZE, ControlParams
from link.dialect import mav
from link.frames import geodetic_to_enu
from link.mission import MissionItem
from sim_vehicle.autopilot.flight import FlightMixin
from sim_vehicle.autopilot.handover import handover_integrators
from sim_vehicle.autopilot.mission_exec import MissionMixin
from sim_vehicle.autopilot.modes import LANDED_IN_AIR, LANDED_LANDING, LANDED_ON_GROUND, LANDED_TAKEOFF, Mode
from sim_vehicle.autopilot.navigator import Limits, Setpoint

log = logging.getLogger(__name__)

MS_NOT_STARTED, MS_ACTIVE, MS_COMPLETE, MS_NO_MISSION = (
    mav.MISSION_STATE_NOT_STARTED, mav.MISSION_STATE_ACTIVE, mav.MISSION_STATE_COMPLETE, mav.MISSION_STATE_NO_MISSION)
GLOBAL_FRAMES_REL = (mav.MAV_FRAME_GLOBAL_RELATIVE_ALT, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT)
GLOBAL_FRAMES_AMSL = (mav.MAV_FRAME_GLOBAL, mav.MAV_FRAME_GLOBAL_INT)
IDLE_W_SQ = 1.0  # any positive command: the plant spins each rotor at its minimum speed
FORCE_MAGIC = 21196.0


@dataclass(frozen=True)
class StatusText:
    severity: int
    text: str


class Autopilot(MissionMixin, FlightMixin):
    """One vehicle's flight logic (mission execution in ``mission_exec``, the 100 Hz step in ``flight``).

    Args:
        tunings: gain set per law ("csmc", "tsta", "astrl", "pid").
        law: the law flying at start.
        home: (lat deg, lon deg, alt m AMSL).
        param: read access to the parameter table by name.
        b, k: the airframe's rotor coefficients (for the inverse mixer).
        omega_min, omega_max: rotor speed limits (rad/s), for yaw desaturation.
        h_s: control period.
    """

    def __init__(self, *, tunings: dict[str, ControlParams], law: str, home: tuple[float, float, float],
                 param: Callable[[str], float], b: float, k: float, omega_min: float, omega_max: float,
                 h_s: float = 0.01) -> None:
        self.tunings = dict(tunings)
        self.law = law
        self.p = self.tunings[law].vector()
        self.home = home
        self.param = param
        self.b, self.k, self.h = b, k, h_s
        self.w_sq_min, self.w_sq_max = omega_min**2, omega_max**2
        self.armed = False
        self.mode = Mode.LOITER
        self.landed_state = LANDED_ON_GROUND
        self.sp = Setpoint(np.zeros(3))
        self.yaw_ref = 0.0  # heading fed to the controller (ENU rad), slewed toward yaw_target
        self.yaw_target = 0.0
        self.w = np.zeros(6)
        self.w_dot = np.zeros(6)
        self.u = np.zeros(4)
        self.diag = np.zeros(D_SIZE)
        self.ref = np.zeros(REF_SIZE)
        self.u_avg = np.zeros(4)  # outputs low-passed over AVG_TAU_S (handover from CSMC)
        self.w_sq = np.zeros(4)
        self.x_meas = np.zeros(12)
        self.t_s = 0.0
        self.messages: list[object] = []  # MAVLink messages the autopilot wants sent (mission progress)
        self.statustexts: list[StatusText] = []
        # mission
        self.mission: tuple[MissionItem, ...] = ()
        self.mission_seq = 0
        self.mission_state = MS_NO_MISSION
        self.mission_last = -1
        self._item_phase = 0
        self._hold_until = math.inf
        self.cruise_m_s: float | None = None
        # landing / rtl / takeoff bookkeeping
        self._touchdown_since: float | None = None
        self._landed_at: float | None = None
        self._takeoff_alt = 0.0
        self._rtl_phase = 0
        self._after_land_mission_done = False
        # failsafes (wall time)
        self.offboard_target: np.ndarray | None = None
        self.offboard_vel: np.ndarray | None = None
        self.offboard_last_wall: float | None = None
        self.failsafe = ""
        self._gcs_lost_since: float | None = None
        self.armed_since: float | None = None
        self.battery = 1.0

    # ------------------------------------------------------------------ helpers
    def say(self, text: str, severity: int = mav.MAV_SEVERITY_INFO) -> None:
        log.info("%s", text)
        self.statustexts.append(StatusText(severity, text[:50]))

    @property
    def pos(self) -> np.ndarray:
        return self.x_meas[:3]

    @property
    def in_air(self) -> bool:
        return self.landed_state in (LANDED_IN_AIR, LANDED_TAKEOFF, LANDED_LANDING)

    def limits(self) -> Limits:
        """Set-point limits now: the mission's DO_CHANGE_SPEED overrides the cruise speed."""
        landing = self.landed_state == LANDED_LANDING
        return Limits(xy_speed_m_s=self.cruise_m_s or self.param("MPC_XY_CRUISE"),
                      up_speed_m_s=self.param("MPC_Z_VEL_MAX_UP"),
                      down_speed_m_s=self.param("MPC_LAND_SPEED") if landing else self.param("MPC_Z_VEL_MAX_DN"))

    def item_to_enu(self, item: MissionItem) -> np.ndarray:
        """Position of a mission item in ENU (NaN/zero lat-lon means 'here')."""
        if item.frame in GLOBAL_FRAMES_REL + GLOBAL_FRAMES_AMSL:
            if item.x == 0 and item.y == 0:
                e, n = self.pos[0], self.pos[1]
            else:
                e, n, _ = geodetic_to_enu(item.x * 1e-7, item.y * 1e-7, self.home[2], self.home)
            z = item.z if item.frame in GLOBAL_FRAMES_REL else item.z - self.home[2]
            if not math.isfinite(z):
                z = self.sp.pos[2]
            return np.array([e, n, z])
        if item.frame in (mav.MAV_FRAME_LOCAL_NED,):
            return np.array([item.y * 1e-4, item.x * 1e-4, -item.z])
        return np.array([self.pos[0], self.pos[1], item.z])

    # ------------------------------------------------------------------ mode changes
    def set_mode(self, mode: Mode) -> int:
        """Switch mode if allowed; returns a MAV_RESULT."""
        if mode == self.mode:
            return mav.MAV_RESULT_ACCEPTED
        if mode == Mode.TAKEOFF:
            return self.start_takeoff(math.nan)
        if mode == Mode.OFFBOARD and not self._offboard_fresh():
            self.say("Offboard refused: no recent set-points", mav.MAV_SEVERITY_WARNING)
            return mav.MAV_RESULT_TEMPORARILY_REJECTED
        if mode in (Mode.MISSION,) and not self.mission:
            self.say("Mission refused: no mission uploaded", mav.MAV_SEVERITY_WARNING)
            return mav.MAV_RESULT_DENIED
        if mode in (Mode.LAND, Mode.RTL) and not (self.armed and self.in_air):
            return mav.MAV_RESULT_ACCEPTED if mode == Mode.LAND else mav.MAV_RESULT_DENIED
        self._enter(mode)
        return mav.MAV_RESULT_ACCEPTED

    def _enter(self, mode: Mode) -> None:
        prev, self.mode = self.mode, mode
        if mode in (Mode.LOITER, Mode.POSCTL):
            self.sp.target = self.sp.pos.copy() if self.in_air else self.pos.copy()
            if not self.in_air:
                self.sp.reset(self.pos)
        elif mode == Mode.LAND:
            self.landed_state = LANDED_LANDING if self.in_air else self.landed_state
            self.sp.target = np.array([self.sp.pos[0], self.sp.pos[1], -1.0])
        elif mode == Mode.RTL:
            self._rtl_phase = 0
        elif mode == Mode.MISSION:
            if self.mission_state in (MS_COMPLETE, MS_NO_MISSION) or self.mission_seq >= len(self.mission):
                self.mission_seq = 0
            self.mission_state = MS_ACTIVE
            self._item_phase = 0
            self._queue_current()
            if not self.in_air and self.armed:
                self.landed_state = LANDED_TAKEOFF
                self.sp.reset(np.array([self.pos[0], self.pos[1], 0.0]))
        if prev != mode:
            self.say(f"Mode {mode.label}")

    def start_takeoff(self, alt_param: float) -> int:
        if not self.armed:
            self.say("Takeoff denied: disarmed", mav.MAV_SEVERITY_WARNING)
            return mav.MAV_RESULT_DENIED
        if self.in_air:
            self.say("Takeoff denied: already flying", mav.MAV_SEVERITY_WARNING)
            return mav.MAV_RESULT_DENIED
        if math.isnan(alt_param):
            alt = self.param("MIS_TAKEOFF_ALT")
        elif not math.isfinite(alt_param):
            return mav.MAV_RESULT_DENIED
        elif alt_param > self.home[2]:
            alt = alt_param - self.home[2]  # AMSL, as PX4 reads it
        else:
            alt = alt_param  # at or below the home altitude: a height above home (MAVProxy's `takeoff 5`)
        if not 0.3 <= alt <= 100.0:
            self.say(f"Takeoff denied: altitude {alt:.1f} m", mav.MAV_SEVERITY_WARNING)
            return mav.MAV_RESULT_DENIED
        self._takeoff_alt = alt
        self.sp.reset(np.array([self.pos[0], self.pos[1], 0.0]))
        self.sp.target = np.array([self.pos[0], self.pos[1], alt])
        self.landed_state = LANDED_TAKEOFF
        self.mode = Mode.TAKEOFF
        self.say(f"Takeoff to {alt:.1f} m")
        return mav.MAV_RESULT_ACCEPTED

    # ------------------------------------------------------------------ arming
    def arm(self, arm: bool, force: bool) -> int:
        if arm == self.armed:
            return mav.MAV_RESULT_ACCEPTED
        if arm:
            why = self.prearm_failure()
            if why and not force:
                self.say(f"Arming denied: {why}", mav.MAV_SEVERITY_CRITICAL)
                return mav.MAV_RESULT_DENIED
            self.armed = True
            self.armed_since = self.t_s
            self.yaw_ref = self.yaw_target = float(self.x_meas[5])
            self.w[:] = 0.0
            self.sp.reset(np.array([self.pos[0], self.pos[1], max(0.0, self.pos[2])]))
            self.say("Armed")
            return mav.MAV_RESULT_ACCEPTED
        if self.in_air and not force:
            self.say("Disarming denied: flying", mav.MAV_SEVERITY_CRITICAL)
            return mav.MAV_RESULT_DENIED
        self._disarm()
        return mav.MAV_RESULT_ACCEPTED

    def _disarm(self) -> None:
        self.armed = False
        self.armed_since = None
        self.landed_state = LANDED_ON_GROUND
        self.w[:] = 0.0
        if self.mode in (Mode.TAKEOFF, Mode.LAND, Mode.RTL, Mode.OFFBOARD):
            self.mode = Mode.LOITER
        self.say("Disarmed")

    def prearm_failure(self) -> str:
        """Why arming is refused, or '' (docs/architecture.md: landed, home, position, no failsafe,
        battery)."""
        if self.in_air:
            return "not landed"
        if self.failsafe:
            return f"failsafe active ({self.failsafe})"
        if self.battery <= self.param("BAT_LOW_THR"):
            return "battery low"
        if not np.all(np.isfinite(self.x_meas)):
            return "no valid position"
        return ""

    # ------------------------------------------------------------------ law switching
    def set_law(self, law: str) -> None:
        """Switch the control law in flight; the new law's integrators are initialised so that its
        first output equals the old law's last output (see ``handover``)."""
        if law == self.law:
            return
        new_p = self.tunings[law].vector()
        if self.armed and self.in_air:
            # CSMC's output switches every period and its tilt command jumps by ±K·m/U1: only its averaged
            # thrust is handed over; the other integrators start at rest, as in a hover without wind
            thrust_only = self.law == "csmc"
            u_prev = self.u_avg if thrust_only else self.u
            self.w = handover_integrators(self.t_s, self.x_meas, self.ref, new_p, u_prev, self.diag,
                                          thrust_only=thrust_only)
        else:
            self.w[:] = 0.0
        self.law, self.p = law, new_p
        self.say(f"Control law {law.upper()}")

    def set_tunings(self, tunings: dict[str, ControlParams]) -> None:
        self.tunings = dict(tunings)
        self.p = self.tunings[self.law].vector()

    # ------------------------------------------------------------------ set-points from outside
    def offboard_setpoint(self, pos_enu: np.ndarray | None, vel_enu: np.ndarray | None, yaw_enu: float | None,
                          wall_s: float) -> None:
        self.offboard_target = None if pos_enu is None else np.array(pos_enu, dtype=float)
        self.offboard_vel = None if vel_enu is None else np.array(vel_enu, dtype=float)
        if yaw_enu is not None and self.mode == Mode.OFFBOARD:
            self.yaw_target = yaw_enu
        self.offboard_last_wall = wall_s

    def _offboard_fresh(self, wall_s: float | None = None) -> bool:
        if self.offboard_last_wall is None:
            return False
        if wall_s is None:
            return True
        return wall_s - self.offboard_last_wall <= self.param("COM_OF_LOSS_T")

    def reposition(self, pos_enu: np.ndarray, yaw_enu: float | None) -> int:
        if not (self.armed and self.in_air):
            return mav.MAV_RESULT_DENIED
        self._enter(Mode.LOITER)
        self.sp.target = np.array(pos_enu, dtype=float)
        if yaw_enu is not None:
            self.yaw_target = yaw_enu
        return mav.MAV_RESULT_ACCEPTED

    # ------------------------------------------------------------------ mission
    def set_mission(self, items: tuple[MissionItem, ...]) -> None:
        self.mission = tuple(i for i in items if i.mission_type == mav.MAV_MISSION_TYPE_MISSION)
        self.mission_seq = 0
        self.mission_state = MS_NOT_STARTED if self.mission else MS_NO_MISSION
        self.mission_last = -1
        if self.mode == Mode.MISSION:
            self._enter(Mode.LOITER)
        self._queue_current()

    def set_current(self, seq: int) -> bool:
        if not 0 <= seq < len(self.mission):
            return False
        self.mission_seq = seq
        self._item_phase = 0
        self._queue_current()
        return True

    def _queue_current(self) -> None:
        self.messages.append(self.mission_current_message())

    def mission_current_message(self) -> object:
        return mav.MAVLink_mission_current_message(self.mission_seq, len(self.mission), self.mission_state, 0)

