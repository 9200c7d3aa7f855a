"""MAVLink 2 signing on the HIL bridge's ground-station side and on our HIL autopilot's routed traffic, in memory:
what is signed, what a refused frame may not do (gust, PARAM_SET, FTP, forwarding to the board), SETUP_SIGNING
never forwarded, the session kept across the bridge's new codecs, the controller link unsigned."""

from __future__ import annotations

import argparse
import hashlib
import math
import os
from pathlib import Path

import numpy as np
import pytest

from link.codec import Codec, Frame
from link.dialect import mav
from link.ftp import OP_OPEN_FILE_RO, FtpHeader, build_payload
from link.params import REAL32
from link.signing_session import SigningSession
from link.signing_store import SigningState
from link.signing_store import default_state_path as vehicle_state_path
from sim_vehicle.cli import build_parser, main
from sim_vehicle.hil.fc.cli import build
from sim_vehicle.hil.simulator.bridge import BRIDGE_COMPID, Bridge, BridgeConfig
from sim_vehicle.hil.simulator.cli import default_state_path
from sim_vehicle.signing import keeper_from_args
from tests.cli_main import call_main
from tests.sim_vehicle.test_hil_bridge import FC

KEY = hashlib.sha256(b"bridge test key").digest()
OTHER = hashlib.sha256(b"not the key").digest()
CLOCK = [1_800_000_000.0]  # Unix s, moved by the tests (signing timestamps come from it)


def clock() -> float:
    return CLOCK[0]


def session(key: bytes | None = KEY) -> SigningSession:
    return SigningSession(key, clock=clock)


def gcs(key: bytes | None = KEY, sysid: int = 255) -> Codec:
    """A ground station's codec, signing with ``key`` (None: unsigned) and checking what it receives."""
    return Codec(sysid=sysid, compid=190, signing=session(key) if key is not None else None)


def signed(raw: bytes) -> bool:
    return raw[0] == 0xFD and bool(raw[2] & 1)


def decode(codec: Codec, frames: list[bytes]) -> list[Frame]:
    return [f for d in frames for f in codec.decode_datagram(d)]


def gust(sysid: int = 1) -> mav.MAVLink_command_long_message:
    return mav.MAVLink_command_long_message(sysid, BRIDGE_COMPID, mav.MAV_CMD_USER_1, 0, 4.0, 4.0, 225.0, 0,
                                            math.nan, 0, 0)


def param_set(value: float) -> mav.MAVLink_param_set_message:
    return mav.MAVLink_param_set_message(1, BRIDGE_COMPID, b"SIM_WIND_SPD", value, REAL32)


def setup_signing(key: bytes, target: tuple[int, int] = (1, BRIDGE_COMPID)) -> mav.MAVLink_setup_signing_message:
    return mav.MAVLink_setup_signing_message(*target, list(key), 0)


def test_the_bridge_signs_what_it_sends_to_ground_stations_but_not_on_the_controller_link() -> None:
    b = Bridge(BridgeConfig(), signing=session())
    fc = FC(b)
    to_gcs = b.poll(0.0).to_gcs
    assert to_gcs and all(signed(f) for f in to_gcs)
    assert [f.name for f in decode(gcs(KEY), to_gcs)][:1] == ["HEARTBEAT"]
    wrong = gcs(OTHER)
    assert decode(wrong, to_gcs) == [] and wrong.stats.rejected == len(to_gcs)  # another key cannot read it as ours
    out = b.step(0.0)
    assert out.to_fc and not any(signed(f) for f in out.to_fc)  # PX4's simulator link is never signed
    fc.reply()  # an unsigned HIL_ACTUATOR_CONTROLS is taken
    assert b.ready and b.stats.replies == 1


