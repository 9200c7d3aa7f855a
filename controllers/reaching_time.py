"""Reaching time of the unperturbed super-twisting algorithm (docs/paper.md §3).

Reduced system per channel (v = −w): σ̇ = −(k1/L)|σ|^½ sgn σ + v, v̇ = −(k2/L) sgn σ, with L ≡ 1 for TSTA
and L = L(σ) for ASTRL. ``sta_reaching_time`` is the exact closed form derived in docs/paper.md §3.3 for all
three eigenvalue cases of Ã = [[−k1/2, 1/2], [−k2, 0]]; ``lyapunov_bound`` is the Moreno–Osorio style
bound of §3.2; ``simulate_reaching_time`` integrates the 2-state system with ODE3 (for ASTRL, whose L
varies along the trajectory and has no closed form).
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg

from controllers._jit import njit
from controllers.errors import ControllerParamError
from controllers.smc import adaptive_gain, sgn


def _check(k1: float, k2: float, sigma0: float, v0: float) -> None:
    for name, val in (("k1", k1), ("k2", k2)):
        if not (math.isfinite(val) and val > 0.0):
            raise ControllerParamError(f"{name} must be > 0 (allowed range (0, inf)), got {val}")
    for name, val in (("sigma0", sigma0), ("v0", v0)):
        if not math.isfinite(val):
            raise ControllerParamError(f"{name} must be finite, got {val}")


def sta_reaching_time(k1: float, k2: float, sigma0: float, v0: float = 0.0) -> float:
    """Exact time (s) for the unperturbed STA to reach (σ, v) = (0, 0) from (σ0, v0).

    Uses T = (total variation of v)/k2, because |v̇| = k2 whenever σ ≠ 0 (docs/paper.md §3.3).
    """
    _check(k1, k2, sigma0, v0)
    x1 = math.copysign(math.sqrt(abs(sigma0)), sigma0) if sigma0 != 0.0 else 0.0
    x2 = v0
    disc = k1 * k1 - 8.0 * k2
    d = -(k1 / 4.0) * x1 + x2 / 2.0
    if disc > 0.0:  # real eigenvalues: σ changes sign at most once
        s = math.sqrt(disc)
        lam1, lam2 = (-k1 + s) / 4.0, (-k1 - s) / 4.0
        a1, a2 = (k1 + s) / 2.0, (k1 - s) / 2.0
        c1 = (x2 - a2 * x1) / s
        c2 = (a1 * x1 - x2) / s
        if c1 != 0.0 and -c2 / c1 > 1.0:
            rho = -c2 / c1
            v_star: float = s * c1 * rho ** (lam1 / (lam1 - lam2))
            return (abs(x2 - v_star) + abs(v_star)) / k2
        return abs(x2) / k2
    if disc == 0.0:  # double eigenvalue λ = −k1/4
        if d != 0.0 and -x1 / d > 0.0:
            eta = -x1 / d
            v_star = math.exp(-k1 / 4.0 * eta) * (x2 + eta * (-k2 * x1 + (k1 / 4.0) * x2))
            return (abs(x2 - v_star) + abs(v_star)) / k2
        return abs(x2) / k2
    # complex eigenvalues: infinitely many crossings, a geometric series of |v| at the crossings
    omega = math.sqrt(-disc) / 4.0
    q = math.exp(-math.pi * k1 / (4.0 * omega))
    phase = math.atan2(d / omega, x1)  # ξ1(η) ∝ cos(ωη − phase)
    theta = (phase + math.pi / 2.0) % math.pi
    if theta <= 1e-15:
        theta = math.pi
    eta1 = theta / omega
    v_star = math.exp(-k1 * eta1 / 4.0) * (
        x2 * math.cos(omega * eta1) + math.sin(omega * eta1) / omega * (-k2 * x1 + (k1 / 4.0) * x2))
    return (abs(x2 - v_star) + abs(v_star) * (1.0 + q) / (1.0 - q)) / k2


def frozen_astrl_reaching_time(k1: float, k2: float, alpha: float, beta: float, sigma0: float,
                               v0: float = 0.0, l_min: float | None = None) -> float:
    """STA time with L frozen at L(σ0): gains (k1/L0, k2/L0). A lower bound on ASTRL's time (§3.4)."""
    _check(k1, k2, sigma0, v0)
    if not 0.0 < alpha < 1.0:
        raise ControllerParamError(f"alpha must be in the open interval (0, 1), got {alpha}")
    if not beta > 0.0:
        raise ControllerParamError(f"beta must be > 0 (allowed range (0, inf)), got {beta}")
    l0 = adaptive_gain(sigma0, alpha, beta, alpha if l_min is None else l_min)
    return sta_reaching_time(k1 / l0, k2 / l0, sigma0, v0)


