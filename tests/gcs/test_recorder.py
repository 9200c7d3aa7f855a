"""The MCAP recorder: layout, schemas, clocks, raw frames, Foxglove messages, truncated and killed files."""

from __future__ import annotations

import base64
import io
import json
import math
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from jsonschema import Draft202012Validator
from mcap.reader import make_reader

from gcs.recorder import Recorder, RecorderClosedError, columns, raw_frames, read_topics
from gcs.recorder.schemas import message_schema, message_schema_bytes
from link.codec import Codec, Frame
from link.dialect import mav
from link.frames import rotation_zyx

ROOT = Path(__file__).resolve().parents[2]
VENDORED = ROOT / "gcs" / "schemas" / "foxglove"
T0_NS = 1_765_000_000_000_000_000  # a Unix-epoch wall-clock time, ns
NAN, INF = float("nan"), float("inf")
ROLL, PITCH, YAW = 0.1, -0.2, 0.3  # ATTITUDE, FRD in NED, rad
LPOS_NED = (1.0, 2.0, -3.0)


def vehicle_messages() -> list[object]:
    return [
        mav.MAVLink_heartbeat_message(mav.MAV_TYPE_QUADROTOR, mav.MAV_AUTOPILOT_PX4, 0x81, 0x30000, 4, 3),
        mav.MAVLink_attitude_message(1500, ROLL, PITCH, YAW, NAN, 0.02, -0.03),
        mav.MAVLink_local_position_ned_message(1520, *LPOS_NED, 0.1, 0.2, 0.3),
        mav.MAVLink_global_position_int_message(1540, 372939000, 1269754000, 63000, 3000, 100, -200, 50,
                                                9000),
        mav.MAVLink_wind_cov_message(2_000_000, 1.0, -2.0, 0.5, 0.1, 0.2, 3.0, INF, 0.4),
        mav.MAVLink_debug_float_array_message(3_000_000, b"smc", 7, [NAN, -INF] + [1.5] * 56),
        mav.MAVLink_statustext_message(mav.MAV_SEVERITY_INFO, b"Takeoff detected", 0, 0),
        mav.MAVLink_command_ack_message(mav.MAV_CMD_COMPONENT_ARM_DISARM, mav.MAV_RESULT_ACCEPTED, 0, 0,
                                        255, 190),
    ]


def make_frames(msgs: list[object]) -> list[Frame]:
    vehicle, gcs = Codec(sysid=1, compid=1), Codec(sysid=255, compid=190)
    frames = [f for m in msgs for f in gcs.decode(vehicle.encode(m))]
    assert [f.name for f in frames] == [m.get_type() for m in msgs]
    return frames


def tx_messages() -> tuple[list[tuple[object, bytes]], Codec]:
    gcs = Codec(sysid=255, compid=190)
    msgs = [mav.MAVLink_heartbeat_message(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3),
            mav.MAVLink_command_long_message(1, 1, mav.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0,
                                             NAN)]
    return [(m, gcs.encode(m)) for m in msgs], gcs


def read_mcap(path: Path) -> list[tuple[object, object, object]]:
    with open(path, "rb") as f:
        return list(make_reader(f).iter_messages(log_time_order=False))


@pytest.fixture()
def session(tmp_path: Path) -> dict[str, object]:
    """One recording: the vehicle's frames (rx), two frames of ours (tx), an event and a hover score."""
    path = tmp_path / "session.mcap"
    frames = make_frames(vehicle_messages())
    tx, _ = tx_messages()
    with Recorder(path) as rec:
        for i, fr in enumerate(frames):
            rec.record_rx(fr, T0_NS + i * 1_000_000)
        for j, (m, raw) in enumerate(tx):
            rec.record_tx(m, raw, T0_NS + (100 + j) * 1_000_000)
        rec.event("command", {"command": 400, "param7": NAN}, T0_NS + 200_000_000)
        rec.hover_score({"rms_m": 0.12, "peak_m": INF, "n": 3}, T0_NS + 300_000_000)
        rec.record_rx(frames[0], T0_NS + 400_000_000, publish_time_ns=42)
    return {"path": path, "frames": frames, "tx": tx}


