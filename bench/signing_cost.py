"""What MAVLink 2 signing costs the vehicle: its control period (tick: control law, plant, telemetry encoded) and a
ground station's decode, signed against unsigned, in the same process.

Vehicle: ``--seconds`` (20) of simulation time (2000 periods of 10 ms) of a ``sim_vehicle.vehicle.Vehicle`` on the
ground, twice: without a key and with one (every frame signed: SHA-256 over it, 13 bytes more). Ground station: the
frames of those ticks decoded by a ``link.codec.Codec`` without and with a ``SigningSession`` (every frame checked:
SHA-256, the replay table). Best of ``-r`` (3) repeats; each line prints the ratio signed / unsigned of the wall time.
The numba kernels are compiled (or loaded from the cache) before timing.

Usage: python bench/signing_cost.py [--seconds S] [-r REPEATS]
"""

from __future__ import annotations

import argparse
import hashlib
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from link.codec import Codec  # noqa: E402
from link.signing_session import SigningSession  # noqa: E402
from sim_vehicle.vehicle.core import H_S, Vehicle, VehicleConfig  # noqa: E402

KEY = hashlib.sha256(b"bench").digest()


def ticks(key: bytes | None, n: int) -> tuple[float, list[bytes]]:
    v = Vehicle(VehicleConfig(), signing=SigningSession(key, clock=time.time) if key else None)
    v.tick(0.0)  # first period: kernels from the cache
    out: list[bytes] = []
    t0 = time.perf_counter()
    for i in range(n):
        out.extend(v.tick(i * H_S))
    return time.perf_counter() - t0, out


def decode(key: bytes | None, frames: list[bytes]) -> float:
    rx = Codec(sysid=255, compid=190, signing=SigningSession(key, clock=time.time) if key else None)
    t0 = time.perf_counter()
    got = sum(len(rx.decode_datagram(f)) for f in frames)
    dt = time.perf_counter() - t0
    if got != len(frames):
        raise SystemExit(f"decoded {got} of {len(frames)} frames: the bench is broken")
    return dt


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("-r", "--repeats", type=int, default=3)
    a = ap.parse_args()
    n = round(a.seconds / H_S)
    from controllers._jit import wait_compiled
    ticks(None, 10)
    wait_compiled(300.0)
    best = {"unsigned": (float("inf"), 0.0), "signed": (float("inf"), 0.0)}
    frames: dict[str, list[bytes]] = {}
    for _ in range(a.repeats):
        for name, key in (("unsigned", None), ("signed", KEY)):
            t, out = ticks(key, n)
            frames[name] = out
            d = decode(key, out)
            best[name] = (min(best[name][0], t), d if best[name][1] == 0.0 else min(best[name][1], d))
    (tu, du), (ts, ds) = best["unsigned"], best["signed"]
    nf = len(frames["signed"])
    print(f"vehicle tick, {n} periods, {nf} frames: unsigned {tu * 1e6 / n:.0f} us/period, signed "
          f"{ts * 1e6 / n:.0f} us/period, ratio signed/unsigned {ts / tu:.3f}")
    print(f"ground-station decode of {nf} frames: unsigned {du * 1e6 / nf:.1f} us/frame, signed "
          f"{ds * 1e6 / nf:.1f} us/frame, ratio signed/unsigned {ds / du:.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
