"""Mission microservice: MissionClient (GCS 255/190) against MissionServer (vehicle 1/1), in memory.

Endpoint "a" is the GCS, "b" the vehicle. Time only moves when a test passes a larger ``now_s``.
"""

from __future__ import annotations

import math
import struct
from dataclasses import fields

import pytest
from hypothesis import given
from hypothesis import strategies as st

from link.codec import Codec, Frame
from link.dialect import mav
from link.errors import LocalProtocolError
from link.mission import (
    MissionClearDone,
    MissionCleared,
    MissionClient,
    MissionDownloadDone,
    MissionItem,
    MissionServer,
    MissionSetCurrent,
    MissionTimeouts,
    MissionUploadDone,
    MissionUploaded,
    MissionUploadFailed,
)
from tests.link.helpers import ConnectionPair, Endpoint

NAN = math.nan
ACCEPTED, CANCELLED, INVALID_SEQ = (mav.MAV_MISSION_ACCEPTED, mav.MAV_MISSION_OPERATION_CANCELLED,
                                    mav.MAV_MISSION_INVALID_SEQUENCE)


# --- helpers -------------------------------------------------------------------------------------
def wp(seq: int, lat_e7: int, lon_e7: int, alt_m: float, mission_type: int = 0) -> MissionItem:
    """A waypoint as MAVSDK uploads it: NAV_WAYPOINT, frame 6, acceptance 3 m, yaw NaN."""
    return MissionItem(seq=seq, frame=6, command=16, current=int(seq == 0), autocontinue=1, param1=0.0,
                       param2=3.0, param3=0.0, param4=NAN, x=lat_e7, y=lon_e7, z=alt_m,
                       mission_type=mission_type)


def speed(seq: int, speed_m_s: float) -> MissionItem:
    """MAVSDK's DO_CHANGE_SPEED: frame 2 (MAV_FRAME_MISSION), x = y = 0, z NaN."""
    return MissionItem(seq=seq, frame=2, command=178, current=0, autocontinue=1, param1=1.0,
                       param2=speed_m_s, param3=-1.0, param4=0.0, x=0, y=0, z=NAN)


def mavsdk_mission() -> list[MissionItem]:
    """Three waypoints with a speed each: six MAVLink items."""
    return [wp(0, 372939000, 1269754000, 10.0), speed(1, 5.0), wp(2, 372941234, 1269757654, 12.5),
            speed(3, 7.5), wp(4, 372936543, 1269751111, 15.0), speed(5, 2.0)]


def fence() -> list[MissionItem]:
    """A 4-vertex inclusion polygon (FENCE_POLYGON_VERTEX_INCLUSION 5001, frame 5), param4 NaN."""
    corners = [(372930000, 1269740000), (372950000, 1269740000), (372950000, 1269770000),
               (372930000, 1269770000)]
    return [MissionItem(seq=i, frame=5, command=5001, current=0, autocontinue=0, param1=4.0, param2=0.0,
                        param3=0.0, param4=NAN, x=x, y=y, z=0.0, mission_type=1)
            for i, (x, y) in enumerate(corners)]


def rally() -> list[MissionItem]:
    """Two rally points (NAV_RALLY_POINT 5100), params NaN, extreme int32 positions kept exactly."""
    return [MissionItem(seq=0, frame=6, command=5100, current=0, autocontinue=0, param1=NAN, param2=NAN,
                        param3=NAN, param4=NAN, x=372945678, y=1269761234, z=30.0, mission_type=2),
            MissionItem(seq=1, frame=6, command=5100, current=0, autocontinue=0, param1=0.0, param2=0.0,
                        param3=0.0, param4=0.0, x=-(2**31), y=2**31 - 1, z=-0.5, mission_type=2)]


def same(a: float | int, b: float | int) -> bool:
    return (isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b)) or a == b


def assert_items_equal(got: tuple[MissionItem, ...] | list[MissionItem], want: list[MissionItem]) -> None:
    """Field by field, exactly; NaN equals NaN."""
    assert len(got) == len(want)
    for g, w in zip(got, want, strict=True):
        for f in fields(MissionItem):
            a, b = getattr(g, f.name), getattr(w, f.name)
            assert same(a, b), f"item {w.seq}.{f.name}: {a!r} != {b!r}"
            assert type(a) is type(b), f"item {w.seq}.{f.name}: {type(a)} != {type(b)}"


