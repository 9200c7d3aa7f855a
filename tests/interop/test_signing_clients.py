"""Real clients against a signing ``sim-vehicle`` (issue 15, item 4): pymavlink, MAVProxy's ``signing`` module and
MAVSDK-Python, each a real process on 127.0.0.1.

- pymavlink with the vehicle's key arms, takes off and lands it; an unsigned frame, one signed with another key, a
  captured signed frame sent again byte for byte, a new stream whose timestamp is two minutes old and one two
  minutes ahead are each refused, and the vehicle's NAMED_VALUE_INT counters and STATUSTEXT reports count each
  under its own reason.
- MAVProxy: ``signing setup PASSPHRASE`` over loopback (a trusted link) makes an unsigned vehicle sign and refuse
  unsigned commands, and MAVProxy then flies it; ``signing key PASSPHRASE`` flies a vehicle started with
  ``--signing-passphrase``, which refused MAVProxy's unsigned requests until then.
- MAVSDK-Python (mavsdk_server 4.x) cannot sign: unsigned, its telemetry flows but ``arm()`` fails. Behind MAVProxy
  as a signing router (MAVProxy re-signs what it forwards, under its own 255/230, so MAVSDK is given that id) it
  flies the vehicle (README, "MAVLink signing").
"""

from __future__ import annotations

import asyncio
import hashlib
import re
import socket
import stat
import time
from pathlib import Path
from typing import Any

import pytest

from tests.interop.aio import first
from tests.interop.conftest import free_port
from tests.interop.mavclient import Client, mavlink
from tests.interop.mavproxy_driver import MavProxy
from tests.interop.signing_util import (
    Watch,
    arm_frame,
    is_signed,
    no_ack,
    packer,
    passphrase_key,
    send_and_ack,
    signing_timestamp,
)
from tests.interop.test_mavproxy import ARMED, DISARMED, GPI

PASSPHRASE = "hover-at-3m"  # one word: MAVProxy takes only the first word of `signing setup A B`
ARM = mavlink.MAV_CMD_COMPONENT_ARM_DISARM
REFUSED_MAVPROXY = re.compile(r"Signing: refused \d+ unsigned \(last 255/230 msg \d+\)")


def signed_heartbeat(c: Client, timeout: float = 5.0) -> Any:
    return c.expect("HEARTBEAT", lambda h: h.get_srcComponent() == 1 and is_signed(h), timeout,
                    "a signed HEARTBEAT")


# ---------------------------------------------------------------------------------------------- pymavlink
@pytest.mark.timeout(90)
def test_pymavlink_with_the_key_flies_and_every_bad_frame_is_refused_and_counted(vehicle_process: Any) -> None:
    vp = vehicle_process("--signing-passphrase", PASSPHRASE)
    key = passphrase_key(PASSPHRASE)
    c = Client(vp.port)
    watch = Watch(c)
    try:
        c.connect()
        hb = signed_heartbeat(c)
        assert not hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED

        # our own signed stream (link 0): arm (its bytes kept), then disarm
        c.m.setup_signing(key, sign_outgoing=True)
        captured = arm_frame(c.m.mav)
        ack = send_and_ack(c, captured, ARM)
        assert ack is not None and ack.result == mavlink.MAV_RESULT_ACCEPTED, ack
        c.wait_armed(True)
        ack = send_and_ack(c, arm_frame(c.m.mav, arm=False), ARM)
        assert ack is not None and ack.result == mavlink.MAV_RESULT_ACCEPTED, ack
        c.wait_armed(False)

        bad = {
            "unsigned": arm_frame(packer(None)),
            "wrong key": arm_frame(packer(passphrase_key("not the passphrase"))),
            "replayed": captured,  # the exact bytes of the arm accepted above
            "stale new stream": arm_frame(packer(key, link_id=9, timestamp=signing_timestamp(-120.0))),
            "future new stream": arm_frame(packer(key, link_id=10, timestamp=signing_timestamp(120.0))),
        }
        got = no_ack(c, bad.values(), ARM, wait_s=2.0)
        assert not got, f"an ARM was acknowledged: {got}"
        assert not c.heartbeat().base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED, "armed by a refused frame"
        want = {"SIGN_UNSIG": 1, "SIGN_BAD": 1, "SIGN_RPLAY": 1, "SIGN_STALE": 1, "SIGN_FUTUR": 1}
        counters = watch.wait_counters(want, timeout=5.0)
        assert {k: counters.get(k) for k in want} == want, counters
        assert counters["SIGN_OK"] >= 2, counters

        # and the key still flies it: arm, take off, land, disarm
        c.fly_to_hover(timeout=30.0)
        c.land_and_disarm(timeout=40.0)
        reported = watch.wait_reported(want, timeout=15.0)
        assert reported == want, (reported, watch.reports)
        assert any(t.endswith("(last 255/190 msg 76)") for t in watch.reports), watch.reports
    finally:
        c.close()
        vp.stop()
    assert "Signing: refused" in vp.log(), vp.log()[-2000:]


