"""``gcs convert``: MCAP -> tlog -> MCAP byte for byte, tlog -> MCAP layout and schemas, damaged tlogs and
truncated MCAPs, every bad input through the real console script, and a tlog MAVProxy recorded flying the
real vehicle."""

from __future__ import annotations

import json
import math
import random
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from jsonschema import Draft202012Validator
from mcap.reader import make_reader

from gcs.cli import main as gcs_main
from gcs.convert.core import mcap_to_tlog, tlog_to_mcap
from gcs.convert.errors import NotATlogError
from gcs.convert.mcap_raw import indexed_raw_count, iter_indexed
from gcs.convert.tlog import TlogStats, iter_tlog
from gcs.recorder import Recorder
from link.codec import Codec
from link.dialect import mav
from tests.cli_main import call_main

GCS_BIN = Path(sys.executable).parent / "gcs"
T0_NS = 1_765_000_000_123_456_789  # Unix ns, not a whole µs
NAN = float("nan")
UNKNOWN_ID = 50_000  # not in the common dialect


# ---------------------------------------------------------------------------------------------- helpers
def vehicle_msgs(i: int) -> list[object]:
    return [
        mav.MAVLink_attitude_message(20 * i, 0.1, -0.2, 0.3, NAN, 0.0, 0.01),
        mav.MAVLink_local_position_ned_message(20 * i, 1.0, 2.0, -3.0, 0.1, 0.0, 0.0),
        mav.MAVLink_global_position_int_message(20 * i, 372939000, 1269754000, 63000, 3000, 1, 2, 3, 9000),
    ]


def signed_frame(msg: object) -> bytes:
    """``msg`` as a signed MAVLink 2 frame from sysid 1 (13 signature bytes after the CRC)."""
    m = mav.MAVLink(None, srcSystem=1, srcComponent=1)
    m.signing.secret_key = bytes(range(32))
    m.signing.sign_outgoing = True
    m.signing.timestamp = 123456
    raw = msg.pack(m)
    assert raw[2] & 0x01 and len(raw) == 12 + raw[1] + 13
    return raw


def v1_frame(msg: object) -> bytes:
    raw = msg.pack(mav.MAVLink(None, srcSystem=1, srcComponent=1), force_mavlink1=True)
    assert raw[0] == 0xFE
    return raw


def unknown_frame(sysid: int = 1, seq: int = 7) -> bytes:
    """A MAVLink 2 frame with a message id the dialect does not know (its CRC cannot be checked)."""
    payload = b"\x01\x02\x03\x04"
    return bytes([0xFD, len(payload), 0, 0, seq, sysid, 1, UNKNOWN_ID & 0xFF, UNKNOWN_ID >> 8 & 0xFF,
                  UNKNOWN_ID >> 16]) + payload + b"\x55\xaa"


def record(time_us: int, raw: bytes) -> bytes:
    return struct.pack(">Q", time_us) + raw


def make_mcap(path: Path, n: int = 200) -> list[tuple[int, str, bytes]]:
    """A recording with rx v2, v1 and signed frames and tx frames, some log times out of order.

    Returns the raw frames as expected in log-time order: [(log_time_ns, dir, bytes)]."""
    veh, gcs = Codec(sysid=1, compid=1), Codec(sysid=255, compid=190)
    expected: list[tuple[int, str, bytes]] = []
    with Recorder(path) as rec:
        for i in range(n):
            t = T0_NS + i * 20_000_333
            raws = [veh.encode(m) for m in vehicle_msgs(i)]
            if i % 10 == 3:
                raws += [v1_frame(mav.MAVLink_vfr_hud_message(1.0, 2.0, 90, 50, 60.0, 0.1)),
                         signed_frame(mav.MAVLink_statustext_message(6, b"signed", 0, 0))]
            for k, raw in enumerate(raws):
                (frame,) = gcs.decode(raw)
                assert frame.raw == raw
                rec.record_rx(frame, t + k * 1_001)
                expected.append((t + k * 1_001, "rx", raw))
            if i % 25 == 0:
                hb = mav.MAVLink_heartbeat_message(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3)
                raw = gcs.encode(hb)
                rec.record_tx(hb, raw, t - 5_000_500)  # logged after frames that came later
                expected.append((t - 5_000_500, "tx", raw))
        rec.event("command", {"command": 400}, T0_NS)
    expected.sort(key=lambda e: e[0])
    return expected


