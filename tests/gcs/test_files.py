"""gcs.files: parameter and plan files (round trips, fixtures in QGroundControl's layout, bad files) and
``gcs params`` / ``gcs mission`` on bad input (one line, exit 2, nothing sent: no vehicle is even needed).

The QGroundControl fixtures in tests/gcs/files_fixtures/ were written by hand from QGroundControl's source
(``ParameterManager::writeParametersToStream``; ``MissionController::save``, ``MissionItem::save``,
``SimpleMissionItem::save``, ``QGCFencePolygon`` / ``QGCMapCircle::saveToJson``, ``RallyPointController``),
not by QGroundControl itself (it is not installed here). Files written by MAVProxy itself are read in
tests/interop/test_files_mavproxy.py.
"""

from __future__ import annotations

import asyncio
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

from gcs.files import FileFormatError, Plan, parse_any_plan, parse_params, read_any_plan, read_params
from gcs.files.params_file import MAVPROXY, QGC, ParamEntry, format_mavproxy, format_qgc
from gcs.files.params_ops import (
    DIFFERS,
    NO_ANSWER,
    ONLY_LEFT,
    ONLY_RIGHT,
    OUT_OF_TYPE,
    REFUSED,
    SAME,
    SET,
    UNCHANGED,
    UNKNOWN,
    ParamSet,
    diff_params,
    load_params,
)
from gcs.files.plan import FENCE, MISSION, RALLY, for_file, make_item, renumber, same_item
from gcs.files.plan_json import format_plan_json, parse_plan_json
from gcs.files.wpl import HOME_NONE, format_wpl, parse_wpl
from link.dialect import mav

FIX = Path(__file__).parent / "files_fixtures"
INT32, REAL32 = mav.MAV_PARAM_TYPE_INT32, mav.MAV_PARAM_TYPE_REAL32


def _mission() -> tuple:
    return renumber([
        make_item(0, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, 22, (0, 0, 0, math.nan), 37.2939, 126.9754, 2.5),
        make_item(0, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, 16, (1.5, 0.3, 0, math.nan), 37.2939123, 126.9754321, 2.5),
        make_item(0, mav.MAV_FRAME_MISSION, 178, (1, 2.0, -1, 0), 0, 0, 0),
        make_item(0, mav.MAV_FRAME_GLOBAL, 21, (0, 0, 0, math.nan), 37.2939, 126.9754, 60.1)], MISSION)


def _fence() -> tuple:
    poly = [make_item(0, 0, 5001, (3, 0, 0, 0), lat, lon, 0, mission_type=FENCE)
            for lat, lon in ((37.29, 126.97), (37.30, 126.97), (37.30, 126.98))]
    return renumber([*poly, make_item(0, 0, 5004, (5.5, 0, 0, 0), 37.295, 126.975, 0, mission_type=FENCE)], FENCE)


def _rally() -> tuple:
    return renumber([make_item(0, 3, 5100, (0, 0, 0, 0), 37.2938, 126.9753, 10, mission_type=RALLY)], RALLY)


def _same(a: tuple, b: tuple) -> bool:
    return len(a) == len(b) and all(same_item(x, y) for x, y in zip(a, b, strict=True))


# ------------------------------------------------------------------------------------------------ params

def test_qgc_params_fixture_reads_typed() -> None:
    f = read_params(FIX / "qgc_px4.params")
    assert f.format == QGC
    got = {e.name: (e.value, e.ptype, e.compid, e.line) for e in f.entries}
    assert got["CTL_LAW"] == (1.0, INT32, 1, 10)
    assert got["MIS_TAKEOFF_ALT"] == (3.5, REAL32, 1, 9)
    assert got["NAV_ACC_RAD"][0] == pytest.approx(0.3, abs=1e-7)


def test_param_round_trips_both_formats() -> None:
    entries = [ParamEntry("CTL_LAW", 2, INT32), ParamEntry("ASTRL_BETA", 0.30000001192092896, REAL32),
               ParamEntry("SYS_AUTOSTART", 4001, INT32), ParamEntry("TINY", 1.2e-7, REAL32),
               ParamEntry("SIM_WIND_SPD", 0.0, REAL32, compid=25)]
    q = parse_params(format_qgc(entries))
    assert q.format == QGC
    assert {(e.compid, e.name, e.value, e.ptype) for e in q.entries} == \
        {(e.compid, e.name, e.value, e.ptype) for e in entries}
    m = parse_params(format_mavproxy(entries))
    assert m.format == MAVPROXY
    back = {e.name: e.value for e in m.entries}
    for e in entries:  # MAVProxy's format has no types; values equal as float32
        assert diff_params(ParamSet("a", {(1, e.name): (back[e.name], None)}),
                           ParamSet("b", {(1, e.name): (e.value, e.ptype)}))[0].status == SAME


