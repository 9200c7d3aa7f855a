"""``gcs experiment`` end to end through the console script, against real ``sim-vehicle`` processes.

* two laws with a short gust: every MCAP exists, reads back with the mcap library, scores with the offline
  analysis exactly as the JSON says, the printed table agrees with the JSON, CTL shows the law that was set,
  and the figures are PNGs;
* bad arguments: exit 2, exactly one stderr line, no traceback, nothing flown;
* a flight that cannot settle is reported failed (exit 1) and its file still reads back;
* ``--connect``: two laws flown one after the other on one already running vehicle;
* Ctrl+C (SIGINT) mid-gust: the command exits within a bound, its vehicle process is gone, the partial
  recording reads back.

Loopback only, free ports, every wait bounded, every process stopped.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import math
import os
import queue
import re
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from gcs.analysis import analyse_file
from gcs.cli import main as gcs_main
from gcs.recorder import read_topics
from tests.cli_main import call_main
from tests.interop.conftest import BIN, free_port

GCS = Path(sys.executable).parent / "gcs"
HOVER_KEYS = {"objective_enu_m", "window_s", "rms_3d_m", "rms_m", "mean_abs_m", "max_abs_m", "steady_state_m",
              "time_to_within_0p1_s", "fraction_within_0p1", "window_source"}
LAW_INDEX = {"csmc": 0, "tsta": 1, "astrl": 2, "pid": 3}
OBJECTIVE = (0.8, 1.2, 1.1)
DURATION_S = 3.0


@dataclass
class Run:
    proc: subprocess.CompletedProcess[str]
    out: Path
    json_path: Path
    plot: Path


def _gcs(*args: str | Path, timeout: float = 120.0, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(GCS), "experiment", *map(str, args)], capture_output=True, text=True,
                          timeout=timeout, cwd=cwd)


def _pid_alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError, IndexError):
        return False
    return state != "Z"


def _started_pids(stderr: str) -> list[int]:
    return [int(m) for m in re.findall(r"sim-vehicle pid (\d+)", stderr)]


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> Run:
    d = tmp_path_factory.mktemp("experiment")
    out, js, png = d / "out", d / "result.json", d / "png"
    proc = _gcs("--laws", "astrl,csmc", "--objective", ",".join(map(str, OBJECTIVE)), "--gust", "3:5",
                "--duration", DURATION_S, "--speed", "10", "--seed", "1", "--out", out, "--json", js, "--plot", png)
    return Run(proc, out, js, png)


def _table_rows(stdout: str) -> dict[str, list[str]]:
    lines = stdout.splitlines()
    head = lines.index(next(line for line in lines if line.startswith("law ")))
    assert lines[head].split()[1] == "rms_3d_m" and "fraction_within_0p1" in lines[head]
    rows = {}
    for line in lines[head + 1:]:
        tok = line.split()
        if tok and tok[0] in LAW_INDEX:
            rows[tok[0]] = tok[1:]
    return rows


@pytest.mark.timeout(150)
def test_two_laws_fly_record_score_and_agree(run: Run) -> None:
    p = run.proc
    assert p.returncode == 0, p.stdout + p.stderr
    assert "Traceback" not in p.stderr
    doc = json.loads(run.json_path.read_text())
    assert list(doc["laws"]) == ["astrl", "csmc"]
    assert doc["objective_enu_m"] == list(OBJECTIVE) and doc["duration_s"] == DURATION_S
    assert doc["gust"] == {"min_m_s": 3.0, "max_m_s": 5.0, "from_deg": 225.0, "duration_s": DURATION_S}
    assert doc["speed"] == 10.0 and doc["seed"] == 1 and doc["preset"] == "default" and doc["connect"] is None
    rows = _table_rows(p.stdout)
    assert set(rows) == {"astrl", "csmc"}
    for law, entry in doc["laws"].items():
        assert entry["status"] == "ok" and entry["error"] is None and entry["law_set"] is True
        path = Path(entry["file"])
        assert path == run.out / f"{law}.mcap" and path.is_file()
        # the mcap library reads it as a finished file (summary present)
        from mcap.reader import make_reader

        with path.open("rb") as f:
            reader = make_reader(f)
            summary = reader.get_summary()
            assert summary is not None and summary.statistics is not None
            assert summary.statistics.message_count > 2000
            topics = {ch.topic for ch in summary.channels.values()}
        assert {"/mavlink/LOCAL_POSITION_NED", "/mavlink/WIND_COV", "/gcs/events", "/mavlink/raw"} <= topics
        # scored by the offline analysis exactly as the JSON says
        h = entry["hover"]
        assert set(h) == HOVER_KEYS
        report = analyse_file(path)
        ref = report.to_dict()["hover"]
        for k in HOVER_KEYS:
            if isinstance(ref[k], list):
                np.testing.assert_allclose(h[k], ref[k], rtol=1e-12, err_msg=k)
            elif ref[k] is None:
                assert h[k] is None
            else:
                assert h[k] == pytest.approx(ref[k], rel=1e-12), k
        assert h["objective_enu_m"] == list(OBJECTIVE)  # from the objective event in /gcs/events
        t0, t1 = h["window_s"]
        assert DURATION_S - 0.3 < t1 - t0 <= DURATION_S + 0.15, h["window_s"]  # the gust, from WIND_COV
        assert 0.0 < h["rms_3d_m"] < 0.5 and h["max_abs_m"] >= h["rms_3d_m"] and 0.0 <= h["fraction_within_0p1"] <= 1
        assert report.controller is not None and report.controller.law == law  # CTL[37]: CTL_LAW took effect
        tl = entry["timeline_s"]
        assert (tl["armed"] < tl["airborne"] <= tl["goto"] < tl["settled"] <= tl["gust_start"] < tl["land"]
                < tl["landed"])
        assert tl["settled"] - tl["goto"] >= 2.0  # the 2 s settle hold
        assert abs(tl["gust_start"] - t0) < 0.5
        # the printed table says the same numbers
        cells = rows[law]
        assert len(cells) == 8, cells
        want = [h["rms_3d_m"], *h["mean_abs_m"], h["max_abs_m"], h["steady_state_m"]]
        for got, w in zip(cells[:6], want, strict=True):
            assert abs(float(got) - w) <= 0.5e-4 + 1e-12, (law, cells, want)
        t_in = h["time_to_within_0p1_s"]
        assert (cells[6] == "-") if t_in is None else abs(float(cells[6]) - t_in) <= 0.005 + 1e-12
        assert abs(float(cells[7]) - h["fraction_within_0p1"]) <= 0.0005 + 1e-12
        topics_read = read_topics(path)
        kinds = [o["kind"] for _, _, o in topics_read["/gcs/events"]]
        assert kinds.index("law") < kinds.index("objective") < kinds.index("gust")
        # the redundant streams were turned off for the flight; the needed ones kept their rates
        n_pos = len(topics_read["/mavlink/LOCAL_POSITION_NED"])
        assert len(topics_read.get("/mavlink/ATTITUDE_TARGET", [])) < 0.05 * n_pos
        assert len(topics_read.get("/mavlink/NAMED_VALUE_FLOAT", [])) < 0.05 * n_pos
        assert len(topics_read["/mavlink/ATTITUDE"]) > 0.5 * n_pos
        assert entry["link"]["received"] > 1000 and entry["warnings"] == []
    best = min(doc["laws"], key=lambda k: doc["laws"][k]["hover"]["rms_3d_m"])
    assert doc["best_law"] == best and f"lowest rms_3d_m: {best}" in p.stdout
    # progress: every phase of every law, in order, on stderr
    for law in ("astrl", "csmc"):
        phases = re.findall(rf"\[{law}\] (\w+)", p.stderr)
        assert phases == ["start", "connect", "law", "arm", "takeoff", "goto", "settle", "settle", "gust", "land",
                          "ok"], phases
    for pid in _started_pids(p.stderr):
        assert not _pid_alive(pid)


@pytest.mark.timeout(150)
def test_plots_are_pngs(run: Run) -> None:
    assert run.proc.returncode == 0, run.proc.stderr
    names = sorted(q.name for q in run.plot.iterdir())
    assert names == ["fig12_track_xy.png", "fig13_hover_error.png", "fig13_position_attitude.png"]
    for q in run.plot.iterdir():
        head = q.read_bytes()[:24]
        assert head[:8] == b"\x89PNG\r\n\x1a\n" and int.from_bytes(head[16:20], "big") >= 1000
        assert q.stat().st_size > 30_000


@pytest.mark.parametrize("args", [
    ["--laws", "astrl,foo"],
    ["--laws", "astrl,astrl"],
    ["--objective", "1,1"],
    ["--objective", "1,1,nan"],
    ["--objective", "1,1,0"],
    ["--gust", "5:3"],
    ["--gust", "3"],
    ["--duration", "0"],
    ["--duration", "-2"],
    ["--speed", "0"],
    ["--speed", "fast"],
    ["--seed", "-1"],
    ["--connect", "bogus://x"],
    ["--connect", "udpin://127.0.0.1:9", "--speed", "3"],  # not silently ignored
    ["--connect", "udpin://127.0.0.1:9", "--seed", "1"],
    ["--connect", "udpin://127.0.0.1:9", "--preset", "default"],  # the connected vehicle flies its own gains
    ["--preset", "{file}"],  # an existing file that is not JSON
    ["--preset", "{tmp}"],  # a directory
    ["--preset", "{array}"],  # JSON, but not an object
    ["--preset", ""],
    ["--out", "{file}/sub"],
    ["--json", "{tmp}/missing/r.json"],
    ["--signing-key", "{tmp}/no-such-key"],
    ["--signing-key", "{file}"],  # readable by others (and not a key)
    ["--signing-key", "{tmp}"],
    ["--signing-passphrase", ""],
    ["--signing-passphrase", "x", "--signing-key", "{file}"],
])
@pytest.mark.timeout(30)
def test_bad_arguments_exit_2_with_one_line(args: list[str], tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    """In-process through gcs.cli.main (no vehicle may start: the test may not spawn anything)."""
    blocker = tmp_path / "plainfile"
    blocker.write_text("x")
    (tmp_path / "array.json").write_text("[]")
    argv = [a.format(file=blocker, tmp=tmp_path, array=tmp_path / "array.json") for a in args]
    if "--out" not in args:
        argv += ["--out", str(tmp_path / "out")]
    monkeypatch.chdir(tmp_path)
    code, out, err = call_main(gcs_main, ["experiment", *argv], capsys)
    assert code == 2, (code, out, err)
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("gcs experiment: error: "), err
    assert "Traceback" not in err and out == ""
    assert "sim-vehicle pid" not in err
    assert not list(tmp_path.rglob("*.mcap"))


def _astrl_l_in_flight(path: Path, timeline: dict[str, float]) -> np.ndarray:
    """ASTRL's adaptive factors L(σ) (CTL[22:28]) of every CTL sample between airborne and land."""
    ctl = [o for _, _, o in read_topics(path)["/mavlink/DEBUG_FLOAT_ARRAY"] if o["name"] == "CTL"]
    t0, t1 = timeline["airborne"], timeline["land"]
    rows = [o["data"][22:28] for o in ctl if t0 <= o["time_usec"] / 1e6 <= t1 and o["data"][37] == LAW_INDEX["astrl"]]
    assert len(rows) > 100, len(rows)
    return np.array(rows, dtype=float)


