"""Parameter server and client joined in memory: list, read, set, errors, loss, bytewise integers."""

from __future__ import annotations

import math
import struct

import pytest
from hypothesis import example, given
from hypothesis import strategies as st

from link.codec import Codec
from link.dialect import mav
from link.params import (
    ERR_TYPE_MISMATCH,
    INT32,
    REAL32,
    ParamChanged,
    ParamClient,
    ParamError,
    ParamListDone,
    ParamRejected,
    ParamServer,
    ParamSetDone,
    ParamSpec,
    ParamTimeout,
    ParamValue,
    decode_value,
    encode_value,
)
from link.service import Output
from tests.link.helpers import ConnectionPair, Endpoint

SPECS = (
    ParamSpec("MIS_TAKEOFF_ALT", 2.5, REAL32, 0.0, 100.0, "takeoff altitude, m"),
    ParamSpec("CTL_LAW", 2, INT32, 0, 3, "0 csmc, 1 tsta, 2 astrl, 3 pid"),
    ParamSpec("SYS_AUTOSTART", 4001, INT32),
)
WIRE_4001 = struct.unpack("<f", struct.pack("<i", 4001))[0]


def make_pair(**client_kw: float) -> tuple[ConnectionPair, ParamServer, ParamClient]:
    server = ParamServer(SPECS, sysid=1, compid=1)
    client = ParamClient(sysid=255, compid=190, target_system=1, target_component=1, **client_kw)
    pair = ConnectionPair(Endpoint(Codec(sysid=1, compid=1), [server]),
                          Endpoint(Codec(sysid=255, compid=190), [client]))
    return pair, server, client


def of(events: list[object], cls: type) -> list:
    return [e for e in events if isinstance(e, cls)]


def sent(pair: ConnectionPair, side: str, name: str) -> list:
    """Messages of type ``name`` that side ``side`` received."""
    return [f.msg for f in pair.sides[side].received if f.name == name]


# ----------------------------------------------------------------------------------------- list

def test_list_returns_every_param_with_count_and_distinct_indices() -> None:
    pair, server, client = make_pair()
    pair.send("b", client.request_list(0.0))
    pair.pump(0.0)
    assert sent(pair, "b", "PARAM_VALUE") == []  # paced: nothing until the server's poll
    pair.poll(0.05)
    values = sent(pair, "b", "PARAM_VALUE")
    assert [(v.param_id, v.param_index, v.param_count, v.param_type) for v in values] == [
        ("MIS_TAKEOFF_ALT", 0, 3, REAL32), ("CTL_LAW", 1, 3, INT32), ("SYS_AUTOSTART", 2, 3, INT32)]
    assert values[0].param_value == 2.5
    assert values[2].param_value == WIRE_4001
    done = of(pair.sides["b"].events, ParamListDone)
    assert done == [ParamListDone({"MIS_TAKEOFF_ALT": 2.5, "CTL_LAW": 2.0, "SYS_AUTOSTART": 4001.0})]
    assert list(done[0].values) == ["MIS_TAKEOFF_ALT", "CTL_LAW", "SYS_AUTOSTART"]
    assert of(pair.sides["b"].events, ParamValue)[2] == ParamValue("SYS_AUTOSTART", 4001.0, INT32, 2, 3)
    assert client.values == {"MIS_TAKEOFF_ALT": 2.5, "CTL_LAW": 2.0, "SYS_AUTOSTART": 4001.0}


def test_list_is_paced_in_batches_per_poll() -> None:
    specs = [ParamSpec(f"P{i:02d}", float(i)) for i in range(45)]
    server = ParamServer(specs, sysid=1, compid=1)
    server.handle(_frame(mav.MAVLink_param_request_list_message(1, 1)), 0.0)
    batches = [server.poll(0.1 * k).messages for k in range(4)]
    assert [len(b) for b in batches] == [20, 20, 5, 0]
    assert [m.param_index for b in batches for m in b] == list(range(45))
    assert {m.param_count for b in batches for m in b} == {45}


