"""PX4's own parameter metadata, read the way QGroundControl reads it, from real PX4 SIH (airframe 10040; ``make
test-px4``, skipped without a PX4 build, see conftest.py): COMPONENT_METADATA, then component_general.json.xz and
parameters.json.xz over MAVLink FTP, CRCs checked. The params screen (at 80x24) shows PX4's description, unit,
range and default, and refuses an out-of-range value before sending it. Our own metadata files validate against
MAVLink's JSON schemas that PX4's source tree carries."""

from __future__ import annotations

import asyncio
import json
import time
from collections.abc import Callable
from pathlib import Path

import pytest
from textual.pilot import Pilot
from textual.widgets import DataTable, Input, Static

from gcs.client import Vehicle
from gcs.tui import GcsApp
from gcs.tui.flight import FlightScreen
from gcs.tui.forms import FormScreen
from gcs.tui.params import ParamsScreen
from link.component_metadata import crc32, decode_file, parse_general, parse_parameters
from tests.px4.conftest import GCS_PORT, PX4_BUILD, Px4Sih


def _px4_file(name: str) -> bytes:
    return (Path(PX4_BUILD) / "etc" / "extras" / name).read_bytes()


@pytest.mark.timeout(300)
def test_our_client_reads_px4s_parameter_metadata(px4_sih: Px4Sih, tmp_path: Path) -> None:
    async def main() -> None:
        async with await Vehicle.connect(f"udpin://127.0.0.1:{GCS_PORT}", timeout_s=90.0) as v:
            started = time.monotonic()
            res = await asyncio.wait_for(v.metadata.parameters(cache_dir=tmp_path), 150.0)
            took = time.monotonic() - started
            assert res.params is not None, res.reason
            m = res.params["MPC_XY_VEL_MAX"]
            assert (m.units, m.min, m.max, m.type) == ("m/s", 0.0, 20.0, "Float") and m.short_desc
            assert m.default == pytest.approx(12.0)
            assert res.params["MAV_0_MODE"].value_name(2) == "Onboard"  # an enumeration
            # exactly the build's file, byte for byte (its CRC the general file's)
            want = parse_parameters(decode_file(_px4_file("parameters.json.xz"), "parameters.json.xz"))
            assert res.params == want and len(want) > 1000
            assert res.ftp_bytes == len(_px4_file("parameters.json.xz")) + len(
                _px4_file("component_general.json.xz"))
            print(f"PX4 SIH metadata: {len(res.params)} parameters, {res.ftp_bytes} bytes over FTP in {took:.1f} s")
            again = await asyncio.wait_for(v.metadata.parameters(cache_dir=tmp_path), 60.0)
            assert again.from_cache and again.ftp_bytes == 0 and again.params == res.params

    asyncio.run(main())


async def _until(pilot: Pilot[None], cond: Callable[[], bool], timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while not cond():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        await pilot.pause(0.1)


@pytest.mark.timeout(400)
def test_the_params_screen_shows_px4s_metadata_at_80x24(px4_sih: Px4Sih) -> None:
    app = GcsApp(url=f"udpin://127.0.0.1:{GCS_PORT}")

    async def main() -> None:
        async with app.run_test(size=(80, 24)) as pilot:
            flight = app.screen
            assert isinstance(flight, FlightScreen)
            await _until(pilot, lambda: flight.vehicle is not None, 90.0, "PX4 connected")
            await pilot.press("p")
            await _until(pilot, lambda: isinstance(app.screen, ParamsScreen), 5.0, "params screen")
            params = app.screen
            assert isinstance(params, ParamsScreen)
            await _until(pilot, lambda: 1 in params.metadata or 1 in params.metadata_reason, 240.0,
                         "PX4's list and metadata")
            assert 1 in params.metadata, params.metadata_reason
            details = lambda: str(params.query_one("#details", Static).render())  # noqa: E731
            message = lambda: str(params.query_one("#message", Static).render())  # noqa: E731
            table = params.query_one("#params", DataTable)
            params.query_one("#search", Input).value = "MPC_XY_VEL_MAX"
            await _until(pilot, lambda: table.row_count == 1 and table.get_row_at(0)[0] == "MPC_XY_VEL_MAX", 5.0,
                         "one row")
            row = [str(c) for c in table.get_row_at(0)]
            assert row[0] == "MPC_XY_VEL_MAX" and row[4:] == ["m/s", "0..20", "12.0"]
            table.focus()
            table.move_cursor(row=0)
            await _until(pilot, lambda: "Maximum horizontal velocity" in details(), 5.0, "details line")
            assert "unit m/s" in details() and "range 0..20" in details()
            await pilot.press("enter")
            await _until(pilot, lambda: isinstance(app.screen, FormScreen), 5.0, "value form")
            form = app.screen
            form.query_one("#field-value", Input).value = "25"
            form.query_one("#field-value", Input).focus()
            await pilot.press("enter")
            await _until(pilot, lambda: message().startswith("not sent:"), 5.0, "refused before sending")
            assert "above its maximum 20" in message()
            await pilot.press("escape")
            assert await asyncio.wait_for(flight.vehicle.get_param("MPC_XY_VEL_MAX"), 10.0) == pytest.approx(12.0)
            await pilot.press("escape")
            await pilot.press("ctrl+q")

    asyncio.run(main())


def test_our_metadata_files_validate_against_mavlinks_schemas() -> None:
    """Our vehicle's two files against ``component_metadata/*.schema.json`` of the MAVLink submodule in PX4's tree
    (its parameter schema asks for version >= 3 where PX4 v1.18 itself writes 1, as we do: that one rule is
    relaxed); and our CRC32 is PX4's (the build's general file lists the CRC of its parameters.json.xz)."""
    jsonschema = pytest.importorskip("jsonschema")
    from sim_vehicle.vehicle.core import Vehicle as SimVehicle
    from sim_vehicle.vehicle.core import VehicleConfig

    schemas = Path(PX4_BUILD).parents[1] / "src" / "modules" / "mavlink" / "mavlink" / "component_metadata"
    sim = SimVehicle(VehicleConfig())
    general = json.loads(sim.metadata.json["etc/extras/component_general.json.xz"])
    jsonschema.validate(general, json.loads((schemas / "general.schema.json").read_text()))
    param_schema = json.loads((schemas / "parameter.schema.json").read_text())
    param_schema["properties"]["version"]["minimum"] = 1
    jsonschema.validate(json.loads(sim.metadata.json["etc/extras/parameters.json.xz"]), param_schema)

    px4_general = parse_general(decode_file(_px4_file("component_general.json.xz"), "x.xz"))
    (ptype,) = [t for t in px4_general if t.type == 1]
    assert ptype.crc == crc32(_px4_file("parameters.json.xz"))
