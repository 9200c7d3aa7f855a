"""The ``QGC WPL 110`` text format (Mission Planner's ``.waypoints``, MAVProxy's ``wp save`` / ``wp load``).

Line 1 is ``QGC WPL 110``; then one item per line, 12 fields separated by tabs (MAVProxy reads any
whitespace): ``seq current frame command p1 p2 p3 p4 x/lat y/lon z/alt autocontinue``; ``#`` lines are
comments (MAVProxy writes an item's comment on the line before it).

Home. Mission Planner and QGroundControl read line 0 as the home position (ArduPilot keeps home as item 0:
frame 0 = MAV_FRAME_GLOBAL, command 16, altitude AMSL) and the mission from line 1 on. MAVProxy writes and
uploads every line as it is, so its ``wp save`` of a PX4-style vehicle (ours) has no home line, and its ``wp
load`` uploads line 0 as item 0. Hence ``home``: on reading, ``"auto"`` (default) takes line 0 as home only when
it looks like ArduPilot's home item (seq 0, frame 0, command 16), ``"first-line"`` always, ``"none"`` never; on
writing, ``"first-line"`` (default, when a home is known) writes it, ``"none"`` writes the mission items only
(what MAVProxy uploads to a PX4-style vehicle unchanged).

Numbers are written so they read back as the same values: lat / lon with 7 decimals (exactly the degE7 on
the wire), the others as the shortest text that reads back as the same float32 (what the wire carries);
NaN as ``nan`` (as MAVProxy's ``%f`` does).
"""

from __future__ import annotations

from pathlib import Path

from gcs.files.errors import FileFormatError, read_text, write_text_atomic
from gcs.files.plan import GLOBAL_FRAMES, MISSION, Plan, f32_text, file_xy, for_file, make_item, renumber
from link.dialect import mav
from link.mission import MissionItem

HEADER = "QGC WPL 110"
HOME_AUTO, HOME_FIRST_LINE, HOME_NONE = "auto", "first-line", "none"
HOME_MODES = (HOME_AUTO, HOME_FIRST_LINE, HOME_NONE)


def _int(text: str, what: str) -> int:
    try:
        return int(text)
    except ValueError:
        try:
            f = float(text)
        except ValueError:
            raise ValueError(f"{what} is not a number: {text!r}") from None
        if not f.is_integer():
            raise ValueError(f"{what} must be a whole number, got {text!r}") from None
        return int(f)


def _float(text: str, what: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise ValueError(f"{what} is not a number: {text!r}") from None


def _line_item(line: str) -> tuple[int, MissionItem]:
    a = line.split()
    if len(a) != 12:
        raise ValueError(f"expected 12 fields (seq current frame command p1 p2 p3 p4 x y z autocontinue), "
                         f"got {len(a)}")
    seq, cur, frame, cmd = (_int(a[i], n) for i, n in enumerate(("seq", "current", "frame", "command")))
    p = [_float(a[4 + i], f"param{i + 1}") for i in range(7)]
    auto = _int(a[11], "autocontinue")
    item = make_item(0, frame, cmd, (p[0], p[1], p[2], p[3]), p[4], p[5], p[6], current=cur, autocontinue=auto)
    return seq, item


def parse_wpl(text: str, path: str | Path = "<text>", *, home: str = HOME_AUTO) -> Plan:
    """A ``QGC WPL 110`` text -> Plan (mission and, per ``home``, the home). Raises FileFormatError."""
    if home not in HOME_MODES:
        raise ValueError(f"home must be one of {HOME_MODES}, got {home!r}")
    lines = text.splitlines()
    if not lines or not lines[0].strip():
        raise FileFormatError(path, 1, "empty file (expected the header 'QGC WPL 110')")
    if lines[0].strip() != HEADER:
        raise FileFormatError(path, 1, f"header {lines[0].strip()[:40]!r} is not {HEADER!r}")
    items: list[tuple[int, int, MissionItem]] = []  # (line, seq, item)
    for n, raw in enumerate(lines[1:], 2):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        try:
            seq, item = _line_item(line)
        except ValueError as exc:
            raise FileFormatError(path, n, str(exc)) from None
        if seq != len(items):
            raise FileFormatError(path, n, f"seq {seq} where {len(items)} was expected (items must be numbered "
                                           "0, 1, 2, ...)")
        items.append((n, seq, item))
    if not items:
        raise FileFormatError(path, len(lines), "no items after the header")
    first = items[0][2]
    looks_home = first.frame == mav.MAV_FRAME_GLOBAL and first.command == mav.MAV_CMD_NAV_WAYPOINT
    take_home = home == HOME_FIRST_LINE or (home == HOME_AUTO and looks_home)
    home_pos = None
    if take_home:
        if first.frame not in GLOBAL_FRAMES:
            raise FileFormatError(path, items[0][0], f"line 0 is read as home but its frame {first.frame} is not "
                                                     "a global frame")
        lat, lon = file_xy(first)
        home_pos = (lat, lon, first.z)
        items = items[1:]
    mission = [it for _n, _s, it in items]
    return Plan(mission=renumber(mission, MISSION), home=home_pos)


def read_wpl(path: str | Path, *, home: str = HOME_AUTO) -> Plan:
    return parse_wpl(read_text(path), path, home=home)


def _num(v: float) -> str:
    return f32_text(v)


def _xy(v: float, frame: int) -> str:
    return f"{v:.7f}" if frame in GLOBAL_FRAMES else _num(v)


def _row(seq: int, it: MissionItem, current: int) -> str:
    it = for_file(it)
    x, y = file_xy(it)
    fields = [str(seq), str(current), str(it.frame), str(it.command), _num(it.param1), _num(it.param2),
              _num(it.param3), _num(it.param4), _xy(x, it.frame), _xy(y, it.frame), _num(it.z),
              str(it.autocontinue)]
    return "\t".join(fields)


def format_wpl(plan: Plan, *, home: str = HOME_FIRST_LINE) -> str:
    """``QGC WPL 110`` text of the plan's mission (fence and rally have no place in it). With ``home`` =
    ``"first-line"`` and a known ``plan.home``, line 0 is the home (frame 0, command 16, current 1) and the
    items follow from seq 1; otherwise the items start at seq 0. Raises ValueError."""
    rows = [HEADER]
    offset = 0
    if home == HOME_FIRST_LINE and plan.home is not None:
        lat, lon, alt = plan.home
        rows.append("\t".join(["0", "1", str(mav.MAV_FRAME_GLOBAL), str(mav.MAV_CMD_NAV_WAYPOINT), "0", "0", "0",
                               "0", f"{lat:.7f}", f"{lon:.7f}", _num(alt), "1"]))
        offset = 1
    for i, it in enumerate(plan.mission):
        rows.append(_row(i + offset, it, it.current if offset == 0 else 0))
    return "\n".join(rows) + "\n"


def write_wpl(path: str | Path, plan: Plan, *, home: str = HOME_FIRST_LINE) -> None:
    write_text_atomic(path, format_wpl(plan, home=home))
