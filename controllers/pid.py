"""PID baseline with the same interface as the sliding-mode laws: cascaded position → attitude.

The outer loop is a PID on position error giving virtual accelerations (gravity fed forward), turned
into thrust and desired roll/pitch by the same ``virtual_attitude`` map as the sliding-mode laws
(Eq. 3). The inner loop is a PID on attitude error giving angular accelerations, scaled by the
nominal inertia into U2..U4. No model cancellation, no reaching law: the usual baseline.
Integrators w (6) hold the integral of each channel's error, clamped at ``pid_ilim``.
"""

from __future__ import annotations

import math

import numpy as np

from controllers._jit import njit, njit_inline
from controllers.interface import (
    REF_ACC,
    REF_ATT_MODE,
    REF_PITCH,
    REF_POS,
    REF_ROLL,
    REF_VEL,
    REF_YAW,
    REF_YAW_ACC,
    REF_YAW_RATE,
)
from controllers.params import (
    D_ATT,
    D_E,
    D_EDOT,
    D_L,
    D_SIGMA,
    P_G,
    P_IX,
    P_IY,
    P_IZ,
    P_L,
    P_M,
    P_PID_ILIM,
    P_PID_KD,
    P_PID_KI,
    P_PID_KP,
    P_TILT_MAX,
    P_U1_FLOOR,
    P_UMAX,
    P_UMIN,
)
from controllers.smc import clip, virtual_attitude, wrap_pi


@njit_inline
def _pid_channel(i: int, e: float, e_dot: float, w: np.ndarray, p: np.ndarray,
                 w_dot: np.ndarray, diag: np.ndarray) -> float:
    """PID output −(kp e + ki ∫e + kd ė) of channel i; integrator derivative with clamp anti-windup."""
    lim = p[P_PID_ILIM + i]
    wi = w[i]
    if (wi >= lim and e > 0.0) or (wi <= -lim and e < 0.0):
        w_dot[i] = 0.0
    else:
        w_dot[i] = e
    wi = clip(wi, -lim, lim)
    diag[D_SIGMA + i] = 0.0
    diag[D_E + i] = e
    diag[D_EDOT + i] = e_dot
    diag[D_L + i] = 1.0
    u: float = -(p[P_PID_KP + i] * e + p[P_PID_KI + i] * wi + p[P_PID_KD + i] * e_dot)
    return u


@njit
def pid_control(t_s: float, x: np.ndarray, w: np.ndarray, ref: np.ndarray, p: np.ndarray,
                u: np.ndarray, w_dot: np.ndarray, diag: np.ndarray) -> None:
    """Cascaded PID (interface: ``controllers.interface``)."""
    m, g = p[P_M], p[P_G]
    ax = ref[REF_ACC] + _pid_channel(0, x[0] - ref[REF_POS], x[6] - ref[REF_VEL], w, p, w_dot, diag)
    ay = ref[REF_ACC + 1] + _pid_channel(1, x[1] - ref[REF_POS + 1], x[7] - ref[REF_VEL + 1], w, p, w_dot, diag)
    az = ref[REF_ACC + 2] + g + _pid_channel(2, x[2] - ref[REF_POS + 2], x[8] - ref[REF_VEL + 2], w, p, w_dot, diag)
    cc = math.cos(x[3]) * math.cos(x[4])
    if cc < 0.1:
        cc = 0.1
    u1 = clip(m * az / cc, p[P_UMIN], p[P_UMAX])
    psi_r = ref[REF_YAW]
    if ref[REF_ATT_MODE] > 0.5:
        tm = p[P_TILT_MAX]
        phi_d, th_d = clip(ref[REF_ROLL], -tm, tm), clip(ref[REF_PITCH], -tm, tm)
    else:
        phi_d, th_d = virtual_attitude(ax, ay, u1, psi_r, m, p[P_U1_FLOOR], p[P_TILT_MAX])
    diag[D_ATT] = phi_d
    diag[D_ATT + 1] = th_d
    diag[D_ATT + 2] = psi_r
    u[0] = u1
    inertia = (p[P_IX] / p[P_L], p[P_IY] / p[P_L], p[P_IZ])
    att_d = (phi_d, th_d, psi_r)
    rate_d = (0.0, 0.0, ref[REF_YAW_RATE])
    acc_d = (0.0, 0.0, ref[REF_YAW_ACC])
    for j in range(3):
        e = x[3 + j] - att_d[j]
        if j == 2:
            e = wrap_pi(e)
        alpha = acc_d[j] + _pid_channel(3 + j, e, x[9 + j] - rate_d[j], w, p, w_dot, diag)
        u[1 + j] = clip(inertia[j] * alpha, p[P_UMIN + 1 + j], p[P_UMAX + 1 + j])
