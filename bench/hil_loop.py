"""Two-process lockstep speed: ``sim-vehicle hil`` + ``sim-vehicle autopilot`` at ``--speed 0`` against the
one-process ``sim-vehicle --speed 0``, in the same run.

Each configuration runs for ``--seconds`` of wall time after a ``--warmup``; simulated time is read from the
autopilot's (or vehicle's) LOCAL_POSITION_NED ``time_boot_ms`` on a UDP socket bound before it starts, at the
start and the end of the window only (the socket is drained, not decoded, so that the reader does not take a
share of the 2 cores from the processes it measures; the kernel drops what piles up in between). Prints
simulated seconds per wall second for both, the ratio, and the lockstep round trips per second (one per 4 ms
HIL_SENSOR). Target: >= 10x real time for the loop (2,500 round trips/s); 20x stretch. The loop runs twice:
as started (the scheduler places the two processes) and with both pinned to one CPU, as with ``taskset -c 0``:
lockstep is a strict ping-pong, and on a VM a wake-up across CPUs costs more than the work it wakes. No assertion;
exit 0 unless something broke. The vehicle is armed and hovering at 1 m (the control law and the mixer run every
step, as in flight), commanded over MAVLink once the first position arrives.

With ``--signed`` the loop also runs with MAVLink 2 signing on (both processes ``--signing-passphrase``, the
commands signed), and the ratio signed / unsigned is printed: the simulator link stays unsigned, so what it costs is
the autopilot's signed telemetry and the bridge's signed ground-station frames.

Usage: python bench/hil_loop.py [--seconds S] [--warmup S] [--state auto|truth|estimator] [--signed]
"""

from __future__ import annotations

import argparse
import os
import socket
import struct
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
BIN = Path(sys.executable).parent / "sim-vehicle"
STEP_S = 0.004


def _free(kind: int) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _fresh_ms(sock: socket.socket, peer: tuple[str, int] | None) -> tuple[int, float]:
    """(time_boot_ms, wall s) of the next LOCAL_POSITION_NED sent after now: the socket is drained first, so
    the reader costs the processes under test nothing between two readings."""
    sock.setblocking(False)
    try:
        while True:
            sock.recvfrom(65536)
    except BlockingIOError:
        pass
    sock.settimeout(10)
    while True:
        data, addr = sock.recvfrom(65536)
        if peer is not None and addr != peer:
            continue
        i = 0  # a datagram may pack several frames (the vehicle packs a tick's telemetry): walk them
        while i + 14 <= len(data) and data[i] == 0xFD:
            if int.from_bytes(data[i + 7:i + 10], "little") == 32:
                return struct.unpack_from("<I", data, i + 10)[0], time.monotonic()
            i += data[i + 1] + 12 + (13 if data[i + 2] & 1 else 0)


PASSPHRASE = "bench signing"


def _measure(sock: socket.socket, seconds: float, warmup: float, procs: list[subprocess.Popen[bytes]],
             signed: bool = False) -> float:
    """Simulated s per wall s from LOCAL_POSITION_NED (msg id 32) time_boot_ms, read only at the start and the
    end of the window; arms and takes off to 1 m first (the commands signed with ``signed``)."""
    import hashlib

    from pymavlink.dialects.v20 import common as m2

    gcs = m2.MAVLink(None, srcSystem=255, srcComponent=190)
    if signed:
        gcs.signing.secret_key = hashlib.sha256(PASSPHRASE.encode()).digest()
        gcs.signing.timestamp = int((time.time() - 1420070400) * 100_000)
        gcs.signing.sign_outgoing = True
    sock.settimeout(30)
    _data, peer = sock.recvfrom(65536)
    sock.sendto(m2.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0).pack(gcs), peer)
    sock.sendto(m2.MAVLink_command_long_message(1, 1, 22, 0, 0, 0, 0, 0, 0, 0, 1.0).pack(gcs), peer)
    time.sleep(warmup)
    ms0, t0 = _fresh_ms(sock, peer)
    time.sleep(seconds)
    ms1, t1 = _fresh_ms(sock, peer)
    for p in procs:
        if p.poll() is not None:
            raise RuntimeError(f"a process exited ({p.args})")
    return (ms1 - ms0) / 1000.0 / (t1 - t0)


def run_one(args: list[str], seconds: float, warmup: float) -> float:
    g = _free(socket.SOCK_DGRAM)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock, tempfile.TemporaryFile() as log:
        sock.bind(("127.0.0.1", g))
        p = subprocess.Popen([str(BIN), *args, "--out", f"udpout://127.0.0.1:{g}", "--speed", "0"], stdout=log,
                             stderr=subprocess.STDOUT)
        try:
            return _measure(sock, seconds, warmup, [p])
        finally:
            stop_process(p)


def run_loop(seconds: float, warmup: float, state: str, cpu: int | None = None, signed: bool = False) -> float:
    """The two-process loop; with ``cpu`` both processes are pinned to that one CPU (``taskset -c``); ``signed``:
    both with ``--signing-passphrase``."""
    sign = ["--signing-passphrase", PASSPHRASE] if signed else []
    g, gb, port = _free(socket.SOCK_DGRAM), _free(socket.SOCK_DGRAM), _free(socket.SOCK_STREAM)

    def pin() -> None:
        if cpu is not None:
            os.sched_setaffinity(0, {cpu})

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock, tempfile.TemporaryFile() as log:
        sock.bind(("127.0.0.1", g))
        bridge = subprocess.Popen([str(BIN), "hil", "--autopilot", f"tcpin://127.0.0.1:{port}", "--out",
                                   f"udpout://127.0.0.1:{gb}", "--speed", "0", *sign], stdout=log,
                                  stderr=subprocess.STDOUT,
                                  preexec_fn=pin)
        ap = subprocess.Popen([str(BIN), "autopilot", "--sim", f"tcpout://127.0.0.1:{port}", "--out",
                               f"udpout://127.0.0.1:{g}", "--state", state, *sign], stdout=log,
                              stderr=subprocess.STDOUT,
                              preexec_fn=pin)
        try:
            return _measure(sock, seconds, warmup, [bridge, ap], signed)
        finally:
            stop_process(ap)
            stop_process(bridge)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--warmup", type=float, default=2.0)
    ap.add_argument("--state", default="auto", choices=("auto", "truth", "estimator"))
    ap.add_argument("--signed", action="store_true", help="also run the loop signed and print signed / unsigned")
    a = ap.parse_args()
    one = run_one([], a.seconds, a.warmup)
    loop = run_loop(a.seconds, a.warmup, a.state)
    cpus = sorted(os.sched_getaffinity(0))
    pinned = run_loop(a.seconds, a.warmup, a.state, cpu=cpus[0]) if len(cpus) > 1 else None
    print(f"one-process sim-vehicle --speed 0:        {one:6.1f} x real time")
    print(f"two-process hil + autopilot --speed 0:   {loop:6.1f} x real time  "
          f"({loop / STEP_S:,.0f} lockstep round trips/s; target >= 10x = 2,500/s, stretch 20x)")
    if pinned is not None:
        print(f"  the same, both on CPU {cpus[0]} (taskset):     {pinned:6.1f} x real time  "
              f"({pinned / STEP_S:,.0f} round trips/s; no cross-CPU wake-up per message)")
    print(f"ratio loop / one-process:                {loop / one:6.2f}")
    if a.signed:
        signed = run_loop(a.seconds, a.warmup, a.state, signed=True)
        print(f"two-process loop, signed:                {signed:6.1f} x real time")
        print(f"ratio signed / unsigned loop:            {signed / loop:6.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