def test_refused_frames_blow_no_gust_set_no_parameter_and_get_no_ftp_answer() -> None:
    b = Bridge(BridgeConfig(), signing=session())
    fc = FC(b)
    ftp = mav.MAVLink_file_transfer_protocol_message(0, 1, BRIDGE_COMPID, build_payload(
        FtpHeader(seq=1, session=0, opcode=OP_OPEN_FILE_RO, size=0, req_opcode=0, burst_complete=0, offset=0,
                  data=b"")))
    for key, reason in ((None, "unsigned"), (OTHER, "bad_signature")):
        station = gcs(key)
        for msg in (gust(), param_set(7.0), ftp):
            assert b.receive_gcs(station.encode(msg), 1.0, link="udp").to_gcs == []
        assert b.signing.counts[reason] == 3
    assert b.params.get("SIM_WIND_SPD") == 0.0
    fc.fly(30, (0.0,) * 4, mode=1)
    assert not np.any(b.plant.wind_m_s)  # no gust began

    good = gcs(KEY)
    frame = good.encode(param_set(3.0))
    echo = decode(good, b.receive_gcs(frame, 1.0, link="udp").to_gcs)
    assert [f.name for f in echo] == ["PARAM_VALUE"] and echo[0].msg.param_value == 3.0
    assert b.receive_gcs(frame, 1.1, link="udp").to_gcs == []  # the same signed frame again: a replay
    assert b.signing.counts["replay"] == 1
    ack = decode(good, b.receive_gcs(good.encode(gust()), 1.2, link="udp").to_gcs)
    assert ack[0].name == "COMMAND_ACK" and ack[0].msg.result == mav.MAV_RESULT_ACCEPTED


def test_the_signing_session_survives_the_bridges_new_codecs() -> None:
    b = Bridge(BridgeConfig(), signing=session())
    fc = FC(b, sysid=7)
    good = gcs(KEY)
    old = good.encode(param_set(2.0))
    assert b.receive_gcs(old, 0.0, link="udp").to_gcs  # accepted: the stream (udp, 255, 190) has a timestamp
    fc.send(mav.MAVLink_heartbeat_message(mav.MAV_TYPE_QUADROTOR, mav.MAV_AUTOPILOT_PX4, 0, 0, 0, 3))
    b.fc_connected("mem again")  # a new controller connection: a new controller-side decoder
    hb = decode(good, b.poll(5.0).to_gcs)
    assert (hb[0].name, hb[0].src_system, hb[0].src_component) == ("HEARTBEAT", 7, BRIDGE_COMPID)
    assert signed(hb[0].raw)
    assert b.receive_gcs(old, 5.0, link="udp").to_gcs == [] and b.signing.counts["replay"] == 1  # streams kept
    assert b.signing.key_id == session().key_id