def sta_matrix(k1: float, k2: float, L: float = 1.0) -> np.ndarray:
    """A(L) = [[−k1/(2L), 1/2], [−k2/L, 0]] of ξ̇ = A ξ / |ξ1| (§3.1)."""
    return np.array([[-k1 / (2.0 * L), 0.5], [-k2 / L, 0.0]])


def lyapunov_bound(k1: float, k2: float, sigma0: float, v0: float = 0.0, Q: np.ndarray | None = None) -> float:
    """Finite-time bound T_c = 2 V(ξ0)^½ / γ with V = ξᵀPξ, AᵀP + PA = −Q, γ = λmin(P)^½ λmin(Q)/λmax(P)."""
    _check(k1, k2, sigma0, v0)
    q = np.eye(2) if Q is None else np.asarray(Q, dtype=float)
    a = sta_matrix(k1, k2)
    p = scipy.linalg.solve_continuous_lyapunov(a.T, -q)
    lp = np.linalg.eigvalsh(p)
    gamma = math.sqrt(lp[0]) * np.linalg.eigvalsh(q)[0] / lp[-1]
    xi0 = np.array([math.copysign(math.sqrt(abs(sigma0)), sigma0), v0])
    return float(2.0 * math.sqrt(xi0 @ p @ xi0) / gamma)


@njit
def _reach_rhs(sigma: float, v: float, k1: float, k2: float, alpha: float, beta: float, l_min: float,
               adaptive: bool) -> tuple[float, float]:
    lv = adaptive_gain(sigma, alpha, beta, l_min) if adaptive else 1.0
    s = sgn(sigma)
    return -(k1 / lv) * math.sqrt(abs(sigma)) * s + v, -(k2 / lv) * s


@njit
def _simulate_reach(sigma0: float, v0: float, k1: float, k2: float, alpha: float, beta: float, l_min: float,
                    adaptive: bool, h: float, t_max: float, sigma_tol: float, v_tol: float) -> float:
    sigma, v, t = sigma0, v0, 0.0
    n = int(t_max / h)
    for _ in range(n):
        if abs(sigma) < sigma_tol and abs(v) < v_tol:
            return t
        f1, g1 = _reach_rhs(sigma, v, k1, k2, alpha, beta, l_min, adaptive)
        f2, g2 = _reach_rhs(sigma + 0.5 * h * f1, v + 0.5 * h * g1, k1, k2, alpha, beta, l_min, adaptive)
        f3, g3 = _reach_rhs(sigma + 0.75 * h * f2, v + 0.75 * h * g2, k1, k2, alpha, beta, l_min, adaptive)
        sigma += h * (2.0 * f1 + 3.0 * f2 + 4.0 * f3) / 9.0
        v += h * (2.0 * g1 + 3.0 * g2 + 4.0 * g3) / 9.0
        t += h
    return math.nan


def simulate_reaching_time(k1: float, k2: float, sigma0: float, v0: float = 0.0, *, alpha: float | None = None,
                           beta: float = 1.0, l_min: float | None = None, h: float = 1e-4, t_max: float = 100.0,
                           sigma_tol: float = 1e-6, v_tol: float | None = None) -> float:
    """First time (s) the ODE3-integrated reduced system has |σ| < sigma_tol and |v| < v_tol.

    With ``alpha`` given the system is ASTRL (L = L(σ) with α, β, l_min), else TSTA. ``v_tol`` defaults to
    3·k2·h/α (v moves by at most that much per step). Returns NaN if not reached within ``t_max``.
    """
    _check(k1, k2, sigma0, v0)
    adaptive = alpha is not None
    a = 0.5 if alpha is None else float(alpha)
    if adaptive and not 0.0 < a < 1.0:
        raise ControllerParamError(f"alpha must be in the open interval (0, 1), got {alpha}")
    lm = a if l_min is None else l_min
    vt = 3.0 * k2 * h / (a if adaptive else 1.0) if v_tol is None else v_tol
    return float(_simulate_reach(float(sigma0), float(v0), float(k1), float(k2), a, float(beta), float(lm),
                                 adaptive, float(h), float(t_max), float(sigma_tol), float(vt)))