def test_dropped_value_is_recovered_by_index_after_timeout() -> None:
    pair, _server, client = make_pair(timeout_s=1.0)
    dropped: list[int] = []

    def drop(to_side: str, msg: object) -> bool:
        if to_side == "b" and msg.get_type() == "PARAM_VALUE" and msg.param_index == 1 and not dropped:
            dropped.append(1)
            return True
        return False

    pair.drop = drop
    pair.send("b", client.request_list(0.0))
    pair.pump(0.0)
    pair.poll(0.5)
    assert dropped == [1] and of(pair.sides["b"].events, ParamListDone) == []
    pair.poll(1.2)  # not yet a timeout: values arrived at 0.5 s, so the timer runs until 1.5 s
    assert sent(pair, "a", "PARAM_REQUEST_READ") == []
    pair.poll(1.6)
    rereads = sent(pair, "a", "PARAM_REQUEST_READ")
    assert [(r.param_index, r.param_id) for r in rereads] == [(1, "")]
    assert of(pair.sides["b"].events, ParamListDone) == [
        ParamListDone({"MIS_TAKEOFF_ALT": 2.5, "CTL_LAW": 2.0, "SYS_AUTOSTART": 4001.0})]


def test_list_without_answer_resends_then_times_out() -> None:
    client = ParamClient(sysid=255, compid=190, target_system=1, target_component=1, timeout_s=1.0, retries=2)
    first = client.request_list(0.0)
    assert [m.get_type() for m in first.messages] == ["PARAM_REQUEST_LIST"]
    assert client.poll(0.5).messages == []
    assert [m.get_type() for m in client.poll(1.0).messages] == ["PARAM_REQUEST_LIST"]
    assert [m.get_type() for m in client.poll(2.0).messages] == ["PARAM_REQUEST_LIST"]
    last = client.poll(3.0)
    assert last.messages == [] and last.events == [ParamTimeout("", "list")]
    assert client.poll(10.0).events == []


def test_a_long_list_at_heavy_loss_completes_because_every_new_index_refills_the_retries() -> None:
    """120 parameters; every 3rd PARAM_VALUE and every 3rd PARAM_REQUEST_READ lost. Recovering the missing
    indices takes more rounds than ``retries`` (3): it completes because each round makes progress."""
    specs = [ParamSpec(f"P_{i:03d}", float(i)) for i in range(120)]
    server = ParamServer(specs, sysid=1, compid=1)
    client = ParamClient(sysid=255, compid=190, target_system=1, target_component=1, timeout_s=1.0, retries=3)
    pair = ConnectionPair(Endpoint(Codec(sysid=1, compid=1), [server]),
                          Endpoint(Codec(sysid=255, compid=190), [client]))
    n = {"PARAM_VALUE": 0, "PARAM_REQUEST_READ": 0}

    def every_third(to_side: str, msg: object) -> bool:
        kind = msg.get_type()
        if kind in n:
            n[kind] += 1
            return n[kind] % 3 == 0
        return False

    pair.drop = every_third
    pair.send("b", client.request_list(0.0))
    pair.pump(0.0)
    t = 0.0
    while not pair.sides["b"].events or not of(pair.sides["b"].events, (ParamListDone, ParamTimeout)):
        t += 0.1
        pair.poll(round(t, 3))
        assert t < 60.0
    assert of(pair.sides["b"].events, ParamTimeout) == []
    (done,) = of(pair.sides["b"].events, ParamListDone)
    assert done.values == {f"P_{i:03d}": float(i) for i in range(120)}
    rounds = {round(f.msg.param_index) for f in pair.sides["a"].received if f.name == "PARAM_REQUEST_READ"}
    assert len(rounds) > 32 and t > 4.0  # several batches of re-reads, more than `retries` rounds


# ----------------------------------------------------------------------------------------- read