@pytest.mark.timeout(150)
def test_a_preset_file_reaches_every_vehicle_started(run: Run, tmp_path: Path) -> None:
    """--preset FILE (relative here): the vehicle gets it as an absolute path and flies it. The file's ASTRL alpha
    0.95 bounds L(σ) = α + (1 − α)·exp(−|σ|^β) from below by 0.95 in the whole flight; with default's 0.5 (the
    module's run, same law) it goes well below."""
    (tmp_path / "tuned.json").write_text(json.dumps({"format": "astrl-preset/1", "name": "alpha", "airframe": "mambo",
                                                     "tuned": {}, "laws": {"astrl": {"alpha": 0.95}}}))
    p = _gcs("--laws", "astrl", "--duration", "1", "--speed", "10", "--preset", "tuned.json", "--out", "o",
             "--json", "r.json", cwd=tmp_path, timeout=100)
    assert p.returncode == 0, p.stdout + p.stderr
    doc = json.loads((tmp_path / "r.json").read_text())
    assert doc["preset"] == str((tmp_path / "tuned.json").resolve()) and doc["laws"]["astrl"]["status"] == "ok"
    entry = doc["laws"]["astrl"]
    tuned = _astrl_l_in_flight(tmp_path / entry["file"], entry["timeline_s"])
    assert tuned.min() >= 0.95 - 1e-6, tuned.min()
    default = json.loads(run.json_path.read_text())["laws"]["astrl"]
    assert _astrl_l_in_flight(Path(default["file"]), default["timeline_s"]).min() < 0.9
    for pid in _started_pids(p.stderr):
        assert not _pid_alive(pid)


