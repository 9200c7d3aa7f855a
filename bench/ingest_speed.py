"""End-to-end ingest: ``sim-vehicle`` -> ``gcs.client.Vehicle`` -> ``gcs.recorder.Recorder`` (MCAP file).

All on loopback, one vehicle process at a time (``sim-vehicle --out udpout://127.0.0.1:PORT``, PORT a free
port picked by binding port 0), the client on ``udpin://127.0.0.1:PORT``. Prints:

  0. at ``--speed 0``, one vehicle with two outputs: our client WITH recorder on one, and a bare pymavlink
     receiver (``mavutil.mavlink_connection("udpin:…")`` + ``recv_msg()`` in a subprocess of its own, as a
     user's script would be) on the other, both fed the same stream in the same window: the messages
     each took per second, and the ratio recorded / bare (the target is >= 0.8);
  1. at ``--speed 0`` (as fast as the vehicle goes), for a ``--seconds`` (15) wall window after a 1 s
     warm-up: the client WITH recorder (messages/s recorded = ``/mavlink/*`` messages read back from the
     file with ``read_topics``, ``/mavlink/raw`` excluded, log time inside the window, / window), its
     sequence gaps (``vehicle.link.lost_frames`` over the window) and loss fraction; then a fresh vehicle
     with a client WITHOUT recorder (messages/s = ``link.received_frames`` over the window, gaps), and the
     ratio recorded / baseline. Gaps are counted mod 256 by the client (a jump > 128 counts as a restart),
     so heavy loss is undercounted; ATTITUDE (50 Hz of simulated time) lost, from its ``time_boot_ms`` in
     the recording, is printed as a cross-check;
  2. the highest ``--speed`` at which the recording client sees 0 sequence gaps: every speed of
     ``--speeds`` (50,20,10,5,2,1), fastest first, each for ``--sim-seconds`` (60) of simulated time =
     sim-seconds / speed of wall time (the window ends when the client's time_boot_ms has advanced that
     much, bounded by 3x + 10 s); a pass needs 0 seq gaps, 0 ATTITUDE lost and >= 95% of the simulated
     time covered. Every speed is tried (``--first-pass``: stop at the first pass); the answer is the
     fastest speed with no failure at or below it. One line per trial. The ``(Nx)`` after sim-s is the
     speed the vehicle actually ran at (it may fall short of ``--speed``).

Exit code 0 unless something broke (no vehicle, no heartbeat). Default run about
3 minutes (the --speed 1 trial alone is 60 s).

Usage: python bench/ingest_speed.py [--seconds S] [--sim-seconds S] [--speeds 50,20,10,5,2,1] [--first-pass]
"""

from __future__ import annotations

import argparse
import asyncio
import os
import socket
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from _proc import stop_process  # bench/ is sys.path[0] when a benchmark runs

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from gcs.client.vehicle import Vehicle  # noqa: E402
from gcs.recorder import Recorder  # noqa: E402
from gcs.recorder.reader import read_topics  # noqa: E402

BIN = Path(sys.executable).parent / "sim-vehicle"
CONNECT_TIMEOUT_S = 60.0  # numba kernels come from the on-disk cache; a cold disk can take several s
WARMUP_S = 1.0
ATT_PERIOD_MS = 20  # ATTITUDE at 50 Hz of simulated time


class BenchError(RuntimeError):
    """Something broke (not a missed target)."""


def free_port() -> int:
    """A UDP port on 127.0.0.1 that was free a moment ago (bound to port 0, then released)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def start_vehicle(port: int, speed: float, *more_ports: int) -> tuple[subprocess.Popen[bytes], object]:
    log = tempfile.TemporaryFile()
    outs = [a for p in (port, *more_ports) for a in ("--out", f"udpout://127.0.0.1:{p}")]
    proc = subprocess.Popen(
        [str(BIN), *outs, "--speed", f"{speed:g}"],
        stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT,
    )
    return proc, log


#: The bare receiver: pymavlink's mavutil, one recv_msg() per message; prints "<time_ns> <count>" every
#: 0.1 s and when stdin closes.
BARE_RECEIVER = r"""
import sys, time, threading
from pymavlink import mavutil
m = mavutil.mavlink_connection(sys.argv[1], source_system=254)
count, stop = 0, threading.Event()
threading.Thread(target=lambda: (sys.stdin.read(), stop.set()), daemon=True).start()
next_report = time.monotonic()
while not stop.is_set():
    msg = m.recv_msg()
    if msg is None:
        m.select(0.05)
    elif msg.get_type() != "BAD_DATA":
        count += 1
    if time.monotonic() >= next_report:
        print(time.time_ns(), count, flush=True)
        next_report += 0.1
print(time.time_ns(), count, flush=True)
"""


def _count_at(samples: list[tuple[int, int]], t_ns: int) -> float:
    """The bare receiver's message count at ``t_ns``, interpolated between its 0.1-s reports."""
    for (ta, ca), (tb, cb) in zip(samples, samples[1:], strict=False):
        if ta <= t_ns <= tb:
            return ca + (cb - ca) * (t_ns - ta) / max(tb - ta, 1)
    raise BenchError("the bare receiver's reports do not cover the window")


