"""Command round trip through our link layer: COMMAND_LONG -> COMMAND_ACK, p50/p99, vehicle against an echo.

The client is ours: ``link.codec.Codec`` + ``link.command.CommandClient`` over one non-blocking UDP socket
on loopback, bound to a free port; every datagram it receives is decoded (the vehicle's telemetry too,
as a ground station would) and fed to the client. It sends ``-n`` (1000) sequential commands, the next
one when the previous one's final ACK has arrived, and times first send -> COMMAND_ACK. Each command
differs from the last in param6 so that the vehicle's CommandServer sees a new command, not a retry.

Peers, each a separate process that sends to the client's port first (as ``udpout://`` does), so that the
client answers the address it heard from:

  * baseline: a raw pymavlink echo server (this script with ``--echo-server PORT``: a UDP socket and
    pymavlink's generated ``MAVLink`` object, a COMMAND_ACK for every COMMAND_LONG, a HEARTBEAT a second);
  * ``sim-vehicle --speed 1`` and ``--speed 0``. The vehicle answers from its asyncio reader task, which
    shares the event loop with the simulation loop (which yields at least every vehicle.runner.SLICE_S of wall time).
    At speed 0 (and at every speed with ``--prefilter``) the vehicle is measured a second time with a
    client that drops datagrams whose header msgid is not COMMAND_ACK before decoding them, which takes
    the client's telemetry decoding out of the round trip and leaves the vehicle's share;
  * diagnostic, only with ``--slice S``: the same vehicle at speed 0 with ``sim_vehicle.vehicle.runner.SLICE_S``
    set to S seconds when the process starts (``python -c``; no file is changed), to show what the slice costs.

Commands: MAV_CMD_REQUEST_MESSAGE (512) for AUTOPILOT_VERSION (ACK, then the message), and
MAV_CMD_PREFLIGHT_SET_SENSOR_OFFSETS (242), which the vehicle answers UNSUPPORTED at once.
Prints p50/p99/max per peer and command, the ratio to the echo baseline, and the target p99 <= 1 ms (not
asserted). Then, in this process, the pieces: one ``Vehicle.receive`` of a COMMAND_LONG and one
``Vehicle.tick`` (p50/p99), which bound what the event loop can do between two looks at the socket.

The vehicle's simulated rate during each run is printed too (from ATTITUDE time_boot_ms). About 2-3 min
with the defaults, most of it the speed-0 runs (tens of ms per command, plus 0.5 s for each lost ACK);
``-n 200`` for a quick look.

Usage: python bench/command_rtt.py [-n N] [--speeds 1,0] [--prefilter] [--slice S ...] [--json PATH]
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import select
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from _proc import stop_process  # bench/ is sys.path[0] when a benchmark runs

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

BIN = Path(sys.executable).parent / "sim-vehicle"
STARTUP_TIMEOUT_S = 60.0
WARMUP_COMMANDS = 50
GCS_SYSID, GCS_COMPID = 255, 190
TARGET_P99_MS = 1.0

# (label, command id, param1)
COMMANDS = (
    ("REQUEST_MESSAGE(AUTOPILOT_VERSION)", 512, 148.0),
    ("242 (vehicle: UNSUPPORTED at once)", 242, 0.0),
)


class BenchError(RuntimeError):
    """Something broke (not a missed target)."""


# ---------------------------------------------------------------------------------------------- echo server


def echo_server(client_port: int, max_life_s: float) -> int:
    """Raw pymavlink: COMMAND_ACK (ACCEPTED) for each COMMAND_LONG, HEARTBEAT once a second to the client."""
    from pymavlink.dialects.v20 import common as mavlink2

    mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    mav.robust_parsing = True
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    client = ("127.0.0.1", client_port)

    def send(msg: mavlink2.MAVLink_message, addr: tuple[str, int]) -> None:
        sock.sendto(msg.pack(mav), addr)
        mav.seq = (mav.seq + 1) % 256

    end = time.monotonic() + max_life_s
    next_hb = 0.0
    while time.monotonic() < end:
        now = time.monotonic()
        if now >= next_hb:
            with contextlib.suppress(OSError):  # nobody listening yet: ECONNREFUSED is not our problem
                send(
                    mav.heartbeat_encode(mavlink2.MAV_TYPE_QUADROTOR, mavlink2.MAV_AUTOPILOT_PX4, 0, 0, 0),
                    client,
                )
            next_hb = now + 1.0
        if not select.select([sock], [], [], max(0.0, next_hb - now))[0]:
            continue
        try:
            data, addr = sock.recvfrom(2048)
        except OSError:
            continue
        for m in mav.parse_buffer(data) or []:
            if m.get_type() == "COMMAND_LONG":
                send(
                    mav.command_ack_encode(
                        m.command, mavlink2.MAV_RESULT_ACCEPTED, 0, 0, m.get_srcSystem(), m.get_srcComponent()
                    ),
                    addr,
                )
    return 0


# ---------------------------------------------------------------------------------------------- peers


@contextlib.contextmanager
def peer(argv: list[str]) -> Iterator[subprocess.Popen[bytes]]:
    log = tempfile.TemporaryFile()
    proc = subprocess.Popen(argv, stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT)
    try:
        yield proc
    finally:
        stop_process(proc)
        if proc.returncode not in (0, -15):
            log.seek(0)
            print(
                f"  (peer {argv[1:]} exited with {proc.returncode}: "
                f"{log.read().decode(errors='replace')[-500:]})"
            )
        log.close()


def echo_argv(port: int) -> list[str]:
    return [sys.executable, str(Path(__file__).resolve()), "--echo-server", str(port)]


def vehicle_argv(port: int, speed: float) -> list[str]:
    return [str(BIN), "--out", f"udpout://127.0.0.1:{port}", "--speed", f"{speed:g}"]


_PATCHED = (
    "import sys; import sim_vehicle.vehicle.runner as io; io.SLICE_S = float(sys.argv[1]); "
    "from sim_vehicle.cli import main; sys.exit(main(sys.argv[2:]))"
)


def patched_vehicle_argv(port: int, speed: float, burst: float) -> list[str]:
    """Diagnostic only: the same CLI with ``sim_vehicle.vehicle.runner.SLICE_S`` set at start (no file changed)."""
    return [
        sys.executable,
        "-c",
        _PATCHED,
        str(burst),
        "--out",
        f"udpout://127.0.0.1:{port}",
        "--speed",
        f"{speed:g}",
    ]


# ---------------------------------------------------------------------------------------------- client


@dataclass
class Run:
    rtt_s: list[float] = field(default_factory=list)
    resent: int = 0  # commands that needed a resend (their RTT still counts from the first send)
    timeouts: int = 0
    other_frames: int = 0  # frames decoded that were not the awaited ACK (telemetry etc.)
    client_busy_s: float = 0.0  # time the client spent decoding and handling frames
    wall_s: float = 0.0
    boot_ms: list[int] = field(default_factory=list)  # first and last ATTITUDE time_boot_ms seen

    def boot(self, data: bytes) -> None:
        """Track the peer's simulated clock from ATTITUDE (msgid 30; time_boot_ms is its first field)."""
        if data[:1] == b"\xfd" and data[7:10] == b"\x1e\x00\x00":
            ms = int.from_bytes(data[10 : 10 + min(4, data[1])], "little")
            if self.boot_ms:
                self.boot_ms[1:] = [ms]
            else:
                self.boot_ms.append(ms)

    @property
    def sim_rate(self) -> float:
        return (
            (self.boot_ms[-1] - self.boot_ms[0]) / 1000.0 / self.wall_s
            if len(self.boot_ms) == 2
            else float("nan")
        )

    def pct(self, q: float) -> float:
        return float(np.percentile(self.rtt_s, q)) * 1e3 if self.rtt_s else float("nan")


