"""The HIL messages the bridge sends, built from readings and the true state (pure, no I/O).

Units on the wire as PX4 reads them (docs/hil.md): HIL_SENSOR m/s², rad/s, gauss, hPa, °C, body FRD;
HIL_GPS degE7, mm, cm, cm/s, cdeg; HIL_STATE_QUATERNION FRD-in-NED quaternion (w, x, y, z), rad/s, degE7,
mm, cm/s, mG; WIND_COV NED m/s (the direction the air moves toward), as the vehicle sends it.
"""

from __future__ import annotations

import math

import numpy as np

from link.dialect import MAVLinkMessage, mav
from link.frames import enu_to_geodetic_near, enu_to_ned, euler_enu_to_ned, quaternion_from_euler
from sim_vehicle.physics.sensors import G0, GpsReading, ImuReading

#: accel 0x7 | gyro 0x38 | mag 0x1C0 | abs_pressure 0x200, pressure_alt 0x800, temperature 0x1000
#: (diff_pressure 0x400 left out): what a multicopter needs (docs/hil.md)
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
    """HIL_GPS (113), id 0, the reading's fix type (3: 3-D fix; 1: none yet); ``utc_usec`` is Unix time (PX4
    takes it as the GPS's UTC time)."""
    vn, ve, vd = (float(v) for v in r.vel_ned_m_s)
    ground = math.hypot(vn, ve)
    cog = round(math.degrees(math.atan2(ve, vn)) % 360.0 * 100.0) % 36000 if ground > 0.1 else 65535
    return mav.MAVLink_hil_gps_message(
        utc_usec, r.fix_type, round(r.lat_deg * 1e7), round(r.lon_deg * 1e7), round(r.alt_m * 1000.0), r.eph_cm,
        r.epv_cm, min(65535, round(ground * 100.0)), _i16(vn * 100.0), _i16(ve * 100.0), _i16(vd * 100.0), cog,
        r.satellites, 0, 0)


def _geodetic(pos_enu_m: np.ndarray, home: tuple[float, float, float]) -> tuple[float, float, float]:
    return enu_to_geodetic_near(pos_enu_m, home)


def hil_state_quaternion(time_usec: int, x: np.ndarray, accel_enu_m_s2: np.ndarray, wind_enu_m_s: np.ndarray,
                         home: tuple[float, float, float]) -> MAVLinkMessage:
    """HIL_STATE_QUATERNION (115): the true state x (12,, ENU/FLU) as PX4's ground truth.

    Scalar arithmetic throughout (at 200 Hz this is the bridge's hot path); the same numbers as
    ``quaternion_from_euler(euler_enu_to_ned(...))``, ``flu_to_frd(body_rates_flu(x))`` and
    ``specific_force_frd(x, a)`` (tests/sim_vehicle/test_remote_plant.py checks it).
    """
    phi, th, psi = float(x[3]), float(x[4]), float(x[5])
    q = quaternion_from_euler(*euler_enu_to_ned(phi, th, psi))
    sf, cf, st, ct = math.sin(phi), math.cos(phi), math.sin(th), math.cos(th)
    sp, cp = math.sin(psi), math.cos(psi)
    dphi, dth, dpsi = float(x[9]), float(x[10]), float(x[11])
    p = dphi - dpsi * st  # body rates FLU (sensors.body_rates_flu), then FRD: (p, −q, −r)
    qr = -(dth * cf + dpsi * ct * sf)
    r = -(-dth * sf + dpsi * ct * cf)
    lat, lon, alt = _geodetic(x[:3], home)
    ve, vn, vu = float(x[6]), float(x[7]), float(x[8])
    air = math.sqrt((ve - float(wind_enu_m_s[0])) ** 2 + (vn - float(wind_enu_m_s[1])) ** 2
                    + (vu - float(wind_enu_m_s[2])) ** 2)
    ax, ay, az = float(accel_enu_m_s2[0]), float(accel_enu_m_s2[1]), float(accel_enu_m_s2[2]) + G0
    # R = Rz(ψ)·Ry(θ)·Rx(φ) (link.frames.rotation_zyx); body FLU = Rᵀ·(a + g·z)
    fx = cp * ct * ax + sp * ct * ay - st * az
    fy = (cp * st * sf - sp * cf) * ax + (sp * st * sf + cp * cf) * ay + ct * sf * az
    fz = (cp * st * cf + sp * sf) * ax + (sp * st * cf - cp * sf) * ay + ct * cf * az
    k = 1000.0 / G0
    air_cm = min(65535, round(air * 100.0))
    return mav.MAVLink_hil_state_quaternion_message(
        time_usec, [float(c) for c in q], p, qr, r, round(lat * 1e7), round(lon * 1e7), round(alt * 1000.0),
        _i16(vn * 100.0), _i16(ve * 100.0), _i16(-vu * 100.0), air_cm, air_cm, _i16(fx * k), _i16(-fy * k),
        _i16(-fz * k))


def wind_cov(time_usec: int, wind_enu_m_s: np.ndarray, alt_amsl_m: float) -> MAVLinkMessage:
    """WIND_COV (231): the true wind, NED m/s toward, at ``alt_amsl_m`` (m above mean sea level, as MAVLink
    defines ``wind_alt``; the vehicle sends the same)."""
    w = enu_to_ned(wind_enu_m_s)
    return mav.MAVLink_wind_cov_message(time_usec, float(w[0]), float(w[1]), float(w[2]), 0.0, 0.0,
                                        float(alt_amsl_m), 0.0, 0.0)
