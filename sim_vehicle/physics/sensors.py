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
GPS                slow error 0.3 m horizontal, 0.45 m vertical (per axis, σ), correlation time 30 s;
                   jitter 0.02 m / 0.03 m white; velocity = true + the slow error's rate + 0.05 m/s white;
                   eph 30 cm, epv 45 cm (the 1-σ accuracy it reports); 10 satellites; first 3-D fix
                   5 s after power-on (no fix before it)
=================  ==========================================================

**Time to first fix.** A receiver reports no fix for its first seconds (a hot start takes about 1 s, a cold
start about 26 s); 5 s is used. Without it, PX4's EKF2 set its global origin from the first fix, 0.8 s into the
boot, before its yaw had aligned on the magnetometer (2.7 s): a ``Preflight Fail: no heading reference`` at
every start, which a real airframe, whose attitude aligns long before its GPS fixes, does not show. Before
the fix ``gps`` returns ``fix_type`` 1 (no fix), unknown accuracy, no satellites and zero velocity, with the
position it is converging on (not zero: PX4's drift check differences every sample it is given, fix or none,
and a jump from 0° 0° to home held its "GPS Horizontal Pos Drift too high" for 20 s after the first fix).

**The GPS error is correlated, not white.** A real receiver's position error wanders slowly (tens of
centimetres over tens of seconds) with centimetre jitter on top; white 0.3 m noise at 10 Hz instead looks, to
PX4's on-ground drift check (its GNSS checks low-pass the position's rate of change over 10 s and refuse
global position above ``EKF2_REQ_HDRIFT`` 0.1 m/s), like a receiver moving at 0.03 m/s rms, which trips the
check every few minutes ("GPS Horizontal Pos Drift too high"). Each axis's slow error is a critically damped
second-order Gauss–Markov process (ë = −2ωė − ω²e + q·w, ω = 1/τ, stationary σ): it is smooth, so its rate
ė (σ·ω ≈ 0.01 m/s) is part of the reported velocity, and position and velocity tell one consistent story, as
a receiver's Doppler velocity and its position do. It starts from its stationary distribution and is
discretised exactly for the fix period (``gps(x, dt_s)``, 0.1 s at 10 Hz).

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
    gps_h_m: float = 0.3  # σ of the slow error, per horizontal axis
    gps_v_m: float = 0.45  # σ of the slow error, vertical
    gps_tau_s: float = 30.0  # its correlation time 1/ω
    gps_jitter_h_m: float = 0.02  # white, per fix
    gps_jitter_v_m: float = 0.03
    gps_vel_m_s: float = 0.05  # white on the velocity, per fix
    gps_eph_cm: int = 30
    gps_epv_cm: int = 45
    gps_satellites: int = 10
    gps_first_fix_s: float = 5.0  # time to first fix after power-on (s of simulation time)

    def __post_init__(self) -> None:
        for name, v in vars(self).items():
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"sensor figure {name} must be finite and >= 0, got {v}")
        for name in ("bias_tau_s", "gps_tau_s"):
            if getattr(self, name) <= 0.0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")


NO_NOISE = SensorSpec(accel_noise_m_s2=0.0, gyro_noise_rad_s=0.0, accel_bias_m_s2=0.0, gyro_bias_rad_s=0.0,
                      mag_noise_gauss=0.0, baro_noise_hpa=0.0, temp_noise_c=0.0, gps_h_m=0.0, gps_v_m=0.0,
                      gps_jitter_h_m=0.0, gps_jitter_v_m=0.0, gps_vel_m_s=0.0, gps_first_fix_s=0.0)

#: the fix period the bridge uses (HIL_GPS at 10 Hz): ``SensorSuite.gps``'s default ``dt_s``
GPS_PERIOD_S = 0.1


