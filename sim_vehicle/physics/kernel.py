"""The compiled closed-loop stepper: plant + controller, one vehicle or a batch, in one implementation.

Two evaluation rules (docs/paper.md §2.6):

* ``MODE_CONTINUOUS`` (Simulink-like, the paper's reproductions): the controller runs inside the ODE
  right-hand side at every ODE3 stage and its integrators w are ODE states.
* ``MODE_SAMPLED`` (the onboard autopilot): the controller runs once per control period h, its input is
  held, the plant takes ``n_sub`` ODE3 sub-steps of h/n_sub, and ``w += h·ẇ``.

Sensor noise, wind and external force are sampled once per control period (zero-order hold) and passed
in as arrays drawn by the caller from its seeded generator, so runs are reproducible and the kernel
holds no random state. ``step_sampled`` is the single step of the batch and the single runner; it turns
the law's output into rotor commands and the rotors' delivered input through ``loop.rotor_commands`` and
``loop.deliver``, the same two functions the vehicle's autopilot and its plant (``plant_period``) call, so
the paper's sampled runs and the flying vehicle close the same loop.
"""

from __future__ import annotations

import numpy as np

from controllers._jit import njit, njit_inline, njit_parallel, prange
from controllers.law import control
from controllers.params import D_SIZE
from sim_vehicle.physics.dynamics import actuate, ground_contact, plant_deriv
from sim_vehicle.physics.integrator import C2, C3, combine, stage_point
from sim_vehicle.physics.loop import deliver, rotor_commands
from sim_vehicle.physics.params import Q_B, Q_K, Q_WMAX, Q_WMIN

MODE_CONTINUOUS, MODE_SAMPLED = 0, 1

# ---- per-step log row ----
L_T = 0  # time, s
L_X = 1  # 12: true state
L_U = 13  # 4: controller output (after the controller's saturation; sampled mode: and the yaw limit)
L_UACT = 17  # 4: inputs the rotors delivered
L_W = 21  # 6: integrator states
L_DIAG = 27  # D_SIZE: σ, e, ė, L, desired attitude
L_WIND = L_DIAG + D_SIZE  # 3: wind velocity
L_SIZE = L_WIND + 3

@njit
def make_workspace() -> tuple[np.ndarray, ...]:
    """Scratch arrays for one vehicle: k1, k2, k3, y_stage (18 each), x_meas (12), u (4), w_dot (6),
    diag (D_SIZE), u_act (4), w_sq (4) delivered, w_sq_cmd (4) commanded. Separate 1-D arrays, because
    views into one 2-D block would cost a reference-count update each time the hot loop takes them."""
    return (np.zeros(18), np.zeros(18), np.zeros(18), np.zeros(18), np.zeros(12), np.zeros(4), np.zeros(6),
            np.zeros(D_SIZE), np.zeros(4), np.zeros(4), np.zeros(4))


@njit_inline
def plant_step(x: np.ndarray, u_act: np.ndarray, omega_r: float, wind: np.ndarray, f_ext: np.ndarray,
               q: np.ndarray, h: float, k1: np.ndarray, k2: np.ndarray, k3: np.ndarray,
               yt: np.ndarray) -> None:
    """One ODE3 step of the plant alone with inputs held (in place on x[:12])."""
    plant_deriv(x, u_act, omega_r, wind, f_ext, q, k1)
    stage_point(x, k1, C2, h, 12, yt)
    plant_deriv(yt, u_act, omega_r, wind, f_ext, q, k2)
    stage_point(x, k2, C3, h, 12, yt)
    plant_deriv(yt, u_act, omega_r, wind, f_ext, q, k3)
    combine(x, k1, k2, k3, h, 12)
    ground_contact(x, q)


