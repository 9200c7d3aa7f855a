"""Bad input never crashes or destabilises the vehicle (docs/architecture.md "Bad input", docs/clients.md
§3C-12).

While the vehicle hovers, 10,000 fuzzed datagrams (seeded) go to the vehicle's source address: random
bytes, valid frames with flipped bits, truncated frames, well-formed COMMAND_LONG / COMMAND_INT /
SET_POSITION_TARGET_LOCAL_NED / MISSION_ITEM_INT / PARAM_SET with NaN and ±inf fields, and frames with
unknown message ids. Then the vehicle must be alive, in the same place (LOCAL_POSITION_NED within
0.1 m), in the same mode, and still answer commands.

The datagrams are written raw (not through pymavlink's encoder) with ``sendto`` on the client's own
socket. A *separate* socket would not do: the vehicle's ``udpout`` socket is connected to our port, so
the kernel drops datagrams from any other port before the vehicle sees them (the fuzz would prove
nothing). That the fuzz reached the vehicle is checked from the COMMAND_ACKs and PARAM_ERRORs it caused.
"""

from __future__ import annotations

import math
import random
import struct
import time
from collections.abc import Callable, Iterator
from typing import Any

import pytest

from tests.interop.mavclient import (
    AUTO_LOITER,
    GCS_COMPID,
    GCS_SYSID,
    IN_AIR,
    NAN,
    VEH_COMPID,
    VEH_SYSID,
    Client,
    mavlink,
    same_f32,
)

pytestmark = pytest.mark.timeout(90)

N_DATAGRAMS = 10_000
SEED = 20240522
NONFINITE = (math.nan, math.inf, -math.inf)
# Commands whose all-NaN/±inf form must be refused or be harmless in hover. NAV_LAND (21) and RTL (20)
# are left out: NaN legitimately means "land / return from here" (docs/architecture.md); DO_REPOSITION (192)
# goes
# only as COMMAND_LONG, where all-NaN means "stay" (its COMMAND_INT x/y are integers; see the report).
FUZZ_COMMANDS = (
    12345,
    0,
    1,
    16,
    22,
    176,
    178,
    179,
    183,
    192,
    300,
    400,
    511,
    512,
    520,
    31010,
    31011,
    42424,
    65535,
)
PARAM_NAMES = (
    b"MIS_TAKEOFF_ALT",
    b"CTL_LAW",
    b"SYS_AUTOSTART",
    b"COM_OF_LOSS_T",
    b"MPC_XY_CRUISE",
    b"SIM_WIND_SPD",
    b"SIM_WIND_DIR",
    b"ASTRL_ALPHA",
    b"STA_K1_Z",
    b"NO_SUCH_PARAM",
    b"",
)


def same_wire(a: tuple[float, int], b: tuple[float, int]) -> bool:
    return a[1] == b[1] and same_f32(a[0], b[0])


