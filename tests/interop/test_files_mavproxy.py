"""Files exchanged with MAVProxy 1.8.75 itself, against the real ``sim-vehicle``: MAVProxy's ``wp load`` and
``param load`` read files we wrote, its ``wp save`` and ``param save`` write files we read, and ``gcs params``
/ ``gcs mission`` use them against the same vehicle (tests/interop/mavproxy_driver.py drives MAVProxy).

MAVProxy uploads every line of a QGC WPL file as it is (line 0 too), so our file for it is written without
the home line (``--wpl-home none``), and its ``wp save`` of this PX4-style vehicle has none either: our reader's
``auto`` sees a takeoff on line 0, not ArduPilot's home item, and keeps it as item 0.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from gcs.files import Plan, read_any_plan, read_params
from gcs.files.params_file import MAVPROXY, ParamEntry, format_mavproxy
from gcs.files.plan import MISSION, for_file, make_item, renumber, same_item
from gcs.files.wpl import HOME_NONE, format_wpl
from tests.interop.mavproxy_driver import MavProxy

pytestmark = [pytest.mark.process, pytest.mark.slow]
ROOT = Path(__file__).resolve().parents[2]


def _gcs(*argv: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-m", "gcs", *argv], capture_output=True, text=True, cwd=cwd,
                          timeout=120, env=env)


def test_files_both_ways_with_mavproxy(vehicle_process: Any, tmp_path: Path) -> None:
    vp = vehicle_process()
    lat0, lon0 = 37.2939, 126.9754
    ours = Plan(mission=renumber([
        make_item(0, 3, 22, (0, 0, 0, math.nan), lat0, lon0, 3.0),
        make_item(0, 3, 16, (0, 0.3, 0, math.nan), lat0 + 2e-5, lon0, 3.0),
        make_item(0, 3, 16, (1.5, 0.3, 0, math.nan), lat0 + 2e-5, lon0 + 2.5e-5, 3.5),
        make_item(0, 3, 21, (0, 0, 0, math.nan), lat0, lon0 + 2.5e-5, 0.0)], MISSION))
    (tmp_path / "ours.waypoints").write_text(format_wpl(ours, home=HOME_NONE))
    (tmp_path / "ours.parm").write_text(format_mavproxy([ParamEntry("MIS_TAKEOFF_ALT", 3.25),
                                                         ParamEntry("NAV_ACC_RAD", 0.4)]))
    mp = MavProxy(vp.port, tmp_path / "mavproxy")
    try:
        mp.expect(r"Received (\d+) parameters", 30, "parameter download")
        mp.command(f"wp load {tmp_path / 'ours.waypoints'}", r"Loaded 4 waypoints from ", 10, "wp load of our file")
        mp.expect(r"Sent all 4 waypoints", 20, "upload")
        mp.expect(r"MISSION_ACK: TYPE_MISSION: ACCEPTED", 10, "upload accepted")
        mp.command(f"param load {tmp_path / 'ours.parm'}", r"Loaded 2 parameters from .* \(changed 2\)", 10,
                   "param load of our file")
        mp.poll("param show MIS_TAKEOFF_ALT", r"MIS_TAKEOFF_ALT\s+(\S+)$", lambda m: float(m[1]) == 3.25, 10,
                "the vehicle echoed our file's MIS_TAKEOFF_ALT")
        mp.poll("param show NAV_ACC_RAD", r"NAV_ACC_RAD\s+(\S+)$", lambda m: abs(float(m[1]) - 0.4) < 1e-6, 10,
                "the vehicle echoed our file's NAV_ACC_RAD")
        mp.command("wp list", r"Saved 4 waypoints to ", 20, "wp list (download)")
        mp.command(f"wp save {tmp_path / 'mp.waypoints'}", r"Saved 4 waypoints to .*mp\.waypoints", 10, "wp save")
        mp.command(f"param save {tmp_path / 'mp.parm'}", r"Saved (\d+) parameters to .*mp\.parm", 10, "param save")
    finally:
        mp.close()
    # MAVProxy's files, read by us: the mission it downloaded is the one we wrote, item for item
    theirs = read_any_plan(tmp_path / "mp.waypoints")
    assert theirs.home is None
    assert len(theirs.mission) == 4
    assert all(same_item(a, for_file(b)) for a, b in zip(theirs.mission, ours.mission, strict=True)), theirs.mission
    params = read_params(tmp_path / "mp.parm")
    assert params.format == MAVPROXY and len(params.entries) > 50
    got = {e.name: e.value for e in params.entries}
    assert got["MIS_TAKEOFF_ALT"] == 3.25 and got["CTL_LAW"] == 2.0 and got["SYS_AUTOSTART"] == 4001.0
    # ...and used against the same vehicle with our commands
    url = ["--connect", f"udpin://127.0.0.1:{vp.port}"]
    r = _gcs("params", "load", str(tmp_path / "mp.parm"), *url, "--json", "load.json", cwd=tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr  # MAVProxy's %f values: only set / unchanged
    r = _gcs("params", "diff", str(tmp_path / "mp.parm"), *url, cwd=tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr  # after the load, nothing differs
    r = _gcs("mission", "save", "back.plan", *url, cwd=tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr
    back = read_any_plan(tmp_path / "back.plan")
    assert all(same_item(a, b) for a, b in zip(back.mission, theirs.mission, strict=True))
    assert back.home is not None and abs(back.home[0] - lat0) < 1e-4