def test_read_by_name_and_by_index() -> None:
    pair, _server, client = make_pair()
    pair.send("b", client.read("SYS_AUTOSTART", 0.0))
    pair.pump(0.0)
    req = sent(pair, "a", "PARAM_REQUEST_READ")[0]
    assert (req.param_id, req.param_index, req.target_system, req.target_component) == (
        "SYS_AUTOSTART", -1, 1, 1)
    pair.send("b", client.read_index(0, 0.0))
    pair.pump(0.0)
    assert of(pair.sides["b"].events, ParamValue) == [
        ParamValue("SYS_AUTOSTART", 4001.0, INT32, 2, 3), ParamValue("MIS_TAKEOFF_ALT", 2.5, REAL32, 0, 3)]
    assert client.poll(5.0).events == []  # both reads were answered: no timeouts


def test_read_unknown_name_and_index_get_param_error() -> None:
    pair, _server, client = make_pair()
    pair.send("b", client.read("NO_SUCH", 0.0))
    pair.send("b", client.read_index(3, 0.0))
    pair.pump(0.0)
    errs = sent(pair, "b", "PARAM_ERROR")
    assert [(e.param_id, e.param_index, e.error, e.target_system, e.target_component) for e in errs] == [
        ("NO_SUCH", -1, mav.MAV_PARAM_ERROR_DOES_NOT_EXIST, 255, 190),
        ("", 3, mav.MAV_PARAM_ERROR_DOES_NOT_EXIST, 255, 190)]
    assert pair.sides["b"].received[0].msg_id == 345
    assert of(pair.sides["b"].events, ParamError) == [
        ParamError("NO_SUCH", -1, mav.MAV_PARAM_ERROR_DOES_NOT_EXIST, answers_read=True),
        ParamError("", 3, mav.MAV_PARAM_ERROR_DOES_NOT_EXIST, answers_read=True)]
    assert client.poll(5.0).events == []


def test_px4_param_error_with_a_garbage_field_still_answers_the_read() -> None:
    """PX4 v1.18 answers a read by name with PARAM_ERROR whose param_index is uninitialised (1448 seen, for
    CTL_LAW on SIH), and a read by index with an uninitialised param_id: the field we asked by decides."""
    client = ParamClient(sysid=255, compid=190, target_system=1, target_component=1)
    client.read("CTL_LAW", 0.0)
    client.read_index(7, 0.0)
    px4 = Codec(sysid=1, compid=1)
    rx = Codec(sysid=255, compid=190)

    def error(param_id: bytes, index: int) -> list[object]:
        msg = mav.MAVLink_param_error_message(255, 190, param_id, index, mav.MAV_PARAM_ERROR_DOES_NOT_EXIST)
        return client.handle(rx.decode(px4.encode(msg))[0], 0.1).events

    assert error(b"CTL_LAW", 1448) == [ParamError("CTL_LAW", 1448, mav.MAV_PARAM_ERROR_DOES_NOT_EXIST,
                                                  answers_read=True)]
    garbage = error(b"\x9a#q", 7)
    assert len(garbage) == 1 and garbage[0].index == 7 and garbage[0].answers_read
    assert client._reads == {} and client._index_reads == {}
    assert client.poll(5.0).events == []  # both answered: no timeouts