def via_float32_deg(deg_e7: int) -> int:
    """degE7 after a trip through legacy MISSION_ITEM's float32 degrees."""
    return round(struct.unpack("<f", struct.pack("<f", deg_e7 / 1e7))[0] * 1e7)


def make_pair(timeouts: MissionTimeouts | None = None, **server_kw: float) -> tuple[
        ConnectionPair, MissionClient, MissionServer]:
    client = MissionClient(sysid=255, compid=190, target_system=1, target_component=1, timeouts=timeouts)
    server = MissionServer(sysid=1, compid=1, **server_kw)  # type: ignore[arg-type]
    pair = ConnectionPair(Endpoint(Codec(sysid=255, compid=190), [client]),
                          Endpoint(Codec(sysid=1, compid=1), [server]))
    return pair, client, server


def sent_by(ep: Endpoint, name: str) -> list[dict]:
    """What the other side sent, as received here, by message name."""
    return [f.msg.to_dict() for f in ep.received if f.name == name]


def d(name: str, **values: int) -> dict:
    return {"mavpackettype": name, **values}


class Wire:
    """Frames as the other side would decode them: encode with one codec, decode with another."""

    def __init__(self, sysid: int = 255, compid: int = 190) -> None:
        self.gcs, self.vehicle = Codec(sysid=sysid, compid=compid), Codec(sysid=1, compid=1)
        self.into_vehicle, self.into_gcs = Codec(sysid=1, compid=1), Codec(sysid=sysid, compid=compid)

    def to_vehicle(self, msg) -> Frame:
        (frame,) = self.into_vehicle.decode(self.gcs.encode(msg))
        return frame

    def to_gcs(self, msg) -> Frame:
        (frame,) = self.into_gcs.decode(self.vehicle.encode(msg))
        return frame


def upload(pair: ConnectionPair, client: MissionClient, items: list[MissionItem], now_s: float,
           mission_type: int = 0) -> None:
    pair.send("a", client.upload(items, now_s, mission_type))
    pair.pump(now_s)


# --- round trips ---------------------------------------------------------------------------------
@pytest.mark.parametrize(("mission_type", "items"), [(0, mavsdk_mission()), (1, fence()), (2, rally())])
def test_upload_then_download_round_trip_is_exact(mission_type: int, items: list[MissionItem]) -> None:
    pair, client, server = make_pair()
    gcs, vehicle = pair.sides["a"], pair.sides["b"]
    upload(pair, client, items, 0.0, mission_type)

    assert gcs.events == [MissionUploadDone(mission_type, ACCEPTED)]
    (uploaded,) = vehicle.events
    assert isinstance(uploaded, MissionUploaded) and uploaded.mission_type == mission_type
    assert_items_equal(uploaded.items, items)
    assert_items_equal(server.items(mission_type), items)
    assert [server.items(t) for t in (0, 1, 2) if t != mission_type] == [(), ()]
    # the vehicle asked with MISSION_REQUEST_INT only, in order, addressed to the GCS
    assert [f.name for f in gcs.received] == ["MISSION_REQUEST_INT"] * len(items) + ["MISSION_ACK"]
    assert sent_by(gcs, "MISSION_REQUEST_INT") == [
        d("MISSION_REQUEST_INT", target_system=255, target_component=190, seq=i, mission_type=mission_type)
        for i in range(len(items))]
    assert sent_by(gcs, "MISSION_ACK") == [
        d("MISSION_ACK", target_system=255, target_component=190, type=ACCEPTED, mission_type=mission_type)]

    pair.send("a", client.download(1.0, mission_type))
    pair.pump(1.0)
    done = gcs.events[-1]
    assert isinstance(done, MissionDownloadDone) and (done.mission_type, done.result) == (mission_type, 0)
    assert_items_equal(done.items, items)
    assert vehicle.received[-1].msg.to_dict() == d("MISSION_ACK", target_system=1, target_component=1,
                                                   type=ACCEPTED, mission_type=mission_type)
    assert not client.busy


