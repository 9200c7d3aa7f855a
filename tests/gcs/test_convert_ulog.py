"""``gcs convert IN.ulg OUT.mcap``: PX4 ULogs written by tests/gcs/ulog_writer.py (the field values, log times and
frames of the converted file, the hover score ``gcs analyse`` gives it against one computed from the logged
samples directly), truncated, damaged and bad ULogs; and, when ``PX4_SAMPLES`` names a directory holding
``exp1_px4.ulg`` and ``exp1_px4.mcap`` (PX4's log and our recording of one flight), the two scores of that flight.
"""

from __future__ import annotations

import base64
import contextlib
import io
import json
import math
import os
from collections import Counter, defaultdict
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from jsonschema import Draft202012Validator
from mcap.reader import make_reader

from controllers.metrics import hover_score
from gcs.analysis.report import analyse_file, render_text
from gcs.cli import main as gcs_main
from gcs.convert.ulog import ulog_to_mcap
from gcs.recorder.schemas import message_to_dict
from link.dialect import mav
from link.frames import quaternion_from_euler
from link.profile import px4_mode_name
from tests.cli_main import call_main
from tests.gcs.ulog_writer import ULogWriter

BOOT_UTC_US = 1_765_000_000_000_000  # PX4's boot, Unix µs
UTC_OFFSET_S = 3600  # SDLOG_UTC_OFFSET: boot_time_utc_us carries it, time_ref_utc says how much
F32 = np.float32

LPOS_FIELDS = ["uint64_t timestamp", "float x", "float y", "float z", "float vx", "float vy", "float vz",
               "float heading", "float ref_alt", "bool xy_valid", "bool z_valid", "bool z_global"]
TOPICS: dict[str, list[str]] = {
    "vehicle_local_position": LPOS_FIELDS,
    "vehicle_attitude": ["uint64_t timestamp", "float[4] q"],
    "vehicle_angular_velocity": ["uint64_t timestamp", "float[3] xyz"],
    "vehicle_global_position": ["uint64_t timestamp", "double lat", "double lon", "float alt"],
    "home_position": ["uint64_t timestamp", "double lat", "double lon", "float alt", "float x", "float y", "float z",
                      "float roll", "float pitch", "float yaw", "bool valid_alt", "bool valid_hpos"],
    "vehicle_local_position_setpoint": ["uint64_t timestamp", "float x", "float y", "float z", "float vx",
                                        "float vy", "float vz", "float[3] acceleration", "float yaw",
                                        "float yawspeed"],
    "vehicle_status": ["uint64_t timestamp", "uint8_t arming_state", "uint8_t nav_state", "uint8_t system_type",
                       "uint8_t hil_state", "bool failsafe", "bool pre_flight_checks_pass"],
    "vehicle_control_mode": ["uint64_t timestamp", "bool flag_control_manual_enabled",
                             "bool flag_control_attitude_enabled", "bool flag_control_auto_enabled"],
    "vehicle_land_detected": ["uint64_t timestamp", "bool landed"],
}
#: (boot s, arming_state, nav_state): disarmed loiter, armed takeoff, loiter (the hover), RTL, disarmed.
STATUS = [(0.3, 1, 4), (5.0, 2, 17), (10.0, 2, 4), (36.0, 2, 5), (39.5, 1, 4)]
LONG_TEXT = "\x1b[33m[commander] " + "a message longer than one STATUSTEXT of fifty bytes, " * 2 + "\x1b[0m"


@dataclass
class Flight:
    """What a test ULog holds: the bytes, the writer (data offsets) and the logged position samples."""

    data: bytes
    writer: ULogWriter
    lpos_t_us: np.ndarray
    lpos_ned: np.ndarray  # (S, 3) float32
    euler: tuple[float, float, float]


def position_ned(t_s: np.ndarray) -> np.ndarray:
    """On the ground to 5 s, a climb to NED (1, 1, -1) (ENU (1, 1, 1)) by 10 s, then a hover with a known error."""
    climb = np.clip((t_s - 5.0) / 5.0, 0.0, 1.0)
    err = np.stack([0.05 * np.sin(2 * np.pi * 0.5 * t_s), 0.03 * np.cos(2 * np.pi * 0.3 * t_s),
                    0.02 * np.sin(1.3 * t_s)], axis=1) * (t_s >= 10.0)[:, None]
    return np.stack([climb, climb, -climb], axis=1) + err