def test_a_late_set_refusal_does_not_answer_a_read_of_the_same_name() -> None:
    """A PARAM_SET refused as out of range, resent because the first answer was slow: its second PARAM_ERROR
    arrives after the caller, told FAILED, sent a read of the same name. That error must not end the read
    (the read is answered by the PARAM_VALUE that follows); gcs tui's params screen reported the read as
    VALUE_OUT_OF_RANGE on a loaded machine."""
    pair, _server, client = make_pair()
    first = client.set("MIS_TAKEOFF_ALT", 500.0, REAL32, 0.0)
    pair.send("b", first)
    pair.pump(0.0)
    assert of(pair.sides["b"].events, ParamSetDone)[0].ok is False
    pair.sides["b"].events.clear()
    pair.send("b", client.read("MIS_TAKEOFF_ALT", 0.1))
    stale = mav.MAVLink_param_error_message(255, 190, b"MIS_TAKEOFF_ALT", 1, mav.MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE)
    stale_frame = Codec(sysid=255, compid=190).decode(Codec(sysid=1, compid=1).encode(stale))[0]
    out = client.handle(stale_frame, 0.15)
    assert out.events == [ParamError("MIS_TAKEOFF_ALT", 1, mav.MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE)]
    assert not out.events[0].answers_read
    assert "MIS_TAKEOFF_ALT" in client._reads  # still waiting for its value
    pair.pump(0.2)
    values = of(pair.sides["b"].events, ParamValue)
    assert values and values[-1].name == "MIS_TAKEOFF_ALT" and values[-1].value == pytest.approx(2.5)
    assert "MIS_TAKEOFF_ALT" not in client._reads


def test_read_without_answer_times_out_after_retries() -> None:
    client = ParamClient(sysid=255, compid=190, target_system=1, target_component=1, timeout_s=0.5, retries=1)
    client.read("CTL_LAW", 0.0)
    client.read_index(7, 0.0)
    resend = client.poll(0.5)
    assert [(m.param_id, m.param_index) for m in resend.messages] == [("CTL_LAW", -1), ("", 7)]
    assert client.poll(1.0).events == [ParamTimeout("CTL_LAW", "read"), ParamTimeout("#7", "read_index")]


def test_read_by_padded_bytes_name() -> None:
    server = ParamServer(SPECS, sysid=1, compid=1)
    msg = mav.MAVLink_param_request_read_message(1, 1, b"CTL_LAW\x00\x00\x00", -1)
    msg.param_id = b"CTL_LAW\x00\x00\x00"  # as older pymavlink versions hand it over
    out = server.handle(_frame(msg), 0.0)
    assert [(m.param_id, m.param_index, decode_value(m.param_value, m.param_type)) for m in out.messages] == [
        ("CTL_LAW", 1, 2.0)]


# ----------------------------------------------------------------------------------------- set

def test_set_float_is_echoed_with_value_and_type() -> None:
    pair, server, client = make_pair()
    pair.send("b", client.set("MIS_TAKEOFF_ALT", 7.25, REAL32, 0.0))
    pair.pump(0.0)
    echo = sent(pair, "b", "PARAM_VALUE")
    assert [(e.param_id, e.param_value, e.param_type, e.param_index, e.param_count) for e in echo] == [
        ("MIS_TAKEOFF_ALT", 7.25, REAL32, 0, 3)]
    assert server.get("MIS_TAKEOFF_ALT") == 7.25
    assert pair.sides["a"].events == [ParamChanged("MIS_TAKEOFF_ALT", 2.5, 7.25)]
    assert of(pair.sides["b"].events, ParamSetDone) == [ParamSetDone("MIS_TAKEOFF_ALT", 7.25, ok=True)]
    assert client.poll(5.0).messages == []


def test_set_same_value_echoes_without_changed_event() -> None:
    pair, _server, client = make_pair()
    pair.send("b", client.set("MIS_TAKEOFF_ALT", 2.5, REAL32, 0.0))
    pair.pump(0.0)
    assert [e.param_value for e in sent(pair, "b", "PARAM_VALUE")] == [2.5]
    assert pair.sides["a"].events == []
    assert of(pair.sides["b"].events, ParamSetDone) == [ParamSetDone("MIS_TAKEOFF_ALT", 2.5, ok=True)]