def test_mavsdk_six_items_on_the_wire() -> None:
    pair, client, server = make_pair()
    upload(pair, client, mavsdk_mission(), 0.0)
    got = [f.msg for f in pair.sides["b"].received if f.name == "MISSION_ITEM_INT"]
    assert [(m.seq, m.command, m.frame, m.current, m.x, m.y) for m in got] == [
        (0, 16, 6, 1, 372939000, 1269754000), (1, 178, 2, 0, 0, 0), (2, 16, 6, 0, 372941234, 1269757654),
        (3, 178, 2, 0, 0, 0), (4, 16, 6, 0, 372936543, 1269751111), (5, 178, 2, 0, 0, 0)]
    assert [m.param2 for m in got] == [3.0, 5.0, 3.0, 7.5, 3.0, 2.0]
    assert [m.z for m in got[0::2]] == [10.0, 12.5, 15.0] and all(math.isnan(m.z) for m in got[1::2])
    assert all(math.isnan(m.param4) for m in got[0::2])
    assert all((m.target_system, m.target_component) == (1, 1) for m in got)
    assert [i.command for i in server.items()] == [16, 178, 16, 178, 16, 178]


# --- loss, duplicates, reordering, retries -------------------------------------------------------
def test_lost_item_is_re_requested_after_item_timeout() -> None:
    pair, client, server = make_pair()
    gcs = pair.sides["a"]
    dropped: list[int] = []

    def drop_first_item_2(to_side: str, msg) -> bool:
        if to_side == "b" and msg.get_type() == "MISSION_ITEM_INT" and msg.seq == 2 and not dropped:
            dropped.append(msg.seq)
            return True
        return False

    pair.drop = drop_first_item_2
    upload(pair, client, mavsdk_mission(), 0.0)
    assert dropped == [2] and gcs.events == [] and client.busy and server.items() == ()
    pair.poll(0.2)  # before item_timeout_s: nothing moves
    assert len(gcs.received) == 3
    pair.poll(0.3)
    assert gcs.events == [MissionUploadDone(0, ACCEPTED)]
    assert [m["seq"] for m in sent_by(gcs, "MISSION_REQUEST_INT")] == [0, 1, 2, 2, 3, 4, 5]
    assert_items_equal(server.items(), mavsdk_mission())


def test_server_ignores_duplicates_and_re_requests_after_out_of_order_item() -> None:
    wire, server = Wire(), MissionServer(sysid=1, compid=1)
    items = mavsdk_mission()[:3]

    def feed(msg, now_s: float = 0.0):
        out = server.handle(wire.to_vehicle(msg), now_s)
        return [m.to_dict() for m in out.messages], out.events

    def req(seq: int) -> dict:
        return d("MISSION_REQUEST_INT", target_system=255, target_component=190, seq=seq, mission_type=0)

    ack = d("MISSION_ACK", target_system=255, target_component=190, type=ACCEPTED, mission_type=0)
    assert feed(mav.MAVLink_mission_count_message(1, 1, 3, 0)) == ([req(0)], [])
    assert feed(items[0].to_message(1, 1)) == ([req(1)], [])
    assert feed(items[0].to_message(1, 1)) == ([], [])  # duplicate
    assert feed(items[2].to_message(1, 1)) == ([req(1)], [])  # out of order
    assert feed(items[1].to_message(1, 1)) == ([req(2)], [])
    msgs, events = feed(items[2].to_message(1, 1))
    assert msgs == [ack] and len(events) == 1 and events[0].mission_type == 0
    assert_items_equal(events[0].items, items)
    assert feed(items[2].to_message(1, 1)) == ([ack], [])  # the uploader lost the ACK: send it again
    assert feed(items[1].to_message(1, 1)) == ([], [])  # any other late item: silence
    assert server.poll(5.0).messages == []


