"""Geofence and rally points for ground-station code: the regions and points of ``link.mission.fence`` (what
goes on the wire, the checks the vehicle also runs, PX4's containment) and their conversion from and to local
ENU metres around the vehicle's home, the way the TUI edits and draws them.

    from gcs.client.geofence import Circle, circle_enu
    await vehicle.mission.upload_fence([circle_enu(vehicle.state.home, 0, 0, 30)])
    regions = await vehicle.mission.download_fence()

A bad region raises ``FenceError`` (a ValueError) with a one-line reason before anything is sent.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import pymap3d

from gcs.client.state import Home
from link.mission.fence import (
    Circle,
    FenceError,
    LocalRegion,
    Polygon,
    RallyPoint,
    Region,
    allowed,
    check_items,
    fence_items,
    parse_fence,
    parse_rally,
    rally_items,
)

__all__ = ["Circle", "FenceError", "FenceShape", "LocalRegion", "Polygon", "RallyPoint", "Region", "allowed",
           "check_items", "circle_enu", "fence_items", "parse_fence", "parse_rally", "polygon_enu", "rally_enu",
           "rally_items", "rally_point_enu", "region_enu", "shape_outline"]


def _latlon(home: Home, e_m: float, n_m: float) -> tuple[float, float]:
    if not (math.isfinite(e_m) and math.isfinite(n_m)):
        raise FenceError(f"east/north must be finite, got {e_m!r}, {n_m!r}")
    lat, lon, _ = pymap3d.enu2geodetic(e_m, n_m, 0.0, home.lat_deg, home.lon_deg, home.alt_m)
    return float(lat), float(lon)


def _en(home: Home, lat: float, lon: float) -> tuple[float, float]:
    e, n, _ = pymap3d.geodetic2enu(lat, lon, home.alt_m, home.lat_deg, home.lon_deg, home.alt_m)
    return float(e), float(n)


def circle_enu(home: Home, e_m: float, n_m: float, radius_m: float, inclusion: bool = True) -> Circle:
    """A circle centred ``e_m`` east, ``n_m`` north of home."""
    return Circle(*_latlon(home, e_m, n_m), radius_m, inclusion)


def polygon_enu(home: Home, vertices_en_m: Sequence[tuple[float, float]], inclusion: bool = True) -> Polygon:
    """A polygon of (east, north) m vertices around home."""
    return Polygon(tuple(_latlon(home, e, n) for e, n in vertices_en_m), inclusion)


def rally_point_enu(home: Home, e_m: float, n_m: float, alt_m: float) -> RallyPoint:
    """A rally point ``e_m`` east, ``n_m`` north of home, ``alt_m`` above it (the item's relative altitude)."""
    return RallyPoint(*_latlon(home, e_m, n_m), alt_m)


@dataclass(frozen=True)
class FenceShape:
    """A region in ENU metres around home, as the editor and the track plot use it: a circle (``centre_en_m``,
    ``radius_m``) or a polygon (``vertices_en_m``)."""

    inclusion: bool
    centre_en_m: tuple[float, float] = (0.0, 0.0)
    radius_m: float = 0.0
    vertices_en_m: tuple[tuple[float, float], ...] = ()

    @property
    def is_circle(self) -> bool:
        return not self.vertices_en_m

    @property
    def kind(self) -> str:
        return ("incl " if self.inclusion else "excl ") + ("circle" if self.is_circle else "polygon")

    def to_region(self, home: Home) -> Region:
        if self.is_circle:
            return circle_enu(home, *self.centre_en_m, self.radius_m, self.inclusion)
        return polygon_enu(home, self.vertices_en_m, self.inclusion)


def region_enu(home: Home, region: Region) -> FenceShape:
    """A region (as downloaded) in ENU metres around ``home``."""
    if isinstance(region, Circle):
        return FenceShape(region.inclusion, _en(home, region.lat_deg, region.lon_deg), region.radius_m)
    return FenceShape(region.inclusion, vertices_en_m=tuple(_en(home, lat, lon) for lat, lon in region.vertices))


def rally_enu(home: Home, point: RallyPoint) -> tuple[float, float, float]:
    """A rally point as (east, north, alt) m around ``home``."""
    return (*_en(home, point.lat_deg, point.lon_deg), point.alt_m)


def shape_outline(shape: FenceShape, segments: int = 48) -> list[tuple[float, float]]:
    """The closed outline of ``shape`` (first point repeated last), for drawing."""
    if shape.is_circle:
        (ce, cn), r = shape.centre_en_m, shape.radius_m
        return [(ce + r * math.cos(2 * math.pi * i / segments), cn + r * math.sin(2 * math.pi * i / segments))
                for i in range(segments + 1)]
    return [*shape.vertices_en_m, shape.vertices_en_m[0]] if shape.vertices_en_m else []
