"""Sensor models: the paper's measurement noise (``SensorNoise``, docs/paper.md §6) and the HIL bridge's IMU,
magnetometer, barometer and GPS. Pure: state in, readings out.

Every model takes the plant's true state (ENU world, FLU body, ZYX Euler angles, the 12-state of
``sim_vehicle.physics.dynamics``) and returns readings in the units and frames of PX4's HIL messages
(docs/hil.md): body **FRD**, world **NED**, gauss, hPa, °C, degrees and metres. Randomness comes from one
injected ``np.random.Generator`` per suite, drawn in a fixed order, so the same seed gives the same readings.

Noise figures are of the order of a small MEMS IMU and a u-blox-class GPS (chosen, documented here):

=================  ==========================================================
accelerometer      white 0.05 m/s² per sample; bias Gauss–Markov, σ 0.02 m/s², τ 300 s
gyroscope          white 0.004 rad/s per sample; bias Gauss–Markov, σ 0.002 rad/s, τ 300 s
magnetometer       white 0.003 gauss per axis; field: WMM2025 at ``home``, epoch ``WMM_EPOCH_YEAR`` (2026.0)
barometer          white 0.012 hPa (≈ 10 cm), temperature 0.05 °C; ISA 1976 troposphere
GPS                white 0.3 m horizontal, 0.45 m vertical, 0.05 m/s; eph 30 cm, epv 45 cm
=================  ==========================================================

Earth's field is the World Magnetic Model (WMM2025, NOAA/BGS, via the pure-Python ``pygeomag`` port) at
the suite's ``home``, as PX4 checks its magnetometer against the WMM at its GPS position (declination,
inclination, strength). The field is for a fixed epoch, ``WMM_EPOCH_YEAR``, not the wall-clock date (like
PX4's generated geomagnetic tables), so the same seed gives the same readings on any day; it is not varied
over the flight (a few km move it by well under the noise).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from pygeomag import GeoMag

from link.frames import DEFAULT_HOME, enu_to_geodetic_near, enu_to_ned, flu_to_frd, ned_to_enu, rotation_zyx
from sim_vehicle.errors import SimParamError


@dataclass(frozen=True, kw_only=True)
class SensorNoise:
    """White Gaussian noise on the measured states (docs/paper.md §6 defaults), one draw per control period.

    Attributes (standard deviations): pos_xy_m, pos_z_m, angle_rad (φ, θ, ψ), vel_m_s, rate_rad_s.
    """

    pos_xy_m: float = 0.01
    pos_z_m: float = 0.01
    angle_rad: float = 1e-3
    vel_m_s: float = 0.01
    rate_rad_s: float = 1.5e-3

    def __post_init__(self) -> None:
        for name in ("pos_xy_m", "pos_z_m", "angle_rad", "vel_m_s", "rate_rad_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise SimParamError(f"{name} must be >= 0, got {v}")

    @property
    def std(self) -> np.ndarray:
        """Standard deviations for the 12-state, shape (12,)."""
        return np.array([self.pos_xy_m, self.pos_xy_m, self.pos_z_m] + [self.angle_rad] * 3
                        + [self.vel_m_s] * 3 + [self.rate_rad_s] * 3)

    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """n draws, shape (n, 12)."""
        return self.sample_into(np.empty((n, 12)), rng)

    def sample_into(self, out: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Fill ``out`` (shape (n, 12), C-contiguous float64) with n draws, without allocating."""
        rng.standard_normal(out=out)
        out *= self.std
        return out


#: Decimal year at which the World Magnetic Model is evaluated: fixed, not today's date, so that readings
#: repeat on any day (PX4's geomagnetic tables are likewise generated for one date). In WMM2025's life span.
WMM_EPOCH_YEAR = 2026.0
#: the coefficient file of pygeomag used (named, so a newer default model in the package changes nothing here)
WMM_COEFFICIENTS_FILE = "wmm/WMM_2025.COF"
WMM_VALID_YEARS = (2025.0, 2030.0)  # WMM2025's life span
WMM_ALT_RANGE_M = (-1_000.0, 850_000.0)  # WMM's altitude range (−1 km … 850 km above the ellipsoid)
NT_PER_GAUSS = 1e5


@functools.cache
def _wmm() -> GeoMag:
    return GeoMag(coefficients_file=WMM_COEFFICIENTS_FILE)