def test_set_float_rounds_to_float32() -> None:
    pair, server, client = make_pair()
    pair.send("b", client.set("MIS_TAKEOFF_ALT", 0.1, REAL32, 0.0))
    pair.pump(0.0)
    f32 = struct.unpack("<f", struct.pack("<f", 0.1))[0]
    assert server.get("MIS_TAKEOFF_ALT") == f32 == 0.10000000149011612
    assert of(pair.sides["b"].events, ParamSetDone) == [ParamSetDone("MIS_TAKEOFF_ALT", f32, ok=True)]


def test_set_int_travels_bytewise() -> None:
    pair, server, client = make_pair()
    out = client.set("SYS_AUTOSTART", 4002, INT32, 0.0)
    wire = out.messages[0].param_value
    assert wire == struct.unpack("<f", struct.pack("<i", 4002))[0]
    assert wire == pytest.approx(5.6080e-42, rel=1e-4)
    assert struct.pack("<f", wire) == struct.pack("<i", 4002)
    pair.send("b", out)
    pair.pump(0.0)
    echo = sent(pair, "b", "PARAM_VALUE")[0]
    assert struct.pack("<f", echo.param_value) == bytes([0xA2, 0x0F, 0, 0])
    assert decode_value(echo.param_value, echo.param_type) == 4002.0
    assert server.get("SYS_AUTOSTART") == 4002.0
    assert pair.sides["a"].events == [ParamChanged("SYS_AUTOSTART", 4001.0, 4002.0)]
    assert of(pair.sides["b"].events, ParamSetDone) == [ParamSetDone("SYS_AUTOSTART", 4002.0, ok=True)]


def test_set_unknown_name_gets_param_error() -> None:
    pair, _server, client = make_pair()
    pair.send("b", client.set("NO_SUCH", 1.0, REAL32, 0.0))
    pair.pump(0.0)
    errs = sent(pair, "b", "PARAM_ERROR")
    assert [(e.param_id, e.param_index, e.error, e.target_system, e.target_component) for e in errs] == [
        ("NO_SUCH", -1, mav.MAV_PARAM_ERROR_DOES_NOT_EXIST, 255, 190)]
    assert sent(pair, "b", "PARAM_VALUE") == []
    assert pair.sides["b"].events == [
        ParamError("NO_SUCH", -1, mav.MAV_PARAM_ERROR_DOES_NOT_EXIST),
        ParamSetDone("NO_SUCH", 1.0, ok=False, reason="MAV_PARAM_ERROR_DOES_NOT_EXIST")]
    assert pair.sides["a"].events == []
    assert client.poll(5.0).messages == []  # finished: no resend


@pytest.mark.parametrize(("name", "value", "ptype", "unchanged"), [
    ("MIS_TAKEOFF_ALT", math.nan, REAL32, 2.5),
    ("MIS_TAKEOFF_ALT", math.inf, REAL32, 2.5),
    ("MIS_TAKEOFF_ALT", -math.inf, REAL32, 2.5),
    ("MIS_TAKEOFF_ALT", 100.5, REAL32, 2.5),
    ("MIS_TAKEOFF_ALT", -0.5, REAL32, 2.5),
    ("CTL_LAW", 4, INT32, 2.0),
    ("CTL_LAW", -1, INT32, 2.0),
])
def test_rejected_value_gets_error_then_unchanged_value(name: str, value: float, ptype: int,
                                                        unchanged: float) -> None:
    pair, server, client = make_pair()
    pair.send("b", client.set(name, value, ptype, 0.0))
    pair.pump(0.0)
    rx = [(f.name, f.msg) for f in pair.sides["b"].received]
    assert [n for n, _ in rx] == ["PARAM_ERROR", "PARAM_VALUE"]
    err, val = rx[0][1], rx[1][1]
    assert (err.param_id, err.param_index, err.error) == (name, SPECS_INDEX[name],
                                                          mav.MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE)
    assert (val.param_id, decode_value(val.param_value, val.param_type), val.param_type) == (
        name, unchanged, SPECS[SPECS_INDEX[name]].type)
    assert server.get(name) == unchanged
    rejected = pair.sides["a"].events
    assert len(rejected) == 1 and isinstance(rejected[0], ParamRejected) and rejected[0].name == name
    assert rejected[0].value == value or (math.isnan(value) and math.isnan(rejected[0].value))
    done = of(pair.sides["b"].events, ParamSetDone)
    assert len(done) == 1 and not done[0].ok and done[0].reason == "MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE"
    assert client.values[name] == unchanged


