"""The TUI's signing: ``gcs tui --sim`` with a key flies a vehicle that signs with the same key (given through a
0600 key file, never on its command line), the banner says SIGNED with the verified count, and turns to BAD
SIGNATURES SEEN, with the count by reason, when an unsigned frame is sent to its port; without a key the vehicle is
started with a fresh temporary signing state and the banner says the link is unsigned. Driven with Textual's pilot
against real ``sim-vehicle`` processes; the banner's text is a pure function, tested alone too. Bad key options:
one line, exit 2, nothing started.
"""

from __future__ import annotations

import asyncio
import hashlib
import socket
import stat
import time
from collections.abc import Callable
from pathlib import Path

import pytest
from textual.pilot import Pilot
from textual.widgets import Log

from gcs.cli import main as gcs_main
from gcs.client.signing import SigningHealth
from gcs.tui import GcsApp
from gcs.tui.banner import SigningBanner, banner_text
from gcs.tui.flight import FlightScreen
from link.codec import Codec
from link.dialect import mav
from tests.cli_main import call_main

KEY = hashlib.sha256(b"tui signing test").digest()


async def _until(pilot: Pilot[None], cond: Callable[[], bool], timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while not cond():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        await pilot.pause(0.1)


def _banner(app: GcsApp) -> SigningBanner:
    return app.screen.query_one("#signing", SigningBanner)


def _events(app: GcsApp) -> list[str]:
    return list(app.screen.query_one("#events", Log).lines)


def test_banner_texts() -> None:
    ok = SigningHealth(key_id="1a2b3c4d", link_id=17, verified=12345, rejected=dict.fromkeys(
        ("unsigned", "bad_signature", "replay", "stale_stream", "future"), 0), signed_in=12345)
    assert banner_text(ok) == ("SIGNED  key 1a2b3c4d  link id 17  verified 12,345", "-signed")
    bad = SigningHealth(key_id="1a2b3c4d", link_id=17, verified=10, rejected={"unsigned": 2, "bad_signature": 1,
                        "replay": 0}, last_rejected="unsigned 1/1 msg 253")
    text, level = banner_text(bad)
    assert level == "-bad" and text.startswith("BAD SIGNATURES SEEN  dropped 2 unsigned, 1 bad_signature")
    assert "(last: unsigned 1/1 msg 253)" in text and "replay" not in text
    plain = banner_text(SigningHealth(unsigned_in=5))
    assert plain[1] == "-unsigned" and plain[0].startswith("UNSIGNED link: nothing signed")
    theirs = banner_text(SigningHealth(signed_in=5, peer_link_ids=(0,), vehicle={"ok": 0, "unsigned": 4}))
    assert theirs[1] == "-unsigned" and "the vehicle signs (link id 0)" in theirs[0]
    assert "vehicle refused 4 unsigned" in theirs[0]


@pytest.mark.timeout(120)
def test_sim_with_a_key_shows_signed_then_bad_signatures() -> None:
    app = GcsApp(sim=True, sim_speed=4.0, signing_key=KEY)

    async def main() -> None:
        async with app.run_test(size=(100, 30)) as pilot:
            screen = app.screen
            assert isinstance(screen, FlightScreen)
            sim = app.sim
            assert sim is not None and sim.private_dir is not None
            key_file = sim.private_dir / "signing.key"
            assert stat.S_IMODE(key_file.stat().st_mode) == 0o600
            assert stat.S_IMODE(sim.private_dir.stat().st_mode) == 0o700
            assert KEY.hex() not in " ".join(sim.argv) and str(key_file) in sim.argv
            assert _banner(app).text.startswith("SIGNING with key")  # before the first snapshot
            await _until(pilot, lambda: screen.vehicle is not None and _banner(app).level == "-signed"
                         and "verified" in _banner(app).text, 30.0, "SIGNED banner")
            v = screen.vehicle
            assert v is not None
            assert _banner(app).text.startswith(f"SIGNED  key {v.link.signing.key_id}  link id ")
            await pilot.press("a")  # a signed command: the vehicle executes it
            await _until(pilot, lambda: "arm: accepted" in _events(app), 15.0, "armed")
            await pilot.press("d")
            await _until(pilot, lambda: "disarm: accepted" in _events(app), 15.0, "disarmed")

            spoof = Codec(sysid=1, compid=1).encode(mav.MAVLink_statustext_message(2, b"spoofed"))
            with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
                s.sendto(spoof, ("127.0.0.1", sim.port))
                s.sendto(spoof, ("127.0.0.1", sim.port))
            await _until(pilot, lambda: _banner(app).level == "-bad", 10.0, "BAD SIGNATURES banner")
            text = _banner(app).text
            assert text.startswith("BAD SIGNATURES SEEN  dropped 2 unsigned") and "msg 253" in text
            assert _banner(app).has_class("-bad") and not _banner(app).has_class("-signed")
            assert not any("spoofed" in line for line in _events(app))
            private = sim.private_dir
        assert not private.exists()  # the key file went with the vehicle

    try:
        asyncio.run(main())
    finally:
        if app.sim is not None:
            app.sim.stop()


@pytest.mark.timeout(120)
def test_sim_without_a_key_is_unsigned_with_a_fresh_state() -> None:
    app = GcsApp(sim=True, sim_speed=4.0)

    async def main() -> None:
        async with app.run_test(size=(80, 24)) as pilot:
            screen = app.screen
            assert isinstance(screen, FlightScreen)
            sim = app.sim
            assert sim is not None and sim.private_dir is not None
            assert "--signing-state" in sim.argv and str(sim.private_dir / "signing-state.json") in sim.argv
            assert "--signing-key" not in sim.argv
            await _until(pilot, lambda: screen.vehicle is not None and screen.vehicle.link.signing.unsigned_in > 0,
                         30.0, "connected")
            await pilot.pause(0.3)
            assert _banner(app).level == "-unsigned" and _banner(app).text.startswith("UNSIGNED link: nothing signed")
            await pilot.press("a")
            await _until(pilot, lambda: "arm: accepted" in _events(app), 15.0, "armed")

    try:
        asyncio.run(main())
    finally:
        if app.sim is not None:
            app.sim.stop()


@pytest.mark.parametrize("extra", [["--signing-key", "{missing}"], ["--signing-key", "{loose}"],
                                   ["--signing-key", "{short}"], ["--signing-passphrase", ""],
                                   ["--signing-passphrase", "a", "--signing-key", "{short}"]])
def test_bad_key_options_exit_2_with_one_line(extra: list[str], tmp_path: Path,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    loose, short = tmp_path / "loose", tmp_path / "short"
    loose.write_text(KEY.hex())
    loose.chmod(0o640)
    short.write_text("abcd")
    short.chmod(0o600)
    argv = [a.format(missing=tmp_path / "none", loose=loose, short=short) for a in extra]
    code, out, err = call_main(gcs_main, ["tui", "--sim", *argv], capsys)
    assert code == 2 and out == "", (code, out, err)
    assert len(err.splitlines()) == 1 and err.startswith("gcs tui: error: "), err
    assert "Traceback" not in err
