"""QGroundControl's ``.plan`` files (JSON), read and written.

The layout is QGroundControl's own (``PlanMasterController``, ``MissionController::save``,
``SimpleMissionItem`` / ``MissionItem::save``, ``GeoFenceController``, ``QGCFencePolygon``, ``QGCFenceCircle``,
``RallyPointController``)::

    {"fileType": "Plan", "version": 1, "groundStation": ...,
     "mission": {"version": 2, "firmwareType": 12, "vehicleType": 2, "cruiseSpeed": ..., "hoverSpeed": ...,
                 "globalPlanAltitudeMode": 1, "plannedHomePosition": [lat, lon, alt AMSL],
                 "items": [{"type": "SimpleItem", "command": 16, "frame": 3, "params": [p1..p4, lat, lon, alt],
                            "autoContinue": true, "doJumpId": 1, "Altitude": alt, "AltitudeMode": 1,
                            "AMSLAltAboveTerrain": null}, ...]},
     "geoFence": {"version": 2, "polygons": [{"version": 1, "inclusion": true, "polygon": [[lat, lon], ...]}],
                  "circles": [{"version": 1, "inclusion": true, "circle": {"center": [lat, lon], "radius": r}}]},
     "rallyPoints": {"version": 2, "points": [[lat, lon, alt], ...]}}

NaN parameters are JSON ``null`` (as QGroundControl writes them). Complex items (surveys, corridor scans) are
not read: QGroundControl expands them only when it uploads; a file with one is refused, naming the item.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from gcs.files.errors import FileFormatError, read_text, write_text_atomic
from gcs.files.plan import (
    CIRCLE_CMDS,
    FENCE,
    GLOBAL_FRAMES,
    MISSION,
    POLYGON_CMDS,
    RALLY,
    RALLY_CMD,
    Plan,
    f32_text,
    file_xy,
    for_file,
    make_item,
    renumber,
)
from link.dialect import mav
from link.mission import MissionItem

GROUND_STATION = "astrl-gcs"
#: QGroundControl's AltitudeMode (QGroundControlQmlGlobal::AltMode) of each file frame.
ALT_MODE = {mav.MAV_FRAME_GLOBAL_RELATIVE_ALT: 1, mav.MAV_FRAME_GLOBAL: 2, mav.MAV_FRAME_GLOBAL_TERRAIN_ALT: 4}


class _Bad(Exception):
    def __init__(self, where: str, reason: str) -> None:
        super().__init__(reason)
        self.where, self.reason = where, reason


def _num(v: float) -> float | None:
    return None if math.isnan(v) else float(f32_text(v))


def _get(obj: Any, key: str, where: str, kind: type | tuple[type, ...], *, required: bool = True) -> Any:
    if not isinstance(obj, dict):
        raise _Bad(where, "expected a JSON object")
    if key not in obj:
        if required:
            raise _Bad(where, f"missing key {key!r}")
        return None
    v = obj[key]
    if kind in (int, float, (int, float)) and isinstance(v, bool) or not isinstance(v, kind):
        raise _Bad(f"{where}.{key}" if where else key, f"expected {_kind_name(kind)}, got {type(v).__name__}")
    return v


def _kind_name(kind: type | tuple[type, ...]) -> str:
    names = {dict: "an object", list: "a list", str: "a string", bool: "true/false", int: "an integer",
             float: "a number"}
    kinds = kind if isinstance(kind, tuple) else (kind,)
    return " or ".join(names.get(k, k.__name__) for k in kinds)


def _param(v: Any, where: str) -> float:
    if v is None:
        return math.nan
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise _Bad(where, f"expected a number or null, got {type(v).__name__}")
    return float(v)


def _coord(v: Any, where: str, n: int) -> tuple[float, ...]:
    if not isinstance(v, list) or len(v) < 2 or len(v) > 3 or (n == 3 and len(v) != 3):
        raise _Bad(where, f"expected [lat, lon{', alt' if n == 3 else ''}]")
    vals = tuple(_param(x, where) for x in v)
    if not all(math.isfinite(x) for x in vals):
        raise _Bad(where, "coordinates must be finite")
    if not (-90 <= vals[0] <= 90 and -180 <= vals[1] <= 180):
        raise _Bad(where, f"latitude {vals[0]!r} / longitude {vals[1]!r} out of range")
    return vals[:n]


# ------------------------------------------------------------------------------------------------- reading

def _mission_item(obj: Any, where: str) -> MissionItem:
    kind = _get(obj, "type", where, str)
    if kind != "SimpleItem":
        name = obj.get("complexItemType", kind)
        raise _Bad(where, f"{kind} {name!r} is not supported (only SimpleItem: QGroundControl expands complex "
                          "items when it uploads them; upload from QGroundControl, download, then save)")
    command = _get(obj, "command", where, int)
    frame = _get(obj, "frame", where, int)
    params = _get(obj, "params", where, list)
    if len(params) != 7:
        raise _Bad(f"{where}.params", f"expected 7 values, got {len(params)}")
    p = [_param(v, f"{where}.params[{i}]") for i, v in enumerate(params)]
    auto = _get(obj, "autoContinue", where, bool)
    x, y = p[4], p[5]
    if math.isnan(x) and math.isnan(y) and frame not in GLOBAL_FRAMES:
        x = y = 0.0  # an item without a position (DO_CHANGE_SPEED): null params 5 / 6
    try:
        return make_item(0, frame, command, (p[0], p[1], p[2], p[3]), x, y, p[6], autocontinue=int(auto))
    except ValueError as exc:
        raise _Bad(where, str(exc)) from None


def _fence(obj: Any) -> list[MissionItem]:
    if obj is None:
        return []
    items: list[MissionItem] = []
    for i, poly in enumerate(_get(obj, "polygons", "geoFence", list, required=False) or []):
        where = f"geoFence.polygons[{i}]"
        inclusion = _get(poly, "inclusion", where, bool)
        verts = [_coord(v, f"{where}.polygon[{j}]", 2) for j, v in enumerate(_get(poly, "polygon", where, list))]
        if len(verts) < 3:
            raise _Bad(f"{where}.polygon", f"a polygon needs at least 3 vertices, got {len(verts)}")
        cmd = POLYGON_CMDS[0] if inclusion else POLYGON_CMDS[1]
        items += [make_item(0, mav.MAV_FRAME_GLOBAL, cmd, (float(len(verts)), 0.0, 0.0, 0.0), v[0], v[1], 0.0,
                            mission_type=FENCE) for v in verts]
    for i, circ in enumerate(_get(obj, "circles", "geoFence", list, required=False) or []):
        where = f"geoFence.circles[{i}]"
        inclusion = _get(circ, "inclusion", where, bool)
        c = _get(circ, "circle", where, dict)
        center = _coord(_get(c, "center", f"{where}.circle", list), f"{where}.circle.center", 2)
        radius = float(_get(c, "radius", f"{where}.circle", (int, float)))
        if not (math.isfinite(radius) and radius > 0):
            raise _Bad(f"{where}.circle.radius", f"radius must be > 0 m, got {radius!r}")
        cmd = CIRCLE_CMDS[0] if inclusion else CIRCLE_CMDS[1]
        items.append(make_item(0, mav.MAV_FRAME_GLOBAL, cmd, (radius, 0.0, 0.0, 0.0), center[0], center[1], 0.0,
                               mission_type=FENCE))
    return items


def _rally(obj: Any) -> list[MissionItem]:
    if obj is None:
        return []
    pts = _get(obj, "points", "rallyPoints", list, required=False) or []
    coords = [_coord(p, f"rallyPoints.points[{i}]", 3) for i, p in enumerate(pts)]
    return [make_item(0, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT, RALLY_CMD, (0.0, 0.0, 0.0, 0.0), c[0], c[1], c[2],
                      mission_type=RALLY) for c in coords]


def _no_constant(name: str) -> float:
    raise ValueError(f"{name} is not JSON (QGroundControl writes null for NaN)")


def parse_plan_json(text: str, path: str | Path = "<text>") -> Plan:
    """A QGroundControl ``.plan`` document -> Plan. Raises FileFormatError (``PATH:LINE`` for JSON syntax,
    ``PATH:KEY`` for a bad value)."""
    try:
        doc = json.loads(text, parse_constant=_no_constant)
    except json.JSONDecodeError as exc:
        raise FileFormatError(path, exc.lineno, f"not JSON: {exc.msg} (column {exc.colno})") from None
    except (ValueError, RecursionError) as exc:
        raise FileFormatError(path, None, f"not a plan: {exc}") from None
    try:
        if _get(doc, "fileType", "", str) != "Plan":
            raise _Bad("fileType", f"expected \"Plan\", got {doc['fileType']!r}")
        if _get(doc, "version", "", int) != 1:
            raise _Bad("version", f"plan file version {doc['version']} is not supported (expected 1)")
        mission = _get(doc, "mission", "", dict)
        if _get(mission, "version", "mission", int) != 2:
            raise _Bad("mission.version", f"mission version {mission['version']} is not supported (expected 2)")
        items = [_mission_item(it, f"mission.items[{i}]")
                 for i, it in enumerate(_get(mission, "items", "mission", list))]
        home_v = mission.get("plannedHomePosition")
        home = None if home_v is None else _coord(home_v, "mission.plannedHomePosition", 3)
        speeds = [_get(mission, k, "mission", (int, float), required=False) for k in ("cruiseSpeed", "hoverSpeed")]
        fence = _fence(_get(doc, "geoFence", "", dict, required=False))
        rally = _rally(_get(doc, "rallyPoints", "", dict, required=False))
    except _Bad as bad:
        raise FileFormatError(path, bad.where, bad.reason) from None
    except ValueError as exc:
        raise FileFormatError(path, None, str(exc)) from None
    return Plan(mission=renumber(items, MISSION), fence=renumber(fence, FENCE), rally=renumber(rally, RALLY),
                home=None if home is None else (home[0], home[1], home[2]),
                cruise_speed_m_s=None if speeds[0] is None else float(speeds[0]),
                hover_speed_m_s=None if speeds[1] is None else float(speeds[1]))


def read_plan_json(path: str | Path) -> Plan:
    return parse_plan_json(read_text(path), path)


# ------------------------------------------------------------------------------------------------- writing

def _item_json(item: MissionItem, jump_id: int) -> dict[str, Any]:
    it = for_file(item)
    x, y = file_xy(it)
    out: dict[str, Any] = {
        "autoContinue": bool(it.autocontinue), "command": it.command, "doJumpId": jump_id, "frame": it.frame,
        "params": [_num(it.param1), _num(it.param2), _num(it.param3), _num(it.param4), x, y, _num(it.z)],
        "type": "SimpleItem"}
    if it.frame in ALT_MODE:
        out |= {"AMSLAltAboveTerrain": None, "Altitude": _num(it.z), "AltitudeMode": ALT_MODE[it.frame]}
    return dict(sorted(out.items()))


def _fence_json(items: tuple[MissionItem, ...]) -> dict[str, Any]:
    """Fence items -> geoFence. Raises ValueError for items that are not a well-formed fence."""
    polygons: list[dict[str, Any]] = []
    circles: list[dict[str, Any]] = []
    i = 0
    while i < len(items):
        it = items[i]
        if it.command in POLYGON_CMDS:
            n = int(it.param1) if math.isfinite(it.param1) else 0
            verts = items[i:i + n]
            if n < 3 or len(verts) < n or any(v.command != it.command or v.param1 != it.param1 for v in verts):
                raise ValueError(f"fence item {i}: a polygon of {it.param1:g} vertices is not followed by its "
                                 "vertices")
            polygons.append({"inclusion": it.command == POLYGON_CMDS[0],
                             "polygon": [list(file_xy(v)) for v in verts], "version": 1})
            i += n
        elif it.command in CIRCLE_CMDS:
            lat, lon = file_xy(it)
            circles.append({"circle": {"center": [lat, lon], "radius": _num(it.param1)},
                            "inclusion": it.command == CIRCLE_CMDS[0], "version": 1})
            i += 1
        else:
            raise ValueError(f"fence item {i}: command {it.command} is not a fence command")
    return {"circles": circles, "polygons": polygons, "version": 2}


def _rally_json(items: tuple[MissionItem, ...]) -> dict[str, Any]:
    for i, it in enumerate(items):
        if it.command != RALLY_CMD:
            raise ValueError(f"rally item {i}: command {it.command} is not MAV_CMD_NAV_RALLY_POINT")
    return {"points": [[*file_xy(it), _num(it.z)] for it in items], "version": 2}


def format_plan_json(plan: Plan) -> str:
    """The ``.plan`` text of ``plan``. Raises ValueError for fence / rally items that QGroundControl's
    layout cannot hold."""
    mission: dict[str, Any] = {
        "cruiseSpeed": plan.cruise_speed_m_s if plan.cruise_speed_m_s is not None else 2.0,
        "firmwareType": mav.MAV_AUTOPILOT_PX4, "globalPlanAltitudeMode": 1,
        "hoverSpeed": plan.hover_speed_m_s if plan.hover_speed_m_s is not None else 2.0,
        "items": [_item_json(it, i + 1) for i, it in enumerate(plan.mission)],
        "plannedHomePosition": list(plan.home) if plan.home is not None else [0.0, 0.0, 0.0],
        "vehicleType": mav.MAV_TYPE_QUADROTOR, "version": 2}
    doc = {"fileType": "Plan", "geoFence": _fence_json(plan.fence), "groundStation": GROUND_STATION,
           "mission": mission, "rallyPoints": _rally_json(plan.rally), "version": 1}
    return json.dumps(doc, indent=4, allow_nan=False) + "\n"


def write_plan_json(path: str | Path, plan: Plan) -> None:
    write_text_atomic(path, format_plan_json(plan))