SPECS_INDEX = {s.name: i for i, s in enumerate(SPECS)}


def test_c_cast_float_for_an_int_param_is_rejected() -> None:
    """A C-cast client sends 1.0 as INT32: bytewise that is 1065353216, far outside [0, 3]."""
    server = ParamServer(SPECS, sysid=1, compid=1)
    out = server.handle(_frame(mav.MAVLink_param_set_message(1, 1, b"CTL_LAW", 1.0, INT32)), 0.0)
    assert [m.get_type() for m in out.messages] == ["PARAM_ERROR", "PARAM_VALUE"]
    assert out.messages[0].error == mav.MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE
    assert decode_value(out.messages[1].param_value, INT32) == 2.0
    assert out.events == [ParamRejected("CTL_LAW", 1065353216.0, "1065353216.0 is outside [0, 3]")]
    assert server.get("CTL_LAW") == 2.0


@pytest.mark.parametrize(("name", "ptype"), [("CTL_LAW", REAL32), ("MIS_TAKEOFF_ALT", INT32),
                                             ("MIS_TAKEOFF_ALT", mav.MAV_PARAM_TYPE_REAL64),
                                             ("CTL_LAW", mav.MAV_PARAM_TYPE_UINT8),  # another integer width too
                                             ("CTL_LAW", mav.MAV_PARAM_TYPE_INT16)])
def test_type_mismatch_is_rejected(name: str, ptype: int) -> None:
    server = ParamServer(SPECS, sysid=1, compid=1)
    out = server.handle(_frame(mav.MAVLink_param_set_message(1, 1, name.encode(), 3.0, ptype)), 0.0)
    assert [m.get_type() for m in out.messages] == ["PARAM_ERROR", "PARAM_VALUE"]
    assert out.messages[0].error == ERR_TYPE_MISMATCH == mav.MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE
    assert out.messages[1].param_type == SPECS[SPECS_INDEX[name]].type
    assert len(out.events) == 1 and isinstance(out.events[0], ParamRejected)
    assert out.events[0].reason.startswith(f"type {ptype} does not match")
    assert server.get(name) == {"CTL_LAW": 2.0, "MIS_TAKEOFF_ALT": 2.5}[name]


def test_set_without_echo_resends_then_times_out() -> None:
    client = ParamClient(sysid=255, compid=190, target_system=1, target_component=1, timeout_s=1.0, retries=3)
    first = client.set("CTL_LAW", 1, INT32, 0.0).messages[0]
    resends = [client.poll(float(t)).messages for t in (1, 2, 3)]
    assert [[(m.param_id, m.param_value, m.param_type) for m in r] for r in resends] == [
        [("CTL_LAW", first.param_value, INT32)]] * 3
    assert client.poll(4.0).events == [ParamTimeout("CTL_LAW", "set")]


def test_client_set_refuses_values_it_cannot_encode() -> None:
    client = ParamClient(sysid=255, compid=190, target_system=1, target_component=1)
    with pytest.raises(ValueError, match="not an integer"):
        client.set("CTL_LAW", 1.5, INT32, 0.0)
    with pytest.raises(ValueError, match="1..16 ASCII"):
        client.set("A_NAME_LONGER_THAN16", 1.0, REAL32, 0.0)
    with pytest.raises(ValueError, match="1..16 ASCII"):
        client.read("", 0.0)
    assert client.poll(10.0) == Output()  # nothing was left pending


# ----------------------------------------------------------------------------------------- local set

