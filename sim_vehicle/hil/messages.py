"""The HIL messages the bridge sends, built from readings and the true state (pure, no I/O).

Units on the wire as PX4 reads them (HIL.md): HIL_SENSOR m/s², rad/s, gauss, hPa, °C, body FRD;
HIL_GPS degE7, mm, cm, cm/s, cdeg; HIL_STATE_QUATERNION FRD-in-NED quaternion (w, x, y, z), rad/s, degE7,
mm, cm/s, mG; WIND_COV NED m/s (the direction the air moves toward), as the vehicle sends it.
"""

from __future__ import annotations

import math

import numpy as np

from link.dialect import MAVLinkMessage, mav
from link.frames import enu_to_geodetic, enu_to_ned, euler_enu_to_ned, flu_to_frd, quaternion_from_euler
from sim_vehicle.hil.sensors import G0, GpsReading, ImuReading, body_rates_flu, specific_force_frd

#: accel 0x7 | gyro 0x38 | mag 0x1C0 | abs_pressure 0x200, pressure_alt 0x800, temperature 0x1000
#: (diff_pressure 0x400 left out): what a multicopter needs (HIL.md)
FIELDS_UPDATED = 0x1BFF
INT16_MAX = 32767


def _i16(v: float) -> int:
    return int(max(-INT16_MAX, min(INT16_MAX, round(v))))


def hil_sensor(time_usec: int, r: ImuReading) -> MAVLinkMessage:
    """HIL_SENSOR (107), id 0 (the IMU that sets PX4's clock), fields_updated 0x1BFF."""
    a, g, m = r.accel_frd_m_s2, r.gyro_frd_rad_s, r.mag_frd_gauss
    return mav.MAVLink_hil_sensor_message(
        time_usec, float(a[0]), float(a[1]), float(a[2]), float(g[0]), float(g[1]), float(g[2]),
        float(m[0]), float(m[1]), float(m[2]), r.pressure_hpa, 0.0, r.pressure_alt_m, r.temperature_c,
        FIELDS_UPDATED, 0)


def hil_gps(utc_usec: int, r: GpsReading) -> MAVLinkMessage:
    """HIL_GPS (113), 3D fix, id 0; ``utc_usec`` is Unix time (PX4 takes it as the GPS's UTC time)."""
    vn, ve, vd = (float(v) for v in r.vel_ned_m_s)
    ground = math.hypot(vn, ve)
    cog = round(math.degrees(math.atan2(ve, vn)) % 360.0 * 100.0) % 36000 if ground > 0.1 else 65535
    return mav.MAVLink_hil_gps_message(
        utc_usec, 3, round(r.lat_deg * 1e7), round(r.lon_deg * 1e7), round(r.alt_m * 1000.0), r.eph_cm, r.epv_cm,
        min(65535, round(ground * 100.0)), _i16(vn * 100.0), _i16(ve * 100.0), _i16(vd * 100.0), cog,
        r.satellites, 0, 0)


def hil_state_quaternion(time_usec: int, x: np.ndarray, accel_enu_m_s2: np.ndarray, wind_enu_m_s: np.ndarray,
                         home: tuple[float, float, float]) -> MAVLinkMessage:
    """HIL_STATE_QUATERNION (115): the true state x (12,, ENU/FLU) as PX4's ground truth."""
    q = quaternion_from_euler(*euler_enu_to_ned(float(x[3]), float(x[4]), float(x[5])))
    p, qr, r = (float(v) for v in flu_to_frd(body_rates_flu(x)))
    lat, lon, alt = enu_to_geodetic(x[:3], home)
    v_ned = enu_to_ned(x[6:9])
    air = float(np.linalg.norm(np.asarray(x[6:9]) - np.asarray(wind_enu_m_s)))
    f = specific_force_frd(x, accel_enu_m_s2) / G0 * 1000.0
    return mav.MAVLink_hil_state_quaternion_message(
        time_usec, [float(c) for c in q], p, qr, r, round(lat * 1e7), round(lon * 1e7), round(alt * 1000.0),
        _i16(v_ned[0] * 100.0), _i16(v_ned[1] * 100.0), _i16(v_ned[2] * 100.0),
        min(65535, round(air * 100.0)), min(65535, round(air * 100.0)), _i16(f[0]), _i16(f[1]), _i16(f[2]))


def wind_cov(time_usec: int, wind_enu_m_s: np.ndarray, height_m: float) -> MAVLinkMessage:
    """WIND_COV (231): the true wind, NED m/s toward, at ``height_m`` above home (as the vehicle sends it)."""
    w = enu_to_ned(wind_enu_m_s)
    return mav.MAVLink_wind_cov_message(time_usec, float(w[0]), float(w[1]), float(w[2]), 0.0, 0.0,
                                        float(height_m), 0.0, 0.0)
