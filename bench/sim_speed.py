"""Simulation speed: ours against RotorPy in one invocation, plus the batch and whole-process figures.

Prints simulated seconds per wall second for
  1. Simulation II with ASTRL (noise and wind on), 1000 s after a warm-up run, in this process;
  2. RotorPy 3.0.0's own circle (Crazyflie, SE3 controller, 100 Hz) for 100 s after a warm-up run;
and their ratio (target: ours >= 50x RotorPy). Then the same figure from outside, as whole processes:
  (T(sim-vehicle reproduce sim2 --law astrl --duration 1000) - T(... --duration 100)) / 900 s;
then the batch figure: N = 1000 Experiment I realisations stepped together, in vehicle-steps per second
(target >= 1,000,000), against one vehicle stepped alone in the same process; and the wall time of a
whole `sim-vehicle reproduce` process with a 10 ms run (start-up, imports and cached kernels).

Usage: python bench/sim_speed.py [--rotorpy-seconds S] [--batch N] [--json PATH]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

BIN = Path(sys.executable).parent / "sim-vehicle"


def ours_rate(duration_s: float) -> float:
    from controllers.presets import preset
    from sim_vehicle.paper.scenarios import sim2
    from sim_vehicle.paper.simulate import simulate

    p = preset("paper-sim2", "astrl")
    simulate(sim2(), p, duration_s=10.0)  # warm-up: loads the cached kernels
    t0 = time.perf_counter()
    tr = simulate(sim2(), p, duration_s=duration_s)
    wall = time.perf_counter() - t0
    assert np.all(np.isfinite(tr.x))
    return duration_s / wall


def rotorpy_rate(duration_s: float) -> float:
    from rotorpy.controllers.quadrotor_control import SE3Control
    from rotorpy.environments import Environment
    from rotorpy.trajectories.circular_traj import ThreeDCircularTraj
    from rotorpy.vehicles.crazyflie_params import quad_params
    from rotorpy.vehicles.multirotor import Multirotor

    def make() -> Environment:
        traj = ThreeDCircularTraj(center=np.zeros(3), radius=np.array([2.0, 2.0, 0.0]), freq=np.array([0.2, 0.2, 0.0]))
        return Environment(vehicle=Multirotor(quad_params), controller=SE3Control(quad_params), trajectory=traj,
                           sim_rate=100)

    make().run(t_final=2.0, use_mocap=False, terminate=False, plot=False)  # warm-up
    env = make()
    t0 = time.perf_counter()
    env.run(t_final=duration_s, use_mocap=False, terminate=False, plot=False)
    return duration_s / (time.perf_counter() - t0)


def process_time(*args: str) -> float:
    t0 = time.perf_counter()
    subprocess.run([str(BIN), *args], check=True, capture_output=True, timeout=600)
    return time.perf_counter() - t0


def outside_rate(repeats: int = 3) -> tuple[float, float, float]:
    short = min(process_time("reproduce", "sim2", "--law", "astrl", "--duration", "100") for _ in range(repeats))
    long = min(process_time("reproduce", "sim2", "--law", "astrl", "--duration", "1000") for _ in range(repeats))
    return 900.0 / (long - short), short, long


def batch_rates(n: int) -> tuple[float, float]:
    from controllers.presets import preset
    from sim_vehicle.paper.scenarios import exp1
    from sim_vehicle.paper.simulate import simulate, simulate_batch

    p = preset("default", "astrl")
    sc = exp1()
    simulate_batch(sc, p, [0, 1], duration_s=1.0)  # warm-up
    simulate(sc, p, duration_s=1.0)
    t0 = time.perf_counter()
    single = simulate(sc, p, seed=0)
    single_rate = single.t_s.size / (time.perf_counter() - t0)
    t0 = time.perf_counter()
    res = simulate_batch(sc, p, list(range(n)))
    wall = time.perf_counter() - t0
    assert np.all(np.isfinite(res.pos_enu_m))
    return res.pos_enu_m.shape[0] * res.pos_enu_m.shape[1] / wall, single_rate


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rotorpy-seconds", type=float, default=100.0)
    ap.add_argument("--batch", type=int, default=1000)
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()

    ours = ours_rate(1000.0)
    print(f"ours    Simulation II, ASTRL, noise+wind: {ours:10.0f} sim-s/wall-s ({ours:.0f}x real time)")
    theirs = rotorpy_rate(args.rotorpy_seconds)
    print(f"RotorPy circle, SE3 control, 100 Hz:      {theirs:10.1f} sim-s/wall-s")
    print(f"ratio ours / RotorPy:                     {ours / theirs:10.1f}x   (target >= 50x)")
    outside, t100, t1000 = outside_rate()
    print(f"outside, whole processes: 100 s run {t100:.2f} s, 1000 s run {t1000:.2f} s "
          f"-> {outside:.0f} sim-s/wall-s ({outside / theirs:.1f}x RotorPy)")
    batch, single = batch_rates(args.batch)
    print(f"batch   N={args.batch} Experiment I runs:      {batch:12.0f} vehicle-steps/s   (target >= 1,000,000)")
    print(f"single  one Experiment I run:             {single:12.0f} vehicle-steps/s   (batch / single = "
          f"{batch / single:.1f}x)")
    startup = min(process_time("reproduce", "exp1", "--law", "astrl", "--duration", "0.01") for _ in range(3))
    print(f"start-up: a whole 'sim-vehicle reproduce exp1 --duration 0.01' process takes {startup:.2f} s")
    if args.json:
        args.json.write_text(json.dumps({
            "ours_sim_s_per_s": ours, "rotorpy_sim_s_per_s": theirs, "ratio": ours / theirs,
            "outside_sim_s_per_s": outside, "batch_vehicle_steps_per_s": batch,
            "single_vehicle_steps_per_s": single, "startup_s": startup}, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
