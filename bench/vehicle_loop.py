"""Vehicle loop speed over MAVLink: how fast the ``sim-vehicle`` process runs, and what a client receives.

All on loopback, one vehicle process at a time (``sim-vehicle --out udpout://127.0.0.1:PORT``), the client
socket bound (port 0: the OS picks a free one) before the vehicle starts, so no frame is lost for want of
a listener. Prints:

  0. the baseline, in this process: ``Vehicle.tick`` alone (simulation + telemetry + encoding, no I/O),
     in simulated seconds per wall second;
  1. at ``--speed 0``, for ``--seconds`` of wall time after a 1 s warm-up, three consumers in turn (a
     fresh vehicle each): pymavlink (``mavutil.mavlink_connection("udpin:...")``, MAVLINK20=1), our
     ``link.codec.Codec.decode_datagram``, and a raw socket that reads only the MAVLink 2 header. Each
     prints simulated s per wall s (advance of time_boot_ms in ATTITUDE / LOCAL_POSITION_NED; target
     >= 50x, PX4 SITL manages 6-10x), messages per second received, and sequence gaps counted from the
     vehicle's frame seq (mod 256: a run of >= 256 lost frames is undercounted, so the loss is also
     estimated from simulated time x frames per simulated second). UDP has no back-pressure: a consumer
     slower than the vehicle loses frames in the kernel, it does not slow the vehicle down;
  2. the highest ``--speed`` at which the pymavlink client sees 0 gaps over ``--sim-seconds`` (60) of
     simulated time, counted from the vehicle's first frame: every speed of ``--speeds``, fastest first
     (0 = as fast as possible), then ``--bisect`` geometric bisection steps between the fastest pass and
     the slowest failing speed above it, one line per trial.

No assertion on wall time; the exit code is 0 unless something broke (vehicle did not start, ...).
Defaults take about 3.5 minutes (the ``--speed 1`` trial alone is 60 s); ``--first-pass`` stops the
ladder at the first passing speed; ``--quick`` (5 s windows, 15 s of simulated time, first pass) < 1 min.

Usage: python bench/vehicle_loop.py [--seconds S] [--sim-seconds S] [--speeds 0,50,20,10,5,2,1]
                                    [--first-pass] [--bisect N] [--no-search] [--quick] [--profile]
                                    [--json PATH]
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import select
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass
from pathlib import Path

from _proc import stop_process  # bench/ is sys.path[0] when a benchmark runs

os.environ["MAVLINK20"] = "1"  # before pymavlink's mavutil is imported (it picks the wire version then)

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

BIN = Path(sys.executable).parent / "sim-vehicle"
SYSID, COMPID = 1, 1
TIME_MSG_IDS = (30, 32)  # ATTITUDE, LOCAL_POSITION_NED: time_boot_ms is the first payload field of both
ATT_PERIOD_MS = 20  # ATTITUDE streams at 50 Hz of simulated time (telemetry.DEFAULT_RATES_HZ)
PACK_SPEED = 10.0  # the speed of the packing comparison (gcs experiment's)
STARTUP_TIMEOUT_S = 60.0  # numba kernels come from the on-disk cache; a cold disk can take several s
WARMUP_S = 1.0
REPEAT_MAX_WALL_S = 5.0  # speed trials shorter than this are repeated (--repeats)


class BenchError(RuntimeError):
    """Something broke (not a missed target)."""


# ---------------------------------------------------------------------------------------------- process


@dataclass
class VehicleProcess:
    proc: subprocess.Popen[bytes]
    log: object  # the temporary file holding its stdout/stderr

    def output(self) -> str:
        self.log.seek(0)  # type: ignore[attr-defined]
        return self.log.read().decode(errors="replace")[-2000:]  # type: ignore[attr-defined]

    def cpu_s(self) -> float:
        """User + system CPU time of the vehicle process so far (Linux /proc; NaN elsewhere)."""
        try:
            fields = Path(f"/proc/{self.proc.pid}/stat").read_text().rsplit(")", 1)[1].split()
            return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
        except (OSError, ValueError, IndexError):
            return math.nan

    def check_alive(self) -> None:
        if self.proc.poll() is not None:
            raise BenchError(f"sim-vehicle exited with {self.proc.returncode}:\n{self.output()}")


@contextlib.contextmanager
def vehicle(port: int, speed: float, extra: tuple[str, ...] = ()) -> Iterator[VehicleProcess]:
    """A ``sim-vehicle`` process sending to 127.0.0.1:port; stopped (SIGTERM, then SIGKILL) on exit."""
    log = tempfile.TemporaryFile()
    proc = subprocess.Popen(
        [str(BIN), "--out", f"udpout://127.0.0.1:{port}", "--speed", f"{speed:g}", *extra],
        stdin=subprocess.DEVNULL,
        stdout=log,
        stderr=subprocess.STDOUT,
    )
    try:
        yield VehicleProcess(proc, log)
    finally:
        stop_process(proc)
        log.close()


# ---------------------------------------------------------------------------------------------- counting


@dataclass
class Counts:
    """What one consumer saw from the vehicle over a window."""

    wall_s: float = 0.0
    frames: int = 0  # frames from the vehicle (sysid 1, compid 1)
    datagrams: int = 0  # datagrams received (socket consumers only)
    gaps: int = 0  # frames missing by seq (mod 256)
    bad: int = 0  # undecodable data
    boot_first_ms: int | None = None
    boot_last_ms: int | None = None
    last_seq: int | None = None
    att_frames: int = 0  # ATTITUDE frames received
    att_lost: int = 0  # ATTITUDE frames missing by their time_boot_ms (50 Hz: no mod-256 aliasing)
    att_last_ms: int | None = None
    consumer_cpu: float = math.nan  # CPU time / wall time of the consumer (this process) over the window
    vehicle_cpu: float = math.nan  # the same for the vehicle process

    def frame(self, seq: int) -> None:
        if self.last_seq is not None:
            self.gaps += (seq - self.last_seq - 1) & 0xFF
        self.last_seq = seq
        self.frames += 1

    def boot(self, ms: int, attitude: bool) -> None:
        if self.boot_first_ms is None:
            self.boot_first_ms = ms
        self.boot_last_ms = ms
        if attitude:
            if self.att_last_ms is not None and ms - self.att_last_ms > ATT_PERIOD_MS:
                self.att_lost += round((ms - self.att_last_ms) / ATT_PERIOD_MS) - 1
            self.att_last_ms = ms
            self.att_frames += 1

    @property
    def ok(self) -> bool:
        return self.gaps == 0 and self.att_lost == 0 and self.bad == 0

    @property
    def sim_s(self) -> float:
        if self.boot_first_ms is None or self.boot_last_ms is None:
            return 0.0
        return (self.boot_last_ms - self.boot_first_ms) / 1000.0

    @property
    def sim_rate(self) -> float:
        return self.sim_s / self.wall_s if self.wall_s > 0 else 0.0

    @property
    def msgs_per_s(self) -> float:
        return self.frames / self.wall_s if self.wall_s > 0 else 0.0

    def restart(self) -> None:
        """Start a new window, keeping the last seq so that the first frame of the window is checked."""
        self.wall_s, self.frames, self.gaps, self.bad, self.att_frames, self.att_lost = 0.0, 0, 0, 0, 0, 0
        self.datagrams = 0
        self.boot_first_ms = self.boot_last_ms = None


# A consumer: (wait for the first frame, run one window) around a socket; ``done(counts, now)`` ends it.
Done = Callable[[Counts, float], bool]


class PymavlinkConsumer:
    """pymavlink's own UDP input, as a ground-station script would use it (one message per recv_msg)."""

    name = "pymavlink mavutil"

    def __init__(self) -> None:
        from pymavlink import mavutil

        self.conn = mavutil.mavlink_connection("udpin:127.0.0.1:0")
        self.port = int(self.conn.port.getsockname()[1])
        self.rcvbuf = self.conn.port.getsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF)

    def set_rcvbuf(self, nbytes: int) -> None:
        self.conn.port.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, nbytes)  # capped at rmem_max
        self.rcvbuf = self.conn.port.getsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF)

    def run(self, c: Counts, done: Done) -> None:
        recv, select_ = self.conn.recv_msg, self.conn.select
        t0 = time.monotonic()
        while True:
            m = recv()
            now = time.monotonic()
            if m is None:
                if done(c, now - t0):
                    break
                select_(0.005)
                continue
            kind = m.get_type()
            if kind == "BAD_DATA":
                c.bad += 1
            elif m.get_srcSystem() == SYSID and m.get_srcComponent() == COMPID:
                c.frame(m.get_seq())
                if kind == "ATTITUDE" or kind == "LOCAL_POSITION_NED":
                    c.boot(int(m.time_boot_ms), kind == "ATTITUDE")
            if done(c, now - t0):
                break
        c.wall_s = time.monotonic() - t0

    def close(self) -> None:
        self.conn.close()