def make_flight(rate_hz: float = 50.0, duration_s: float = 40.0, *, clock: str = "info", extra: bool = True,
                sync_every: int = 50) -> Flight:
    """A ULog of a take-off, hover and RTL (``clock``: "info" = boot_time_utc_us, "gps" = only a GPS UTC time,
    "none" = neither)."""
    w = ULogWriter(start_us=250_000)
    for name, fields in TOPICS.items():
        w.topic(name, fields)
    gps_fields = ["uint64_t timestamp", "uint64_t timestamp_sample", "uint64_t time_utc_usec"]
    w.topic("vehicle_gps_position", gps_fields)
    w.info("char[3]", "sys_name", "PX4")
    if clock == "info":
        w.info("uint64_t", "boot_time_utc_us", BOOT_UTC_US + UTC_OFFSET_S * 1_000_000)
        w.info("int32_t", "time_ref_utc", UTC_OFFSET_S)
    w.param("MPC_XY_VEL_MAX", 12.0)
    t_us = np.arange(500_000, int(duration_s * 1e6), int(1e6 / rate_hz), dtype=np.int64)
    ned = position_ned(t_us / 1e6).astype(F32)
    euler = (0.02, -0.03, 1.2)
    q = quaternion_from_euler(*euler)
    status = list(STATUS)
    if clock == "gps":
        w.data("vehicle_gps_position", {"timestamp": 5_000_100, "timestamp_sample": 5_000_000,
                                        "time_utc_usec": BOOT_UTC_US + 5_000_000})
    w.log(6, 300_000, "[logger] Start file log (type: full)")
    for k, t in enumerate(t_us.tolist()):
        ts = t / 1e6
        while status and status[0][0] <= ts:
            t_st, arming, nav = status.pop(0)
            stamp = int(t_st * 1e6)
            w.data("vehicle_status", {"timestamp": stamp, "arming_state": arming, "nav_state": nav, "system_type": 2,
                                      "hil_state": 0, "failsafe": False, "pre_flight_checks_pass": True})
            w.data("vehicle_control_mode", {"timestamp": stamp, "flag_control_manual_enabled": False,
                                            "flag_control_attitude_enabled": True, "flag_control_auto_enabled": True})
            w.data("vehicle_land_detected", {"timestamp": stamp, "landed": arming != 2})
        vx, vy, vz = (float(v) for v in (ned[k] - ned[k - 1]) * rate_hz) if k else (0.0, 0.0, 0.0)
        w.data("vehicle_local_position", {"timestamp": t, "x": ned[k, 0], "y": ned[k, 1], "z": ned[k, 2], "vx": vx,
                                          "vy": vy, "vz": vz, "heading": euler[2], "ref_alt": 60.0, "xy_valid": True,
                                          "z_valid": True, "z_global": True})
        w.data("vehicle_attitude", {"timestamp": t + 100, "q": q})
        if extra:
            w.data("vehicle_angular_velocity", {"timestamp": t + 50, "xyz": (0.01, -0.02, 0.03)})
            w.data("vehicle_global_position", {"timestamp": t + 200, "lat": 37.2939 + ned[k, 0] / 111_000,
                                               "lon": 126.9754, "alt": 60.0 - ned[k, 2]})
            if k % 10 == 0:
                w.data("vehicle_local_position_setpoint", {
                    "timestamp": t + 300, "x": 1.0, "y": 1.0, "z": -1.0, "vx": math.nan, "vy": math.nan, "vz": 0.0,
                    "acceleration": (math.nan, math.nan, math.nan), "yaw": 1.2, "yawspeed": math.nan})
        if extra and k == 5:
            w.data("home_position", {"timestamp": t + 400, "lat": 37.2939, "lon": 126.9754, "alt": 60.0, "x": 0.0,
                                     "y": 0.0, "z": 0.0, "roll": 0.0, "pitch": 0.0, "yaw": 1.2, "valid_alt": True,
                                     "valid_hpos": True})
        if k == 10:
            w.log(4, t, LONG_TEXT)
            w.log_tagged(3, 7, t + 1, "[mavlink] tagged")
        if sync_every and k % sync_every == 0:
            w.sync()
    return Flight(w.to_bytes(), w, t_us, ned, euler)


def read_topics(path: Path) -> dict[str, list[tuple[int, int, dict[str, Any]]]]:
    out: dict[str, list[tuple[int, int, dict[str, Any]]]] = defaultdict(list)
    with open(path, "rb") as f:
        for _s, ch, m in make_reader(f).iter_messages(log_time_order=True):
            out[ch.topic].append((m.log_time, m.publish_time, json.loads(m.data)))
    return out


