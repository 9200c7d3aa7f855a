"""STATUSTEXT on the ``foxglove.Log`` channel ``/gcs/log``: the level mapping, chunk joining, the source name and
the log-time stamp, validated against the vendored @foxglove/schemas ``Log.json`` and read back with mcap."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from jsonschema import Draft202012Validator
from mcap.reader import make_reader

from gcs.recorder import Recorder
from gcs.recorder import foxglove as fg
from link.codec import Codec, Frame
from link.dialect import mav
from link.statustext import statustext_messages

VENDORED = Path(__file__).resolve().parents[2] / "gcs" / "schemas" / "foxglove" / "Log.json"
T0_NS = 1_765_000_000_123_456_789
LONG = "Preflight Fail: " + "accel 0 uncalibrated, gyro 1 inconsistent, " * 3  # 3 chunks


def _frames(sysid: int, compid: int, msgs: list[object]) -> list[Frame]:
    tx, rx = Codec(sysid=sysid, compid=compid), Codec(sysid=255, compid=190)
    return [f for m in msgs for f in rx.decode(tx.encode(m))]


def _log_messages(path: Path) -> list[tuple[int, int, dict[str, object], bytes]]:
    with open(path, "rb") as f:
        return [(m.log_time, m.publish_time, json.loads(m.data), sc.data)
                for sc, ch, m in make_reader(f).iter_messages(log_time_order=True) if ch.topic == "/gcs/log"]


def test_level_mapping_covers_every_mavlink_severity() -> None:
    # EMERGENCY ALERT CRITICAL ERROR WARNING NOTICE INFO DEBUG -> FATAL FATAL FATAL ERROR WARNING INFO INFO DEBUG
    assert [fg.log_level(s) for s in range(8)] == [5, 5, 5, 4, 3, 2, 2, 1]
    assert fg.log_level(8) == 0 and fg.log_level(-1) == 0 and fg.log_level(255) == 0
    enum = {e["title"]: e["const"] for e in json.loads(VENDORED.read_text())["properties"]["level"]["oneOf"]}
    assert enum == {"UNKNOWN": 0, "DEBUG": 1, "INFO": 2, "WARNING": 3, "ERROR": 4, "FATAL": 5}


def test_statustext_is_recorded_on_the_log_channel_and_validates(tmp_path: Path) -> None:
    path = tmp_path / "log.mcap"
    vehicle = [mav.MAVLink_statustext_message(sev, f"text {sev}".encode(), 0, 0) for sev in range(8)]
    vehicle += statustext_messages(mav.MAV_SEVERITY_CRITICAL, LONG, 7)  # chunks: one Log entry when whole
    bridge = [mav.MAVLink_statustext_message(mav.MAV_SEVERITY_WARNING, b"HIL: flight controller silent", 0, 0),
              mav.MAVLink_heartbeat_message(mav.MAV_TYPE_GCS, 0, 0, 0, 0, 3)]  # not a log entry
    frames = _frames(1, 1, vehicle) + _frames(1, 25, bridge)
    assert sum(f.name == "STATUSTEXT" for f in frames) == 8 + 3 + 1
    with Recorder(path) as rec:
        for i, fr in enumerate(frames):
            rec.record_rx(fr, T0_NS + i * 1_000_000)
    logs = _log_messages(path)
    assert len(logs) == 8 + 1 + 1
    schema = json.loads(VENDORED.read_bytes())
    Draft202012Validator.check_schema(schema)
    validator = Draft202012Validator(schema)
    for _t, _p, obj, schema_data in logs:
        assert schema_data == VENDORED.read_bytes()  # registered unchanged
        validator.validate(obj)
    for sev in range(8):
        t, p, obj, _ = logs[sev]
        assert t == p == T0_NS + sev * 1_000_000
        assert obj == {"timestamp": {"sec": t // 10**9, "nsec": t % 10**9}, "level": fg.LOG_LEVELS[sev],
                       "message": f"text {sev}", "name": "sysid1/compid1", "file": "", "line": 0}
    t_long, _, long_entry, _ = logs[8]
    assert long_entry["message"] == LONG
    assert long_entry["level"] == 5 and t_long == T0_NS + 10 * 1_000_000  # stamped when the last chunk came
    assert logs[9][2]["name"] == "sysid1/compid25" and logs[9][2]["level"] == 3


def test_a_lost_chunk_still_gives_one_entry_with_the_gap_marked(tmp_path: Path) -> None:
    chunks = statustext_messages(mav.MAV_SEVERITY_ERROR, LONG, 9)
    frames = _frames(1, 1, [chunks[0], chunks[2]])  # the middle chunk lost on the way
    with Recorder(tmp_path / "gap.mcap") as rec:
        for i, fr in enumerate(frames):
            rec.record_rx(fr, T0_NS + i)
    (_, _, obj, _), = _log_messages(tmp_path / "gap.mcap")
    assert obj["message"] == LONG[:50] + " ... " + LONG[100:] and obj["level"] == 4


def test_without_foxglove_topics_there_is_no_log_channel(tmp_path: Path) -> None:
    fr, = _frames(1, 1, [mav.MAVLink_statustext_message(4, b"w", 0, 0)])
    with Recorder(tmp_path / "nofox.mcap", foxglove=False) as rec:
        rec.record_rx(fr, T0_NS)
    assert _log_messages(tmp_path / "nofox.mcap") == []


@pytest.mark.parametrize(("text", "recorded"), [("", ""), ("\x1b[31mred\x1b[0m", "\x1b[31mred\x1b[0m"),
                                               # pymavlink decodes char[50] byte by byte: non-ASCII is U+FFFD,
                                               # as on /mavlink/STATUSTEXT and in the TUI
                                               ("ünï ok", "\ufffd\ufffdn\ufffd\ufffd ok")])
def test_any_text_is_recorded_as_pymavlink_decodes_it(tmp_path: Path, text: str, recorded: str) -> None:
    fr, = _frames(1, 1, [mav.MAVLink_statustext_message(6, text.encode(), 0, 0)])
    with Recorder(tmp_path / "t.mcap") as rec:
        rec.record_rx(fr, T0_NS)
    (_, _, obj, _), = _log_messages(tmp_path / "t.mcap")
    Draft202012Validator(json.loads(VENDORED.read_bytes())).validate(obj)
    assert obj["message"] == recorded
