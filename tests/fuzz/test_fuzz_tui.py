"""Seeded hostile datagrams at ``gcs tui`` itself (Textual's headless pilot, the app's own ``sim-vehicle`` at
``--speed 4``, recording): the fuzz goes to the port the app listens on, from another socket, while the
screen runs. Afterwards the app is still up, the status panel still advances with the real vehicle, commands
still get their answers, STATUSTEXT escapes reach the event log only as visible ``\\xNN`` text, and the
recording made during the fuzz analyses (exit 0). The full 100 000: ``python -m tests.fuzz.test_fuzz_tui``.
"""

from __future__ import annotations

import asyncio
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

from gcs.tui import GcsApp
from gcs.tui.flight import FlightScreen
from tests.fuzz.datagrams import send

COUNT = 3_000
SEED = 23
GCS = Path(sys.executable).parent / "gcs"


def _status(screen: FlightScreen) -> str:
    return str(screen.query_one("#status").render())


def _t_on_screen(screen: FlightScreen) -> float | None:
    m = re.search(r" t (\d+\.\d) s", _status(screen))
    return float(m.group(1)) if m else None


async def fuzz_tui(count: int, seed: int, record: Path) -> dict[str, object]:
    app = GcsApp(sim=True, sim_speed=4.0, record=record)
    out: dict[str, object] = {}
    async with app.run_test(size=(120, 40)) as pilot:
        screen = next(s for s in app.screen_stack if isinstance(s, FlightScreen))

        async def until(cond, timeout_s: float, what: str) -> None:  # noqa: ANN001
            deadline = time.monotonic() + timeout_s
            while not cond():
                assert time.monotonic() < deadline, f"timed out waiting for {what}"
                await pilot.pause(0.1)

        await until(lambda: screen.vehicle is not None and _t_on_screen(screen) is not None, 60.0, "connected")
        assert app.sim is not None
        port = int(app.sim.url.rsplit(":", 1)[1])
        t_before = _t_on_screen(screen)
        sent = await asyncio.to_thread(send, port, count, seed)
        out["sent"] = sum(sent.values())
        # the kernel holds what the client has not read yet (65-kB datagrams of garbage cost milliseconds
        # each): wait until the client's bad-frame counter stops moving, then the flood is behind us
        stats = screen.vehicle.vehicle._codec.stats
        t_sent, last, quiet_since = time.monotonic(), -1, time.monotonic()
        while time.monotonic() - quiet_since < 1.0:
            assert time.monotonic() - t_sent < 120.0, "the fuzz backlog never drained"
            if stats.bad != last:
                last, quiet_since = stats.bad, time.monotonic()
            await pilot.pause(0.1)
        out["drain_s"] = round(quiet_since - t_sent, 2)
        # the screen still follows the real vehicle, and a command still gets its answer
        await until(lambda: (_t_on_screen(screen) or 0.0) > (t_before or 0.0) + 2.0, 30.0, "status advancing")
        await pilot.press("a")
        await until(lambda: any(x.startswith("arm: ") for x in screen.query_one("#events").lines), 30.0,
                    "arm answered")
        lines = list(screen.query_one("#events").lines)
        out["arm"] = next(x for x in lines if x.startswith("arm: "))
        out["tail"] = lines[-8:]
        out["escape_chars_in_log"] = sum(ch in x for x in lines for ch in ("\x1b", "\x07", "\x08", "\r"))
        out["statustext_lines"] = sum(x.startswith("[") for x in lines)
        out["app_running"] = app.is_running
        await pilot.press("d")
        await pilot.pause(0.5)
    analyse = subprocess.run([str(GCS), "analyse", str(record)], capture_output=True, text=True, timeout=300)
    out["analyse_rc"] = analyse.returncode
    out["analyse_traceback"] = "Traceback" in analyse.stderr
    return out


@pytest.mark.timeout(300)
def test_the_tui_holds_up_under_fuzz(tmp_path: Path) -> None:
    rep = asyncio.run(fuzz_tui(COUNT, SEED, tmp_path / "fuzz.mcap"))
    assert rep["sent"] == COUNT, rep
    assert rep["app_running"] and rep["arm"] == "arm: accepted", rep["tail"]
    assert rep["escape_chars_in_log"] == 0, rep
    assert rep["statustext_lines"] > 0, rep  # hostile STATUSTEXTs were shown (escaped), not swallowed
    assert rep["analyse_rc"] == 0 and not rep["analyse_traceback"], rep


if __name__ == "__main__":  # the full run: python -m tests.fuzz.test_fuzz_tui [COUNT] [SEED]
    import tempfile

    n = int(sys.argv[1]) if len(sys.argv) > 1 else 100_000
    seed = int(sys.argv[2]) if len(sys.argv) > 2 else 1
    with tempfile.TemporaryDirectory() as tmp:
        print(asyncio.run(fuzz_tui(n, seed, Path(tmp) / "fuzz.mcap")))