def test_topics_and_schema_names_are_exact(session: dict[str, object]) -> None:
    msgs = read_mcap(session["path"])
    by_topic = {ch.topic: (sc.name, sc.encoding, ch.message_encoding) for sc, ch, _ in msgs}
    names = ["HEARTBEAT", "ATTITUDE", "LOCAL_POSITION_NED", "GLOBAL_POSITION_INT", "WIND_COV",
             "DEBUG_FLOAT_ARRAY", "STATUSTEXT", "COMMAND_ACK"]
    expected = {f"/mavlink/{n}": f"mavlink.{n}" for n in names}
    expected |= {"/gcs/tx/HEARTBEAT": "mavlink.HEARTBEAT", "/gcs/tx/COMMAND_LONG": "mavlink.COMMAND_LONG",
                 "/mavlink/raw": "mavlink.RawFrame", "/gcs/location": "foxglove.LocationFix",
                 "/gcs/tf": "foxglove.FrameTransform", "/gcs/pose": "foxglove.PoseInFrame",
                 "/gcs/log": "foxglove.Log", "/gcs/events": "gcs.Event", "/gcs/hover_score": "gcs.HoverScore"}
    assert {t: v[0] for t, v in by_topic.items()} == expected
    assert {v[1:] for v in by_topic.values()} == {("jsonschema", "json")}
    with open(session["path"], "rb") as f:
        summary = make_reader(f).get_summary()
    assert sorted(c.topic for c in summary.channels.values()) == sorted(expected)  # each topic once
    assert len(summary.schemas) == len(set(expected.values()))  # rx and tx share mavlink.HEARTBEAT
    # our own HEARTBEAT never lands on the received topic
    hb = [json.loads(m.data) for _, ch, m in msgs if ch.topic == "/mavlink/HEARTBEAT"]
    assert {(o["_sysid"], o["_compid"], o["type"]) for o in hb} == {(1, 1, mav.MAV_TYPE_QUADROTOR)}


def test_every_message_validates_against_its_channel_schema(session: dict[str, object]) -> None:
    validators: dict[int, Draft202012Validator] = {}
    count = 0
    for schema, _ch, m in read_mcap(session["path"]):
        if schema.id not in validators:
            doc = json.loads(schema.data)
            Draft202012Validator.check_schema(doc)
            validators[schema.id] = Draft202012Validator(doc)
        validators[schema.id].validate(json.loads(m.data))
        assert b"NaN" not in m.data and b"Infinity" not in m.data
        count += 1
    # rx + raw, tx + raw, tf + pose (at LPOS), fix, log (the STATUSTEXT), event, score
    assert count == 9 * 2 + 2 * 2 + 2 + 1 + 1 + 1 + 1


def test_foxglove_messages_validate_against_vendored_npm_schemas(session: dict[str, object]) -> None:
    vendored = {f"foxglove.{n}": (VENDORED / f"{n}.json").read_bytes()
                for n in ("LocationFix", "FrameTransform", "PoseInFrame", "Log")}
    seen = set()
    for schema, _ch, m in read_mcap(session["path"]):
        if schema.name in vendored:
            assert schema.data == vendored[schema.name]  # registered unchanged
            doc = json.loads(vendored[schema.name])
            assert doc["title"] == schema.name and "foxglove-sdk" in doc["$comment"]
            Draft202012Validator(doc).validate(json.loads(m.data))
            seen.add(schema.name)
    assert seen == set(vendored)
    assert (VENDORED / "LICENSE").read_text().startswith("MIT License")
    assert "2.1.0" in (VENDORED / "README.md").read_text()


