"""A 100-waypoint mission through a proxy that drops datagrams each way: successes per ground station.

For each client (``gcs`` = our gcs.client, ``pymavlink`` = a plain client with 5 re-sends per step,
``mavsdk`` = MAVSDK-Python's mission_raw at its defaults), one ``sim-vehicle`` sends through
``tests/interop/lossy_proxy.py``; each trial k seeds the proxy's two RNGs (each way) with k and uploads
then downloads a mission made from seed k. A trial succeeds when the download equals the upload.
Prints one line per trial (time or the error, datagrams dropped each way) and successes per client. After
a failed trial the next one waits 6 s, so that the vehicle has ended the failed transaction (5 s of
silence): MAVSDK's next instance has the same ids, and the old re-requests would reach it.

Usage: python bench/lossy_mission.py [--trials 5] [--loss 0.2] [--items 100] [--clients gcs,pymavlink,mavsdk]
"""

from __future__ import annotations

import argparse
import socket
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench._proc import stop_process  # noqa: E402
from tests.interop.lossy_clients import make_mission, run_gcs, run_mavsdk, run_pymavlink  # noqa: E402
from tests.interop.lossy_proxy import LossyProxy, RandomDrop  # noqa: E402

BIN = Path(sys.executable).parent / "sim-vehicle"


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def free_tcp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def trials(client: str, n: int, loss: float, n_items: int, speed: str) -> int:
    client_port = free_port()
    ok_count = 0
    with LossyProxy(client_port) as proxy:
        vehicle = subprocess.Popen([str(BIN), "--out", f"udpout://127.0.0.1:{proxy.vehicle_port}", "--speed", speed],
                                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            for k in range(n):
                proxy.set_drops(to_client=RandomDrop(loss, seed=1000 + k), to_vehicle=RandomDrop(loss, seed=2000 + k))
                before = {key: c.dropped for key, c in proxy.counts.items()}
                items = make_mission(k, n_items)
                t0 = time.monotonic()
                if client == "gcs":
                    ok, detail = run_gcs(client_port, items)
                elif client == "pymavlink":
                    ok, detail = run_pymavlink(client_port, items)
                else:
                    ok, detail = run_mavsdk(client_port, free_tcp_port(), items)
                drops = {key: c.dropped - before[key] for key, c in proxy.counts.items()}
                ok_count += ok
                if not ok:  # let the vehicle end the failed transaction (5 s of silence) before the next trial
                    time.sleep(6.0)
                print(f"  {client:9s} trial {k}: {'OK  ' if ok else 'FAIL'} {detail}  ({time.monotonic() - t0:.1f} s"
                      f" incl. connect; dropped {drops['to_client']} to the client, {drops['to_vehicle']} to the"
                      f" vehicle)", flush=True)
        finally:
            stop_process(vehicle)
    return ok_count


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=5)
    ap.add_argument("--loss", type=float, default=0.2)
    ap.add_argument("--items", type=int, default=100)
    ap.add_argument("--clients", default="gcs,pymavlink,mavsdk")
    ap.add_argument("--speed", default="1")
    args = ap.parse_args()
    clients = [c for c in args.clients.split(",") if c]
    bad = set(clients) - {"gcs", "pymavlink", "mavsdk"}
    if bad:
        ap.error(f"unknown clients: {', '.join(sorted(bad))}")
    print(f"{args.items}-item mission, upload + download, {args.loss:.0%} of datagrams dropped each way,"
          f" {args.trials} seeded trials per client")
    results = {c: trials(c, args.trials, args.loss, args.items, args.speed) for c in clients}
    for c, ok in results.items():
        print(f"{c:9s} {ok}/{args.trials}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
