"""End to end: fly the real sim-vehicle with a gust, record MCAP, then ``gcs analyse`` it (console script).

One flight per module (about 12 s at --speed 4): the hover window must be the gust seen in WIND_COV and the
objective the one recorded in ``/gcs/events`` (not the (1, 1, 1) default); the same recording cut in half
still analyses and says it was recovered; ``--plot`` writes the three PNGs.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from gcs.client import Vehicle
from gcs.recorder import Recorder
from tests.interop.conftest import BIN, SPEED, free_port

GCS = Path(sys.executable).parent / "gcs"
OBJECTIVE = (0.6, 1.4, 1.2)
GUST_S = 12.0  # vehicle time


async def fly(port: int, path: Path) -> None:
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
            await asyncio.sleep(GUST_S / float(SPEED) + 1.5)
            await asyncio.wait_for(v.land(), 5)
            await asyncio.sleep(0.5)
        finally:
            await v.close()


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    out = tmp_path_factory.mktemp("flight")
    port = free_port()
    with (out / "vehicle.log").open("wb") as log:
        proc = subprocess.Popen([str(BIN), "--out", f"udpout://127.0.0.1:{port}", "--speed", SPEED],
                                stdout=log, stderr=subprocess.STDOUT)
    try:
        asyncio.run(asyncio.wait_for(fly(port, out / "flight.mcap"), 60))
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=3)
        except subprocess.TimeoutExpired:
            proc.kill()
            with contextlib.suppress(subprocess.TimeoutExpired):
                proc.wait(timeout=3)
    yield out / "flight.mcap"


def _analyse(*args: str | Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(GCS), "analyse", *map(str, args)], capture_output=True, text=True, timeout=60)


@pytest.mark.timeout(120)
def test_analyse_json_finds_the_gust_and_the_recorded_objective(recording: Path) -> None:
    r = _analyse(recording, "--json", "-")
    assert r.returncode == 0, r.stderr
    (f,) = json.loads(r.stdout)["files"]
    h = f["hover"]
    assert f["recovered"] is False and h["objective_enu_m"] == list(OBJECTIVE)
    gust = next(e for e in f["summary"]["events"] if e["kind"] == "gust")
    t0, t1 = h["window_s"]
    # the gust span in vehicle time; a lost WIND_COV (UDP on a loaded machine) may stretch it by its 0.1 s
    # period, since the window follows the latest received wind sample (docs/architecture.md)
    assert GUST_S - 1.0 < t1 - t0 <= GUST_S + 0.6, h["window_s"]
    assert abs(t0 - gust["t_s"]) < 1.0, (t0, gust["t_s"])  # starts when the gust command was sent
    assert h["rms_3d_m"] < 0.3 and 0.5 < h["fraction_within_0p1"] <= 1.0, h
    c = f["controller"]
    assert f["skipped_messages"] == {} and f["bogus_timestamps"] == 0, f["skipped_messages"]
    assert c["law"] == "astrl" and c["samples"] > 0.9 * 50 * (t1 - t0), (c["samples"], f["link"]["sources"])
    np.testing.assert_allclose([c["slopes"][k] for k in ("x", "z", "roll")], [0.8, 1.5, 4.0], rtol=1e-4)
    assert all(v > 0 for v in c["chatter_index"][:3])
    (src,) = [s for s in f["link"]["sources"] if (s["sysid"], s["compid"]) == (1, 1)]
    assert src["received"] > 1000 and src["loss_fraction"] < 0.2
    assert src["lost"] == round(src["loss_fraction"] * (src["received"] + src["lost"]))
    modes = [m["mode"] for m in f["summary"]["modes"]]
    assert "AUTO.TAKEOFF" in modes and "AUTO.LAND" in modes
    np.testing.assert_allclose(f["link"]["messages"]["LOCAL_POSITION_NED"]["rate_hz"], 50 * float(SPEED), rtol=0.2)


@pytest.mark.timeout(120)
def test_truncated_recording_analyses_and_says_recovered(recording: Path, tmp_path: Path) -> None:
    cut = tmp_path / "cut.mcap"
    data = recording.read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    r = _analyse(cut, "--json", tmp_path / "cut.json")
    assert r.returncode == 0, r.stderr
    assert "recovered: truncated file" in r.stdout
    (f,) = json.loads((tmp_path / "cut.json").read_text())["files"]
    full = json.loads(_analyse(recording, "--json", "-").stdout)["files"][0]
    assert f["recovered"] is True and 0.3 * full["messages"] < f["messages"] < 0.7 * full["messages"]
    assert f["file_bytes"] == len(data) // 2  # at most the last partial chunk (64 KiB) is lost
    assert f["file_bytes"] - 70_000 < f["bytes_read"] <= f["file_bytes"]
    assert 0.2 * full["summary"]["duration_s"] < f["summary"]["duration_s"] < 0.75 * full["summary"]["duration_s"]


@pytest.mark.timeout(120)
def test_plots_are_written(recording: Path, tmp_path: Path) -> None:
    r = _analyse(recording, "--plot", tmp_path / "png")
    assert r.returncode == 0, r.stderr
    names = sorted(p.name for p in (tmp_path / "png").iterdir())
    assert names == ["flight_attitude_setpoint.png", "flight_input_psd.png", "flight_phase_plane.png",
                     "flight_position_attitude.png", "flight_track_xy.png"]  # the first two: issue 17 item 9
    for p in (tmp_path / "png").iterdir():
        head = p.read_bytes()[:24]
        assert head[:8] == b"\x89PNG\r\n\x1a\n" and int.from_bytes(head[16:20], "big") >= 600