def test_foxglove_values_location_and_enu_flu_pose(session: dict[str, object]) -> None:
    topics = read_topics(session["path"])
    (t_fix, _, fix), = topics["/gcs/location"]
    assert t_fix == T0_NS + 3_000_000
    assert fix["timestamp"] == {"sec": (T0_NS + 3_000_000) // 10**9, "nsec": (T0_NS + 3_000_000) % 10**9}
    np.testing.assert_allclose([fix["latitude"], fix["longitude"], fix["altitude"]],
                               [37.2939, 126.9754, 63.0], atol=1e-9)
    assert fix["position_covariance"] == [0.0] * 9 and fix["position_covariance_type"] == 0
    np.testing.assert_allclose(fix["heading"], math.pi / 2, atol=1e-12)
    assert fix["velocity"] == pytest.approx({"x": -2.0, "y": 1.0, "z": -0.5})
    (_, _, tf), = topics["/gcs/tf"]
    (_, _, pose), = topics["/gcs/pose"]
    assert (tf["parent_frame_id"], tf["child_frame_id"], pose["frame_id"]) == ("world", "base_link", "world")
    assert tf["translation"] == pytest.approx({"x": 2.0, "y": 1.0, "z": 3.0})  # NED (1, 2, -3) in ENU
    assert pose["pose"] == {"position": tf["translation"], "orientation": tf["rotation"]}
    q = tf["rotation"]
    x, y, z, w = q["x"], q["y"], q["z"], q["w"]
    r_q = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                    [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                    [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    ned_to_enu = np.array([[0, 1, 0], [1, 0, 0], [0, 0, -1]])
    flu_to_frd = np.diag([1, -1, -1])
    r_expected = ned_to_enu @ rotation_zyx(ROLL, PITCH, YAW) @ flu_to_frd  # FLU -> ENU
    np.testing.assert_allclose(r_q, r_expected, atol=1e-12)


def test_nan_null_header_and_clocks(session: dict[str, object]) -> None:
    frames: list[Frame] = session["frames"]
    topics = read_topics(session["path"])
    by_name = {f.name: (i, f) for i, f in enumerate(frames)}
    vt = {"ATTITUDE": 1500 * 10**6, "LOCAL_POSITION_NED": 1520 * 10**6, "GLOBAL_POSITION_INT": 1540 * 10**6,
          "WIND_COV": 2_000_000_000, "DEBUG_FLOAT_ARRAY": 3_000_000_000}  # time_boot_ms / time_usec in ns
    for name, (i, fr) in by_name.items():
        recs = topics[f"/mavlink/{name}"]
        log_ns, pub_ns, obj = recs[0]
        assert log_ns == T0_NS + i * 1_000_000
        assert (obj["_sysid"], obj["_compid"], obj["_seq"]) == (1, 1, fr.seq) == (1, 1, i)
        assert set(obj) == set(fr.msg.fieldnames) | {"_sysid", "_compid", "_seq"}
        assert pub_ns == vt.get(name, log_ns), name
    dfa = topics["/mavlink/DEBUG_FLOAT_ARRAY"][0][2]
    assert dfa["data"][:3] == [None, None, 1.5] and len(dfa["data"]) == 58 and dfa["name"] == "smc"
    assert topics["/mavlink/ATTITUDE"][0][2]["rollspeed"] is None
    assert topics["/mavlink/WIND_COV"][0][2]["horiz_accuracy"] is None
    assert topics["/mavlink/STATUSTEXT"][0][2]["text"] == "Takeoff detected"
    assert topics["/mavlink/HEARTBEAT"][1][:2] == (T0_NS + 400_000_000, 42)  # explicit publish time wins
    (_, _, cmd), = topics["/gcs/tx/COMMAND_LONG"]
    assert (cmd["_sysid"], cmd["_compid"], cmd["_seq"], cmd["param7"]) == (255, 190, 1, None)
    (t_ev, p_ev, ev), = topics["/gcs/events"]
    assert (t_ev, p_ev, ev) == (T0_NS + 200_000_000, T0_NS + 200_000_000,
                                {"kind": "command", "data": {"command": 400, "param7": None}})
    assert topics["/gcs/hover_score"][0][2] == {"rms_m": 0.12, "peak_m": None, "n": 3}


def test_raw_frames_round_trip_byte_for_byte(session: dict[str, object]) -> None:
    frames: list[Frame] = session["frames"]
    tx = session["tx"]
    raw = raw_frames(read_topics(session["path"])["/mavlink/raw"])
    expected = ([("rx", f.raw) for f in frames] + [("tx", r) for _, r in tx] + [("rx", frames[0].raw)])
    assert [(d, b) for _, d, b in raw] == expected
    # the bytes decode again to the same messages
    again = Codec(sysid=255, compid=190).decode(b"".join(b for _, d, b in raw if d == "rx"))
    assert [(f.name, f.seq, f.raw) for f in again] == [(f.name, f.seq, f.raw) for f in frames + frames[:1]]
    obj = read_topics(session["path"])["/mavlink/raw"][-3][2]
    assert obj["dir"] == "tx" and obj["msg_id"] == 0 and obj["len"] == len(tx[0][1])
    assert base64.b64decode(obj["b64"]) == tx[0][1]


def test_columns_are_numpy(session: dict[str, object]) -> None:
    topics = read_topics(session["path"])
    att = columns(topics["/mavlink/ATTITUDE"],
                  ["log_time_ns", "publish_time_ns", "roll", "rollspeed", "_seq"])
    assert att["log_time_ns"].dtype == np.int64 and att["log_time_ns"].tolist() == [T0_NS + 1_000_000]
    np.testing.assert_allclose(att["roll"], [ROLL], rtol=1e-6)
    assert np.isnan(att["rollspeed"]).all() and att["_seq"].tolist() == [1]
    dfa = columns(topics["/mavlink/DEBUG_FLOAT_ARRAY"], ["data", "time_usec"])
    assert dfa["data"].shape == (1, 58) and np.isnan(dfa["data"][0, :2]).all() and dfa["data"][0, 2] == 1.5
    assert dfa["time_usec"].dtype == np.int64


def test_generated_schema_content() -> None:
    hb = message_schema(mav.MAVLink_heartbeat_message)
    assert hb["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    base_mode = hb["properties"]["base_mode"]
    assert base_mode["x-enum"] == "MAV_MODE_FLAG" and "MAV_MODE_FLAG" in base_mode["description"]
    assert "bitmask" in base_mode["description"]
    assert base_mode["x-enum-values"]["128"] == "MAV_MODE_FLAG_SAFETY_ARMED"
    assert base_mode["minimum"] == 0 and base_mode["maximum"] == 255
    wind = message_schema(mav.MAVLink_wind_cov_message)["properties"]
    assert "unit: m/s" in wind["wind_x"]["description"] and wind["wind_x"]["type"] == ["number", "null"]
    dfa = message_schema(mav.MAVLink_debug_float_array_message)
    data = dfa["properties"]["data"]
    assert (data["minItems"], data["maxItems"], data["items"]["type"]) == (58, 58, ["number", "null"])
    assert dfa["properties"]["name"] == {"type": "string", "maxLength": 10, "description": "char[10]"}
    assert {"_sysid", "_compid", "_seq"} <= set(dfa["required"])
    assert message_schema(mav.MAVLink_heartbeat_message) is hb  # cached
    hb_cls = mav.MAVLink_heartbeat_message
    assert message_schema_bytes(hb_cls) is message_schema_bytes(hb_cls)
    v = Draft202012Validator(dfa)
    good = {"time_usec": 1, "name": "x", "array_id": 1, "data": [None] * 58,
            "_sysid": 1, "_compid": 1, "_seq": 0}
    v.validate(good)
    assert not v.is_valid(good | {"data": [0.0] * 57})
    assert not v.is_valid(good | {"array_id": -1})
    assert not v.is_valid({k: x for k, x in good.items() if k != "_seq"})
    for cls in mav.mavlink_map.values():  # every message of the dialect has a valid schema
        Draft202012Validator.check_schema(message_schema(cls))


def test_stream_target_and_closed_recorder() -> None:
    buf = io.BytesIO()
    frames = make_frames(vehicle_messages())
    rec = Recorder(buf)
    assert buf.getvalue()[:8] == b"\x89MCAP0\r\n"  # written from the start
    with rec:
        rec.record_rx(frames[0], T0_NS)
    assert not buf.closed
    buf.seek(0)
    topics = [ch.topic for _, ch, _ in make_reader(buf).iter_messages()]
    assert topics == ["/mavlink/HEARTBEAT", "/mavlink/raw"]
    with pytest.raises(RecorderClosedError):
        rec.record_rx(frames[0], T0_NS + 1)


def test_truncated_file_falls_back_to_stream_read(tmp_path: Path) -> None:
    path = tmp_path / "full.mcap"
    frames = make_frames(vehicle_messages())
    n = 4000
    with Recorder(path) as rec:
        for i in range(n):  # 100 frames/s of log time: 40 s, so ~80 flushed chunks
            rec.record_rx(frames[i % len(frames)], T0_NS + i * 10_000_000)
    full = read_topics(path)
    cut = tmp_path / "cut.mcap"
    data = path.read_bytes()
    cut.write_bytes(data[:int(len(data) * 0.6)])
    with pytest.raises(Exception):  # noqa: B017 - whatever the mcap library raises, the index is gone
        read_mcap(cut)
    part = read_topics(cut)
    assert set(part) <= set(full)
    n_full = sum(map(len, full.values()))
    n_part = sum(map(len, part.values()))
    assert 0.45 * n_full < n_part < 0.8 * n_full  # the summary at the end takes part of the file's bytes
    for topic, msgs in part.items():
        assert msgs == full[topic][:len(msgs)]  # a prefix, nothing invented or reordered


KILL_SCRIPT = textwrap.dedent("""
    import sys, time
    from gcs.recorder import Recorder
    from link.codec import Codec
    from link.dialect import mav
    vehicle, gcs = Codec(sysid=1, compid=1), Codec(sysid=255, compid=190)
    frames = [f for i in range(100) for f in gcs.decode(vehicle.encode(
        mav.MAVLink_attitude_message(i, 0.1, 0.2, 0.3, 0.0, 0.0, 0.0)))]
    rate_hz = float(sys.argv[2])
    with Recorder(sys.argv[1]) as rec:
        print("ready", flush=True)
        t0, n = time.monotonic(), 0
        while True:
            ahead = t0 + n / rate_hz - time.monotonic()
            if ahead > 0:
                time.sleep(ahead)
            rec.record_rx(frames[n % len(frames)], time.time_ns())
            n += 1
""")


def test_sigkilled_recorder_loses_at_most_one_second(tmp_path: Path) -> None:
    script, path = tmp_path / "record_forever.py", tmp_path / "killed.mcap"
    script.write_text(KILL_SCRIPT)
    rate_hz = 2000.0
    proc = subprocess.Popen([sys.executable, str(script), str(path), str(rate_hz)], cwd=ROOT,
                            stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "ready"
        time.sleep(3.0)
        t_kill_ns = time.time_ns()
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == -signal.SIGKILL
    with pytest.raises(Exception):  # noqa: B017 - no summary, no footer
        read_mcap(path)
    att = read_topics(path)["/mavlink/ATTITUDE"]
    t = np.array([m[0] for m in att])
    assert np.all(np.diff(t) >= 0)
    assert t_kill_ns - t[-1] <= 1_000_000_000  # lost at most 1 s of log time
    span_s = (t[-1] - t[0]) / 1e9
    assert span_s > 1.5
    assert len(att) >= 0.9 * rate_hz * span_s  # no holes before the lost tail
    assert len(read_topics(path)["/mavlink/raw"]) == len(att)


def test_periodic_flush_puts_a_quiet_links_messages_on_disk(tmp_path: Path) -> None:
    path, copy = tmp_path / "live.mcap", tmp_path / "copy.mcap"
    frames = make_frames(vehicle_messages())
    with Recorder(path) as rec:
        rec.record_rx(frames[0], T0_NS)  # the first message is flushed at once
        rec.record_rx(frames[0], T0_NS + 100_000_000)  # 0.1 s later: still in the open chunk
        copy.write_bytes(path.read_bytes())
        assert len(read_topics(copy)["/mavlink/HEARTBEAT"]) == 1
        rec.maybe_flush(T0_NS + 200_000_000)  # not due yet
        copy.write_bytes(path.read_bytes())
        assert len(read_topics(copy)["/mavlink/HEARTBEAT"]) == 1
        rec.maybe_flush(T0_NS + 600_000_000)  # the link went quiet; a timer flushes
        copy.write_bytes(path.read_bytes())
        assert [m[0] for m in read_topics(copy)["/mavlink/HEARTBEAT"]] == [T0_NS, T0_NS + 100_000_000]