def test_mavproxy_format_as_mavproxy_reads_it() -> None:
    f = parse_params("# saved\nCTL_LAW          2.000000\nMIS_TAKEOFF_ALT,3.5  # comma like Mission Planner\n"
                     "\nSYS_AUTOSTART 0xFA1\n")
    assert f.format == MAVPROXY
    assert [(e.name, e.value, e.line) for e in f.entries] == [("CTL_LAW", 2.0, 2), ("MIS_TAKEOFF_ALT", 3.5, 3),
                                                              ("SYS_AUTOSTART", 4001.0, 5)]


@pytest.mark.parametrize(("text", "line", "why"), [
    ("", None, "no parameters"),
    ("# only a comment\n\n", None, "no parameters"),
    ("CTL_LAW 2\nMIS_TAKEOFF_ALT\n", 2, "expected NAME VALUE"),
    ("CTL_LAW nan\n", 1, "not finite"),
    ("CTL_LAW inf\n", 1, "not finite"),
    ("CTL_LAW two\n", 1, "not a number"),
    ("CTL_LAW 1\nCTL_LAW 2\n", 2, "appears twice (first on line 1)"),
    ("A_NAME_LONGER_THAN_16 1\n", 1, "longer than 16"),
    ("X 1e39\n", 1, "float32"),
    ("1\t1\tCTL_LAW\t1.5\t6\n", 1, "not an integer"),
    ("1\t1\tCTL_LAW\t1\t10\n", 1, "not a supported parameter type"),
    ("1\t1\tCTL_LAW\t1\n", 1, "expected 5 tab-separated fields"),
    ("1\t1\tCTL_LAW\t1\tsix\n", 1, "Type must be"),
    ("1\t1\tU8\t300\t1\n", 1, "outside"),
    ("# Vehicle-Id Component-Id Name Value Type\n1\t1\tA\t1\t9\n1\t1\tB\t1\n", 3, "expected 5"),
])
def test_bad_param_files_name_the_line(text: str, line: int | None, why: str) -> None:
    with pytest.raises(FileFormatError) as err:
        parse_params(text, "f.params")
    assert err.value.where == line
    assert why in str(err.value)
    assert str(err.value).startswith(f"f.params:{line}: " if line else "f.params: ")
    assert "\n" not in str(err.value)


def test_unreadable_files(tmp_path: Path) -> None:
    (tmp_path / "bin.params").write_bytes(b"CTL_LAW 1\n\x00\x01")
    (tmp_path / "latin.params").write_bytes(b"CTL_LAW 1\n# caf\xe9\n")
    for name, why in (("bin.params", "bin.params:2: binary"), ("latin.params", "latin.params:2: not UTF-8"),
                      ("missing.params", "No such file")):
        with pytest.raises(FileFormatError, match=why):
            read_params(tmp_path / name)
    with pytest.raises(FileFormatError, match="is a directory"):
        read_params(tmp_path)


def test_diff_statuses() -> None:
    left = ParamSet("file", {(1, "A"): (0.1, REAL32), (1, "B"): (2, INT32), (1, "C"): (1, None)})
    right = ParamSet("vehicle", {(1, "A"): (0.10000000149011612, REAL32), (1, "B"): (3, INT32), (1, "D"): (0, REAL32)})
    assert [(r.name, r.status) for r in diff_params(left, right)] == [
        ("A", SAME), ("B", DIFFERS), ("C", ONLY_LEFT), ("D", ONLY_RIGHT)]