def test_local_set_broadcasts_and_emits_changed() -> None:
    server = ParamServer(SPECS, sysid=1, compid=1)
    out = server.set("CTL_LAW", 1)
    assert [(m.param_id, decode_value(m.param_value, m.param_type), m.param_index, m.param_count)
            for m in out.messages] == [("CTL_LAW", 1.0, 1, 3)]
    assert out.events == [ParamChanged("CTL_LAW", 2.0, 1.0)]
    assert server.get("CTL_LAW") == 1.0
    assert server.set("CTL_LAW", 1).events == []


@pytest.mark.parametrize("value", [1.5, math.nan, math.inf, 4, -1])
def test_local_set_rejects_like_param_set(value: float) -> None:
    server = ParamServer(SPECS, sysid=1, compid=1)
    with pytest.raises(ValueError, match="CTL_LAW"):
        server.set("CTL_LAW", value)
    assert server.get("CTL_LAW") == 2.0


def test_server_accessors_and_unknown_name() -> None:
    server = ParamServer(SPECS, sysid=1, compid=1)
    assert server.names == ("MIS_TAKEOFF_ALT", "CTL_LAW", "SYS_AUTOSTART") and server.count == 3
    with pytest.raises(KeyError):
        server.get("NO_SUCH")
    with pytest.raises(KeyError):
        server.set("NO_SUCH", 1.0)


@pytest.mark.parametrize("kwargs", [
    {"name": "A_NAME_LONGER_THAN16", "default": 0.0},
    {"name": "", "default": 0.0},
    {"name": "X", "default": 0.0, "type": mav.MAV_PARAM_TYPE_REAL64},
    {"name": "X", "default": 5.0, "min": 0.0, "max": 3.0},
    {"name": "X", "default": 1.5, "type": INT32},
    {"name": "X", "default": 300, "type": mav.MAV_PARAM_TYPE_UINT8},
    {"name": "X", "default": 1.0, "min": 2.0, "max": 1.0},
])
def test_bad_specs_raise(kwargs: dict) -> None:
    with pytest.raises(ValueError):
        ParamSpec(**kwargs)


def test_duplicate_names_raise() -> None:
    with pytest.raises(ValueError, match="unique"):
        ParamServer([ParamSpec("A", 1.0), ParamSpec("A", 2.0)], sysid=1, compid=1)


# ----------------------------------------------------------------------------------------- addressing

@pytest.mark.parametrize(("ts", "tc"), [(2, 1), (1, 2), (2, 0)])
def test_server_ignores_other_targets(ts: int, tc: int) -> None:
    server = ParamServer(SPECS, sysid=1, compid=1)
    msgs = [mav.MAVLink_param_request_list_message(ts, tc),
            mav.MAVLink_param_request_read_message(ts, tc, b"CTL_LAW", -1),
            mav.MAVLink_param_set_message(ts, tc, b"CTL_LAW", encode_value(1, INT32), INT32)]
    for m in msgs:
        assert server.handle(_frame(m), 0.0) == Output()
    assert server.poll(1.0) == Output()
    assert server.get("CTL_LAW") == 2.0


def test_server_answers_broadcast_target() -> None:
    server = ParamServer(SPECS, sysid=1, compid=1)
    out = server.handle(_frame(mav.MAVLink_param_request_read_message(0, 0, b"CTL_LAW", -1)), 0.0)
    assert [(m.param_id, m.param_index) for m in out.messages] == [("CTL_LAW", 1)]


