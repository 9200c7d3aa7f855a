"""Our MAVLink surface as someone on the same network sees it (docs/security.md "Other ways in"), in memory: MAVFTP
writes, PARAM_SET outside the table, and what an unsigned stranger gets from a vehicle with a key."""

from __future__ import annotations

import hashlib
import math
import struct

import pytest

from link.codec import Codec
from link.dialect import mav
from link.ftp import ERR_UNKNOWN_COMMAND, OP_NAK, FtpHeader, build_payload, parse_payload
from link.params import INT32, REAL32
from link.params.values import decode_value
from link.signing_session import SigningSession
from sim_vehicle.hil.simulator.bridge import BRIDGE_COMPID, Bridge, BridgeConfig
from sim_vehicle.vehicle.core import Vehicle, VehicleConfig
from tests.sim_vehicle.vehicle_harness import GroundLink

#: MAVFTP opcodes that would write: CreateFile, WriteFile, RemoveFile, CreateDirectory, RemoveDirectory,
#: OpenFileWO, TruncateFile, Rename (the MAVFTP spec's numbers)
WRITE_OPCODES = {"CreateFile": 6, "WriteFile": 7, "RemoveFile": 8, "CreateDirectory": 9, "RemoveDirectory": 10,
                 "OpenFileWO": 11, "TruncateFile": 12, "Rename": 13}


def ftp_request(opcode: int, target: tuple[int, int], data: bytes = b"/fs/microsd/etc/extras.txt\0") -> object:
    h = FtpHeader(seq=9, session=0, opcode=opcode, size=len(data), req_opcode=0, burst_complete=0, offset=0,
                  data=data)
    return mav.MAVLink_file_transfer_protocol_message(0, *target, build_payload(h))


@pytest.mark.parametrize("opcode", WRITE_OPCODES.values(), ids=WRITE_OPCODES.keys())
def test_mavftp_writes_are_refused_by_the_vehicle_and_the_bridge(opcode: int) -> None:
    """Writes stay refused now that the metadata files are served (read only, .xz only)."""
    link = GroundLink()
    link.step(1)
    replies = link.send(ftp_request(opcode, (1, 1)))
    assert [r.name for r in replies] == ["FILE_TRANSFER_PROTOCOL"]
    rep = parse_payload(replies[0].msg.payload)
    assert (rep.opcode, rep.req_opcode, rep.data) == (OP_NAK, opcode, bytes([ERR_UNKNOWN_COMMAND]))

    bridge = Bridge(BridgeConfig())
    gcs = Codec(sysid=255, compid=190)
    out = bridge.receive_gcs(gcs.encode(ftp_request(opcode, (1, BRIDGE_COMPID))), 0.0)
    (frame,) = [f for d in out.to_gcs for f in gcs.decode_datagram(d)]
    assert parse_payload(frame.msg.payload).opcode == OP_NAK and out.to_fc == []


def test_only_the_two_compressed_metadata_files_are_served() -> None:
    link = GroundLink()
    assert sorted(link.vehicle.ftp.files) == ["etc/extras/component_general.json.xz", "etc/extras/parameters.json.xz"]
    assert sum(len(b) for b in link.vehicle.ftp.files.values()) < 4096  # what a burst can draw, bounded
    assert sorted(Bridge(BridgeConfig()).gcs.ftp.files) == sorted(link.vehicle.ftp.files)


def _int_wire(v: int) -> float:
    return float(struct.unpack("<f", struct.pack("<i", v))[0])


