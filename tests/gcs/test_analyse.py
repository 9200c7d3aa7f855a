"""``gcs analyse``: known-answer hover scores on synthetic MCAP flights, controller, tracking, link and
summary figures, truncated files, bad input through the real console script, the JSON structure."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from gcs.analysis import NoPositionError, WindowError, analyse_file, load_flight, score_hover
from gcs.analysis.cli import parse_objective, parse_window
from gcs.analysis.link import lost_count
from gcs.analysis.report import render_text
from gcs.analysis.tracking import segment_distance
from gcs.cli import main as gcs_main
from gcs.recorder import Recorder
from gcs.recorder.reader import read_filtered, read_recording, read_topics
from link.codec import Codec
from link.dialect import mav
from link.frames import euler_ned_to_enu
from tests.cli_main import call_main
from tests.gcs.analyse_logs import LOITER, MISSION_MODE, RATE_HZ, T0_NS, SynthFlight, constant, write_flight

GCS = Path(sys.executable).parent / "gcs"
OBJ = (1.0, 1.0, 1.0)
GUST_WINDOW = (10.0, 29.98)  # first/last 50 Hz sample whose latest 10 Hz wind sample is in [10, 30) s


def _grid(t0: float, t1: float) -> np.ndarray:
    k = np.arange(round(t0 * RATE_HZ), round(t1 * RATE_HZ) + 1)
    return k / RATE_HZ


@pytest.fixture(scope="module")
def offset_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("an") / "offset.mcap"
    return write_flight(path, SynthFlight(pos=constant((0.03, -0.04, 0.0)), objectives=[(5.0, 5.0, 5.0), OBJ]))


# ------------------------------------------------------------------ hover score, known answers

def test_constant_offset_scores_exactly_over_the_gust(offset_log: Path) -> None:
    h = score_hover(offset_log)
    np.testing.assert_allclose(h["window_s"], GUST_WINDOW, atol=1e-9)
    assert h["window_source"] == "gust"
    assert h["objective_enu_m"] == list(OBJ)  # the LAST objective event, not the first (5, 5, 5)
    np.testing.assert_allclose(h["rms_3d_m"], 0.05, rtol=1e-5)
    np.testing.assert_allclose(h["rms_m"], [0.03, 0.04, 0.0], atol=1e-6)
    np.testing.assert_allclose(h["mean_abs_m"], [0.03, 0.04, 0.0], atol=1e-6)
    np.testing.assert_allclose([h["max_abs_m"], h["steady_state_m"]], [0.05, 0.05], rtol=1e-5)
    assert h["time_to_within_0p1_s"] == 0.0 and h["fraction_within_0p1"] == 1.0


def test_objective_and_window_overrides(offset_log: Path) -> None:
    h = score_hover(offset_log, objective=(1.03, 0.96, 1.0), window=(2.0, 4.0))
    np.testing.assert_allclose(h["rms_3d_m"], 0.0, atol=1e-6)
    assert h["window_s"] == [2.0, 4.0] and h["objective_enu_m"] == [1.03, 0.96, 1.0]
    assert h["window_source"] == "given"


def test_sinusoid_rms_mean_and_band(tmp_path: Path) -> None:
    a, f_hz = 0.2, 0.5

    def pos(t: np.ndarray) -> np.ndarray:
        return np.stack([1.0 + a * np.sin(2 * np.pi * f_hz * t), np.ones_like(t), np.ones_like(t)], axis=1)

    h = score_hover(write_flight(tmp_path / "sin.mcap", SynthFlight(pos=pos)))
    np.testing.assert_allclose(h["window_s"], GUST_WINDOW, atol=1e-9)
    np.testing.assert_allclose(h["rms_m"][0], a / math.sqrt(2), rtol=2e-3)
    np.testing.assert_allclose(h["mean_abs_m"][0], 2 * a / math.pi, rtol=3e-3)
    np.testing.assert_allclose(h["max_abs_m"], a, rtol=1e-5)
    np.testing.assert_allclose(h["fraction_within_0p1"], 1 / 3, atol=0.01)  # |sin| <= 1/2 a third of the time
    np.testing.assert_allclose(h["steady_state_m"], 2 * a / math.pi, rtol=0.01)  # 5 s = 2.5 periods
    # |e| <= 0.1 m once t is within 1/6 s of a whole second; the window ends inside from 29.84 s on
    np.testing.assert_allclose(h["time_to_within_0p1_s"], 29.84 - 10.0, atol=1e-9)


def test_step_settles_at_the_step(tmp_path: Path) -> None:
    def pos(t: np.ndarray) -> np.ndarray:
        return np.stack([np.ones_like(t), np.ones_like(t), np.where(t < 15.0, 1.5, 1.0)], axis=1)

    path = write_flight(tmp_path / "step.mcap", SynthFlight(pos=pos, gust_s=None))
    h = score_hover(path, window=(10.0, 30.0))
    t = _grid(10.0, 30.0)
    e = np.where(t < 15.0, 0.5, 0.0)
    np.testing.assert_allclose(h["time_to_within_0p1_s"], 5.0, atol=1e-9)
    np.testing.assert_allclose(h["rms_3d_m"], np.sqrt(np.mean(e**2)), rtol=1e-6)
    np.testing.assert_allclose(h["fraction_within_0p1"], np.mean(e <= 0.1), rtol=1e-12)
    np.testing.assert_allclose([h["max_abs_m"], h["steady_state_m"]], [0.5, 0.0], atol=1e-6)
    whole = score_hover(path)  # no gust in the file: the whole record, and no objective event: (1, 1, 1)
    assert whole["window_s"] == [0.0, 40.0] and whole["objective_enu_m"] == [1.0, 1.0, 1.0]
    assert whole["window_source"] == "whole-record" and h["window_source"] == "given"


def test_time_base_is_vehicle_boot_time_not_receive_time(offset_log: Path) -> None:
    fl = load_flight(offset_log)
    assert fl.t0_boot_s == 5.0 and fl.pos_t_s[0] == 0.0
    np.testing.assert_allclose(np.diff(fl.pos_t_s), 1 / RATE_HZ, atol=1e-9)
    np.testing.assert_allclose(fl.to_vehicle_time([T0_NS + 1_000_000 + 2_000_000_000]), [2.0], atol=1e-9)


# ------------------------------------------------------------------ controller, tracking, link, summary

def _ctl(t: float) -> list[float]:
    u2 = 0.01 if int(t * RATE_HZ + 1e-6) % 2 else -0.01  # flips every sample: 0.02 N per 0.02 s = 1 N/s
    e = [0.1 * math.sin(t + i) for i in range(6)]
    edot = [0.1 * math.cos(t + i) for i in range(6)]
    sigma = [c * a + b for c, a, b in zip((2.0, 2.0, 3.0, 5.0, 5.0, 6.0), e, edot, strict=True)]
    return [0.6, u2, 0.0, 0.0] + sigma + e + edot + [1.0] * 6 + [0.0] * 6 + [0.0, 0.0, 0.0, 2.0]


def test_controller_chatter_and_slopes(tmp_path: Path) -> None:
    path = write_flight(tmp_path / "ctl.mcap", SynthFlight(pos=constant((0, 0, 0)), ctl=_ctl,
                                                           params={"STA_C_X": 0.8}))
    c = analyse_file(path).controller
    assert c is not None and c.law == "astrl"
    np.testing.assert_allclose(c.chatter_index, [0.0, 1.0, 0.0, 0.0], atol=1e-6)
    assert c.slope_source == {"x": "params", "y": "ctl", "z": "ctl", "roll": "ctl", "pitch": "ctl", "yaw": "ctl"}
    np.testing.assert_allclose([c.slopes[k] for k in ("x", "y", "z", "roll", "yaw")], [0.8, 2, 3, 5, 6], rtol=1e-4)


def test_tracking_cross_track_per_leg(tmp_path: Path) -> None:
    pts = [(0.0, 0.0, 1.0), (4.0, 0.0, 1.0), (4.0, 4.0, 1.0)]

    def pos(t: np.ndarray) -> np.ndarray:  # leg 1: along east 0.1 m north of it; leg 2: along north 0.2 m east
        leg1 = np.stack([0.2 * t, np.full_like(t, 0.1), np.ones_like(t)], axis=1)
        leg2 = np.stack([np.full_like(t, 4.2), 0.2 * (t - 20.0), np.ones_like(t)], axis=1)
        return np.where((t < 20.0)[:, None], leg1, leg2)

    fl = SynthFlight(pos=pos, gust_s=None, mission_local_ned=pts, modes=lambda t: (MISSION_MODE, True),
                     mission_current=lambda t: 1 if t < 20.0 else 2)
    tr = analyse_file(write_flight(tmp_path / "mission.mcap", fl)).to_dict()["tracking"]
    legs = tr["legs"]
    assert [(leg["from_seq"], leg["to_seq"]) for leg in legs] == [(0, 1), (1, 2)]
    np.testing.assert_allclose([legs[0]["rms_m"], legs[0]["max_m"]], [0.1, 0.1], atol=1e-5)
    np.testing.assert_allclose([legs[1]["rms_m"], legs[1]["max_m"]], [0.2, 0.2], atol=1e-5)
    np.testing.assert_allclose(legs[1]["to_enu_m"], [4.0, 4.0, 1.0], atol=1e-9)
    np.testing.assert_allclose(tr["max_m"], 0.2, atol=1e-5)


def test_segment_distance_clamps_to_the_ends() -> None:
    p = np.array([[1.0, 1.0, 0.0], [-3.0, 0.0, 0.0], [7.0, 4.0, 0.0]])
    np.testing.assert_allclose(segment_distance(p, np.zeros(3), np.array([4.0, 0.0, 0.0])), [1.0, 3.0, 5.0])


def test_link_loss_rates_and_modes(tmp_path: Path) -> None:
    modes = lambda t: (LOITER, False) if t < 5 else ((MISSION_MODE, True) if t < 20 else (LOITER, True))  # noqa: E731
    path = write_flight(tmp_path / "lossy.mcap", SynthFlight(pos=constant((0, 0, 0)), drop_every=10, modes=modes,
                                                             duration_s=30.0))
    r = analyse_file(path).to_dict()
    (src,) = r["link"]["sources"]
    sent = 30 * RATE_HZ + 1
    n_sent = 2 * sent + (30 * 10 + 1) + 31  # LPOS + ATTITUDE, WIND_COV 10 Hz, HEARTBEAT 1 Hz
    assert (src["sysid"], src["compid"]) == (1, 1)
    assert src["lost"] == n_sent // 10 and src["received"] == n_sent - n_sent // 10
    np.testing.assert_allclose(r["link"]["messages"]["HEARTBEAT"]["rate_hz"], 31 / 30.0 * 0.9, rtol=0.08)
    assert [(m["mode"], m["armed"]) for m in r["summary"]["modes"]] == [
        ("AUTO.LOITER", False), ("AUTO.MISSION", True), ("AUTO.LOITER", True)]
    np.testing.assert_allclose([m["t_s"] for m in r["summary"]["modes"]], [0.0, 5.0, 20.0], atol=1.01)
    np.testing.assert_allclose(r["summary"]["duration_s"], 30.0, atol=1e-9)


def test_lost_count_rule() -> None:
    # 252 and 254..0 lost; the duplicate 2 is not; the late 1 takes its loss back (it was not lost after all)
    assert lost_count(np.array([250, 251, 253, 2, 2, 1, 3])) == 1 + 4 - 1


def test_attitude_is_converted_like_link_frames(offset_log: Path) -> None:
    from gcs.analysis.load import attitude_enu

    _t, rpy = attitude_enu(load_flight(offset_log))
    np.testing.assert_allclose(rpy[0], euler_ned_to_enu(0.1, -0.2, 0.3), atol=1e-6)


# ------------------------------------------------------------------ reading: truncated, filtered

def test_read_recording_reports_recovery(offset_log: Path, tmp_path: Path) -> None:
    topics, recovered = read_recording(offset_log)
    assert not recovered and topics == read_topics(offset_log)
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(offset_log.read_bytes()[: offset_log.stat().st_size // 2])
    part, recovered = read_recording(cut)
    assert recovered and part.keys() <= topics.keys()
    for topic, msgs in part.items():
        assert msgs == topics[topic][:len(msgs)]
    rec = read_filtered(cut, topics={"/mavlink/LOCAL_POSITION_NED"})
    assert set(rec.topics) == {"/mavlink/LOCAL_POSITION_NED"} and rec.recovered
    assert 0.3 * rec.file_bytes < rec.bytes_read <= rec.file_bytes


# ------------------------------------------------------------------ the console script

def _gcs(*args: str | Path, timeout: float = 60) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(GCS), "analyse", *map(str, args)], capture_output=True, text=True, timeout=timeout)


def _no_position_log(path: Path) -> Path:
    vehicle, gcs = Codec(sysid=1, compid=1), Codec(sysid=255, compid=190)
    with Recorder(path) as rec:
        for k in range(20):
            hb = mav.MAVLink_heartbeat_message(2, 12, 0x81, LOITER, 4, 3)
            for fr in gcs.decode(vehicle.encode(hb)):
                rec.record_rx(fr, T0_NS + k * 10**9)
    return path


def test_bad_input_one_line_exit_2(offset_log: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """In-process through gcs.cli.main; test_bad_files.py runs the console script on bad files."""
    text = tmp_path / "notes.mcap"
    text.write_text("this is not an MCAP file\n")
    empty = tmp_path / "empty.mcap"
    empty.write_bytes(b"")
    cases = {
        "missing": ([tmp_path / "nope.mcap"], "no such file"),
        "not mcap": ([text], "not an MCAP file"),
        "empty": ([empty], "not an MCAP file"),
        "no position": ([_no_position_log(tmp_path / "hb.mcap")], "no position data"),
        "objective": ([offset_log, "--objective", "1,2"], "--objective"),
        "objective nan": ([offset_log, "--objective", "1,nan,2"], "--objective"),
        "window": ([offset_log, "--window", "5:3"], "--window"),
        "window text": ([offset_log, "--window", "a:b"], "--window"),
        "window outside": ([offset_log, "--window", "1000:2000"], "outside the flight"),
    }
    for name, (args, needle) in cases.items():
        code, out, err = call_main(gcs_main, ["analyse", *args], capsys)
        lines = err.splitlines()
        assert code == 2, (name, code, err)
        assert len(lines) == 1 and needle in lines[0], (name, err)
        assert "Traceback" not in err and out == "", name


def test_option_parsers_and_window_check(offset_log: Path) -> None:
    from gcs.analysis.hover import check_window

    assert parse_objective("1,-2.5,3e-1") == (1.0, -2.5, 0.3)
    assert parse_window("0.5:20") == (0.5, 20.0)
    fl = load_flight(offset_log)
    assert check_window(fl, (-10.0, 0.5)) == (-10.0, 0.5)  # overlaps the flight's start: accepted
    with pytest.raises(WindowError, match="outside the flight"):
        check_window(fl, (-10.0, -5.0))


def test_json_structure_matches_the_api(offset_log: Path, tmp_path: Path) -> None:
    r = _gcs(offset_log, offset_log, "--json", "-")
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    assert list(doc) == ["files"] and len(doc["files"]) == 2
    f = doc["files"][0]
    assert list(f) == ["path", "recovered", "clock_restarts", "messages", "bytes_read", "file_bytes", "hover",
                       "controller", "tracking", "link", "summary",
                       "skipped_messages", "bogus_timestamps", "t0_boot_s", "signing",
                       "segments"]  # new keys after the old ones
    assert set(f["hover"]) == {"objective_enu_m", "window_s", "rms_3d_m", "rms_m", "mean_abs_m", "max_abs_m",
                               "steady_state_m", "time_to_within_0p1_s", "fraction_within_0p1", "window_source"}
    assert f["path"] == str(offset_log) and f["recovered"] is False and f["controller"] is None
    assert f["tracking"] is None and set(f["link"]) == {"sources", "messages", "gaps", "gap_threshold_s", "span_s",
                                                        "longest_silence_s"}
    assert set(f["link"]["sources"][0]) == {"sysid", "compid", "received", "lost", "loss_fraction", "bursts",
                                            "longest_burst", "longest_silence_s", "duplicates", "late", "rate_hz"}
    assert set(f["summary"]) == {"duration_s", "log_duration_s", "modes", "events", "heartbeat_gaps", "lost_after_s"}
    assert f["skipped_messages"] == {} and f["bogus_timestamps"] == 0
    api = json.loads(json.dumps(analyse_file(offset_log).to_dict()))
    assert f == api
    assert f["messages"] == sum(1 for _ in _iter_all(offset_log))
    out = tmp_path / "r.json"
    r2 = _gcs(offset_log, "--json", out)
    assert r2.returncode == 0 and "hover score" in r2.stdout and json.loads(out.read_text())["files"][0] == api


def _iter_all(path: Path) -> object:
    from mcap.reader import make_reader

    with open(path, "rb") as fh:
        yield from make_reader(fh).iter_messages(log_time_order=False)


def test_no_position_raises_in_the_api(tmp_path: Path) -> None:
    with pytest.raises(NoPositionError):
        analyse_file(_no_position_log(tmp_path / "hb.mcap"))


def test_gust_window_from_wind_sent_by_another_component(tmp_path: Path) -> None:
    """Under HIL the bridge (compid 25), not the autopilot (compid 1), streams WIND_COV: its gust still
    sets the window (docs/architecture.md: the wind comes from whichever component knows it)."""
    path = write_flight(tmp_path / "hil.mcap", SynthFlight(pos=constant((0.05, 0.0, 0.0)), wind_compid=25))
    h = score_hover(path)
    np.testing.assert_allclose(h["window_s"], GUST_WINDOW, atol=1e-9)


def test_a_clock_restart_mid_file_scores_the_part_after_it(tmp_path: Path) -> None:
    """The vehicle's clock goes back mid-recording (a reboot, a restarted HIL simulator): the two time bases
    would interleave; what was received after the last restart is analysed, and the report says so."""
    def pos(t: np.ndarray) -> np.ndarray:
        return np.where((t < 5.0)[:, None], [[0.5, 0.0, 0.0]], [[0.02, 0.0, 0.0]]) + np.array(OBJ)

    path = write_flight(tmp_path / "reboot.mcap", SynthFlight(pos=pos, restart_s=5.0, objectives=[OBJ]))
    report = analyse_file(path)
    assert report.clock_restarts == 1 and report.to_dict()["clock_restarts"] == 1
    np.testing.assert_allclose(report.hover.window_s, (GUST_WINDOW[0] - 5.0, GUST_WINDOW[1] - 5.0), atol=0.05)
    assert report.hover.rms_3d_m == pytest.approx(0.02, abs=1e-3)  # none of the 0.5 m before the restart
    assert report.summary.duration_s == pytest.approx(35.0, abs=0.1)
    assert "clock restarted" in render_text(report)
    assert analyse_file(write_flight(tmp_path / "plain.mcap", SynthFlight(pos=constant((0, 0, 0))))).clock_restarts == 0
