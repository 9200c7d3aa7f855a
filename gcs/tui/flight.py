"""The flight screen: status panel, event log, and the command keys.

The link is an async worker (``connect_link``) that connects, then holds the ``Vehicle`` open until the
screen goes away. The panel is refreshed from ``vehicle.state`` by a 10 Hz timer, never per message.
Every command key starts its own worker that writes the vehicle's answer (or the error) to the event log.
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Awaitable, Callable
from pathlib import Path

from textual import work
from textual.app import ComposeResult
from textual.binding import Binding
from textual.screen import Screen
from textual.widgets import Footer, Header, Log, Static

from gcs.client import ConnectTimeout, GcsError, StatusText, Vehicle
from gcs.tui.status import LAW_NAMES, next_law, status_lines
from link.errors import TransportError

log = logging.getLogger(__name__)

#: Hz of the status refresh.
REFRESH_HZ = 10.0
#: s to wait for the first HEARTBEAT per attempt.
CONNECT_TIMEOUT_S = 10.0
#: Experiment I gust preset: min, max (m/s), from (deg), duration (s).
GUST_PRESET = (3.0, 5.0, 225.0, 25.0)
#: STATUSTEXT severity names (MAV_SEVERITY 0..7).
SEVERITY = ("EMERG", "ALERT", "CRIT", "ERROR", "WARN", "NOTICE", "INFO", "DEBUG")


class FlightScreen(Screen[None]):
    """Live status of one vehicle, its messages, and the flight commands."""

    BINDINGS = [
        Binding("a", "arm", "Arm"),
        Binding("d", "disarm", "Disarm"),
        Binding("t", "takeoff", "Takeoff"),
        Binding("l", "land", "Land"),
        Binding("r", "rtl", "RTL"),
        Binding("h", "hold", "Hold"),
        Binding("g", "gust", "Gust"),
        Binding("c", "cycle_law", "Law"),
    ]

    DEFAULT_CSS = """
    FlightScreen #status {
        height: 7;
        border: round $primary;
        padding: 0 1;
    }
    FlightScreen #events {
        height: 1fr;
        border: round $secondary;
    }
    """

    def __init__(self, *, url: str, record: Path | None = None) -> None:
        super().__init__()
        self.url = url
        self.record = record
        self.vehicle: Vehicle | None = None
        self._last_statustext: StatusText | None = None

    def compose(self) -> ComposeResult:
        yield Header()
        yield Static(f"connecting… to {self.url}", id="status", markup=False)
        yield Log(id="events", max_lines=500)
        yield Footer()

    def on_mount(self) -> None:
        self.query_one("#status", Static).border_title = "Vehicle"
        self.query_one("#events", Log).border_title = "Events"
        self.set_interval(1.0 / REFRESH_HZ, self.refresh_status)
        self.connect_link()

    # ------------------------------------------------------------------ link

    def event(self, text: str) -> None:
        """Append one line to the event log."""
        self.query_one("#events", Log).write_line(text)

    @work(exclusive=True, group="link")
    async def connect_link(self) -> None:
        """Connect (retrying on timeouts), then keep the vehicle (and the recording) open until cancelled."""
        recorder = None
        vehicle: Vehicle | None = None
        try:
            if self.record is not None:
                from gcs.recorder import Recorder

                recorder = Recorder(self.record)
                self.event(f"recording to {self.record}")
            self.event(f"connecting to {self.url}…")
            while vehicle is None:
                try:
                    vehicle = await Vehicle.connect(self.url, timeout_s=CONNECT_TIMEOUT_S, recorder=recorder)
                except ConnectTimeout as exc:
                    self.event(f"{exc}; retrying")
            self.vehicle = vehicle
            self.event(f"connected to system {vehicle.sysid}")
            await asyncio.Event().wait()  # until the worker is cancelled
        except (GcsError, TransportError, OSError) as exc:
            self.event(f"connection failed: {exc}")
            self.query_one("#status", Static).update(f"not connected: {exc}")
        finally:
            self.vehicle = None
            if vehicle is not None:
                await vehicle.close()
            if recorder is not None:
                recorder.close()

    def refresh_status(self) -> None:
        """The 10 Hz timer: redraw the panel and log new STATUSTEXT from the latest state."""
        v = self.vehicle
        if v is None:
            return
        state = v.state
        self.query_one("#status", Static).update("\n".join(status_lines(state, v.link)))
        self._log_statustext(state.statustext)

    def _log_statustext(self, entries: list[StatusText]) -> None:
        start = 0
        if self._last_statustext is not None:
            for i in range(len(entries) - 1, -1, -1):
                if entries[i] is self._last_statustext:
                    start = i + 1
                    break
        for st in entries[start:]:
            sev = SEVERITY[st.severity] if 0 <= st.severity < len(SEVERITY) else str(st.severity)
            self.event(f"[{sev}] {st.text}")
        if entries:
            self._last_statustext = entries[-1]

    # ------------------------------------------------------------------ commands

    def _command(self, what: str, call: Callable[[Vehicle], Awaitable[object]]) -> None:
        v = self.vehicle
        if v is None:
            self.event(f"{what}: not connected")
            return
        self.event(f"{what}…")
        self.run_worker(self._run_command(what, v, call), group="commands", exit_on_error=False)

    async def _run_command(self, what: str, v: Vehicle, call: Callable[[Vehicle], Awaitable[object]]) -> None:
        try:
            await call(v)
        except (GcsError, ValueError, OSError) as exc:
            self.event(f"{what}: {type(exc).__name__}: {exc}")
        except Exception as exc:  # never a traceback on screen
            log.exception("%s failed", what)
            self.event(f"{what}: unexpected {type(exc).__name__}: {exc}")
        else:
            self.event(f"{what}: accepted")

    def action_arm(self) -> None:
        self._command("arm", lambda v: v.arm())

    def action_disarm(self) -> None:
        self._command("disarm", lambda v: v.disarm())

    def action_takeoff(self) -> None:
        self._command("take off", lambda v: v.takeoff())

    def action_land(self) -> None:
        self._command("land", lambda v: v.land())

    def action_rtl(self) -> None:
        self._command("return to launch", lambda v: v.rtl())

    def action_hold(self) -> None:
        self._command("hold", lambda v: v.hold())

    def action_gust(self) -> None:
        lo, hi, from_deg, dur = GUST_PRESET
        self._command(f"gust {lo:g}–{hi:g} m/s from {from_deg:g}° for {dur:g} s",
                      lambda v: v.gust(lo, hi, from_deg, dur))

    def action_cycle_law(self) -> None:
        v = self.vehicle
        law = next_law(v.state.law if v is not None else None)
        current = LAW_NAMES.get(v.state.law, "?") if v is not None and v.state.law is not None else "?"
        self._command(f"control law {current} → {law}", lambda v: v.set_law(law))