async def side_by_side(wall_s: float) -> tuple[Run, float]:
    """One vehicle at --speed 0 sending to our recording client and to the bare receiver at once: (our
    Run, the bare receiver's messages/s over the same window)."""
    bare_port = free_port()
    bare = subprocess.Popen([sys.executable, "-c", BARE_RECEIVER, f"udpin:127.0.0.1:{bare_port}"],
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    try:
        r = await run_once(0.0, wall_s, record=True, more_ports=(bare_port,))
        out, _ = bare.communicate("", timeout=10.0)
    finally:
        if bare.poll() is None:
            bare.kill()
            bare.wait()
    samples = [(int(a), int(b)) for a, b in (line.split() for line in out.splitlines() if line.strip())]
    bare_rate = (_count_at(samples, r.t1_ns) - _count_at(samples, r.t0_ns)) / ((r.t1_ns - r.t0_ns) / 1e9)
    return r, bare_rate


def stop_vehicle(proc: subprocess.Popen[bytes]) -> None:
    stop_process(proc)


def vehicle_output(log: object) -> str:
    log.seek(0)  # type: ignore[attr-defined]
    return log.read().decode(errors="replace")[-2000:]  # type: ignore[attr-defined]


@dataclass
class Run:
    wall_s: float
    received: int  # frames the client received in the window (link.received_frames difference)
    gaps: int  # link.lost_frames difference over the window
    recorded: int | None = None  # /mavlink/* messages (not raw) in the file, log time inside the window
    att_lost: int | None = None  # ATTITUDE missing by time_boot_ms in the file, inside the window
    sim_s: float | None = None  # ATTITUDE time_boot_ms span inside the window, s
    t0_ns: int = 0  # the window, Unix ns
    t1_ns: int = 0

    @property
    def loss(self) -> float:
        total = self.received + self.gaps
        return self.gaps / total if total else 0.0

    def rate(self) -> float:
        n = self.recorded if self.recorded is not None else self.received
        return n / self.wall_s if self.wall_s > 0 else 0.0


def count_file(path: Path, t0_ns: int, t1_ns: int) -> tuple[int, int, float]:
    """(/mavlink/* messages except raw, ATTITUDE lost, ATTITUDE sim-s span) with log time in [t0, t1)."""
    topics = read_topics(path)
    n = 0
    for topic, msgs in topics.items():
        if topic.startswith("/mavlink/") and topic != "/mavlink/raw":
            n += sum(1 for lt, _pub, _obj in msgs if t0_ns <= lt < t1_ns)
    boot = [int(obj["time_boot_ms"]) for lt, _pub, obj in topics.get("/mavlink/ATTITUDE", [])
            if t0_ns <= lt < t1_ns]
    lost = sum(max(0, round((b - a) / ATT_PERIOD_MS) - 1) for a, b in zip(boot, boot[1:], strict=False))
    span = (boot[-1] - boot[0]) / 1000.0 if len(boot) > 1 else 0.0
    return n, lost, span


async def run_once(speed: float, wall_s: float, record: bool, sim_s: float | None = None,
                   more_ports: tuple[int, ...] = ()) -> Run:
    """A fresh vehicle at ``speed`` and a client (with a recorder into a temporary file if ``record``);
    after connecting and WARMUP_S, one window of ``wall_s`` wall seconds, or, with ``sim_s``, until the
    client's ``time_boot_ms`` has advanced ``sim_s`` s (bounded by ``wall_s``)."""
    port = free_port()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "ingest.mcap"
        proc, log = start_vehicle(port, speed, *more_ports)
        try:
            with Recorder(path) if record else _Null() as rec:
                try:
                    v = await Vehicle.connect(f"udpin://127.0.0.1:{port}", timeout_s=CONNECT_TIMEOUT_S,
                                              recorder=rec)
                except Exception as exc:
                    raise BenchError(f"no connection at --speed {speed:g} ({exc}); vehicle output:\n"
                                     f"{vehicle_output(log)}") from exc
                try:
                    await asyncio.sleep(WARMUP_S)
                    l0, t0_ns, m0 = v.link, time.time_ns(), time.monotonic()
                    if sim_s is None:
                        await asyncio.sleep(wall_s)
                    else:
                        boot0 = v.state.time_boot_ms or 0
                        while time.monotonic() - m0 < wall_s:
                            await asyncio.sleep(0.05)
                            if (v.state.time_boot_ms or 0) - boot0 >= sim_s * 1000:
                                break
                    l1, t1_ns, m1 = v.link, time.time_ns(), time.monotonic()
                    if proc.poll() is not None:
                        raise BenchError(f"sim-vehicle exited with {proc.returncode}:\n{vehicle_output(log)}")
                finally:
                    stop_vehicle(proc)
                    await asyncio.wait_for(v.close(), 10.0)
        finally:
            stop_vehicle(proc)
            log.close()  # type: ignore[attr-defined]
        r = Run(wall_s=m1 - m0, received=l1.received_frames - l0.received_frames,
                gaps=l1.lost_frames - l0.lost_frames, t0_ns=t0_ns, t1_ns=t1_ns)
        if record:
            r.recorded, r.att_lost, r.sim_s = count_file(path, t0_ns, t1_ns)
    return r


class _Null:
    """Stands in for the recorder context when there is none."""

    def __enter__(self) -> None:
        return None

    def __exit__(self, *exc: object) -> None:
        return None


async def trial(speed: float, sim_seconds: float) -> Run:
    """``sim_seconds`` of simulated time (sim_seconds / speed wall s nominally; bounded by 3x that + 10 s,
    in case the vehicle cannot keep up with ``speed``)."""
    return await run_once(speed, 3.0 * sim_seconds / speed + 10.0, record=True, sim_s=sim_seconds)


async def amain(args: argparse.Namespace) -> int:
    t_start = time.monotonic()
    print(f"ingest_speed: {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f}; sim-vehicle -> "
          "gcs.client.Vehicle (-> Recorder) on loopback", flush=True)
    print(f"--speed 0, one vehicle, two receivers, {args.seconds:g} s wall window:", flush=True)
    ours, bare_rate = await side_by_side(args.seconds)
    print(f"  ours (client + recorder): {ours.rate():7.0f} msg/s recorded, {ours.gaps} seq gaps; "
          f"bare pymavlink receiver: {bare_rate:7.0f} msg/s; ratio ours / bare: "
          f"{ours.rate() / bare_rate if bare_rate > 0 else float('nan'):.2f}", flush=True)
    print(f"--speed 0, {args.seconds:g} s wall window (after {WARMUP_S:g} s warm-up):", flush=True)
    rec = await run_once(0.0, args.seconds, record=True)
    print(f"  with recorder   : {rec.rate():7.0f} msg/s recorded ({rec.recorded} /mavlink/* messages in "
          f"the file), client {rec.received / rec.wall_s:7.0f} frames/s received, {rec.gaps:6d} seq gaps "
          f"(loss {rec.loss * 100:.2f}%), ATTITUDE lost {rec.att_lost}, {rec.sim_s:.1f} sim-s "
          f"({(rec.sim_s or 0) / rec.wall_s:.1f}x)", flush=True)
    base = await run_once(0.0, args.seconds, record=False)
    print(f"  without recorder: {base.rate():7.0f} msg/s received, {base.gaps:6d} seq gaps "
          f"(loss {base.loss * 100:.2f}%)", flush=True)
    ratio = rec.rate() / base.rate() if base.rate() > 0 else float("nan")
    print(f"  ratio recorded / baseline: {ratio:.2f}", flush=True)

    speeds = sorted((float(s) for s in args.speeds.split(",") if s.strip()), reverse=True)
    print(f"highest --speed with 0 seq gaps at the recording client over {args.sim_seconds:g} sim-s "
          f"(fastest first{', stop at the first pass' if args.first_pass else ''}):", flush=True)
    passed: dict[float, bool] = {}
    for x in speeds:
        if x <= 0:
            continue
        r = await trial(x, args.sim_seconds)
        ok = r.gaps == 0 and r.att_lost == 0 and (r.sim_s or 0) >= 0.95 * args.sim_seconds
        print(f"  --speed {x:4g}: {r.wall_s:5.1f} wall-s, {r.sim_s:5.1f} sim-s "
              f"({(r.sim_s or 0) / r.wall_s:4.1f}x), {r.rate():6.0f} msg/s recorded, "
              f"{r.received:6d} frames, {r.gaps:5d} seq gaps (loss {r.loss * 100:.2f}%), "
              f"ATTITUDE lost {r.att_lost}  {'PASS' if ok else 'FAIL'}", flush=True)
        passed[x] = ok
        if ok and args.first_pass:
            break
    best: float | None = None  # the fastest speed with no failure at or below it
    for x in sorted(passed):
        if not passed[x]:
            break
        best = x
    if args.first_pass and best is None and any(passed.values()):
        best = max(x for x in passed if passed[x])
    print(f"  -> {'none of the speeds tried' if best is None else f'--speed {best:g}'}", flush=True)
    print(f"ingest_speed: {time.monotonic() - t_start:.0f} s wall in all", flush=True)
    return 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=15.0, help="wall window at --speed 0 (15)")
    ap.add_argument("--sim-seconds", type=float, default=60.0, help="simulated time per speed trial (60)")
    ap.add_argument("--speeds", default="50,20,10,5,2,1", help="speeds to try, fastest first")
    ap.add_argument("--first-pass", action="store_true", help="stop at the first speed that passes")
    args = ap.parse_args()
    if not BIN.exists():
        print(f"ingest_speed: {BIN} not found (pip install -e . in this venv)", file=sys.stderr)
        return 1
    try:
        return asyncio.run(amain(args))
    except BenchError as exc:
        print(f"ingest_speed: error: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
