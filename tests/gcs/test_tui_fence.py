"""The mission screen's Fence and Rally views: the form checks (in memory), and ``v`` cycling Mission -> Fence ->
Rally -> Mission at 80x24 against the app's own ``sim-vehicle`` with upload, fetch and the track's shapes."""

from __future__ import annotations

import asyncio
import math

import pytest
from textual.widgets import DataTable, Input, Static

from gcs.client.geofence import FenceShape, shape_outline
from gcs.client.state import Home
from gcs.tui import GcsApp
from gcs.tui.fence_models import FencePlan, RallyPlan, parse_rally_point, parse_shape, shape_texts
from gcs.tui.fence_screen import FenceScreen, RallyScreen
from gcs.tui.flight import FlightScreen
from gcs.tui.forms import FormScreen
from gcs.tui.mission import MissionScreen
from tests.gcs.test_tui import _lines, _until

HOME = Home(37.2939, 126.9754, 60.0)


def form(**kw: str) -> dict[str, str]:
    return {"kind": "incl", "centre": "0,0", "radius": "20", "vertices": ""} | kw


def test_fence_form_makes_circles_and_polygons_and_refuses_bad_input_with_one_line() -> None:
    assert parse_shape(form(centre="3 -4", radius="7.5")) == FenceShape(True, (3.0, -4.0), 7.5)
    poly = parse_shape(form(kind="excl", vertices="0,0; 10,0; 10,10;"))
    assert poly == FenceShape(False, vertices_en_m=((0.0, 0.0), (10.0, 0.0), (10.0, 10.0)))
    assert parse_shape(shape_texts(poly)) == poly
    assert parse_shape(shape_texts(FenceShape(True, (1, 2), 3))).radius_m == 3
    for texts, needle in ((form(radius="0"), "radius"), (form(radius="-2"), "radius"), (form(radius="nan"), "finite"),
                          (form(vertices="0,0; 1,1"), "3.."), (form(vertices="0,0; 1; 2,2"), "vertex 2"),
                          (form(kind="maybe"), "kind"), (form(centre="1e9,0"), "centre east"),
                          (form(vertices="0,0; 1,inf; 2,2"), "finite")):
        with pytest.raises(ValueError, match=needle) as info:
            parse_shape(texts)
        assert "\n" not in str(info.value)
    assert parse_rally_point({"e": "1", "n": "2", "alt": "5"}) == (1.0, 2.0, 5.0)
    with pytest.raises(ValueError, match="altitude"):
        parse_rally_point({"e": "1", "n": "2", "alt": "-5"})


def test_plans_round_trip_through_items_around_home() -> None:
    fence = FencePlan([FenceShape(True, (0.0, 0.0), 25.0), FenceShape(False, vertices_en_m=((5, 5), (9, 5), (9, 9)))])
    back = FencePlan.from_items(fence.to_items(HOME), HOME).shapes
    assert back[0].radius_m == 25.0 and back[0].centre_en_m == pytest.approx((0.0, 0.0), abs=0.02)
    assert not back[1].inclusion
    assert [c for v in back[1].vertices_en_m for c in v] == pytest.approx([5, 5, 9, 5, 9, 9], abs=0.02)
    rally = RallyPlan([(10.0, -5.0, 8.0)])
    assert RallyPlan.from_items(rally.to_items(HOME), HOME).points[0] == pytest.approx((10.0, -5.0, 8.0), abs=0.02)
    outline = shape_outline(FenceShape(True, (1.0, 2.0), 3.0), segments=8)
    assert len(outline) == 9 and outline[0] == pytest.approx((4.0, 2.0)) and outline[-1] == pytest.approx((4.0, 2.0))
    assert all(math.hypot(x - 1.0, y - 2.0) == pytest.approx(3.0) for x, y in outline)


@pytest.mark.timeout(150)
def test_v_cycles_mission_fence_rally_and_the_keys_act_on_the_shown_plan() -> None:
    app = GcsApp(sim=True, sim_speed=4.0)

    async def main() -> None:
        async with app.run_test(size=(80, 24)) as pilot:
            flight = app.screen
            assert isinstance(flight, FlightScreen)
            await _until(pilot, lambda: flight.vehicle is not None and flight.vehicle.state.home is not None,
                         25.0, "connected with home")
            await pilot.press("m")
            await _until(pilot, lambda: isinstance(app.screen, MissionScreen), 5.0, "mission screen")
            await pilot.press("v")
            await _until(pilot, lambda: isinstance(app.screen, FenceScreen), 5.0, "fence view")
            fence = app.screen
            await pilot.press("n")
            await _until(pilot, lambda: isinstance(app.screen, FormScreen), 5.0, "fence form")
            app.screen.query_one("#field-radius", Input).value = "-1"
            await pilot.press("enter")  # refused in the form: one line, the form stays
            await _until(pilot, lambda: "radius" in str(app.screen.query_one("#error", Static).render()), 5.0,
                         "form error")
            app.screen.query_one("#field-radius", Input).value = "15"
            await pilot.press("enter")
            await _until(pilot, lambda: app.screen is fence, 5.0, "form closed")
            assert fence.query_one("#rows", DataTable).row_count == 1
            await pilot.press("u")
            await _until(pilot, lambda: "upload fence: done — 1 items" in _lines(fence, "#messages"), 20.0, "upload")

            await pilot.press("v")
            await _until(pilot, lambda: isinstance(app.screen, RallyScreen), 5.0, "rally view")
            rally = app.screen
            await pilot.press("n")
            await _until(pilot, lambda: isinstance(app.screen, FormScreen), 5.0, "rally form")
            app.screen.query_one("#field-e", Input).value = "6"
            await pilot.press("enter")
            await _until(pilot, lambda: app.screen is rally, 5.0, "rally form closed")
            await pilot.press("u")
            await _until(pilot, lambda: "upload rally: done — 1 items" in _lines(rally, "#messages"), 20.0, "rally")

            await pilot.press("v")
            await _until(pilot, lambda: isinstance(app.screen, MissionScreen), 5.0, "back to the waypoints")
            await pilot.press("v")
            await _until(pilot, lambda: isinstance(app.screen, FenceScreen), 5.0, "fence view again")
            fence2 = app.screen
            assert isinstance(fence2, FenceScreen)
            fence2.session.fence.shapes.clear()
            await pilot.press("f")  # fetch: the vehicle's fence replaces the emptied plan
            await _until(pilot, lambda: "fetch fence: done — 1 items" in _lines(fence2, "#messages"), 20.0, "fetch")
            assert fence2.session.fence.shapes[0].radius_m == 15.0
            assert fence2.query_one("#rows", DataTable).row_count == 1
            await pilot.press("escape")
            await _until(pilot, lambda: app.screen is flight, 5.0, "flight screen")
            view = flight.track_view()
            assert [s.radius_m for s in view.fence] == [15.0]
            assert view.rally_en_m == [(6.0, 0.0)]
            assert flight.vehicle is not None  # home is inside the 15 m circle: no breach, nothing refused
            assert not [t.text for t in flight.vehicle.state.statustext if t.text.startswith("Geofence")]

    asyncio.run(main())