class BigBufferPymavlinkConsumer(PymavlinkConsumer):
    """The same pymavlink client with SO_RCVBUF raised as far as the kernel allows (net.core.rmem_max)."""

    name = "pymavlink, big buf"

    def __init__(self) -> None:
        super().__init__()
        self.set_rcvbuf(64 << 20)


class _SocketConsumer:
    """A plain non-blocking UDP socket bound to 127.0.0.1:0 (default receive buffer, as pymavlink's)."""

    name = ""

    def __init__(self) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        self.port = int(self.sock.getsockname()[1])
        self.rcvbuf = self.sock.getsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF)

    def datagram(self, c: Counts, data: bytes) -> None:
        raise NotImplementedError

    def run(self, c: Counts, done: Done) -> None:
        recv, sock, handle = self.sock.recv, self.sock, self.datagram
        t0 = time.monotonic()
        while True:
            try:
                data = recv(2048)
            except BlockingIOError:
                if done(c, time.monotonic() - t0):
                    break
                select.select([sock], [], [], 0.005)
                continue
            handle(c, data)
            c.datagrams += 1
            if done(c, time.monotonic() - t0):
                break
        c.wall_s = time.monotonic() - t0

    def close(self) -> None:
        self.sock.close()


class CodecConsumer(_SocketConsumer):
    """Our link layer: ``Codec.decode_datagram`` (pymavlink's parser underneath, plus our counters)."""

    name = "link.codec.Codec"

    def __init__(self) -> None:
        super().__init__()
        from link.codec import Codec

        self.codec = Codec(sysid=255, compid=190)

    def datagram(self, c: Counts, data: bytes) -> None:
        bad0 = self.codec.stats.bad
        for f in self.codec.decode_datagram(data):
            if f.src_system == SYSID and f.src_component == COMPID:
                c.frame(f.seq)
                if f.msg_id in TIME_MSG_IDS:
                    c.boot(int(f.msg.time_boot_ms), f.msg_id == 30)
        c.bad += self.codec.stats.bad - bad0