def convert(tmp_path: Path, capsys: pytest.CaptureFixture[str], data: bytes,
            name: str = "f") -> tuple[int, str, str, Path]:
    src, dst = tmp_path / f"{name}.ulg", tmp_path / f"{name}.mcap"
    src.write_bytes(data)
    code, out, err = call_main(gcs_main, ["convert", src, dst], capsys)
    return code, out, err, dst


def analyse_window(flight: Flight, window: tuple[float, float]) -> float:
    """The hover score computed from the logged samples themselves (ENU, vehicle time from the first sample)."""
    t_s = (flight.lpos_t_us - flight.lpos_t_us[0]) / 1e6
    enu = flight.lpos_ned[:, [1, 0, 2]].astype(float) * np.array([1.0, 1.0, -1.0])
    return hover_score(t_s, enu, (1.0, 1.0, 1.0), window_s=window).rms_3d_m


# ------------------------------------------------------------------------------------------- conversion
@pytest.fixture(scope="module")
def flight() -> Flight:
    return make_flight()


@pytest.fixture(scope="module")
def small() -> Flight:
    """The same flight logged at 10 Hz, for the tests that convert a damaged copy."""
    return make_flight(10.0, 30.0, sync_every=10)


@dataclass
class Converted:
    code: int
    out: str
    err: str
    path: Path
    topics: dict[str, list[tuple[int, int, dict[str, Any]]]]


@pytest.fixture(scope="module")
def converted(flight: Flight, tmp_path_factory: pytest.TempPathFactory) -> Converted:
    """The flight through ``gcs convert`` once for the tests that only read the result."""
    d = tmp_path_factory.mktemp("ulog")
    (d / "f.ulg").write_bytes(flight.data)
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = gcs_main(["convert", str(d / "f.ulg"), str(d / "f.mcap")])
    return Converted(code, out.getvalue(), err.getvalue(), d / "f.mcap", read_topics(d / "f.mcap"))


