"""The autopilot: arming, modes, takeoff/land/RTL/mission/offboard, failsafes and the control law.

``Autopilot.step(t_s, x_meas, wall_s)`` runs once per control period of simulation time and returns the
squared rotor-speed commands; the vehicle's commands arrive as its public methods (``arm``, ``set_mode``,
``start_takeoff``, ``start_mission``, ``reposition``, ``set_law``, ...), each returning a MAV_RESULT. Flight
timers run on simulation time; the two ground-station timers (heartbeat loss, offboard set-point loss) on wall
time. All positions are ENU metres around home.

The autopilot is composed of parts that hold their own state: ``loop`` (``flight.ControlLoop``: set-point,
heading, the law and its integrators, rotor commands), ``mission`` (``mission_exec.MissionExecutor``),
``rtl`` (``flight.Rtl``), ``touchdown`` (``flight.Touchdown``), ``gcs_failsafe`` (``flight.GcsFailsafe``) and
``geofence`` (``geofence.Geofence``: the fence it enforces, the rally points RTL returns to).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from controllers.params import ControlParams
from link.dialect import MAVLinkMessage, mav
from link.mission import MissionItem
from sim_vehicle.autopilot.flight import ControlLoop, GcsFailsafe, Rtl, Touchdown
from sim_vehicle.autopilot.geofence import Geofence
from sim_vehicle.autopilot.handover import handover_integrators
from sim_vehicle.autopilot.mission_exec import MissionExecutor
from sim_vehicle.autopilot.modes import LANDED_IN_AIR, LANDED_LANDING, LANDED_ON_GROUND, LANDED_TAKEOFF, Mode
from sim_vehicle.autopilot.navigator import Limits, Setpoint

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class StatusText:
    severity: int
    text: str


class Autopilot:
    """One vehicle's flight logic.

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
        self.home = home
        self.param = param
        self.loop = ControlLoop(self.tunings[law].vector(), b=b, k=k, omega_min=omega_min, omega_max=omega_max,
                                h_s=h_s)
        self.mission = MissionExecutor()
        self.rtl = Rtl()
        self.touchdown = Touchdown()
        self.gcs_failsafe = GcsFailsafe()
        self.geofence = Geofence()
        self.armed = False
        self.mode = Mode.LOITER
        self.landed_state = LANDED_ON_GROUND
        self.x_meas = np.zeros(12)
        self.t_s = 0.0
        self.messages: list[MAVLinkMessage] = []  # MAVLink messages the autopilot wants sent (mission progress)
        self.statustexts: list[StatusText] = []
        self._takeoff_alt = 0.0
        # offboard set-points (wall time)
        self.offboard_target: np.ndarray | None = None
        self.offboard_vel: np.ndarray | None = None
        self.offboard_last_wall: float | None = None
        self.armed_since: float | None = None
        self.battery = 1.0

    # ------------------------------------------------------------------ the control loop's state, read-only
    # (the rest, e.g. the airframe's b, k and rotor limits: ``loop``)
    @property
    def sp(self) -> Setpoint:
        """The set-point the law tracks (``loop.sp``)."""
        return self.loop.sp

    @property
    def u(self) -> np.ndarray:
        """The law's last output U1..U4 (N, N·m)."""
        return self.loop.u

    @property
    def w(self) -> np.ndarray:
        """The law's integrators."""
        return self.loop.w

    @property
    def diag(self) -> np.ndarray:
        """The law's diagnostics (``controllers.params.D_*``)."""
        return self.loop.diag

    @property
    def ref(self) -> np.ndarray:
        """The last reference fed to the law (``controllers.interface.REF_*``)."""
        return self.loop.ref

    @property
    def p(self) -> np.ndarray:
        """The flying law's parameter vector."""
        return self.loop.p

    @property
    def w_sq(self) -> np.ndarray:
        """The squared rotor-speed commands (rad²/s²)."""
        return self.loop.w_sq

    @property
    def failsafe(self) -> str:
        """The active failsafe ("gcs", "geofence") or ""."""
        return self.gcs_failsafe.active or ("geofence" if self.geofence.active(self) else "")

    # ------------------------------------------------------------------ helpers
    def say(self, text: str, severity: int = mav.MAV_SEVERITY_INFO) -> None:
        """A STATUSTEXT, whole (longer than 50 characters it goes out in MAVLink 2 chunks), and a log line."""
        log.log(logging.WARNING if severity <= mav.MAV_SEVERITY_WARNING else logging.INFO, "%s", text)
        self.statustexts.append(StatusText(severity, text))

    @property
    def pos(self) -> np.ndarray:
        return self.x_meas[:3]

    @property
    def in_air(self) -> bool:
        return self.landed_state in (LANDED_IN_AIR, LANDED_TAKEOFF, LANDED_LANDING)

    def limits(self) -> Limits:
        """Set-point limits now: the mission's DO_CHANGE_SPEED overrides the cruise speed."""
        landing = self.landed_state == LANDED_LANDING
        return Limits(xy_speed_m_s=self.mission.cruise_m_s or self.param("MPC_XY_CRUISE"),
                      up_speed_m_s=self.param("MPC_Z_VEL_MAX_UP"),
                      down_speed_m_s=self.param("MPC_LAND_SPEED") if landing else self.param("MPC_Z_VEL_MAX_DN"))

    # ------------------------------------------------------------------ the control period
    def step(self, t_s: float, x_meas: np.ndarray, wall_s: float,
             gcs_heartbeat_wall_s: float | None = None) -> np.ndarray:
        """One control period: returns the squared rotor-speed commands (rad²/s², shape (4,))."""
        self.t_s = t_s
        self.x_meas = np.asarray(x_meas, dtype=float)
        self._battery_step()
        self.gcs_failsafe.step(self, wall_s, gcs_heartbeat_wall_s)
        self.geofence.step(self)
        self._mode_logic()
        loop = self.loop
        if not self.armed:
            loop.sp.reset(np.array([self.pos[0], self.pos[1], max(0.0, self.pos[2])]))
            loop.stop()
        elif self.landed_state == LANDED_ON_GROUND:
            loop.sp.reset(np.array([self.pos[0], self.pos[1], 0.0]))
            loop.idle()
            if self.touchdown.disarm_due(self.t_s, self.param("COM_DISARM_LAND")):
                self.say("Auto-disarm after landing")
                self._disarm()
        else:
            loop.fly(self.t_s, self.x_meas, self.limits())
            self.touchdown.detect(self)
        return loop.w_sq

    def set_period(self, h_s: float) -> None:
        """The control period from now on (a HIL simulator's may vary)."""
        self.loop.h = h_s

    def _battery_step(self) -> None:
        """PX4 SITL's simulated battery: armed, it drains linearly, full to empty in ``SIM_BAT_DRAIN`` s of
        simulation time, never below ``SIM_BAT_MIN_PCT`` %; disarmed, it is full again."""
        if self.armed:
            self.battery -= self.loop.h / max(1.0, self.param("SIM_BAT_DRAIN"))
        else:
            self.battery = 1.0
        self.battery = max(self.battery, self.param("SIM_BAT_MIN_PCT") / 100.0)

    def _mode_logic(self) -> None:
        sp = self.loop.sp
        if self.mode == Mode.TAKEOFF and self.landed_state == LANDED_TAKEOFF:
            if sp.arrived(0.02) and abs(self.pos[2] - self._takeoff_alt) < 0.15:
                self.landed_state = LANDED_IN_AIR
                self.say("Takeoff complete")
                self.enter(Mode.LOITER)
        elif self.mode == Mode.MISSION:
            self.mission.step(self)
        elif self.mode == Mode.RTL:
            self.rtl.step(self)
        elif self.mode == Mode.OFFBOARD:
            if self.offboard_target is not None:
                sp.target = self.offboard_target.copy()
            elif self.offboard_vel is not None:
                sp.target = sp.pos + self.offboard_vel * 1.0
            if self.landed_state == LANDED_TAKEOFF and self.pos[2] > 0.3:
                self.landed_state = LANDED_IN_AIR
        if self.landed_state == LANDED_TAKEOFF and self.mode in (Mode.LOITER, Mode.POSCTL) and self.pos[2] > 0.3:
            self.landed_state = LANDED_IN_AIR

    # ------------------------------------------------------------------ mode changes
    def set_mode(self, mode: Mode) -> int:
        """Switch mode if allowed; returns a MAV_RESULT."""
        if mode == self.mode:
            return mav.MAV_RESULT_ACCEPTED
        if mode == Mode.TAKEOFF:
            return self.start_takeoff(math.nan)
        if mode == Mode.OFFBOARD and not self.offboard_fresh():
            self.say("Offboard refused: no recent set-points", mav.MAV_SEVERITY_WARNING)
            return mav.MAV_RESULT_TEMPORARILY_REJECTED
        if mode in (Mode.MISSION,) and not self.mission.items:
            self.say("Mission refused: no mission uploaded", mav.MAV_SEVERITY_WARNING)
            return mav.MAV_RESULT_DENIED
        if mode in (Mode.LAND, Mode.RTL) and not (self.armed and self.in_air):
            return mav.MAV_RESULT_ACCEPTED if mode == Mode.LAND else mav.MAV_RESULT_DENIED
        self.enter(mode)
        return mav.MAV_RESULT_ACCEPTED

    def enter(self, mode: Mode) -> None:
        """Enter ``mode`` without the checks of ``set_mode`` (the autopilot's own transitions)."""
        prev, self.mode = self.mode, mode
        sp = self.loop.sp
        if mode in (Mode.LOITER, Mode.POSCTL):
            sp.target = sp.pos.copy() if self.in_air else self.pos.copy()
            if not self.in_air:
                sp.reset(self.pos)
        elif mode == Mode.LAND:
            self.landed_state = LANDED_LANDING if self.in_air else self.landed_state
            sp.target = np.array([sp.pos[0], sp.pos[1], -1.0])
        elif mode == Mode.RTL:
            self.rtl.restart()
        elif mode == Mode.MISSION:
            self.mission.activate()
            self._queue_current()
            if not self.in_air and self.armed:
                self.landed_state = LANDED_TAKEOFF
                sp.reset(np.array([self.pos[0], self.pos[1], 0.0]))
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
        self.loop.sp.reset(np.array([self.pos[0], self.pos[1], 0.0]))
        self.loop.sp.target = np.array([self.pos[0], self.pos[1], alt])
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
            self.loop.yaw_ref = self.loop.yaw_target = float(self.x_meas[5])
            self.loop.w[:] = 0.0
            self.loop.sp.reset(np.array([self.pos[0], self.pos[1], max(0.0, self.pos[2])]))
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
        self.loop.w[:] = 0.0
        if self.mode in (Mode.TAKEOFF, Mode.LAND, Mode.RTL, Mode.OFFBOARD):
            self.mode = Mode.LOITER
        self.say("Disarmed")

    def prearm_failure(self) -> str:
        """Why arming is refused, or '': not landed, a failsafe active, battery low, no valid position."""
        if self.in_air:
            return "not landed"
        if self.failsafe:
            return f"failsafe active ({self.failsafe})"
        if self.geofence.breached:
            return self.geofence.reasons[0]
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
        loop = self.loop
        new_p = self.tunings[law].vector()
        if self.armed and self.in_air:
            # CSMC's output switches every period and its tilt command jumps by ±K·m/U1: only its averaged
            # thrust is handed over; the other integrators start at rest, as in a hover without wind
            thrust_only = self.law == "csmc"
            u_prev = loop.u_avg if thrust_only else loop.u
            loop.w = handover_integrators(self.t_s, self.x_meas, loop.ref, new_p, u_prev, loop.diag,
                                          thrust_only=thrust_only)
        else:
            loop.w[:] = 0.0
        self.law, loop.p = law, new_p
        self.say(f"Control law {law.upper()}")

    def set_tunings(self, tunings: dict[str, ControlParams]) -> None:
        self.tunings = dict(tunings)
        self.loop.p = self.tunings[self.law].vector()

    # ------------------------------------------------------------------ set-points from outside
    def offboard_setpoint(self, pos_enu: np.ndarray | None, vel_enu: np.ndarray | None, yaw_enu: float | None,
                          wall_s: float) -> None:
        self.offboard_target = None if pos_enu is None else np.array(pos_enu, dtype=float)
        self.offboard_vel = None if vel_enu is None else np.array(vel_enu, dtype=float)
        if yaw_enu is not None and self.mode == Mode.OFFBOARD:
            self.loop.yaw_target = yaw_enu
        self.offboard_last_wall = wall_s

    def offboard_fresh(self, wall_s: float | None = None) -> bool:
        """An offboard set-point has arrived (``wall_s`` None), or within COM_OF_LOSS_T before ``wall_s``."""
        if self.offboard_last_wall is None:
            return False
        if wall_s is None:
            return True
        return wall_s - self.offboard_last_wall <= self.param("COM_OF_LOSS_T")

    def reposition(self, pos_enu: np.ndarray, yaw_enu: float | None) -> int:
        if not (self.armed and self.in_air):
            return mav.MAV_RESULT_DENIED
        self.enter(Mode.LOITER)
        self.loop.sp.target = np.array(pos_enu, dtype=float)
        if yaw_enu is not None:
            self.loop.yaw_target = yaw_enu
        return mav.MAV_RESULT_ACCEPTED

    # ------------------------------------------------------------------ mission
    def set_mission(self, items: tuple[MissionItem, ...]) -> None:
        self.mission.load(items)
        if self.mode == Mode.MISSION:
            self.enter(Mode.LOITER)
        self._queue_current()

    def set_current(self, seq: int) -> bool:
        if not self.mission.set_current(seq):
            return False
        self._queue_current()
        return True

    def start_mission(self, first: int) -> int:
        """MAV_CMD_MISSION_START from item ``first`` (0 when outside the mission); returns a MAV_RESULT."""
        if not self.mission.items:
            return mav.MAV_RESULT_DENIED
        self.mission.rewind(first)
        return self.set_mode(Mode.MISSION)

    def _queue_current(self) -> None:
        self.messages.append(self.mission_current_message())

    def mission_current_message(self) -> MAVLinkMessage:
        return self.mission.current_message()