class Fuzzer:
    """Builds the fuzz datagrams from one seeded generator."""

    def __init__(self, seed: int) -> None:
        self.rng = random.Random(seed)
        self.mav = mavlink.MAVLink(None, srcSystem=GCS_SYSID, srcComponent=GCS_COMPID)
        self.mav.robust_parsing = True
        self.seq = 0

    def pack(self, msg: Any) -> bytes:
        self.mav.seq = self.seq
        self.seq = (self.seq + 1) % 256
        return bytes(msg.pack(self.mav))

    def nf(self) -> float:
        return self.rng.choice(NONFINITE)

    def any_float(self) -> float:
        r = self.rng.random()
        return self.nf() if r < 0.6 else self.rng.uniform(-1e6, 1e6) if r < 0.8 else 0.0

    def benign(self) -> bytes:
        """A valid frame the vehicle may act on harmlessly (the base for bit flips and truncation)."""
        r = self.rng
        choice = r.randrange(5)
        if choice == 0:
            msg = mavlink.MAVLink_heartbeat_message(
                mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3
            )
        elif choice == 1:
            msg = mavlink.MAVLink_param_request_read_message(VEH_SYSID, VEH_COMPID, b"MIS_TAKEOFF_ALT", -1)
        elif choice == 2:
            msg = mavlink.MAVLink_command_long_message(VEH_SYSID, VEH_COMPID, 12345, 0, *([NAN] * 7))
        elif choice == 3:
            msg = mavlink.MAVLink_command_long_message(VEH_SYSID, VEH_COMPID, 512, 0, 242, 0, 0, 0, 0, 0, 0)
        else:
            msg = mavlink.MAVLink_mission_request_list_message(VEH_SYSID, VEH_COMPID, r.randrange(3))
        return self.pack(msg)

    def command_long(self) -> bytes:
        cmd = self.rng.choice(FUZZ_COMMANDS)
        return self.pack(
            mavlink.MAVLink_command_long_message(
                self.target_sys(),
                self.target_comp(),
                cmd,
                self.rng.randrange(256),
                *(self.nf() for _ in range(7)),
            )
        )

    def command_int(self) -> bytes:
        cmd = self.rng.choice(tuple(c for c in FUZZ_COMMANDS if c != 192))
        r = self.rng
        return self.pack(
            mavlink.MAVLink_command_int_message(
                self.target_sys(),
                self.target_comp(),
                r.randrange(20),
                cmd,
                r.randrange(2),
                r.randrange(2),
                *(self.nf() for _ in range(4)),
                r.randrange(-(2**31), 2**31),
                r.randrange(-(2**31), 2**31),
                self.nf(),
            )
        )

    def set_position_target(self) -> bytes:
        r = self.rng
        return self.pack(
            mavlink.MAVLink_set_position_target_local_ned_message(
                r.randrange(2**32),
                self.target_sys(),
                self.target_comp(),
                r.choice((1, 7, 8, 9, 0, 21)),
                r.randrange(2**16),
                *(self.nf() for _ in range(6)),
                *(self.any_float() for _ in range(5)),
            )
        )

    def mission_item_int(self) -> bytes:
        r = self.rng
        return self.pack(
            mavlink.MAVLink_mission_item_int_message(
                self.target_sys(),
                self.target_comp(),
                r.randrange(2**16),
                r.randrange(20),
                r.choice((16, 21, 22, 178)),
                r.randrange(3),
                r.randrange(2),
                *(self.nf() for _ in range(4)),
                r.randrange(-(2**31), 2**31),
                r.randrange(-(2**31), 2**31),
                self.nf(),
                r.randrange(3),
            )
        )

    def param_set(self) -> bytes:
        r = self.rng
        return self.pack(
            mavlink.MAVLink_param_set_message(
                self.target_sys(),
                self.target_comp(),
                r.choice(PARAM_NAMES),
                self.nf(),
                r.choice((9, 6, 1, 2, 5, 8, 10, 0)),
            )
        )

    def unknown_id(self) -> bytes:
        """A MAVLink 2 frame with a message id the dialect does not know (CRC therefore arbitrary)."""
        r = self.rng
        while True:
            msgid = r.randrange(300, 2**24)
            if msgid not in mavlink.mavlink_map:
                break
        payload = bytes(r.randrange(256) for _ in range(r.randrange(0, 64)))
        head = struct.pack("<BBBBBBB", 0xFD, len(payload), 0, 0, r.randrange(256), GCS_SYSID, GCS_COMPID)
        return head + struct.pack("<I", msgid)[:3] + payload + struct.pack("<H", r.randrange(2**16))

    def random_bytes(self) -> bytes:
        r = self.rng
        data = bytearray(r.randrange(256) for _ in range(r.randrange(1, 300)))
        if r.random() < 0.5:
            data[0] = r.choice((0xFD, 0xFE))  # looks like a frame start
        return bytes(data)

    def flipped(self) -> bytes:
        data = bytearray(self.benign())
        for _ in range(self.rng.randrange(1, 5)):
            i = self.rng.randrange(len(data))
            data[i] ^= 1 << self.rng.randrange(8)
        return bytes(data)

    def truncated(self) -> bytes:
        data = self.benign() if self.rng.random() < 0.5 else self.command_long()
        return data[: self.rng.randrange(1, len(data))]

    def target_sys(self) -> int:
        return self.rng.choice((VEH_SYSID, VEH_SYSID, 0))

    def target_comp(self) -> int:
        return self.rng.choice((VEH_COMPID, VEH_COMPID, 0))

    def datagram(self) -> tuple[str, bytes]:
        kinds: tuple[tuple[str, Callable[[], bytes]], ...] = (
            ("random", self.random_bytes),
            ("flipped", self.flipped),
            ("truncated", self.truncated),
            ("command_long", self.command_long),
            ("command_int", self.command_int),
            ("set_position_target", self.set_position_target),
            ("mission_item_int", self.mission_item_int),
            ("param_set", self.param_set),
            ("unknown_id", self.unknown_id),
        )
        name, make = self.rng.choice(kinds)
        data = make()
        if name not in ("random", "flipped", "truncated", "unknown_id") and self.rng.random() < 0.1:
            data += self.random_bytes()  # a valid frame followed by junk in the same datagram
        return name, data


@pytest.fixture(scope="module")
def hovering(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[Client, Any]]:
    from tests.interop.mavclient import start_vehicle

    vp = start_vehicle(tmp_path_factory.mktemp("robust"), speed="4")
    c = Client(vp.port)
    try:
        c.connect()
        c.fly_to_hover()
        c.wait_sim(2.0)  # settle
        yield c, vp
    finally:
        c.close()
        vp.stop()