def test_fields_times_and_frames_match_the_log(flight: Flight, converted: Converted) -> None:
    code, out, err, dst, topics = converted.code, converted.out, converted.err, converted.path, converted.topics
    assert code == 0 and err == "", err
    assert "LOCAL_POSITION_NED 1,975" in out and "vehicle time 0 = PX4 boot 0.500 s" in out
    lpos = topics["/mavlink/LOCAL_POSITION_NED"]
    assert len(lpos) == flight.lpos_t_us.size
    for k in (0, 700, len(lpos) - 1):
        log_ns, pub_ns, obj = lpos[k]
        t = int(flight.lpos_t_us[k])
        assert log_ns == (BOOT_UTC_US + t) * 1000  # boot_time_utc_us less time_ref_utc, + the timestamp
        assert obj["time_boot_ms"] == t // 1000 and pub_ns == t // 1000 * 1_000_000
        assert [obj["x"], obj["y"], obj["z"]] == [float(v) for v in flight.lpos_ned[k]]
        assert (obj["_sysid"], obj["_compid"]) == (1, 1)
    att = topics["/mavlink/ATTITUDE"][-1][2]
    assert [att["roll"], att["pitch"], att["yaw"]] == pytest.approx(flight.euler, abs=1e-6)
    assert [att["rollspeed"], att["pitchspeed"], att["yawspeed"]] == pytest.approx([0.01, -0.02, 0.03], abs=1e-7)
    gpi = topics["/mavlink/GLOBAL_POSITION_INT"][-1][2]
    assert gpi["lon"] == int(126.9754 * 1e7) and gpi["hdg"] == int(math.degrees(1.2) * 100)
    assert gpi["relative_alt"] == pytest.approx(gpi["alt"] - 60_000, abs=1)  # above home
    home = topics["/mavlink/HOME_POSITION"][0][2]
    assert (home["latitude"], home["altitude"]) == (372939000, 60000)
    sp = topics["/mavlink/POSITION_TARGET_LOCAL_NED"][0][2]
    assert sp["type_mask"] == 8 | 16 | 64 | 128 | 256 | 2048 and sp["vx"] is None and sp["z"] == -1.0
    ext = [o["landed_state"] for _l, _p, o in topics["/mavlink/EXTENDED_SYS_STATE"]]
    assert ext[0] == mav.MAV_LANDED_STATE_ON_GROUND and mav.MAV_LANDED_STATE_TAKEOFF not in ext  # no triplet
    texts = [(o["severity"], o["text"], o["id"], o["chunk_seq"]) for _l, _p, o in topics["/mavlink/STATUSTEXT"]]
    assert texts[0] == (6, "[logger] Start file log (type: full)", 0, 0)
    long = [x for x in texts if x[2] == 1]
    assert [x[3] for x in long] == [0, 1, 2] and "".join(x[1] for x in long) == LONG_TEXT[5:-4]  # ANSI removed
    assert all(x[0] == 4 for x in long) and (3, "[mavlink] tagged", 0, 0) in texts
    # every JSON message matches its schema, and /mavlink/raw holds the same messages as frames
    with open(dst, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    schemas = {ch.topic: json.loads(summary.schemas[ch.schema_id].data) for ch in summary.channels.values()}
    for topic, msgs in topics.items():
        if topic.startswith("/mavlink/") and topic != "/mavlink/raw":
            validator = Draft202012Validator(schemas[topic])
            for m in msgs[:50]:
                validator.validate(m[2])
    decoder = mav.MAVLink(None)
    frames = Counter()
    for log_ns, _p, o in topics["/mavlink/raw"]:
        m = decoder.decode(bytearray(base64.b64decode(o["b64"])))
        frames[(log_ns, m.get_type(), m.get_seq())] += 1
        if m.get_type() == "LOCAL_POSITION_NED" and m.time_boot_ms == lpos[700][2]["time_boot_ms"]:
            assert message_to_dict(m, 1, 1, m.get_seq()) == lpos[700][2]
    named = Counter((log_ns, t[len("/mavlink/"):], o["_seq"]) for t, msgs in topics.items()
                    if t.startswith("/mavlink/") and t != "/mavlink/raw" for log_ns, _p, o in msgs)
    assert frames == named


def test_heartbeats_show_the_modes_and_arming_at_1_hz(converted: Converted) -> None:
    beats = converted.topics["/mavlink/HEARTBEAT"]
    modes = []
    for _l, _p, hb in beats:
        state = (px4_mode_name(hb["custom_mode"]), bool(hb["base_mode"] & mav.MAV_MODE_FLAG_SAFETY_ARMED))
        if not modes or modes[-1] != state:
            modes.append(state)
        assert hb["autopilot"] == mav.MAV_AUTOPILOT_PX4 and hb["type"] == 2
    assert modes == [("AUTO.LOITER", False), ("AUTO.TAKEOFF", True), ("AUTO.LOITER", True), ("AUTO.RTL", True),
                     ("AUTO.LOITER", False)]
    gaps = np.diff([lg for lg, _p, _o in beats]) / 1e9
    assert gaps.max() <= 1.0 + 1e-9 and len(beats) >= 39


def test_analyse_scores_the_converted_log_as_the_samples_say(flight: Flight, converted: Converted) -> None:
    dst = converted.path
    window = (11.5, 35.0)
    report = analyse_file(dst, objective=(1.0, 1.0, 1.0), window=window)
    assert report.hover.window_source == "given" and report.t0_boot_s == 0.5  # vehicle time 0 on the boot clock
    assert "vehicle time (0 = boot 0.500 s)" in render_text(report)
    assert report.hover.rms_3d_m == pytest.approx(analyse_window(flight, window), rel=1e-12)
    assert 0.02 < report.hover.rms_3d_m < 0.06  # the hover's known error, not the climb
    whole = analyse_file(dst)  # no events, no WIND_COV: (1, 1, 1) over the whole record, take-off included
    assert whole.hover.window_source == "whole-record" and whole.hover.rms_3d_m > 0.5
    assert [m["mode"] for m in whole.summary.modes][:2] == ["AUTO.LOITER", "AUTO.TAKEOFF"]


@pytest.mark.parametrize("clock", ["gps", "none"])
def test_log_time_without_boot_time_info(clock: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _err, dst = convert(tmp_path, capsys, make_flight(5.0, 12.0, clock=clock, extra=False).data)
    assert code == 0
    log_ns, _pub, obj = read_topics(dst)["/mavlink/LOCAL_POSITION_NED"][0]
    boot = BOOT_UTC_US if clock == "gps" else 0
    assert log_ns == (boot + obj["time_boot_ms"] * 1000) * 1000
    assert ("GPS UTC time" in out) == (clock == "gps") and ("from the Unix epoch" in out) == (clock == "none")


def test_a_topic_without_a_needed_field_is_left_out_and_said(tmp_path: Path,
                                                             capsys: pytest.CaptureFixture[str]) -> None:
    w = ULogWriter()
    w.topic("vehicle_local_position", LPOS_FIELDS)
    w.topic("vehicle_attitude", ["uint64_t timestamp", "float[3] q_old"])
    for k in range(20):
        w.data("vehicle_local_position", dict.fromkeys(f.split()[1] for f in LPOS_FIELDS[1:]) | {
            "timestamp": 100_000 * k, "x": 1.0, "y": 2.0, "z": -3.0, "vx": 0.0, "vy": 0.0, "vz": 0.0,
            "heading": 0.0, "ref_alt": 0.0, "xy_valid": True, "z_valid": True, "z_global": True})
        w.data("vehicle_attitude", {"timestamp": 100_000 * k, "q_old": (0.0, 0.0, 0.0)})
    code, _out, err, dst = convert(tmp_path, capsys, w.to_bytes())
    assert code == 0
    assert "vehicle_attitude not converted: vehicle_attitude has no field 'q[0]'" in err
    topics = read_topics(dst)
    assert len(topics["/mavlink/LOCAL_POSITION_NED"]) == 20 and "/mavlink/ATTITUDE" not in topics


# ------------------------------------------------------------------------------------ damaged and bad ULogs
def test_a_truncated_log_converts_what_was_logged_before_the_cut(small: Flight, tmp_path: Path,
                                                                capsys: pytest.CaptureFixture[str]) -> None:
    ends = small.writer.data_ends
    cut = ends[len(ends) // 2][0] - 5  # inside a data message
    code, _out, err, dst = convert(tmp_path, capsys, small.data[:cut])
    assert code == 0
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("gcs convert: warning: ") and "is truncated" in lines[0]
    assert f"cut off at byte {ends[len(ends) // 2 - 1][0]:,} of {cut:,}" in lines[0]
    kept = sum(1 for end, name in ends if end <= cut and name == "vehicle_local_position")
    assert len(read_topics(dst)["/mavlink/LOCAL_POSITION_NED"]) == kept > 0
    assert analyse_file(dst).hover.rms_3d_m > 0


def test_a_damaged_log_converts_the_rest_and_says_so(small: Flight, tmp_path: Path,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    bad = bytearray(small.data)
    start = small.writer.data_ends[len(small.writer.data_ends) // 3][0]  # where a message starts
    bad[start:start + 300] = bytes(300)
    code, _out, err, dst = convert(tmp_path, capsys, bytes(bad))
    assert code == 0
    lines = err.splitlines()
    assert len(lines) == 1 and "is damaged" in lines[0] and f"the first at byte {start:,}" in lines[0], err
    got = read_topics(dst)["/mavlink/LOCAL_POSITION_NED"]
    logged = {(int(t) // 1000, float(p[0])) for t, p in zip(small.lpos_t_us, small.lpos_ned, strict=True)}
    assert 0 < len(got) < small.lpos_t_us.size
    assert all((o["time_boot_ms"], o["x"]) in logged for _l, _p, o in got)  # nothing made up from the damage


def test_dropouts_are_reported(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    w = ULogWriter()
    w.topic("vehicle_local_position", LPOS_FIELDS)
    row = {f.split()[1]: 0.0 for f in LPOS_FIELDS[1:]}
    w.data("vehicle_local_position", row | {"timestamp": 1_000_000})
    w.dropout(120)
    w.dropout(30)
    w.data("vehicle_local_position", row | {"timestamp": 1_200_000})
    code, _out, err, _dst = convert(tmp_path, capsys, w.to_bytes())
    assert code == 0 and "PX4's logger dropped data 2 time(s), 150 ms in all" in err


def _header_only() -> bytes:
    w = ULogWriter()
    w.topic("vehicle_local_position", LPOS_FIELDS)
    w.info("char[3]", "sys_name", "PX4")
    return w.to_bytes()


@pytest.mark.parametrize(("data", "says"), [
    (b"", "not a ULog (empty file)"),
    (b"ULog\x01", "not a ULog (5 bytes, shorter than the 16-byte file header)"),
    (b"\x89MCAP0\r\n" + bytes(100), "not a ULog (no ULog magic at its start)"),
    (_header_only(), "no sample of any topic it converts"),
    (_header_only()[:40], "no sample of any topic it converts"),
], ids=["empty", "short", "mcap", "no-data", "cut-in-definitions"])
def test_nothing_usable_is_one_error_line_and_exit_2(data: bytes, says: str, tmp_path: Path,
                                                      capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err, dst = convert(tmp_path, capsys, data)
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and err.startswith(f"gcs convert: error: IN {tmp_path / 'f.ulg'}: {says}"), err
    assert not dst.exists()


def test_truncated_at_many_offsets_never_a_traceback(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    made = make_flight(5.0, 15.0, sync_every=10)
    data, boundaries = made.data, set(made.writer.message_ends)
    cuts = sorted(set(np.linspace(0, len(data), 23).astype(int).tolist() + made.writer.message_ends[-3:]))
    for cut in cuts:
        code, _out, err, dst = convert(tmp_path, capsys, data[:cut], name=f"c{cut}")
        lines = err.splitlines()
        if code == 2:
            assert len(lines) == 1 and lines[0].startswith("gcs convert: error: ") and not dst.exists()
        else:
            assert code == 0 and all(ln.startswith("gcs convert: warning: ") for ln in lines), err
            assert (cut in boundaries) == (not lines)  # a cut between two messages cannot be seen
            assert read_topics(dst)


def test_ulog_direction_errors(small: Flight, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    src = tmp_path / "a.ulg"
    src.write_bytes(small.data)
    for argv, says in [([src, tmp_path / "o.tlog"], "a ULog converts to mcap only, not to tlog"),
                       ([tmp_path / "x.mcap", tmp_path / "o.ulg"], "cannot write a ULog"),
                       (["--from", "ulg", src, tmp_path / "o.bin", "--to", "mcap"], None)]:
        code, _out, err = call_main(gcs_main, ["convert", *argv], capsys)
        if says is None:
            assert code == 0 and (tmp_path / "o.bin").exists()
        else:
            assert code == 2 and err.count("\n") == 1 and says in err, err


def test_result_counts(small: Flight, tmp_path: Path) -> None:
    (tmp_path / "a.ulg").write_bytes(small.data)
    r = ulog_to_mcap(tmp_path / "a.ulg", tmp_path / "a.mcap")
    assert r.counts["LOCAL_POSITION_NED"] == small.lpos_t_us.size == r.counts["ATTITUDE"]
    assert r.t0_boot_s == 0.5 and r.clock.source == "boot_time_utc_us" and r.clock.boot_utc_us == BOOT_UTC_US
    assert not r.loss.truncated and not r.loss.damaged and r.loss.dropouts == 0


# ------------------------------------------------------------------------ the real flight (PX4 v1.18 SITL)
SAMPLES = Path(os.environ.get("PX4_SAMPLES", "/nonexistent"))


@pytest.mark.skipif(not (SAMPLES / "exp1_px4.ulg").is_file() or not (SAMPLES / "exp1_px4.mcap").is_file(),
                    reason="set PX4_SAMPLES to a directory with exp1_px4.ulg and exp1_px4.mcap (one PX4 flight)")
def test_real_flight_scores_agree_from_either_log(tmp_path: Path) -> None:
    r = ulog_to_mcap(SAMPLES / "exp1_px4.ulg", tmp_path / "px4.mcap")
    recorded = analyse_file(SAMPLES / "exp1_px4.mcap", objective=(1.0, 1.0, 1.0))
    assert recorded.hover.window_source == "gust"
    assert r.t0_boot_s is not None and recorded.t0_boot_s is not None
    window = tuple(t + recorded.t0_boot_s - r.t0_boot_s for t in recorded.hover.window_s)  # the same boot-time window
    converted = analyse_file(tmp_path / "px4.mcap", objective=(1.0, 1.0, 1.0), window=window)
    print(f"rms_3d_m recorded {recorded.hover.rms_3d_m:.6f}, from the ULog {converted.hover.rms_3d_m:.6f}")
    assert converted.hover.rms_3d_m == pytest.approx(recorded.hover.rms_3d_m, abs=1e-3)
    # the recording's LOCAL_POSITION_NED samples are the ULog's, field for field
    rec = {o["time_boot_ms"]: o for _l, _p, o in read_topics(SAMPLES / "exp1_px4.mcap")["/mavlink/LOCAL_POSITION_NED"]
           if o["_compid"] == 1}
    conv = {o["time_boot_ms"]: o for _l, _p, o in read_topics(tmp_path / "px4.mcap")["/mavlink/LOCAL_POSITION_NED"]}
    assert set(rec) <= set(conv)
    assert all(rec[t][f] == conv[t][f] for t in rec for f in ("x", "y", "z", "vx", "vy", "vz"))
