"""Run a scenario with a controller: one vehicle (full log) or a batch (positions and inputs).

Random streams: the seed spawns one independent generator per source (noise, then each wind model), so a
batch vehicle with seed s draws exactly what a single run with seed s draws.
"""

from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, replace

import numpy as np

from controllers._jit import num_threads
from controllers.params import D_ATT, D_E, D_EDOT, D_L, D_SIGMA, ControlParams
from sim_vehicle.errors import SimParamError
from sim_vehicle.paper.scenarios import Scenario
from sim_vehicle.physics.integrator import C2, C3
from sim_vehicle.physics.kernel import (
    L_DIAG,
    L_SIZE,
    L_T,
    L_U,
    L_UACT,
    L_W,
    L_WIND,
    L_X,
    run,
    run_batch,
)
from sim_vehicle.physics.params import Plant
from sim_vehicle.physics.wind import wind_series


@dataclass(frozen=True)
class Trajectory:
    """One run, sampled once per control period at t_k = k·h (before the step from t_k).

    Attributes (S samples): t_s (S,); x (S, 12) true state ENU; u (S, 4) controller output [N, N, N, N·m]
    (sampled mode: after the yaw limit of the rotor-command step, ``physics.loop``); u_act (S, 4) delivered
    by the rotors; w (S, 6) integrators; sigma, e, e_dot, L (S, 6) per channel
    (attitude channels in degrees in degree mode); att_d_rad (S, 3) desired φ, θ, ψ; wind_m_s (S, 3).
    """

    t_s: np.ndarray
    x: np.ndarray
    u: np.ndarray
    u_act: np.ndarray
    w: np.ndarray
    sigma: np.ndarray
    e: np.ndarray
    e_dot: np.ndarray
    L: np.ndarray
    att_d_rad: np.ndarray
    wind_m_s: np.ndarray

    @classmethod
    def from_log(cls, log: np.ndarray) -> Trajectory:
        d = log[:, L_DIAG:]
        return cls(
            t_s=log[:, L_T].copy(), x=log[:, L_X : L_X + 12].copy(), u=log[:, L_U : L_U + 4].copy(),
            u_act=log[:, L_UACT : L_UACT + 4].copy(), w=log[:, L_W : L_W + 6].copy(),
            sigma=d[:, D_SIGMA : D_SIGMA + 6].copy(), e=d[:, D_E : D_E + 6].copy(),
            e_dot=d[:, D_EDOT : D_EDOT + 6].copy(), L=d[:, D_L : D_L + 6].copy(),
            att_d_rad=d[:, D_ATT : D_ATT + 3].copy(), wind_m_s=log[:, L_WIND : L_WIND + 3].copy(),
        )


def _n_steps(scenario: Scenario, duration_s: float | None) -> int:
    d = scenario.duration_s if duration_s is None else duration_s
    if not (math.isfinite(d) and d > 0.0):
        raise SimParamError(f"duration must be a positive number of seconds, got {d}")
    return max(1, int(round(d / scenario.h_s)))


def _stage_references(scenario: Scenario, t_s: np.ndarray) -> np.ndarray:
    """Reference at the three ODE3 stage times of every step, shape (S, 3, REF_SIZE)."""
    h = scenario.h_s
    return np.stack([scenario.reference(t_s), scenario.reference(t_s + C2 * h),
                     scenario.reference(t_s + C3 * h)],
                    axis=1)


def _rngs(scenario: Scenario, seed: int) -> list[np.random.Generator]:
    """[noise generator, one per wind model], spawned from the seed."""
    seqs = np.random.SeedSequence(seed).spawn(1 + len(scenario.winds))
    return [np.random.default_rng(s) for s in seqs]


def plant_for(scenario: Scenario, params: ControlParams) -> Plant:
    """The scenario's plant with the rotational-drag form the controller's model assumes (they must agree)."""
    return replace(scenario.plant, drag=params.model.drag)


