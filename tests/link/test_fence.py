"""Fence and rally items (``link.mission.fence``): the wire form PX4/QGC use, round trips, every refusal with
its MAV_MISSION_RESULT and reason, and PX4's containment rules (circle strictly inside, PNPOLY, every region)."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest
from hypothesis import given
from hypothesis import strategies as st

from link.dialect import mav
from link.frames import DEFAULT_HOME
from link.mission import FENCE, RALLY
from link.mission.fence import (
    Circle,
    FenceError,
    LocalRegion,
    Polygon,
    RallyPoint,
    allowed,
    check_items,
    fence_items,
    inside_polygon,
    parse_fence,
    parse_rally,
    rally_items,
    to_local,
)

LAT, LON, _ = DEFAULT_HOME
SQUARE = ((LAT, LON), (LAT + 1e-4, LON), (LAT + 1e-4, LON + 1e-4), (LAT, LON + 1e-4))


def test_items_are_the_standard_commands_with_param1_radius_or_vertex_count() -> None:
    items = fence_items([Circle(LAT, LON, 12.5), Polygon(SQUARE, inclusion=False), Circle(LAT, LON, 3.0, False)])
    assert [it.command for it in items] == [5003, 5002, 5002, 5002, 5002, 5004]
    assert [it.param1 for it in items] == [12.5, 4.0, 4.0, 4.0, 4.0, 3.0]
    assert [it.seq for it in items] == list(range(6))
    assert {it.mission_type for it in items} == {FENCE} and {it.frame for it in items} == {mav.MAV_FRAME_GLOBAL_INT}
    assert (items[0].x, items[0].y) == (round(LAT * 1e7), round(LON * 1e7))
    rally = rally_items([RallyPoint(LAT, LON, 15.0)])
    assert (rally[0].command, rally[0].mission_type, rally[0].z) == (5100, RALLY, 15.0)


def test_round_trip_through_items() -> None:
    regions = [Circle(LAT, LON, 12.5), Polygon(SQUARE), Polygon(SQUARE[:3], inclusion=False)]
    back = parse_fence(fence_items(regions))
    assert [type(r) for r in back] == [Circle, Polygon, Polygon]
    assert [r.inclusion for r in back] == [True, True, False]
    assert isinstance(back[1], Polygon)
    for (lat, lon), (lat2, lon2) in zip(back[1].vertices, SQUARE, strict=True):
        assert lat == pytest.approx(lat2, abs=1e-7) and lon == pytest.approx(lon2, abs=1e-7)
    points = [RallyPoint(LAT, LON, 1.0), RallyPoint(-33.9, 151.2, -2.0)]
    assert [(round(p.lat_deg, 6), p.alt_m) for p in parse_rally(rally_items(points))] == [(LAT, 1.0), (-33.9, -2.0)]
    assert check_items(FENCE, fence_items(regions)) is None and check_items(RALLY, rally_items(points)) is None


@pytest.mark.parametrize(("region", "needle"), [
    (Polygon(SQUARE[:2]), "needs 3"), (Circle(LAT, LON, 0.0), "radius"), (Circle(LAT, LON, -1.0), "radius"),
    (Circle(LAT, LON, math.nan), "radius"), (Circle(LAT, LON, math.inf), "radius"),
    (Circle(math.nan, LON, 5.0), "finite"), (Circle(LAT, 181.0, 5.0), "out of range"),
    (Polygon(((LAT, LON), (LAT, math.nan), (LAT + 1, LON))), "vertex 2")])
def test_the_builder_refuses_bad_regions_with_one_line(region: Circle | Polygon, needle: str) -> None:
    with pytest.raises(FenceError, match=needle) as info:
        fence_items([Circle(LAT, LON, 5.0), region])
    assert "region 2" in str(info.value) and "\n" not in str(info.value)


def test_the_parser_refuses_what_px4_would_refuse_or_misread() -> None:
    poly = fence_items([Polygon(SQUARE)])
    circle = fence_items([Circle(LAT, LON, 5.0)])[0]
    cases = [
        ([replace(it, param1=2.0) for it in poly[:2]], mav.MAV_MISSION_INVALID_PARAM1, "whole 3"),
        (poly[:3], mav.MAV_MISSION_INVALID_PARAM1, "only 3 items follow"),
        ([*poly[:2], replace(poly[2], param1=3.0), poly[3]], mav.MAV_MISSION_INVALID_PARAM1, "vertex 3"),
        ([*poly[:2], replace(poly[2], command=5002), poly[3]], mav.MAV_MISSION_INVALID_PARAM1, "command 5002"),
        ([replace(it, param1=4.5) for it in poly], mav.MAV_MISSION_INVALID_PARAM1, "whole"),
        ([replace(circle, param1=math.nan)], mav.MAV_MISSION_INVALID_PARAM1, "radius"),
        ([replace(circle, param1=0.0)], mav.MAV_MISSION_INVALID_PARAM1, "radius"),
        ([replace(circle, frame=mav.MAV_FRAME_MISSION)], mav.MAV_MISSION_UNSUPPORTED_FRAME, "global"),
        ([replace(circle, command=16)], mav.MAV_MISSION_UNSUPPORTED, "not a fence command"),
    ]
    for items, result, needle in cases:
        with pytest.raises(FenceError, match=needle) as info:
            parse_fence(items)
        assert info.value.result == result
        assert check_items(FENCE, items) == (result, str(info.value))
    assert check_items(RALLY, [circle]) is not None  # a fence item is no rally point
    assert check_items(RALLY, [replace(rally_items([RallyPoint(LAT, LON)])[0], z=math.nan)]) is not None
    assert check_items(mav.MAV_MISSION_TYPE_MISSION, [circle]) is None  # missions are not judged here


def test_circle_is_strictly_inside_as_px4() -> None:
    c = LocalRegion(True, centre=(1.0, 2.0), radius_m=3.0)
    assert c.contains(1.0, 2.0) and c.contains(3.999, 2.0) and not c.contains(4.0, 2.0)  # on the boundary: out
    assert not c.contains(1.0, 5.0) and c.contains(1.0, -0.999)
    ex = replace(c, inclusion=False)
    assert ex.allows(10.0, 10.0) and not ex.allows(1.0, 2.0)


def test_polygon_inside_outside_and_concave() -> None:
    square = [(0.0, 0.0), (4.0, 0.0), (4.0, 4.0), (0.0, 4.0)]
    assert inside_polygon(square, 2.0, 2.0) and inside_polygon(square, 0.001, 3.999)
    assert not inside_polygon(square, -0.001, 2.0) and not inside_polygon(square, 2.0, 4.001)
    assert not inside_polygon(square, 5.0, 2.0) and not inside_polygon(square, 2.0, -1.0)
    notch = [(0.0, 0.0), (4.0, 0.0), (4.0, 4.0), (2.0, 1.0), (0.0, 4.0)]  # a V cut from the top
    assert inside_polygon(notch, 1.0, 1.0) and not inside_polygon(notch, 2.0, 3.0)
    assert inside_polygon(list(reversed(square)), 2.0, 2.0)  # either winding


@given(st.floats(-10, 10), st.floats(-10, 10))
def test_polygon_of_a_rectangle_agrees_with_the_box(x: float, y: float) -> None:
    rect = [(-3.0, -2.0), (5.0, -2.0), (5.0, 1.0), (-3.0, 1.0)]
    if min(abs(x + 3), abs(x - 5), abs(y + 2), abs(y - 1)) < 1e-9:
        return  # on an edge either answer is PNPOLY's
    assert inside_polygon(rect, x, y) == (-3 < x < 5 and -2 < y < 1)


def test_every_region_must_allow_the_point() -> None:
    inc = LocalRegion(True, centre=(0.0, 0.0), radius_m=10.0)
    hole = LocalRegion(False, vertices=((2.0, 2.0), (4.0, 2.0), (4.0, 4.0), (2.0, 4.0)))
    assert allowed([], 1e6, 1e6)
    assert allowed([inc, hole], 0.0, 0.0) and not allowed([inc, hole], 3.0, 3.0) and not allowed([inc, hole], 11, 0)


def test_to_local_around_home_in_metres() -> None:
    c = to_local(Circle(LAT + 1e-4, LON, 5.0), DEFAULT_HOME)
    assert c.centre[0] == pytest.approx(0.0, abs=0.01) and c.centre[1] == pytest.approx(11.09, abs=0.05)
    p = to_local(Polygon(SQUARE), DEFAULT_HOME)
    assert p.vertices[0] == pytest.approx((0.0, 0.0), abs=1e-6) and not p.is_circle
    assert p.contains(4.0, 5.0) and not p.contains(-1.0, 5.0)
