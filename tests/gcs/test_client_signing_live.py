"""gcs.client signing against a real ``sim-vehicle --signing-key`` process on loopback.

* with the same key: commands are ACKed, every frame verifies, nothing is refused either way (our counters and the
  vehicle's own SIGN_* counters), the recording analyses as wholly signed and verified live;
* without a key: the link works (nothing is checked) but the vehicle refuses our commands, and both sides say so;
* with another key: nothing of the vehicle's is accepted: the connection times out and says why;
* a spoofed unsigned frame sent to our port is dropped, counted, and kept raw with its verdict, and its source
  address does not become a peer we send to.

Every wait is bounded; every process is stopped by the fixture.
"""

from __future__ import annotations

import asyncio
import hashlib
import socket
import time
from collections.abc import Awaitable, Callable
from pathlib import Path
from typing import TypeVar

import pytest

from gcs.analysis import analyse_file
from gcs.client import CommandTimeout, ConnectTimeout, Vehicle
from gcs.recorder import Recorder, read_topics
from gcs.sim_process import SimVehicle
from link.codec import Codec
from link.dialect import mav
from link.signing_store import SigningState, default_state_path
from tests.interop.conftest import VehicleProc, vehicle_process  # noqa: F401  (fixture)

T = TypeVar("T")
KEY = hashlib.sha256(b"live signing test").digest()


def _key_file(tmp_path: Path, key: bytes = KEY) -> Path:
    p = tmp_path / "key.hex"
    p.write_text(key.hex() + "\n")
    p.chmod(0o600)
    return p


