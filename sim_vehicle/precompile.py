"""Compile and cache every numba kernel entry point (run by ``make`` at install time).

Each call below takes the same argument types as the real callers, so the on-disk cache that numba
writes beside the sources is what later runs load instead of compiling.

Old cache files are deleted first: numba checks only the timestamp of a function's own file, so a
kernel whose inlined helper (in another file) changed would otherwise load stale machine code.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path


def clear_cache() -> int:
    """Delete numba's cache files of our packages; returns how many."""
    n = 0
    for pkg in ("controllers", "sim_vehicle"):
        root = Path(__file__).resolve().parents[1] / pkg
        for path in list(root.rglob("*.nbi")) + list(root.rglob("*.nbc")):
            path.unlink(missing_ok=True)
            n += 1
    return n


def _fly_vehicle() -> None:
    """The vehicle's own entry points (plant period, control law and mixer called from Python)."""
    import math

    from link.command import CommandRequest
    from link.dialect import mav
    from sim_vehicle.vehicle.core import Vehicle, VehicleConfig

    v = Vehicle(VehicleConfig())
    nan = (math.nan,) * 7
    for cmd, params in ((mav.MAV_CMD_COMPONENT_ARM_DISARM, (1.0,) + (0.0,) * 6), (mav.MAV_CMD_NAV_TAKEOFF, nan)):
        v.execute(CommandRequest(command=cmd, params=params, src_system=255, src_component=190, confirmation=0), 0.0)
    for _ in range(20):
        v.tick(0.0)
    for law in ("csmc", "tsta", "pid"):
        v.autopilot.set_law(law)
        v.tick(0.0)
    from controllers._jit import wait_compiled

    wait_compiled(900.0)  # the vehicle's kernels compile on the background worker (controllers._jit.background)


def main() -> float:
    """Compile (and cache) every numba kernel; the seconds it took."""
    t0 = time.perf_counter()
    clear_cache()
    import numpy as np

    from controllers.interface import hold_reference
    from controllers.law import control_step
    from controllers.presets import preset
    from sim_vehicle.paper.scenarios import exp1, sim1, sim2
    from sim_vehicle.paper.simulate import simulate, simulate_batch

    control_step(0.0, np.zeros(12), np.zeros(6), hold_reference((0.0, 0.0, 1.0)), preset("default", "astrl"))
    simulate(sim1(), preset("paper-sim1", "astrl"), duration_s=0.05)
    simulate(sim2(), preset("paper-sim2", "astrl"), duration_s=0.05)
    simulate(exp1(), preset("default", "astrl"), duration_s=0.05)
    simulate_batch(exp1(), preset("default", "astrl"), [0, 1], duration_s=0.05, chunk_steps=3)
    _fly_vehicle()
    return time.perf_counter() - t0


def vehicle_kernels() -> None:
    """Compile (or load) the kernels ``sim-vehicle`` calls, for the types it calls them with, into the cache; the
    vehicle runs this as a child process at start (``Vehicle.prime_kernels``), without clearing the cache."""
    from controllers._jit import exit_with_parent, wait_compiled
    from sim_vehicle.vehicle.core import Vehicle, VehicleConfig
    from sim_vehicle.vehicle.runner import prime_kernels

    exit_with_parent()
    prime_kernels(Vehicle(VehicleConfig()), child=False)
    if not wait_compiled(900.0):
        raise SystemExit("numba kernels: compilation did not finish within 900 s")


if __name__ == "__main__":  # python -m sim_vehicle.precompile (make); --vehicle: the vehicle's child
    if sys.argv[1:] == ["--vehicle"]:
        vehicle_kernels()
    else:
        print(f"numba kernels compiled and cached in {main():.1f} s")
