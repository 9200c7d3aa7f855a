"""Cold start of ``sim-vehicle``: silences in its stream while numba compiles, and time to the first HEARTBEAT.

Starts the vehicle with ``NUMBA_CACHE_DIR`` set to a fresh temporary directory (a cold cache, as after a
``pip install`` or an edit of a controller; the shared cache is not touched; ``--warm`` keeps one directory
for every run, so runs after the first are warm), optionally with N CPU hogs, listens on a loopback UDP port,
arms and takes off as soon as the first HEARTBEAT arrives, and records the arrival time of every datagram for
``--seconds`` of wall time. Prints per run: wall s from spawn to the first HEARTBEAT, the longest wall silence
between two datagrams after the first one, datagrams and frames received, sequence gaps, simulated seconds per
wall second, the height reached, and the vehicle's log lines about compilation and falling behind.

No assertion on wall time; the exit code is 0 unless the vehicle did not start.

Usage: python bench/cold_start.py [--speed 0,1,10] [--hogs N] [--seconds S] [--warm]
"""

from __future__ import annotations

import argparse
import itertools
import os
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _proc import stop_process  # bench/ is sys.path[0] when a benchmark runs

os.environ["MAVLINK20"] = "1"
ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from pymavlink.dialects.v20 import common as mav  # noqa: E402

BIN = Path(sys.executable).parent / "sim-vehicle"


def run(speed: float, seconds: float, cache_dir: str) -> dict[str, object]:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.settimeout(0.05)
    port = sock.getsockname()[1]
    env = {**os.environ, "NUMBA_CACHE_DIR": cache_dir, "PYTHONPATH": str(ROOT)}
    t0 = time.monotonic()
    proc = subprocess.Popen([str(BIN), "--out", f"udpout://127.0.0.1:{port}", "--speed", str(speed), "-v"],
                            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    parser = mav.MAVLink(None, srcSystem=255, srcComponent=190)
    parser.robust_parsing = True
    arrivals: list[float] = []
    t_hb: float | None = None
    frames = gaps = 0
    last_seq: int | None = None
    first_boot_ms: int | None = None
    last_boot_ms = 0
    z_max = 0.0
    sent: list[str] = []
    vehicle_addr = None
    try:
        while time.monotonic() - t0 < seconds + (0 if arrivals else 60):
            if arrivals and time.monotonic() - arrivals[0] > seconds:
                break
            try:
                data, vehicle_addr = sock.recvfrom(65535)
            except TimeoutError:
                if proc.poll() is not None:
                    break
                continue
            now = time.monotonic()
            arrivals.append(now)
            for m in parser.parse_buffer(data) or []:
                frames += 1
                seq = m.get_seq()
                if last_seq is not None and seq != (last_seq + 1) % 256:
                    gaps += (seq - last_seq - 1) % 256
                last_seq = seq
                name = m.get_type()
                if name == "HEARTBEAT" and t_hb is None:
                    t_hb = now - t0
                if name in ("ATTITUDE", "LOCAL_POSITION_NED"):
                    if first_boot_ms is None:
                        first_boot_ms = m.time_boot_ms
                    last_boot_ms = max(last_boot_ms, m.time_boot_ms)
                if name == "LOCAL_POSITION_NED":
                    z_max = max(z_max, -m.z)
            if t_hb is not None and not sent:  # arm, then take off (MAVSDK's sequence)
                for cmd, params in ((400, (1, 0, 0, 0, 0, 0, 0)), (22, (0, 0, 0, float("nan"), float("nan"),
                                                                        float("nan"), float("nan")))):
                    msg = mav.MAVLink_command_long_message(1, 1, cmd, 0, *params)
                    sock.sendto(msg.pack(parser), vehicle_addr)
                    sent.append(str(cmd))
    finally:
        stop_process(proc)
        sock.close()
    err = proc.stderr.read().decode(errors="replace") if proc.stderr else ""
    silences = [b - a for a, b in itertools.pairwise(arrivals)]
    wall = (arrivals[-1] - arrivals[0]) if len(arrivals) > 1 else 0.0
    notes = [ln for ln in err.splitlines() if "compiled" in ln or " ready " in ln or "behind" in ln or "slipped" in ln
             or "Traceback" in ln or "cache" in ln]
    return {"speed": speed, "first_heartbeat_s": t_hb, "max_silence_s": max(silences, default=float("nan")),
            "datagrams": len(arrivals), "frames": frames, "seq_gaps": gaps, "z_max_m": z_max,
            "sim_per_wall": ((last_boot_ms - (first_boot_ms or 0)) / 1e3 / wall) if wall else 0.0, "notes": notes}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--speed", default="1", help="comma-separated speeds, one run each")
    ap.add_argument("--hogs", type=int, default=0, help="CPU hogs (python3 -c 'while True: pass') during the runs")
    ap.add_argument("--seconds", type=float, default=20.0, help="wall s recorded after the first datagram")
    ap.add_argument("--warm", action="store_true", help="one cache directory for all runs (warm after the first)")
    args = ap.parse_args()
    hogs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(args.hogs)]
    ok = True
    try:
        with tempfile.TemporaryDirectory() as shared:
            for s in (float(x) for x in args.speed.split(",")):
                with tempfile.TemporaryDirectory() as fresh:
                    r = run(s, args.seconds, shared if args.warm else fresh)
                ok = ok and r["first_heartbeat_s"] is not None
                hb = r["first_heartbeat_s"]
                print(f"speed {s:g} hogs {args.hogs} {'warm' if args.warm else 'cold'}: first HEARTBEAT "
                      f"{hb if hb is None else round(hb, 2)} s, longest silence {r['max_silence_s']:.3f} s, "
                      f"{r['datagrams']} datagrams, {r['frames']} frames, {r['seq_gaps']} seq gaps, "
                      f"{r['sim_per_wall']:.2f} sim s/wall s, max height {r['z_max_m']:.2f} m", flush=True)
                for n in r["notes"]:
                    print("   ", n)
    finally:
        for h in hogs:
            stop_process(h, 1.0)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