@pytest.mark.parametrize(("preset", "message"), [
    ("nosuch", "argument --preset: unknown preset 'nosuch'; choose from"),  # not a file: a name, unknown
    ("{bad}", "argument --preset: preset file {bad}: astrl: unknown gain field(s) k9"),  # JSON gcs cannot judge
])
@pytest.mark.timeout(60)
def test_a_preset_the_vehicle_refuses_is_one_error_line_and_exit_2(preset: str, message: str,
                                                                   tmp_path: Path) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"laws": {"astrl": {"k9": 1.0}}}))
    out = tmp_path / "o"
    p = _gcs("--laws", "astrl,csmc", "--preset", preset.format(bad=bad), "--out", out, "--json", tmp_path / "r.json",
             timeout=50)
    assert p.returncode == 2, p.stdout + p.stderr
    assert "Traceback" not in p.stderr and p.stdout == ""
    errors = [line for line in p.stderr.splitlines() if "error:" in line]
    assert errors == [p.stderr.splitlines()[-1]], p.stderr  # one error line, the last
    assert errors[0].startswith("gcs experiment: error: the vehicle refused its arguments: sim-vehicle: error: ")
    assert message.format(bad=bad.resolve()) in errors[0], errors[0]
    assert "[csmc]" not in p.stderr  # the first refusal stops the experiment
    assert not out.exists() and not (tmp_path / "r.json").exists()  # nothing flew, nothing is left
    (pid,) = _started_pids(p.stderr)
    assert not _pid_alive(pid)


