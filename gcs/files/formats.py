"""Which format a file is: chosen by extension when writing, by content when reading.

==============================  ===========================================================
``.params``                     QGroundControl parameters (tab-separated, typed)
``.parm``, ``.param``           MAVProxy parameters (``NAME VALUE``)
``.plan``                       QGroundControl plan (JSON: mission, geofence, rally points)
``.waypoints``, ``.txt``        ``QGC WPL 110`` (mission only)
==============================  ===========================================================

Reading never trusts the extension: a parameter file is QGroundControl's when its lines are, a plan file is
JSON when it starts with ``{`` and ``QGC WPL`` when its first line says so.
"""

from __future__ import annotations

from pathlib import Path

from gcs.files.errors import FileFormatError, read_text
from gcs.files.params_file import MAVPROXY, QGC
from gcs.files.plan import Plan
from gcs.files.plan_json import format_plan_json, parse_plan_json
from gcs.files.wpl import HOME_AUTO, HOME_FIRST_LINE, format_wpl, parse_wpl

PARAM_EXTENSIONS = {".params": QGC, ".parm": MAVPROXY, ".param": MAVPROXY}
PLAN, WPL = "plan", "wpl"
PLAN_EXTENSIONS = {".plan": PLAN, ".waypoints": WPL, ".txt": WPL}


def param_format_for(path: str | Path) -> str:
    """The parameter format a file name asks for. Raises ValueError for other extensions."""
    ext = Path(path).suffix.lower()
    if ext not in PARAM_EXTENSIONS:
        raise ValueError(f"{path}: unknown parameter file extension {ext or '(none)'!r} "
                         f"(use {', '.join(PARAM_EXTENSIONS)})")
    return PARAM_EXTENSIONS[ext]


def plan_format_for(path: str | Path) -> str:
    """The plan format a file name asks for. Raises ValueError for other extensions."""
    ext = Path(path).suffix.lower()
    if ext not in PLAN_EXTENSIONS:
        raise ValueError(f"{path}: unknown plan file extension {ext or '(none)'!r} "
                         f"(use {', '.join(PLAN_EXTENSIONS)})")
    return PLAN_EXTENSIONS[ext]


def parse_any_plan(text: str, path: str | Path = "<text>", *, wpl_home: str = HOME_AUTO) -> Plan:
    """A ``.plan`` JSON or ``QGC WPL 110`` text, told apart by its first characters. Raises FileFormatError."""
    head = text.lstrip()
    if head.startswith("{"):
        return parse_plan_json(text, path)
    if head.startswith("QGC WPL"):
        return parse_wpl(text, path, home=wpl_home)
    if not head:
        raise FileFormatError(path, None, "empty file")
    first = head.splitlines()[0][:40]
    raise FileFormatError(path, 1, f"neither a QGroundControl plan (JSON) nor 'QGC WPL 110': starts {first!r}")


def read_any_plan(path: str | Path, *, wpl_home: str = HOME_AUTO) -> Plan:
    return parse_any_plan(read_text(path), path, wpl_home=wpl_home)


def format_plan(plan: Plan, fmt: str, *, wpl_home: str = HOME_FIRST_LINE) -> str:
    if fmt == PLAN:
        return format_plan_json(plan)
    if fmt == WPL:
        return format_wpl(plan, home=wpl_home)
    raise ValueError(f"unknown plan format {fmt!r}")


def lost_in(plan: Plan, fmt: str) -> str | None:
    """What writing ``plan`` as ``fmt`` would leave out, in words, or None."""
    if fmt == WPL and (plan.fence or plan.rally):
        return (f"QGC WPL 110 holds the mission only: {len(plan.fence)} fence and {len(plan.rally)} rally items "
                "would be left out (save as .plan)")
    return None