def run_gcs(*args: str | Path, timeout: float = 30) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(GCS_BIN), "convert", *map(str, args)], capture_output=True, text=True,
                          timeout=timeout)


def mcap_messages(path: Path) -> list[tuple[object, object, object]]:
    with open(path, "rb") as f:
        return list(make_reader(f).iter_messages(log_time_order=True))


# ---------------------------------------------------------------------------------------------- round trip
def test_mcap_tlog_mcap_keeps_every_frame_byte_for_byte(tmp_path: Path) -> None:
    expected = make_mcap(tmp_path / "a.mcap")
    r = run_gcs(tmp_path / "a.mcap", tmp_path / "a.tlog")
    assert r.returncode == 0, r.stderr
    assert r.stderr == ""
    n_tx = sum(d == "tx" for _, d, _ in expected)
    assert f": {len(expected)} frames ({len(expected) - n_tx} received, {n_tx} sent)" in r.stdout
    # the tlog is exactly what the README says: 8-byte big-endian log_time_ns // 1000, frame, in time order
    tlog = (tmp_path / "a.tlog").read_bytes()
    assert tlog == b"".join(record(t // 1000, raw) for t, _d, raw in expected)

    r = run_gcs(tmp_path / "a.tlog", tmp_path / "b.mcap")
    assert r.returncode == 0 and r.stderr == "", r.stderr
    assert indexed_raw_count(tmp_path / "b.mcap") == len(expected)  # a finished file with an index
    back = list(iter_indexed(tmp_path / "b.mcap"))
    assert back == [(t // 1000 * 1000, d, raw) for t, d, raw in expected]  # µs, direction, bytes
    assert sum(raw[0] == 0xFE for _, _, raw in back) == 20  # v1 frames
    assert sum(len(raw) == 12 + raw[1] + 13 for _, _, raw in back if raw[0] == 0xFD) == 20  # signed

    mcap_to_tlog(tmp_path / "b.mcap", tmp_path / "b.tlog")
    assert (tmp_path / "b.tlog").read_bytes() == tlog  # and again: the second tlog is the first


def test_tlog_mcap_tlog_keeps_unknown_ids_and_v1(tmp_path: Path) -> None:
    veh = Codec(sysid=1, compid=1)
    recs = [record(1_765_000_000_000_000 + 1000 * i, raw) for i, raw in enumerate(
        [veh.encode(vehicle_msgs(0)[0]), unknown_frame(), v1_frame(vehicle_msgs(1)[1]), unknown_frame(255, 9),
         veh.encode(vehicle_msgs(2)[2])])]
    src = tmp_path / "in.tlog"
    src.write_bytes(b"".join(recs))
    res = tlog_to_mcap(src, tmp_path / "m.mcap")
    assert (res.rx, res.tx, res.unknown, res.stats.bytes_skipped) == (4, 1, 2, 0)
    topics = {ch.topic for _s, ch, _m in mcap_messages(tmp_path / "m.mcap")}
    # no pymavlink UNKNOWN_<id> topics; the received unknown frames' headers in /mavlink/UNKNOWN_ID
    assert "/mavlink/raw" in topics and {t for t in topics if "UNKNOWN" in t} <= {"/mavlink/UNKNOWN_ID"}
    mcap_to_tlog(tmp_path / "m.mcap", tmp_path / "out.tlog")
    assert (tmp_path / "out.tlog").read_bytes() == src.read_bytes()


# ---------------------------------------------------------------------------------------------- layout
def test_tlog_to_mcap_layout_directions_clocks_and_schemas(tmp_path: Path) -> None:
    expected = make_mcap(tmp_path / "a.mcap")
    mcap_to_tlog(tmp_path / "a.mcap", tmp_path / "a.tlog")
    res = tlog_to_mcap(tmp_path / "a.tlog", tmp_path / "b.mcap")
    assert (res.rx, res.tx, res.unknown) == (sum(d == "rx" for _, d, _ in expected), 8, 0)

    msgs = mcap_messages(tmp_path / "b.mcap")
    by_topic = {ch.topic: sc.name for sc, ch, _ in msgs}
    rx = ["ATTITUDE", "LOCAL_POSITION_NED", "GLOBAL_POSITION_INT", "VFR_HUD", "STATUSTEXT"]
    assert by_topic == {**{f"/mavlink/{n}": f"mavlink.{n}" for n in rx},
                        "/gcs/tx/HEARTBEAT": "mavlink.HEARTBEAT", "/mavlink/raw": "mavlink.RawFrame",
                        "/gcs/location": "foxglove.LocationFix", "/gcs/tf": "foxglove.FrameTransform",
                        "/gcs/pose": "foxglove.PoseInFrame", "/gcs/log": "foxglove.Log"}
    counts: dict[str, int] = {}
    validators: dict[int, Draft202012Validator] = {}
    for sc, ch, m in msgs:
        if sc.id not in validators:
            Draft202012Validator.check_schema(json.loads(sc.data))
            validators[sc.id] = Draft202012Validator(json.loads(sc.data))
        obj = json.loads(m.data)
        validators[sc.id].validate(obj)
        counts[ch.topic] = counts.get(ch.topic, 0) + 1
        if ch.topic.startswith("/gcs/tx/"):
            assert obj["_sysid"] == 255
        elif ch.topic.startswith("/mavlink/") and ch.topic != "/mavlink/raw":
            assert obj["_sysid"] == 1
            assert m.log_time % 1000 == 0  # µs from the tlog
    assert counts["/mavlink/LOCAL_POSITION_NED"] == 200 and counts["/gcs/tx/HEARTBEAT"] == 8
    assert counts["/mavlink/raw"] == len(expected) and counts["/gcs/location"] == 200
    assert counts["/gcs/tf"] == counts["/gcs/pose"] >= 199  # a pose needs attitude and position
    lpn = [m for _s, ch, m in msgs if ch.topic == "/mavlink/LOCAL_POSITION_NED"]
    assert [m.publish_time for m in lpn] == [20 * i * 1_000_000 for i in range(200)]  # time_boot_ms in ns
    assert lpn[5].log_time == (T0_NS + 5 * 20_000_333 + 1_001) // 1000 * 1000


def test_gcs_sysid_option_decides_the_direction(tmp_path: Path) -> None:
    make_mcap(tmp_path / "a.mcap", n=30)
    mcap_to_tlog(tmp_path / "a.mcap", tmp_path / "a.tlog")
    r = run_gcs(tmp_path / "a.tlog", tmp_path / "b.mcap", "--gcs-sysid", "1")
    assert r.returncode == 0, r.stderr
    topics = {ch.topic for _s, ch, _m in mcap_messages(tmp_path / "b.mcap")}
    assert {"/gcs/tx/LOCAL_POSITION_NED", "/mavlink/HEARTBEAT"} <= topics
    assert "/mavlink/LOCAL_POSITION_NED" not in topics and "/gcs/location" not in topics
    assert "(2 received, 96 sent by sysid 1;" in r.stdout  # 30 × 3 + 3 × (v1 + signed)


# ---------------------------------------------------------------------------------------------- damage
def test_garbage_inside_and_partial_tail_are_skipped_and_counted(tmp_path: Path) -> None:
    veh = Codec(sysid=1, compid=1)
    good = [record(1_765_000_000_000_000 + 20_000 * i, veh.encode(m))
            for i in range(40) for m in vehicle_msgs(i)]
    rng = random.Random(3)
    garbage = bytes(rng.randrange(256) for _ in range(301)) + b"\xfd\x09\x00"  # ends like a frame start
    bad_crc = bytearray(good[50])
    bad_crc[-1] ^= 0xFF
    bad_time = struct.pack(">Q", 2**64 - 1) + good[51][8:]  # a good frame, a timestamp beyond uint64 ns
    tail = good[-1][:-7]  # cut mid-frame
    data = b"".join(good[:50]) + garbage + bytes(bad_crc) + bad_time + b"".join(good[51:]) + tail
    path = tmp_path / "damaged.tlog"
    path.write_bytes(data)
    stats = TlogStats()
    got = list(iter_tlog(data, stats))
    assert [record(r.time_us, r.raw) for r in got] == good[:50] + good[51:]
    assert stats.bytes_skipped == len(garbage) + len(bad_crc) + len(bad_time) + len(tail)
    assert (stats.skipped_runs, stats.first_skip_offset) == (2, len(b"".join(good[:50])))

    r = run_gcs(path, tmp_path / "out.mcap")
    assert r.returncode == 0, r.stderr
    assert f"skipped {stats.bytes_skipped} of {len(data)} bytes in 2 damaged stretch(es)" in r.stderr
    assert len(r.stderr.splitlines()) == 1 and f": {len(good) - 1} frames" in r.stdout
    assert len(list(iter_indexed(tmp_path / "out.mcap"))) == len(good) - 1


def test_random_bytes_are_not_a_tlog(tmp_path: Path) -> None:
    noise = random.Random(7).randbytes(200_000)
    assert noise.count(b"\xfd") + noise.count(b"\xfe") > 1000  # many candidate frame starts
    # a lone good record inside noise is what a chance CRC match looks like: resync does not take it
    lone = record(1_765_000_000_000_000, Codec(sysid=1, compid=1).encode(vehicle_msgs(0)[0]))
    data = noise[:100_001] + lone + noise[100_001:]
    stats = TlogStats()
    assert list(iter_tlog(data, stats)) == [] and stats.bytes_skipped == len(data)
    path = tmp_path / "noise.tlog"
    path.write_bytes(data)
    with pytest.raises(NotATlogError):
        tlog_to_mcap(path, tmp_path / "x.mcap")
    assert not (tmp_path / "x.mcap").exists()


def test_truncated_mcap_converts_its_readable_part(tmp_path: Path) -> None:
    full = tmp_path / "full.mcap"
    expected = make_mcap(full, n=1000)  # 20 s of log time: ~40 flushed chunks
    data = full.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[:int(len(data) * 0.6)])
    r = run_gcs(cut, tmp_path / "cut.tlog")
    assert r.returncode == 0, r.stderr
    assert len(r.stderr.splitlines()) == 1 and "is truncated or damaged" in r.stderr
    n = int(r.stdout.split(": ")[1].split(" frames")[0])
    assert 0.4 * len(expected) < n < 0.75 * len(expected)
    assert "read before byte ~" in r.stderr and f"of {len(data[:int(len(data) * 0.6)])}" in r.stderr
    tlog = (tmp_path / "cut.tlog").read_bytes()
    # the readable part is the start of the recording; tx frames were logged up to 5 ms late, so allow the
    # last few frames of the prefix to differ in which ones made it
    want = b"".join(record(t // 1000, raw) for t, _d, raw in expected[:n - 10])
    assert tlog.startswith(want) and len(list(iter_tlog(tlog))) == n


# ---------------------------------------------------------------------------------------------- bad input
def _bad_inputs(tmp: Path) -> dict[str, list[str | Path]]:
    good_tlog = tmp / "good.tlog"
    good_tlog.write_bytes(record(1_765_000_000_000_000, Codec(sysid=1, compid=1).encode(vehicle_msgs(0)[0])))
    (tmp / "text.tlog").write_text("hello, this is not a telemetry log\n" * 20)
    (tmp / "empty.tlog").write_bytes(b"")
    (tmp / "text.mcap").write_text("not mcap either\n")
    (tmp / "data.csv").write_text("a,b\n")
    (tmp / "exists.mcap").write_bytes(b"keep me")
    (tmp / "adir.mcap").mkdir()
    with Recorder(tmp / "noraw.mcap") as rec:
        rec.event("command", {"command": 1}, T0_NS)
    return {
        "missing input": [tmp / "missing.tlog", tmp / "o1.mcap"],
        "text as tlog": [tmp / "text.tlog", tmp / "o2.mcap"],
        "empty tlog": [tmp / "empty.tlog", tmp / "o3.mcap"],
        "text as mcap": [tmp / "text.mcap", tmp / "o4.tlog"],
        "mcap without raw": [tmp / "noraw.mcap", tmp / "o5.tlog"],
        "wrong input extension": [tmp / "data.csv", tmp / "o6.mcap"],
        "wrong output extension": [good_tlog, tmp / "o7.txt"],
        "same format": [good_tlog, tmp / "o8.tlog"],
        "output dir missing": [good_tlog, tmp / "nodir" / "o9.mcap"],
        "output exists": [good_tlog, tmp / "exists.mcap"],
        "output is a dir": [good_tlog, tmp / "adir.mcap", "--force"],
        "bad gcs sysid": [good_tlog, tmp / "o10.mcap", "--gcs-sysid", "0"],
        "bad --from": [good_tlog, tmp / "o11.mcap", "--from", "ulog"],
    }


def test_every_bad_input_is_one_line_and_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """In-process through gcs.cli.main, each case as the shell would see it."""
    cases = _bad_inputs(tmp_path)
    before = sorted(p.name for p in tmp_path.rglob("*"))
    for what, argv in cases.items():
        code, out, err = call_main(gcs_main, ["convert", *argv], capsys)
        assert code == 2, (what, code, out, err)
        lines = err.splitlines()
        assert len(lines) == 1 and lines[0].startswith("gcs convert: error: "), (what, err)
        assert "Traceback" not in err and out == "", (what, out)
    assert sorted(p.name for p in tmp_path.rglob("*")) == before  # nothing written, nothing removed
    assert (tmp_path / "exists.mcap").read_bytes() == b"keep me"
    code, _, err = call_main(gcs_main, ["convert", tmp_path / "good.tlog", tmp_path / "exists.mcap", "--force"], capsys)
    assert code == 0 and next(iter_indexed(tmp_path / "exists.mcap"))[0] == T0_NS // 10**9 * 10**9, err
    code, _, err = call_main(gcs_main, ["convert", "--from", "tlog", "--to", "mcap", tmp_path / "good.tlog",
                                        tmp_path / "o.bin"], capsys)
    assert code == 0 and len(list(iter_indexed(tmp_path / "o.bin"))) == 1, err


# ---------------------------------------------------------------------------------------------- MAVProxy
from tests.interop.conftest import vehicle_process  # noqa: E402, F401  (fixture)
from tests.interop.mavproxy_driver import MavProxy  # noqa: E402


def fly_with_mavproxy(port: int, workdir: Path) -> MavProxy:
    """Connect, arm, ``takeoff 2`` and hover ~2 s of wall time (8 s of vehicle time at --speed 4)."""
    mp = MavProxy(port, workdir)
    try:
        mp.expect(r"Detected vehicle 1:1 on link 0", 15, "heartbeat from sysid 1 compid 1")
        mp.expect(r"Received \d+ parameters", 10, "parameter download")
        mp.command("arm throttle", r"Got COMMAND_ACK: COMPONENT_ARM_DISARM: ACCEPTED", 5, "arm ACK")
        mp.command("takeoff 2", r"Got COMMAND_ACK: NAV_TAKEOFF: ACCEPTED", 5, "takeoff ACK")
        mp.expect(r"AP: Takeoff complete", 10, "takeoff complete")
        mp.idle(2.0)
    finally:
        mp.close()
    return mp


@pytest.mark.timeout(60)
def test_mavproxy_tlog_converts_and_scores(vehicle_process, tmp_path: Path) -> None:  # noqa: ANN001, F811
    from controllers.metrics import hover_score
    from gcs.recorder.reader import columns, read_topics
    from link.frames import ned_to_enu

    vp = vehicle_process()
    try:
        mp = fly_with_mavproxy(vp.port, tmp_path / "mavproxy")
    finally:
        vp.stop()
    tlog_bytes = mp.tlog.read_bytes()
    out = tmp_path / "flight.mcap"
    r = run_gcs(mp.tlog, out)
    assert r.returncode == 0, r.stderr
    stats = TlogStats()
    n_tlog = len(list(iter_tlog(tlog_bytes, stats)))
    assert stats.bytes_skipped <= 300, stats  # at most a partial last record (MAVProxy may be cut off)
    assert n_tlog > 500

    topics = read_topics(out)
    assert len(topics["/mavlink/raw"]) == n_tlog
    assert {o["dir"] for _, _, o in topics["/mavlink/raw"]} == {"rx", "tx"}
    assert all(o["_sysid"] == 1 for _, _, o in topics["/mavlink/HEARTBEAT"])
    assert all(o["_sysid"] == 255 for _, _, o in topics["/gcs/tx/HEARTBEAT"]) and topics["/gcs/tx/HEARTBEAT"]
    tx_cmds = [o["command"] for _, _, o in topics["/gcs/tx/COMMAND_LONG"]]
    assert mav.MAV_CMD_COMPONENT_ARM_DISARM in tx_cmds and mav.MAV_CMD_NAV_TAKEOFF in tx_cmds
    for topic in ("/gcs/location", "/gcs/tf", "/gcs/pose", "/mavlink/ATTITUDE"):
        assert len(topics[topic]) > 20, topic

    lp = columns(topics["/mavlink/LOCAL_POSITION_NED"], ["time_boot_ms", "x", "y", "z"])
    t_s = (lp["time_boot_ms"] - lp["time_boot_ms"][0]) / 1000.0
    pos = ned_to_enu(np.stack([lp["x"], lp["y"], lp["z"]], axis=1))  # (S, 3) ENU m
    assert pos[:, 2].max() > 1.8  # it climbed to about 2 m
    up = t_s[np.nonzero(pos[:, 2] > 1.9)[0][0]]
    objective = tuple(float(v) for v in pos[0, :2]) + (2.0,)
    score = hover_score(t_s, pos, objective, window_s=(up + 0.5, float(t_s[-1])))
    assert all(math.isfinite(v) for v in [score.rms_3d_m, score.max_abs_m, *score.rms_m, *score.mean_abs_m])
    assert score.rms_3d_m < 0.3 and score.window_s[1] - score.window_s[0] > 2.0, score

    try:
        from gcs.analysis import analyse_file  # `gcs analyse`, when present
    except ImportError:
        return
    report = analyse_file(out, objective=objective)
    assert not report.recovered and report.controller is not None and report.controller.law == "astrl"
    assert math.isfinite(report.hover.rms_3d_m) and report.hover.max_abs_m >= score.max_abs_m
    n_rx = sum(o["dir"] == "rx" for _, _, o in topics["/mavlink/raw"])
    sources = report.link.to_dict()["sources"]
    assert [(s["sysid"], s["received"]) for s in sources] == [(1, n_rx)], sources
