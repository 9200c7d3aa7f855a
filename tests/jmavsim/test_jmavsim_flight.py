"""Our autopilot flies jMAVSim, a simulator no one here wrote (``make test-jmavsim``; skipped without
``JMAVSIM_JAR``, see conftest.py).

``sim-vehicle autopilot --airframe iris --sim tcpout://...`` connects to jMAVSim (headless, ``-no-gui``; with and
without ``-lockstep``) as PX4 SITL does, and a pymavlink ground station arms it, takes off to 2 m, hovers and
lands it over UDP. The position is judged by jMAVSim's own truth, not by what our autopilot reports: the
autopilot's TCP link runs through a relay here (``TruthTap``) that decodes jMAVSim's HIL_STATE_QUATERNION on the
way (lat/lon, and alt, which jMAVSim fills with its NED z in mm: −height). That alt is also why the autopilot
must not fly on that message; it refuses it (the barometer says 488 m AMSL) and flies our estimator on
HIL_SENSOR and HIL_GPS, homed at jMAVSim's Zürich origin.
"""

from __future__ import annotations

import math
import re
import signal
import socket
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest

from link.codec import Codec
from link.frames import LocalFrame
from tests.interop.conftest import free_port
from tests.interop.proc_util import stop_process
from tests.jmavsim.conftest import JMAVSIM_JAR

HEIGHT_M = 2.0
HOVER_S = 10.0  # wall s of hover that is judged (after SETTLE_S)
SETTLE_S = 3.0
JAVA_OPTS = ("--add-exports", "java.base/java.lang=ALL-UNNAMED", "--add-exports",
             "java.desktop/sun.awt=ALL-UNNAMED", "--add-exports", "java.desktop/sun.java2d=ALL-UNNAMED",
             "-XX:GCTimeRatio=20", "-Djava.awt.headless=true")  # as PX4's jmavsim_run.sh, plus headless


@dataclass
class TruthTap:
    """A TCP relay autopilot ↔ jMAVSim on 127.0.0.1 that records jMAVSim's truth from the stream it passes on:
    ``samples`` of (wall s, time_usec, lat deg, lon deg, height m = −alt)."""

    sim_port: int
    samples: list[tuple[float, int, float, float, float]] = field(default_factory=list)
    server: socket.socket = field(init=False)
    _stop: threading.Event = field(default_factory=threading.Event)
    _threads: list[threading.Thread] = field(default_factory=list)
    _socks: list[socket.socket] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.server = socket.create_server(("127.0.0.1", 0))
        self.server.settimeout(0.2)
        self._spawn(self._accept)

    @property
    def port(self) -> int:
        return int(self.server.getsockname()[1])

    def _spawn(self, target: Any, *args: Any) -> None:
        t = threading.Thread(target=target, args=args, daemon=True)
        t.start()
        self._threads.append(t)

    def _accept(self) -> None:
        while not self._stop.is_set():
            try:
                down, _ = self.server.accept()
            except TimeoutError:
                continue
            except OSError:
                return
            up = socket.create_connection(("127.0.0.1", self.sim_port), timeout=5.0)
            for s in (down, up):
                s.settimeout(0.2)
                s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                self._socks.append(s)
            self._spawn(self._pump, down, up, None)
            self._spawn(self._pump, up, down, Codec(sysid=255, compid=0))

    def _pump(self, src: socket.socket, dst: socket.socket, decoder: Codec | None) -> None:
        while not self._stop.is_set():
            try:
                data = src.recv(65536)
            except TimeoutError:
                continue
            except OSError:
                break
            if not data:
                break
            try:
                dst.sendall(data)
            except OSError:
                break
            if decoder is not None:
                now = time.monotonic()
                for f in decoder.decode(data):
                    if f.name == "HIL_STATE_QUATERNION":
                        m = f.msg
                        self.samples.append((now, int(m.time_usec), m.lat * 1e-7, m.lon * 1e-7, -m.alt * 1e-3))
        for s in (src, dst):
            s.close()

    def close(self) -> None:
        self._stop.set()
        self.server.close()
        for t in self._threads:
            t.join(timeout=2.0)
        for s in self._socks:
            s.close()