@pytest.mark.timeout(90)
def test_a_flight_that_cannot_settle_is_reported_failed(tmp_path: Path) -> None:
    # 300 m away at 2 m/s: not settled within the 40 s (vehicle time) bound
    p = _gcs("--laws", "tsta", "--objective", "300,0,1", "--duration", "1", "--speed", "10", "--out", tmp_path / "o",
             "--json", tmp_path / "r.json", timeout=80)
    assert p.returncode == 1, p.stdout + p.stderr
    assert "Traceback" not in p.stderr
    rows = [line for line in p.stdout.splitlines() if line.startswith("tsta ")]
    assert rows == ["tsta   failed: settle: not settled within 40 s of vehicle time"], p.stdout
    entry = json.loads((tmp_path / "r.json").read_text())["laws"]["tsta"]
    assert entry["status"] == "failed" and entry["hover"] is None and entry["error"].startswith("settle:")
    topics = read_topics(tmp_path / "o" / "tsta.mcap")
    lp = topics["/mavlink/LOCAL_POSITION_NED"]
    assert len(lp) > 1000 and max(o["y"] for _, _, o in lp) > 20.0  # it did fly toward the far objective
    assert not any(o["kind"] == "gust" for _, _, o in topics["/gcs/events"])
    for pid in _started_pids(p.stderr):
        assert not _pid_alive(pid)


@pytest.fixture
def running_vehicle(tmp_path: Path) -> Iterator[int]:
    port = free_port()
    with (tmp_path / "vehicle.log").open("wb") as log:
        proc = subprocess.Popen([str(BIN), "--out", f"udpout://127.0.0.1:{port}", "--speed", "10", "--seed", "3"],
                                stdout=log, stderr=subprocess.STDOUT)
    try:
        yield port
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=3)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=3)


