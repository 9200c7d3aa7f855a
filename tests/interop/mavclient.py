"""A small plain-pymavlink ground station for the interop tests (sysid 255, compid 190).

Every receive is bounded: ``wait_for`` loops ``recv_match(blocking=True, timeout=0.5)`` until a wall
deadline. Every message that passes through ``recv`` is book-kept (latest message per type, the latest
vehicle ``time_boot_ms``, all COMMAND_ACKs and STATUSTEXTs), so that nothing is lost while a test waits
for something else. Periodic senders (GCS heartbeat, offboard set-points) run from the same loop, so no
threads are needed.

MAVLINK20 must be set before pymavlink's mavutil is imported; this module does it.
"""

from __future__ import annotations

import math
import os
import socket
import struct
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any

os.environ["MAVLINK20"] = "1"

from pymavlink import mavutil  # noqa: E402

mavlink = mavutil.mavlink

NAN = math.nan
GCS_SYSID, GCS_COMPID = 255, 190
VEH_SYSID, VEH_COMPID = 1, 1

# PX4 custom modes (docs/clients.md §3A-3): main << 16 | sub << 24
MAIN_POSCTL, MAIN_AUTO, MAIN_OFFBOARD = 3, 4, 6
SUB_TAKEOFF, SUB_LOITER, SUB_MISSION, SUB_RTL, SUB_LAND = 2, 3, 4, 5, 6


def px4_mode(main: int, sub: int = 0) -> int:
    return (main << 16) | (sub << 24)


AUTO_TAKEOFF = px4_mode(MAIN_AUTO, SUB_TAKEOFF)
AUTO_LOITER = px4_mode(MAIN_AUTO, SUB_LOITER)
AUTO_MISSION = px4_mode(MAIN_AUTO, SUB_MISSION)
AUTO_LAND = px4_mode(MAIN_AUTO, SUB_LAND)
POSCTL = px4_mode(MAIN_POSCTL)
OFFBOARD = px4_mode(MAIN_OFFBOARD)

ON_GROUND = mavlink.MAV_LANDED_STATE_ON_GROUND
IN_AIR = mavlink.MAV_LANDED_STATE_IN_AIR
TAKEOFF = mavlink.MAV_LANDED_STATE_TAKEOFF
LANDING = mavlink.MAV_LANDED_STATE_LANDING

HOME_ALT_M = 60.0  # docs/architecture.md default home altitude
HOVER_U1_N = 0.618  # m·g of the Mambo (docs/paper.md §1.5, Table 1)


def f32(x: float) -> float:
    return float(struct.unpack("<f", struct.pack("<f", x))[0])


def same_f32(a: float, b: float) -> bool:
    """Equal as float32 bit patterns (works for bytewise-encoded integers too)."""
    return struct.pack("<f", a) == struct.pack("<f", b)


def int32_bytewise(value: int) -> float:
    """An INT32 parameter as PX4 puts it on the wire (docs/clients.md §3E-29)."""
    return float(struct.unpack("<f", struct.pack("<i", value))[0])


def bytewise_int32(wire: float) -> int:
    return int(struct.unpack("<i", struct.pack("<f", wire))[0])


@dataclass
class _Periodic:
    period_s: float
    fn: Callable[[], None]
    next_s: float = 0.0