class Gcs:
    """A pymavlink ground station on udpin://127.0.0.1:PORT, talking to sysid 1 / compid 1."""

    def __init__(self, port: int) -> None:
        from pymavlink import mavutil

        self.m = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255, source_component=190)
        self.texts: list[str] = []
        self.local: list[tuple[float, float, float, float]] = []  # wall s, x north, y east, height
        self.armed: bool | None = None

    def pump(self, seconds: float, until: Any = None) -> Any:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            msg = self.m.recv_match(blocking=True, timeout=0.2)
            if msg is None or msg.get_srcSystem() != 1 or msg.get_srcComponent() != 1:
                continue
            t = msg.get_type()
            if t == "STATUSTEXT":
                self.texts.append(msg.text)
            elif t == "LOCAL_POSITION_NED":
                self.local.append((time.monotonic(), msg.x, msg.y, -msg.z))
            elif t == "HEARTBEAT":
                self.armed = bool(msg.base_mode & 128)
            if until is not None and until(msg):
                return msg
        return None

    def command(self, cmd: int, *params: float, timeout: float = 3.0) -> int | None:
        p = list(params) + [0.0] * (7 - len(params))
        self.m.mav.command_long_send(1, 1, cmd, 0, *p)
        ack = self.pump(timeout, lambda x: x.get_type() == "COMMAND_ACK" and x.command == cmd)
        return None if ack is None else int(ack.result)

    def close(self) -> None:
        self.m.close()


def _listening(port: int) -> bool:
    """Whether a TCP socket listens on ``port`` (read from /proc: a probe connection would be the one
    connection jMAVSim accepts)."""
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        try:
            lines = Path(table).read_text().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            cols = line.split()
            if int(cols[1].rsplit(":", 1)[1], 16) == port and cols[3] == "0A":
                return True
    return False


def _wait(pred: Any, timeout: float, what: str, procs: dict[str, subprocess.Popen[bytes]]) -> None:
    end = time.monotonic() + timeout
    while not pred():
        for name, p in procs.items():
            assert p.poll() is None, f"{name} exited with {p.returncode} while waiting for {what}"
        assert time.monotonic() < end, f"timed out waiting for {what}"
        time.sleep(0.1)


def _fly(tmp: Path, lockstep: bool) -> dict[str, Any]:
    jar = Path(JMAVSIM_JAR).resolve()
    sim_port, gcs_port = free_port(socket.SOCK_STREAM), free_port()
    sim_log, ap_log = tmp / "jmavsim.log", tmp / "autopilot.log"
    jmav = subprocess.Popen(["java", *JAVA_OPTS, "-jar", str(jar), "-tcp", f"127.0.0.1:{sim_port}", "-no-gui",
                             *(["-lockstep"] if lockstep else [])],
                            cwd=jar.parent, stdout=sim_log.open("wb"), stderr=subprocess.STDOUT)
    procs: dict[str, subprocess.Popen[bytes]] = {"jMAVSim": jmav}
    tap: TruthTap | None = None
    gcs: Gcs | None = None
    try:
        _wait(lambda: _listening(sim_port), 30.0, "jMAVSim to listen", procs)
        tap = TruthTap(sim_port)
        gcs = Gcs(gcs_port)
        repo = Path(__file__).resolve().parents[2]
        procs["autopilot"] = subprocess.Popen(
            [sys.executable, "-m", "sim_vehicle", "autopilot", "--airframe", "iris", "--sim",
             f"tcpout://127.0.0.1:{tap.port}", "--out", f"udpout://127.0.0.1:{gcs_port}", "-v"],
            cwd=repo, stdout=ap_log.open("wb"), stderr=subprocess.STDOUT)
        assert gcs.pump(60, lambda x: x.get_type() == "LOCAL_POSITION_NED") is not None, "no telemetry"
        result = None
        for _ in range(20):  # the estimator needs jMAVSim's first 3D fix (its eph starts at 100 m)
            result = gcs.command(400, 1.0)
            if result == 0:
                break
            gcs.pump(1.0)
        assert result == 0, f"arming: {result}, {gcs.texts}"
        assert gcs.command(22, 0, 0, 0, math.nan, math.nan, math.nan, HEIGHT_M) == 0
        assert gcs.pump(40, lambda x: x.get_type() == "STATUSTEXT" and x.text == "Takeoff complete") is not None, \
            gcs.texts
        gcs.pump(SETTLE_S)
        t0 = time.monotonic()
        gcs.pump(HOVER_S)
        t1 = time.monotonic()
        assert gcs.command(21, 0, 0, 0, math.nan, math.nan, math.nan, math.nan) == 0
        disarmed = gcs.pump(60, lambda x: x.get_type() == "HEARTBEAT" and not x.base_mode & 128)
        gcs.pump(1.0)
        return {"t0": t0, "t1": t1, "disarmed": disarmed is not None, "texts": list(gcs.texts),
                "local": list(gcs.local), "truth": list(tap.samples), "ap_log": ap_log, "sim_log": sim_log}
    finally:
        if gcs is not None:
            gcs.close()
        ap = procs.get("autopilot")
        if ap is not None and ap.poll() is None:
            ap.send_signal(signal.SIGINT)
            try:
                ap.wait(timeout=5.0)
            except subprocess.TimeoutExpired:
                pass
        for p in procs.values():
            stop_process(p)
        if tap is not None:
            tap.close()


