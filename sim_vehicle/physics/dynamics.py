"""Equations of motion (paper Eq. 1, signs restored, z up; docs/paper.md §1.3), actuators, ground contact.

State x, shape (12,): ``[x, y, z, φ, θ, ψ, ẋ, ẏ, ż, φ̇, θ̇, ψ̇]`` (ENU m, rad, m/s, rad/s). Wind enters
as the air velocity v_w (ENU m/s) through the drag model of docs/paper.md §8, or as an external force.
"""

from __future__ import annotations

import math

import numpy as np

from controllers._jit import njit_inline
from controllers.smc import rot_drag
from sim_vehicle.physics.mixer import mix, overall_rotor_speed, unmix
from sim_vehicle.physics.params import (
    Q_B,
    Q_DRAG,
    Q_G,
    Q_GROUND,
    Q_GYRO,
    Q_IX,
    Q_IY,
    Q_IZ,
    Q_JR,
    Q_K,
    Q_L,
    Q_LP,
    Q_M,
    Q_QUAD,
    Q_R,
    Q_ROLL_ONLY,
    Q_ROTOR_LIMITS,
    Q_WMAX,
    Q_WMIN,
)


@njit_inline
def actuate(u_cmd: np.ndarray, q: np.ndarray, u_act: np.ndarray, w_sq: np.ndarray) -> float:
    """Turn commanded inputs into what the rotors deliver.

    Inverse-mixes U into ω², clamps at zero (rotors cannot reverse) and, when the plant has rotor
    limits, into [ω_min², ω_max²], then mixes back. Writes the delivered U into ``u_act`` and ω² into
    ``w_sq``; returns Ω (rad/s) for the gyroscopic term (0 when the plant has ``gyro`` off).
    Without rotor limits the commanded U is delivered exactly, as in the paper's Eq. 1.
    """
    b, k = q[Q_B], q[Q_K]
    unmix(u_cmd, b, k, w_sq)
    if q[Q_ROTOR_LIMITS] > 0.5:
        lo, hi = q[Q_WMIN] * q[Q_WMIN], q[Q_WMAX] * q[Q_WMAX]
        for i in range(4):
            w_sq[i] = lo if w_sq[i] < lo else (hi if w_sq[i] > hi else w_sq[i])
        mix(w_sq, b, k, u_act)
    else:
        for i in range(4):
            u_act[i] = u_cmd[i]
    if q[Q_GYRO] > 0.5:
        return overall_rotor_speed(w_sq)
    return 0.0


@njit_inline
def plant_deriv(x: np.ndarray, u: np.ndarray, omega_r: float, wind: np.ndarray, f_ext: np.ndarray,
                q: np.ndarray, dx: np.ndarray) -> None:
    """dx/dt of Eq. 1 for delivered inputs u (4,), rotor speed sum Ω, wind velocity and external force
    (3,)."""
    m, g = q[Q_M], q[Q_G]
    phi, th, psi = x[3], x[4], x[5]
    dphi, dth, dpsi = x[9], x[10], x[11]
    ix, iy, iz, jr = q[Q_IX], q[Q_IY], q[Q_IZ], q[Q_JR]
    form = int(q[Q_DRAG])
    ddphi = (dth * dpsi * (iy - iz) / ix - jr / ix * omega_r * dth - q[Q_R] / ix * rot_drag(dphi, form)
             + q[Q_L] / ix * u[1])
    if q[Q_ROLL_ONLY] > 0.5:
        for i in range(12):
            dx[i] = 0.0
        dx[3] = dphi
        dx[9] = ddphi
        return
    ddth = (dphi * dpsi * (iz - ix) / iy + jr / iy * omega_r * dphi - q[Q_R + 1] / iy * rot_drag(dth, form)
            + q[Q_LP] / iy * u[2])
    ddpsi = dphi * dth * (ix - iy) / iz - q[Q_R + 2] / iz * rot_drag(dpsi, form) + u[3] / iz
    cf, sf, ct, st = math.cos(phi), math.sin(phi), math.cos(th), math.sin(th)
    cp, sp = math.cos(psi), math.sin(psi)
    # air-relative velocity: linear rotor drag r·v_rel replaces Eq. 1's −r·v, plus optional bluff-body drag
    vrx, vry, vrz = wind[0] - x[6], wind[1] - x[7], wind[2] - x[8]
    cq = q[Q_QUAD]
    vn = math.sqrt(vrx * vrx + vry * vry + vrz * vrz) if cq > 0.0 else 0.0
    fx = q[Q_R + 3] * vrx + cq * vn * vrx + f_ext[0]
    fy = q[Q_R + 4] * vry + cq * vn * vry + f_ext[1]
    fz = q[Q_R + 5] * vrz + cq * vn * vrz + f_ext[2]
    t1 = u[0] / m
    ax = fx / m + (cf * st * cp + sf * sp) * t1
    ay = fy / m + (cf * st * sp - sf * cp) * t1
    az = fz / m - g + cf * ct * t1
    if q[Q_GROUND] > 0.5 and x[2] <= 0.0 and x[8] <= 0.0 and az <= 0.0:
        # resting on the ground: the ground takes the load and friction holds it (no slide, tip or turn)
        ax = ay = az = 0.0
        ddphi = ddth = ddpsi = 0.0
    dx[0], dx[1], dx[2] = x[6], x[7], x[8]
    dx[3], dx[4], dx[5] = dphi, dth, dpsi
    dx[6], dx[7], dx[8] = ax, ay, az
    dx[9], dx[10], dx[11] = ddphi, ddth, ddpsi


@njit_inline
def ground_contact(x: np.ndarray, q: np.ndarray) -> None:
    """Project the state onto z ≥ 0 after a step (docs/paper.md §6 [assumption]): on touching down, the
    vertical and horizontal velocity and all body rates go to zero and the legs set the frame level
    (roll = pitch = 0; the heading stays)."""
    if q[Q_GROUND] < 0.5 or q[Q_ROLL_ONLY] > 0.5:
        return
    if x[2] < 0.0 or (x[2] <= 0.0 and x[8] < 0.0):
        x[2] = 0.0
        if x[8] < 0.0:
            x[8] = 0.0
            x[6] = 0.0
            x[7] = 0.0
            x[9] = 0.0
            x[10] = 0.0
            x[11] = 0.0
            x[3] = 0.0
            x[4] = 0.0


def accelerations(x: np.ndarray, u: np.ndarray, q: np.ndarray, wind: np.ndarray | None = None) -> np.ndarray:
    """The six accelerations (ẍ, ÿ, z̈, φ̈, θ̈, ψ̈) for state x and delivered inputs u, no gyroscopic term."""
    dx = np.zeros(12)
    w = np.zeros(3) if wind is None else np.asarray(wind, dtype=float)
    plant_deriv(np.asarray(x, dtype=float), np.asarray(u, dtype=float), 0.0, w, np.zeros(3), q, dx)
    return dx[6:]