def test_client_download_ignores_duplicates_and_re_requests_after_out_of_order_item() -> None:
    wire = Wire()
    client = MissionClient(sysid=255, compid=190, target_system=1, target_component=1)
    items = mavsdk_mission()[:3]

    def feed(msg):
        out = client.handle(wire.to_gcs(msg), 0.0)
        return [m.to_dict() for m in out.messages], out.events

    def req(seq: int) -> dict:
        return d("MISSION_REQUEST_INT", target_system=1, target_component=1, seq=seq, mission_type=0)

    assert [m.to_dict() for m in client.download(0.0).messages] == [
        d("MISSION_REQUEST_LIST", target_system=1, target_component=1, mission_type=0)]
    assert feed(mav.MAVLink_mission_count_message(255, 190, 3, 0)) == ([req(0)], [])
    assert feed(items[0].to_message(255, 190)) == ([req(1)], [])
    assert feed(items[0].to_message(255, 190)) == ([], [])
    assert feed(items[2].to_message(255, 190)) == ([req(1)], [])
    assert feed(items[1].to_message(255, 190)) == ([req(2)], [])
    msgs, events = feed(items[2].to_message(255, 190))
    assert msgs == [d("MISSION_ACK", target_system=1, target_component=1, type=ACCEPTED, mission_type=0)]
    assert len(events) == 1 and (events[0].mission_type, events[0].result) == (0, ACCEPTED)
    assert_items_equal(events[0].items, items)
    assert not client.busy


def test_download_ends_on_an_error_ack() -> None:
    wire = Wire()
    client = MissionClient(sysid=255, compid=190, target_system=1, target_component=1)
    client.download(0.0)
    client.handle(wire.to_gcs(mav.MAVLink_mission_count_message(255, 190, 2, 0)), 0.0)
    out = client.handle(wire.to_gcs(mav.MAVLink_mission_ack_message(255, 190, INVALID_SEQ, 0)), 0.1)
    assert out.events == [MissionDownloadDone(0, (), INVALID_SEQ)] and out.messages == []
    assert not client.busy


def test_lost_final_ack_is_sent_again_for_the_repeated_last_item() -> None:
    pair, client, server = make_pair()
    gcs, vehicle = pair.sides["a"], pair.sides["b"]
    lost: list[str] = []

    def drop_first_ack(to_side: str, msg) -> bool:
        if to_side == "a" and msg.get_type() == "MISSION_ACK" and not lost:
            lost.append("ack")
            return True
        return False

    pair.drop = drop_first_ack
    upload(pair, client, mavsdk_mission(), 0.0)
    assert gcs.events == [] and len(vehicle.events) == 1
    pair.poll(0.3)
    assert gcs.events == [MissionUploadDone(0, ACCEPTED)] and len(vehicle.events) == 1
    assert [m["seq"] for m in sent_by(vehicle, "MISSION_ITEM_INT")] == [0, 1, 2, 3, 4, 5, 5]


def test_uploader_cancel_ends_the_server_transaction() -> None:
    wire, server = Wire(), MissionServer(sysid=1, compid=1)
    server.handle(wire.to_vehicle(mav.MAVLink_mission_count_message(1, 1, 3, 0)), 0.0)
    out = server.handle(wire.to_vehicle(mav.MAVLink_mission_ack_message(1, 1, CANCELLED, 0)), 0.1)
    assert out.messages == [] and out.events == [MissionUploadFailed(0, "uploader sent MISSION_ACK 15")]
    assert server.poll(1.0).messages == [] and server.items() == ()


# --- clear, count 0, set current -----------------------------------------------------------------
def test_clear_one_type_then_all() -> None:
    pair, client, server = make_pair()
    gcs, vehicle = pair.sides["a"], pair.sides["b"]
    upload(pair, client, mavsdk_mission(), 0.0)
    upload(pair, client, fence(), 1.0, 1)
    pair.send("a", client.clear(2.0))
    pair.pump(2.0)
    assert gcs.events[-1] == MissionClearDone(0, ACCEPTED) and vehicle.events[-1] == MissionCleared(0)
    assert server.items(0) == () and len(server.items(1)) == 4
    pair.send("a", client.download(3.0))
    pair.pump(3.0)
    assert gcs.events[-1] == MissionDownloadDone(0, (), ACCEPTED)

    pair.send("a", client.clear(4.0, mav.MAV_MISSION_TYPE_ALL))
    pair.pump(4.0)
    assert gcs.events[-1] == MissionClearDone(255, ACCEPTED)
    assert vehicle.events[-3:] == [MissionCleared(0), MissionCleared(1), MissionCleared(2)]
    assert [server.items(t) for t in (0, 1, 2)] == [(), (), ()]


