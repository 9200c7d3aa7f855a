"""Dispatch to the selected law, and a convenient allocating wrapper for Python callers."""

from __future__ import annotations

import numpy as np

from controllers._jit import njit
from controllers.interface import REF_SIZE, X_SIZE
from controllers.params import D_SIZE, LAW_PID, N_CHANNELS, N_INPUTS, P_LAW, ControlParams
from controllers.pid import pid_control
from controllers.smc import smc_control


@njit
def control(t_s: float, x: np.ndarray, w: np.ndarray, ref: np.ndarray, p: np.ndarray,
            u: np.ndarray, w_dot: np.ndarray, diag: np.ndarray) -> None:
    """Run the law selected by ``p[P_LAW]`` (interface: ``controllers.interface``)."""
    if int(p[P_LAW]) == LAW_PID:
        pid_control(t_s, x, w, ref, p, u, w_dot, diag)
    else:
        smc_control(t_s, x, w, ref, p, u, w_dot, diag)


def control_step(
    t_s: float, x_meas: np.ndarray, w: np.ndarray, ref: np.ndarray, params: ControlParams | np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(U, ẇ, diag) = control(t, X_meas, w, ref, P)`` with fresh output arrays (docs/paper.md §2.6).

    Args:
        t_s: time, s.
        x_meas: measured state, shape (12,), see ``controllers.interface``.
        w: integrator states, shape (6,).
        ref: reference, shape (15,).
        params: a ``ControlParams`` or its packed vector.

    Returns:
        U (4,) [N, N, N, N·m], ẇ (6,), diag (27,).
    """
    p = params.vector() if isinstance(params, ControlParams) else np.asarray(params, dtype=float)
    x = np.ascontiguousarray(x_meas, dtype=float)
    wv = np.ascontiguousarray(w, dtype=float)
    r = np.ascontiguousarray(ref, dtype=float)
    if x.shape != (X_SIZE,) or wv.shape != (N_CHANNELS,) or r.shape != (REF_SIZE,):
        raise ValueError(f"shapes must be x (12,), w (6,), ref (15,); got {x.shape}, {wv.shape}, {r.shape}")
    u = np.zeros(N_INPUTS)
    w_dot = np.zeros(N_CHANNELS)
    diag = np.zeros(D_SIZE)
    control(float(t_s), x, wv, r, p, u, w_dot, diag)
    return u, w_dot, diag
