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


def _approach(pos: list[float], vel: list[float], target: list[float], v_max: float, a_max: float,
              dt: float) -> tuple[list[float], list[float], list[float]]:
    """One step of a trapezoidal approach of ``pos`` (with ``vel``) to ``target`` along the line between.

    Vectors of 1 or 2 floats as lists (plain floats: this runs every control period, and numpy's per-call
    overhead on 2-vectors cost more than the arithmetic)."""
    d = [t - p for t, p in zip(target, pos, strict=True)]
    dist = math.sqrt(sum(x * x for x in d))
    zeros = [0.0] * len(d)
    if dist < 1e-9 and math.sqrt(sum(v * v for v in vel)) < 1e-9:
        return list(target), zeros, list(zeros)
    direction = [x / dist for x in d] if dist > 1e-12 else zeros
    speed = min(v_max, math.sqrt(2.0 * a_max * dist))
    dv = [u * speed - v for u, v in zip(direction, vel, strict=True)]
    ndv = math.sqrt(sum(x * x for x in dv))
    step = a_max * dt
    if ndv > step:
        k = step / ndv
        dv = [x * k for x in dv]
    acc = [x / dt for x in dv]
    vel_new = [v + x for v, x in zip(vel, dv, strict=True)]
    pos_new = [p + 0.5 * (v + vn) * dt for p, v, vn in zip(pos, vel, vel_new, strict=True)]
    # do not overshoot the target through integration error
    if sum((t - p) * u for t, p, u in zip(target, pos_new, direction, strict=True)) < 0.0 and dist < v_max * dt + 1e-9:
        return list(target), zeros, list(zeros)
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
        pos, vel, target = self.pos.tolist(), self.vel.tolist(), self.target.tolist()
        p_xy, v_xy, a_xy = _approach(pos[:2], vel[:2], target[:2], limits.xy_speed_m_s, limits.acc_m_s2, dt)
        vz_max = limits.up_speed_m_s if target[2] >= pos[2] else limits.down_speed_m_s
        p_z, v_z, a_z = _approach(pos[2:], vel[2:], target[2:], vz_max, limits.acc_m_s2, dt)
        self.pos = np.array(p_xy + p_z)
        self.vel = np.array(v_xy + v_z)
        self.acc = np.array(a_xy + a_z)

    def arrived(self, tol_m: float = 0.01) -> bool:
        return bool(np.linalg.norm(self.target - self.pos) < tol_m and np.linalg.norm(self.vel) < 1e-3)