def test_count_zero_clears_and_is_accepted_at_once() -> None:
    pair, client, server = make_pair()
    gcs, vehicle = pair.sides["a"], pair.sides["b"]
    upload(pair, client, mavsdk_mission(), 0.0)
    n_received = len(gcs.received)
    upload(pair, client, [], 1.0)
    assert sent_by(vehicle, "MISSION_COUNT") == [
        d("MISSION_COUNT", target_system=1, target_component=1, count=6, mission_type=0),
        d("MISSION_COUNT", target_system=1, target_component=1, count=0, mission_type=0)]
    assert [f.name for f in gcs.received[n_received:]] == ["MISSION_ACK"]
    assert gcs.events[-1] == MissionUploadDone(0, ACCEPTED)
    assert vehicle.events[-1] == MissionUploaded(0, ()) and server.items() == ()


def test_set_current() -> None:
    wire, server = Wire(), MissionServer(sysid=1, compid=1)
    server.handle(wire.to_vehicle(mav.MAVLink_mission_count_message(1, 1, 3, 0)), 0.0)
    for item in mavsdk_mission()[:3]:
        server.handle(wire.to_vehicle(item.to_message(1, 1)), 0.0)
    assert len(server.items()) == 3
    out = server.handle(wire.to_vehicle(mav.MAVLink_mission_set_current_message(1, 1, 2)), 0.1)
    assert out.events == [MissionSetCurrent(2)] and out.messages == []
    out = server.handle(wire.to_vehicle(mav.MAVLink_mission_set_current_message(1, 1, 3)), 0.2)
    assert out.events == [] and out.messages == []


# --- addressing, legacy messages, error answers --------------------------------------------------
def test_messages_not_addressed_to_us_are_ignored() -> None:
    wire, server = Wire(), MissionServer(sysid=1, compid=1)
    for target in ((2, 1), (1, 2)):
        out = server.handle(wire.to_vehicle(mav.MAVLink_mission_count_message(*target, 3, 0)), 0.0)
        assert (out.messages, out.events) == ([], [])
        out = server.handle(wire.to_vehicle(mav.MAVLink_mission_clear_all_message(*target, 0)), 0.0)
        assert (out.messages, out.events) == ([], [])
    assert server.poll(1.0).messages == []
    out = server.handle(wire.to_vehicle(mav.MAVLink_mission_count_message(0, 0, 3, 0)), 2.0)  # broadcast
    assert [m.to_dict() for m in out.messages] == [
        d("MISSION_REQUEST_INT", target_system=255, target_component=190, seq=0, mission_type=0)]

    client = MissionClient(sysid=255, compid=190, target_system=1, target_component=1)
    client.upload(mavsdk_mission(), 0.0)
    (from_system_7,) = Codec(sysid=255, compid=190).decode(Codec(sysid=7, compid=1).encode(
        mav.MAVLink_mission_request_int_message(255, 190, 0, 0)))  # another vehicle asking for items
    assert client.handle(from_system_7, 0.0).messages == []
    (from_component_2,) = Codec(sysid=255, compid=190).decode(Codec(sysid=1, compid=2).encode(
        mav.MAVLink_mission_request_int_message(255, 190, 0, 0)))  # another component of the vehicle
    assert client.handle(from_component_2, 0.0).messages == []
    for target in ((254, 190), (255, 191)):
        frame = wire.to_gcs(mav.MAVLink_mission_request_int_message(*target, 0, 0))
        assert client.handle(frame, 0.0).messages == []
    frame = wire.to_gcs(mav.MAVLink_mission_request_int_message(255, 190, 0, 0))
    assert [m.get_type() for m in client.handle(frame, 0.0).messages] == ["MISSION_ITEM_INT"]


