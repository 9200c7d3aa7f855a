"""Our autopilot alone (``sim-vehicle autopilot``) flying our plant (``sim-vehicle hil``): two processes.

Loopback only, free ports, every wait bounded, every process stopped (SIGTERM, then SIGKILL; a SIGSTOPped
one gets SIGCONT first). Covers: MAVSDK-Python flying a mission through the loop; a gust through the bridge
and the Experiment I hover score against the one-process vehicle; lockstep determinism and SIGSTOP pausing
simulation time; the board-style serial link over a pseudo-terminal pair; a simulator that disconnects and
comes back, and garbage on the HIL link.
"""

from __future__ import annotations

import asyncio
import contextlib
import os
import signal
import socket
import subprocess
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402
from pymavlink.dialects.v20 import common as mavlink2  # noqa: E402

from tests.interop.conftest import BIN, free_port  # noqa: E402
from tests.interop.proc_util import stop_process
from tests.interop.pty_pair import null_modem

pytestmark = pytest.mark.timeout(150)
UP_TIMEOUT_S = 30.0


@dataclass
class Proc:
    name: str
    proc: subprocess.Popen[bytes]
    log_path: Path

    def log(self) -> str:
        return self.log_path.read_text(errors="replace") if self.log_path.exists() else ""

    def wait_log(self, text: str, timeout: float = UP_TIMEOUT_S, count: int = 1) -> None:
        deadline = time.monotonic() + timeout
        while self.log().count(text) < count:
            assert self.proc.poll() is None, f"{self.name} exited:\n{self.log()}"
            assert time.monotonic() < deadline, f"{self.name}: no {text!r} within {timeout} s:\n{self.log()}"
            time.sleep(0.02)

    def stop(self) -> int:
        if self.proc.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.kill(self.proc.pid, signal.SIGCONT)  # a SIGSTOPped one cannot take SIGTERM
        return stop_process(self.proc)


@pytest.fixture
def spawn(tmp_path: Path) -> Iterator[Callable[..., Proc]]:
    started: list[Proc] = []

    def start(name: str, *args: str) -> Proc:
        log_path = tmp_path / f"{name}-{len(started)}.log"
        with log_path.open("wb") as log:
            proc = subprocess.Popen([str(BIN), *args], stdout=log, stderr=subprocess.STDOUT)
        p = Proc(name, proc, log_path)
        started.append(p)
        return p

    yield start
    for p in reversed(started):
        with contextlib.suppress(Exception):
            p.stop()


def start_loop(spawn: Callable[..., Proc], *, bridge_out: int, ap_out: int, speed: str = "4", seed: int = 0,
               ap_args: tuple[str, ...] = (), sim_port: int | None = None) -> tuple[Proc, Proc, int]:
    """Bridge on tcpin://127.0.0.1:P and our autopilot connecting to it (or to sim_port, e.g. a proxy)."""
    port = free_port(socket.SOCK_STREAM)
    bridge = spawn("bridge", "hil", "--autopilot", f"tcpin://127.0.0.1:{port}", "--out",
                   f"udpout://127.0.0.1:{bridge_out}", "--speed", speed, "--seed", str(seed))
    bridge.wait_log("sim-vehicle hil up")
    ap = spawn("autopilot", "autopilot", "--sim", f"tcpout://127.0.0.1:{sim_port or port}", "--out",
               f"udpout://127.0.0.1:{ap_out}", "-v", *ap_args)
    return bridge, ap, port


# ---------------------------------------------------------------------------------------------- MAVSDK