@njit_inline
def step_sampled(t: float, x: np.ndarray, w: np.ndarray, noise: np.ndarray, ref: np.ndarray, wind: np.ndarray,
                 f_ext: np.ndarray, p: np.ndarray, q: np.ndarray, h: float, n_sub: int,
                 ws: tuple[np.ndarray, ...]) -> None:
    """Sampled control, the vehicle's loop: measure, control once, rotor commands (yaw limit, inverse mixer,
    idle floor: ``loop.rotor_commands``), what the rotors deliver (``loop.deliver``), held over n_sub plant
    sub-steps, ``w += h·ẇ``.

    Leaves the controller output (ws[5], yaw-limited), its ẇ (ws[6]), diagnostics (ws[7]), the delivered
    input (ws[8]) and the rotor commands (ws[10]) of time t in the workspace.
    """
    k1, k2, k3, yt, xm, u, wdot, diag, u_act, w_sq, w_sq_cmd = ws
    for i in range(12):
        xm[i] = x[i] + noise[i]
    control(t, xm, w, ref, p, u, wdot, diag)
    rotor_commands(u, q[Q_B], q[Q_K], q[Q_WMIN] * q[Q_WMIN], q[Q_WMAX] * q[Q_WMAX], w_sq_cmd)
    omega_r = deliver(w_sq_cmd, q, u_act, w_sq)
    hs = h / n_sub
    for _ in range(n_sub):
        plant_step(x, u_act, omega_r, wind, f_ext, q, hs, k1, k2, k3, yt)
    for i in range(6):
        w[i] += h * wdot[i]


@njit
def _cl_deriv(t: float, y: np.ndarray, ref: np.ndarray, noise: np.ndarray, wind: np.ndarray,
              f_ext: np.ndarray, p: np.ndarray, q: np.ndarray, dy: np.ndarray, ws: tuple[np.ndarray, ...],
              w: np.ndarray) -> None:
    """Closed-loop right-hand side over y = [x (12), w (6)]: the controller runs at this stage."""
    xm, u, wdot, diag, u_act, w_sq = ws[4], ws[5], ws[6], ws[7], ws[8], ws[9]
    for i in range(12):
        xm[i] = y[i] + noise[i]
    for i in range(6):
        w[i] = y[12 + i]
    control(t, xm, w, ref, p, u, wdot, diag)
    omega_r = actuate(u, q, u_act, w_sq)
    plant_deriv(y, u_act, omega_r, wind, f_ext, q, dy)
    for i in range(6):
        dy[12 + i] = wdot[i]


@njit
def step_continuous(t: float, y: np.ndarray, noise: np.ndarray, ref3: np.ndarray, wind: np.ndarray,
                    f_ext: np.ndarray, p: np.ndarray, q: np.ndarray, h: float, ws: tuple[np.ndarray, ...],
                    w_tmp: np.ndarray, log_row: np.ndarray) -> None:
    """One ODE3 step of the closed loop with the controller in every stage. ref3: (3, REF_SIZE) at the
    stage times t, t + h/2, t + 3h/4. The first stage's controller output goes into the log row."""
    k1, k2, k3, yt = ws[0], ws[1], ws[2], ws[3]
    n = 18
    _cl_deriv(t, y, ref3[0], noise, wind, f_ext, p, q, k1, ws, w_tmp)
    _log_outputs(log_row, ws)
    stage_point(y, k1, C2, h, n, yt)
    _cl_deriv(t + C2 * h, yt, ref3[1], noise, wind, f_ext, p, q, k2, ws, w_tmp)
    stage_point(y, k2, C3, h, n, yt)
    _cl_deriv(t + C3 * h, yt, ref3[2], noise, wind, f_ext, p, q, k3, ws, w_tmp)
    combine(y, k1, k2, k3, h, n)
    ground_contact(y, q)


@njit_inline
def _log_outputs(row: np.ndarray, ws: tuple[np.ndarray, ...]) -> None:
    u, diag, u_act = ws[5], ws[7], ws[8]
    for i in range(4):
        row[L_U + i] = u[i]
        row[L_UACT + i] = u_act[i]
    for i in range(D_SIZE):
        row[L_DIAG + i] = diag[i]