@pytest.mark.timeout(90)
def test_connect_flies_every_law_on_one_running_vehicle(running_vehicle: int, tmp_path: Path) -> None:
    p = _gcs("--connect", f"udpin://127.0.0.1:{running_vehicle}", "--laws", "tsta,astrl", "--duration", "2",
             "--out", tmp_path / "o", "--json", tmp_path / "r.json", timeout=80)
    assert p.returncode == 0, p.stdout + p.stderr
    assert "sim-vehicle pid" not in p.stderr  # no vehicle of our own
    doc = json.loads((tmp_path / "r.json").read_text())
    assert doc["connect"] == f"udpin://127.0.0.1:{running_vehicle}" and doc["speed"] is None and doc["seed"] is None
    for law in ("tsta", "astrl"):
        entry = doc["laws"][law]
        assert entry["status"] == "ok" and entry["law_set"] is True and entry["vehicle_log"] is None
        assert 1.7 < entry["hover"]["window_s"][1] - entry["hover"]["window_s"][0] <= 2.15
        report = analyse_file(entry["file"])
        assert report.controller is not None and report.controller.law == law


def _experiment_until(args: list[str], text: str, timeout_s: float = 60.0,
                      ) -> tuple[subprocess.Popen[str], queue.Queue[str], list[str]]:
    """Start ``gcs experiment ARGS`` and read its stderr until a line holds ``text`` (bounded): the process,
    the queue its stderr lines keep arriving on, and the lines read so far."""
    proc = subprocess.Popen([str(GCS), "experiment", *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    lines: queue.Queue[str] = queue.Queue()
    threading.Thread(target=_reader, args=(proc.stderr, lines), daemon=True).start()
    seen: list[str] = []
    try:
        deadline = time.monotonic() + timeout_s
        while not any(text in s for s in seen):
            assert time.monotonic() < deadline, seen
            line = lines.get(timeout=max(0.1, deadline - time.monotonic()))
            assert line, f"gcs experiment ended early: {seen}"
            seen.append(line)
    except BaseException:
        proc.kill()
        proc.wait(timeout=5)
        raise
    return proc, lines, seen


def _reader(stream: object, q: queue.Queue[str]) -> None:
    for line in stream:  # type: ignore[attr-defined]
        q.put(line)
    q.put("")


@pytest.mark.timeout(90)
def test_ctrl_c_stops_the_vehicle_and_leaves_a_readable_file(tmp_path: Path) -> None:
    out = tmp_path / "o"
    proc, lines, seen = _experiment_until(["--laws", "astrl,tsta", "--duration", "60", "--speed", "10",
                                           "--out", str(out)], "[astrl] gust")
    try:
        (sim_pid,) = _started_pids("".join(seen))
        ppid = int(Path(f"/proc/{sim_pid}/stat").read_text().rsplit(")", 1)[1].split()[1])
        assert ppid == proc.pid and _pid_alive(sim_pid)  # our experiment's own vehicle, flying
        time.sleep(1.0)  # 10 s of gust at --speed 10
        t_sig = time.monotonic()
        proc.send_signal(signal.SIGINT)
        rc = proc.wait(timeout=15)
        took = time.monotonic() - t_sig
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=5)
    stdout = proc.stdout.read() if proc.stdout else ""
    deadline = time.monotonic() + 5
    while True:
        with contextlib.suppress(queue.Empty):
            line = lines.get(timeout=0.2)
            if not line:
                break
            seen.append(line)
        if time.monotonic() > deadline:
            break
    err = "".join(seen)
    assert rc == 130, (rc, stdout, err)
    assert took < 8.0, took
    assert "Traceback" not in err and "interrupted" in err.splitlines()[-1]
    assert not _pid_alive(sim_pid)
    with contextlib.suppress(ProcessLookupError):
        os.kill(sim_pid, 0)
        pytest.fail(f"sim-vehicle {sim_pid} survived")
    assert "[tsta]" not in err  # the next law never started
    # the partial recording reads back, with the gust in it
    path = out / "astrl.mcap"
    topics = read_topics(path)
    wind = [math.hypot(o["wind_x"], o["wind_y"]) for _, _, o in topics["/mavlink/WIND_COV"]]
    assert sum(w > 2.9 for w in wind) > 50  # > 5 s of gust at 10 Hz vehicle time
    kinds = [o["kind"] for _, _, o in topics["/gcs/events"]]
    assert "objective" in kinds and "gust" in kinds
    report = analyse_file(path)
    assert report.recovered is False  # closed cleanly: a finished MCAP
    assert 4.0 < report.hover.window_s[1] - report.hover.window_s[0] < 30.0
    assert not (out / "tsta.mcap").exists()


@pytest.mark.timeout(90)
def test_ctrl_c_with_connect_leaves_the_vehicle_flying_with_its_streams_back(running_vehicle: int,
                                                                             tmp_path: Path) -> None:
    """Not our vehicle: Ctrl+C does not stop or land it, but sets back the telemetry rates the experiment
    turned off, and says so."""
    import socket

    from pymavlink.dialects.v20 import common as mav2

    proc, lines, seen = _experiment_until(["--connect", f"udpin://127.0.0.1:{running_vehicle}", "--laws", "astrl",
                                           "--duration", "60", "--out", str(tmp_path / "o")], "[astrl] gust")
    try:
        proc.send_signal(signal.SIGINT)
        rc = proc.wait(timeout=15)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=5)
    time.sleep(0.3)
    while not lines.empty():
        seen.append(lines.get())
    err = "".join(seen)
    assert rc == 130, err
    assert "was left as it is" in err and "telemetry rates set back" in err and "vehicles stopped" not in err
    # the vehicle (still running: the fixture's) streams ATTITUDE_QUATERNION again and is still armed
    parser = mav2.MAVLink(None)
    got: set[str] = set()
    armed = None
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", running_vehicle))
        s.settimeout(0.5)
        deadline = time.monotonic() + 5
        while time.monotonic() < deadline and not ("ATTITUDE_QUATERNION" in got and armed is not None):
            with contextlib.suppress(TimeoutError):
                for m in parser.parse_buffer(s.recv(65536)) or []:
                    got.add(m.get_type())
                    if m.get_type() == "HEARTBEAT" and m.get_srcComponent() == 1:
                        armed = bool(m.base_mode & mav2.MAV_MODE_FLAG_SAFETY_ARMED)
    assert "ATTITUDE_QUATERNION" in got, sorted(got)
    assert armed is True


