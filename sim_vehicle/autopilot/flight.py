"""The 100 Hz flight step's parts, each a small object with its own state that ``Autopilot`` owns and runs in
``Autopilot.step``: the control loop (set-point and heading -> control law -> rotor commands), the
return-to-launch sequence, touchdown detection with the auto-disarm after landing, and the ground-station
failsafes (wall time). The parts that change the autopilot's mode or landed state take it as an argument and
use only its public interface."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from controllers import law as _law
from controllers import smc as _smc
from controllers._jit import background
from controllers.interface import REF_ACC, REF_POS, REF_SIZE, REF_VEL, REF_YAW, REF_YAW_RATE
from controllers.params import D_SIZE
from link.dialect import mav
from sim_vehicle.autopilot.modes import LANDED_LANDING, LANDED_ON_GROUND, Mode
from sim_vehicle.autopilot.navigator import Limits, Setpoint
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
IDLE_FLOOR = _loop.IDLE_FLOOR_W_SQ  # rad²/s²: the idle floor of the shared step (physics.loop)


class ControlLoop:
    """The law's side of the flight step: the set-point ``sp`` it tracks, the heading ``yaw_ref`` slewed toward
    ``yaw_target`` (ENU rad), the law's integrators ``w`` and outputs ``u`` (N, N·m) with their diagnostics
    ``diag``, and the squared rotor-speed commands ``w_sq`` (rad²/s², our rotor order).

    Args:
        p: the flying law's parameter vector (``ControlParams.vector()``).
        b, k: the airframe's rotor coefficients (for the inverse mixer).
        omega_min, omega_max: rotor speed limits (rad/s), for yaw desaturation.
        h_s: control period.
    """

    def __init__(self, p: np.ndarray, *, b: float, k: float, omega_min: float, omega_max: float,
                 h_s: float = 0.01) -> None:
        self.p = p
        self.b, self.k, self.h = b, k, h_s
        self.w_sq_min, self.w_sq_max = omega_min**2, omega_max**2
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
        self.t_s = 0.0  # time and measured state of the last evaluation of the law
        self.x_meas = np.zeros(12)

    def stop(self) -> None:
        """Disarmed: rotors stopped, integrators and outputs at rest."""
        self.w[:] = 0.0
        self.u[:] = 0.0
        self.w_sq[:] = 0.0

    def idle(self) -> None:
        """Armed on the ground: rotors at idle, integrators and outputs at rest."""
        self.w[:] = 0.0
        self.u[:] = 0.0
        self.w_sq[:] = IDLE_FLOOR

    def fly(self, t_s: float, x_meas: np.ndarray, limits: Limits) -> None:
        """One period in the air: the set-point moves within ``limits``, then the law flies it."""
        self.t_s, self.x_meas = t_s, x_meas
        self.sp.step(self.h, limits)
        self._fly()

    def _fly(self) -> None:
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


class Rtl:
    """Return to launch: climb to RTL_RETURN_ALT (or stay higher), fly at that altitude to the closest of home
    and the rally points (``Geofence.rtl_destination``), land there."""

    def __init__(self) -> None:
        self.phase = 0
        self.alt_m = 0.0
        self.dest_en_m = (0.0, 0.0)

    def restart(self) -> None:
        self.phase = 0

    def step(self, ap: Autopilot) -> bool:
        """Advance the sequence once per control period. Returns True once landed."""
        sp = ap.loop.sp
        alt = max(ap.param("RTL_RETURN_ALT"), sp.pos[2])
        if self.phase == 0:
            sp.target = np.array([sp.pos[0], sp.pos[1], alt])
            self.alt_m = alt
            self.phase = 1
        elif self.phase == 1 and sp.arrived(0.05):
            self.dest_en_m = ap.geofence.rtl_destination(float(sp.pos[0]), float(sp.pos[1]))
            sp.target = np.array([*self.dest_en_m, self.alt_m])
            self.phase = 2
        elif self.phase == 2 and sp.arrived(0.05):
            ap.landed_state = LANDED_LANDING
            sp.target = np.array([*self.dest_en_m, -1.0])
            self.phase = 3
        elif self.phase == 3 and ap.landed_state == LANDED_ON_GROUND:
            return True
        return False


class Touchdown:
    """Landing detection (low, slow and commanded below ground for TOUCHDOWN_HOLD_S) and the auto-disarm
    COM_DISARM_LAND s after it; simulation time."""

    def __init__(self) -> None:
        self.since_s: float | None = None  # when the landing vehicle was first seen low and slow
        self.landed_at_s: float | None = None

    def detect(self, ap: Autopilot) -> None:
        """Once per period in the air, after the law."""
        if ap.landed_state != LANDED_LANDING:
            self.since_s = None
            return
        low = ap.pos[2] < TOUCHDOWN_Z_M and abs(ap.x_meas[8]) < TOUCHDOWN_VZ_M_S and ap.loop.sp.pos[2] < 0.0
        if not low:
            self.since_s = None
            return
        if self.since_s is None:
            self.since_s = ap.t_s
        elif ap.t_s - self.since_s >= TOUCHDOWN_HOLD_S:
            ap.landed_state = LANDED_ON_GROUND
            self.landed_at_s = ap.t_s
            self.since_s = None
            ap.say("Landed")
            if ap.mode in (Mode.LAND, Mode.RTL):
                ap.mode = Mode.LOITER

    def disarm_due(self, t_s: float, delay_s: float) -> bool:
        """True once, ``delay_s`` (>= 0; < 0: never) after the last touchdown."""
        if self.landed_at_s is not None and delay_s >= 0 and t_s - self.landed_at_s >= delay_s:
            self.landed_at_s = None
            return True
        return False


class GcsFailsafe:
    """The ground-station failsafes, on wall time: offboard set-points lost for COM_OF_LOSS_T -> hold; GCS
    heartbeat lost for COM_DL_LOSS_T -> hold, still lost COM_DLL_LAND_T later -> land; regained -> cleared."""

    def __init__(self) -> None:
        self.active = ""  # "" or the failsafe that holds ("gcs")
        self.lost_since_wall_s: float | None = None

    def step(self, ap: Autopilot, wall_s: float, gcs_wall_s: float | None) -> None:
        flying = ap.armed and ap.in_air
        if ap.mode == Mode.OFFBOARD and not ap.offboard_fresh(wall_s):
            ap.say("Offboard set-points lost: holding", mav.MAV_SEVERITY_WARNING)
            ap.enter(Mode.LOITER)
        if gcs_wall_s is None:
            return
        lost = wall_s - gcs_wall_s > ap.param("COM_DL_LOSS_T")
        if lost and flying and not self.active:
            self.active = "gcs"
            self.lost_since_wall_s = wall_s
            ap.say("GCS connection lost: holding", mav.MAV_SEVERITY_CRITICAL)
            if ap.mode not in (Mode.LAND, Mode.RTL):
                ap.enter(Mode.LOITER)
        elif lost and self.active == "gcs" and self.lost_since_wall_s is not None:
            if flying and ap.mode != Mode.LAND and wall_s - self.lost_since_wall_s > ap.param("COM_DLL_LAND_T"):
                ap.say("GCS still lost: landing", mav.MAV_SEVERITY_CRITICAL)
                ap.enter(Mode.LAND)
        elif not lost and self.active == "gcs":
            self.active = ""
            self.lost_since_wall_s = None
            ap.say("GCS connection regained")