def test_fuzzed_datagrams_in_hover(hovering: tuple[Client, Any]) -> None:
    c, vp = hovering
    params0 = c.list_params()
    p0 = c.position(0.3)
    mode0 = c.heartbeat().custom_mode
    assert mode0 == AUTO_LOITER
    fz = Fuzzer(SEED)
    addr = c.vehicle_address()
    sock = c.m.port  # see the module docstring: the only socket the vehicle can hear
    counts: dict[str, int] = {}
    positions: list[tuple[float, float, float]] = []
    replies = {"COMMAND_ACK": 0, "PARAM_ERROR": 0}

    def hook(m: Any) -> None:
        kind = m.get_type()
        if kind == "LOCAL_POSITION_NED":
            positions.append((m.x, m.y, m.z))
        elif kind in replies:
            replies[kind] += 1

    c.hooks.append(hook)
    t0 = time.monotonic()
    try:
        sent = 0
        while sent < N_DATAGRAMS:
            for _ in range(100):
                name, data = fz.datagram()
                counts[name] = counts.get(name, 0) + 1
                sock.sendto(data, addr)
                sent += 1
            c.pump(0.015)  # keep our own receive buffer drained, and let the vehicle breathe
        fuzz_wall = time.monotonic() - t0
        print(f"fuzz: {sent} datagrams in {fuzz_wall:.2f} s wall: {counts}")
        c.pump(0.5)  # 2 s of vehicle time after the last datagram
    finally:
        c.hooks.remove(hook)

    print(f"replies: {replies}, {len(positions)} LOCAL_POSITION_NED samples")
    assert vp.proc.poll() is None, f"vehicle died:\n{vp.log()[-3000:]}"
    assert replies["COMMAND_ACK"] > 100 and replies["PARAM_ERROR"] > 50, (
        f"the fuzz did not reach the vehicle? replies {replies} to {counts}"
    )
    assert positions, "no LOCAL_POSITION_NED during the fuzz"
    worst = max(math.dist(p0, p) for p in positions)
    assert worst < 0.1, f"hover left by {worst:.3f} m during the fuzz ({fuzz_wall:.1f} s wall)"
    p1 = c.position(0.3)
    assert math.dist(p0, p1) < 0.1, f"hover moved from {p0} to {p1}"
    hb = c.heartbeat()
    assert hb.custom_mode == mode0 and hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    assert c.expect("EXTENDED_SYS_STATE").landed_state == IN_AIR
    ack = c.command(mavlink.MAV_CMD_REQUEST_MESSAGE, 242)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    c.expect("HOME_POSITION", timeout=1.0)
    assert c.read_param("MIS_TAKEOFF_ALT").param_value == pytest.approx(2.5)
    wc = c.expect("WIND_COV")
    assert math.hypot(wc.wind_x, wc.wind_y) == 0.0, "the fuzz started a gust"
    assert "Traceback" not in vp.log(), f"the vehicle logged an exception:\n{vp.log()[-3000:]}"
    # every PARAM_SET of the fuzz carried NaN or ±inf: none may have changed anything
    params1 = c.list_params()
    assert params1.keys() == params0.keys()
    changed = {n: (params0[n], params1[n]) for n in params0 if not same_wire(params0[n], params1[n])}
    assert not changed, f"NaN/±inf PARAM_SETs changed parameters (old, new wire value/type): {changed}"


def test_non_finite_command_params_are_refused_in_hover(hovering: tuple[Client, Any]) -> None:
    """docs/architecture.md: ±inf is rejected wherever it appears; an out-of-range command changes nothing."""
    c, vp = hovering
    p0 = c.position(0.3)
    inf = math.inf
    for cmd, params in (
        (mavlink.MAV_CMD_NAV_TAKEOFF, (NAN,) * 6 + (inf,)),
        (mavlink.MAV_CMD_DO_REPOSITION, (-1, 1, 0, NAN, inf, NAN, NAN)),
        (mavlink.MAV_CMD_DO_REPOSITION, (-1, 1, 0, NAN, NAN, NAN, -inf)),
        (mavlink.MAV_CMD_DO_SET_MODE, (inf, 4, 6)),
        (mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (-inf, 21196)),
        (mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, (32, inf)),
        (mavlink.MAV_CMD_USER_1, (3, inf, 225, 0, 0)),
    ):
        ack = c.command(cmd, *params)
        assert ack.result in (
            mavlink.MAV_RESULT_DENIED,
            mavlink.MAV_RESULT_FAILED,
            mavlink.MAV_RESULT_UNSUPPORTED,
        ), f"{cmd} {params}: result {ack.result}"
    c.wait_sim(1.0)
    assert c.heartbeat().custom_mode == AUTO_LOITER
    assert math.dist(p0, c.position(0.3)) < 0.1
    # NAV_LAND: NaN means "here" (checked in test_pymavlink_protocol); +inf latitude is no position
    ack = c.command(mavlink.MAV_CMD_NAV_LAND, 0, 0, 0, NAN, inf, NAN, NAN)
    assert ack.result == mavlink.MAV_RESULT_DENIED, f"NAV_LAND with +inf latitude: result {ack.result}"
    assert c.heartbeat().custom_mode == AUTO_LOITER
    assert vp.proc.poll() is None