async def _until(pred: Callable[[], bool], timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while not pred():
        if time.monotonic() > deadline:
            pytest.fail(f"timed out waiting for {what}")
        await asyncio.sleep(0.05)


def _bounded(aw: Awaitable[T], timeout_s: float = 15.0) -> Awaitable[T]:
    return asyncio.wait_for(aw, timeout_s)


@pytest.mark.timeout(90)
def test_same_key_commands_are_accepted_and_everything_verifies(vehicle_process, tmp_path: Path) -> None:  # noqa: F811
    vp: VehicleProc = vehicle_process("--signing-key", str(_key_file(tmp_path)))
    path = tmp_path / "signed.mcap"

    async def go() -> None:
        with Recorder(path) as rec:
            v = await Vehicle.connect(f"udpin://127.0.0.1:{vp.port}", timeout_s=30, recorder=rec, signing_key=KEY)
            try:
                await _bounded(v.command(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION))
                await _bounded(v.set_message_rate(mav.MAVLINK_MSG_ID_ATTITUDE, 25.0))
                await _until(lambda: v.signing.vehicle.get("ok", 0) > 0, 15, "the vehicle's SIGN_OK counter")
                await _until(lambda: v.signing.verified > 500, 15, "500 verified frames")
                sg = v.signing
                assert sg.active and sg.rejected_total == 0, sg
                assert sg.unsigned_in == 0 and sg.peer_link_ids == (0,)
                assert all(n == 0 for r, n in sg.vehicle.items() if r != "ok"), sg.vehicle
            finally:
                await v.close()

    asyncio.run(go())
    d = analyse_file(path).signing.to_dict()  # type: ignore[union-attr]
    assert d["rx"]["signed_fraction"] == 1.0 and d["tx"]["signed_fraction"] == 1.0
    assert d["verified_live"] and d["any_failed"] is False and d["live"]["verdicts"]["ok"] == d["rx"]["frames"]
    assert "Signing: refused" not in vp.log()


@pytest.mark.timeout(90)
def test_without_a_key_the_vehicle_refuses_our_commands_and_both_sides_say_so(vehicle_process,  # noqa: F811
                                                                               tmp_path: Path) -> None:
    vp: VehicleProc = vehicle_process("--signing-key", str(_key_file(tmp_path)))

    async def go() -> None:
        v = await Vehicle.connect(f"udpin://127.0.0.1:{vp.port}", timeout_s=30)
        try:
            with pytest.raises(CommandTimeout):  # the vehicle drops our unsigned COMMAND_LONG: no ACK
                await _bounded(v.command(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION))
            await _until(lambda: v.signing.vehicle.get("unsigned", 0) > 0, 15, "the vehicle's SIGN_UNSIG counter")
            sg = v.signing
            assert not sg.active and sg.signed_in > 100 and sg.unsigned_in == 0 and sg.rejected == {}
            await _until(lambda: any("Signing: refused" in s.text for s in v.state.statustext), 15,
                         "the vehicle's STATUSTEXT report")
        finally:
            await v.close()

    asyncio.run(go())


@pytest.mark.timeout(60)
def test_with_another_key_nothing_is_accepted_and_the_timeout_says_why(vehicle_process,  # noqa: F811
                                                                         tmp_path: Path) -> None:
    vp: VehicleProc = vehicle_process("--signing-key", str(_key_file(tmp_path)))

    async def go() -> None:
        other = hashlib.sha256(b"someone else").digest()
        with pytest.raises(ConnectTimeout, match=r"signing: dropped \d+ bad_signature"):
            await Vehicle.connect(f"udpin://127.0.0.1:{vp.port}", timeout_s=8, signing_key=other)

    asyncio.run(go())


@pytest.mark.timeout(90)
def test_a_spoofed_unsigned_frame_is_dropped_counted_and_kept_raw(vehicle_process, tmp_path: Path) -> None:  # noqa: F811
    vp: VehicleProc = vehicle_process("--signing-key", str(_key_file(tmp_path)))
    path = tmp_path / "spoofed.mcap"

    async def go() -> None:
        with Recorder(path) as rec:
            v = await Vehicle.connect(f"udpin://127.0.0.1:{vp.port}", timeout_s=30, recorder=rec, signing_key=KEY)
            try:
                spoof = Codec(sysid=v.sysid, compid=1).encode(
                    mav.MAVLink_statustext_message(mav.MAV_SEVERITY_CRITICAL, b"spoofed: land now"))
                with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
                    for _ in range(3):
                        s.sendto(spoof, ("127.0.0.1", vp.port))
                    spoofer = s.getsockname()
                    await _until(lambda: v.signing.rejected.get("unsigned", 0) >= 3, 10, "three refused frames")
                await asyncio.sleep(0.2)
                peers = v._transport.peers  # type: ignore[attr-defined]
                assert spoofer not in peers and len(peers) == 1  # no reflection to a forged source
                assert not any("spoofed" in t.text for t in v.state.statustext)
                assert v.signing.last_rejected is not None and v.signing.last_rejected.startswith("unsigned 1/1")
                assert v.link.signing.rejected["unsigned"] >= 3
            finally:
                await v.close()

    asyncio.run(go())
    topics = read_topics(path)
    assert not any("spoofed" in o["text"] for _, _, o in topics.get("/mavlink/STATUSTEXT", []))
    refused = [o for _, _, o in topics["/mavlink/raw"] if o.get("verdict") == "unsigned"]
    assert len(refused) == 3 and all(o["signed"] is False and o["msg_id"] == 253 for o in refused)


@pytest.mark.timeout(90)
def test_a_vehicle_gcs_starts_without_a_key_ignores_a_key_stored_by_an_earlier_session(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A key an earlier SETUP_SIGNING left in $XDG_STATE_HOME would make a plain ``sim-vehicle`` sign (and refuse
    our unsigned commands); the vehicle ``gcs`` starts (``gcs.sim_process.SimVehicle``) uses a fresh state instead.
    The control: the same vehicle started by hand with that environment does sign."""
    monkeypatch.setenv("XDG_STATE_HOME", str(tmp_path / "xdg"))
    SigningState(default_state_path(1), 1).save(KEY, 0, time.time())
    sim = SimVehicle(speed=4.0, log_path=tmp_path / "sim.log")
    sim.start()
    try:
        async def go() -> None:
            v = await Vehicle.connect(sim.url, timeout_s=30)
            try:
                await _bounded(v.command(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION))
                assert v.signing.signed_in == 0 and v.signing.unsigned_in > 0
            finally:
                await v.close()

        asyncio.run(go())
    finally:
        sim.stop()
    assert sim.private_dir is None and default_state_path(1).exists()  # its own state went with it; ours stayed


@pytest.mark.timeout(60)
def test_the_stored_key_control_signs(vehicle_process, tmp_path: Path,  # noqa: F811
                                     monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("XDG_STATE_HOME", str(tmp_path / "xdg"))
    SigningState(default_state_path(1), 1).save(KEY, 0, time.time())
    vp: VehicleProc = vehicle_process()

    async def go() -> None:
        v = await Vehicle.connect(f"udpin://127.0.0.1:{vp.port}", timeout_s=30, signing_key=KEY)
        try:
            await _until(lambda: v.signing.verified > 10, 10, "verified frames")
        finally:
            await v.close()

    asyncio.run(go())