# (name, wire value, type) -> what the ground station gets; the table is unchanged after each
PARAM_CASES = [
    ("unknown name", b"NO_SUCH_PARAM", 1.0, REAL32, ["PARAM_ERROR"], mav.MAV_PARAM_ERROR_DOES_NOT_EXIST),
    ("names are exact (case)", b"ctl_law", _int_wire(1), INT32, ["PARAM_ERROR"], mav.MAV_PARAM_ERROR_DOES_NOT_EXIST),
    ("names are exact (space)", b" CTL_LAW", _int_wire(1), INT32, ["PARAM_ERROR"],
     mav.MAV_PARAM_ERROR_DOES_NOT_EXIST),
    ("wrong type", b"CTL_LAW", 1.0, REAL32, ["PARAM_ERROR", "PARAM_VALUE"], mav.MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE),
    ("NaN", b"MIS_TAKEOFF_ALT", math.nan, REAL32, ["PARAM_ERROR", "PARAM_VALUE"],
     mav.MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE),
    ("inf", b"MIS_TAKEOFF_ALT", math.inf, REAL32, ["PARAM_ERROR", "PARAM_VALUE"],
     mav.MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE),
    ("above its range", b"MIS_TAKEOFF_ALT", 101.0, REAL32, ["PARAM_ERROR", "PARAM_VALUE"],
     mav.MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE),
    ("integer out of range", b"CTL_LAW", _int_wire(4), INT32, ["PARAM_ERROR", "PARAM_VALUE"],
     mav.MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE),
    ("a gain <= 0", b"STA_K1_Z", -1.0, REAL32, ["PARAM_ERROR", "PARAM_VALUE"], mav.MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE),
    ("ASTRL alpha outside (0, 1)", b"ASTRL_ALPHA", 1.0, REAL32, ["PARAM_ERROR", "PARAM_VALUE"],
     mav.MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE),
]


@pytest.mark.parametrize(("case", "name", "wire", "ptype", "answer", "error"), PARAM_CASES,
                         ids=[c[0] for c in PARAM_CASES])
def test_param_set_outside_the_table_changes_nothing(case: str, name: bytes, wire: float, ptype: int,
                                                     answer: list[str], error: int) -> None:
    link = GroundLink()
    link.step(1)
    before = {n: link.vehicle.params.get(n) for n in link.vehicle.params.names}
    law = link.vehicle.autopilot.law
    replies = link.send(mav.MAVLink_param_set_message(1, 1, name, wire, ptype))
    assert [r.name for r in replies] == answer
    assert replies[0].msg.error == error
    if len(answer) == 2:  # the unchanged value, in the parameter's own type
        value = replies[1].msg
        assert value.param_id == name.decode()
        assert decode_value(value.param_value, value.param_type) == before[name.decode()]
    assert {n: link.vehicle.params.get(n) for n in link.vehicle.params.names} == before
    assert link.vehicle.autopilot.law == law


def test_a_stranger_without_the_key_gets_nothing_back() -> None:
    """With a key, the vehicle answers no unsigned PING (whatever source it names), REQUEST_MESSAGE (COMPONENT_METADATA
    included), SET_MESSAGE_INTERVAL, PARAM_REQUEST_LIST, MISSION_REQUEST_LIST or MAVFTP open of its metadata: no
    reflection, no stream changes."""
    key = hashlib.sha256(b"surface").digest()
    v = Vehicle(VehicleConfig(), signing=SigningSession(key, clock=lambda: 1_800_000_000.0))
    v.tick(0.0)
    intervals = dict(v.telemetry.intervals_s)
    stranger = Codec(sysid=7, compid=42)  # claims any identity it likes: unsigned
    nan = math.nan
    probes = [mav.MAVLink_ping_message(1, 1, 0, 0),
              mav.MAVLink_command_long_message(1, 1, mav.MAV_CMD_REQUEST_MESSAGE, 0, 0, *[nan] * 6),
              mav.MAVLink_command_long_message(1, 1, mav.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
                                               mav.MAVLINK_MSG_ID_ATTITUDE, 1.0, *[nan] * 5),
              mav.MAVLink_param_request_list_message(1, 1),
              mav.MAVLink_mission_request_list_message(1, 1, 0),
              mav.MAVLink_command_long_message(1, 1, mav.MAV_CMD_REQUEST_MESSAGE, 0,
                                               mav.MAVLINK_MSG_ID_COMPONENT_METADATA, *[nan] * 6),
              ftp_request(4, (1, 1), b"etc/extras/parameters.json.xz\0")]  # the metadata a keyed vehicle serves
    for i, msg in enumerate(probes):
        assert v.receive(stranger.encode(msg), 0.01 * (i + 1)) == []
    assert v.telemetry.intervals_s == intervals
    assert v.signing.counts["unsigned"] == len(probes)
    assert (7, 42) not in v.peers.peers  # refused frames never reach the peer table either
    assert v.params.poll(1.0).messages == [] and v.missions.poll(1.0).messages == []