class HeaderConsumer(_SocketConsumer):
    """Reads only MAVLink 2 headers (magic 0xFD, len, flags, seq = byte 4, ids, 24-bit msgid); no CRC."""

    name = "raw header bytes"

    def datagram(self, c: Counts, data: bytes) -> None:
        i, n = 0, len(data)
        while i + 12 <= n:
            if data[i] != 0xFD:
                c.bad += 1
                return
            ln, flags = data[i + 1], data[i + 2]
            if data[i + 5] == SYSID and data[i + 6] == COMPID:
                c.frame(data[i + 4])
                if data[i + 7] in TIME_MSG_IDS and data[i + 8] == 0 and data[i + 9] == 0:
                    # the payload may be zero-truncated (MAVLink 2): at most ln bytes of time_boot_ms
                    c.boot(int.from_bytes(data[i + 10 : i + 10 + min(ln, 4)], "little"), data[i + 7] == 30)
            i += 12 + ln + (13 if flags & 1 else 0)


def wait_first(consumer: PymavlinkConsumer | _SocketConsumer, vp: VehicleProcess, c: Counts) -> float:
    """Wait (bounded) until the vehicle's first frame arrives; returns the wait. Counts it, and any
    frame before it that is missing (the vehicle's first frame has seq 0)."""
    t0 = time.monotonic()
    while c.frames == 0:
        consumer.run(c, lambda cc, el: cc.frames > 0 or el > 0.5)
        vp.check_alive()
        if time.monotonic() - t0 > STARTUP_TIMEOUT_S:
            raise BenchError(f"no frame from sim-vehicle within {STARTUP_TIMEOUT_S:.0f} s:\n{vp.output()}")
    if c.last_seq:
        c.gaps += c.last_seq - c.frames + 1  # frames lost before the first one received
    return time.monotonic() - t0


# ---------------------------------------------------------------------------------------------- measurements