def earth_field_ned_gauss(lat_deg: float, lon_deg: float, alt_m: float,
                          decimal_year: float = WMM_EPOCH_YEAR) -> tuple[float, float, float]:
    """Earth's main field from the World Magnetic Model 2025, (north, east, down) in gauss.

    lat_deg, lon_deg: geodetic WGS-84 degrees (latitude in [−90, 90]; any finite longitude, east positive);
    alt_m: metres above the WGS-84 ellipsoid (pygeomag takes km; converted here), in [−1 km, 850 km];
    decimal_year: in WMM2025's life span [2025.0, 2030.0], default ``WMM_EPOCH_YEAR`` (fixed, not today).
    Declination is atan2(east, north), inclination atan2(down, horizontal). Raises ValueError on bad input.
    """
    args = (("lat_deg", lat_deg), ("lon_deg", lon_deg), ("alt_m", alt_m), ("decimal_year", decimal_year))
    for name, v in args:
        if not math.isfinite(v):
            raise ValueError(f"earth_field_ned_gauss: {name} must be finite, got {v}")
    if not -90.0 <= lat_deg <= 90.0:
        raise ValueError(f"earth_field_ned_gauss: latitude must be within [-90, 90] degrees, got {lat_deg}")
    if not WMM_ALT_RANGE_M[0] <= alt_m <= WMM_ALT_RANGE_M[1]:
        raise ValueError(f"earth_field_ned_gauss: altitude must be within [{WMM_ALT_RANGE_M[0]:g}, "
                         f"{WMM_ALT_RANGE_M[1]:g}] m for the WMM, got {alt_m}")
    if not WMM_VALID_YEARS[0] <= decimal_year <= WMM_VALID_YEARS[1]:
        raise ValueError(f"earth_field_ned_gauss: decimal_year must be within WMM2025's life span "
                         f"[{WMM_VALID_YEARS[0]}, {WMM_VALID_YEARS[1]}], got {decimal_year}")
    r = _wmm().calculate(glat=float(lat_deg), glon=float(lon_deg), alt=float(alt_m) / 1000.0,
                         time=float(decimal_year))
    return (r.x / NT_PER_GAUSS, r.y / NT_PER_GAUSS, r.z / NT_PER_GAUSS)


#: Earth's field at the default home (``link.frames.DEFAULT_HOME``: 37.2939 N, 126.9754 E, 60 m, Suwon), NED
#: gauss, WMM2025 at ``WMM_EPOCH_YEAR``: ≈ (0.2955, −0.0463, 0.4163), declination −8.91°, inclination 54.30°,
#: total 0.5126 G. A ``SensorSuite`` computes its own field from its ``home``; this is the default of
#: :func:`field_frd`.
HOME_FIELD_NED_GAUSS: tuple[float, float, float] = earth_field_ned_gauss(*DEFAULT_HOME)

ISA_P0_PA = 101325.0  # Pa, sea-level pressure
ISA_T0_K = 288.15  # K, sea-level temperature
ISA_LAPSE_K_M = 0.0065  # K/m, troposphere lapse rate
ISA_EXP = 5.25588  # g·M/(R·L)
G0 = 9.80665  # m/s², standard gravity (specific force of the IMU)


# ----------------------------------------------------------------------------------------- truth

def body_rates_flu(x: np.ndarray) -> np.ndarray:
    """Body angular rates (p, q, r) in FLU, rad/s, shape (3,), from the ZYX Euler angles and rates of x
    (12,)."""
    phi, th = float(x[3]), float(x[4])
    dphi, dth, dpsi = float(x[9]), float(x[10]), float(x[11])
    sf, cf, st, ct = math.sin(phi), math.cos(phi), math.sin(th), math.cos(th)
    return np.array([dphi - dpsi * st, dth * cf + dpsi * ct * sf, -dth * sf + dpsi * ct * cf])


def world_to_body_flu(x: np.ndarray, v_enu: np.ndarray) -> np.ndarray:
    """A world ENU vector (3,) seen in body FLU at the attitude of x (12,)."""
    return rotation_zyx(float(x[3]), float(x[4]), float(x[5])).T @ np.asarray(v_enu, dtype=float)


def specific_force_frd(x: np.ndarray, accel_enu_m_s2: np.ndarray, g_m_s2: float = G0) -> np.ndarray:
    """What an accelerometer measures, body FRD m/s², shape (3,): f = a − g. At rest z = −g."""
    f_enu = np.asarray(accel_enu_m_s2, dtype=float) + np.array([0.0, 0.0, g_m_s2])
    return flu_to_frd(world_to_body_flu(x, f_enu))


