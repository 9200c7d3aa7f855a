"""One closed-loop period's seam, in one implementation: controller output → rotor commands → delivered input.

Both closed loops call these two functions, so the paper's sampled runs (``kernel.step_sampled``, behind
``reproduce`` and ``simulate_batch``) and the flying vehicle (``Autopilot`` in ``autopilot/flight.py``, then
``PlantSim`` through ``kernel.plant_period``) turn the same law output into the same rotor speeds:

* :func:`rotor_commands` is the autopilot's half: yaw gives way first (``mixer.limit_yaw``, U4 clipped in
  place so that no rotor leaves [ω²_min, ω²_max] because of it), the inverse mixer, and the idle floor (a
  flying vehicle never commands a rotor below ``IDLE_FLOOR_W_SQ``, so "all four at 0" means "stopped").
* :func:`deliver` is the plant's half: a stopped motor set (all four commands ≤ 0) stays at 0; otherwise the
  commands are clamped to the rotor limits (or at 0 without limits: rotors cannot reverse) and mixed back
  into the U that acts on the airframe.

The paper's continuous (Simulink-like) evaluation keeps ``dynamics.actuate``: there the controller runs inside
the ODE and, without rotor limits, Eq. 1 receives the controller's U exactly.
"""

from __future__ import annotations

import numpy as np

from controllers._jit import njit_inline
from sim_vehicle.physics.mixer import limit_yaw, mix, overall_rotor_speed, unmix
from sim_vehicle.physics.params import Q_B, Q_GYRO, Q_K, Q_ROTOR_LIMITS, Q_WMAX, Q_WMIN

IDLE_FLOOR_W_SQ = 1.0  # rad²/s²: any positive command spins each rotor at the plant's minimum speed


@njit_inline
def rotor_commands(u: np.ndarray, b: float, k: float, w_sq_min: float, w_sq_max: float,
                   w_sq_cmd: np.ndarray) -> None:
    """Controller output U (shape (4,), U4 yaw-limited in place) → commanded squared rotor speeds (rad²/s²)
    in ``w_sq_cmd`` (4,). b, k: the airframe's rotor coefficients; w_sq_min/max: its rotor limits squared."""
    limit_yaw(u, b, k, w_sq_min, w_sq_max)
    unmix(u, b, k, w_sq_cmd)
    for i in range(4):
        if w_sq_cmd[i] < IDLE_FLOOR_W_SQ:
            w_sq_cmd[i] = IDLE_FLOOR_W_SQ


@njit_inline
def deliver(w_sq_cmd: np.ndarray, q: np.ndarray, u_act: np.ndarray, w_sq: np.ndarray) -> float:
    """Commanded ω² (4,) → the squared speeds the rotors run at (``w_sq``) and the U they deliver (``u_act``).

    Returns Ω (rad/s) for the gyroscopic term (0 when the plant has ``gyro`` off).
    """
    stopped = w_sq_cmd[0] <= 0.0 and w_sq_cmd[1] <= 0.0 and w_sq_cmd[2] <= 0.0 and w_sq_cmd[3] <= 0.0
    lo, hi = q[Q_WMIN] * q[Q_WMIN], q[Q_WMAX] * q[Q_WMAX]
    for i in range(4):
        v = w_sq_cmd[i]
        if stopped:
            v = 0.0
        elif q[Q_ROTOR_LIMITS] > 0.5:
            v = lo if v < lo else (hi if v > hi else v)
        elif v < 0.0:
            v = 0.0
        w_sq[i] = v
    mix(w_sq, q[Q_B], q[Q_K], u_act)
    return overall_rotor_speed(w_sq) if q[Q_GYRO] > 0.5 else 0.0