def test_mavsdk_flies_a_mission_through_the_two_process_loop(spawn: Callable[..., Proc]) -> None:
    pytest.importorskip("mavsdk_grpc")
    from tests.interop.test_mavsdk_grpc import fly

    g1, g2 = free_port(), free_port()
    bridge, ap, _ = start_loop(spawn, bridge_out=g1, ap_out=g2)
    seen = asyncio.run(asyncio.wait_for(fly(g2, free_port(socket.SOCK_STREAM)), 140))
    assert seen["health_all_ok"] is True
    assert seen["home"].latitude_deg == pytest.approx(37.2939, abs=1e-6)
    assert seen["position"].relative_altitude_m == pytest.approx(0.0, abs=0.1)
    assert seen["takeoff_reached_m"] == pytest.approx(2.5, abs=0.3)
    assert len(seen["downloaded"]) == 3
    assert seen["progress"][-1] == (3, 3) and seen["finished"] is True
    assert (seen["param_before"], seen["param_set"], seen["param_restored"]) == pytest.approx((2.5, 3.5, 2.5))
    assert seen["landed"] and seen["disarmed"]
    assert "lockstep: first HIL_ACTUATOR_CONTROLS" in bridge.log()
    ap.stop()
    text = ap.log()
    assert "simulator connected on tcpout://" in text
    stats = [ln for ln in text.splitlines() if "sim-vehicle autopilot stopping" in ln]
    assert stats and " 0 on the estimator" in stats[0], text[-2000:]  # flown on the bridge's ground truth


# ---------------------------------------------------------------------------------------------- gust, score

GUST_S = 8.0
OBJECTIVE = (1.0, 1.0, 1.0)
SPEED = 4.0


async def _vehicle_sleep(v, seconds: float) -> None:  # noqa: ANN001
    """Wait ``seconds`` of the vehicle's time (its time_boot_ms), so that a loaded machine running the vehicle
    slower than --speed does not shift the script against the flight (bounded by the caller's wait_for)."""
    t0 = v.state.time_boot_ms
    while v.state.time_boot_ms is None or t0 is None or v.state.time_boot_ms - t0 < seconds * 1000.0:
        if t0 is None:
            t0 = v.state.time_boot_ms
        await asyncio.sleep(0.01)


async def _exp1(port: int, path: Path) -> None:
    from gcs.client import Vehicle
    from gcs.recorder import Recorder

    with Recorder(path) as rec:
        v = await asyncio.wait_for(Vehicle.connect(f"udpin://127.0.0.1:{port}", recorder=rec), 20)
        try:
            await asyncio.wait_for(v.arm(), 5)
            await asyncio.wait_for(v.takeoff(1.0), 5)
            await _vehicle_sleep(v, 4.0)
            v.set_objective(*OBJECTIVE)
            await asyncio.wait_for(v.goto(*OBJECTIVE), 5)
            await _vehicle_sleep(v, 4.0)
            await asyncio.wait_for(v.gust(3.0, 5.0, 225.0, GUST_S), 5)
            await _vehicle_sleep(v, GUST_S + 4.0)
        finally:
            await v.close()


def _score(path: Path) -> tuple[object, float, float]:
    """(hover score over the gust, largest error during it, error 3 s after it) from a recording."""
    from controllers.metrics import hover_score
    from gcs.analysis.load import RX_PREFIX, load_flight
    from gcs.recorder.reader import columns

    f = load_flight(path)
    wind = f.topics.get(RX_PREFIX + "WIND_COV", [])  # from whichever component streams it
    c = columns(wind, ["time_usec", "wind_x", "wind_y"])
    wt = c["time_usec"].astype(float) / 1e6 - f.t0_boot_s
    ws = np.hypot(c["wind_x"].astype(float), c["wind_y"].astype(float))
    s = hover_score(f.pos_t_s, f.pos_enu_m, OBJECTIVE, wind_t_s=wt, wind_h_speed_m_s=ws)
    err = np.linalg.norm(f.pos_enu_m - np.array(OBJECTIVE), axis=1)
    t1 = s.window_s[1]
    after = err[(f.pos_t_s > t1 + 3.0) & (f.pos_t_s < t1 + 4.0)]
    assert after.size > 10, "no samples after the gust"
    return s, float(s.max_abs_m), float(after.mean())