@pytest.mark.timeout(300)
@pytest.mark.parametrize("lockstep", [True, False], ids=["lockstep", "free-running"])
def test_our_autopilot_takes_off_hovers_and_lands_in_jmavsim(tmp_path: Path, lockstep: bool) -> None:
    r = _fly(tmp_path, lockstep)
    ap_log = r["ap_log"].read_text(errors="replace")
    truth = r["truth"]
    assert truth, "the tap saw no HIL_STATE_QUATERNION"
    # jMAVSim's truth altitude is refused at once (barometer 488 m AMSL), home is its Zürich origin
    assert "Sim truth disagrees with sensors: estimator" in r["texts"], r["texts"]
    assert re.search(r"is 48\d\.\d m from its barometer's ISA altitude", ap_log), ap_log[-3000:]
    assert "flying on our estimator" in ap_log
    assert "home is now 47.39774" in ap_log, ap_log[-3000:]
    assert r["disarmed"] and "Landed" in r["texts"], r["texts"]

    frame = LocalFrame((truth[0][2], truth[0][3], 0.0))
    start = frame.to_enu(truth[0][2], truth[0][3], 0.0)
    hover = [(w, *frame.to_enu(lat, lon, 0.0)[:2], h) for w, _, lat, lon, h in truth if r["t0"] <= w <= r["t1"]]
    assert len(hover) > 100, len(hover)
    heights = [h for *_, h in hover]
    err = [math.sqrt((e - start[0]) ** 2 + (n - start[1]) ** 2 + (h - HEIGHT_M) ** 2) for _, e, n, h in hover]
    rms = math.sqrt(sum(x * x for x in err) / len(err))
    mean_h = sum(heights) / len(heights)
    # what the autopilot reported over the same wall window, against the truth of the same moments
    local = [(w, h) for w, _, _, h in r["local"] if r["t0"] <= w <= r["t1"]]
    assert local
    k, gaps = 0, []
    for w, h in local:
        while k + 1 < len(truth) and truth[k + 1][0] <= w:
            k += 1
        gaps.append(abs(h - truth[k][4]))
    report_err = sum(gaps) / len(gaps)
    sim_s = (truth[-1][1] - truth[0][1]) * 1e-6
    wall_s = truth[-1][0] - truth[0][0]
    print(f"jMAVSim {'lockstep' if lockstep else 'free-running'}: true hover over {len(hover)} states: mean height "
          f"{mean_h:.3f} m (min {min(heights):.3f}, max {max(heights):.3f}), rms 3D error {rms:.3f} m, max "
          f"{max(err):.3f} m; |reported - true| height {report_err:.3f} m; simulated {sim_s:.1f} s in "
          f"{wall_s:.1f} wall s ({sim_s / wall_s:.2f}x)")
    assert abs(mean_h - HEIGHT_M) < 0.2, mean_h
    assert rms < 0.3 and max(err) < 0.6, (rms, max(err))
    assert report_err < 0.2, report_err
    assert truth[-1][4] < 0.15, truth[-1]  # back on the ground