def test_scoring_warns_of_a_lossy_link(tmp_path: Path) -> None:
    """A recording that lost more than 1 % of the vehicle's messages gets a warning in the table and the JSON."""
    from gcs.experiment.runner import LawResult
    from gcs.experiment.table import score_results
    from tests.gcs.analyse_logs import SynthFlight, constant, write_flight

    clean = LawResult(law="astrl", file=write_flight(tmp_path / "a.mcap", SynthFlight(pos=constant((0, 0, 0)))),
                      status="ok")
    lossy = LawResult(law="tsta", file=write_flight(tmp_path / "t.mcap", SynthFlight(pos=constant((0, 0, 0)),
                                                                                      drop_every=10)), status="ok")
    failed = LawResult(law="csmc", file=write_flight(tmp_path / "c.mcap", SynthFlight(pos=constant((0, 0, 0)),
                                                                                       drop_every=4)),
                       status="failed", error="settle: not settled within 40 s of vehicle time")
    score_results([clean, lossy, failed], 20.0)
    assert not any("lost" in w for w in clean.warnings)
    assert lossy.link is not None and lossy.link["loss_fraction"] > 0.05
    assert any("of the vehicle's messages were lost" in w for w in lossy.warnings), lossy.warnings
    # lost frames, bursts and the longest silence per law (every 10th frame dropped: bursts of one)
    assert clean.link is not None and clean.link["lost"] == 0 and clean.link["bursts"] == 0
    assert clean.link["lossy"] is False and lossy.link["lossy"] is True
    assert lossy.link["bursts"] == lossy.link["lost"] > 0 and lossy.link["longest_burst"] == 1
    for r in (clean, lossy):  # the synthetic recorder writes 50 samples a second of log time
        assert r.link is not None and r.link["longest_silence_s"] == pytest.approx(0.02, abs=1e-3)
    # a law that failed still gets its recording's link figures (a settle that failed on a lossy link)
    assert failed.status == "failed" and failed.hover is None
    assert failed.link is not None and failed.link["loss_fraction"] > 0.2 and failed.link["lossy"] is True
    from gcs.experiment.table import render_link

    lines = render_link([clean, lossy, failed])
    assert len(lines) == 3 and lines[0].startswith("link: astrl: ") and "0 lost (0.00 %) in 0 bursts" in lines[0]
    assert lines[1].endswith("LOSSY") and "longest silence 0.02 s" in lines[1]


