"""End to end: the real sim-vehicle flown by our client with the control law switched in flight (CTL_LAW, ASTRL ->
TSTA in the middle of a gust), recorded to MCAP, then ``gcs analyse``: two law segments found from the vehicle's
CTL array, each scored exactly as ``hover_score`` scores the same samples, the switch matched to the ground
station's ``law`` event and the vehicle's PARAM_VALUE, the comparison table, and the new figures.

One flight per module (about 15 s at --speed 4)."""

from __future__ import annotations

import asyncio
import contextlib
import json
import subprocess
from collections.abc import Iterator
from pathlib import Path

import pytest

from controllers.metrics import hover_score
from gcs.analysis import load_flight
from gcs.cli import main as gcs_main
from gcs.client import Vehicle
from gcs.recorder import Recorder
from link.params.values import decode_value
from tests.cli_main import call_main
from tests.interop.conftest import BIN, SPEED, free_port

OBJECTIVE = (0.6, 1.4, 1.2)
GUST_S = 16.0  # vehicle s
SWITCH_AFTER_S = 8.0  # vehicle s into the gust


async def fly(port: int, path: Path) -> None:
    speed = float(SPEED)
    with Recorder(path) as rec:
        v = await asyncio.wait_for(Vehicle.connect(f"udpin://127.0.0.1:{port}", recorder=rec), 15)
        try:
            await asyncio.wait_for(v.arm(), 5)
            await asyncio.wait_for(v.takeoff(1.0), 5)
            await asyncio.sleep(1.5)
            v.set_objective(*OBJECTIVE)
            await asyncio.wait_for(v.goto(*OBJECTIVE), 5)
            await asyncio.sleep(2.0)
            await asyncio.wait_for(v.gust(3.0, 5.0, 225.0, GUST_S), 5)
            await asyncio.sleep(SWITCH_AFTER_S / speed)
            await asyncio.wait_for(v.set_law("tsta"), 10)
            await asyncio.sleep((GUST_S - SWITCH_AFTER_S) / speed + 1.0)
            await asyncio.wait_for(v.land(), 5)
            await asyncio.sleep(0.5)
        finally:
            await v.close()


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    out = tmp_path_factory.mktemp("switch")
    port = free_port()
    with (out / "vehicle.log").open("wb") as log:
        proc = subprocess.Popen([str(BIN), "--out", f"udpout://127.0.0.1:{port}", "--speed", SPEED],
                                stdout=log, stderr=subprocess.STDOUT)
    try:
        asyncio.run(asyncio.wait_for(fly(port, out / "switch.mcap"), 90))
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=3)
        except subprocess.TimeoutExpired:
            proc.kill()
            with contextlib.suppress(subprocess.TimeoutExpired):
                proc.wait(timeout=3)
    yield out / "switch.mcap"


@pytest.mark.timeout(180)
def test_the_switch_makes_two_segments_scored_like_their_samples(recording: Path,
                                                                 capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = call_main(gcs_main, ["analyse", recording, "--json", "-"], capsys)
    assert code == 0, err
    doc = json.loads(out)
    (f,) = doc["files"]
    segs = f["segments"]
    assert [s["law"] for s in segs] == ["astrl", "tsta"] and {s["source"] for s in segs} == {"ctl"}, segs
    a, b = segs
    switch = b["t_s"][0]
    assert a["t_s"][1] == switch
    h = f["hover"]
    assert h["window_source"] == "gust"
    t0, t1 = h["window_s"]
    # the switch was asked SWITCH_AFTER_S into the gust; the vehicle's own CTL says when it flew the new law
    assert t0 + SWITCH_AFTER_S - 1.0 < switch < t0 + SWITCH_AFTER_S + 3.0, (t0, switch)
    law_event = next(e for e in f["summary"]["events"] if e["kind"] == "law")
    assert b["requested_t_s"] == law_event["t_s"] and abs(law_event["t_s"] - switch) < 2.0
    assert a["requested_t_s"] is None
    fl = load_flight(recording)
    t, p = fl.pos_t_s, fl.pos_enu_m
    for seg, sel in ((a, (t >= t0) & (t < switch)), (b, (t >= switch) & (t <= t1))):
        w = (t0, switch) if seg is a else (switch, t1)
        want = hover_score(t[sel], p[sel], OBJECTIVE, window_s=w).to_dict()
        assert seg["hover"] == {**want, "window_source": "gust"}, seg
        assert seg["samples"] == int(sel.sum()) > 0.8 * 50 * (w[1] - w[0])
        assert seg["hover"]["rms_3d_m"] < 0.3
    # the vehicle confirmed the switch with its PARAM_VALUE; the law code in CTL changed once
    ctl = [m for m in fl.vehicle_messages("PARAM_VALUE") if m[2]["param_id"] == "CTL_LAW"]
    last = ctl[-1][2] if ctl else {}
    assert decode_value(last["param_value"], last["param_type"]) == 1.0  # INT32, bytewise (PX4)
    laws = doc["comparison"]["laws"]
    assert list(laws) == ["astrl", "tsta"] and all(v["scored"] == 1 and v["files"] == 1 for v in laws.values())
    assert laws["tsta"]["rms_3d_m"] == pytest.approx(b["hover"]["rms_3d_m"])
    assert laws["astrl"]["chatter_index"] == pytest.approx(a["chatter_index"])
    code, out, err = call_main(gcs_main, ["analyse", recording], capsys)
    assert code == 0 and "law comparison over the law segments" in out and "law segments (2, from ctl" in out


@pytest.mark.timeout(180)
def test_the_segments_survive_a_copy_of_the_file(recording: Path, tmp_path: Path,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    """Two copies of the flight: each law has two segments in two files, pooled to the same figures."""
    other = tmp_path / "copy.mcap"
    other.write_bytes(recording.read_bytes())
    code, out, err = call_main(gcs_main, ["analyse", recording, other, "--json", "-"], capsys)
    assert code == 0, err
    doc = json.loads(out)
    one = doc["files"][0]["segments"]
    for k, law in enumerate(("astrl", "tsta")):
        row = doc["comparison"]["laws"][law]
        assert row["segments"] == row["scored"] == row["files"] == 2
        assert row["rms_3d_m"] == pytest.approx(one[k]["hover"]["rms_3d_m"])
        assert row["samples"] == 2 * one[k]["samples"]


@pytest.mark.timeout(180)
def test_figures_of_a_switched_flight(recording: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, _out, err = call_main(gcs_main, ["analyse", recording, "--plot", tmp_path / "png"], capsys)
    assert code == 0, err
    names = sorted(p.name for p in (tmp_path / "png").iterdir())
    assert names == ["switch_attitude_setpoint.png", "switch_input_psd.png", "switch_phase_plane.png",
                     "switch_position_attitude.png", "switch_track_xy.png"]
    for p in (tmp_path / "png").iterdir():
        head = p.read_bytes()[:24]
        assert head[:8] == b"\x89PNG\r\n\x1a\n" and int.from_bytes(head[16:20], "big") >= 600