def disturbances(scenario: Scenario, seed: int, n: int) -> tuple[np.ndarray, np.ndarray]:
    """The sensor noise and the wind a single run with ``seed`` flies through, for its ``n`` samples.

    Returns (noise (n, 12), added to the measured state [x, y, z m, φ, θ, ψ rad, velocities m/s, rates
    rad/s]; wind (n, 3) ENU m/s). ``simulate`` draws exactly these, so a figure can show them."""
    t = np.arange(n) * scenario.h_s
    rngs = _rngs(scenario, seed)
    noise = scenario.noise.sample(n, rngs[0]) if scenario.noise is not None else np.zeros((n, 12))
    return noise, wind_series(scenario.winds, t, rngs[1:])


def simulate(scenario: Scenario, params: ControlParams, *, seed: int = 0,
             duration_s: float | None = None) -> Trajectory:
    """Fly one scenario with one law; deterministic for a given seed."""
    n = _n_steps(scenario, duration_s)
    t = np.arange(n) * scenario.h_s
    noise, wind = disturbances(scenario, seed, n)
    f_ext = np.zeros((n, 3))
    log = np.zeros((n, L_SIZE))
    x = np.array(scenario.x0, dtype=float)
    w = np.zeros(6)
    run(scenario.mode, x, w, 0.0, scenario.h_s, scenario.n_sub, _stage_references(scenario, t), noise, wind,
        f_ext,
        params.vector(), plant_for(scenario, params).vector(), log)
    return Trajectory.from_log(log)


@dataclass(frozen=True)
class BatchResult:
    """N runs of one scenario: t_s (S,), pos_enu_m (N, S, 3) true positions, u (N, S, 4) controller
    outputs."""

    t_s: np.ndarray
    pos_enu_m: np.ndarray
    u: np.ndarray


def simulate_batch(scenario: Scenario, params: ControlParams | list[ControlParams],
                   seeds: np.ndarray | list[int],
                   *, duration_s: float | None = None, chunk_steps: int = 500) -> BatchResult:
    """Fly N independent realisations (one per seed) of a sampled-mode scenario together.

    Noise is drawn in chunks of ``chunk_steps`` so memory stays bounded; the draws equal a single run's.
    """
    from sim_vehicle.physics.kernel import MODE_SAMPLED

    if scenario.mode != MODE_SAMPLED:
        raise SimParamError("batch runs use the sampled (autopilot) evaluation; this scenario is continuous")
    seeds = [int(s) for s in seeds]
    n_veh = len(seeds)
    plist = params if isinstance(params, list) else [params] * n_veh
    if len(plist) != n_veh:
        raise SimParamError(f"need one parameter set per seed, got {len(plist)} for {n_veh} seeds")
    n = _n_steps(scenario, duration_s)
    t = np.arange(n) * scenario.h_s
    p = np.stack([pp.vector() for pp in plist])
    q = plant_for(scenario, plist[0]).vector()
    rngs = [_rngs(scenario, s) for s in seeds]
    wind = np.stack([wind_series(scenario.winds, t, r[1:]) for r in rngs])
    ref = _stage_references(scenario, t)
    x = np.tile(np.asarray(scenario.x0, dtype=float), (n_veh, 1))
    w = np.zeros((n_veh, 6))
    pos = np.zeros((n_veh, n, 3))
    u = np.zeros((n_veh, n, 4))
    noise = np.zeros((n_veh, min(chunk_steps, n), 12))
    sensor = scenario.noise
    n_threads = max(1, min(num_threads(), n_veh))  # the kernel's threads: one in a campaign's Dask worker

    def draw(buf: np.ndarray, first: int) -> None:  # the same draws as a single run's, into the buffer
        for v in range(first, n_veh, n_threads):
            sensor.sample_into(buf[v], rngs[v][0])  # type: ignore[union-attr]

    with ThreadPoolExecutor(n_threads) as pool:  # numpy's generators release the GIL while filling
        for start in range(0, n, chunk_steps):
            m = min(n, start + chunk_steps) - start
            buf = noise if m == noise.shape[1] else np.zeros((n_veh, m, 12))
            if sensor is not None:
                list(pool.map(lambda k, b=buf: draw(b, k), range(n_threads)))
            run_batch(x, w, scenario.h_s, scenario.n_sub, ref, buf, wind, p, q, pos, u, start)
    return BatchResult(t_s=t, pos_enu_m=pos, u=u)