@dataclass
class Client:
    """One pymavlink connection listening on ``udpin:127.0.0.1:<port>``."""

    port: int
    m: Any = None
    last: dict[str, Any] = field(default_factory=dict)
    boot_ms: int | None = None
    acks: list[Any] = field(default_factory=list)
    statustexts: list[str] = field(default_factory=list)
    periodic: dict[str, _Periodic] = field(default_factory=dict)
    hooks: list[Callable[[Any], None]] = field(default_factory=list)
    received: int = 0

    def __post_init__(self) -> None:
        self.m = mavutil.mavlink_connection(
            f"udpin:127.0.0.1:{self.port}", source_system=GCS_SYSID, source_component=GCS_COMPID
        )
        # the vehicle streams ~1000 msgs/s at 4-5x: a large buffer keeps a busy test from losing frames
        self.m.port.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 * 1024 * 1024)

    def close(self) -> None:
        self.m.close()

    # ------------------------------------------------------------------ receive
    def recv(self, timeout: float = 0.5) -> Any | None:
        """One message from the vehicle (sysid 1), book-kept; None after ``timeout`` s of nothing."""
        self._run_periodic()
        msg = self.m.recv_match(blocking=True, timeout=timeout)
        if msg is None:
            return None
        kind = msg.get_type()
        if kind == "BAD_DATA":
            return None
        self.received += 1
        self.last[kind] = msg
        tb = getattr(msg, "time_boot_ms", None)
        if tb is not None:
            self.boot_ms = int(tb)
        if kind == "COMMAND_ACK":
            self.acks.append(msg)
        elif kind == "STATUSTEXT":
            self.statustexts.append(msg.text)
        for h in self.hooks:
            h(msg)
        return msg

    def wait_for(
        self,
        types: str | Iterable[str] | None = None,
        pred: Callable[[Any], bool] | None = None,
        timeout: float = 5.0,
    ) -> Any | None:
        """The first message of ``types`` (all if None) satisfying ``pred``, or None at the wall deadline."""
        wanted = {types} if isinstance(types, str) else None if types is None else set(types)
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            msg = self.recv(timeout=min(0.5, max(0.01, deadline - time.monotonic())))
            if msg is None:
                continue
            if wanted is not None and msg.get_type() not in wanted:
                continue
            if pred is None or pred(msg):
                return msg
        return None

    def expect(
        self,
        types: str | Iterable[str] | None = None,
        pred: Callable[[Any], bool] | None = None,
        timeout: float = 5.0,
        what: str = "",
    ) -> Any:
        msg = self.wait_for(types, pred, timeout)
        assert msg is not None, f"no {what or types} within {timeout} s wall"
        return msg

    def collect(
        self, types: str | Iterable[str], duration: float, pred: Callable[[Any], bool] | None = None
    ) -> list[Any]:
        """Every message of ``types`` during ``duration`` s of wall time."""
        wanted = {types} if isinstance(types, str) else set(types)
        out = []
        deadline = time.monotonic() + duration
        while time.monotonic() < deadline:
            msg = self.recv(timeout=min(0.5, max(0.01, deadline - time.monotonic())))
            if msg is not None and msg.get_type() in wanted and (pred is None or pred(msg)):
                out.append(msg)
        return out

    def collect_stamped(self, types: str | Iterable[str], duration: float) -> list[tuple[Any, int]]:
        """Like ``collect``, each message paired with the vehicle time (ms) of the latest message carrying
        time_boot_ms before it (ATTITUDE comes at 50 Hz: ±20 ms), for messages without a timestamp."""
        if self.boot_ms is None:
            self.expect("ATTITUDE", timeout=5.0)
        wanted = {types} if isinstance(types, str) else set(types)
        out: list[tuple[Any, int]] = []
        deadline = time.monotonic() + duration
        while time.monotonic() < deadline:
            msg = self.recv(timeout=min(0.5, max(0.01, deadline - time.monotonic())))
            if msg is not None and msg.get_type() in wanted:
                out.append((msg, int(self.boot_ms or 0)))
        return out

    def pump(self, duration: float) -> None:
        """Keep reading (and running the periodic senders) for ``duration`` s of wall time."""
        deadline = time.monotonic() + duration
        while time.monotonic() < deadline:
            self.recv(timeout=min(0.5, max(0.01, deadline - time.monotonic())))

    def connect(self, timeout: float = 30.0) -> Any:
        """Wait for the vehicle's first HEARTBEAT (so ``m.last_address`` is known)."""
        return self.expect(
            "HEARTBEAT", lambda h: h.get_srcComponent() == VEH_COMPID, timeout, "first HEARTBEAT"
        )

    def vehicle_address(self) -> tuple[str, int]:
        """Where the vehicle sends from (pymavlink 2.4.50's udpin keeps its peers in ``clients``)."""
        addr = self.m.last_address or next(iter(self.m.clients), None)
        assert addr is not None, "no datagram from the vehicle yet"
        return addr

    def sim_s(self) -> float:
        """The latest vehicle time (time_boot_ms of any message) in s."""
        if self.boot_ms is None:
            self.expect("ATTITUDE", timeout=5.0)
        assert self.boot_ms is not None
        return self.boot_ms / 1000.0

    def wait_sim(self, dt_s: float, timeout: float = 30.0) -> None:
        """Read until the vehicle's clock has advanced ``dt_s`` s."""
        t_end = self.sim_s() + dt_s
        self.expect(
            pred=lambda m: getattr(m, "time_boot_ms", -1) >= t_end * 1000.0,
            timeout=timeout,
            what=f"vehicle time {t_end:.2f} s",
        )

    # ------------------------------------------------------------------ periodic senders
    def every(self, name: str, period_s: float, fn: Callable[[], None]) -> None:
        self.periodic[name] = _Periodic(period_s, fn, 0.0)

    def stop(self, name: str) -> None:
        self.periodic.pop(name, None)

    def _run_periodic(self) -> None:
        now = time.monotonic()
        for p in self.periodic.values():
            if now >= p.next_s:
                p.fn()
                p.next_s = now + p.period_s

    def send_gcs_heartbeat(self) -> None:
        self.m.mav.heartbeat_send(
            mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, mavlink.MAV_STATE_ACTIVE
        )

    # ------------------------------------------------------------------ commands
    def send_command(self, command: int, *params: float, confirmation: int = 0) -> None:
        p = list(params) + [0.0] * (7 - len(params))
        self.m.mav.command_long_send(VEH_SYSID, VEH_COMPID, command, confirmation, *p)

    def command(self, command: int, *params: float, timeout: float = 2.0) -> Any:
        """COMMAND_LONG to 1/1 (missing params are 0.0, as pymavlink/MAVProxy send); returns the ACK.

        Asserts the ACK's sender (1/1) and its target (our 255/190, or 0/0: docs/clients.md §3C-11).
        """
        self.send_command(command, *params)
        ack = self.wait_for("COMMAND_ACK", lambda a: a.command == command, timeout)
        assert ack is not None, f"no COMMAND_ACK for command {command} within {timeout} s"
        assert (ack.get_srcSystem(), ack.get_srcComponent()) == (VEH_SYSID, VEH_COMPID)
        assert (ack.target_system, ack.target_component) in ((GCS_SYSID, GCS_COMPID), (0, 0)), (
            f"ACK addressed to {ack.target_system}/{ack.target_component}"
        )
        return ack

    def accepted(self, command: int, *params: float, timeout: float = 2.0) -> Any:
        ack = self.command(command, *params, timeout=timeout)
        assert ack.result == mavlink.MAV_RESULT_ACCEPTED, (
            f"command {command} {params}: result {ack.result}; statustexts {self.statustexts[-3:]}"
        )
        return ack

    def heartbeat(self, timeout: float = 5.0) -> Any:
        return self.expect("HEARTBEAT", lambda h: h.get_srcComponent() == VEH_COMPID, timeout)

    def wait_mode(self, custom_mode: int, timeout: float = 10.0) -> Any:
        return self.expect(
            "HEARTBEAT",
            lambda h: h.custom_mode == custom_mode,
            timeout,
            f"HEARTBEAT with custom_mode {custom_mode:#x}",
        )

    def wait_armed(self, armed: bool, timeout: float = 5.0) -> Any:
        flag = mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        return self.expect(
            "HEARTBEAT", lambda h: bool(h.base_mode & flag) == armed, timeout, f"HEARTBEAT with armed={armed}"
        )

    def wait_landed(self, state: int, timeout: float = 20.0) -> Any:
        return self.expect(
            "EXTENDED_SYS_STATE", lambda e: e.landed_state == state, timeout, f"landed_state {state}"
        )

    def set_mode(self, main: int, sub: int = 0, base: float = 1.0) -> Any:
        return self.command(mavlink.MAV_CMD_DO_SET_MODE, base, float(main), float(sub))

    def arm(self) -> None:
        self.accepted(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
        self.wait_armed(True)

    def takeoff(self, param7: float = NAN, *, nan_params: bool = True) -> Any:
        """NAV_TAKEOFF: MAVSDK style (all NaN) by default, MAVProxy style (zeros) with nan_params=False."""
        fill = NAN if nan_params else 0.0
        return self.command(mavlink.MAV_CMD_NAV_TAKEOFF, *([fill] * 6), param7)

    def position(self, duration: float = 0.5) -> tuple[float, float, float]:
        """Mean LOCAL_POSITION_NED (x, y, z) over ``duration`` s of wall time (the noise is 1 cm)."""
        pts = self.collect("LOCAL_POSITION_NED", duration)
        assert pts, "no LOCAL_POSITION_NED"
        n = len(pts)
        return (sum(p.x for p in pts) / n, sum(p.y for p in pts) / n, sum(p.z for p in pts) / n)

    def fly_to_hover(self, timeout: float = 30.0) -> None:
        """From landed (armed or not): arm, MAVSDK-style takeoff, wait for AUTO.LOITER and IN_AIR."""
        if not (self.heartbeat().base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED):
            self.arm()
        ack = self.takeoff()
        assert ack.result == mavlink.MAV_RESULT_ACCEPTED, f"takeoff: {ack.result} {self.statustexts[-3:]}"
        self.wait_landed(IN_AIR, timeout)
        self.wait_mode(AUTO_LOITER, timeout)

    def land_and_disarm(self, timeout: float = 40.0) -> None:
        """NAV_LAND with NaN params, wait for ON_GROUND, then disarm (or wait for the auto-disarm)."""
        self.accepted(mavlink.MAV_CMD_NAV_LAND, *([NAN] * 7))
        self.wait_landed(ON_GROUND, timeout)
        ack = self.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0.0)
        assert ack.result == mavlink.MAV_RESULT_ACCEPTED
        self.wait_armed(False)

    # ------------------------------------------------------------------ parameters
    def param_set(self, name: str, value: float, ptype: int = mavlink.MAV_PARAM_TYPE_REAL32) -> None:
        self.m.mav.param_set_send(VEH_SYSID, VEH_COMPID, name.encode(), value, ptype)

    def param_value(self, name: str, timeout: float = 3.0) -> Any:
        return self.expect("PARAM_VALUE", lambda p: p.param_id == name, timeout, f"PARAM_VALUE {name}")

    def set_param(self, name: str, value: float, ptype: int = mavlink.MAV_PARAM_TYPE_REAL32) -> Any:
        """PARAM_SET and wait for the echo with that value."""
        self.param_set(name, value, ptype)
        return self.expect(
            "PARAM_VALUE",
            lambda p: p.param_id == name and same_f32(p.param_value, value),
            3.0,
            f"PARAM_VALUE {name}={value}",
        )

    def list_params(self, timeout: float = 10.0) -> dict[str, tuple[float, int]]:
        """PARAM_REQUEST_LIST: name -> (wire value, type) for indices 0..param_count-1."""
        self.m.mav.param_request_list_send(VEH_SYSID, VEH_COMPID)
        by_index: dict[int, Any] = {}
        count = None
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline and (count is None or len(by_index) < count):
            pv = self.wait_for("PARAM_VALUE", timeout=1.0)
            if pv is None:
                break
            count = pv.param_count
            by_index[pv.param_index] = pv
        assert count is not None and sorted(by_index) == list(range(count)), "incomplete parameter list"
        return {v.param_id: (v.param_value, v.param_type) for v in by_index.values()}

    def read_param(self, name: str) -> Any:
        self.m.mav.param_request_read_send(VEH_SYSID, VEH_COMPID, name.encode(), -1)
        return self.param_value(name)