def test_server_requests_with_request_int_addressed_to_the_uploader() -> None:
    other, server = Wire(sysid=200, compid=5), MissionServer(sysid=1, compid=1)
    out = server.handle(other.to_vehicle(mav.MAVLink_mission_count_message(1, 1, 2, 2)), 0.0)
    assert [m.to_dict() for m in out.messages] == [
        d("MISSION_REQUEST_INT", target_system=200, target_component=5, seq=0, mission_type=2)]
    # the same GCS's next wire frame decodes with the right header
    frame = Wire(sysid=200, compid=5).to_gcs(out.messages[0])
    assert (frame.src_system, frame.src_component, frame.name) == (1, 1, "MISSION_REQUEST_INT")
    # a repeated MISSION_COUNT, here from another GCS, restarts the upload and re-targets the replies
    wire = Wire()
    items = rally()
    server.handle(other.to_vehicle(items[0].to_message(1, 1)), 0.1)
    out = server.handle(wire.to_vehicle(mav.MAVLink_mission_count_message(1, 1, 2, 2)), 0.2)
    assert [m.to_dict() for m in out.messages] == [
        d("MISSION_REQUEST_INT", target_system=255, target_component=190, seq=0, mission_type=2)]
    assert server.handle(other.to_vehicle(items[1].to_message(1, 1)), 0.3).messages == []  # not the uploader
    server.handle(wire.to_vehicle(items[0].to_message(1, 1)), 0.3)
    out = server.handle(wire.to_vehicle(items[1].to_message(1, 1)), 0.4)
    assert [m.to_dict() for m in out.messages] == [
        d("MISSION_ACK", target_system=255, target_component=190, type=ACCEPTED, mission_type=2)]
    assert_items_equal(server.items(2), items)


def test_item_seq_out_of_range_is_an_invalid_sequence() -> None:
    wire, server = Wire(), MissionServer(sysid=1, compid=1)
    server.handle(wire.to_vehicle(mav.MAVLink_mission_count_message(1, 1, 2, 0)), 0.0)
    out = server.handle(wire.to_vehicle(mavsdk_mission()[4].to_message(1, 1)), 0.1)
    assert [m.to_dict() for m in out.messages] == [
        d("MISSION_ACK", target_system=255, target_component=190, type=INVALID_SEQ, mission_type=0)]
    assert out.events == [MissionUploadFailed(0, "item seq 4 out of range 0..1")] and server.items() == ()


def test_legacy_request_list_and_request_download() -> None:
    pair, client, server = make_pair()
    upload(pair, client, mavsdk_mission(), 0.0)
    wire = Wire()
    out = server.handle(wire.to_vehicle(mav.MAVLink_mission_request_list_message(1, 1, 0)), 1.0)
    assert [m.to_dict() for m in out.messages] == [
        d("MISSION_COUNT", target_system=255, target_component=190, count=6, mission_type=0)]
    got = []
    for seq in range(6):
        request = wire.to_vehicle(mav.MAVLink_mission_request_message(1, 1, seq, 0))
        (msg,) = server.handle(request, 1.0).messages
        got.append(wire.to_gcs(msg).msg)
    assert [m.get_type() for m in got] == ["MISSION_ITEM"] * 6
    assert [(m.target_system, m.target_component, m.seq, m.command, m.frame) for m in got] == [
        (255, 190, i, c, f) for i, (c, f) in enumerate([(16, 6), (178, 2)] * 3)]
    assert got[0].x == pytest.approx(37.2939, abs=1e-5) and got[0].y == pytest.approx(126.9754, abs=1e-5)
    assert (got[1].x, got[1].y, got[1].param2) == (0.0, 0.0, 5.0) and math.isnan(got[1].z)
    back = MissionItem.from_message(got[2])  # float32 degrees: exact only to the float32 grid
    assert (back.x, back.y, back.z) == (via_float32_deg(372941234), via_float32_deg(1269757654), 12.5)
    assert (back.x, back.y) == (372941246, 1269757690)
    (msg,) = server.handle(wire.to_vehicle(mav.MAVLink_mission_request_message(1, 1, 6, 0)), 1.0).messages
    assert msg.to_dict() == d("MISSION_ACK", target_system=255, target_component=190, type=INVALID_SEQ,
                              mission_type=0)
    out = server.handle(wire.to_vehicle(mav.MAVLink_mission_ack_message(1, 1, ACCEPTED, 0)), 1.0)
    assert (out.messages, out.events) == ([], [])  # a final ACK from the downloader is fine


