"""The paper's sliding-mode controllers: CSMC, TSTA and ASTRL (Ahn et al. 2023, Eqs. 3, 7-16).

Each named part of the paper is a small scalar function, compiled by numba (``controllers._jit``)
and callable from Python as it is. ``smc_control`` wires them into the full six-channel law of
docs/paper.md §2.4, following the interface of ``controllers.interface``.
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
    DRAG_LINEAR,
    DRAG_NONE,
    DRAG_PAPER_SQUARE,
    FRAME_ACCEL,
    LAW_ASTRL,
    LAW_CSMC,
    P_ALPHA,
    P_ATT_SCALE,
    P_BETA,
    P_C,
    P_DRAG,
    P_FRAME,
    P_G,
    P_IX,
    P_IY,
    P_IZ,
    P_K,
    P_K1,
    P_K2,
    P_L,
    P_LAW,
    P_LMIN,
    P_M,
    P_R,
    P_TILT_MAX,
    P_U1_FLOOR,
    P_UMAX,
    P_UMIN,
)


@njit_inline
def sgn(x: float) -> float:
    """sgn with sgn(0) = 0 (numpy.sign), docs/paper.md §2.3."""
    if x > 0.0:
        return 1.0
    if x < 0.0:
        return -1.0
    return 0.0


@njit_inline
def clip(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else (hi if x > hi else x)


@njit_inline
def wrap_pi(a: float) -> float:
    """Wrap an angle (rad) into (-π, π]."""
    two_pi = 2.0 * math.pi
    b = a - two_pi * math.floor((a + math.pi) / two_pi)  # in [-π, π)
    return math.pi if b == -math.pi else b


@njit_inline
def sliding_surface(c: float, e: float, e_dot: float) -> float:
    """σ = c·e + ė (Eq. 7; Eq. 16's ``e + c ė`` is a typo, docs/paper.md §9 #16)."""
    return c * e + e_dot


@njit_inline
def adaptive_gain(sigma: float, alpha: float, beta: float, l_min: float) -> float:
    """L(σ) = max(L_min, α + (1 − α)·exp(−|σ|^β)) (Eq. 13-14). L(0) = 1, L → α for large |σ|."""
    lv = alpha + (1.0 - alpha) * math.exp(-(abs(sigma) ** beta))
    return lv if lv > l_min else l_min


@njit_inline
def reaching_law(
    law: int, sigma: float, w: float, k: float, k1: float, k2: float, alpha: float, beta: float, l_min: float
) -> tuple[float, float, float]:
    """The reaching term R and the integrator derivative ẇ for one channel.

    CSMC (Eq. 11): R = k·sgn σ, ẇ = 0. TSTA (Eq. 12): R = k1|σ|^½ sgn σ + w, ẇ = k2 sgn σ.
    ASTRL (Eq. 15): both TSTA gains divided by L(σ).

    Returns:
        (R, ẇ, L) in the channel's gain frame; L = 1 for CSMC and TSTA.
    """
    if law == LAW_CSMC:
        return k * sgn(sigma), 0.0, 1.0
    lv = 1.0
    if law == LAW_ASTRL:
        lv = adaptive_gain(sigma, alpha, beta, l_min)
    s = sgn(sigma)
    r = (k1 / lv) * math.sqrt(abs(sigma)) * s + w
    return r, (k2 / lv) * s, lv


@njit_inline
def rot_drag(v: float, form: int) -> float:
    """Rotational aerodynamic term D(v) (docs/paper.md §1.3 / §9 #5)."""
    if form == DRAG_PAPER_SQUARE:
        return v * v
    if form == DRAG_LINEAR:
        return v
    if form == DRAG_NONE:
        return 0.0
    return v * abs(v)


@njit_inline
def attitude_drift(dphi: float, dth: float, dpsi: float, omega_r: float, jr: float,
                   p: np.ndarray) -> tuple[float, float, float]:
    """f4, f5, f6 of Eq. 4 (rad/s²): Coriolis, gyroscopic (Ω rad/s, rotor inertia jr) and rotational drag."""
    ix, iy, iz = p[P_IX], p[P_IY], p[P_IZ]
    form = int(p[P_DRAG])
    f4 = dth * dpsi * (iy - iz) / ix - jr * omega_r * dth / ix - p[P_R] * rot_drag(dphi, form) / ix
    f5 = dphi * dpsi * (iz - ix) / iy + jr * omega_r * dphi / iy - p[P_R + 1] * rot_drag(dth, form) / iy
    f6 = dphi * dth * (ix - iy) / iz - p[P_R + 2] * rot_drag(dpsi, form) / iz
    return f4, f5, f6


@njit_inline
def virtual_attitude(
    ax: float, ay: float, u1: float, psi_r: float, m: float, u1_floor: float, tilt_max: float
) -> tuple[float, float]:
    """Desired roll and pitch (rad) from the position loop's virtual accelerations (Eq. 3, §9 #3-4).

    φ_d = (m/U1)(a_x sin ψ_r − a_y cos ψ_r), θ_d = (m/U1)(a_x cos ψ_r + a_y sin ψ_r), with U1 floored at
    ``u1_floor`` so a clipped thrust never divides by zero, and both angles clipped to ±``tilt_max``.
    """
    u1f = u1 if u1 > u1_floor else u1_floor
    sp, cp = math.sin(psi_r), math.cos(psi_r)
    phi_d = (m / u1f) * (ax * sp - ay * cp)
    th_d = (m / u1f) * (ax * cp + ay * sp)
    return clip(phi_d, -tilt_max, tilt_max), clip(th_d, -tilt_max, tilt_max)


@njit_inline
def equivalent_control(acc_ref: float, c: float, e_dot: float, f: float) -> float:
    """Equivalent-control acceleration a = ẍ_ref − c·ė − F (docs/paper.md §2.2); σ̇ = 0 with exact
    cancellation."""
    return acc_ref - c * e_dot - f


@njit_inline
def _channel(law: int, i: int, e: float, e_dot: float, w: np.ndarray, p: np.ndarray,
             w_dot: np.ndarray, diag: np.ndarray) -> float:
    """σ, R and ẇ for channel i; records σ, e, ė and L in ``diag``. Returns R."""
    sigma = sliding_surface(p[P_C + i], e, e_dot)
    r, wd, lv = reaching_law(law, sigma, w[i], p[P_K + i], p[P_K1 + i], p[P_K2 + i],
                             p[P_ALPHA], p[P_BETA], p[P_LMIN])
    w_dot[i] = wd
    diag[D_SIGMA + i] = sigma
    diag[D_E + i] = e
    diag[D_EDOT + i] = e_dot
    diag[D_L + i] = lv
    return r


@njit_inline
def _position_channel(law: int, i: int, x: np.ndarray, w: np.ndarray, ref: np.ndarray, p: np.ndarray,
                      w_dot: np.ndarray, diag: np.ndarray) -> tuple[float, float]:
    """Reaching term R_i and equivalent-control acceleration a_i (m/s²) of translational channel i."""
    e = x[i] - ref[REF_POS + i]
    ed = x[6 + i] - ref[REF_VEL + i]
    r = _channel(law, i, e, ed, w, p, w_dot, diag)
    f = -p[P_R + 3 + i] / p[P_M] * x[6 + i]
    if i == 2:
        f -= p[P_G]
    return r, equivalent_control(ref[REF_ACC + i], p[P_C + i], ed, f)


@njit
def smc_control(t_s: float, x: np.ndarray, w: np.ndarray, ref: np.ndarray, p: np.ndarray,
                u: np.ndarray, w_dot: np.ndarray, diag: np.ndarray) -> None:
    """Full sliding-mode law, docs/paper.md §2.4 (interface: ``controllers.interface``)."""
    law = int(p[P_LAW])
    m = p[P_M]
    # ---- outer loop: x, y, z (always in SI) ----
    rx, ax = _position_channel(law, 0, x, w, ref, p, w_dot, diag)
    ry, ay = _position_channel(law, 1, x, w, ref, p, w_dot, diag)
    rz, az = _position_channel(law, 2, x, w, ref, p, w_dot, diag)
    phi, th = x[3], x[4]
    cc = math.cos(phi) * math.cos(th)
    if cc < 0.1:  # beyond ~84° of tilt the thrust cannot hold height: do not amplify
        cc = 0.1
    if int(p[P_FRAME + 2]) == FRAME_ACCEL:
        u1 = m * (az - rz) / cc
    else:
        u1 = m * az / cc - rz
    u1 = clip(u1, p[P_UMIN], p[P_UMAX])
    psi_r = ref[REF_YAW]
    if ref[REF_ATT_MODE] > 0.5:
        tm = p[P_TILT_MAX]
        phi_d, th_d = clip(ref[REF_ROLL], -tm, tm), clip(ref[REF_PITCH], -tm, tm)
    else:
        phi_d, th_d = virtual_attitude(ax - rx, ay - ry, u1, psi_r, m, p[P_U1_FLOOR], p[P_TILT_MAX])
    diag[D_ATT] = phi_d
    diag[D_ATT + 1] = th_d
    diag[D_ATT + 2] = psi_r
    u[0] = u1
    # ---- inner loop: φ, θ, ψ (degree mode scales errors, surfaces and gains by s = 180/π) ----
    s = p[P_ATT_SCALE]
    f4, f5, f6 = attitude_drift(x[9], x[10], x[11], 0.0, 0.0, p)
    fa = (f4, f5, f6)
    att_d = (phi_d, th_d, psi_r)
    rate_d = (0.0, 0.0, ref[REF_YAW_RATE])
    acc_d = (0.0, 0.0, ref[REF_YAW_ACC])
    ginv = (p[P_IX] / p[P_L], p[P_IY] / p[P_L], p[P_IZ])
    for j in range(3):
        ea = x[3 + j] - att_d[j]
        if j == 2:
            ea = wrap_pi(ea)
        e = s * ea
        ed = s * (x[9 + j] - rate_d[j])
        r = _channel(law, 3 + j, e, ed, w, p, w_dot, diag)
        aa = equivalent_control(s * acc_d[j], p[P_C + 3 + j], ed, s * fa[j])
        if int(p[P_FRAME + 3 + j]) == FRAME_ACCEL:
            uj = ginv[j] * (aa - r) / s
        else:
            uj = ginv[j] * aa / s - r
        u[1 + j] = clip(uj, p[P_UMIN + 1 + j], p[P_UMAX + 1 + j])
