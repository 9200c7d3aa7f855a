"""Motor mixing (paper Eq. 2, signs restored, docs/paper.md §1.4) and its inverse.

Rotors 1 and 3 turn counter-clockwise, 2 and 4 clockwise. b: thrust per ω² (N·s²), k: yaw torque per
ω² (N·m·s²). Inputs U = (U1 N, U2 N, U3 N, U4 N·m); rotor speeds ω in rad/s.

Where the rotors sit (read off the signs below, body FLU, quad-X): 1 rear-left (CCW seen from above),
2 rear-right (CW), 3 front-right (CCW), 4 front-left (CW). U2 (roll about +x) is lifted by the left pair
1, 4; U3 (pitch about +y, nose down) by the rear pair 1, 2; a CCW rotor's reaction torque is −k·ω² about +z.
"""

from __future__ import annotations

import math

import numpy as np

from controllers._jit import njit, njit_inline


@njit_inline
def mix(w_sq: np.ndarray, b: float, k: float, u_out: np.ndarray) -> None:
    """U from squared rotor speeds ω² (rad²/s², shape (4,))."""
    u_out[0] = b * (w_sq[0] + w_sq[1] + w_sq[2] + w_sq[3])
    u_out[1] = b * (w_sq[0] - w_sq[1] - w_sq[2] + w_sq[3])
    u_out[2] = b * (w_sq[0] + w_sq[1] - w_sq[2] - w_sq[3])
    u_out[3] = k * (-w_sq[0] + w_sq[1] - w_sq[2] + w_sq[3])


@njit_inline
def unmix(u: np.ndarray, b: float, k: float, w_sq_out: np.ndarray) -> None:
    """Squared rotor speeds ω² (may be negative: the caller clamps) from U (shape (4,))."""
    t, r, p, y = u[0] / (4.0 * b), u[1] / (4.0 * b), u[2] / (4.0 * b), u[3] / (4.0 * k)
    w_sq_out[0] = t + r + p - y
    w_sq_out[1] = t - r + p + y
    w_sq_out[2] = t - r - p - y
    w_sq_out[3] = t + r - p + y


@njit_inline
def _root(v: float) -> float:
    return math.sqrt(v) if v > 0.0 else 0.0


@njit_inline
def overall_rotor_speed(w_sq: np.ndarray) -> float:
    """Ω = −ω1 + ω2 − ω3 + ω4 (rad/s) from clamped squared speeds."""
    return -_root(w_sq[0]) + _root(w_sq[1]) - _root(w_sq[2]) + _root(w_sq[3])


def rotor_speeds(u: np.ndarray, b: float, k: float) -> np.ndarray:
    """ω (rad/s, shape (4,)) that produce U, negative squares clamped to 0."""
    w_sq = np.zeros(4)
    unmix(np.asarray(u, dtype=float), b, k, w_sq)
    return np.sqrt(np.maximum(w_sq, 0.0))


@njit
def limit_yaw(u: np.ndarray, b: float, k: float, w_sq_min: float, w_sq_max: float) -> float:
    """Yaw gives way first: clip U4 (in place) so that no rotor leaves [ω²_min, ω²_max] because of it.

    With U1..U3 fixed, each ω²_i is affine in U4 (slope ∓1/(4k)); the feasible U4 is the intersection of
    the four intervals. When U1..U3 alone already saturate a rotor, U4 is set to 0. PX4's mixer also
    sacrifices yaw first; without this a large yaw demand (a heading change) saturates the rotors and
    takes thrust and roll/pitch authority with it. Returns the U4 used.
    """
    t, r, p = u[0] / (4.0 * b), u[1] / (4.0 * b), u[2] / (4.0 * b)
    base = (t + r + p, t - r + p, t - r - p, t + r - p)
    slope = (-1.0 / (4.0 * k), 1.0 / (4.0 * k), -1.0 / (4.0 * k), 1.0 / (4.0 * k))
    lo, hi = -1e300, 1e300
    for i in range(4):
        a, c = (w_sq_min - base[i]) / slope[i], (w_sq_max - base[i]) / slope[i]
        if a > c:
            a, c = c, a
        lo = a if a > lo else lo
        hi = c if c < hi else hi
    if lo > hi:
        u[3] = 0.0
    elif u[3] < lo:
        u[3] = lo
    elif u[3] > hi:
        u[3] = hi
    return u[3]
