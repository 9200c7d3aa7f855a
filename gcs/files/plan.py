"""``Plan``: what a plan file holds (mission, geofence and rally items as ``link.mission.MissionItem``s, the
planned home), and the checks every reader applies to an item.

Fence and rally items follow what PX4 and QGroundControl exchange with MISSION_TYPE_FENCE / RALLY:
MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION / EXCLUSION (5001 / 5002, param1 = the polygon's vertex count, one
item per vertex), MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION / EXCLUSION (5003 / 5004, param1 = radius m),
MAV_CMD_NAV_RALLY_POINT (5100); x / y = lat / lon degE7, z = altitude m, a global frame.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, replace

import numpy as np

from link.dialect import mav
from link.mission import FENCE, MISSION, RALLY, MissionItem

POLYGON_CMDS = (mav.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, mav.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION)
CIRCLE_CMDS = (mav.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, mav.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION)
RALLY_CMD = mav.MAV_CMD_NAV_RALLY_POINT
GLOBAL_FRAMES = (mav.MAV_FRAME_GLOBAL, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT, mav.MAV_FRAME_GLOBAL_TERRAIN_ALT,
                 mav.MAV_FRAME_GLOBAL_INT, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mav.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT)
#: The ``_INT`` frames (deprecated by MAVLink: MISSION_ITEM_INT already says x / y are integers) -> the frame
#: files carry. The vehicle flies both alike.
FILE_FRAME = {mav.MAV_FRAME_GLOBAL_INT: mav.MAV_FRAME_GLOBAL,
              mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: mav.MAV_FRAME_GLOBAL_RELATIVE_ALT,
              mav.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT: mav.MAV_FRAME_GLOBAL_TERRAIN_ALT}


@dataclass(frozen=True)
class Plan:
    """A mission with its geofence and rally points. ``home``: the planned home (lat deg, lon deg, alt m AMSL)
    or None; speeds in m/s (QGroundControl's ``cruiseSpeed`` / ``hoverSpeed``), None if the file has none."""

    mission: tuple[MissionItem, ...] = ()
    fence: tuple[MissionItem, ...] = ()
    rally: tuple[MissionItem, ...] = ()
    home: tuple[float, float, float] | None = None
    cruise_speed_m_s: float | None = None
    hover_speed_m_s: float | None = None

    def counts(self) -> dict[str, int]:
        return {"mission": len(self.mission), "fence": len(self.fence), "rally": len(self.rally)}


@functools.cache
def xy_scale(frame: int) -> float:
    """MISSION_ITEM_INT x / y per file unit in ``frame`` (1e7 for degrees, 1e4 for local metres, 1 otherwise),
    as ``link.mission.MissionItem.from_message`` converts a float MISSION_ITEM: the one place that decides."""
    probe = mav.MAVLink_mission_item_message(0, 0, 0, frame, 0, 0, 0, 0, 0, 0, 0, 1.0, 0.0, 0.0)
    return float(MissionItem.from_message(probe).x)


def command_name(command: int) -> str | None:
    entry = mav.enums["MAV_CMD"].get(command)
    return None if entry is None or entry.name.endswith("ENUM_END") else str(entry.name)


def make_item(seq: int, frame: int, command: int, params: tuple[float, float, float, float],
              x_file: float, y_file: float, z: float, *, current: int = 0, autocontinue: int = 1,
              mission_type: int = MISSION) -> MissionItem:
    """A checked item from file values (x / y in degrees for global frames). Raises ValueError."""
    if command_name(command) is None:
        raise ValueError(f"unknown command {command} (not a MAV_CMD)")
    if frame not in mav.enums["MAV_FRAME"] or mav.enums["MAV_FRAME"][frame].name.endswith("ENUM_END"):
        raise ValueError(f"unknown frame {frame} (not a MAV_FRAME)")
    for name, v in (("x", x_file), ("y", y_file)):
        if not math.isfinite(v):
            raise ValueError(f"{name} (param {5 if name == 'x' else 6}) is {v!r}; positions must be finite")
    if any(math.isinf(p) for p in (*params, z)):
        raise ValueError("a parameter is infinite")
    if frame in GLOBAL_FRAMES and not (-90.0 <= x_file <= 90.0 and -180.0 <= y_file <= 180.0):
        raise ValueError(f"latitude {x_file!r} / longitude {y_file!r} out of range")
    scale = xy_scale(frame)
    if abs(x_file * scale) >= 2**31 or abs(y_file * scale) >= 2**31:
        raise ValueError(f"x / y {x_file!r}, {y_file!r} beyond MISSION_ITEM_INT's int32 in frame {frame}")
    if current not in (0, 1) or autocontinue not in (0, 1):
        raise ValueError(f"current and autocontinue must be 0 or 1, got {current}, {autocontinue}")
    return MissionItem(seq=seq, frame=frame, command=command, current=current, autocontinue=autocontinue,
                       param1=float(params[0]), param2=float(params[1]), param3=float(params[2]),
                       param4=float(params[3]), x=round(x_file * scale), y=round(y_file * scale), z=float(z),
                       mission_type=mission_type)


def file_xy(item: MissionItem) -> tuple[float, float]:
    """The item's x / y in file units (degrees for global frames)."""
    scale = xy_scale(item.frame)
    return item.x / scale, item.y / scale


def for_file(item: MissionItem) -> MissionItem:
    """The item as files carry it (``_INT`` frames as their plain names)."""
    return replace(item, frame=FILE_FRAME.get(item.frame, item.frame))


def f32_text(v: float) -> str:
    """The shortest text that reads back as the same float32 (the wire's param1..4 and z): ``0.3``, not
    ``0.30000001192092896``; ``nan`` for NaN. Raises ValueError for infinities and values beyond float32."""
    if math.isnan(v):
        return "nan"
    with np.errstate(over="raise"):
        try:
            x = np.float32(v)
        except FloatingPointError:
            raise ValueError(f"{v!r} is beyond float32") from None
    if not np.isfinite(x):
        raise ValueError(f"{v!r} cannot be written to a plan file")
    return str(x)


def same_item(a: MissionItem, b: MissionItem) -> bool:
    """Equality as on the wire: float fields compared as float32, NaN equal to NaN."""
    fa, fb = vars(a), vars(b)

    def same(x: object, y: object) -> bool:
        if isinstance(x, float) and isinstance(y, float):
            return bool(np.float32(x) == np.float32(y)) or (math.isnan(x) and math.isnan(y))
        return x == y

    return all(same(fa[k], fb[k]) for k in fa)


def renumber(items: list[MissionItem], mission_type: int) -> tuple[MissionItem, ...]:
    """Items with seq 0..n-1, of ``mission_type``; ``current`` on the first mission item only."""
    return tuple(replace(it, seq=i, mission_type=mission_type,
                         current=int(i == 0 and mission_type == MISSION)) for i, it in enumerate(items))


__all__ = ["CIRCLE_CMDS", "FENCE", "GLOBAL_FRAMES", "MISSION", "POLYGON_CMDS", "Plan", "RALLY", "RALLY_CMD",
           "command_name", "file_xy", "for_file", "f32_text", "make_item", "renumber", "same_item", "xy_scale"]
