"""Our signed TUI on real PX4 v1.18 SIH with signing on (issue 15 item 4; ``make test-px4``, skipped without a PX4
build, see conftest.py), driven with Textual's pilot.

PX4 gets its key the way a user gives it one: a first SETUP_SIGNING on its UDP link (PX4 v1.18 takes it on any
link; our ground station never sends SETUP_SIGNING, docs/security.md). Then ``GcsApp(signing_key=KEY)`` (what
``gcs tui --signing-key FILE`` builds) flies it: the banner says SIGNED with a growing count of verified frames and
nothing refused, arm, takeoff and land are executed, and PX4's frames all verify. (That PX4 then answers no
unsigned or wrong-key command is test_px4_signing.py's.)
"""

from __future__ import annotations

import asyncio
import hashlib
import time
from collections.abc import Callable

import pytest
from textual.pilot import Pilot
from textual.widgets import Log

from gcs.tui import GcsApp
from gcs.tui.banner import SigningBanner
from gcs.tui.flight import FlightScreen
from tests.px4.conftest import GCS_PORT, Px4Sih
from tests.px4.test_px4_signing import Gcs, _timestamp

KEY = hashlib.sha256(b"px4-sih-tui-signing").digest()


async def _until(pilot: Pilot[None], cond: Callable[[], bool], timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while not cond():
        if time.monotonic() > deadline:
            flight = next(s for s in pilot.app.screen_stack if isinstance(s, FlightScreen))
            lines = list(flight.query_one("#events", Log).lines)
            raise AssertionError(f"timed out waiting for {what}; the event log ends: {lines[-8:]}")
        await pilot.pause(0.1)


@pytest.mark.timeout(300)
def test_the_signed_tui_flies_px4_sih_with_signing_on(px4_sih: Px4Sih) -> None:
    setup = Gcs(px4_sih.sysid)
    try:
        setup.wait(lambda m: m.get_type() == "HEARTBEAT" and m.get_srcComponent() == 1, 60, "PX4 heartbeat")
        setup.m.mav.setup_signing_send(px4_sih.sysid, 1, list(KEY), _timestamp())
        setup.m.setup_signing(KEY, sign_outgoing=True)
        setup.wait(lambda m: bool(m.get_header().incompat_flags & 1), 10, "PX4 signing")
    finally:
        setup.m.close()

    app = GcsApp(url=f"udpin://127.0.0.1:{GCS_PORT}", signing_key=KEY)
    seen: dict[str, object] = {}

    async def main() -> None:
        async with app.run_test(size=(120, 32)) as pilot:
            flight = app.screen
            assert isinstance(flight, FlightScreen)
            banner = flight.query_one(SigningBanner)
            text = lambda: str(banner.render())  # noqa: E731
            events = lambda: list(flight.query_one("#events", Log).lines)  # noqa: E731
            await _until(pilot, lambda: flight.vehicle is not None and flight.vehicle.state.home is not None,
                         90.0, "PX4 connected, its home known")
            v = flight.vehicle
            assert v is not None
            await _until(pilot, lambda: text().startswith("SIGNED") and v.signing.verified > 100, 20.0,
                         "the SIGNED banner")
            seen["banner_early"] = text()
            deadline = time.monotonic() + 90.0
            while not v.state.armed:  # PX4 refuses until its estimator is ready: ask again
                assert time.monotonic() < deadline, events()[-10:]
                before = len(events())
                await pilot.press("a")
                await _until(pilot, lambda before=before: any(x.startswith("arm: ") for x in events()[before:]),
                             15.0, "arm answered")
                if not any(x == "arm: accepted" for x in events()[before:]):
                    await pilot.pause(3.0)
                await pilot.pause(0.5)
            assert v.state.armed
            await pilot.press("t")
            await _until(pilot, lambda: v.state.position_enu is not None and v.state.position_enu[2] > 2.0, 60.0,
                         "2 m up")
            await pilot.press("l")
            await _until(pilot, lambda: not v.state.armed, 90.0, "landed and disarmed")
            seen["banner_end"] = text()
            seen["signing"] = v.signing
            await pilot.press("ctrl+q")

    asyncio.run(main())
    print(f"banner: {seen['banner_end']}")  # shown with pytest -s
    sg = seen["signing"]
    assert str(seen["banner_end"]).startswith("SIGNED"), seen["banner_end"]
    assert sg.verified > 1000 and not any(sg.rejected.values()), sg  # type: ignore[attr-defined]
    assert sg.unsigned_in == 0, sg  # type: ignore[attr-defined]
