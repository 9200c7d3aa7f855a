"""Soak: ``sim-vehicle --speed 10`` flying missions in a loop for ``--minutes`` (10) of wall time, recorded by
``gcs.client.Vehicle`` + ``gcs.recorder.Recorder``. Prints, each minute and at the end: missions completed,
the RSS of the client (this process) and of the vehicle process, their growth against the first minute's
reading (the warm-up: caches, channels, the first chunk), the client's loss (``Vehicle.link``: lost frames,
bursts, longest silence) and the battery. Targets (issue "Hold up in real conditions"): growth <= 20 % for
both, loss < 0.1 %, every mission completes (the battery refills while disarmed, as PX4 SITL's).

Each mission: upload (take-off, 3 waypoints 2 m around home, land), arm, MISSION_START, wait until landed
and disarmed (auto-disarm after landing).

Usage: python bench/soak.py [--minutes 10] [--speed 10]
"""

from __future__ import annotations

import argparse
import asyncio
import math
import os
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from _proc import stop_process  # noqa: E402  (bench/ is sys.path[0])

from gcs.client import MissionItem, Vehicle  # noqa: E402
from gcs.recorder import Recorder  # noqa: E402
from link.dialect import mav  # noqa: E402

BIN = Path(sys.executable).parent / "sim-vehicle"


def rss_mb(pid: int) -> float:
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    return math.nan


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def mission(home_lat: float, home_lon: float) -> list[MissionItem]:
    lat, lon = round(home_lat * 1e7), round(home_lon * 1e7)
    d = 180  # degE7: about 2 m
    pts = [(mav.MAV_CMD_NAV_TAKEOFF, lat, lon), (mav.MAV_CMD_NAV_WAYPOINT, lat + d, lon),
           (mav.MAV_CMD_NAV_WAYPOINT, lat + d, lon + d), (mav.MAV_CMD_NAV_WAYPOINT, lat, lon + d),
           (mav.MAV_CMD_NAV_LAND, lat, lon)]
    return [MissionItem(seq=i, frame=mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, command=cmd, current=int(i == 0),
                        autocontinue=1, param1=0.0, param2=0.3, param3=0.0, param4=math.nan, x=x, y=y, z=2.0)
            for i, (cmd, x, y) in enumerate(pts)]


async def wait_for(v: Vehicle, pred, timeout_s: float) -> bool:  # noqa: ANN001
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            if pred(v.state):
                return True
        except TypeError:
            pass
        await asyncio.sleep(0.05)
    return False


async def amain(args: argparse.Namespace) -> int:
    port = free_port()
    with tempfile.TemporaryDirectory() as tmp:
        log = open(Path(tmp) / "vehicle.log", "wb")  # noqa: SIM115
        proc = subprocess.Popen([str(BIN), "--out", f"udpout://127.0.0.1:{port}", "--speed", f"{args.speed:g}"],
                                stdout=log, stderr=subprocess.STDOUT)
        rec = Recorder(Path(tmp) / "soak.mcap")
        try:
            v = await Vehicle.connect(f"udpin://127.0.0.1:{port}", timeout_s=60.0, recorder=rec)
            await wait_for(v, lambda s: s.home is not None, 30.0)
            items = mission(v.state.home.lat_deg, v.state.home.lon_deg)
            t0 = time.monotonic()
            done = failed = 0
            first: tuple[float, float] | None = None
            next_report = t0 + 60.0
            print(f"soak: {args.minutes:g} min at --speed {args.speed:g}, client pid {os.getpid()}, "
                  f"vehicle pid {proc.pid}", flush=True)
            while time.monotonic() - t0 < args.minutes * 60.0:
                try:
                    await v.upload_mission(items)
                    await v.arm()
                    await v.start_mission()
                    ok = await wait_for(v, lambda s: s.armed, 10.0) and await wait_for(
                        v, lambda s: not s.armed and s.landed_state == "ON_GROUND", 120.0)
                    done += ok
                    failed += not ok
                except Exception as exc:  # noqa: BLE001 - counted and reported
                    failed += 1
                    print(f"  mission failed: {type(exc).__name__}: {exc}", flush=True)
                    await asyncio.sleep(1.0)
                now = time.monotonic()
                if now >= next_report:
                    next_report += 60.0
                    c, m = rss_mb(os.getpid()), rss_mb(proc.pid)
                    if first is None:
                        first = (c, m)
                    lk = v.link
                    print(f"  {(now - t0) / 60:4.1f} min: {done} missions ({failed} failed), client {c:6.1f} MB "
                          f"({100 * (c / first[0] - 1):+5.1f} %), "
                          f"vehicle {m:6.1f} MB ({100 * (m / first[1] - 1):+5.1f} %), "
                          f"lost {lk.lost_frames} of {lk.received_frames + lk.lost_frames} "
                          f"({100 * lk.loss_fraction:.3f} %) in {lk.bursts} bursts, longest silence "
                          f"{lk.longest_silence_s:.2f} s, battery {100 * (v.state.battery_fraction or 0):.0f} %",
                          flush=True)
            c, m = rss_mb(os.getpid()), rss_mb(proc.pid)
            first = first or (c, m)
            lk = v.link
            print(f"soak: {done} missions completed, {failed} failed; growth since minute 1: client "
                  f"{100 * (c / first[0] - 1):+.1f} % ({first[0]:.1f} -> {c:.1f} MB), vehicle "
                  f"{100 * (m / first[1] - 1):+.1f} % ({first[1]:.1f} -> {m:.1f} MB); loss "
                  f"{100 * lk.loss_fraction:.3f} % ({lk.lost_frames} frames, {lk.bursts} bursts)", flush=True)
            await v.close()
        finally:
            rec.close()
            stop_process(proc)
            log.close()
    return 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("--speed", type=float, default=10.0)
    return asyncio.run(amain(ap.parse_args()))


if __name__ == "__main__":
    sys.exit(main())