@njit
def run(mode: int, x: np.ndarray, w: np.ndarray, t0: float, h: float, n_sub: int, ref: np.ndarray,
        noise: np.ndarray, wind: np.ndarray, f_ext: np.ndarray, p: np.ndarray, q: np.ndarray,
        log: np.ndarray) -> None:
    """Run len(ref) control periods from (x, w) at t0, in place; row k of ``log`` is the sample at t0 + k·h.

    Shapes: x (12,), w (6,), ref (S, 3, REF_SIZE), noise (S, 12), wind (S, 3), f_ext (S, 3), log (S, L_SIZE).
    """
    ws = make_workspace()
    y = np.empty(18)
    w_tmp = np.empty(6)
    n_steps = ref.shape[0]
    for s in range(n_steps):
        t = t0 + s * h
        row = log[s]
        row[L_T] = t
        for i in range(12):
            row[L_X + i] = x[i]
        for i in range(6):
            row[L_W + i] = w[i]
        for i in range(3):
            row[L_WIND + i] = wind[s, i]
        if mode == MODE_CONTINUOUS:
            for i in range(12):
                y[i] = x[i]
            for i in range(6):
                y[12 + i] = w[i]
            step_continuous(t, y, noise[s], ref[s], wind[s], f_ext[s], p, q, h, ws, w_tmp, row)
            for i in range(12):
                x[i] = y[i]
            for i in range(6):
                w[i] = y[12 + i]
        else:
            step_sampled(t, x, w, noise[s], ref[s, 0], wind[s], f_ext[s], p, q, h, n_sub, ws)
            _log_outputs(row, ws)


@njit_parallel
def run_batch(x: np.ndarray, w: np.ndarray, h: float, n_sub: int, ref: np.ndarray, noise: np.ndarray,
              wind: np.ndarray, p: np.ndarray, q: np.ndarray, pos_log: np.ndarray, u_log: np.ndarray,
              s0: int) -> None:
    """Step N independent vehicles (sampled mode) in parallel over vehicles, in place, for the
    ``noise.shape[1]`` periods that start at period index s0 (time s0·h).

    Shapes: x (N, 12), w (N, 6), ref (S, 3, REF_SIZE) shared, noise (N, chunk, 12) for this chunk,
    wind (N, S, 3), p (N, P_SIZE), q (Q_SIZE,), pos_log (N, S, 3) true positions at k·h, u_log (N, S, 4)
    controller outputs. Each vehicle runs exactly the ``step_sampled`` of the single runner.
    """
    n_veh, n_steps = x.shape[0], noise.shape[1]
    zero3 = np.zeros(3)
    for v in prange(n_veh):
        ws = make_workspace()
        u_out = ws[5]
        xv, wv, pv = x[v], w[v], p[v]
        for j in range(n_steps):
            s = s0 + j
            pos_log[v, s, 0] = xv[0]
            pos_log[v, s, 1] = xv[1]
            pos_log[v, s, 2] = xv[2]
            step_sampled(s * h, xv, wv, noise[v, j], ref[s, 0], wind[v, s], zero3, pv, q, h, n_sub, ws)
            for i in range(4):
                u_log[v, s, i] = u_out[i]


@njit
def plant_period(x: np.ndarray, w_sq_cmd: np.ndarray, wind: np.ndarray, q: np.ndarray, h: float, n_sub: int,
                 ws: tuple[np.ndarray, ...]) -> None:
    """The plant alone for one control period (the vehicle's seam): rotor commands in, state advanced.

    ``w_sq_cmd`` are the commanded squared rotor speeds (rad²/s², shape (4,)) that the autopilot sends;
    the plant delivers them (``loop.deliver``: clamped to its rotor limits, a stopped motor, all four at 0,
    stays at 0; mixed into U) and takes n_sub ODE3 sub-steps of h/n_sub: the second half of
    ``step_sampled``. The delivered U is left in ws[8], ω² in ws[9].
    """
    k1, k2, k3, yt, u_act, w_sq = ws[0], ws[1], ws[2], ws[3], ws[8], ws[9]
    omega_r = deliver(w_sq_cmd, q, u_act, w_sq)
    zero3 = np.zeros(3)
    hs = h / n_sub
    for _ in range(n_sub):
        plant_step(x, u_act, omega_r, wind, zero3, q, hs, k1, k2, k3, yt)