class Client:
    """Our link layer over a UDP socket: Codec + CommandClient, one outstanding command at a time."""

    def __init__(self, prefilter: bool = False) -> None:
        from link.codec import Codec
        from link.command import CommandClient

        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        self.port = int(self.sock.getsockname()[1])
        self.codec = Codec(sysid=GCS_SYSID, compid=GCS_COMPID)
        self.cmd = CommandClient(
            sysid=GCS_SYSID, compid=GCS_COMPID, target_system=1, target_component=1, timeout_s=0.5, retries=3
        )
        self.peer: tuple[str, int] | None = None
        # Skip datagrams whose MAVLink 2 header says they are not a COMMAND_ACK (msgid 77) without decoding
        # them. Only valid when every datagram carries one frame, as the vehicle and the echo server send.
        self.prefilter = prefilter

    def close(self) -> None:
        self.sock.close()

    def wait_peer(self, proc: subprocess.Popen[bytes]) -> float:
        t0 = time.monotonic()
        while self.peer is None:
            if proc.poll() is not None:
                raise BenchError(f"peer exited with {proc.returncode} before sending anything")
            if time.monotonic() - t0 > STARTUP_TIMEOUT_S:
                raise BenchError(f"no datagram from the peer within {STARTUP_TIMEOUT_S:.0f} s")
            if select.select([self.sock], [], [], 0.1)[0]:
                with contextlib.suppress(BlockingIOError):
                    _, self.peer = self.sock.recvfrom(2048)
        return time.monotonic() - t0

    def _send(self, out: object) -> None:
        assert self.peer is not None
        for m in out.messages:  # type: ignore[attr-defined]
            self.sock.sendto(self.codec.encode(m), self.peer)

    def drain(self) -> None:
        """Read and drop what is queued (between runs, so that a run starts with an empty socket)."""
        with contextlib.suppress(BlockingIOError):
            while True:
                self.sock.recv(2048)

    def command(self, cmd: int, params: list[float], run: Run) -> None:
        from link.command import CommandResult, CommandTimeout

        t0 = time.perf_counter()
        self._send(self.cmd.send(cmd, params, time.monotonic()))
        sock, codec, handle = self.sock, self.codec, self.cmd.handle
        while True:
            try:
                data = sock.recv(2048)
            except BlockingIOError:
                now = time.monotonic()
                out = self.cmd.poll(now)
                if out.messages:
                    run.resent += 1
                    self._send(out)
                if any(isinstance(e, CommandTimeout) for e in out.events):
                    run.timeouts += 1
                    return
                select.select([sock], [], [], 0.05)
                continue
            b0 = time.perf_counter()
            run.boot(data)
            if self.prefilter and data[:1] == b"\xfd" and data[7:10] != b"\x4d\x00\x00":
                run.other_frames += 1
                run.client_busy_s += time.perf_counter() - b0
                continue
            now = time.monotonic()
            done = False
            for frame in codec.decode_datagram(data):
                res = handle(frame, now)
                if any(isinstance(e, CommandResult) and e.command == cmd for e in res.events):
                    done = True
                else:
                    run.other_frames += 1
            if done:
                run.rtt_s.append(time.perf_counter() - t0)
                run.client_busy_s += time.perf_counter() - b0
                return
            run.client_busy_s += time.perf_counter() - b0