def test_gust_through_the_bridge_and_hover_score_matches_one_process(spawn: Callable[..., Proc],
                                                                     tmp_path: Path) -> None:
    g = free_port()
    start_loop(spawn, bridge_out=g, ap_out=g, speed=str(SPEED))  # both to one port: the client finds the gust
    asyncio.run(asyncio.wait_for(_exp1(g, tmp_path / "hil.mcap"), 60))
    hil, hil_max, hil_after = _score(tmp_path / "hil.mcap")
    g1 = free_port()
    one = spawn("vehicle", "--out", f"udpout://127.0.0.1:{g1}", "--speed", str(SPEED))
    asyncio.run(asyncio.wait_for(_exp1(g1, tmp_path / "one.mcap"), 60))
    one.stop()
    ref, _, _ = _score(tmp_path / "one.mcap")
    print(f"hover rms_3d: two-process {hil.rms_3d_m:.4f} m, one-process {ref.rms_3d_m:.4f} m")
    assert GUST_S - 1.0 < hil.window_s[1] - hil.window_s[0] <= GUST_S + 0.6, hil.window_s
    assert hil_max > 0.05, "the gust did not move the vehicle"
    assert hil_after < 0.1, f"no recovery after the gust: mean error {hil_after:.3f} m"
    # The loop flies on the bridge's ground truth and runs the law at 250 Hz; the one-process vehicle flies
    # (and reports) a state with docs/paper.md §6 noise at 100 Hz: the loop scores 12-17 % better here
    # (README).
    # It must not be worse than the one-process run by more than 20 % (the bound), nor better by more
    # than 40 % (the script waits in vehicle time, so both fly the same timeline even on a loaded machine).
    assert 0.6 * ref.rms_3d_m <= hil.rms_3d_m <= 1.2 * ref.rms_3d_m, (hil, ref)


