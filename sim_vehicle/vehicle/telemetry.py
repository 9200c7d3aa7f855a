"""Telemetry: one builder per message (NED/FRD on the wire) and the stream scheduler that SET_MESSAGE_INTERVAL
and REQUEST_MESSAGE act on. Rates are in simulation time.

Where each message's numbers come from (the vehicle is the composition root: it may read the plant, the
autopilot may not):

* the autopilot's view — its measured (in HIL: estimated) state ``Autopilot.x_meas`` and its own state:
  ATTITUDE, ATTITUDE_QUATERNION, LOCAL_POSITION_NED, GLOBAL_POSITION_INT, GPS_RAW_INT, VFR_HUD; HEARTBEAT,
  SYS_STATUS, EXTENDED_SYS_STATE, BATTERY_STATUS, HOME_POSITION, MISSION_CURRENT, AUTOPILOT_VERSION; the
  law's internals ATTITUDE_TARGET, DEBUG_FLOAT_ARRAY ``CTL`` and NAMED_VALUE_FLOAT U1..U4;
* the plant side — SERVO_OUTPUT_RAW: the rotor speeds the plant delivers (``PlantLike.w_sq``: in memory the
  simulated rotors', under HIL the clipped command being sent);
* ground truth — WIND_COV: the simulated wind at the vehicle's true position (only when the plant simulates
  the wind; the autopilot estimates no wind).

``DEBUG_FLOAT_ARRAY`` named ``CTL`` (array_id 1) carries the controller's internals; its layout is our
MAVLink profile's ``link.profile.CTL_LAYOUT`` (named indices ``link.profile.Ctl``; also in the README).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from controllers.params import D_ATT, D_E, D_EDOT, D_L, D_SIGMA
from link.dialect import MAVLinkMessage, mav
from link.frames import enu_to_geodetic_near, enu_to_ned, euler_enu_to_ned, flu_to_frd, quaternion_from_euler
from link.profile import CTL_ARRAY_ID, CTL_ARRAY_NAME, CTL_LAYOUT, LAW_CODES, Ctl

if TYPE_CHECKING:
    from sim_vehicle.autopilot.autopilot import Autopilot
    from sim_vehicle.vehicle.seam import PlantLike

__all__ = ["CTL_LAYOUT", "DEFAULT_RATES_HZ", "Telemetry"]
#: DEBUG_FLOAT_ARRAY's data field holds 58 floats; the CTL values first, zeros after
DEBUG_ARRAY_LEN = 58
SENSORS = (mav.MAV_SYS_STATUS_SENSOR_3D_GYRO | mav.MAV_SYS_STATUS_SENSOR_3D_ACCEL | mav.MAV_SYS_STATUS_SENSOR_3D_MAG
           | mav.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE | mav.MAV_SYS_STATUS_SENSOR_GPS
           | mav.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL | mav.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
           | mav.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL | mav.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
           | mav.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS | mav.MAV_SYS_STATUS_SENSOR_BATTERY)
CAPABILITIES = (mav.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT | mav.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
                | mav.MAV_PROTOCOL_CAPABILITY_MISSION_INT | mav.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                | mav.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
                | mav.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED | mav.MAV_PROTOCOL_CAPABILITY_MAVLINK2
                | mav.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE | mav.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY)

#: default stream rates (Hz, simulation time), docs/architecture.md "Vehicle behaviour"
DEFAULT_RATES_HZ: dict[int, float] = {
    mav.MAVLINK_MSG_ID_HEARTBEAT: 1.0,
    mav.MAVLINK_MSG_ID_SYS_STATUS: 1.0,
    mav.MAVLINK_MSG_ID_ATTITUDE: 50.0,
    mav.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: 10.0,
    mav.MAVLINK_MSG_ID_ATTITUDE_TARGET: 50.0,
    mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 50.0,
    mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 10.0,
    mav.MAVLINK_MSG_ID_GPS_RAW_INT: 5.0,
    mav.MAVLINK_MSG_ID_VFR_HUD: 4.0,
    mav.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 5.0,
    mav.MAVLINK_MSG_ID_HOME_POSITION: 0.5,
    mav.MAVLINK_MSG_ID_BATTERY_STATUS: 1.0,
    mav.MAVLINK_MSG_ID_WIND_COV: 10.0,
    mav.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW: 10.0,
    mav.MAVLINK_MSG_ID_DEBUG_FLOAT_ARRAY: 50.0,
    mav.MAVLINK_MSG_ID_NAMED_VALUE_FLOAT: 5.0,
    mav.MAVLINK_MSG_ID_MISSION_CURRENT: 1.0,
}


class Telemetry:
    """Builds messages from the autopilot (its measured state) and the plant (the delivered rotor speeds, the
    true wind): the module's docstring lists which message carries what.

    ``wind`` False: the plant does not know the wind (an autopilot flying a remote simulator): no WIND_COV.
    """

    def __init__(self, ap: Autopilot, plant: PlantLike, *, u1_max_n: float, omega_max_rad_s: float,
                 wind: bool = True) -> None:
        self.ap, self.plant = ap, plant
        self.u1_max_n, self.omega_max = u1_max_n, omega_max_rad_s
        self.builders: dict[int, Callable[[], list[MAVLinkMessage]]] = {
            mav.MAVLINK_MSG_ID_HEARTBEAT: lambda: [self.heartbeat()],
            mav.MAVLINK_MSG_ID_SYS_STATUS: lambda: [self.sys_status()],
            mav.MAVLINK_MSG_ID_ATTITUDE: lambda: [self.attitude()],
            mav.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: lambda: [self.attitude_quaternion()],
            mav.MAVLINK_MSG_ID_ATTITUDE_TARGET: lambda: [self.attitude_target()],
            mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED: lambda: [self.local_position()],
            mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: lambda: [self.global_position()],
            mav.MAVLINK_MSG_ID_GPS_RAW_INT: lambda: [self.gps_raw()],
            mav.MAVLINK_MSG_ID_VFR_HUD: lambda: [self.vfr_hud()],
            mav.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: lambda: [self.extended_sys_state()],
            mav.MAVLINK_MSG_ID_HOME_POSITION: lambda: [self.home_position()],
            mav.MAVLINK_MSG_ID_BATTERY_STATUS: lambda: [self.battery_status()],
            mav.MAVLINK_MSG_ID_WIND_COV: lambda: [self.wind_cov()],
            mav.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW: lambda: [self.servo_output()],
            mav.MAVLINK_MSG_ID_DEBUG_FLOAT_ARRAY: lambda: [self.ctl_array()],
            mav.MAVLINK_MSG_ID_NAMED_VALUE_FLOAT: self.named_values,
            mav.MAVLINK_MSG_ID_MISSION_CURRENT: lambda: [self.ap.mission_current_message()],
            mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION: lambda: [self.autopilot_version()],
        }
        if not wind:
            del self.builders[mav.MAVLINK_MSG_ID_WIND_COV]
        self.intervals_s: dict[int, float] = {k: 1.0 / v for k, v in DEFAULT_RATES_HZ.items() if k in self.builders}
        self.next_s: dict[int, float] = dict.fromkeys(self.intervals_s, 0.0)
        self._earliest_s = -math.inf  # no stream is due before this simulation time

    # ------------------------------------------------------------------ scheduling
    def set_interval(self, msg_id: int, interval_us: float) -> bool:
        """SET_MESSAGE_INTERVAL semantics: −1 off, 0 default, > 0 that interval. False if unknown id."""
        if msg_id not in self.builders or not math.isfinite(interval_us):
            return False
        if interval_us < 0:
            self.intervals_s.pop(msg_id, None)
        elif interval_us == 0:
            if msg_id in DEFAULT_RATES_HZ:
                self.intervals_s[msg_id] = 1.0 / DEFAULT_RATES_HZ[msg_id]
            else:
                self.intervals_s.pop(msg_id, None)
        else:
            self.intervals_s[msg_id] = max(interval_us * 1e-6, 0.01)
        self.next_s[msg_id] = self.plant.t_s
        self._earliest_s = -math.inf
        return True

    def restart(self, t_s: float) -> None:
        """Every stream due again from ``t_s`` (the clock went back: a new simulator)."""
        for k in self.next_s:
            self.next_s[k] = t_s
        self._earliest_s = -math.inf

    def due(self, t_s: float) -> list[MAVLinkMessage]:
        if t_s + 1e-9 < self._earliest_s:  # nothing due (most control periods at 250 Hz)
            return []
        out: list[MAVLinkMessage] = []
        for msg_id, interval in self.intervals_s.items():
            if t_s + 1e-9 >= self.next_s.get(msg_id, 0.0):
                out.extend(self.builders[msg_id]())
                nxt = self.next_s.get(msg_id, t_s) + interval
                self.next_s[msg_id] = nxt if nxt > t_s else t_s + interval
        self._earliest_s = min((self.next_s.get(k, 0.0) for k in self.intervals_s), default=math.inf)
        return out

    # ------------------------------------------------------------------ builders
    @property
    def boot_ms(self) -> int:
        return int(round(self.plant.t_s * 1000.0)) & 0xFFFFFFFF

    @property
    def usec(self) -> int:
        return int(round(self.plant.t_s * 1e6))

    def heartbeat(self) -> MAVLinkMessage:
        ap = self.ap
        base = (mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mav.MAV_MODE_FLAG_STABILIZE_ENABLED
                | mav.MAV_MODE_FLAG_GUIDED_ENABLED)
        if ap.armed:
            base |= mav.MAV_MODE_FLAG_SAFETY_ARMED
        status = mav.MAV_STATE_STANDBY
        if ap.armed:
            status = mav.MAV_STATE_CRITICAL if ap.failsafe else mav.MAV_STATE_ACTIVE
        return mav.MAVLink_heartbeat_message(mav.MAV_TYPE_QUADROTOR, mav.MAV_AUTOPILOT_PX4, base,
                                             ap.mode.custom_mode, status, 3)

    def sys_status(self) -> MAVLinkMessage:
        ap = self.ap
        health = SENSORS | (0 if ap.prearm_failure() else mav.MAV_SYS_STATUS_PREARM_CHECK)
        present = SENSORS | mav.MAV_SYS_STATUS_PREARM_CHECK
        enabled = present
        gf, fence = ap.geofence, mav.MAV_SYS_STATUS_GEOFENCE  # present: stored; enabled: enforced; healthy: inside
        present |= fence if gf.present(ap) else 0
        enabled |= fence if gf.present(ap) and gf.enabled(ap) else 0
        health |= 0 if gf.breached else fence  # no fence is no breach (MAVProxy says "fence breach" otherwise)
        volt_mv, _ = self._battery()
        return mav.MAVLink_sys_status_message(present, enabled, health, 100, volt_mv, -1, int(ap.battery * 100),
                                              0, 0, 0, 0, 0, 0)

    def _att_ned(self) -> tuple[float, float, float]:
        x = self.ap.x_meas
        return euler_enu_to_ned(float(x[3]), float(x[4]), float(x[5]))

    def attitude(self) -> MAVLinkMessage:
        r, p, y = self._att_ned()
        rates = flu_to_frd(self.ap.x_meas[9:12])
        return mav.MAVLink_attitude_message(self.boot_ms, r, p, y, *(float(v) for v in rates))

    def attitude_quaternion(self) -> MAVLinkMessage:
        q = quaternion_from_euler(*self._att_ned())
        rates = flu_to_frd(self.ap.x_meas[9:12])
        return mav.MAVLink_attitude_quaternion_message(self.boot_ms, *q, *(float(v) for v in rates), [0.0] * 4)

    def attitude_target(self) -> MAVLinkMessage:
        d = self.ap.diag
        q = quaternion_from_euler(*euler_enu_to_ned(float(d[D_ATT]), float(d[D_ATT + 1]), float(d[D_ATT + 2])))
        thrust = float(np.clip(self.ap.u[0] / self.u1_max_n, 0.0, 1.0))
        mask = (mav.ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE | mav.ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE
                | mav.ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE)
        return mav.MAVLink_attitude_target_message(self.boot_ms, mask, q, 0.0, 0.0, 0.0, thrust)

    def local_position(self) -> MAVLinkMessage:
        x = self.ap.x_meas
        p, v = enu_to_ned(x[:3]), enu_to_ned(x[6:9])
        return mav.MAVLink_local_position_ned_message(self.boot_ms, *(float(a) for a in p), *(float(a) for a in v))

    def _geo(self) -> tuple[float, float, float]:
        return enu_to_geodetic_near(self.ap.x_meas[:3], self.ap.home)

    def _heading_deg(self) -> float:
        return math.degrees(self._att_ned()[2]) % 360.0

    def global_position(self) -> MAVLinkMessage:
        lat, lon, alt = self._geo()
        v = enu_to_ned(self.ap.x_meas[6:9])
        return mav.MAVLink_global_position_int_message(
            self.boot_ms, int(round(lat * 1e7)), int(round(lon * 1e7)), int(round(alt * 1000)),
            int(round(self.ap.x_meas[2] * 1000)), *(int(round(float(a) * 100)) for a in v),
            int(round(self._heading_deg() * 100)) % 36000)

    def gps_raw(self) -> MAVLinkMessage:
        lat, lon, alt = self._geo()
        v = self.ap.x_meas[6:8]
        gs = float(np.hypot(v[0], v[1]))
        cog = (math.degrees(math.atan2(v[0], v[1])) % 360.0) if gs > 0.1 else 0.0
        return mav.MAVLink_gps_raw_int_message(self.usec, mav.GPS_FIX_TYPE_3D_FIX, int(round(lat * 1e7)),
                                               int(round(lon * 1e7)), int(round(alt * 1000)), 80, 120,
                                               int(round(gs * 100)), int(round(cog * 100)), 12)

    def vfr_hud(self) -> MAVLinkMessage:
        x = self.ap.x_meas
        gs = float(np.hypot(x[6], x[7]))
        throttle = int(round(100 * np.clip(self.ap.u[0] / self.u1_max_n, 0.0, 1.0)))
        return mav.MAVLink_vfr_hud_message(gs, gs, int(round(self._heading_deg())) % 360, throttle,
                                           float(self._geo()[2]), float(x[8]))

    def extended_sys_state(self) -> MAVLinkMessage:
        return mav.MAVLink_extended_sys_state_message(mav.MAV_VTOL_STATE_UNDEFINED, self.ap.landed_state)

    def home_position(self) -> MAVLinkMessage:
        lat, lon, alt = self.ap.home
        return mav.MAVLink_home_position_message(int(round(lat * 1e7)), int(round(lon * 1e7)), int(round(alt * 1000)),
                                                 0.0, 0.0, 0.0, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, self.usec)

    def _battery(self) -> tuple[int, int]:
        volts = 3.5 + 0.7 * self.ap.battery  # one LiPo cell
        return int(volts * 1000), int(self.ap.battery * 100)

    def battery_status(self) -> MAVLinkMessage:
        mv, pct = self._battery()
        cells = [mv] + [65535] * 9
        return mav.MAVLink_battery_status_message(0, mav.MAV_BATTERY_FUNCTION_ALL, mav.MAV_BATTERY_TYPE_LIPO, 2500,
                                                  cells, -1, -1, -1, pct)

    def wind_cov(self) -> MAVLinkMessage:
        """Ground truth: the simulated wind at the vehicle's true position (``wind`` plants only)."""
        plant = self.plant
        w = enu_to_ned(np.asarray(plant.wind_m_s, dtype=float))  # the true wind at the vehicle, NED, m/s (toward)
        alt_amsl = float(self.ap.home[2]) + float(plant.x[2])  # wind_alt is AMSL (MAVLink common.xml)
        return mav.MAVLink_wind_cov_message(self.usec, float(w[0]), float(w[1]), float(w[2]), 0.0, 0.0,
                                            alt_amsl, 0.0, 0.0)

    def servo_output(self) -> MAVLinkMessage:
        """The plant side: the rotor speeds being delivered (``PlantLike.w_sq``) as PWM 1000..2000, 900 disarmed."""
        omega = np.sqrt(np.maximum(self.plant.w_sq, 0.0))
        pwm = [int(round(1000 + 1000 * min(1.0, float(o) / self.omega_max))) if self.ap.armed else 900 for o in omega]
        return mav.MAVLink_servo_output_raw_message(self.usec & 0xFFFFFFFF, 0, *pwm, 0, 0, 0, 0)

    def ctl_values(self) -> list[float]:
        """The CTL array's ``Ctl.SIZE`` values (``link.profile.Ctl`` indices), the law at ``Ctl.LAW``."""
        ap, d = self.ap, self.ap.diag
        vals = np.empty(Ctl.SIZE)
        vals[Ctl.U] = ap.u
        vals[Ctl.SIGMA] = d[D_SIGMA:D_SIGMA + 6]
        vals[Ctl.E] = d[D_E:D_E + 6]
        vals[Ctl.EDOT] = d[D_EDOT:D_EDOT + 6]
        vals[Ctl.L] = d[D_L:D_L + 6]
        vals[Ctl.W] = ap.w
        vals[Ctl.ATT_D] = d[D_ATT:D_ATT + 3]
        vals[Ctl.LAW] = LAW_CODES[ap.law]
        return [float(v) for v in vals]

    def ctl_array(self) -> MAVLinkMessage:
        vals = self.ctl_values()
        data = vals + [0.0] * (DEBUG_ARRAY_LEN - len(vals))
        return mav.MAVLink_debug_float_array_message(self.usec, CTL_ARRAY_NAME.encode(), CTL_ARRAY_ID, data)

    def named_values(self) -> list[MAVLinkMessage]:
        return [mav.MAVLink_named_value_float_message(self.boot_ms, f"U{i + 1}".encode(), float(self.ap.u[i]))
                for i in range(4)]

    def autopilot_version(self) -> MAVLinkMessage:
        return mav.MAVLink_autopilot_version_message(CAPABILITIES, 0x01000000, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8,
                                                     0, 0, 0, [0] * 18)