# ---------------------------------------------------------------------------------------------- MAVProxy
def fly(mp: MavProxy) -> None:
    """``arm throttle``, ``takeoff 3``, ``long NAV_LAND``, each checked in the state MAVProxy reads from the vehicle's
    signed (and by MAVProxy verified) HEARTBEAT and GLOBAL_POSITION_INT. Not on the one-off COMMAND_ACK or
    STATUSTEXT lines: on this shared 2-core machine MAVProxy's one Python thread, verifying every frame, sometimes
    reads too late and the kernel drops a burst of datagrams (seen: 737 of 11 959 in one run, an ACK among them)."""
    mp.send("arm throttle")
    mp.expect(ARMED, 10, "ARMED (vehicle HEARTBEAT)")
    mp.send("takeoff 3")
    mp.poll("status GLOBAL_POSITION_INT", GPI, lambda m: int(m[3]) > 2700, 30, "3 m up (GLOBAL_POSITION_INT)")
    mp.send("long NAV_LAND 0 0 0 nan nan nan nan")
    mp.expect(DISARMED, 40, "DISARMED after the landing (vehicle HEARTBEAT)")


@pytest.mark.timeout(90)
def test_mavproxy_signing_setup_makes_the_vehicle_sign_then_flies_it(vehicle_process: Any, tmp_path: Path) -> None:
    """Vehicle without a key; MAVProxy on one link, a pymavlink probe (no key) on a second link."""
    probe_port = free_port()
    state = tmp_path / "state" / "signing.json"
    vp = vehicle_process("--out", f"udpout://127.0.0.1:{probe_port}", "--signing-state", str(state))
    probe = Client(probe_port)
    mp = MavProxy(vp.port, tmp_path / "mavproxy")
    try:
        mp.expect(r"Detected vehicle 1:1 on link 0", 15, "heartbeat")
        mp.expect(r"Received (\d+) parameters$", 10, "parameter download (unsigned, before the key)")
        probe.connect()
        assert not is_signed(probe.heartbeat()), "the vehicle signs before any key"

        watch = Watch(probe)
        mp.command(f"signing setup {PASSPHRASE}", r"Setup signing key", 5, "signing setup")
        key_id = hashlib.sha256(passphrase_key(PASSPHRASE)).hexdigest()[:8]  # how the vehicle names a key
        probe.expect("STATUSTEXT", lambda m: m.text == f"Signing on, key {key_id}", 5, "Signing on STATUSTEXT")
        signed_heartbeat(probe)
        assert state.exists() and stat.S_IMODE(state.stat().st_mode) == 0o600, state

        # the probe's unsigned arm is refused (the vehicle stays disarmed), counted and reported
        got = no_ack(probe, [arm_frame(packer(None))], ARM, wait_s=1.5)
        assert not got, got
        watch.wait_counters({"SIGN_UNSIG": 1})
        assert watch.counters.get("SIGN_UNSIG") == 1, watch.counters
        assert watch.wait_reported({"SIGN_UNSIG": 1}, timeout=5.0)["SIGN_UNSIG"] == 1, watch.reports
        assert not probe.heartbeat().base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED

        # MAVProxy, now signing, flies it
        fly(mp)
    finally:
        mp.close()
        probe.close()
        vp.stop()


@pytest.mark.timeout(90)
def test_mavproxy_signing_key_flies_a_vehicle_started_with_a_passphrase(vehicle_process: Any,
                                                                        tmp_path: Path) -> None:
    vp = vehicle_process("--signing-passphrase", PASSPHRASE)
    mp = MavProxy(vp.port, tmp_path / "mavproxy")
    try:
        mp.expect(r"Detected vehicle 1:1 on link 0", 15, "heartbeat (signed frames are read without a key)")
        # MAVProxy's unsigned parameter and stream requests are refused (the vehicle reports and logs it)
        deadline = time.monotonic() + 10
        while not REFUSED_MAVPROXY.search(vp.log()):
            assert time.monotonic() < deadline, vp.log()[-2000:]
            mp.idle(0.2)
        assert not mp.seen(r"Received \d+ parameters"), mp.tail()
        mp.command(f"signing key {PASSPHRASE}", r"Setup signing key", 5, "signing key")
        mp.command("param fetch", r"Received (\d+) parameters$", 20, "parameters, signed")
        fly(mp)
    finally:
        mp.close()
        vp.stop()