@functools.cache
def _gm2_discrete(tau_s: float, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact discretisation over dt_s of the unit-σ critically damped second-order Gauss–Markov process
    (state e, ė; ω = 1/τ): transition Φ (2, 2) and the Cholesky factor of the process noise covariance (2, 2),
    by Van Loan's method."""
    from scipy.linalg import expm

    w = 1.0 / tau_s
    a = np.array([[0.0, 1.0], [-w * w, -2.0 * w]])
    q2 = 4.0 * w**3  # q² for a stationary σ of 1: σ² = q²/(4ζω³), ζ = 1
    m = np.zeros((4, 4))
    m[:2, :2], m[:2, 2:], m[2:, 2:] = -a * dt_s, np.diag([0.0, q2]) * dt_s, a.T * dt_s
    e = expm(m)
    phi = e[2:, 2:].T
    qd = phi @ e[:2, 2:]
    qd = 0.5 * (qd + qd.T)
    return phi, np.linalg.cholesky(qd + 1e-300 * np.eye(2))


class GpsError:
    """The slow GPS error of three axes (E, N, U), each a critically damped second-order Gauss–Markov process
    with stationary σ ``sigma_m`` (3,) and correlation time ``tau_s`` (module docstring). ``step(dt_s)``
    advances it and returns (error m (3,), its rate m/s (3,)), ENU."""

    def __init__(self, sigma_m: np.ndarray, tau_s: float, rng: np.random.Generator) -> None:
        self.sigma = np.asarray(sigma_m, dtype=float)
        self.tau_s = tau_s
        self.rng = rng
        # stationary start: var e = σ², var ė = σ²ω², uncorrelated
        self.e = rng.standard_normal(3) * self.sigma
        self.de = rng.standard_normal(3) * self.sigma / tau_s

    def step(self, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
        phi, chol = _gm2_discrete(self.tau_s, dt_s)
        n = self.rng.standard_normal((2, 3))
        e = phi[0, 0] * self.e + phi[0, 1] * self.de + self.sigma * (chol[0, 0] * n[0])
        de = phi[1, 0] * self.e + phi[1, 1] * self.de + self.sigma * (chol[1, 0] * n[0] + chol[1, 1] * n[1])
        self.e, self.de = e, de
        return e, de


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
    """lat_deg, lon_deg, alt_m (AMSL = ellipsoid here), vel_ned_m_s (3,), eph_cm, epv_cm, satellites;
    fix_type: 3 (3-D fix) or 1 (no fix yet: accuracies 65535 = unknown, no satellites, zero velocity)."""

    lat_deg: float
    lon_deg: float
    alt_m: float
    vel_ned_m_s: np.ndarray
    eph_cm: int
    epv_cm: int
    satellites: int
    fix_type: int = 3


class SensorSuite:
    """IMU + magnetometer + barometer (``imu``, every HIL_SENSOR) and GPS (``gps``), with drifting biases.

    Args:
        rng: the suite's generator (one draw order: accel, gyro, mag, baro, temperature per ``imu``; then
            the two bias updates; per ``gps``: the slow error's start (first fix only), its step, the jitter, the
            velocity noise).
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
        self._gps_error: GpsError | None = None
        self._gps_on_s = 0.0  # s since power-on, as the fixes count it (time to first fix)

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

    @property
    def gps_error_enu_m(self) -> np.ndarray:
        """The GPS's slow position error now, ENU m (3,); zeros before the first fix."""
        return np.zeros(3) if self._gps_error is None else self._gps_error.e.copy()

    def gps(self, x: np.ndarray, dt_s: float = GPS_PERIOD_S) -> GpsReading:
        """One GPS fix for the true state x (12,), ``dt_s`` (s) after the previous one (the first call counts
        as ``dt_s`` after power-on): the slow error (with its rate in the velocity) plus white jitter; no fix
        before ``gps_first_fix_s`` (module docstring)."""
        s, r = self.spec, self.rng
        self._gps_on_s += dt_s
        if self._gps_error is None:  # drawn at the first call, so that the IMU's draws do not move
            self._gps_error = GpsError(np.array([s.gps_h_m, s.gps_h_m, s.gps_v_m]), s.gps_tau_s, r)
        e, de = self._gps_error.step(dt_s)
        d = e + r.standard_normal(3) * np.array([s.gps_jitter_h_m, s.gps_jitter_h_m, s.gps_jitter_v_m])
        lat, lon, alt = enu_to_geodetic_near(np.asarray(x[:3], dtype=float) + d, self.home)
        v = enu_to_ned(np.asarray(x[6:9], dtype=float) + de) + r.standard_normal(3) * s.gps_vel_m_s
        if self._gps_on_s < s.gps_first_fix_s - 1e-9:
            return GpsReading(lat, lon, alt, np.zeros(3), 65535, 65535, 0, fix_type=1)
        return GpsReading(lat, lon, alt, v, s.gps_eph_cm, s.gps_epv_cm, s.gps_satellites)
