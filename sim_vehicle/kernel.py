"""The compiled closed-loop stepper: plant + controller, one vehicle or a batch, in one implementation.

Two evaluation rules (PAPER_SPEC §2.6):

* ``MODE_CONTINUOUS`` (Simulink-like, the paper's reproductions): the controller runs inside the ODE
  right-hand side at every ODE3 stage and its integrators w are ODE states.
* ``MODE_SAMPLED`` (the onboard autopilot): the controller runs once per control period h, its input is
  held, the plant takes ``n_sub`` ODE3 sub-steps of h/n_sub, and ``w += h·ẇ``.

Sensor noise, wind and external force are sampled once per control period (zero-order hold) and passed
in as arrays drawn by the caller from its seeded generator, so runs are reproducible and the kernel
holds no random state. ``step_sampled`` is the single step that the batch runner, the single runner and
(later) the vehicle process share.
"""

from __future__ import annotations

import numpy as np

from controllers._jit import njit, njit_parallel, prange
from controllers.law import control
from controllers.params import D_SIZE
from sim_vehicle.dynamics import actuate, ground_contact, plant_deriv
from sim_vehicle.integrator import C2, C3, combine, stage_point

MODE_CONTINUOUS, MODE_SAMPLED = 0, 1

# ---- per-step log row ----
L_T = 0  # time, s
L_X = 1  # 12: true state
L_U = 13  # 4: controller output (after the controller's saturation)
L_UACT = 17  # 4: inputs the rotors delivered
L_W = 21  # 6: integrator states
L_DIAG = 27  # D_SIZE: σ, e, ė, L, desired attitude
L_WIND = L_DIAG + D_SIZE  # 3: wind velocity
L_SIZE = L_WIND + 3

# ---- workspace rows ----
_K1, _K2, _K3, _YT, _XM, _U, _WDOT, _DIAG, _UACT, _WSQ = range(10)
_WS_ROWS, _WS_COLS = 10, 32


@njit
def make_workspace() -> np.ndarray:
    """Scratch memory for one vehicle, shape (10, 32)."""
    return np.zeros((_WS_ROWS, _WS_COLS))


@njit
def plant_step(x: np.ndarray, u_act: np.ndarray, omega_r: float, wind: np.ndarray, f_ext: np.ndarray,
               q: np.ndarray, h: float, ws: np.ndarray) -> None:
    """One ODE3 step of the plant alone with inputs held (in place on x, shape (12,))."""
    k1, k2, k3, yt = ws[_K1], ws[_K2], ws[_K3], ws[_YT]
    plant_deriv(x, u_act, omega_r, wind, f_ext, q, k1)
    stage_point(x, k1, C2, h, 12, yt)
    plant_deriv(yt, u_act, omega_r, wind, f_ext, q, k2)
    stage_point(x, k2, C3, h, 12, yt)
    plant_deriv(yt, u_act, omega_r, wind, f_ext, q, k3)
    combine(x, k1, k2, k3, h, 12)
    ground_contact(x, q)


@njit
def step_sampled(t: float, x: np.ndarray, w: np.ndarray, noise: np.ndarray, ref: np.ndarray, wind: np.ndarray,
                 f_ext: np.ndarray, p: np.ndarray, q: np.ndarray, h: float, n_sub: int, ws: np.ndarray) -> None:
    """Sampled control: measure, control once, hold the input over n_sub plant sub-steps, ``w += h·ẇ``.

    Leaves the controller output, delivered input and diagnostics of time t in the workspace rows.
    """
    xm, u, wdot, diag, u_act, w_sq = ws[_XM], ws[_U], ws[_WDOT], ws[_DIAG], ws[_UACT], ws[_WSQ]
    for i in range(12):
        xm[i] = x[i] + noise[i]
    control(t, xm, w, ref, p, u, wdot, diag)
    omega_r = actuate(u, q, u_act, w_sq)
    hs = h / n_sub
    for _ in range(n_sub):
        plant_step(x, u_act, omega_r, wind, f_ext, q, hs, ws)
    for i in range(6):
        w[i] += h * wdot[i]


@njit
def _cl_deriv(t: float, y: np.ndarray, ref: np.ndarray, noise: np.ndarray, wind: np.ndarray, f_ext: np.ndarray,
              p: np.ndarray, q: np.ndarray, dy: np.ndarray, ws: np.ndarray) -> None:
    """Closed-loop right-hand side over y = [x (12), w (6)]: the controller runs at this stage."""
    xm, u, diag, u_act, w_sq = ws[_XM], ws[_U], ws[_DIAG], ws[_UACT], ws[_WSQ]
    for i in range(12):
        xm[i] = y[i] + noise[i]
    control(t, xm, y[12:18], ref, p, u, dy[12:18], diag)
    omega_r = actuate(u, q, u_act, w_sq)
    plant_deriv(y[:12], u_act, omega_r, wind, f_ext, q, dy[:12])