# ---------------------------------------------------------------------------------------------- MAVSDK
async def _unsigned_mavsdk(port: int, grpc_port: int) -> dict[str, Any]:
    from mavsdk_grpc import System
    from mavsdk_grpc.action import ActionError

    seen: dict[str, Any] = {}
    drone = System(port=grpc_port)
    try:
        await asyncio.wait_for(drone.connect(system_address=f"udpin://127.0.0.1:{port}"), 20)
        await first(drone.core.connection_state(), lambda s: s.is_connected, 20)
        seen["position"] = await first(drone.telemetry.position(), lambda p: True, 10)
        seen["armable"] = await first(drone.telemetry.health(), lambda h: h.is_armable, 10)
        try:
            await asyncio.wait_for(drone.action.arm(), 20)
            seen["arm"] = "ok"
        except ActionError as exc:
            seen["arm"] = str(exc._result.result.name)
        seen["armed"] = await first(drone.telemetry.armed(), lambda a: True, 5)
        seen["attitude"] = await first(drone.telemetry.attitude_euler(), lambda a: True, 5)
    finally:
        drone._stop_mavsdk_server()
    return seen


@pytest.mark.timeout(60)
def test_unsigned_mavsdk_gets_telemetry_but_its_arm_is_refused(vehicle_process: Any) -> None:
    pytest.importorskip("mavsdk_grpc")
    vp = vehicle_process("--signing-passphrase", PASSPHRASE)
    try:
        seen = asyncio.run(_unsigned_mavsdk(vp.port, free_port(socket.SOCK_STREAM)))
    finally:
        vp.stop()
    assert seen["arm"] != "ok" and seen["armed"] is False, seen
    assert seen["arm"] == "TIMEOUT", seen  # refused frames get no answer at all (as PX4 does)
    assert abs(seen["position"].latitude_deg - 37.2939) < 1e-3, seen["position"]
    m = re.search(r"Signing: refused (\d+) unsigned \(last 245/190 msg \d+\)", vp.log())
    assert m, vp.log()[-2000:]


async def _mavsdk_through(port: int, grpc_port: int) -> dict[str, Any]:
    from mavsdk_grpc import System

    seen: dict[str, Any] = {}
    drone = System(port=grpc_port, sysid=255, compid=230)  # MAVProxy's own id, which it re-signs under
    try:
        await asyncio.wait_for(drone.connect(system_address=f"udpin://127.0.0.1:{port}"), 20)
        await first(drone.core.connection_state(), lambda s: s.is_connected, 20)
        await first(drone.telemetry.health(), lambda h: h.is_armable, 20)
        await asyncio.wait_for(drone.action.arm(), 15)
        seen["armed"] = await first(drone.telemetry.armed(), lambda a: a, 5)
        await asyncio.wait_for(drone.action.takeoff(), 15)
        seen["climbed"] = await first(drone.telemetry.position(), lambda p: p.relative_altitude_m > 2.0, 30)
        await asyncio.wait_for(drone.action.land(), 15)
        seen["disarmed"] = await first(drone.telemetry.armed(), lambda a: not a, 40)
    finally:
        drone._stop_mavsdk_server()
    return seen


@pytest.mark.timeout(90)
def test_mavsdk_flies_the_signed_vehicle_through_mavproxy_as_a_signing_router(vehicle_process: Any,
                                                                              tmp_path: Path) -> None:
    pytest.importorskip("mavsdk_grpc")
    vp = vehicle_process("--signing-passphrase", PASSPHRASE)
    api_port = free_port()
    mp = MavProxy(vp.port, tmp_path / "mavproxy", f"--out=udpout:127.0.0.1:{api_port}")
    try:
        mp.expect(r"Detected vehicle 1:1 on link 0", 15, "heartbeat")
        mp.command(f"signing key {PASSPHRASE}", r"Setup signing key", 5, "signing key")
        seen = asyncio.run(_mavsdk_through(api_port, free_port(socket.SOCK_STREAM)))
    finally:
        mp.close()
        vp.stop()
    assert seen["armed"] is True and seen["disarmed"] is False, seen
    assert seen["climbed"].relative_altitude_m > 2.0, seen
