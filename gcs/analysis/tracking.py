"""Mission tracking error: the distance of each position sample to the active leg, per leg.

The mission is the last upload this ground station sent (``/gcs/tx/MISSION_COUNT`` of mission type 0 and
the ``/gcs/tx/MISSION_ITEM_INT`` after it; the last copy of each seq wins). Item positions become ENU as
the vehicle does (``Autopilot.item_to_enu``): global frames around HOME_POSITION (relative altitude above
home, or AMSL minus home), MAV_FRAME_LOCAL_NED as (y, x, −z)·(1e-4, 1e-4, 1). Items without a position
(DO_*, RTL, LAND, lat = lon = 0) start no leg.

The active item is MISSION_CURRENT's ``seq`` (placed on vehicle time by its receive time) while its
``mission_state`` is ACTIVE (3); leg k runs from the previous positional item (or, for the first, from the
vehicle's position when k became current) to item k, and the error is the 3-D distance to that segment
(the perpendicular cross-track distance, or the distance to the nearer end beyond the segment's ends).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from gcs.analysis.load import Flight
from gcs.recorder.reader import columns
from gcs.recorder.writer import TX_PREFIX
from link.dialect import mav
from link.frames import geodetic_to_enu, ned_to_enu

_REL = frozenset({mav.MAV_FRAME_GLOBAL_RELATIVE_ALT, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT})
_AMSL = frozenset({mav.MAV_FRAME_GLOBAL, mav.MAV_FRAME_GLOBAL_INT})
_POSITIONAL = frozenset({mav.MAV_CMD_NAV_WAYPOINT, mav.MAV_CMD_NAV_LOITER_TIME, mav.MAV_CMD_NAV_TAKEOFF})
MISSION_ACTIVE = 3


@dataclass(frozen=True)
class Leg:
    """One flown leg: items ``from_seq`` -> ``to_seq`` (``from_seq`` None: from where the vehicle was),
    ends in ENU m, vehicle-time span, samples, RMS and max distance to the leg (m)."""

    from_seq: int | None
    to_seq: int
    from_enu_m: list[float]
    to_enu_m: list[float]
    t_s: list[float]
    samples: int
    rms_m: float
    max_m: float

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def uploaded_items(flight: Flight) -> list[dict[str, Any]]:
    """The last uploaded mission's MISSION_ITEM_INT objects, by seq."""
    counts = [m for m in flight.topics.get(TX_PREFIX + "MISSION_COUNT", ()) if m[2].get("mission_type", 0) == 0]
    since = counts[-1][0] if counts else -1
    n = int(counts[-1][2]["count"]) if counts else None
    items: dict[int, dict[str, Any]] = {}
    for log_ns, _pub, obj in flight.topics.get(TX_PREFIX + "MISSION_ITEM_INT", ()):
        if log_ns >= since and obj.get("mission_type", 0) == 0 and (n is None or obj["seq"] < n):
            items[int(obj["seq"])] = obj
    return [items[k] for k in sorted(items)]


def home(flight: Flight) -> tuple[float, float, float] | None:
    """The vehicle's last HOME_POSITION (lat deg, lon deg, alt m AMSL), or None."""
    msgs = flight.vehicle_messages("HOME_POSITION")
    if not msgs:
        return None
    h = msgs[-1][2]
    return h["latitude"] * 1e-7, h["longitude"] * 1e-7, h["altitude"] * 1e-3


def item_enu(item: dict[str, Any], home_lla: tuple[float, float, float] | None) -> np.ndarray | None:
    """ENU m of a positional item (NaN where the vehicle keeps its own value), or None without a position."""
    if item["command"] not in _POSITIONAL:
        return None
    frame, z = item["frame"], item["z"] if item["z"] is not None else math.nan
    takeoff = item["command"] == mav.MAV_CMD_NAV_TAKEOFF  # climbs where it is: e, n taken from the leg start
    if frame == mav.MAV_FRAME_LOCAL_NED:
        p = ned_to_enu(np.array([item["x"] * 1e-4, item["y"] * 1e-4, z]))
        return np.array([math.nan, math.nan, p[2]]) if takeoff else p
    if frame in _REL and takeoff:
        return np.array([math.nan, math.nan, z])
    if frame in _REL | _AMSL:
        if home_lla is None or (item["x"] == 0 and item["y"] == 0):
            return None
        e, n, _ = geodetic_to_enu(item["x"] * 1e-7, item["y"] * 1e-7, home_lla[2], home_lla)
        return np.array([e, n, z if frame in _REL else z - home_lla[2]])
    return None


def segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance (m) of points p (S, 3) to the segment a -> b (3,), all ENU m."""
    ab = b - a
    denom = float(np.dot(ab, ab))
    s = np.zeros(len(p)) if denom <= 1e-12 else np.clip((p - a) @ ab / denom, 0.0, 1.0)
    return np.linalg.norm(p - (a + s[:, None] * ab), axis=1)


def current_spans(flight: Flight) -> list[tuple[int, float, float]]:
    """(seq, t_start, t_end) in vehicle s, [start, end), while item seq was current and the mission active
    (the last span has no end: inf)."""
    msgs = flight.vehicle_messages("MISSION_CURRENT")
    if not msgs:
        return []
    c = columns(msgs, ["log_time_ns", "seq", "mission_state"])
    t = flight.to_vehicle_time(c["log_time_ns"])
    state = c["mission_state"] if np.any(c["mission_state"] != 0) else np.full(t.size, MISSION_ACTIVE)
    spans: list[tuple[int, float, float]] = []
    for k in range(t.size):
        end = float(t[k + 1]) if k + 1 < t.size else math.inf  # [start, end): the next message takes over
        active = state[k] == MISSION_ACTIVE
        if spans and active and spans[-1][0] == int(c["seq"][k]) and spans[-1][2] == float(t[k]):
            spans[-1] = (spans[-1][0], spans[-1][1], end)
        elif active:
            spans.append((int(c["seq"][k]), float(t[k]), end))
    return spans


def legs(flight: Flight) -> list[Leg]:
    """The flown legs with their tracking error (see the module docstring); [] for non-mission flights."""
    items = uploaded_items(flight)
    if not items:
        return []
    h = home(flight)
    points = {int(it["seq"]): item_enu(it, h) for it in items}
    out: list[Leg] = []
    for seq, t0, t1 in current_spans(flight):
        b = points.get(seq)
        sel = (flight.pos_t_s >= t0) & (flight.pos_t_s < t1) & np.all(np.isfinite(flight.pos_enu_m), axis=1)
        if b is None or not sel.any():
            continue
        prev = [k for k in points if k < seq and points[k] is not None]
        a = points[max(prev)] if prev else flight.pos_enu_m[np.argmax(sel)]
        b = np.where(np.isfinite(b), b, a)
        d = segment_distance(flight.pos_enu_m[sel], a, b)
        out.append(Leg(from_seq=max(prev) if prev else None, to_seq=seq, from_enu_m=[float(v) for v in a],
                       to_enu_m=[float(v) for v in b], t_s=[t0, min(t1, flight.span_s[1])], samples=int(d.size),
                       rms_m=float(np.sqrt(np.mean(d**2))), max_m=float(d.max())))
    return out