@njit
def step_continuous(t: float, y: np.ndarray, noise: np.ndarray, ref3: np.ndarray, wind: np.ndarray,
                    f_ext: np.ndarray, p: np.ndarray, q: np.ndarray, h: float, ws: np.ndarray,
                    log_u: np.ndarray, log_uact: np.ndarray, log_diag: np.ndarray) -> None:
    """One ODE3 step of the closed loop with the controller in every stage. ref3: (3, REF_SIZE) at the
    stage times t, t + h/2, t + 3h/4. The first stage's controller output is copied to the log rows."""
    k1, k2, k3, yt = ws[_K1], ws[_K2], ws[_K3], ws[_YT]
    n = 18
    _cl_deriv(t, y, ref3[0], noise, wind, f_ext, p, q, k1, ws)
    log_u[:] = ws[_U, :4]
    log_uact[:] = ws[_UACT, :4]
    log_diag[:] = ws[_DIAG, :D_SIZE]
    stage_point(y, k1, C2, h, n, yt)
    _cl_deriv(t + C2 * h, yt, ref3[1], noise, wind, f_ext, p, q, k2, ws)
    stage_point(y, k2, C3, h, n, yt)
    _cl_deriv(t + C3 * h, yt, ref3[2], noise, wind, f_ext, p, q, k3, ws)
    combine(y, k1, k2, k3, h, n)
    ground_contact(y, q)


@njit
def run(mode: int, x: np.ndarray, w: np.ndarray, t0: float, h: float, n_sub: int, ref: np.ndarray,
        noise: np.ndarray, wind: np.ndarray, f_ext: np.ndarray, p: np.ndarray, q: np.ndarray,
        log: np.ndarray) -> None:
    """Run len(ref) control periods from (x, w) at t0, in place; row k of ``log`` is the sample at t0 + k·h.

    Shapes: x (12,), w (6,), ref (S, 3, REF_SIZE), noise (S, 12), wind (S, 3), f_ext (S, 3), log (S, L_SIZE).
    """
    ws = make_workspace()
    y = np.empty(18)
    n_steps = ref.shape[0]
    for s in range(n_steps):
        t = t0 + s * h
        row = log[s]
        row[L_T] = t
        row[L_X : L_X + 12] = x
        row[L_W : L_W + 6] = w
        row[L_WIND : L_WIND + 3] = wind[s]
        if mode == MODE_CONTINUOUS:
            y[:12] = x
            y[12:] = w
            step_continuous(t, y, noise[s], ref[s], wind[s], f_ext[s], p, q, h, ws,
                            row[L_U : L_U + 4], row[L_UACT : L_UACT + 4], row[L_DIAG : L_DIAG + D_SIZE])
            x[:] = y[:12]
            w[:] = y[12:]
        else:
            step_sampled(t, x, w, noise[s], ref[s, 0], wind[s], f_ext[s], p, q, h, n_sub, ws)
            row[L_U : L_U + 4] = ws[_U, :4]
            row[L_UACT : L_UACT + 4] = ws[_UACT, :4]
            row[L_DIAG : L_DIAG + D_SIZE] = ws[_DIAG, :D_SIZE]


@njit_parallel
def run_batch(x: np.ndarray, w: np.ndarray, t0: float, h: float, n_sub: int, ref: np.ndarray,
              noise: np.ndarray, wind: np.ndarray, p: np.ndarray, q: np.ndarray, pos_log: np.ndarray,
              u_log: np.ndarray) -> None:
    """Step N independent vehicles (sampled mode) for S periods, in parallel over vehicles, in place.

    Shapes: x (N, 12), w (N, 6), ref (S, 3, REF_SIZE) shared, noise (N, S, 12), wind (N, S, 3),
    p (N, P_SIZE), q (Q_SIZE,), pos_log (N, S, 3) true positions at t0 + k·h, u_log (N, S, 4) controller
    outputs. Each vehicle runs exactly the ``step_sampled`` of the single runner.
    """
    n_veh, n_steps = x.shape[0], ref.shape[0]
    zero3 = np.zeros(3)
    for v in prange(n_veh):
        ws = make_workspace()
        xv, wv = x[v], w[v]
        for s in range(n_steps):
            pos_log[v, s, 0] = xv[0]
            pos_log[v, s, 1] = xv[1]
            pos_log[v, s, 2] = xv[2]
            step_sampled(t0 + s * h, xv, wv, noise[v, s], ref[s, 0], wind[v, s], zero3, p[v], q, h, n_sub, ws)
            for i in range(4):
                u_log[v, s, i] = ws[_U, i]