def test_gcs_experiment_connect_flies_two_laws_through_the_loop(spawn: Callable[..., Proc],
                                                                tmp_path: Path) -> None:
    """``gcs experiment --connect`` against the running two-process loop: the law switch goes to our autopilot
    (it has CTL_LAW), the gust to the bridge (the component that streams WIND_COV), and each law is scored over
    the bridge's wind; RTL between the laws, so the second starts from home."""
    import json
    import sys

    from gcs.analysis import analyse_file

    g = free_port()
    bridge, ap, _ = start_loop(spawn, bridge_out=g, ap_out=g, speed="8")
    gcs = Path(sys.executable).parent / "gcs"
    p = subprocess.run([str(gcs), "experiment", "--connect", f"udpin://127.0.0.1:{g}", "--laws", "tsta,astrl",
                        "--duration", "4", "--out", str(tmp_path / "o"), "--json", str(tmp_path / "r.json")],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stdout + p.stderr + bridge.log()[-1500:] + ap.log()[-1500:]
    doc = json.loads((tmp_path / "r.json").read_text())
    for law in ("tsta", "astrl"):
        entry = doc["laws"][law]
        assert entry["status"] == "ok" and entry["law_set"] is True, entry
        hover = entry["hover"]
        assert 3.4 < hover["window_s"][1] - hover["window_s"][0] <= 4.1, hover  # the bridge's WIND_COV
        assert hover["max_abs_m"] > 0.05, "the gust did not reach the vehicle"
        assert hover["rms_3d_m"] < 0.15, hover
        report = analyse_file(entry["file"])
        assert report.controller is not None and report.controller.law == law
    from gcs.analysis.load import load_flight

    start = load_flight(doc["laws"]["astrl"]["file"]).pos_enu_m[0]
    assert np.hypot(start[0], start[1]) < 0.3, start  # returned home (RTL) after the first law
    bridge.stop()  # with the controller still connected
    assert "0 refused and 0 clamped controls" in bridge.log(), bridge.log()[-1500:]
    assert "Traceback" not in bridge.log() and "Exception in callback" not in bridge.log(), bridge.log()[-3000:]
    assert "hit the ground" not in bridge.log()  # two landings at 0.7 m/s: not reported as crashes


# ---------------------------------------------------------------------------------------------- lockstep


class HoldProxy:
    """TCP proxy between the autopilot (client) and the bridge (server) that can hold the simulator's stream
    at one HIL_SENSOR: simulation time then stands still at a known instant while a ground station acts."""

    def __init__(self, bridge_port: int, hold_usec: int) -> None:
        self.srv = socket.create_server(("127.0.0.1", 0))
        self.port = self.srv.getsockname()[1]
        self.bridge_port, self.hold_usec = bridge_port, hold_usec
        self.held = threading.Event()
        self.release = threading.Event()
        self._threads: list[threading.Thread] = []
        self._socks: list[socket.socket] = []
        t = threading.Thread(target=self._accept, daemon=True)
        t.start()
        self._threads.append(t)

    def _accept(self) -> None:
        self.srv.settimeout(20)
        try:
            a, _ = self.srv.accept()
        except OSError:
            return
        b = socket.create_connection(("127.0.0.1", self.bridge_port), timeout=5)
        for s in (a, b):
            s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            s.settimeout(None)
        self._socks += [a, b]
        for target, args in ((self._down, (b, a)), (self._up, (a, b))):
            t = threading.Thread(target=target, args=args, daemon=True)
            t.start()
            self._threads.append(t)

    def _up(self, src: socket.socket, dst: socket.socket) -> None:
        with contextlib.suppress(OSError):
            while data := src.recv(65536):
                dst.sendall(data)

    def _down(self, src: socket.socket, dst: socket.socket) -> None:
        parser = mavlink2.MAVLink(None)
        parser.robust_parsing = True
        with contextlib.suppress(OSError):
            while data := src.recv(65536):
                out = b""  # forwarded as received chunks (one simulator step stays one write)
                for m in parser.parse_buffer(data) or []:
                    if (m.get_type() == "HIL_SENSOR" and m.time_usec == self.hold_usec
                            and not self.release.is_set()):
                        if out:
                            dst.sendall(out)
                        out = b""
                        self.held.set()
                        self.release.wait(10)
                    out += bytes(m.get_msgbuf())
                if out:
                    dst.sendall(out)

    def close(self) -> None:
        self.release.set()
        for s in [*self._socks, self.srv]:
            with contextlib.suppress(OSError):
                s.close()


class Listener:
    """A UDP socket keeping every datagram (in a thread, parsed only when asked: it must not fall behind)."""

    def __init__(self, port: int) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
        self.sock.bind(("127.0.0.1", port))
        self.sock.settimeout(0.2)
        self.raw: list[bytes] = []
        self.msgs: list = []
        self.peer: tuple[str, int] | None = None
        self._stop = threading.Event()
        self._parser = mavlink2.MAVLink(None)
        self._parser.robust_parsing = True
        self._t = threading.Thread(target=self._run, daemon=True)
        self._t.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                data, addr = self.sock.recvfrom(65536)
            except (TimeoutError, OSError):
                continue
            self.peer = addr
            self.raw.append(data)

    def of(self, name: str, compid: int | None = None) -> list:
        n = len(self.raw)
        for data in self.raw[self._done:n]:
            self.msgs.extend(self._parser.parse_buffer(data) or [])
        self._done = n
        return [m for m in self.msgs if m.get_type() == name
                and (compid is None or m.get_srcComponent() == compid)]

    _done = 0

    def send(self, msg) -> None:  # noqa: ANN001
        assert self.peer is not None
        gcs = mavlink2.MAVLink(None, srcSystem=255, srcComponent=190)
        self.sock.sendto(msg.pack(gcs), self.peer)

    def close(self) -> None:
        self._stop.set()
        self._t.join(timeout=2)
        self.sock.close()


def _wait(pred: Callable[[], bool], timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not pred():
        assert time.monotonic() < deadline, what
        time.sleep(0.01)


def _acked(lst: Listener, command: int, n: int = 1) -> Callable[[], bool]:
    return lambda: len([a for a in lst.of("COMMAND_ACK") if a.command == command]) >= n


HOLD_USEC = 400_000  # simulation time at which the proxy holds the stream while the commands go in
END_MS = 6000  # compare LOCAL_POSITION_NED up to this time_boot_ms


def _deterministic_flight(spawn: Callable[..., Proc], seed: int, *, pause: bool) -> tuple[list[bytes], dict]:
    g_bridge, g_ap = free_port(), free_port()
    lst_b, lst = Listener(g_bridge), Listener(g_ap)
    proxy = None
    facts: dict = {}
    try:
        port = free_port(socket.SOCK_STREAM)
        bridge = spawn("bridge", "hil", "--autopilot", f"tcpin://127.0.0.1:{port}", "--out",
                       f"udpout://127.0.0.1:{g_bridge}", "--speed", "0", "--seed", str(seed))
        bridge.wait_log("sim-vehicle hil up")
        proxy = HoldProxy(port, HOLD_USEC)
        ap = spawn("autopilot", "autopilot", "--sim", f"tcpout://127.0.0.1:{proxy.port}", "--out",
                   f"udpout://127.0.0.1:{g_ap}")
        assert proxy.held.wait(UP_TIMEOUT_S), ap.log()
        _wait(lambda: lst.peer is not None, 5, "no telemetry from the autopilot")
        # simulation time stands still at 396 ms: arm and take off to 1.5 m, both acknowledged
        lst.send(mavlink2.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0))
        _wait(_acked(lst, 400), 5, "no ARM ack")
        lst.send(mavlink2.MAVLink_command_long_message(1, 1, 22, 0, 0, 0, 0, 0, 0, 0, 1.5))
        _wait(_acked(lst, 22), 5, "no TAKEOFF ack")
        facts["acks"] = [(a.command, a.result) for a in lst.of("COMMAND_ACK")]
        proxy.release.set()
        _wait(lambda: any(m.time_boot_ms >= END_MS for m in lst.of("LOCAL_POSITION_NED")), 60,
              "the flight did not reach END_MS")
        facts["bridge_log"] = bridge.log()
        if pause:
            ap.proc.send_signal(signal.SIGSTOP)
            time.sleep(0.3)
            t_stop = max(m.time_usec for m in lst_b.of("WIND_COV"))
            time.sleep(2.0)
            t_paused = max(m.time_usec for m in lst_b.of("WIND_COV"))
            ap.proc.send_signal(signal.SIGCONT)
            time.sleep(1.0)
            t_resumed = max(m.time_usec for m in lst_b.of("WIND_COV"))
            facts["pause"] = (t_stop, t_paused, t_resumed)
    finally:
        if proxy is not None:
            proxy.close()
        lst.close()
        lst_b.close()
    # from 20 ms: the first sample's time depends on when the first ground truth arrived (free-run start)
    lpos = [m for m in lst.of("LOCAL_POSITION_NED") if 20 <= m.time_boot_ms <= END_MS]
    facts["z"] = [m.z for m in lpos]
    return [bytes(m.get_msgbuf()[10:-2]) for m in lpos], facts  # the MAVLink 2 payload (no header, no CRC)


def test_lockstep_same_seed_same_trajectory_and_sigstop_pauses_time(spawn: Callable[..., Proc]) -> None:
    a, fa = _deterministic_flight(spawn, 7, pause=True)
    b, fb = _deterministic_flight(spawn, 7, pause=False)
    assert fa["acks"] == [(400, 0), (22, 0)] == fb["acks"]
    for f in (fa, fb):
        assert "flight controller silent" not in f["bridge_log"]
    # 50 Hz of simulation time from boot, nothing lost, byte for byte the same
    assert len(a) == len(b) == END_MS // 20, (len(a), len(b))
    assert a == b
    assert min(fa["z"]) < -1.3  # it took off: the trajectory is not trivially constant
    t_stop, t_paused, t_resumed = fa["pause"]
    print(f"bridge time_usec: at SIGSTOP {t_stop}, after 2 s stopped {t_paused}, 1 s after SIGCONT {t_resumed}")
    assert t_paused - t_stop <= 100_000, fa["pause"]  # at most one nudge of the bridge's watchdog per second
    assert t_resumed - t_paused > 500_000, fa["pause"]  # runs again (>= 0.5 s of simulation in 1 s)


# ---------------------------------------------------------------------------------------------- serial


def test_serial_link_over_a_pty_pair_with_gcs_routed_through_the_bridge(spawn: Callable[..., Proc]) -> None:
    with null_modem() as (dev_b, dev_a):
        g_bridge, g_ap = free_port(), free_port()
        bridge = spawn("bridge", "hil", "--autopilot", f"serial://{dev_b}:921600", "--out",
                       f"udpout://127.0.0.1:{g_bridge}", "--speed", "4")
        bridge.wait_log("sim-vehicle hil up")
        ap = spawn("autopilot", "autopilot", "--sim", f"serial://{dev_a}:921600", "--out",
                   f"udpout://127.0.0.1:{g_ap}")
        gcs = mavutil.mavlink_connection(f"udpin:127.0.0.1:{g_bridge}", source_system=255, source_component=190)
        try:
            hb = None
            deadline = time.monotonic() + UP_TIMEOUT_S
            while hb is None and time.monotonic() < deadline:
                m = gcs.recv_match(type="HEARTBEAT", blocking=True, timeout=1)
                if m is not None and m.get_srcComponent() == 1:
                    hb = m
            assert hb is not None, ap.log() + bridge.log()
            assert (hb.type, hb.autopilot) == (2, 12)
            gcs.target_system, gcs.target_component = 1, 1
            pv = None
            for _ in range(3):  # a ground station retries an unanswered read (ours, QGC and MAVProxy do)
                gcs.mav.param_request_read_send(1, 1, b"MIS_TAKEOFF_ALT", -1)
                pv = gcs.recv_match(type="PARAM_VALUE", blocking=True, timeout=4)
                if pv is not None:
                    break
            assert pv is not None and pv.param_id == "MIS_TAKEOFF_ALT" and pv.param_value == pytest.approx(2.5)
            gcs.mav.command_long_send(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
            ack = gcs.recv_match(type="COMMAND_ACK", blocking=True, timeout=5)
            assert ack is not None and (ack.command, ack.result) == (400, 0)
            gcs.mav.command_long_send(1, 1, 22, 0, 0, 0, 0, 0, 0, 0, 1.0)
            deadline = time.monotonic() + 20
            alt = 0.0
            while alt < 0.9 and time.monotonic() < deadline:
                m = gcs.recv_match(type="LOCAL_POSITION_NED", blocking=True, timeout=1)
                if m is not None:
                    alt = -m.z
            assert alt >= 0.9, "did not take off over the serial link"
        finally:
            gcs.close()
        assert "lockstep: first HIL_ACTUATOR_CONTROLS" in bridge.log()


# ---------------------------------------------------------------------------------------------- bad input


def _recv_until(conn: socket.socket, parser: mavlink2.MAVLink, got: list, pred: Callable[[list], bool]) -> None:
    """Read ``conn`` into ``got`` (parsed by ``parser``) until ``pred(got)``; at most 5 s."""
    deadline = time.monotonic() + 5
    while not pred(got):
        assert time.monotonic() < deadline, [m.get_type() for m in got]
        got.extend(parser.parse_buffer(conn.recv(65536)) or [])


def test_simulator_disconnects_and_returns_and_garbage_is_ignored(spawn: Callable[..., Proc]) -> None:
    """A fake simulator (this test) on TCP: PX4's greeting, echoed time, garbage counted, 0.5 s reconnects."""
    srv = socket.create_server(("127.0.0.1", 0))
    port = srv.getsockname()[1]
    srv.settimeout(UP_TIMEOUT_S)
    ap = spawn("autopilot", "autopilot", "--sim", f"tcpout://127.0.0.1:{port}", "--out",
               f"udpout://127.0.0.1:{free_port()}")
    sim = mavlink2.MAVLink(None, srcSystem=1, srcComponent=25)
    home = (372939000, 1269754000, 60000)
    try:
        for conn_no in (1, 2):
            t_close = time.monotonic()
            conn, _ = srv.accept()
            if conn_no == 2:
                # it waits before reconnecting (0.5 s); the accept timeout bounds the late side
                assert time.monotonic() - t_close > 0.2
            conn.settimeout(5)
            parser = mavlink2.MAVLink(None)
            got: list = []
            _recv_until(conn, parser, got, lambda g: any(m.get_type() == "HEARTBEAT" for m in g))
            cmd, hb = got[0], got[1]
            assert cmd.get_type() == "COMMAND_LONG" and (cmd.command, cmd.param1, cmd.param2) == (511, 115, 5000)
            assert hb.get_type() == "HEARTBEAT" and (hb.type, hb.autopilot) == (2, 12)
            base = (conn_no - 1) * 1_000_000
            for k in range(1, 41):
                t = base + 4000 * k
                data = mavlink2.MAVLink_hil_sensor_message(t, 0, 0, -9.81, 0, 0, 0, 0.3, -0.04, 0.41, 1006.0571,
                                                           0, 60, 15, 0x1BFF, 0).pack(sim)
                if k % 5 == 0:
                    st = mavlink2.MAVLink_hil_state_quaternion_message(t, [1, 0, 0, 0], 0, 0, 0, *home, 0, 0, 0,
                                                                       0, 0, 0, 0, 1000).pack(sim)
                    data += st
                if k % 7 == 0:  # noise, then a frame with a broken CRC, then the good frames, then noise
                    broken = bytearray(mavlink2.MAVLink_hil_sensor_message(
                        t - 1, 0, 0, -9.81, 0, 0, 0, 0.3, -0.04, 0.41, 1006.0571, 0, 60, 15, 0x1BFF, 0).pack(sim))
                    broken[-1] ^= 0xFF
                    data = b"garbage\x00\x01\x02" + bytes(broken) + data + b"\x55" * 13
                conn.sendall(data)
                _recv_until(conn, parser, got, lambda g, t=t: any(
                    m.get_type() == "HIL_ACTUATOR_CONTROLS" and m.time_usec == t for m in g))
            replies = [m for m in got if m.get_type() == "HIL_ACTUATOR_CONTROLS"]
            assert [m.time_usec for m in replies] == [base + 4000 * k for k in range(1, 41)]
            assert {(m.mode, m.flags) for m in replies} == {(1, 1)}  # disarmed, lockstep
            assert all(max(m.controls) == 0.0 for m in replies)
            if conn_no == 1:  # connected, but nothing comes (a paused simulator, or one serving another controller)
                ap.wait_log("simulator connected but silent", timeout=5)
            conn.close()
            if conn_no == 1:
                ap.wait_log("went away", timeout=5)
                assert "reconnecting every 0.5 s" in ap.log()
    finally:
        srv.close()
    ap.wait_log("simulator connected", count=2, timeout=5)
    assert ap.stop() == 0
    text = ap.log()
    line = next(ln for ln in text.splitlines() if "sim-vehicle autopilot stopping" in ln)
    garbage = int(line.split(" garbage frames")[0].rsplit(" ", 1)[1])
    assert garbage >= 10, line  # 5 noise runs + 5 broken frames per connection, at least
    assert "80 HIL_SENSOR answered" in line and "2 connections" in line, line


# ---------------------------------------------------------------------------------------------- TUI params

def test_tui_params_screen_lists_and_sets_the_bridges_wind_parameters(spawn: Callable[..., Proc]) -> None:
    """In the loop the SIM_WIND_* parameters belong to the bridge (compid 25), not the autopilot: the TUI's
    params screen lists both components and sets a bridge parameter on the bridge."""
    from textual.widgets import DataTable, Input, Static

    from gcs.tui import GcsApp
    from gcs.tui.flight import FlightScreen
    from gcs.tui.forms import FormScreen
    from gcs.tui.params import ParamsScreen

    g = free_port()
    start_loop(spawn, bridge_out=g, ap_out=g, speed="2")
    app = GcsApp(url=f"udpin://127.0.0.1:{g}")

    async def until(pilot, cond, timeout_s: float, what: str) -> None:  # noqa: ANN001
        deadline = time.monotonic() + timeout_s
        while not cond():
            assert time.monotonic() < deadline, f"timed out waiting for {what}"
            await pilot.pause(0.1)

    async def main() -> None:
        async with app.run_test(size=(100, 30)) as pilot:
            flight = app.screen
            assert isinstance(flight, FlightScreen)
            await until(pilot, lambda: flight.vehicle is not None and flight.vehicle.wind_component == 25, 30.0,
                        "connected, WIND_COV from the bridge")
            await pilot.press("p")
            await until(pilot, lambda: isinstance(app.screen, ParamsScreen), 5.0, "params screen")
            params = app.screen
            message = lambda: str(params.query_one("#message", Static).render())  # noqa: E731
            await until(pilot, lambda: "of component 25)" in message(), 30.0, "both parameter lists")
            assert params.component_of["SIM_WIND_SPD"] == 25 and params.component_of["CTL_LAW"] == 1
            table = params.query_one("#params", DataTable)
            params.query_one("#search", Input).value = "SIM_WIND_SPD"
            await until(pilot, lambda: table.row_count == 1, 5.0, "one row")
            assert table.get_row_at(0)[0] == "SIM_WIND_SPD" and table.get_row_at(0)[3] == "25"
            table.focus()
            await pilot.press("enter")
            await until(pilot, lambda: isinstance(app.screen, FormScreen), 5.0, "value form")
            app.screen.query_one("#field-value", Input).value = "2"
            app.screen.query_one("#field-value", Input).focus()
            await pilot.press("enter")
            await until(pilot, lambda: "confirmed" in message(), 10.0, "set confirmed")
            v = flight.vehicle
            assert v is not None
            await until(pilot, lambda: v.state.wind is not None and abs(v.state.wind.speed_m_s - 2.0) < 0.05,
                        10.0, "the bridge's wind at 2 m/s")
            assert await asyncio.wait_for(v.get_param("SIM_WIND_SPD", component=25), 5.0) == 2.0
            await pilot.press("escape")
            await pilot.press("ctrl+q")

    asyncio.run(asyncio.wait_for(main(), 90))


def test_mavproxy_reaches_the_bridges_wind_parameters(spawn: Callable[..., Proc], tmp_path: Path) -> None:
    """MAVProxy: `set target_component 25` then `param fetch` lists the bridge's SIM_WIND_* at once (its MAVFTP
    request is refused, not left to time out) and `param set` changes the bridge's wind."""
    from tests.interop.mavproxy_driver import MavProxy

    g = free_port()
    start_loop(spawn, bridge_out=g, ap_out=g, speed="2")
    mp = MavProxy(g, tmp_path / "mavproxy")
    try:
        mp.expect(r"Received \d+ parameters", 30.0, "the autopilot's parameters")
        mp.send("set target_component 25")
        t0 = time.monotonic()
        mp.command("param fetch", r"Received [1-9]\d* parameters", 8.0, "the bridge's parameters")
        assert time.monotonic() - t0 < 6.0  # no 11 s MAVFTP timeout first
        mp.send("param set SIM_WIND_SPD 1.5")  # MAVProxy prints nothing when it is accepted
        mp.poll("param show SIM_WIND_SPD", r"SIM_WIND_SPD\s+([\d.]+)", lambda m: float(m.group(1)) == 1.5, 5.0)
        wind_x = r"wind_x\s*:\s*([-\d.]+)"  # steady 1.5 m/s from the north (SIM_WIND_DIR 0): toward −x
        mp.poll("status WIND_COV", wind_x, lambda m: abs(float(m.group(1)) + 1.5) < 0.05, 10.0)
        mp.command("long USER_1 3 5 225 25", r"COMMAND_ACK.*USER_1.*ACCEPTED", 5.0, "the gust, to the bridge")
        mp.poll("status WIND_COV", wind_x, lambda m: float(m.group(1)) > 0.3, 10.0)  # + 3..5 m/s toward NE
    finally:
        mp.close()