def field_frd(x: np.ndarray,
              field_ned_gauss: tuple[float, float, float] = HOME_FIELD_NED_GAUSS) -> np.ndarray:
    """The magnetic field in body FRD, gauss, shape (3,)."""
    return flu_to_frd(world_to_body_flu(x, ned_to_enu(np.asarray(field_ned_gauss))))


def isa_pressure_hpa(alt_amsl_m: float) -> float:
    """ISA static pressure at an altitude above mean sea level (troposphere), hPa."""
    return ISA_P0_PA * (1.0 - ISA_LAPSE_K_M * alt_amsl_m / ISA_T0_K) ** ISA_EXP / 100.0


def isa_temperature_c(alt_amsl_m: float) -> float:
    """ISA temperature at an altitude above mean sea level, °C."""
    return ISA_T0_K - ISA_LAPSE_K_M * alt_amsl_m - 273.15


def isa_altitude_m(pressure_hpa: float) -> float:
    """Pressure altitude (ISA) of a static pressure, m; inverse of :func:`isa_pressure_hpa`."""
    return ISA_T0_K / ISA_LAPSE_K_M * (1.0 - (pressure_hpa * 100.0 / ISA_P0_PA) ** (1.0 / ISA_EXP))


# ----------------------------------------------------------------------------------------- models

@dataclass(frozen=True, kw_only=True)
class SensorSpec:
    """Noise figures (standard deviations) of the sensor suite; see the module docstring."""

    accel_noise_m_s2: float = 0.05
    gyro_noise_rad_s: float = 0.004
    accel_bias_m_s2: float = 0.02
    gyro_bias_rad_s: float = 0.002
    bias_tau_s: float = 300.0
    mag_noise_gauss: float = 0.003
    baro_noise_hpa: float = 0.012
    temp_noise_c: float = 0.05
    gps_h_m: float = 0.3
    gps_v_m: float = 0.45
    gps_vel_m_s: float = 0.05
    gps_eph_cm: int = 30
    gps_epv_cm: int = 45
    gps_satellites: int = 10

    def __post_init__(self) -> None:
        for name, v in vars(self).items():
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"sensor figure {name} must be finite and >= 0, got {v}")
        if self.bias_tau_s <= 0.0:
            raise ValueError(f"bias_tau_s must be > 0, got {self.bias_tau_s}")


NO_NOISE = SensorSpec(accel_noise_m_s2=0.0, gyro_noise_rad_s=0.0, accel_bias_m_s2=0.0, gyro_bias_rad_s=0.0,
                      mag_noise_gauss=0.0, baro_noise_hpa=0.0, temp_noise_c=0.0, gps_h_m=0.0, gps_v_m=0.0,
                      gps_vel_m_s=0.0)


@dataclass(frozen=True)
class ImuReading:
    """accel: specific force, body FRD m/s² (3,); gyro: body FRD rad/s (3,); mag: body FRD gauss (3,);
    pressure_hpa: static pressure; pressure_alt_m: ISA altitude of it; temperature_c."""

    accel_frd_m_s2: np.ndarray
    gyro_frd_rad_s: np.ndarray
    mag_frd_gauss: np.ndarray
    pressure_hpa: float
    pressure_alt_m: float
    temperature_c: float


@dataclass(frozen=True)
class GpsReading:
    """lat_deg, lon_deg, alt_m (AMSL = ellipsoid here), vel_ned_m_s (3,), eph_cm, epv_cm, satellites."""

    lat_deg: float
    lon_deg: float
    alt_m: float
    vel_ned_m_s: np.ndarray
    eph_cm: int
    epv_cm: int
    satellites: int


