"""A real ``sim-vehicle hil`` process flown by plain pymavlink playing a PX4-convention flight controller.

The controller connects to the bridge's TCP port (as PX4 SITL connects to 4560), asks for
HIL_STATE_QUATERNION every 5000 µs and sends a HEARTBEAT, then answers HIL_SENSOR with
HIL_ACTUATOR_CONTROLS echoing its ``time_usec`` (PX4's convention). Loopback only, free ports, every wait
bounded, every process stopped.
"""

from __future__ import annotations

import contextlib
import math
import os
import socket
import subprocess
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

from tests.interop.conftest import BIN, free_port  # noqa: E402
from tests.interop.proc_util import stop_process

pytestmark = pytest.mark.timeout(90)
ISA_60M_HPA = 1006.0571  # ISA pressure at the default home's 60 m


@dataclass
class Hil:
    proc: subprocess.Popen[bytes]
    port: int
    gcs_port: int
    log_path: Path

    def log(self) -> str:
        return self.log_path.read_text(errors="replace") if self.log_path.exists() else ""

    def stop(self) -> None:
        stop_process(self.proc)


@pytest.fixture
def hil(tmp_path: Path) -> Iterator[Callable[..., Hil]]:
    started: list[Hil] = []

    def start(*extra: str, speed: str = "4") -> Hil:
        port, gcs_port = free_port(socket.SOCK_STREAM), free_port()
        log_path = tmp_path / f"hil-{port}.log"
        with log_path.open("wb") as log:
            proc = subprocess.Popen([str(BIN), "hil", "--autopilot", f"tcpin://127.0.0.1:{port}", "--out",
                                     f"udpout://127.0.0.1:{gcs_port}", "--speed", speed, *extra],
                                    stdout=log, stderr=subprocess.STDOUT)
        h = Hil(proc, port, gcs_port, log_path)
        started.append(h)
        deadline = time.monotonic() + 30
        while "sim-vehicle hil up" not in h.log():
            assert proc.poll() is None, h.log()
            assert time.monotonic() < deadline, "bridge did not come up"
            time.sleep(0.05)
        return h

    yield start
    for h in started:
        with contextlib.suppress(Exception):
            h.stop()


class FC:
    """PX4's side of the simulator API over TCP, in plain pymavlink."""

    def __init__(self, port: int, sysid: int = 1, interval_us: int = 5000) -> None:
        self.m = mavutil.mavlink_connection(f"tcp:127.0.0.1:{port}", source_system=sysid, source_component=1,
                                            retries=20)
        self.m.mav.command_long_send(0, 0, 511, 0, 115, interval_us, 0, 0, 0, 0, 0)
        self.m.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_QUADROTOR, mavutil.mavlink.MAV_AUTOPILOT_PX4, 0, 0, 0)
        self.seen: list = []

    def recv(self, timeout: float = 2.0):
        """The next message, or None after timeout s."""
        m = self.m.recv_match(blocking=True, timeout=timeout)
        if m is not None:
            self.seen.append(m)
        return m

    def next_sensor(self, timeout: float = 2.0):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            m = self.recv(deadline - time.monotonic())
            if m is not None and m.get_type() == "HIL_SENSOR":
                return m
        raise AssertionError("no HIL_SENSOR")

    def reply(self, t: int, controls=(0.0,) * 4, mode: int = 1) -> None:
        self.m.mav.hil_actuator_controls_send(t, list(controls) + [0.0] * (16 - len(controls)), mode, 1)

    def fly(self, until_usec: int, policy: Callable[[int], tuple[tuple[float, ...], int]]) -> None:
        """Answer every HIL_SENSOR (as PX4 does) with policy(time_usec) until time_usec >= until_usec."""
        while True:
            s = self.next_sensor()
            c, mode = policy(s.time_usec)
            self.reply(s.time_usec, c, mode)
            if s.time_usec >= until_usec:
                return

    def close(self) -> None:
        self.m.close()


def _of(msgs, name: str) -> list:
    return [m for m in msgs if m.get_type() == name]