class FakeParams:
    """A vehicle's parameter service as gcs.client's: refuses CTL_LAW > 3, never answers for SLOW."""

    def __init__(self) -> None:
        self.values = {"CTL_LAW": 2.0, "MIS_TAKEOFF_ALT": 2.5, "NAV_ACC_RAD": 0.30000001192092896, "SLOW": 0.0}
        self.types = {"CTL_LAW": INT32, "MIS_TAKEOFF_ALT": REAL32, "NAV_ACC_RAD": REAL32, "SLOW": REAL32}
        self.sent: list[tuple[str, float]] = []

    async def get_all_params(self, *, component: int | None = None) -> dict[str, float]:
        from gcs.client import ParamError

        if component is not None:
            raise ParamError("parameter list: no answer")
        return dict(self.values)

    async def set_param(self, name: str, value: float, *, component: int | None = None) -> None:
        from gcs.client import ParamError

        self.sent.append((name, value))
        if name == "SLOW":
            raise ParamError(f"parameter {name!r}: no answer")
        if name == "CTL_LAW" and value > 3:
            raise ParamError(f"set {name!r} = {value!r}: MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE")
        self.values[name] = value

    def param_type(self, name: str, *, component: int | None = None) -> int | None:
        return self.types.get(name)


def test_load_reports_every_entry() -> None:
    v = FakeParams()
    entries = list(parse_params("MIS_TAKEOFF_ALT 3\nNAV_ACC_RAD 0.3\nNOPE 1\nCTL_LAW 2.5\nSLOW 1\n").entries)
    entries += list(parse_params("1\t1\tMIS_TAKEOFF_ALT\t4\t6\n1\t25\tSIM_WIND_SPD\t1\t9\n").entries)
    entries.append(ParamEntry("CTL_LAW", 9, INT32, line=99))
    results = asyncio.run(load_params(v, entries))
    assert [(r.name, r.status) for r in results] == [
        ("MIS_TAKEOFF_ALT", SET), ("NAV_ACC_RAD", UNCHANGED), ("NOPE", UNKNOWN), ("CTL_LAW", OUT_OF_TYPE),
        ("SLOW", NO_ANSWER), ("MIS_TAKEOFF_ALT", OUT_OF_TYPE), ("SIM_WIND_SPD", UNKNOWN), ("CTL_LAW", REFUSED)]
    assert v.sent == [("MIS_TAKEOFF_ALT", 3.0), ("SLOW", 1.0), ("CTL_LAW", 9)]
    assert results[0].before == 2.5 and v.values["MIS_TAKEOFF_ALT"] == 3.0
    assert "component 25" in results[6].reason and results[7].line == 99


def test_load_dry_run_sends_nothing() -> None:
    v = FakeParams()
    results = asyncio.run(load_params(v, parse_params("MIS_TAKEOFF_ALT 3\n").entries, dry_run=True))
    assert [(r.status, r.reason) for r in results] == [(SET, "dry run")] and v.sent == []


# ------------------------------------------------------------------------------------------------ plans

def test_plan_json_round_trip() -> None:
    plan = Plan(_mission(), _fence(), _rally(), home=(37.2939, 126.9754, 60.0), cruise_speed_m_s=3.0)
    text = format_plan_json(plan)
    back = parse_plan_json(text)
    assert _same(back.mission, tuple(for_file(it) for it in plan.mission))
    assert _same(back.fence, plan.fence) and _same(back.rally, plan.rally)
    assert back.home == plan.home and back.cruise_speed_m_s == 3.0
    assert format_plan_json(back) == text  # file -> items -> file is byte for byte
    assert '"AMSLAltAboveTerrain": null' in text and "NaN" not in text


def test_wpl_round_trip_with_and_without_home() -> None:
    plan = Plan(_mission(), home=(37.2939, 126.9754, 60.0))
    text = format_wpl(plan)
    assert text.splitlines()[1] == "0\t1\t0\t16\t0\t0\t0\t0\t37.2939000\t126.9754000\t60.0\t1"
    back = parse_wpl(text)
    assert back.home == plan.home and _same(back.mission, tuple(for_file(it) for it in plan.mission))
    assert format_wpl(back) == text
    bare = format_wpl(plan, home=HOME_NONE)
    assert bare.splitlines()[1].startswith("0\t1\t3\t22\t")
    again = parse_wpl(bare)  # line 0 is a takeoff, not ArduPilot's home item: read as a mission item
    assert again.home is None and len(again.mission) == 4


