"""The TUI's fence and rally plans (pure, no Textual): what the mission screen's Fence and Rally views edit and
the track plot draws, in ENU metres around home like the waypoints, and the checks of their forms.

A fence is a list of ``gcs.client.geofence.FenceShape`` (inclusion or exclusion, circle or polygon); rally
points are (east, north, alt) m. ``to_items(home)`` gives the wire items (``FenceError``, a ValueError, for a
bad shape); ``from_items(items, home)`` the plan of downloaded items.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from gcs.client.geofence import (
    FenceShape,
    fence_items,
    parse_fence,
    parse_rally,
    rally_enu,
    rally_items,
    rally_point_enu,
    region_enu,
)
from gcs.client.state import Home
from gcs.tui.models import MAX_HEIGHT_M, MAX_OFFSET_M, parse_number
from link.mission import MissionItem
from link.mission.fence import MAX_VERTICES


def _offset(value: float, what: str) -> float:
    if not -MAX_OFFSET_M <= value <= MAX_OFFSET_M:
        raise ValueError(f"{what} must be in [{-MAX_OFFSET_M:g}, {MAX_OFFSET_M:g}] m, got {value:g}")
    return value


def parse_pair(text: str, what: str) -> tuple[float, float]:
    """``"E,N"`` (comma or space) -> two finite offsets in range; ValueError otherwise."""
    parts = text.replace(",", " ").split()
    if len(parts) != 2:
        raise ValueError(f"{what}: expected 'E,N', got {text.strip()!r}")
    e, n = (parse_number(p, what) for p in parts)
    return _offset(e, f"{what} east"), _offset(n, f"{what} north")


def parse_shape(texts: dict[str, str]) -> FenceShape:
    """The fence form -> a FenceShape. ``kind`` "incl" or "excl"; ``vertices`` "E,N; E,N; E,N" makes a polygon,
    empty makes a circle of ``centre`` "E,N" and ``radius`` m. ValueError with a one-line reason."""
    kind = texts["kind"].strip().lower()
    if kind not in ("incl", "excl", "inclusion", "exclusion"):
        raise ValueError(f"kind: 'incl' or 'excl', got {texts['kind'].strip()!r}")
    inclusion = kind.startswith("incl")
    vertices_text = texts["vertices"].strip()
    if vertices_text:
        vertices = tuple(parse_pair(v, f"vertex {i + 1}") for i, v in enumerate(vertices_text.split(";"))
                         if v.strip())
        if not 3 <= len(vertices) <= MAX_VERTICES:
            raise ValueError(f"a polygon needs 3..{MAX_VERTICES} vertices 'E,N; E,N; E,N', got {len(vertices)}")
        return FenceShape(inclusion, vertices_en_m=vertices)
    centre = parse_pair(texts["centre"], "centre")
    radius = parse_number(texts["radius"], "radius")
    if not 0.0 < radius <= MAX_OFFSET_M:
        raise ValueError(f"radius must be in (0, {MAX_OFFSET_M:g}] m, got {radius:g}")
    return FenceShape(inclusion, centre_en_m=centre, radius_m=radius)


def shape_texts(s: FenceShape) -> dict[str, str]:
    """The form's initial texts for ``s`` (the inverse of ``parse_shape``)."""
    return {"kind": "incl" if s.inclusion else "excl", "centre": f"{s.centre_en_m[0]:g},{s.centre_en_m[1]:g}",
            "radius": f"{s.radius_m:g}",
            "vertices": "; ".join(f"{e:g},{n:g}" for e, n in s.vertices_en_m)}


def parse_rally_point(texts: dict[str, str]) -> tuple[float, float, float]:
    """The rally form -> (east, north, alt) m; ValueError with a one-line reason."""
    e = _offset(parse_number(texts["e"], "east"), "east")
    n = _offset(parse_number(texts["n"], "north"), "north")
    alt = parse_number(texts["alt"], "altitude")
    if not 0.0 <= alt <= MAX_HEIGHT_M:
        raise ValueError(f"altitude must be in [0, {MAX_HEIGHT_M:g}] m, got {alt:g}")
    return e, n, alt


def describe(s: FenceShape) -> tuple[str, str, str]:
    """(kind, where, size) for the table."""
    if s.is_circle:
        return s.kind, f"{s.centre_en_m[0]:.1f}, {s.centre_en_m[1]:.1f}", f"r {s.radius_m:g} m"
    es, ns = [v[0] for v in s.vertices_en_m], [v[1] for v in s.vertices_en_m]
    where = f"{sum(es) / len(es):.1f}, {sum(ns) / len(ns):.1f}"
    return s.kind, where, f"{len(s.vertices_en_m)} vertices"


class FencePlan:
    """The fence being edited: ``shapes`` in order."""

    def __init__(self, shapes: Sequence[FenceShape] = ()) -> None:
        self.shapes: list[FenceShape] = list(shapes)

    def add(self, after: int | None = None) -> int:
        """A new inclusion circle of 20 m around home after ``after`` (default: at the end); its index."""
        i = len(self.shapes) if after is None else after + 1
        self.shapes.insert(i, FenceShape(True, (0.0, 0.0), 20.0))
        return i

    def to_items(self, home: Home) -> list[MissionItem]:
        return fence_items([s.to_region(home) for s in self.shapes])

    @classmethod
    def from_items(cls, items: Sequence[MissionItem], home: Home) -> FencePlan:
        return cls([region_enu(home, r) for r in parse_fence(items)])


class RallyPlan:
    """The rally points being edited: (east, north, alt) m."""

    def __init__(self, points: Sequence[tuple[float, float, float]] = ()) -> None:
        self.points: list[tuple[float, float, float]] = list(points)

    def add(self, after: int | None = None) -> int:
        i = len(self.points) if after is None else after + 1
        self.points.insert(i, (0.0, 0.0, 10.0))
        return i

    def to_items(self, home: Home) -> list[MissionItem]:
        return rally_items([rally_point_enu(home, e, n, alt) for e, n, alt in self.points])

    @classmethod
    def from_items(cls, items: Sequence[MissionItem], home: Home) -> RallyPlan:
        return cls([rally_enu(home, p) for p in parse_rally(items)])


def finite_shape(s: FenceShape) -> bool:
    pts = [s.centre_en_m, *s.vertices_en_m]
    return all(math.isfinite(x) and math.isfinite(y) for x, y in pts) and math.isfinite(s.radius_m)