def tick_baseline(seconds: float) -> tuple[float, object]:
    """Vehicle.tick in this process, no I/O: simulated s per wall s (after 1 s of warm-up ticks)."""
    from sim_vehicle.vehicle.core import Vehicle, VehicleConfig
    from sim_vehicle.vehicle.runner import prime_kernels

    v = Vehicle(VehicleConfig())
    # the compiled kernels, as the vehicle process flies once they are ready (without this the baseline
    # measured the plain-Python fallback that runs until then: 10 sim-s/wall-s instead of ~50)
    prime_kernels(v, child=False)
    t_end = time.perf_counter() + WARMUP_S
    while time.perf_counter() < t_end:
        v.tick(time.monotonic())
    sim0, t0 = v.t_s, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        for _ in range(50):
            v.tick(time.monotonic())
    return (v.t_s - sim0) / (time.perf_counter() - t0), v


def profile_tick(v: object, n: int) -> None:
    """cProfile of ``n`` ticks: the top functions by own time, and the main subtrees by cumulative time."""
    import cProfile
    import pstats

    pr = cProfile.Profile()
    pr.enable()
    for _ in range(n):
        v.tick(time.monotonic())  # type: ignore[attr-defined]
    pr.disable()
    st = pstats.Stats(pr)
    total = max(st.total_tt, 1e-12)  # type: ignore[attr-defined]
    print(f"  cProfile, {n} ticks in {total:.2f} s under the profiler ({total / n * 1e6:.0f} us/tick):")
    rows = []
    for (file, line, fn), (_cc, nc, tt, ct, _callers) in st.stats.items():  # type: ignore[attr-defined]
        short = f"{Path(file).parent.name}/{Path(file).name}:{line}({fn})" if file != "~" else fn
        rows.append((short, nc, tt, ct))
    print("    cumulative (the main subtrees of tick):")
    wanted = (
        "vehicle.py:85(tick)",
        "(due)",
        "(encode)",
        "(step)",
        "(measure)",
        "(_geo)",
        "(enu_to_ned)",
        "(flu_to_frd)",
        "(ecef2geodetic)",
        "(_pack)",
        "(isclose)",
        "(poll)",
    )
    for short, nc, _tt, ct in sorted(rows, key=lambda r: -r[3]):
        if any(w in short for w in wanted) and ct / total > 0.02:
            print(
                f"      {ct / total * 100:5.1f}%  {ct / n * 1e6:7.1f} us/tick  {nc / n:6.2f} calls/tick  "
                f"{short}"
            )
    print("    own time (top 10):")
    for short, nc, tt, _ct in sorted(rows, key=lambda r: -r[2])[:10]:
        print(
            f"      {tt / total * 100:5.1f}%  {tt / n * 1e6:7.1f} us/tick  {nc / n:6.2f} calls/tick  {short}"
        )


def window(
    make: Callable[[], PymavlinkConsumer | _SocketConsumer], speed: float, seconds: float,
    extra: tuple[str, ...] = (),
) -> tuple[Counts, float, int]:
    """A fresh vehicle at ``speed``; after the first frame and a warm-up, one window of ``seconds`` wall."""
    consumer = make()
    try:
        with vehicle(consumer.port, speed, extra) as vp:
            c = Counts()
            startup = wait_first(consumer, vp, c)
            consumer.run(c, lambda cc, el: el >= WARMUP_S)
            c.restart()
            cpu0, vcpu0 = time.process_time(), vp.cpu_s()
            consumer.run(c, lambda cc, el: el >= seconds)
            c.consumer_cpu = (time.process_time() - cpu0) / c.wall_s
            c.vehicle_cpu = (vp.cpu_s() - vcpu0) / c.wall_s
            vp.check_alive()
            return c, startup, consumer.rcvbuf
    finally:
        consumer.close()


def trial(speed: float, sim_seconds: float) -> Counts:
    """pymavlink at ``speed``: every frame from the first one until ``sim_seconds`` of simulated time."""
    consumer = PymavlinkConsumer()
    try:
        with vehicle(consumer.port, speed) as vp:
            c = Counts()
            wait_first(consumer, vp, c)
            limit = 3.0 * sim_seconds / (speed or 50.0) + 10.0  # bound: the vehicle may not reach ``speed``
            consumer.run(c, lambda cc, el: cc.sim_s >= sim_seconds or el > limit)
            vp.check_alive()
            return c
    finally:
        consumer.close()