def test_client_ignores_other_sources_and_errors_for_others() -> None:
    client = ParamClient(sysid=255, compid=190, target_system=1, target_component=1)
    client.read("CTL_LAW", 0.0)
    other_vehicle = _frame(mav.MAVLink_param_value_message(b"CTL_LAW", encode_value(3, INT32), INT32, 3, 1),
                           src=(2, 1))
    assert client.handle(other_vehicle, 0.1) == Output() and client.values == {}
    err_for_other_gcs = _frame(mav.MAVLink_param_error_message(254, 190, b"CTL_LAW", -1, 1), src=(1, 1))
    assert client.handle(err_for_other_gcs, 0.1) == Output()
    mine = _frame(mav.MAVLink_param_value_message(b"CTL_LAW", encode_value(3, INT32), INT32, 3, 1),
                  src=(1, 1))
    assert client.handle(mine, 0.1).events == [ParamValue("CTL_LAW", 3.0, INT32, 1, 3)]
    assert client.values == {"CTL_LAW": 3.0}


# ----------------------------------------------------------------------------------------- encoding

def test_known_answers() -> None:
    assert struct.pack("<f", encode_value(4001, INT32)) == struct.pack("<i", 4001) == b"\xa1\x0f\x00\x00"
    assert decode_value(WIRE_4001, INT32) == 4001.0
    assert math.isnan(encode_value(-1, INT32)) and decode_value(encode_value(-1, INT32), INT32) == -1.0
    assert struct.pack("<f", encode_value(200, mav.MAV_PARAM_TYPE_UINT8)) == b"\xc8\x00\x00\x00"
    assert decode_value(encode_value(-2, mav.MAV_PARAM_TYPE_INT8), mav.MAV_PARAM_TYPE_INT8) == -2.0
    assert encode_value(2.5, REAL32) == 2.5
    with pytest.raises(ValueError):
        encode_value(1e39, REAL32)
    with pytest.raises(ValueError):
        encode_value(2**31, INT32)
    with pytest.raises(ValueError):
        encode_value(1.0, mav.MAV_PARAM_TYPE_REAL64)


def _is_signalling_nan(v: int) -> bool:
    bits = v & 0xFFFFFFFF
    return (bits & 0x7F800000) == 0x7F800000 and (bits & 0x007FFFFF) != 0 and not bits & 0x00400000


@given(st.integers(-(2**31), 2**31 - 1))
@example(0)
@example(4001)
@example(-1)
@example(2**31 - 1)
@example(-(2**31))
@example(-4194305)
@example(-8388607)
@example(2139095041)
@example(-4194304)
def test_int32_round_trip(v: int) -> None:
    """decode(encode(v)) == v, also through pymavlink's pack/unpack; signalling-NaN patterns raise."""
    if _is_signalling_nan(v):
        with pytest.raises(ValueError, match="signalling-NaN"):
            encode_value(v, INT32)
        return
    wire = encode_value(v, INT32)
    assert struct.pack("<f", wire) == struct.pack("<i", v)
    assert decode_value(wire, INT32) == v
    a, b = Codec(sysid=1, compid=1), Codec(sysid=255, compid=190)
    (frame,) = b.decode(a.encode(mav.MAVLink_param_value_message(b"X", wire, INT32, 1, 0)))
    assert decode_value(frame.msg.param_value, INT32) == v


@given(st.floats(width=32, allow_nan=False))
def test_float32_round_trip(x: float) -> None:
    wire = encode_value(x, REAL32)
    assert wire == x and decode_value(wire, REAL32) == x
    assert math.copysign(1.0, decode_value(wire, REAL32)) == math.copysign(1.0, x)


def test_float32_nan_round_trip() -> None:
    assert math.isnan(decode_value(encode_value(math.nan, REAL32), REAL32))


# ----------------------------------------------------------------------------------------- helpers

def _frame(msg: object, src: tuple[int, int] = (255, 190)) -> object:
    """Encode from ``src`` and decode, as the peer's frame would arrive."""
    codec = Codec(sysid=src[0], compid=src[1])
    raw_id = getattr(msg, "param_id", None)
    (frame,) = Codec(sysid=9, compid=9).decode(codec.encode(msg))
    if isinstance(raw_id, bytes):  # keep a hand-set bytes param_id, as older pymavlink delivers it
        frame.msg.param_id = raw_id
    return frame