def test_legacy_request_and_item_upload() -> None:
    """A client asked with MISSION_REQUEST answers MISSION_ITEM; the server accepts MISSION_ITEM."""
    wire = Wire()
    client = MissionClient(sysid=255, compid=190, target_system=1, target_component=1)
    client.upload(mavsdk_mission()[:2], 0.0)
    (legacy,) = client.handle(wire.to_gcs(mav.MAVLink_mission_request_message(255, 190, 0, 0)), 0.0).messages
    assert legacy.get_type() == "MISSION_ITEM" and legacy.x == pytest.approx(37.2939, abs=1e-9)

    server = MissionServer(sysid=1, compid=1)
    server.handle(wire.to_vehicle(mav.MAVLink_mission_count_message(1, 1, 2, 0)), 0.0)
    server.handle(wire.to_vehicle(legacy), 0.0)
    (item1,) = client.handle(wire.to_gcs(mav.MAVLink_mission_request_message(255, 190, 1, 0)), 0.0).messages
    out = server.handle(wire.to_vehicle(item1), 0.0)
    assert [m.get_type() for m in out.messages] == ["MISSION_ACK"] and out.messages[0].type == ACCEPTED
    stored = server.items()
    assert (stored[0].x, stored[0].y) == (via_float32_deg(372939000), via_float32_deg(1269754000))
    assert (stored[1].x, stored[1].y, stored[1].param2) == (0, 0, 5.0) and math.isnan(stored[1].z)


def test_unsupported_mission_type_is_refused() -> None:
    wire, server = Wire(), MissionServer(sysid=1, compid=1)
    for msg in (mav.MAVLink_mission_count_message(1, 1, 2, 7),
                mav.MAVLink_mission_request_list_message(1, 1, 7),
                mav.MAVLink_mission_request_int_message(1, 1, 0, 7),
                mav.MAVLink_mission_clear_all_message(1, 1, 7)):
        assert [m.to_dict() for m in server.handle(wire.to_vehicle(msg), 0.0).messages] == [
            d("MISSION_ACK", target_system=255, target_component=190, type=mav.MAV_MISSION_UNSUPPORTED,
              mission_type=7)]


# --- MissionItem and API misuse ------------------------------------------------------------------
def test_from_legacy_mission_item_scales_by_frame() -> None:
    def xy(frame: int, x: float, y: float) -> tuple[int, int]:
        item = MissionItem.from_message(
            mav.MAVLink_mission_item_message(1, 1, 0, frame, 16, 0, 1, 0, 0, 0, 0, x, y, 5.0, 0))
        assert (item.frame, item.z) == (frame, 5.0)
        return item.x, item.y

    assert xy(6, 37.2939, 126.9754) == (372939000, 1269754000)  # global: degE7
    assert xy(1, 12.5, -3.25) == (125000, -32500)  # local: m * 1e4
    assert xy(2, 7.0, NAN) == (7, 0)  # MAV_FRAME_MISSION: raw params 5/6, unused NaN -> 0
    assert xy(0, 1e30, -1e30) == (2**31 - 1, -(2**31))  # clamped to int32
    with pytest.raises(LocalProtocolError):
        MissionItem.from_message(mav.MAVLink_mission_count_message(1, 1, 2, 0))


def test_client_refuses_a_second_operation_and_bad_items() -> None:
    client = MissionClient(sysid=255, compid=190, target_system=1, target_component=1)
    with pytest.raises(LocalProtocolError, match="expected seq 1"):
        client.upload([wp(0, 1, 2, 3.0), wp(2, 1, 2, 3.0)], 0.0)
    with pytest.raises(LocalProtocolError, match="mission_type 1"):
        client.upload(mavsdk_mission(), 0.0, mission_type=1)
    assert not client.busy
    client.download(0.0)
    with pytest.raises(LocalProtocolError, match="busy"):
        client.clear(0.0)
    assert client.busy


int32 = st.integers(-(2**31), 2**31 - 1)
f32 = st.floats(width=32, allow_nan=True, allow_infinity=True)


@given(seq=st.integers(0, 65535), frame=st.integers(0, 21), command=st.integers(0, 65535),
       current=st.integers(0, 1), autocontinue=st.integers(0, 1), params=st.tuples(f32, f32, f32, f32),
       x=int32, y=int32, z=f32, mission_type=st.sampled_from([0, 1, 2]))
def test_mission_item_int_round_trips_through_the_codec(seq, frame, command, current, autocontinue, params,
                                                        x, y, z, mission_type) -> None:
    item = MissionItem(seq, frame, command, current, autocontinue, *params, x, y, z, mission_type)
    (decoded,) = Codec(sysid=1, compid=1).decode(Codec(sysid=255, compid=190).encode(item.to_message(1, 1)))
    assert_items_equal([MissionItem.from_message(decoded.msg)], [item])