def speed_search(
    speeds: list[float], sim_seconds: float, steps: int, first_pass: bool, repeats: int
) -> tuple[float | None, list[dict[str, float]]]:
    """Fastest first (0 = as fast as possible comes first), every speed unless ``first_pass``; the answer
    is the fastest speed with no failure at or below it, then bisected towards the slowest failing speed
    above it. A speed whose trial takes at most
    REPEAT_MAX_WALL_S is tried up to ``repeats`` times and passes only if every trial does (loss comes
    from scheduling hiccups, so one lucky trial proves little)."""
    trials: list[dict[str, float]] = []

    def run(x: float) -> bool:
        n = repeats if sim_seconds / (x or 50.0) <= REPEAT_MAX_WALL_S else 1
        for k in range(n):
            c = trial(x, sim_seconds)
            ok = c.ok and c.sim_s >= sim_seconds * 0.99
            print(
                f"  --speed {x:6g}{' (max)' if x == 0 else '      '}"
                f"{f' #{k + 1}' if n > 1 else '   '}: {c.sim_s:5.1f} sim-s in "
                f"{c.wall_s:6.2f} wall-s ({c.sim_rate:5.1f}x), {c.frames:6d} frames, {c.gaps:4d} seq gaps, "
                f"{c.att_lost:3d} ATTITUDE lost{f', {c.bad} bad' if c.bad else ''}  "
                f"{'PASS' if ok else 'FAIL'}",
                flush=True,
            )
            trials.append(
                {
                    "speed": x,
                    "sim_s": c.sim_s,
                    "wall_s": c.wall_s,
                    "frames": c.frames,
                    "gaps": c.gaps,
                    "att_lost": c.att_lost,
                    "pass": float(ok),
                }
            )
            if not ok:
                return False
        return True

    def key(v: float) -> float:
        return math.inf if v == 0 else v

    passed: dict[float, bool] = {}
    for x in sorted(speeds, key=key, reverse=True):
        passed[x] = run(x)
        if passed[x] and first_pass:
            break
    # The answer is conservative: the fastest speed at or below which every speed tried passed (loss is
    # sporadic, so a faster speed that passed by luck above a failure does not count).
    best: float | None = None
    for x in sorted(passed, key=key):
        if not passed[x]:
            break
        best = x
    if first_pass and best is None and any(passed.values()):
        best = next(x for x in passed if passed[x])
    fails_above = [x for x in passed if not passed[x] and (best is None or key(x) > key(best))]
    if any(passed[x] for x in passed if best is not None and key(x) > key(best)):
        print(
            "  (not monotone: a faster speed passed above a failing one; loss comes from scheduling hiccups)"
        )
    if best is not None and best > 0 and fails_above and min(fails_above, key=key) > 0:
        lo, hi = best, min(fails_above, key=key)
        for _ in range(steps):
            mid = float(f"{math.sqrt(lo * hi):.2g}")
            if not lo < mid < hi:
                break
            if run(mid):
                lo = best = mid
            else:
                hi = mid
    return best, trials


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=20.0, help="wall window per consumer at --speed 0 (20)")
    ap.add_argument("--sim-seconds", type=float, default=60.0, help="simulated time per speed trial (60)")
    ap.add_argument(
        "--speeds",
        default="0,50,20,10,5,2,1",
        help="speeds to try, 0 = as fast as possible (0,50,20,10,5,2,1); tried fastest first",
    )
    ap.add_argument(
        "--first-pass",
        action="store_true",
        help="stop the ladder at the first speed that passes (saves the slow speeds' minutes)",
    )
    ap.add_argument("--bisect", type=int, default=2, help="bisection steps after the ladder (2)")
    ap.add_argument(
        "--repeats",
        type=int,
        default=3,
        help=f"trials per speed when one takes <= {REPEAT_MAX_WALL_S:g} s wall (3)",
    )
    ap.add_argument("--no-search", action="store_true", help="skip the speed search")
    ap.add_argument(
        "--quick", action="store_true", help="--seconds 5 --sim-seconds 15 --first-pass (about 40 s)"
    )
    ap.add_argument("--profile", action="store_true", help="also cProfile Vehicle.tick in this process")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()
    if args.quick:
        args.seconds, args.sim_seconds, args.first_pass = 5.0, 15.0, True
    speeds = [float(s) for s in args.speeds.split(",") if s.strip()]
    if not BIN.exists():
        print(f"vehicle_loop: {BIN} not found (pip install -e . in this venv)", file=sys.stderr)
        return 1
    result: dict[str, object] = {"cpus": os.cpu_count()}
    t_start = time.monotonic()
    try:
        print(
            f"vehicle_loop: {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f}; "
            "vehicle and consumer "
            "are separate processes on loopback"
        )
        base, v = tick_baseline(min(args.seconds, 5.0))
        result["tick_only_sim_s_per_s"] = base
        print(f"baseline Vehicle.tick in-process, no I/O: {base:7.1f} sim-s/wall-s", flush=True)
        if args.profile:
            profile_tick(v, 5000)
        del v

        print(f"--speed 0, {args.seconds:g} s wall window per consumer (after {WARMUP_S:g} s warm-up):")
        seen: dict[str, Counts] = {}
        for make in (PymavlinkConsumer, BigBufferPymavlinkConsumer, CodecConsumer, HeaderConsumer):
            c, startup, rcvbuf = window(make, 0.0, args.seconds)
            seen[make.name] = c
            att = c.att_lost / max(1, c.att_frames + c.att_lost) * 100
            print(
                f"  {make.name:18s}: {c.sim_rate:5.1f} sim-s/wall-s ({c.sim_rate / base:4.2f} of tick-only), "
                f"{c.msgs_per_s:5.0f} msg/s, {c.gaps:5d} seq gaps, {c.att_lost:4d} ATTITUDE lost ({att:.2f}%)"
                f"{f', {c.bad} bad' if c.bad else ''}; CPU vehicle {c.vehicle_cpu * 100:3.0f}%, "
                f"consumer {c.consumer_cpu * 100:3.0f}%",
                flush=True,
            )
            print(f"  {'':18s}  (first frame {startup:.1f} s after start; SO_RCVBUF {rcvbuf} B)")
            result[make.name] = {
                **{k: v for k, v in asdict(c).items() if k not in ("last_seq", "att_last_ms")},
                "sim_rate": c.sim_rate,
                "msgs_per_s": c.msgs_per_s,
                "startup_s": startup,
            }
        rates = [c.sim_rate for c in seen.values()]
        top_rate = max(c.msgs_per_s for c in seen.values())
        print(
            f"  vehicle at --speed 0: {min(rates):.1f}-{max(rates):.1f} sim-s/wall-s over the windows; "
            f"target >= 50x {'met' if max(rates) >= 50 else 'NOT met'}; PX4 SITL manages 6-10x"
        )
        print(
            f"  a default socket buffer holds 256 datagrams = {256 / max(1.0, top_rate) * 1e3:.0f} ms "
            "of traffic at the highest rate seen"
        )

        print(f"datagram packing at --speed {PACK_SPEED:g} (raw header consumer, {args.seconds:g} s window each):")
        for label, extra in (("one frame per datagram (--no-pack, as before)", ("--no-pack",)),
                             ("packed, <= 1472 B per datagram", ())):
            c, _, _ = window(HeaderConsumer, PACK_SPEED, args.seconds, extra)
            per_sim = c.datagrams / c.sim_s if c.sim_s else math.nan
            print(f"  {label:46s}: {c.datagrams / c.wall_s:6.0f} datagrams/s, {c.msgs_per_s:6.0f} msg/s, "
                  f"{c.frames / max(1, c.datagrams):4.1f} frames/datagram, {per_sim:5.0f} datagrams per sim-s, "
                  f"{c.gaps} seq gaps, {c.sim_rate:4.1f} sim-s/wall-s", flush=True)
            result[f"pack_{'off' if extra else 'on'}"] = {"datagrams_per_s": c.datagrams / c.wall_s,
                                                           "msgs_per_s": c.msgs_per_s, "gaps": c.gaps,
                                                           "datagrams_per_sim_s": per_sim}

        if not args.no_search:
            print(
                f"highest --speed with 0 gaps at the pymavlink client over {args.sim_seconds:g} sim-s:",
                flush=True,
            )
            best, trials = speed_search(speeds, args.sim_seconds, args.bisect, args.first_pass, args.repeats)
            result["speed_trials"] = trials
            result["best_gap_free_speed"] = best
            best_text = (
                "none of the speeds tried"
                if best is None
                else ("--speed 0 (as fast as the vehicle goes)" if best == 0 else f"--speed {best:g}")
            )
            print(f"  -> {best_text}: the fastest speed with no failed trial at or below it")
        print(
            f"vehicle_loop: {time.monotonic() - t_start:.0f} s wall in all; "
            f"load average {os.getloadavg()[0]:.2f}"
        )
    except BenchError as exc:
        print(f"vehicle_loop: error: {exc}", file=sys.stderr)
        return 1
    if args.json:
        args.json.write_text(json.dumps(result, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
