"""The one interface every control law implements, and the layouts of its vectors.

A law is a pure function (docs/paper.md §2.6)::

    control(t_s, x_meas, w, ref, p, u_out, w_dot_out, diag_out) -> None

Inputs:
    t_s: time, s (unused by the paper's laws; kept so time-varying laws fit the same slot).
    x_meas: measured state, shape (12,): ``[x, y, z, φ, θ, ψ, ẋ, ẏ, ż, φ̇, θ̇, ψ̇]`` in the paper's frame
        (world ENU z-up metres, ZYX Euler angles in rad, their rates in m/s and rad/s).
    w: integrator states, shape (6,), one per channel (x, y, z, φ, θ, ψ). For the super-twisting laws
        these are the STA integrators w of docs/paper.md §2.3; for PID, the integrals of the errors.
    ref: reference, shape (REF_SIZE,), layout below (ENU, m, m/s, m/s², rad).
    p: packed parameters, ``ControlParams.vector()``.
Outputs (written in place, so the compiled kernel never allocates):
    u_out: (4,) inputs U1 N, U2 N, U3 N, U4 N·m after saturation.
    w_dot_out: (6,) the integrators' time derivative. The ODE integrates it (continuous mode) or
        the sampled caller does ``w += h * w_dot`` (the onboard autopilot).
    diag_out: (D_SIZE,) σ, e, ė, L per channel and the desired attitude (see ``controllers.params``).
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

# ---- measured / true state vector, shape (12,) ----
X_POS = 0  # x, y, z (m, ENU)
X_ATT = 3  # φ, θ, ψ (rad)
X_VEL = 6  # ẋ, ẏ, ż (m/s)
X_RATE = 9  # φ̇, θ̇, ψ̇ (rad/s)
X_SIZE = 12

# ---- reference vector ----
REF_POS = 0  # 3: position, m (ENU)
REF_VEL = 3  # 3: velocity, m/s
REF_ACC = 6  # 3: acceleration, m/s^2
REF_YAW = 9  # ψ_r, rad (ENU yaw, counter-clockwise from east)
REF_YAW_RATE = 10  # rad/s
REF_YAW_ACC = 11  # rad/s^2
REF_ATT_MODE = 12  # 1.0: attitude set-point mode (φ_d, θ_d below; z loop still gives U1)
REF_ROLL = 13  # φ_d, rad (attitude mode only)
REF_PITCH = 14  # θ_d, rad (attitude mode only)
REF_SIZE = 15


class ControlLaw(Protocol):
    """Signature shared by ``smc_control``, ``pid_control`` and the dispatcher ``control``."""

    def __call__(
        self,
        t_s: float,
        x_meas: np.ndarray,
        w: np.ndarray,
        ref: np.ndarray,
        p: np.ndarray,
        u_out: np.ndarray,
        w_dot_out: np.ndarray,
        diag_out: np.ndarray,
    ) -> None: ...


def hold_reference(pos_enu_m: tuple[float, float, float], yaw_rad: float = 0.0) -> np.ndarray:
    """A reference that holds a point: position set, velocity and acceleration zero. Shape (REF_SIZE,)."""
    ref = np.zeros(REF_SIZE)
    ref[REF_POS : REF_POS + 3] = pos_enu_m
    ref[REF_YAW] = yaw_rad
    return ref