def test_sensor_streams_free_run(hil: Callable[..., Hil]) -> None:
    h = hil()
    fc = FC(h.port)
    try:
        deadline = time.monotonic() + 30
        while len(_of(fc.seen, "HIL_SENSOR")) < 1800 and time.monotonic() < deadline:  # 7.2 s: past the first fix
            fc.recv()
    finally:
        fc.close()
    s = _of(fc.seen, "HIL_SENSOR")
    assert len(s) >= 1800
    t = np.array([m.time_usec for m in s])
    assert (np.diff(t) == 4000).all()
    assert {(m.fields_updated, m.id) for m in s} == {(0x1BFF, 0)}
    assert np.mean([m.zacc for m in s]) == pytest.approx(-9.81, abs=0.1)
    assert np.mean([m.abs_pressure for m in s]) == pytest.approx(ISA_60M_HPA, abs=0.01)
    assert np.mean([math.dist((0, 0, 0), (m.xmag, m.ymag, m.zmag)) for m in s]) == pytest.approx(0.51, abs=0.01)
    ack = _of(fc.seen, "COMMAND_ACK")
    assert [(a.command, a.result) for a in ack] == [(511, 0)]
    gps = _of(fc.seen, "HIL_GPS")
    sim_span_s = (t[-1] - t[0]) * 1e-6
    assert t[0] == 4000  # the first HIL_SENSOR: GPS time counts from it
    assert len(gps) == pytest.approx((t[-1] * 1e-6 - 5.0) * 10 + 1, abs=1.5)  # 10 Hz from the first fix at 5 s
    assert all(abs(g.lat - 372939000) < 100 and abs(g.lon - 1269754000) < 100 for g in gps)
    assert abs(gps[0].time_usec / 1e6 - time.time()) < 60  # Unix time
    st = _of(fc.seen, "HIL_STATE_QUATERNION")
    st_t = np.array([m.time_usec for m in st])
    assert len(st) == pytest.approx(sim_span_s * 200, abs=3)
    assert set(np.diff(st_t)) <= {4000, 8000} and np.mean(np.diff(st_t)) == pytest.approx(5000, rel=0.02)


def test_lockstep_one_sensor_per_reply_and_pause(hil: Callable[..., Hil]) -> None:
    h = hil(speed="0")
    fc = FC(h.port)
    try:
        fc.fly(100_000, lambda t: ((0.0,) * 4, 1))  # drain the free-run pipeline: answer every sensor
        last = fc.next_sensor()  # now exactly one sensor is outstanding: the last one
        for _ in range(50):
            fc.reply(last.time_usec)
            s = fc.next_sensor(timeout=2.0)
            assert s.time_usec == last.time_usec + 4000
            last = s
        # no reply: time stands still
        t0 = time.monotonic()
        while time.monotonic() - t0 < 0.5:
            m = fc.recv(timeout=0.1)
            assert m is None or m.get_type() != "HIL_SENSOR", "a HIL_SENSOR without a reply"
        fc.reply(last.time_usec)
        assert fc.next_sensor().time_usec == last.time_usec + 4000
        time.sleep(1.3)  # silent controller: reported, no hang
    finally:
        fc.close()
    deadline = time.monotonic() + 5
    while "disconnected" not in h.log() and time.monotonic() < deadline:
        time.sleep(0.05)
    text = h.log()
    assert "lockstep: first HIL_ACTUATOR_CONTROLS" in text
    assert "flight controller silent" in text


def test_single_motor_one_rolls_left_pitches_up_yaws_right(hil: Callable[..., Hil]) -> None:
    """PX4 motor 1 is front-right and turns CCW: alone at full throttle it lifts the right front (roll FRD −,
    pitch FRD +) and its reaction torque turns the body clockwise seen from above (yaw rate FRD +)."""
    h = hil(speed="0")
    fc = FC(h.port)
    try:
        fc.fly(300_000, lambda t: ((1.0,) * 4, 129))  # climb: on the ground only yaw could move
        fc.fly(400_000, lambda t: ((1.0, 0.0, 0.0, 0.0), 129))
        for _ in range(5):
            fc.recv(0.1)
    finally:
        fc.close()
    s = [m for m in _of(fc.seen, "HIL_SENSOR") if 380_000 <= m.time_usec <= 400_000]
    gyro = np.array([[m.xgyro, m.ygyro, m.zgyro] for m in s]).mean(axis=0)
    assert gyro[0] < -0.1 and gyro[1] > 0.1 and gyro[2] > 0.05, gyro
    st = [m for m in _of(fc.seen, "HIL_STATE_QUATERNION") if 380_000 <= m.time_usec <= 400_000]
    assert st and all(m.rollspeed < 0 and m.pitchspeed > 0 and m.yawspeed > 0 for m in st)
    assert all(m.alt > 60_100 for m in st)  # airborne