def test_qgc_plan_fixture() -> None:
    plan = read_any_plan(FIX / "qgc_sample.plan")
    assert plan.counts() == {"mission": 4, "fence": 5, "rally": 1}
    assert [it.command for it in plan.mission] == [22, 16, 178, 21]
    assert plan.mission[0].x == 372939000 and plan.mission[0].current == 1 and math.isnan(plan.mission[0].param4)
    assert [it.command for it in plan.fence] == [5002] * 4 + [5003]
    assert plan.fence[0].param1 == 4 and plan.fence[4].param1 == 30
    assert plan.rally[0].command == 5100 and plan.rally[0].z == 5 and plan.home == (37.2939, 126.9754, 60)
    assert plan.hover_speed_m_s == 5


BAD_PLANS = [
    ("{", "f.plan:1: not JSON"),
    ('{"fileType": "Mission", "version": 1}', "f.plan:fileType: expected \"Plan\""),
    ('{"fileType": "Plan", "version": 2}', "f.plan:version: plan file version 2"),
    ('{"fileType": "Plan", "version": 1}', "missing key 'mission'"),
    ('{"fileType": "Plan", "version": 1, "mission": {"version": 2, "items": [{"type": "ComplexItem", '
     '"complexItemType": "survey"}]}}', "f.plan:mission.items[0]: ComplexItem 'survey' is not supported"),
    ('{"fileType": "Plan", "version": 1, "mission": {"version": 2, "items": [{"type": "SimpleItem", '
     '"command": 31337, "frame": 3, "autoContinue": true, "params": [0,0,0,0,37,126,3]}]}}', "unknown command 31337"),
    ('{"fileType": "Plan", "version": 1, "mission": {"version": 2, "items": [{"type": "SimpleItem", '
     '"command": 16, "frame": 3, "autoContinue": true, "params": [0,0,0,NaN,37,126,3]}]}}', "NaN is not JSON"),
    ('{"fileType": "Plan", "version": 1, "mission": {"version": 2, "items": [{"type": "SimpleItem", '
     '"command": 16, "frame": 3, "autoContinue": true, "params": [0,0,0,0,37,126]}]}}', "expected 7 values"),
    ('{"fileType": "Plan", "version": 1, "mission": {"version": 2, "items": [{"type": "SimpleItem", '
     '"command": "16", "frame": 3, "autoContinue": true, "params": [0,0,0,0,37,126,3]}]}}', "expected an integer"),
    ('{"fileType": "Plan", "version": 1, "mission": {"version": 2, "items": [{"type": "SimpleItem", '
     '"command": 16, "frame": 3, "autoContinue": true, "params": [0,0,0,0,97,126,3]}]}}', "out of range"),
    ('{"fileType": "Plan", "version": 1, "mission": {"version": 2, "items": []}, "geoFence": {"polygons": '
     '[{"inclusion": true, "polygon": [[37, 126], [37.1, 126]]}]}}', "needs at least 3 vertices"),
    ('{"fileType": "Plan", "version": 1, "mission": {"version": 2, "items": []}, "geoFence": {"circles": '
     '[{"inclusion": true, "circle": {"center": [37, 126], "radius": -1}}]}}', "radius must be > 0"),
    ("", "f.plan: empty file"),
    ("QGC WPL 120\n", "f.plan:1: header 'QGC WPL 120'"),
    ("QGC WPL 110\n", "f.plan:1: no items"),
    ("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t37\t126\t60\n", "f.plan:2: expected 12 fields"),
    ("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t37\t126\t60\t1\n0\t0\t3\t16\t0\t0\t0\t0\t37\t126\t3\t1\n",
     "f.plan:3: seq 0 where 1 was expected"),
    ("QGC WPL 110\n0\t1\t3\t16\t0\t0\t0\t0\tnan\t126\t3\t1\n", "f.plan:2: x (param 5) is nan"),
    ("QGC WPL 110\n0\t1\t3\t9999\t0\t0\t0\t0\t37\t126\t3\t1\n", "f.plan:2: unknown command 9999"),
    ("QGC WPL 110\n0\t1\t77\t16\t0\t0\t0\t0\t37\t126\t3\t1\n", "f.plan:2: unknown frame 77"),
    ("QGC WPL 110\n0\t1\t3\t16\tx\t0\t0\t0\t37\t126\t3\t1\n", "f.plan:2: param1 is not a number"),
    ("QGC WPL 110\n0\t1\t3\t16\t0\t0\t0\t0\t37\t126\tinf\t1\n", "f.plan:2: a parameter is infinite"),
    ("<?xml version='1.0'?>\n", "f.plan:1: neither"),
]