def test_serial_routing_forwards_only_accepted_frames_and_never_setup_signing() -> None:
    b = Bridge(BridgeConfig(route=True), signing=session())
    FC(b)
    arm = mav.MAVLink_command_long_message(1, 1, mav.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
    assert b.receive_gcs(gcs(None).encode(arm), 0.0, link="udp").to_fc == []
    assert b.receive_gcs(gcs(OTHER).encode(arm), 0.0, link="udp").to_fc == []
    frame = gcs(KEY).encode(arm)
    assert b.receive_gcs(frame, 0.0, link="udp").to_fc == [frame]  # forwarded as signed, for the board to check
    for station in (gcs(KEY), gcs(None)):
        for trusted in (True, False):
            setup = station.encode(setup_signing(OTHER, target=(1, 1)))
            assert b.receive_gcs(setup, 0.0, link="udp", trusted=trusted).to_fc == []
    # kept from the board: the two signed ones and the unsigned one over the trusted link (the fourth, unsigned and
    # untrusted, the policy refused before); none addressed to the bridge, so its key stayed
    assert b.gcs.setup_refused == 3 and b.signing.key_id == session().key_id
    unsigned_bridge = Bridge(BridgeConfig(route=True))  # no key: everything else is routed, SETUP_SIGNING is not
    FC(unsigned_bridge)
    assert unsigned_bridge.receive_gcs(gcs(None).encode(arm), 0.0).to_fc
    assert unsigned_bridge.receive_gcs(gcs(None).encode(setup_signing(KEY, (1, 1))), 0.0, trusted=True).to_fc == []
    assert not unsigned_bridge.signing.active


def test_setup_signing_to_the_bridge_sets_its_key_over_a_trusted_link_only() -> None:
    b = Bridge(BridgeConfig())
    FC(b)
    station = gcs(None)
    assert b.receive_gcs(station.encode(setup_signing(KEY)), 0.0, trusted=False).to_gcs
    assert not b.signing.active and all(not signed(f) for f in b.poll(0.0).to_gcs)
    texts = [f.msg.text for f in decode(gcs(None), b.receive_gcs(station.encode(setup_signing(KEY)), 0.1,
                                                                 trusted=True).to_gcs)]
    assert b.signing.active and texts == [f"HIL bridge: Signing on, key {session().key_id}"]
    assert all(signed(f) for f in b.poll(2.0).to_gcs)
    assert b.receive_gcs(station.encode(gust()), 2.0).to_gcs == []  # unsigned from now on: refused


def test_rejections_are_reported_by_statustext_and_counters() -> None:
    b = Bridge(BridgeConfig(), signing=session())
    FC(b)
    b.poll(0.0)
    b.receive_gcs(gcs(None).encode(gust()), 0.5)
    got = decode(gcs(KEY), b.poll(11.0).to_gcs)
    texts = [f.msg.text for f in got if f.name == "STATUSTEXT"]
    assert texts == ["Signing: refused 1 unsigned (last 255/190 msg 76)"]
    counters = {f.msg.name: f.msg.value for f in got if f.name == "NAMED_VALUE_INT"}
    assert counters["SIGN_UNSIG"] == 1 and counters["SIGN_OK"] == 0


def _client(route: bool, key: bytes | None):  # noqa: ANN202 - a HilClient
    args = argparse.Namespace(home=None, airframe="mambo", state="auto", law="astrl", preset="default", seed=0,
                              sim="serial:///dev/null:57600" if route else "tcpout://127.0.0.1:4560")
    return build(args, signing=session(key) if key is not None else SigningSession(clock=clock))


def test_the_autopilot_checks_routed_frames_and_never_trusts_a_routed_setup_signing() -> None:
    c = _client(route=True, key=KEY)
    station = gcs(KEY)
    ping = mav.MAVLink_command_long_message(1, 1, mav.MAV_CMD_REQUEST_MESSAGE, 0, 0, *[math.nan] * 6)
    for key in (None, OTHER):
        assert not [f for f in decode(station, c.receive_sim(gcs(key).encode(ping), 0.0).to_sim)
                    if f.name == "COMMAND_ACK"]
    assert c.vehicle.signing.counts["unsigned"] == 1 and c.vehicle.signing.counts["bad_signature"] == 1
    acks = [f for f in decode(station, c.receive_sim(station.encode(ping), 0.0).to_sim) if f.name == "COMMAND_ACK"]
    assert len(acks) == 1 and signed(acks[0].raw)
    assert c._tx.signing is None  # its HIL_ACTUATOR_CONTROLS to the simulator are not signed

    unsigned_ap = _client(route=True, key=None)
    v = unsigned_ap.vehicle
    v.receive(gcs(None).encode(mav.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3)), 0.0, trusted=True)
    unsigned_ap.receive_sim(gcs(None).encode(setup_signing(KEY, (1, 1))), 0.1)  # routed: from the network side
    assert not v.signing.active
    v.receive(gcs(None).encode(setup_signing(KEY, (1, 1))), 0.2, trusted=True)  # its own trusted link: taken
    assert v.signing.active


@pytest.mark.parametrize("command", ["hil", "autopilot"])
def test_bad_key_files_give_one_line_and_exit_2(command: str, tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    loose = tmp_path / "loose.key"
    loose.write_bytes(KEY)
    loose.chmod(0o644)
    short = tmp_path / "short.key"
    short.write_bytes(KEY[:31])
    short.chmod(0o600)
    for path, needle in ((tmp_path / "missing.key", "no such file"), (loose, "too open"), (short, "")):
        code, out, err = call_main(main, [command, "--signing-key", str(path)], capsys)
        lines = err.strip().splitlines()
        assert code == 2 and len(lines) == 1 and lines[0].startswith(f"sim-vehicle {command}: error: "), err
        assert needle in lines[0] and str(path) in lines[0]
        assert out == ""


def test_the_bridge_keeps_its_own_state_file_and_clears_it(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = default_state_path()
    assert path.name == "signing-sysid1-compid25.json" and path != vehicle_state_path(1)
    assert str(path).startswith(os.environ["XDG_STATE_HOME"])  # tests/conftest.py: never the real one
    SigningState(path, 1).save(KEY, 5)
    args = build_parser().parse_args(["hil"])
    keeper = keeper_from_args(args, 1, state_path=default_state_path())
    assert keeper.session.key_id == session().key_id and keeper.session.timestamp == 5
    assert not vehicle_state_path(1).exists()
    code, out, _ = call_main(main, ["hil", "--signing-clear"], capsys)
    assert code == 0 and out.strip() == f"removed {path}" and not path.exists()
