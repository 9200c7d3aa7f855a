"""Bumpless law switching: choose the new law's integrators so its first output equals the old one's.

Every law is affine in its integrators w on the channels that matter here: U1 depends on w_z, U2..U4 on
w_φ, w_θ, w_ψ, and the desired tilt (φ_d, θ_d) on (w_x, w_y). So two evaluations per channel (w = 0 and
w = unit) give the sensitivity, and one division gives the w that reproduces the last output. For CSMC,
which has no integrators, the switch keeps w = 0 and its first output jumps by at most its gain K.
A PID's clamped integrator is handled the same way and then clamped to its limit.
"""

from __future__ import annotations

import numpy as np

from controllers.law import control
from controllers.params import D_ATT, D_SIZE, LAW_CSMC, LAW_PID, P_LAW, P_PID_ILIM


def _eval(t_s: float, x: np.ndarray, w: np.ndarray, ref: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    u, wd, d = np.zeros(4), np.zeros(6), np.zeros(D_SIZE)
    control(t_s, x, w, ref, p, u, wd, d)
    return u, d


def handover_integrators(t_s: float, x_meas: np.ndarray, ref: np.ndarray, p_new: np.ndarray, u_prev: np.ndarray,
                         diag_prev: np.ndarray) -> np.ndarray:
    """Integrators (6,) for the law packed in ``p_new`` that continue ``u_prev`` and the previous tilt."""
    w = np.zeros(6)
    if int(p_new[P_LAW]) == LAW_CSMC:
        return w
    u0, d0 = _eval(t_s, x_meas, w, ref, p_new)
    # inputs: U1 <- w_z, U2 <- w_phi, U3 <- w_theta, U4 <- w_psi
    for channel, inp in ((2, 0), (3, 1), (4, 2), (5, 3)):
        e = np.zeros(6)
        e[channel] = 1.0
        u1, _ = _eval(t_s, x_meas, e, ref, p_new)
        sens = u1[inp] - u0[inp]
        if abs(sens) > 1e-12:
            w[channel] = (u_prev[inp] - u0[inp]) / sens
    # desired tilt (phi_d, theta_d) <- (w_x, w_y): a 2x2 linear map, at the thrust just matched
    _, d0 = _eval(t_s, x_meas, w, ref, p_new)
    jac = np.zeros((2, 2))
    for j, channel in enumerate((0, 1)):
        e = w.copy()
        e[channel] += 1.0
        _, d1 = _eval(t_s, x_meas, e, ref, p_new)
        jac[:, j] = d1[D_ATT : D_ATT + 2] - d0[D_ATT : D_ATT + 2]
    want = diag_prev[D_ATT : D_ATT + 2] - d0[D_ATT : D_ATT + 2]
    if abs(np.linalg.det(jac)) > 1e-12:
        w[0:2] = np.linalg.solve(jac, want)
    if int(p_new[P_LAW]) == LAW_PID:
        lim = p_new[P_PID_ILIM : P_PID_ILIM + 6]
        w = np.clip(w, -lim, lim)
    w[~np.isfinite(w)] = 0.0
    return w
