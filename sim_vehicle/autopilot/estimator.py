"""A small state estimator for the autopilot when the simulator sends no ground truth. Pure, no I/O.

Two filters, run on every HIL_SENSOR (IMU, magnetometer, barometer) and every HIL_GPS:

* **attitude**: a Mahony complementary filter on the unit quaternion (body FRD → NED). The gyro is
  integrated; the accelerometer's specific-force direction pulls roll and pitch toward "down" (only when
  |f| is within ``accel_gate_m_s2`` of g: a thrusting quadrotor's accelerometer sees gravity only on
  average: during sustained accelerations roll and pitch are pulled toward the thrust axis, a known limit
  of this filter), the magnetometer's horizontal heading pulls yaw toward the configured declination; an
  integral term learns the gyro bias.
* **position and velocity**: one Kalman filter per ENU axis, state (p, v) — (p, v, accelerometer bias) on
  the vertical axis — driven by the accelerometer rotated into the world (+ g), corrected by GPS position (σ
  from the fix's eph/epv) and velocity, and on the vertical axis by the barometer's ISA altitude.

``state_enu()`` returns our 12-state (ENU position, ZYX Euler angles of FLU in ENU, velocity, Euler-angle
rates). Units: s, m, m/s, m/s², rad, rad/s, gauss. Everything is plain floats (no numpy) to stay cheap at
250 Hz.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from link.frames import DEFAULT_HOME, euler_enu_to_ned, euler_ned_to_enu, quaternion_from_euler

G0 = 9.80665
BIAS_SIGMA0 = 0.05  # m/s², initial σ of the vertical accelerometer-bias estimate


def declination_rad(home: tuple[float, float, float]) -> float:
    """Magnetic declination at home (lat deg, lon deg, alt m), rad east of north, from the World Magnetic
    Model the bridge's magnetometer uses (PX4's EKF2 looks it up the same way, EKF2_DECL_TYPE)."""
    from sim_vehicle.physics.sensors import earth_field_ned_gauss

    n, e, _d = earth_field_ned_gauss(*home)
    return math.atan2(e, n)


#: declination at link.frames.DEFAULT_HOME
DEFAULT_DECLINATION_RAD = declination_rad(DEFAULT_HOME)


@dataclass(frozen=True, kw_only=True)
class EstimatorConfig:
    """Gains and noise figures (chosen; see the module docstring)."""

    kp_att: float = 1.0  # rad/s per unit of direction error: accelerometer pull on roll/pitch
    ki_att: float = 0.02  # 1/s²: gyro-bias learning
    k_mag: float = 0.5  # 1/s: magnetometer pull on yaw
    accel_gate_m_s2: float = 1.5  # accelerometer used for tilt only when ||f| − g| below this
    declination_rad: float = DEFAULT_DECLINATION_RAD
    accel_sigma_m_s2: float = 0.35  # process noise on the acceleration input (noise + attitude error · g)
    accel_bias_sigma_m_s2: float = 0.02  # the accelerometer bias (σ, time constant: the sensor model's figures)
    accel_bias_tau_s: float = 300.0
    gps_vel_sigma_m_s: float = 0.1
    baro_sigma_m: float = 0.15
    min_gps_sigma_m: float = 0.05


Quat = tuple[float, float, float, float]


def _qmul(a: Quat, b: Quat) -> Quat:
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw)


def _rot(q: tuple[float, float, float, float]) -> tuple[tuple[float, float, float], ...]:
    """Rotation matrix (rows) of a unit quaternion: body → world."""
    w, x, y, z = q
    return ((1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)),
            (2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)),
            (2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)))


class _Axis:
    """Kalman filter on one axis: state (p, v), input a; covariance (p00, p01, p11)."""

    __slots__ = ("p", "v", "p00", "p01", "p11")

    def __init__(self) -> None:
        self.p = self.v = 0.0
        self.p00, self.p01, self.p11 = 1.0, 0.0, 1.0

    def reset(self, p: float, v: float, sp: float = 0.05, sv: float = 0.05) -> None:
        self.p, self.v = p, v
        self.p00, self.p01, self.p11 = sp * sp, 0.0, sv * sv

    def predict(self, a: float, dt: float, q_v: float) -> None:
        self.p += (self.v + 0.5 * a * dt) * dt
        self.v += a * dt
        p01, p11 = self.p01, self.p11
        self.p00 += dt * (2.0 * p01 + dt * p11) + 0.25 * q_v * dt * dt
        self.p01 = p01 + dt * p11 + 0.5 * q_v * dt
        self.p11 = p11 + q_v

    def update_p(self, z: float, r: float) -> None:
        s = self.p00 + r
        k0, k1 = self.p00 / s, self.p01 / s
        y = z - self.p
        self.p += k0 * y
        self.v += k1 * y
        p00, p01 = self.p00, self.p01
        self.p00 = p00 - k0 * p00
        self.p01 = p01 - k0 * p01
        self.p11 -= k1 * p01

    def update_v(self, z: float, r: float) -> None:
        s = self.p11 + r
        k0, k1 = self.p01 / s, self.p11 / s
        y = z - self.v
        self.p += k0 * y
        self.v += k1 * y
        p01, p11 = self.p01, self.p11
        self.p00 -= k0 * p01
        self.p01 = p01 - k0 * p11
        self.p11 = p11 - k1 * p11


class _AxisWithBias:
    """Kalman filter on the vertical axis: state (p, v, b) — position, velocity and the accelerometer's bias
    along it — with input a (the true acceleration is a − b); symmetric covariance (6 entries).

    With (p, v) only, the accelerometer's bias (the sensor model's drifts, σ 0.02 m/s²) left a steady vertical
    velocity offset: 4.5 cm/s and a 2 cm height error in a hover (seed 0); with the bias state < 0.4 cm/s.
    The horizontal axes keep (p, v): there the accelerometer's error is mostly the attitude filter's tilt error
    times g, which changes with every manoeuvre, and a bias state per horizontal axis made the hover worse
    (rms 0.146–0.191 m against 0.112–0.137 m, seeds 0–3)."""

    __slots__ = ("p", "v", "b", "p00", "p01", "p02", "p11", "p12", "p22")

    def __init__(self) -> None:
        self.p = self.v = self.b = 0.0
        self.p00, self.p01, self.p02, self.p11, self.p12, self.p22 = 1.0, 0.0, 0.0, 1.0, 0.0, BIAS_SIGMA0**2

    def reset(self, p: float, v: float, sp: float = 0.05, sv: float = 0.05) -> None:
        self.p, self.v = p, v
        self.p00, self.p01, self.p02, self.p11, self.p12 = sp * sp, 0.0, 0.0, sv * sv, 0.0

    def predict(self, a: float, dt: float, q_v: float, q_b: float = 0.0) -> None:
        u = a - self.b
        self.p += (self.v + 0.5 * u * dt) * dt
        self.v += u * dt
        h = 0.5 * dt * dt
        p00, p01, p02, p11, p12, p22 = self.p00, self.p01, self.p02, self.p11, self.p12, self.p22
        r02 = p02 + dt * p12 - h * p22
        r12 = p12 - dt * p22
        r01 = p01 + dt * p11 - h * p12
        r11 = p11 - dt * p12
        self.p00 = (p00 + dt * p01 - h * p02) + dt * r01 - h * r02 + 0.25 * q_v * dt * dt
        self.p01 = r01 - dt * r02 + 0.5 * q_v * dt
        self.p02 = r02
        self.p11 = r11 - dt * r12 + q_v
        self.p12 = r12
        self.p22 = p22 + q_b

    def _update(self, y: float, c0: float, c1: float, c2: float, s: float) -> None:
        k0, k1, k2 = c0 / s, c1 / s, c2 / s
        self.p += k0 * y
        self.v += k1 * y
        self.b += k2 * y
        self.p00 -= k0 * c0
        self.p01 -= k0 * c1
        self.p02 -= k0 * c2
        self.p11 -= k1 * c1
        self.p12 -= k1 * c2
        self.p22 -= k2 * c2

    def update_p(self, z: float, r: float) -> None:
        self._update(z - self.p, self.p00, self.p01, self.p02, self.p00 + r)

    def update_v(self, z: float, r: float) -> None:
        self._update(z - self.v, self.p01, self.p11, self.p12, self.p11 + r)


class Estimator:
    """Attitude (Mahony) + per-axis position/velocity Kalman filters. ``ready`` once attitude and a GPS fix
    have initialised it."""

    def __init__(self, config: EstimatorConfig | None = None) -> None:
        self.c = config or EstimatorConfig()
        self.q = (1.0, 0.0, 0.0, 0.0)  # body FRD → NED
        self.bias = [0.0, 0.0, 0.0]  # gyro bias, FRD rad/s
        self.rate_frd = (0.0, 0.0, 0.0)  # bias-corrected body rates
        self.axes: tuple[_Axis, _Axis, _AxisWithBias] = (_Axis(), _Axis(), _AxisWithBias())  # E, N, U
        self.att_ready = False
        self.pos_ready = False

    @property
    def ready(self) -> bool:
        return self.att_ready and self.pos_ready

    # ------------------------------------------------------------------ initialisation
    def _init_attitude(self, acc: tuple[float, float, float], mag: tuple[float, float, float] | None) -> None:
        ax, ay, az = acc
        roll = math.atan2(-ay, -az)
        pitch = math.atan2(ax, math.hypot(ay, az))
        yaw = 0.0
        if mag is not None:
            q0 = quaternion_from_euler(roll, pitch, 0.0)
            r = _rot(q0)
            mn = [r[i][0] * mag[0] + r[i][1] * mag[1] + r[i][2] * mag[2] for i in range(3)]
            yaw = self.c.declination_rad - math.atan2(mn[1], mn[0])
        self.q = quaternion_from_euler(roll, pitch, math.remainder(yaw, 2 * math.pi))
        self.att_ready = True

    def _each_axis(self) -> tuple[_Axis | _AxisWithBias, ...]:
        return self.axes

    def reset_to(self, x_enu: np.ndarray) -> None:
        """Take over from a known 12-state (ENU): attitude, position and velocity; the gyro bias is kept."""
        r, p, y = euler_enu_to_ned(float(x_enu[3]), float(x_enu[4]), float(x_enu[5]))
        self.q = quaternion_from_euler(r, p, y)
        for i, ax in enumerate(self._each_axis()):
            ax.reset(float(x_enu[i]), float(x_enu[6 + i]))
        self.att_ready = self.pos_ready = True

    # ------------------------------------------------------------------ measurements
    def imu(self, dt: float, gyro_frd: tuple[float, float, float], acc_frd: tuple[float, float, float],
            mag_frd: tuple[float, float, float] | None, baro_up_m: float | None) -> None:
        """One IMU sample (rad/s, m/s² specific force, gauss, FRD) and the barometer's height above home (m)."""
        c = self.c
        gx, gy, gz = float(gyro_frd[0]), float(gyro_frd[1]), float(gyro_frd[2])
        ax, ay, az = float(acc_frd[0]), float(acc_frd[1]), float(acc_frd[2])
        mag = None if mag_frd is None else (float(mag_frd[0]), float(mag_frd[1]), float(mag_frd[2]))
        if not self.att_ready:
            self._init_attitude((ax, ay, az), mag)
        r = _rot(self.q)
        ex = ey = ez = 0.0
        an = math.sqrt(ax * ax + ay * ay + az * az)
        if an > 1e-6 and abs(an - G0) < c.accel_gate_m_s2:
            mx, my, mz = -ax / an, -ay / an, -az / an  # measured "down" in the body
            vx, vy, vz = r[2][0], r[2][1], r[2][2]  # predicted "down" (world z in the body)
            ex, ey, ez = my * vz - mz * vy, mz * vx - mx * vz, mx * vy - my * vx
            bx, by, bz = self.bias
            ki = c.ki_att * dt
            self.bias = [bx - ki * ex, by - ki * ey, bz - ki * ez]
            ex, ey, ez = c.kp_att * ex, c.kp_att * ey, c.kp_att * ez
        if mag is not None:
            mn0 = r[0][0] * mag[0] + r[0][1] * mag[1] + r[0][2] * mag[2]
            mn1 = r[1][0] * mag[0] + r[1][1] * mag[1] + r[1][2] * mag[2]
            if mn0 * mn0 + mn1 * mn1 > 1e-8:
                err = math.remainder(math.atan2(mn1, mn0) - c.declination_rad, 2 * math.pi)
                k = -c.k_mag * err  # rotate about world down by −err, expressed in the body
                ex += k * r[2][0]
                ey += k * r[2][1]
                ez += k * r[2][2]
        bx, by, bz = self.bias
        wx, wy, wz = gx - bx, gy - by, gz - bz
        self.rate_frd = (wx, wy, wz)
        dq = _qmul(self.q, (0.0, wx + ex, wy + ey, wz + ez))
        h = 0.5 * dt
        w, x, y, z = (self.q[i] + h * dq[i] for i in range(4))
        n = math.sqrt(w * w + x * x + y * y + z * z)
        self.q = (w / n, x / n, y / n, z / n)
        if not self.pos_ready:
            return
        # acceleration in NED = R f + g, then ENU
        r = _rot(self.q)
        an_ = r[0][0] * ax + r[0][1] * ay + r[0][2] * az
        ae_ = r[1][0] * ax + r[1][1] * ay + r[1][2] * az
        ad_ = r[2][0] * ax + r[2][1] * ay + r[2][2] * az + G0
        q_v = (c.accel_sigma_m_s2 * dt) ** 2
        e_, n_, u_ = self.axes
        e_.predict(ae_, dt, q_v)
        n_.predict(an_, dt, q_v)
        u_.predict(-ad_, dt, q_v, 2.0 * c.accel_bias_sigma_m_s2**2 / c.accel_bias_tau_s * dt)  # Gauss–Markov
        if baro_up_m is not None and math.isfinite(baro_up_m):
            u_.update_p(baro_up_m, c.baro_sigma_m**2)

    def gps(self, pos_enu_m: tuple[float, float, float], vel_enu_m_s: tuple[float, float, float],
            eph_m: float = 0.3, epv_m: float = 0.45) -> None:
        """One GPS fix: position ENU m around home, velocity ENU m/s; eph/epv its 1-σ accuracy, m."""
        c = self.c
        sh, sv = max(eph_m, c.min_gps_sigma_m), max(epv_m, c.min_gps_sigma_m)
        if not self.pos_ready:
            for i, ax in enumerate(self._each_axis()):
                ax.reset(float(pos_enu_m[i]), float(vel_enu_m_s[i]), sh if i < 2 else sv, 0.2)
            self.pos_ready = True
            return
        rv = c.gps_vel_sigma_m_s**2
        for i, ax in enumerate(self._each_axis()):
            ax.update_p(float(pos_enu_m[i]), (sh if i < 2 else sv) ** 2)
            ax.update_v(float(vel_enu_m_s[i]), rv)

    # ------------------------------------------------------------------ output
    def euler_ned(self) -> tuple[float, float, float]:
        w, x, y, z = self.q
        roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
        pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
        yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
        return roll, pitch, yaw

    def state_enu(self) -> np.ndarray:
        """The estimate as our 12-state (ENU; see the module docstring), shape (12,)."""
        phi, theta, psi = euler_ned_to_enu(*self.euler_ned())
        p, q, r = self.rate_frd[0], -self.rate_frd[1], -self.rate_frd[2]  # FRD → FLU
        sf, cf = math.sin(phi), math.cos(phi)
        ct = math.cos(theta)
        ct = ct if abs(ct) > 1e-6 else 1e-6
        tt = math.sin(theta) / ct
        e, n, u = self.axes
        return np.array([e.p, n.p, u.p, phi, theta, psi, e.v, n.v, u.v,
                         p + (q * sf + r * cf) * tt, q * cf - r * sf, (q * sf + r * cf) / ct])
