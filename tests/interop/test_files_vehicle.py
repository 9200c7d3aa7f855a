"""``gcs mission load`` / ``save`` against the real ``sim-vehicle``: a ``.plan`` is the whole plan (QGroundControl's
semantics: a plan without a fence or rally points clears the vehicle's), a WPL file is a mission only (the
vehicle's fence and rally points stay)."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from gcs.files import Plan, format_plan, read_any_plan
from gcs.files.plan import MISSION, make_item, renumber
from gcs.files.wpl import HOME_NONE, format_wpl
from link.mission import FENCE, RALLY
from link.mission.fence import Circle, RallyPoint, fence_items, rally_items

pytestmark = [pytest.mark.process]
ROOT = Path(__file__).resolve().parents[2]
LAT0, LON0 = 37.2939, 126.9754  # sim-vehicle's default home


def _gcs(*argv: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-m", "gcs", *argv], capture_output=True, text=True, cwd=cwd,
                          timeout=120, env=env)


def _mission() -> tuple[Any, ...]:
    return tuple(renumber([make_item(0, 3, 22, (0, 0, 0, math.nan), LAT0, LON0, 3.0),
                           make_item(0, 3, 16, (0, 0.3, 0, math.nan), LAT0 + 2e-5, LON0, 3.0)], MISSION))


def test_a_plan_replaces_fence_and_rally_a_wpl_leaves_them(vehicle_process: Any, tmp_path: Path) -> None:
    vp = vehicle_process()
    url = ["--connect", f"udpin://127.0.0.1:{vp.port}"]
    fence = tuple(renumber(fence_items([Circle(LAT0, LON0, 30.0)]), FENCE))
    rally = tuple(renumber(rally_items([RallyPoint(LAT0 + 1e-4, LON0, 5.0)]), RALLY))
    full = tmp_path / "full.plan"
    full.write_text(format_plan(Plan(mission=_mission(), fence=fence, rally=rally, home=(LAT0, LON0, 60.0)), "plan"))
    bare = tmp_path / "bare.plan"
    bare.write_text(format_plan(Plan(mission=_mission(), home=(LAT0, LON0, 60.0)), "plan"))
    wpl = tmp_path / "m.waypoints"
    wpl.write_text(format_wpl(Plan(mission=_mission()), home=HOME_NONE))

    def load(path: Path) -> dict[str, Any]:
        r = _gcs("mission", "load", str(path), *url, "--json", "load.json", cwd=tmp_path)
        assert r.returncode == 0, r.stdout + r.stderr
        return json.loads((tmp_path / "load.json").read_text())

    def saved() -> Plan:
        r = _gcs("mission", "save", "back.plan", *url, cwd=tmp_path)
        assert r.returncode == 0, r.stdout + r.stderr
        return read_any_plan(tmp_path / "back.plan")

    doc = load(full)
    assert doc["uploaded"] == {"mission": 2, "fence": 1, "rally": 1} and doc["cleared"] == []
    back = saved()
    assert (len(back.mission), len(back.fence), len(back.rally)) == (2, 1, 1)
    assert back.home is not None and abs(back.home[0] - LAT0) < 1e-4  # HOME_POSITION waited for
    doc = load(wpl)  # a mission only: the fence and rally points stay
    assert doc["uploaded"] == {"mission": 2, "fence": 0, "rally": 0} and doc["cleared"] == []
    assert (len(saved().fence), len(saved().rally)) == (1, 1)
    doc = load(bare)  # the whole plan, with neither: both cleared on the vehicle
    assert doc["cleared"] == ["fence", "rally"]
    back = saved()
    assert (len(back.mission), len(back.fence), len(back.rally)) == (2, 0, 0)