def test_a_swallowed_cancellation_still_stops_the_telemetry_waits() -> None:
    """Ctrl+C sets INTERRUPT besides cancelling the task: a wait whose cancellation asyncio.wait_for lost
    (Python 3.11, when it lands as a telemetry sample arrives) still ends, with CancelledError."""
    from types import SimpleNamespace

    from gcs.experiment.telemetry import INTERRUPT, Telemetry

    class FakeVehicle:
        async def messages(self, name: str):  # noqa: ANN201
            k = 0
            while True:
                k += 1
                yield SimpleNamespace(time_boot_ms=k * 20, x=0.0, y=0.0, z=0.0, vx=0.0, vy=0.0, vz=0.0)
                await asyncio.sleep(0.001)

    async def main() -> None:
        tel = Telemetry(FakeVehicle())
        try:
            asyncio.get_running_loop().call_later(0.2, INTERRUPT.set)  # no task.cancel(): as if it were lost
            with pytest.raises(asyncio.CancelledError):
                await asyncio.wait_for(tel.wait_until("settle", lambda: False, 1e9, "never"), 5.0)
        finally:
            INTERRUPT.clear()
            await tel.close()

    asyncio.run(main())


def test_json_timeline_is_in_vehicle_milliseconds(tmp_path: Path) -> None:
    """The timeline's sums (gust start + duration) are written to the ms, without float noise (7.3100000000000005)."""
    from gcs.experiment.runner import Config, LawResult
    from gcs.experiment.table import document

    cfg = Config(laws=("astrl",), objective_enu_m=(1.0, 1.0, 1.0), gust_min_m_s=3.0, gust_max_m_s=5.0,
                 duration_s=0.1, speed=10.0, seed=0, out=tmp_path)
    r = LawResult(law="astrl", file=tmp_path / "a.mcap", timeline={"gust_start": 7.2, "gust_end": 7.2 + 0.11,
                                                                     "land": math.nan})
    assert 7.2 + 0.11 != 7.31  # the noise this guards against
    doc = document(cfg, [r])
    timeline = doc["laws"]["astrl"]["timeline_s"]
    assert timeline["gust_start"] == 7.2 and timeline["gust_end"] == 7.31 and math.isnan(timeline["land"])


@pytest.mark.timeout(150)
def test_a_signing_key_signs_the_link_and_reaches_the_vehicle(tmp_path: Path) -> None:
    """--signing-key: the vehicle started is given the same key (it refuses what is unsigned, so the flight itself
    shows it got it), every frame both ways is signed and verified, the JSON names the key by its id only."""
    import hashlib

    from link.signing_session import key_id

    key = hashlib.sha256(b"experiment signing test").digest()
    key_file = tmp_path / "k.key"
    key_file.write_bytes(key)
    key_file.chmod(0o600)
    p = _gcs("--laws", "astrl", "--duration", "1", "--speed", "10", "--out", "o", "--json", "r.json",
             "--signing-key", key_file, cwd=tmp_path, timeout=120)
    assert p.returncode == 0, p.stdout + p.stderr
    doc = json.loads((tmp_path / "r.json").read_text())
    assert doc["signing_key_id"] == key_id(key) and key.hex() not in (tmp_path / "r.json").read_text()
    sg = doc["laws"]["astrl"]["signing"]
    assert sg["rx"]["signed_fraction"] == 1.0 and sg["tx"]["signed_fraction"] == 1.0
    assert sg["verified_live"] and sg["any_failed"] is False and sg["live"]["failed"] == 0
    log = (tmp_path / doc["laws"]["astrl"]["vehicle_log"]).read_text()
    assert "Signing: refused" not in log
    for pid in _started_pids(p.stderr):
        assert not _pid_alive(pid)
