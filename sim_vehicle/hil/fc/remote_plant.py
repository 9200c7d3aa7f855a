"""The remote side of the vehicle's seam: a simulator's HIL messages in, the state the autopilot flies on out.

``RemotePlant`` has the plant interface ``sim_vehicle.vehicle.core.Vehicle`` uses (``t_s``, ``h_s``, ``measure()``,
``step(w_sq)``, ``w_sq``, ``x``), so the one autopilot implementation flies it exactly as it flies the
in-memory ``PlantSim``. Instead of integrating physics it

* takes the simulator's ground truth, HIL_STATE_QUATERNION (attitude FRD-in-NED quaternion, FRD body rates,
  lat/lon/alt, NED velocity cm/s), converted to our 12-state (ENU, ZYX Euler angles and their rates) and
  carried forward to the time of the HIL_SENSOR being answered (position += velocity·dt, angles += rates·dt;
  PX4 asks for it every 5 ms, the sensors come every 4 ms);
* otherwise (no truth for ``TRUTH_STALE_S``, or ``source="estimator"``) runs ``sim_vehicle.autopilot.estimator``
  on HIL_SENSOR and HIL_GPS;
* refuses a ground truth that is not where the vehicle's own sensors are: its altitude more than
  ``TRUTH_BARO_MAX_M`` from the barometer's ISA altitude (checked on every truth, from the first one on, before
  it is used or sets home), or its position more than ``TRUTH_GPS_MAX_M`` from a 3D GPS fix. jMAVSim fills
  HIL_STATE_QUATERNION.alt with its NED z (mm: −height, no origin) instead of the altitude AMSL. Then
  ``truth_rejected`` says why, source "auto" flies the estimator from then on (home from the first GPS fix),
  and a home already taken from that truth is taken again from the next GPS fix;
* records the squared rotor speeds the autopilot commands (``command``), which the HIL client turns into
  HIL_ACTUATOR_CONTROLS.

It knows nothing of the wind (``simulates_wind`` False, ``wind_m_s`` None). Pure: messages in, numbers out.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from link.dialect import MAVLinkMessage
from link.frames import LocalFrame, euler_ned_to_enu
from sim_vehicle.autopilot.estimator import Estimator, EstimatorConfig, declination_rad
from sim_vehicle.physics.sensors import isa_altitude_m

NOMINAL_H_S = 0.004  # s: PX4's HIL_SENSOR period (IMU_INTEG_RATE 250 Hz)
MAX_H_S = 0.02  # s: a longer gap between two HIL_SENSOR (a pause, a reconnect) is not one control period
TRUTH_STALE_S = 0.1  # s of simulation time: older ground truth is not used (source "auto" falls back)
SOURCES = ("auto", "truth", "estimator")
REHOME_M = 1000.0  # a first fix this far from the configured home (another simulator's world) becomes home
TRUTH_GPS_MAX_M = 20.0  # m: a ground truth this far from a 3D GPS fix is not the vehicle's (GPS errors are ~1 m)
TRUTH_BARO_MAX_M = 50.0  # m: ... nor one this far in altitude from the barometer's ISA altitude (~0.1 m noise)


def euler_from_quaternion(w: float, x: float, y: float, z: float) -> tuple[float, float, float]:
    """ZYX (roll, pitch, yaw) of a unit quaternion (w, x, y, z); inverse of ``link.frames.quaternion_from_euler``."""
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, pitch, yaw


def euler_rates_from_body_flu(phi: float, theta: float, p: float, q: float, r: float) -> tuple[float, float, float]:
    """ZYX Euler-angle rates from body FLU rates (p, q, r); inverse of ``sensors.body_rates_flu``."""
    sf, cf = math.sin(phi), math.cos(phi)
    ct = math.cos(theta)
    ct = ct if abs(ct) > 1e-6 else math.copysign(1e-6, ct)
    tt = math.sin(theta) / ct
    return p + (q * sf + r * cf) * tt, q * cf - r * sf, (q * sf + r * cf) / ct


def state_from_hil_state(msg: MAVLinkMessage, frame: LocalFrame) -> np.ndarray:
    """HIL_STATE_QUATERNION → our 12-state [x y z φ θ ψ ẋ ẏ ż φ̇ θ̇ ψ̇] (ENU, FLU ZYX angles), shape (12,)."""
    q = msg.attitude_quaternion
    r_n, p_n, y_n = euler_from_quaternion(float(q[0]), float(q[1]), float(q[2]), float(q[3]))
    phi, theta, psi = euler_ned_to_enu(r_n, p_n, y_n)
    # body FRD rates → FLU: (p, −q, −r)
    dphi, dth, dpsi = euler_rates_from_body_flu(phi, theta, float(msg.rollspeed), -float(msg.pitchspeed),
                                               -float(msg.yawspeed))
    e, n, u = frame.to_enu(msg.lat * 1e-7, msg.lon * 1e-7, msg.alt * 1e-3)
    return np.array([e, n, u, phi, theta, psi, msg.vy * 0.01, msg.vx * 0.01, -msg.vz * 0.01, dphi, dth, dpsi])


@dataclass
class RemoteStats:
    sensors: int = 0
    gps: int = 0
    states: int = 0
    truth_steps: int = 0  # control steps flown on ground truth
    estimator_steps: int = 0  # control steps flown on the estimator


class RemotePlant:
    """The latest state of a remote simulator, as the autopilot's plant (see the module docstring).

    Args:
        home: (lat deg, lon deg, alt m AMSL) of the local ENU origin.
        source: "auto" (truth when the simulator sends it, else the estimator), "truth", "estimator".
        omega_max_rad_s: rotor limit (commands are clipped to [0, ω_max²]).
        estimator: settings of the fallback estimator.
    """

    simulates_wind = False
    wind_m_s = None

    def __init__(self, *, home: tuple[float, float, float], source: str = "auto", omega_max_rad_s: float,
                 estimator: EstimatorConfig | None = None) -> None:
        if source not in SOURCES:
            raise ValueError(f"state source must be one of {SOURCES}, got {source!r}")
        self.source = source
        self.frame = LocalFrame(home)
        self.w_sq_max = omega_max_rad_s**2
        self._own_estimator_config = estimator is None  # then its declination follows home
        self.est = Estimator(estimator or EstimatorConfig(declination_rad=declination_rad(home)))
        self.t_s = 0.0
        self.h_s = NOMINAL_H_S
        self.time_usec: int | None = None  # of the last HIL_SENSOR
        self.x = np.full(12, np.nan)  # the state at t_s (NaN until the first state: arming is refused)
        self.w_sq = np.zeros(4)
        self.command = np.zeros(4)
        self._truth: np.ndarray | None = None
        self._truth_t_s = -math.inf
        self._homed = False
        self._home_from_truth = False
        self._configured_home: tuple[float, float, float] = (float(home[0]), float(home[1]), float(home[2]))
        self._truth_lla: tuple[float, float, float] | None = None
        self._baro_amsl_m: float | None = None  # ISA altitude of the last HIL_SENSOR's abs_pressure
        self.truth_rejected: str | None = None  # why the simulator's ground truth is not flown on (see above)
        self.rehomed: tuple[float, float, float] | None = None  # set when a first fix moved home
        self.stats = RemoteStats()
        self.using = "none"  # what the last step flew on: "truth" | "estimator" | "none"

    # ------------------------------------------------------------------ messages in
    def _first_fix(self, lat: float, lon: float, alt: float) -> None:
        self._homed = True
        e, n, u = LocalFrame(self._configured_home).to_enu(lat, lon, alt)
        if math.sqrt(e * e + n * n + u * u) > REHOME_M:
            self._set_home((lat, lon, alt))
        elif self.rehomed is not None:  # taken again (from the GPS): back to the configured home
            self._set_home(self._configured_home)

    def _set_home(self, home: tuple[float, float, float]) -> None:
        self.rehomed = home
        self.frame = LocalFrame(home)
        if self._own_estimator_config:
            self.est.c = dataclasses.replace(self.est.c, declination_rad=declination_rad(home))

    def _check_truth_gps(self, lat: float, lon: float, alt: float) -> None:
        """A 3D GPS fix against the latest fresh ground truth (module docstring)."""
        if self.truth_rejected is not None or self._truth_lla is None or not self._truth_fresh():
            return
        ge, gn, gu = self.frame.to_enu(lat, lon, alt)
        te, tn, tu = self.frame.to_enu(*self._truth_lla)
        off = math.sqrt((ge - te) ** 2 + (gn - tn) ** 2 + (gu - tu) ** 2)
        if off > TRUTH_GPS_MAX_M:
            self._reject_truth(f"the simulator's ground truth (HIL_STATE_QUATERNION alt {self._truth_lla[2]:.1f} m) "
                               f"is {off:.1f} m from its GPS fix (alt {alt:.1f} m)")
            if self._home_from_truth:
                self._home_from_truth = False
                self._first_fix(lat, lon, alt)

    def _reject_truth(self, why: str) -> None:
        self.truth_rejected = why
        if self.source == "auto":
            self._truth = None
            self.x = np.full(12, np.nan)  # unknown until the estimator is ready (arming is refused)
            self.using = "none"

    def on_state(self, msg: MAVLinkMessage) -> None:
        """HIL_STATE_QUATERNION (ground truth)."""
        self.stats.states += 1
        alt = msg.alt * 1e-3
        if self.truth_rejected is None and self._baro_amsl_m is not None \
                and abs(alt - self._baro_amsl_m) > TRUTH_BARO_MAX_M:
            self._reject_truth(f"the simulator's ground truth (HIL_STATE_QUATERNION alt {alt:.1f} m) is "
                               f"{abs(alt - self._baro_amsl_m):.1f} m from its barometer's ISA altitude "
                               f"({self._baro_amsl_m:.1f} m)")
        if self.truth_rejected is not None and self.source == "auto":
            return
        if not self._homed:
            self._first_fix(msg.lat * 1e-7, msg.lon * 1e-7, msg.alt * 1e-3)
            self._home_from_truth = True
        self._truth_lla = (msg.lat * 1e-7, msg.lon * 1e-7, msg.alt * 1e-3)
        self._truth = state_from_hil_state(msg, self.frame)
        self._truth_t_s = int(msg.time_usec) * 1e-6

    def on_gps(self, msg: MAVLinkMessage) -> None:
        """HIL_GPS (its time_usec is UTC: the fix is taken as of the current sensor time)."""
        if int(msg.fix_type) < 3:
            return
        lat, lon, alt = msg.lat * 1e-7, msg.lon * 1e-7, msg.alt * 1e-3
        if not self._homed:
            self._first_fix(lat, lon, alt)
        self.stats.gps += 1
        self._check_truth_gps(lat, lon, alt)
        if not self._estimating():
            return
        e, n, u = self.frame.to_enu(lat, lon, alt)
        self.est.gps((e, n, u), (msg.ve * 0.01, msg.vn * 0.01, -msg.vd * 0.01), msg.eph * 0.01, msg.epv * 0.01)

    def on_sensor(self, msg: MAVLinkMessage) -> None:
        """HIL_SENSOR: advances the clock (``t_s`` = its time_usec) and feeds the estimator."""
        t = int(msg.time_usec)
        dt = NOMINAL_H_S if self.time_usec is None else (t - self.time_usec) * 1e-6
        self.h_s = dt if 0.0 < dt <= MAX_H_S else NOMINAL_H_S
        self.time_usec = t
        self.t_s = t * 1e-6
        self.stats.sensors += 1
        fu = int(msg.fields_updated)
        if fu & 0x200:
            self._baro_amsl_m = isa_altitude_m(float(msg.abs_pressure))
        if not self._estimating():
            return
        baro = (self._baro_amsl_m - self.frame.origin[2]) if fu & 0x200 and self._baro_amsl_m is not None else None
        self.est.imu(self.h_s, (msg.xgyro, msg.ygyro, msg.zgyro), (msg.xacc, msg.yacc, msg.zacc),
                     (msg.xmag, msg.ymag, msg.zmag) if fu & 0x1C0 == 0x1C0 else None, baro)

    def _truth_fresh(self) -> bool:
        return self._truth is not None and self.t_s - self._truth_t_s <= TRUTH_STALE_S

    def _estimating(self) -> bool:
        """The estimator runs when it is the source, or (auto) when the truth has gone stale."""
        return self.source == "estimator" or (self.source == "auto" and not self._truth_fresh())

    def update(self) -> None:
        """Fix the state the next control step flies on (call after the HIL_SENSOR and what came with it)."""
        fresh = self._truth_fresh()
        if self.source == "truth" or (self.source == "auto" and fresh):
            if self._truth is None:
                return
            x = self._truth.copy()
            dt = self.t_s - self._truth_t_s
            if dt > 0.0:  # carry the truth forward to the sensor time
                x[0:3] += x[6:9] * dt
                x[3:6] += x[9:12] * dt
                x[5] = math.remainder(x[5], 2.0 * math.pi)
            self.x = x
            self.using = "truth"
            self.stats.truth_steps += 1
        elif self.using == "truth" and self.source == "auto":  # the truth stopped: the estimator takes over
            self.est.reset_to(self.x)
            self.using = "estimator"
        elif self.est.ready:
            self.x = self.est.state_enu()
            self.using = "estimator"
            self.stats.estimator_steps += 1

    # ------------------------------------------------------------------ the plant interface
    def measure(self) -> np.ndarray:
        return self.x.copy()

    def step(self, w_sq_cmd: np.ndarray) -> None:
        """Record the command for this period (sent as HIL_ACTUATOR_CONTROLS); time moves with HIL_SENSOR."""
        np.clip(np.asarray(w_sq_cmd, dtype=float), 0.0, self.w_sq_max, out=self.command)
        self.w_sq = self.command