@pytest.mark.parametrize(("text", "why"), BAD_PLANS)
def test_bad_plan_files(text: str, why: str) -> None:
    with pytest.raises(FileFormatError) as err:
        parse_any_plan(text, "f.plan")
    assert why in str(err.value) and "\n" not in str(err.value)


# ------------------------------------------------------------------------------------------------ commands

ROOT = Path(__file__).resolve().parents[2]


def _gcs(*argv: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}  # this checkout's gcs, run from another directory
    return subprocess.run([sys.executable, "-m", "gcs", *argv], capture_output=True, text=True, cwd=cwd, timeout=60,
                          env=env)


@pytest.mark.process
def test_cli_bad_files_exit_2_before_connecting(tmp_path: Path) -> None:
    """A bad file is refused before any socket opens: --connect names a port nobody serves, and the answer
    is immediate (no 10 s heartbeat wait would pass otherwise; the message is the file's, not a timeout)."""
    (tmp_path / "bad.parm").write_text("CTL_LAW 1\nMIS_TAKEOFF_ALT nan\n")
    (tmp_path / "bad.plan").write_text('{"fileType": "Plan", "version": 1, "mission": {"version": 2, "items": '
                                       '[{"type": "SimpleItem", "command": 31337, "frame": 3, "autoContinue": true,'
                                       ' "params": [0,0,0,0,37,126,3]}]}}')
    url = ["--connect", "udpin://127.0.0.1:9", "--timeout", "30"]
    for argv, msg in ((("params", "load", "bad.parm", *url), "bad.parm:2: value nan is not finite"),
                      (("params", "diff", "bad.parm", *url), "bad.parm:2:"),
                      (("mission", "load", "bad.plan", *url), "bad.plan:mission.items[0]: unknown command 31337"),
                      (("mission", "convert", "bad.plan", "out.waypoints"), "unknown command 31337"),
                      (("mission", "convert", "bad.plan", "out.kml"), "unknown plan file extension '.kml'"),
                      (("params", "save", "out.xml", *url), "unknown parameter file extension '.xml'"),
                      (("params", "load", "missing.parm", *url), "missing.parm: No such file")):
        r = _gcs(*argv, cwd=tmp_path)
        assert r.returncode == 2, (argv, r.stderr)
        assert msg in r.stderr and r.stderr.count("\n") == 1 and r.stdout == "", (argv, r.stderr)
    assert not (tmp_path / "out.waypoints").exists()


@pytest.mark.process
def test_cli_convert(tmp_path: Path) -> None:
    r = _gcs("mission", "convert", str(FIX / "qgc_sample.plan"), "m.waypoints", cwd=tmp_path)
    assert r.returncode == 2 and "5 fence and 1 rally items would be left out" in r.stderr
    r = _gcs("mission", "convert", str(FIX / "qgc_sample.plan"), "m.waypoints", "--mission-only", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    back = read_any_plan(tmp_path / "m.waypoints")
    assert back.home == (37.2939, 126.9754, 60) and len(back.mission) == 4
    r = _gcs("mission", "convert", "m.waypoints", "m.plan", cwd=tmp_path)
    assert r.returncode == 0 and "wrote m.plan: 4 mission, 0 fence, 0 rally items" in r.stdout
    assert _same(read_any_plan(tmp_path / "m.plan").mission, back.mission)


def test_written_files_get_the_usual_mode(tmp_path: Path) -> None:
    """A written file is readable as any file the user creates (0666 less the umask; mkstemp's 0600 made every
    saved .params / .plan private), and overwriting keeps the mode the file had."""
    from gcs.files.errors import write_text_atomic

    old = os.umask(0o022)
    try:
        new = tmp_path / "new.params"
        write_text_atomic(new, "x\n")
        assert new.stat().st_mode & 0o777 == 0o644
        kept = tmp_path / "kept.plan"
        kept.write_text("old\n")
        kept.chmod(0o640)
        write_text_atomic(kept, "new\n")
        assert kept.read_text() == "new\n" and kept.stat().st_mode & 0o777 == 0o640
    finally:
        os.umask(old)
