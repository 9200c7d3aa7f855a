"""Bumpless law switching: choose the new law's integrators so its first output equals the old one's.

Every law is affine in its integrators w on the channels that matter here: U1 depends on w_z, U2..U4 on
w_φ, w_θ, w_ψ, and the desired tilt (φ_d, θ_d) on (w_x, w_y) — inside the input limits: the outputs are
clipped (U2..U4 to ±0.2 / ±0.05 N·m on the Mambo), so the sensitivity is taken with a small probe
(``PROBE``), never a unit step that would reach the clip. Two evaluations per channel give the sensitivity,
and one division gives the w that reproduces the last output. For CSMC,
which has no integrators, the switch keeps w = 0 and its first output jumps by at most its gain K. From
CSMC, whose output switches every period, only its averaged thrust is handed over (the other integrators
start at 0): matching its instantaneous tilt command, which jumps by ±K·m/U1, would wind the new law up.
A PID's clamped integrator is handled the same way and then clamped to its limit.
"""

from __future__ import annotations

import numpy as np

from controllers._jit import background
from controllers.law import control as _control
from controllers.params import D_ATT, D_SIZE, LAW_CSMC, LAW_PID, P_LAW, P_PID_ILIM

control = background(_control)  # never compiles on the vehicle's thread
#: integrator step used to measure each sensitivity: small enough to stay inside the input limits
PROBE = 1e-3


def _eval(t_s: float, x: np.ndarray, w: np.ndarray, ref: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    u, wd, d = np.zeros(4), np.zeros(6), np.zeros(D_SIZE)
    control(t_s, x, w, ref, p, u, wd, d)
    return u, d


def _solve_inputs(t_s: float, x: np.ndarray, w: np.ndarray, ref: np.ndarray, p: np.ndarray, u_want: np.ndarray,
                  pairs: tuple[tuple[int, int], ...]) -> None:
    """For each (integrator channel, input index): set w[channel] so the input equals u_want (in place)."""
    for channel, inp in pairs:
        w[channel] = 0.0
        u0, _ = _eval(t_s, x, w, ref, p)
        e = w.copy()
        e[channel] = PROBE
        u1, _ = _eval(t_s, x, e, ref, p)
        sens = (u1[inp] - u0[inp]) / PROBE
        if abs(sens) > 1e-12:
            w[channel] = (u_want[inp] - u0[inp]) / sens


def handover_integrators(t_s: float, x_meas: np.ndarray, ref: np.ndarray, p_new: np.ndarray, u_prev: np.ndarray,
                         diag_prev: np.ndarray, *, thrust_only: bool = False) -> np.ndarray:
    """Integrators (6,) for the law packed in ``p_new`` that continue ``u_prev`` and the previous tilt
    (with ``thrust_only``, only U1; the other integrators start at 0).

    The channels are solved in the order the law computes them, so each solution holds: thrust U1 from
    w_z; then the desired tilt (φ_d, θ_d), which depends on U1, from (w_x, w_y); then U2..U4, which depend
    on the tilt, from (w_φ, w_θ, w_ψ).
    """
    w = np.zeros(6)
    if int(p_new[P_LAW]) == LAW_CSMC:
        return w
    _solve_inputs(t_s, x_meas, w, ref, p_new, u_prev, ((2, 0),))
    if thrust_only:
        return _finish(w, p_new)
    _, d0 = _eval(t_s, x_meas, w, ref, p_new)
    jac = np.zeros((2, 2))
    for j, channel in enumerate((0, 1)):
        e = w.copy()
        e[channel] += PROBE
        _, d1 = _eval(t_s, x_meas, e, ref, p_new)
        jac[:, j] = (d1[D_ATT : D_ATT + 2] - d0[D_ATT : D_ATT + 2]) / PROBE
    want = diag_prev[D_ATT : D_ATT + 2] - d0[D_ATT : D_ATT + 2]
    if abs(np.linalg.det(jac)) > 1e-12:
        w[0:2] = np.linalg.solve(jac, want)
    _solve_inputs(t_s, x_meas, w, ref, p_new, u_prev, ((3, 1), (4, 2), (5, 3)))
    return _finish(w, p_new)


def _finish(w: np.ndarray, p_new: np.ndarray) -> np.ndarray:
    if int(p_new[P_LAW]) == LAW_PID:
        lim = p_new[P_PID_ILIM : P_PID_ILIM + 6]
        w = np.clip(w, -lim, lim)
    w[~np.isfinite(w)] = 0.0
    return w
