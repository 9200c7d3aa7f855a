"""Where the vehicle should be: a smooth set-point that the position loop tracks, per mode.

Targets (a takeoff altitude, a hold point, a waypoint, an offboard set-point) never go to the
controller as steps. A set-point generator moves toward the target with limited speed and
acceleration (a trapezoidal profile per axis group), and hands the controller its position, velocity
and acceleration: the sliding surfaces then see no jumps, which keeps the inputs off their limits.
All vectors are ENU metres; times are simulation seconds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass
class Limits:
    """Speed and acceleration limits of the set-point (PX4's MPC_* meanings)."""

    xy_speed_m_s: float = 2.0  # MPC_XY_CRUISE
    up_speed_m_s: float = 1.0  # MPC_Z_VEL_MAX_UP
    down_speed_m_s: float = 0.7  # MPC_Z_VEL_MAX_DN
    acc_m_s2: float = 1.5


def _approach(pos: np.ndarray, vel: np.ndarray, target: np.ndarray, v_max: float, a_max: float,
              dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One step of a trapezoidal approach of ``pos`` (with ``vel``) to ``target`` along the line between."""
    d = target - pos
    dist = float(np.linalg.norm(d))
    if dist < 1e-9 and float(np.linalg.norm(vel)) < 1e-9:
        return target.copy(), np.zeros_like(vel), np.zeros_like(vel)
    direction = d / dist if dist > 1e-12 else np.zeros_like(d)
    v_des = direction * min(v_max, math.sqrt(2.0 * a_max * dist))
    dv = v_des - vel
    ndv = float(np.linalg.norm(dv))
    step = a_max * dt
    if ndv > step:
        dv *= step / ndv
    acc = dv / dt
    vel_new = vel + dv
    pos_new = pos + 0.5 * (vel + vel_new) * dt
    # do not overshoot the target through integration error
    if float(np.dot(target - pos_new, direction)) < 0.0 and dist < v_max * dt + 1e-9:
        return target.copy(), np.zeros_like(vel), np.zeros_like(vel)
    return pos_new, vel_new, acc


class Setpoint:
    """A position set-point that moves toward a target; ENU m, m/s, m/s²."""

    def __init__(self, pos_enu_m: np.ndarray) -> None:
        self.pos = np.array(pos_enu_m, dtype=float)
        self.vel = np.zeros(3)
        self.acc = np.zeros(3)
        self.target = self.pos.copy()

    def reset(self, pos_enu_m: np.ndarray) -> None:
        """Jump to a position at rest (used when the vehicle is on the ground)."""
        self.pos = np.array(pos_enu_m, dtype=float)
        self.vel[:] = 0.0
        self.acc[:] = 0.0
        self.target = self.pos.copy()

    def step(self, dt: float, limits: Limits) -> None:
        """Advance: horizontal and vertical parts approach the target each with their own limits."""
        p_xy, v_xy, a_xy = _approach(self.pos[:2], self.vel[:2], self.target[:2], limits.xy_speed_m_s,
                                     limits.acc_m_s2, dt)
        vz_max = limits.up_speed_m_s if self.target[2] >= self.pos[2] else limits.down_speed_m_s
        p_z, v_z, a_z = _approach(self.pos[2:], self.vel[2:], self.target[2:], vz_max, limits.acc_m_s2, dt)
        self.pos = np.concatenate([p_xy, p_z])
        self.vel = np.concatenate([v_xy, v_z])
        self.acc = np.concatenate([a_xy, a_z])

    def arrived(self, tol_m: float = 0.01) -> bool:
        return bool(np.linalg.norm(self.target - self.pos) < tol_m and np.linalg.norm(self.vel) < 1e-3)