def _scripted_flight(hil: Callable[..., Hil], seed: str) -> dict[tuple[str, int], bytes]:
    h = hil("--seed", seed, speed="0")
    fc = FC(h.port)

    def policy(t: int) -> tuple[tuple[float, ...], int]:
        if t < 200_000:
            return (0.0,) * 4, 1
        return ((0.7, 0.68, 0.7, 0.69) if t < 500_000 else (0.5, 0.52, 0.49, 0.5)), 129

    try:
        fc.fly(800_000, policy)
    finally:
        fc.close()
    h.stop()
    # from 0.1 s on: the interval request may have come a step or two into the free-run
    return {(m.get_type(), m.time_usec): bytes(m.get_payload()) for m in fc.seen
            if m.get_type() in ("HIL_SENSOR", "HIL_STATE_QUATERNION") and 100_000 <= m.time_usec <= 800_000}


def test_same_seed_same_replies_byte_identical(hil: Callable[..., Hil]) -> None:
    a, b, c = _scripted_flight(hil, "3"), _scripted_flight(hil, "3"), _scripted_flight(hil, "4")
    assert sum(k[0] == "HIL_SENSOR" for k in a) == 176 and sum(k[0] == "HIL_STATE_QUATERNION" for k in a) == 140
    assert a == b
    assert a != c


def test_bad_input_garbage_and_reconnect(hil: Callable[..., Hil]) -> None:
    h = hil(speed="0")
    fc = FC(h.port)
    try:
        fc.fly(100_000, lambda t: ((0.0,) * 4, 1))
        fc.m.write(b"\x00\x01garbage\xfe\xfd\x05not mavlink at all" * 4)
        fc.fly(200_000, lambda t: ((math.nan, 0.5, 0.5, 0.5), 129))
        fc.fly(300_000, lambda t: ((1.7, -0.5, 1.0, 1.0), 129))
        last = fc.next_sensor()
    finally:
        fc.close()
    st = _of(fc.seen, "HIL_STATE_QUATERNION")
    assert all(np.isfinite([*m.attitude_quaternion, m.rollspeed, m.pitchspeed, m.yawspeed]).all() for m in st)
    deadline = time.monotonic() + 5
    while "disconnected" not in h.log() and time.monotonic() < deadline:
        time.sleep(0.05)
    fc2 = FC(h.port)  # a new controller: the bridge carries on from where it was, in free-run
    try:
        s = fc2.next_sensor(timeout=5)
        assert s.time_usec > last.time_usec
        fc2.fly(s.time_usec + 20_000, lambda t: ((0.0,) * 4, 1))
    finally:
        fc2.close()
    h.stop()
    text = h.log()
    assert "non-finite motor controls" in text and "outside [0, 1] clamped" in text
    assert text.count("flight controller connected") == 2 and "disconnected at time_usec" in text
    garbage = int(text.split(" garbage frames")[0].rsplit(" ", 1)[1])
    assert garbage >= 1


def test_gcs_heartbeat_gust_and_wind_cov(hil: Callable[..., Hil]) -> None:
    h = hil()
    gcs = mavutil.mavlink_connection(f"udpin:127.0.0.1:{h.gcs_port}", source_system=255, source_component=190)
    fc = FC(h.port, sysid=7)
    try:
        hb = None
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline:
            fc.recv(0.01)  # keep the controller's socket drained (free-run)
            m = gcs.recv_match(type="HEARTBEAT", blocking=True, timeout=0.05)
            if m is not None and m.get_srcSystem() == 7:
                hb = m
                break
        assert hb is not None, "no HEARTBEAT with the controller's sysid"
        assert hb.get_srcComponent() == 25 and hb.autopilot == mavutil.mavlink.MAV_AUTOPILOT_INVALID
        gcs.mav.command_long_send(7, 25, mavutil.mavlink.MAV_CMD_USER_1, 0, 6.0, 6.0, 225.0, 0, math.nan, 0, 0)
        ack = wind = None
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and (ack is None or wind is None):
            fc.recv(0.01)
            m = gcs.recv_match(blocking=True, timeout=0.05)
            if m is None:
                continue
            if m.get_type() == "COMMAND_ACK":
                ack = m
            elif m.get_type() == "WIND_COV" and ack is not None and math.hypot(m.wind_x, m.wind_y) > 1:
                wind = m
        assert ack is not None and ack.command == 31010 and ack.result == 0
        assert wind is not None
        assert (wind.wind_x, wind.wind_y, wind.wind_z) == pytest.approx((6 / math.sqrt(2), 6 / math.sqrt(2), 0.0),
                                                                         abs=1e-4)
    finally:
        fc.close()
        gcs.close()