class SensorSuite:
    """IMU + magnetometer + barometer (``imu``, every HIL_SENSOR) and GPS (``gps``), with drifting biases.

    Args:
        rng: the suite's generator (one draw order: accel, gyro, mag, baro, temperature per ``imu``; then
            the two bias updates; position, velocity per ``gps``).
        home: (lat deg, lon deg, alt m) of the local ENU origin.
        spec: noise figures.
        field_ned_gauss: Earth's field, NED gauss; None (default): the WMM2025 field at ``home`` and
            ``WMM_EPOCH_YEAR`` (:func:`earth_field_ned_gauss`). Given: used as is (tests).
    """

    def __init__(self, *, rng: np.random.Generator, home: tuple[float, float, float],
                 spec: SensorSpec | None = None,
                 field_ned_gauss: tuple[float, float, float] | None = None) -> None:
        self.rng = rng
        self.home = home
        self.spec = spec or SensorSpec()
        if field_ned_gauss is None:
            field_ned_gauss = earth_field_ned_gauss(float(home[0]), float(home[1]), float(home[2]))
        fn, fe, fd = (float(v) for v in field_ned_gauss)
        self.field_ned_gauss: tuple[float, float, float] = (fn, fe, fd)
        s = self.spec
        self.accel_bias_frd = rng.standard_normal(3) * s.accel_bias_m_s2  # stationary start
        self.gyro_bias_frd = rng.standard_normal(3) * s.gyro_bias_rad_s

    def _drift(self, dt_s: float) -> None:
        """First-order Gauss–Markov step of both biases over dt_s (bounded, slowly wandering)."""
        s = self.spec
        a = math.exp(-dt_s / s.bias_tau_s)
        c = math.sqrt(1.0 - a * a)
        self.accel_bias_frd = a * self.accel_bias_frd + c * s.accel_bias_m_s2 * self.rng.standard_normal(3)
        self.gyro_bias_frd = a * self.gyro_bias_frd + c * s.gyro_bias_rad_s * self.rng.standard_normal(3)

    def imu(self, x: np.ndarray, accel_enu_m_s2: np.ndarray, dt_s: float) -> ImuReading:
        """One IMU/mag/baro sample for the true state x (12,) and its acceleration (ENU m/s², (3,)).

        dt_s (s) is the time since the previous sample, for the bias drift.
        """
        s, r = self.spec, self.rng
        # the same numbers as specific_force_frd, flu_to_frd(body_rates_flu) and field_frd, with one rotation
        # matrix and scalar arithmetic (250 Hz: the bridge's hot path)
        phi, th, psi = float(x[3]), float(x[4]), float(x[5])
        sf, cf, st, ct = math.sin(phi), math.cos(phi), math.sin(th), math.cos(th)
        sp, cp = math.sin(psi), math.cos(psi)
        r00, r10, r20 = cp * ct, sp * ct, -st  # columns of R = Rz·Ry·Rx (body FLU -> ENU)
        r01, r11, r21 = cp * st * sf - sp * cf, sp * st * sf + cp * cf, ct * sf
        r02, r12, r22 = cp * st * cf + sp * sf, sp * st * cf - cp * sf, ct * cf
        ax, ay, az = float(accel_enu_m_s2[0]), float(accel_enu_m_s2[1]), float(accel_enu_m_s2[2]) + G0
        fn, fe, fd = self.field_ned_gauss
        fu = -fd
        dphi, dth, dpsi = float(x[9]), float(x[10]), float(x[11])
        acc = np.array((r00 * ax + r10 * ay + r20 * az, -(r01 * ax + r11 * ay + r21 * az),
                        -(r02 * ax + r12 * ay + r22 * az)))
        acc += self.accel_bias_frd
        acc += r.standard_normal(3) * s.accel_noise_m_s2
        gyro = np.array((dphi - dpsi * st, -(dth * cf + dpsi * ct * sf), -(-dth * sf + dpsi * ct * cf)))
        gyro += self.gyro_bias_frd
        gyro += r.standard_normal(3) * s.gyro_noise_rad_s
        mag = np.array((r00 * fe + r10 * fn + r20 * fu, -(r01 * fe + r11 * fn + r21 * fu),
                        -(r02 * fe + r12 * fn + r22 * fu)))
        mag += r.standard_normal(3) * s.mag_noise_gauss
        alt = self.home[2] + float(x[2])
        p_hpa = isa_pressure_hpa(alt) + float(r.standard_normal()) * s.baro_noise_hpa
        t_c = isa_temperature_c(alt) + float(r.standard_normal()) * s.temp_noise_c
        self._drift(dt_s)
        return ImuReading(acc, gyro, mag, p_hpa, isa_altitude_m(p_hpa), t_c)

    def gps(self, x: np.ndarray) -> GpsReading:
        """One GPS fix for the true state x (12,)."""
        s, r = self.spec, self.rng
        d = r.standard_normal(3) * np.array([s.gps_h_m, s.gps_h_m, s.gps_v_m])
        lat, lon, alt = enu_to_geodetic_near(np.asarray(x[:3], dtype=float) + d, self.home)
        v = enu_to_ned(np.asarray(x[6:9], dtype=float)) + r.standard_normal(3) * s.gps_vel_m_s
        return GpsReading(lat, lon, alt, v, s.gps_eph_cm, s.gps_epv_cm, s.gps_satellites)
