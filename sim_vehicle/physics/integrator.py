"""Fixed-step ODE3 (Bogacki–Shampine), the solver Simulink calls ode3 (docs/paper.md §4).

    k1 = f(t, y); k2 = f(t + h/2, y + h/2·k1); k3 = f(t + 3h/4, y + 3h/4·k2)
    y_{n+1} = y_n + h·(2 k1 + 3 k2 + 4 k3)/9

The compiled kernel (``sim_vehicle.physics.kernel``) evaluates its own stages, because in the paper's
continuous mode the controller runs inside each one, but it forms every stage point and the update
with the helpers below, so the tableau lives only here.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from controllers._jit import njit_inline

#: Stage times as fractions of h, and the third-order weights.
C2, C3 = 0.5, 0.75
B1, B2, B3 = 2.0 / 9.0, 3.0 / 9.0, 4.0 / 9.0
#: Real-axis stability limit of the method: stable for h·λ ≥ −2.5127 (λ real, negative).
REAL_STABILITY_LIMIT = 2.5127


@njit_inline
def stage_point(y: np.ndarray, k: np.ndarray, a: float, h: float, n: int, out: np.ndarray) -> None:
    """out[:n] = y[:n] + a·h·k[:n] (a stage point; a = C2 or C3)."""
    for i in range(n):
        out[i] = y[i] + a * h * k[i]


@njit_inline
def combine(y: np.ndarray, k1: np.ndarray, k2: np.ndarray, k3: np.ndarray, h: float, n: int) -> None:
    """y[:n] += h·(B1 k1 + B2 k2 + B3 k3), in place."""
    for i in range(n):
        y[i] += h * (B1 * k1[i] + B2 * k2[i] + B3 * k3[i])


def ode3_step(f: Callable[[float, np.ndarray], np.ndarray], t: float, y: np.ndarray, h: float) -> np.ndarray:
    """One ODE3 step of ẏ = f(t, y) for a Python right-hand side (used for analysis and tests)."""
    y = np.asarray(y, dtype=float)
    n = y.size
    yt = np.empty(n)
    k1 = np.asarray(f(t, y), dtype=float)
    stage_point(y, k1, C2, h, n, yt)
    k2 = np.asarray(f(t + C2 * h, yt.copy()), dtype=float)
    stage_point(y, k2, C3, h, n, yt)
    k3 = np.asarray(f(t + C3 * h, yt.copy()), dtype=float)
    out = y.copy()
    combine(out, k1, k2, k3, h, n)
    return out


def ode3(f: Callable[[float, np.ndarray], np.ndarray], y0: np.ndarray, t0: float, h: float,
         n_steps: int) -> np.ndarray:
    """Integrate n_steps of ODE3; returns the states at every step, shape (n_steps + 1, len(y0))."""
    ys = np.empty((n_steps + 1, np.size(y0)))
    ys[0] = y0
    for i in range(n_steps):
        ys[i + 1] = ode3_step(f, t0 + i * h, ys[i], h)
    return ys