def measure(argv_for: object, n: int, prefilter: bool = False) -> tuple[dict[str, Run], float]:
    """One peer process; WARMUP_COMMANDS then ``n`` of each command; returns runs per command label."""
    client = Client(prefilter)
    try:
        with peer(argv_for(client.port)) as proc:  # type: ignore[operator]
            startup = client.wait_peer(proc)
            runs: dict[str, Run] = {}
            i = 0
            for label, cmd, p1 in COMMANDS:
                for count, keep in ((WARMUP_COMMANDS, False), (n, True)):
                    client.drain()
                    run = Run()
                    t0 = time.monotonic()
                    for _ in range(count):
                        i += 1
                        client.command(cmd, [p1, 0.0, 0.0, 0.0, 0.0, float(i), 0.0], run)
                        if proc.poll() is not None:
                            raise BenchError(f"peer exited with {proc.returncode} during the run")
                    run.wall_s = time.monotonic() - t0
                    if keep:
                        runs[label] = run
            return runs, startup
    finally:
        client.close()


# ---------------------------------------------------------------------------------------------- in-process


def in_process(n: int) -> dict[str, float]:
    """Vehicle.receive of one COMMAND_LONG (answered UNSUPPORTED / REQUEST_MESSAGE) and Vehicle.tick."""
    from link.codec import Codec
    from link.dialect import mav
    from sim_vehicle.vehicle.core import Vehicle, VehicleConfig

    v = Vehicle(VehicleConfig())
    gcs = Codec(sysid=GCS_SYSID, compid=GCS_COMPID)
    for _ in range(100):
        v.tick(time.monotonic())
    out: dict[str, float] = {}
    for label, cmd, p1 in COMMANDS:
        ts = []
        for i in range(n):
            data = gcs.encode(mav.MAVLink_command_long_message(1, 1, cmd, 0, p1, 0, 0, 0, 0, float(i), 0))
            t0 = time.perf_counter()
            v.receive(data, time.monotonic())
            ts.append(time.perf_counter() - t0)
            if i % 10 == 0:
                v.tick(time.monotonic())
        out[f"receive {label} p50"], out[f"receive {label} p99"] = (
            float(x) * 1e6 for x in np.percentile(ts, [50, 99])
        )
    ts = []
    for _ in range(max(n, 2000)):
        t0 = time.perf_counter()
        v.tick(time.monotonic())
        ts.append(time.perf_counter() - t0)
    out["tick p50"], out["tick p99"], out["tick max"] = (
        float(x) * 1e6 for x in np.percentile(ts, [50, 99, 100])
    )
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("-n", type=int, default=1000, help="commands per peer and command (1000)")
    ap.add_argument("--speeds", default="1,0", help="vehicle speeds to measure (1,0)")
    ap.add_argument(
        "--prefilter",
        action="store_true",
        help="also run the header-prefilter client at every speed (by default only at speed 0)",
    )
    ap.add_argument(
        "--slice",
        type=float,
        action="append",
        default=[],
        metavar="S",
        help="diagnostic, repeatable: also a vehicle at speed 0 with vehicle.runner.SLICE_S patched to S seconds",
    )
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--echo-server", type=int, default=None, metavar="PORT", help=argparse.SUPPRESS)
    ap.add_argument("--max-life", type=float, default=600.0, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.echo_server is not None:
        return echo_server(args.echo_server, args.max_life)
    if not BIN.exists():
        print(f"command_rtt: {BIN} not found (pip install -e . in this venv)", file=sys.stderr)
        return 1
    speeds = [float(s) for s in args.speeds.split(",") if s.strip()]
    t_start = time.monotonic()
    result: dict[str, object] = {"cpus": os.cpu_count(), "loadavg_start": os.getloadavg()[0]}
    print(
        f"command_rtt: {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f}; N = {args.n} sequential "
        f"commands per line (+{WARMUP_COMMANDS} warm-up), loopback UDP, Codec + CommandClient"
    )
    try:
        peers: list[tuple[str, object, bool]] = [("echo (raw pymavlink)", echo_argv, False)]
        for x in speeds:
            peers.append((f"sim-vehicle --speed {x:g}", lambda port, x=x: vehicle_argv(port, x), False))
            if x == 0 or args.prefilter:
                peers.append(
                    (
                        f"sim-vehicle --speed {x:g}, client skips non-ACK datagrams by header",
                        lambda port, x=x: vehicle_argv(port, x),
                        True,
                    )
                )
        for b in args.slice:
            peers.append(
                (
                    f"DIAGNOSTIC sim-vehicle --speed 0 with vehicle.runner.SLICE_S = {b} s (default 0.0005), "
                    "header prefilter",
                    lambda port, b=b: patched_vehicle_argv(port, 0.0, b),
                    True,
                )
            )
        base: dict[str, Run] = {}
        for name, argv_for, prefilter in peers:
            runs, startup = measure(argv_for, args.n, prefilter)
            print(f"{name}  (first datagram {startup:.1f} s after start)", flush=True)
            for label, run in runs.items():
                p50, p99, mx = run.pct(50), run.pct(99), run.pct(100)
                ratio = ""
                if name.startswith("echo"):
                    base[label] = run
                elif label in base:
                    r50, r99 = p50 / base[label].pct(50), p99 / base[label].pct(99)
                    ratio = f"  vs echo: p50 {r50:5.1f}x, p99 {r99:6.1f}x"
                other = run.other_frames / max(1, len(run.rtt_s))
                busy = run.client_busy_s / max(1e-12, sum(run.rtt_s)) * 100
                show_rate = run.wall_s >= 2.0 and not name.startswith(
                    "echo"
                )  # 50 Hz ATTITUDE: coarse if short
                print(
                    f"  {label:34s} p50 {p50:7.3f} ms  p99 {p99:7.3f} ms  max {mx:7.2f} ms{ratio}  "
                    f"[{'p99 <= 1 ms' if p99 <= TARGET_P99_MS else 'p99 > 1 ms'}; "
                    f"{other:5.1f} other frames/cmd, "
                    f"client decoding {busy:3.0f}% of the RTT"
                    f"{f'; vehicle at {run.sim_rate:4.1f}x' if show_rate else ''}"
                    f"{f', {run.resent} resent' if run.resent else ''}"
                    f"{f', {run.timeouts} TIMEOUTS' if run.timeouts else ''}]",
                    flush=True,
                )
                result[f"{name} / {label}"] = {
                    "p50_ms": p50,
                    "p99_ms": p99,
                    "max_ms": mx,
                    "n": len(run.rtt_s),
                    "resent": run.resent,
                    "timeouts": run.timeouts,
                    "other_frames_per_cmd": other,
                    "vehicle_sim_rate": run.sim_rate,
                }
        pieces = in_process(1000)
        result["in_process_us"] = pieces
        print("in-process (this process, no sockets):")
        for label, _cmd, _p1 in COMMANDS:
            print(
                f"  Vehicle.receive(COMMAND_LONG {label}): p50 {pieces[f'receive {label} p50']:6.0f} us, "
                f"p99 {pieces[f'receive {label} p99']:6.0f} us"
            )
        print(
            f"  Vehicle.tick (one 10 ms period): p50 {pieces['tick p50']:6.0f} us, "
            f"p99 {pieces['tick p99']:6.0f} us, "
            f"max {pieces['tick max']:6.0f} us; ticks run in slices of vehicle.runner.SLICE_S between two yields; "
            f"a 50-tick stretch "
            f"~{pieces['tick p50'] * 50 / 1000:.1f} ms"
        )
        print(
            f"command_rtt: {time.monotonic() - t_start:.0f} s wall in all; "
            f"load average {os.getloadavg()[0]:.2f}"
        )
    except BenchError as exc:
        print(f"command_rtt: error: {exc}", file=sys.stderr)
        return 1
    if args.json:
        args.json.write_text(json.dumps(result, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
