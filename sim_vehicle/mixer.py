"""Motor mixing (paper Eq. 2, signs restored, PAPER_SPEC §1.4) and its inverse.

Rotors 1 and 3 turn counter-clockwise, 2 and 4 clockwise. b: thrust per ω² (N·s²), k: yaw torque per
ω² (N·m·s²). Inputs U = (U1 N, U2 N, U3 N, U4 N·m); rotor speeds ω in rad/s.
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
