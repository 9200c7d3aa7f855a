"""The 100 Hz flight step: failsafes, mode logic, set-point, control law, rotor commands."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from controllers.interface import REF_ACC, REF_POS, REF_VEL, REF_YAW, REF_YAW_RATE
from controllers import law as _law
from controllers import smc as _smc
from controllers._jit import background
from link.dialect import mav
from sim_vehicle.autopilot.modes import LANDED_IN_AIR, LANDED_LANDING, LANDED_ON_GROUND, LANDED_TAKEOFF, Mode
from sim_vehicle.physics import loop as _loop

# The vehicle never waits for numba: until compiled, these run as plain Python (controllers._jit.background).
control = background(_law.control)
wrap_pi = background(_smc.wrap_pi)
rotor_commands = background(_loop.rotor_commands)  # the paper's sampled loop calls the same step

if TYPE_CHECKING:
    from sim_vehicle.autopilot.autopilot import Autopilot

TOUCHDOWN_Z_M = 0.08
TOUCHDOWN_VZ_M_S = 0.2
TOUCHDOWN_HOLD_S = 0.5
AVG_TAU_S = 0.2  # time constant of the output averages used when handing over from CSMC
YAW_RATE_MAX = math.radians(45.0)  # heading set-point slew, rad/s (PX4's MPC_YAWRAUTO_MAX)


class FlightMixin:
    """Methods of ``Autopilot`` run every control period (self is the Autopilot)."""

    def step(self: Autopilot, t_s: float, x_meas: np.ndarray, wall_s: float,
             gcs_heartbeat_wall_s: float | None = None) -> np.ndarray:
        """One control period: returns the squared rotor-speed commands (rad²/s², shape (4,))."""
        self.t_s = t_s
        self.x_meas = np.asarray(x_meas, dtype=float)
        self._battery_step()
        self._failsafes(wall_s, gcs_heartbeat_wall_s)
        self._mode_logic(wall_s)
        if not self.armed:
            self.sp.reset(np.array([self.pos[0], self.pos[1], max(0.0, self.pos[2])]))
            self.w[:] = 0.0
            self.u[:] = 0.0
            self.w_sq[:] = 0.0
            return self.w_sq
        if self.landed_state == LANDED_ON_GROUND:
            self._on_ground_idle()
            return self.w_sq
        self.sp.step(self.h, self.limits())
        self._fly()
        self._detect_touchdown()
        return self.w_sq

    def _battery_step(self: Autopilot) -> None:
        """PX4 SITL's simulated battery: armed, it drains linearly, full to empty in ``SIM_BAT_DRAIN`` s of
        simulation time, never below ``SIM_BAT_MIN_PCT`` %; disarmed, it is full again."""
        if self.armed:
            self.battery -= self.h / max(1.0, self.param("SIM_BAT_DRAIN"))
        else:
            self.battery = 1.0
        self.battery = max(self.battery, self.param("SIM_BAT_MIN_PCT") / 100.0)

    # ------------------------------------------------------------------ control
    def _fly(self: Autopilot) -> None:
        ref = self.ref
        ref[:] = 0.0
        ref[REF_POS : REF_POS + 3] = self.sp.pos
        ref[REF_VEL : REF_VEL + 3] = self.sp.vel
        ref[REF_ACC : REF_ACC + 3] = self.sp.acc
        step = float(np.clip(wrap_pi(self.yaw_target - self.yaw_ref), -YAW_RATE_MAX * self.h, YAW_RATE_MAX * self.h))
        self.yaw_ref = wrap_pi(self.yaw_ref + step)
        ref[REF_YAW] = self.yaw_ref
        ref[REF_YAW_RATE] = step / self.h
        control(self.t_s, self.x_meas, self.w, ref, self.p, self.u, self.w_dot, self.diag)
        self.w += self.h * self.w_dot
        self.u_avg += (self.h / AVG_TAU_S) * (self.u - self.u_avg)
        rotor_commands(self.u, self.b, self.k, self.w_sq_min, self.w_sq_max, self.w_sq)

    def _on_ground_idle(self: Autopilot) -> None:
        """Armed on the ground and not taking off: rotors at idle, integrators at rest."""
        self.sp.reset(np.array([self.pos[0], self.pos[1], 0.0]))
        self.w[:] = 0.0
        self.u[:] = 0.0
        self.w_sq[:] = IDLE_FLOOR
        delay = self.param("COM_DISARM_LAND")
        if self._landed_at is not None and delay >= 0 and self.t_s - self._landed_at >= delay:
            self._landed_at = None
            self.say("Auto-disarm after landing")
            self._disarm()

    def _detect_touchdown(self: Autopilot) -> None:
        if self.landed_state != LANDED_LANDING:
            self._touchdown_since = None
            return
        low = self.pos[2] < TOUCHDOWN_Z_M and abs(self.x_meas[8]) < TOUCHDOWN_VZ_M_S and self.sp.pos[2] < 0.0
        if not low:
            self._touchdown_since = None
            return
        if self._touchdown_since is None:
            self._touchdown_since = self.t_s
        elif self.t_s - self._touchdown_since >= TOUCHDOWN_HOLD_S:
            self.landed_state = LANDED_ON_GROUND
            self._landed_at = self.t_s
            self._touchdown_since = None
            self.say("Landed")
            if self.mode in (Mode.LAND, Mode.RTL):
                self.mode = Mode.LOITER

    # ------------------------------------------------------------------ modes
    def _mode_logic(self: Autopilot, wall_s: float) -> None:
        if self.mode == Mode.TAKEOFF and self.landed_state == LANDED_TAKEOFF:
            if self.sp.arrived(0.02) and abs(self.pos[2] - self._takeoff_alt) < 0.15:
                self.landed_state = LANDED_IN_AIR
                self.say("Takeoff complete")
                self._enter(Mode.LOITER)
        elif self.mode == Mode.MISSION:
            self.mission_step()
        elif self.mode == Mode.RTL:
            self.rtl_step()
        elif self.mode == Mode.OFFBOARD:
            if self.offboard_target is not None:
                self.sp.target = self.offboard_target.copy()
            elif self.offboard_vel is not None:
                self.sp.target = self.sp.pos + self.offboard_vel * 1.0
            if self.landed_state == LANDED_TAKEOFF and self.pos[2] > 0.3:
                self.landed_state = LANDED_IN_AIR
        if self.landed_state == LANDED_TAKEOFF and self.mode in (Mode.LOITER, Mode.POSCTL) and self.pos[2] > 0.3:
            self.landed_state = LANDED_IN_AIR

    def rtl_step(self: Autopilot) -> bool:
        """Climb to RTL_RETURN_ALT, fly home, land. Returns True once landed."""
        alt = max(self.param("RTL_RETURN_ALT"), self.sp.pos[2])
        if self._rtl_phase == 0:
            self.sp.target = np.array([self.sp.pos[0], self.sp.pos[1], alt])
            self._rtl_alt = alt
            self._rtl_phase = 1
        elif self._rtl_phase == 1 and self.sp.arrived(0.05):
            self.sp.target = np.array([0.0, 0.0, self._rtl_alt])
            self._rtl_phase = 2
        elif self._rtl_phase == 2 and self.sp.arrived(0.05):
            self.landed_state = LANDED_LANDING
            self.sp.target = np.array([0.0, 0.0, -1.0])
            self._rtl_phase = 3
        elif self._rtl_phase == 3 and self.landed_state == LANDED_ON_GROUND:
            return True
        return False

    # ------------------------------------------------------------------ failsafes (wall time)
    def _failsafes(self: Autopilot, wall_s: float, gcs_wall_s: float | None) -> None:
        flying = self.armed and self.in_air
        if self.mode == Mode.OFFBOARD and not self._offboard_fresh(wall_s):
            self.say("Offboard set-points lost: holding", mav.MAV_SEVERITY_WARNING)
            self._enter(Mode.LOITER)
        if gcs_wall_s is None:
            return
        lost = wall_s - gcs_wall_s > self.param("COM_DL_LOSS_T")
        if lost and flying and not self.failsafe:
            self.failsafe = "gcs"
            self._gcs_lost_since = wall_s
            self.say("GCS connection lost: holding", mav.MAV_SEVERITY_CRITICAL)
            if self.mode not in (Mode.LAND, Mode.RTL):
                self._enter(Mode.LOITER)
        elif lost and self.failsafe == "gcs" and self._gcs_lost_since is not None:
            if flying and self.mode != Mode.LAND and wall_s - self._gcs_lost_since > self.param("COM_DLL_LAND_T"):
                self.say("GCS still lost: landing", mav.MAV_SEVERITY_CRITICAL)
                self._enter(Mode.LAND)
        elif not lost and self.failsafe == "gcs":
            self.failsafe = ""
            self._gcs_lost_since = None
            self.say("GCS connection regained")


IDLE_FLOOR = _loop.IDLE_FLOOR_W_SQ  # rad²/s²: the idle floor of the shared step (physics.loop)