# ---------------------------------------------------------------------- helpers for tests
def rate_hz(msgs: list[Any]) -> float:
    """Message rate in vehicle (simulation) time, from time_boot_ms or time_usec."""
    assert len(msgs) >= 2, f"need two messages to measure a rate, got {len(msgs)}"

    def t(m: Any) -> float:
        tb = getattr(m, "time_boot_ms", None)
        return tb / 1000.0 if tb is not None else m.time_usec / 1e6

    span = t(msgs[-1]) - t(msgs[0])
    assert span > 0, "messages carry no advancing vehicle time"
    return (len(msgs) - 1) / span


def gaps_s(stamped: list[tuple[Any, int]]) -> list[float]:
    """Vehicle-time gaps (s) between consecutive messages from ``Client.collect_stamped``."""
    return [(b - a) / 1000.0 for (_, a), (_, b) in zip(stamped, stamped[1:], strict=False)]


def start_vehicle(log_dir: Any, *extra: str, speed: str = "4") -> Any:
    """Like the ``vehicle_process`` fixture, for class-scoped fixtures (the caller must ``stop()`` it)."""
    import subprocess

    from tests.interop.conftest import BIN, VehicleProc, free_port

    port = free_port()
    log_path = log_dir / f"vehicle-{port}.log"
    with log_path.open("wb") as log:
        proc = subprocess.Popen(
            [str(BIN), "--out", f"udpout://127.0.0.1:{port}", "--speed", speed, "-v", *extra],
            stdout=log,
            stderr=subprocess.STDOUT,
        )
    return VehicleProc(proc, port, log_path)
