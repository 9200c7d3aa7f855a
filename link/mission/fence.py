"""Geofence and rally items as PX4 and QGroundControl exchange them (MISSION_TYPE_FENCE / MISSION_TYPE_RALLY):
build them, check them, parse them, and PX4's containment tests (``navigator/geofence.cpp``).

On the wire every item is a ``MissionItem`` in a global frame, x/y = lat/lon degE7, z = alt m:

* MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION / _EXCLUSION (5001 / 5002): one item per vertex, param1 = the
  polygon's vertex count (>= 3), the vertices of one polygon consecutive;
* MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION / _EXCLUSION (5003 / 5004): one item, param1 = radius m (> 0);
* MAV_CMD_NAV_RALLY_POINT (5100): one item per point.

``check_items`` is what both the ground station (before it sends) and the vehicle (before it stores) run:
the first problem as (MAV_MISSION_RESULT, one-line reason), or None. Containment is PX4's: inside a circle
when the distance to its centre is < radius; inside a polygon by PNPOLY (a point exactly on an edge may count
either way); a position violates the fence when it is outside any inclusion or inside any exclusion (PX4
checks every region, ``Geofence::isInsidePolygonOrCircle``). The geometry works in local ENU metres around
an origin (the vehicle's home); altitudes of fence items are not used, as in PX4.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from link.dialect import mav
from link.frames import geodetic_to_enu
from link.mission.items import FENCE, RALLY, MissionItem

POLY_IN = mav.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION
POLY_EX = mav.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION
CIRCLE_IN = mav.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION
CIRCLE_EX = mav.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION
RALLY_POINT = mav.MAV_CMD_NAV_RALLY_POINT
FENCE_COMMANDS = frozenset({POLY_IN, POLY_EX, CIRCLE_IN, CIRCLE_EX})
#: The frames PX4's geofence accepts (``Geofence::insidePolygon``): lat/lon, altitude either way.
GLOBAL_FRAMES = frozenset({mav.MAV_FRAME_GLOBAL, mav.MAV_FRAME_GLOBAL_INT, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                           mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT})
#: The frame our builders write (QGroundControl's for fence and rally items).
FRAME = mav.MAV_FRAME_GLOBAL_INT
#: Largest circle radius accepted, m (PX4 has no limit; this keeps a typo of 1e9 out).
MAX_RADIUS_M = 100_000.0
#: Most vertices in one polygon.
MAX_VERTICES = 256


class FenceError(ValueError):
    """A fence or rally plan that cannot be sent or stored; ``result`` is the MAV_MISSION_RESULT a vehicle
    answers it with, the message says why in one line."""

    def __init__(self, reason: str, result: int = mav.MAV_MISSION_ERROR) -> None:
        super().__init__(reason)
        self.result = result


@dataclass(frozen=True)
class Circle:
    """An inclusion (or exclusion) circle: centre lat/lon deg, radius m."""

    lat_deg: float
    lon_deg: float
    radius_m: float
    inclusion: bool = True


@dataclass(frozen=True)
class Polygon:
    """An inclusion (or exclusion) polygon: its vertices (lat deg, lon deg), in order, not closed."""

    vertices: tuple[tuple[float, float], ...]
    inclusion: bool = True


@dataclass(frozen=True)
class RallyPoint:
    """A rally (safe) point: lat/lon deg, altitude m (the item's z, in its frame)."""

    lat_deg: float
    lon_deg: float
    alt_m: float = 0.0


Region = Circle | Polygon


def _check_latlon(lat: float, lon: float, where: str) -> None:
    if not (math.isfinite(lat) and math.isfinite(lon)):
        raise FenceError(f"{where}: latitude/longitude must be finite, got {lat!r}, {lon!r}",
                         mav.MAV_MISSION_INVALID_PARAM5_X)
    if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
        raise FenceError(f"{where}: latitude {lat:g} / longitude {lon:g} out of range",
                         mav.MAV_MISSION_INVALID_PARAM5_X)


def _check_region(r: Region, i: int) -> None:
    where = f"region {i + 1}"
    if isinstance(r, Circle):
        _check_latlon(r.lat_deg, r.lon_deg, where)
        if not (math.isfinite(r.radius_m) and 0.0 < r.radius_m <= MAX_RADIUS_M):
            raise FenceError(f"{where}: circle radius must be in (0, {MAX_RADIUS_M:g}] m, got {r.radius_m!r}",
                             mav.MAV_MISSION_INVALID_PARAM1)
        return
    if not 3 <= len(r.vertices) <= MAX_VERTICES:
        raise FenceError(f"{where}: a polygon needs 3..{MAX_VERTICES} vertices, got {len(r.vertices)}",
                         mav.MAV_MISSION_INVALID_PARAM1)
    for j, (lat, lon) in enumerate(r.vertices):
        _check_latlon(lat, lon, f"{where} vertex {j + 1}")


def fence_items(regions: Sequence[Region], *, frame: int = FRAME) -> list[MissionItem]:
    """``regions`` as MISSION_TYPE_FENCE items (seq 0..n-1). Raises FenceError for a bad region."""
    items: list[MissionItem] = []

    def add(command: int, p1: float, lat: float, lon: float) -> None:
        items.append(MissionItem(seq=len(items), frame=frame, command=command, current=0, autocontinue=0,
                                 param1=p1, param2=0.0, param3=0.0, param4=0.0, x=round(lat * 1e7),
                                 y=round(lon * 1e7), z=0.0, mission_type=FENCE))

    for i, r in enumerate(regions):
        _check_region(r, i)
        if isinstance(r, Circle):
            add(CIRCLE_IN if r.inclusion else CIRCLE_EX, float(r.radius_m), r.lat_deg, r.lon_deg)
        else:
            for lat, lon in r.vertices:
                add(POLY_IN if r.inclusion else POLY_EX, float(len(r.vertices)), lat, lon)
    return items


def rally_items(points: Sequence[RallyPoint], *, frame: int = mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT) -> list[
        MissionItem]:
    """``points`` as MISSION_TYPE_RALLY items (seq 0..n-1). Raises FenceError for a bad point."""
    items = []
    for i, p in enumerate(points):
        _check_latlon(p.lat_deg, p.lon_deg, f"rally point {i + 1}")
        if not math.isfinite(p.alt_m):
            raise FenceError(f"rally point {i + 1}: altitude must be finite, got {p.alt_m!r}",
                             mav.MAV_MISSION_INVALID_PARAM7)
        items.append(MissionItem(seq=i, frame=frame, command=RALLY_POINT, current=0, autocontinue=0,
                                 param1=0.0, param2=0.0, param3=0.0, param4=0.0, x=round(p.lat_deg * 1e7),
                                 y=round(p.lon_deg * 1e7), z=float(p.alt_m), mission_type=RALLY))
    return items


def _item_latlon(it: MissionItem, where: str) -> tuple[float, float]:
    if it.frame not in GLOBAL_FRAMES:
        raise FenceError(f"{where}: frame {it.frame} is not a global frame", mav.MAV_MISSION_UNSUPPORTED_FRAME)
    lat, lon = it.x / 1e7, it.y / 1e7
    _check_latlon(lat, lon, where)
    return lat, lon


def parse_fence(items: Sequence[MissionItem]) -> list[Region]:
    """MISSION_TYPE_FENCE items -> regions. Raises FenceError (the first problem) for anything PX4 would
    refuse or misread: an unknown command, a non-global frame, a bad coordinate, a radius <= 0 or NaN, a
    polygon of fewer than 3 vertices or whose items disagree on its vertex count."""
    regions: list[Region] = []
    i = 0
    while i < len(items):
        it = items[i]
        where = f"item {i}"
        if it.command in (CIRCLE_IN, CIRCLE_EX):
            lat, lon = _item_latlon(it, where)
            if not (math.isfinite(it.param1) and 0.0 < it.param1 <= MAX_RADIUS_M):
                raise FenceError(f"{where}: circle radius (param1) must be in (0, {MAX_RADIUS_M:g}] m, "
                                 f"got {it.param1!r}", mav.MAV_MISSION_INVALID_PARAM1)
            regions.append(Circle(lat, lon, float(it.param1), it.command == CIRCLE_IN))
            i += 1
        elif it.command in (POLY_IN, POLY_EX):
            n = it.param1
            if not (math.isfinite(n) and n == int(n) and 3 <= n <= MAX_VERTICES):
                raise FenceError(f"{where}: polygon vertex count (param1) must be a whole 3..{MAX_VERTICES}, "
                                 f"got {n!r}", mav.MAV_MISSION_INVALID_PARAM1)
            count = int(n)
            group = items[i:i + count]
            if len(group) < count:
                raise FenceError(f"{where}: polygon of {count} vertices but only {len(group)} items follow",
                                 mav.MAV_MISSION_INVALID_PARAM1)
            vertices = []
            for j, v in enumerate(group):
                if v.command != it.command or v.param1 != it.param1:
                    raise FenceError(f"item {i + j}: vertex {j + 1} of the polygon at item {i} has command "
                                     f"{v.command} / count {v.param1!r}, expected {it.command} / {count}",
                                     mav.MAV_MISSION_INVALID_PARAM1)
                vertices.append(_item_latlon(v, f"item {i + j}"))
            regions.append(Polygon(tuple(vertices), it.command == POLY_IN))
            i += count
        else:
            raise FenceError(f"{where}: command {it.command} is not a fence command (5001-5004)",
                             mav.MAV_MISSION_UNSUPPORTED)
    return regions


def parse_rally(items: Sequence[MissionItem]) -> list[RallyPoint]:
    """MISSION_TYPE_RALLY items -> rally points. Raises FenceError for a non-rally command or a bad position."""
    points = []
    for i, it in enumerate(items):
        if it.command != RALLY_POINT:
            raise FenceError(f"item {i}: command {it.command} is not MAV_CMD_NAV_RALLY_POINT (5100)",
                             mav.MAV_MISSION_UNSUPPORTED)
        lat, lon = _item_latlon(it, f"item {i}")
        if not math.isfinite(it.z):
            raise FenceError(f"item {i}: altitude must be finite, got {it.z!r}", mav.MAV_MISSION_INVALID_PARAM7)
        points.append(RallyPoint(lat, lon, float(it.z)))
    return points


def check_items(mission_type: int, items: Sequence[MissionItem]) -> tuple[int, str] | None:
    """The first problem of a fence or rally upload as (MAV_MISSION_RESULT, reason); None when it is fine (and
    for missions, which this module does not judge)."""
    try:
        if mission_type == FENCE:
            parse_fence(items)
        elif mission_type == RALLY:
            parse_rally(items)
    except FenceError as exc:
        return exc.result, str(exc)
    return None


# --- geometry, local ENU metres ------------------------------------------------------------------
@dataclass(frozen=True)
class LocalRegion:
    """A region in local ENU metres: a circle (``centre``, ``radius_m``) or a polygon (``vertices``)."""

    inclusion: bool
    vertices: tuple[tuple[float, float], ...] = ()
    centre: tuple[float, float] = (0.0, 0.0)
    radius_m: float = 0.0

    @property
    def is_circle(self) -> bool:
        return not self.vertices

    def contains(self, e_m: float, n_m: float) -> bool:
        """PX4's test: strictly within the radius; PNPOLY for a polygon."""
        if self.is_circle:
            de, dn = e_m - self.centre[0], n_m - self.centre[1]
            return de * de + dn * dn < self.radius_m * self.radius_m
        return inside_polygon(self.vertices, e_m, n_m)

    def allows(self, e_m: float, n_m: float) -> bool:
        """True when (e, n) satisfies this region: inside an inclusion, outside an exclusion."""
        return self.contains(e_m, n_m) == self.inclusion


def inside_polygon(vertices: Sequence[tuple[float, float]], x: float, y: float) -> bool:
    """PNPOLY (W. R. Franklin), as PX4's ``Geofence::insidePolygon``: crossings of a ray from (x, y)."""
    inside = False
    n = len(vertices)
    j = n - 1
    for i in range(n):
        xi, yi = vertices[i]
        xj, yj = vertices[j]
        if (yi > y) != (yj > y) and x < (xj - xi) * (y - yi) / (yj - yi) + xi:
            inside = not inside
        j = i
    return inside


def to_local(region: Region, origin: tuple[float, float, float]) -> LocalRegion:
    """``region`` in ENU metres around ``origin`` (lat deg, lon deg, alt m)."""
    def en(lat: float, lon: float) -> tuple[float, float]:
        p = geodetic_to_enu(lat, lon, origin[2], origin)
        return float(p[0]), float(p[1])

    if isinstance(region, Circle):
        return LocalRegion(region.inclusion, centre=en(region.lat_deg, region.lon_deg), radius_m=region.radius_m)
    return LocalRegion(region.inclusion, vertices=tuple(en(lat, lon) for lat, lon in region.vertices))


def allowed(regions: Sequence[LocalRegion], e_m: float, n_m: float) -> bool:
    """True when (e, n) is inside every inclusion and outside every exclusion (no regions: True)."""
    return all(r.allows(e_m, n_m) for r in regions)
