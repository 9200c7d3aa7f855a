"""The flight screen: status panel, track plot, live hover score, event log, and the command keys.

The link runs on a thread of its own (``gcs.client.ThreadedVehicle``): reading the socket, decoding, the
MAVLink services (ACKs, parameters, missions), the state and the recorder never wait for this screen to
render, so a slow redraw on a busy machine costs no frame, no ACK and no heartbeat. An async worker
(``connect_link``) connects, then holds the vehicle open until the screen goes away, feeding every
LOCAL_POSITION_NED and WIND_COV into the track and the live hover score. Widgets are refreshed from the
latest state by timers, never per message; a redraw that takes long stretches the timers' period (at most
``MAX_SLOWDOWN`` times) instead of queueing up behind itself. Every command key starts its own worker that
writes the vehicle's answer (or the error) to the event log.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import math
from collections.abc import Awaitable, Callable
from pathlib import Path

from textual import work
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical
from textual.screen import Screen
from textual.widgets import Footer, Header, Log, Sparkline, Static

from gcs.client import CommandUnsupported, ConnectTimeout, GcsError, ParamNotFound, StatusText, Vehicle
from gcs.client.state import enu, local_enu
from gcs.client.threaded import ThreadedVehicle
from gcs.tui.alerts import EventLog, ReadyIndicator, notify_alerts
from gcs.tui.banner import SigningBanner
from gcs.tui.forms import Field, FormScreen
from gcs.tui.models import parse_number, parse_triple
from gcs.tui.pacing import paced
from gcs.tui.session import Session
from gcs.tui.status import hover_lines, new_statustexts, next_law, status_lines, statustext_line
from gcs.tui.track import TrackPlot, TrackView
from link.errors import TransportError
from link.profile import LAW_PARAM, GustCommand, law_name

log = logging.getLogger(__name__)

#: Hz of the status refresh.
REFRESH_HZ = 10.0
#: Hz of the track plot's redraw (a plotext build of 300 points costs about 6 ms).
PLOT_HZ = 10.0
#: s to wait for the first HEARTBEAT per attempt.
CONNECT_TIMEOUT_S = 10.0
#: Experiment I gust preset: min, max (m/s), from (deg), duration (s).
GUST_PRESET = (3.0, 5.0, 225.0, 25.0)
#: What the event log says when the vehicle lacks the law switch or the gust (PX4, ArduPilot: not ours).
NO_LAW = f"control law: not available on this vehicle (it has no {LAW_PARAM} parameter)"
NO_GUST = ("gust: not available on this vehicle (none of its components streams WIND_COV: only our vehicle and"
           " our HIL bridge take gusts)")


def _gust_fields(lo: float, hi: float, from_deg: float, dur: float) -> dict[str, str]:
    return {"min": f"{lo:g}", "max": f"{hi:g}", "from": f"{from_deg:g}", "duration": f"{dur:g}"}


def parse_gust(texts: dict[str, str]) -> GustCommand:
    """Gust form -> ``link.profile.GustCommand`` (its one validation: limits, direction normalised to
    [0, 360)); ValueError (``GustError``) with a one-line reason."""
    lo, hi = parse_number(texts["min"], "min speed"), parse_number(texts["max"], "max speed")
    from_deg, dur = parse_number(texts["from"], "direction"), parse_number(texts["duration"], "duration")
    return GustCommand(lo, hi, from_deg, dur)


class FlightScreen(Screen[None]):
    """Live status of one vehicle, its track and hover score, its messages, and the flight commands."""

    #: Footer order: at 80 columns the footer ends after "s Rec"; ``?`` (first) lists every key.
    BINDINGS = [
        Binding("question_mark", "help", "Help", key_display="?"),
        Binding("a", "arm", "Arm"),
        Binding("t", "takeoff", "Takeoff"),
        Binding("l", "land", "Land"),
        Binding("r", "rtl", "RTL"),
        Binding("h", "hold", "Hold"),
        Binding("g", "gust", "Gust"),
        Binding("o", "objective", "Obj"),
        Binding("m", "mission", "Plan"),
        Binding("p", "params", "Param"),
        Binding("c", "cycle_law", "Law"),
        Binding("s", "record", "Rec"),
        Binding("d", "disarm", "Disarm"),
        Binding("i", "inspector", "Inspect"),
    ]

    DEFAULT_CSS = """
    FlightScreen #status {
        height: 7;
        border: round $primary;
        padding: 0 1;
    }
    FlightScreen #middle {
        height: 2fr;
        min-height: 8;
    }
    FlightScreen #track {
        border: round $primary;
    }
    FlightScreen #side {
        width: 30;
        border: round $primary;
    }
    FlightScreen #hover {
        height: 1fr;
    }
    FlightScreen #spark {
        height: 2;
    }
    FlightScreen #events {
        height: 1fr;
        min-height: 4;
        border: round $secondary;
    }
    """

    def __init__(self, *, url: str, record: Path | None = None, session: Session | None = None,
                 vehicle: Vehicle | None = None, signing_key: bytes | None = None,
                 forward: tuple[str, ...] = ()) -> None:
        super().__init__()
        self.url, self.forward = url, forward  # forward: URLs the link is shared with (gcs.client.forward)
        self.signing_key = signing_key
        self._given_vehicle = vehicle
        self.session = session if session is not None else Session(record)
        self.record = record
        self._last_statustext: StatusText | None = None
        self._drawn_scores = -1

    @property
    def vehicle(self) -> Vehicle | None:
        return self.session.vehicle

    def compose(self) -> ComposeResult:
        yield Header()
        yield SigningBanner(self.signing_key, id="signing")
        yield ReadyIndicator(id="ready")
        yield Static(f"connecting… to {self.url}", id="status", markup=False)
        with Horizontal(id="middle"):
            yield TrackPlot(id="track")
            with Vertical(id="side"):
                yield Static("", id="hover", markup=False)
                yield Sparkline([], id="spark")
        yield EventLog(id="events", max_lines=500)
        yield Footer(compact=True, show_command_palette=False)

    def on_mount(self) -> None:
        self.query_one("#status", Static).border_title = "Vehicle"
        self.query_one("#track", TrackPlot).border_title = "Track 30 s"
        self.query_one("#side", Vertical).border_title = "Hover score"
        self.query_one("#events", Log).border_title = "Events"
        self.status_pacer = paced(self, self.refresh_status, REFRESH_HZ)
        self.plot_pacer = paced(self, self.refresh_plot, PLOT_HZ)
        if self.record is not None:
            self._start_recording()
        self.connect_link()

    def on_screen_resume(self) -> None:
        """Back from the mission or params screen: show the newest events (written while hidden)."""
        self.query_one("#events", Log).scroll_end(animate=False)

    def on_unmount(self) -> None:
        path = self.session.stop_recording()
        if path is not None:
            log.info("recording closed: %s", path)

    # ------------------------------------------------------------------ link

    def event(self, text: str) -> None:
        """Append one line to the event log."""
        self.query_one("#events", Log).write_line(text)

    @work(exclusive=True, group="link")
    async def connect_link(self) -> None:
        """Connect (retrying on timeouts) unless given a vehicle, then feed the models until cancelled."""
        vehicle: Vehicle | ThreadedVehicle | None = self._given_vehicle
        try:
            if vehicle is None:
                self.event(f"connecting to {self.url}…")
            while vehicle is None:
                try:
                    vehicle = await ThreadedVehicle.connect(self.url, timeout_s=CONNECT_TIMEOUT_S,
                                                           recorder=self.session.recorder,
                                                           signing_key=self.signing_key, forward=self.forward)
                except ConnectTimeout as exc:
                    self.event(f"{exc}; retrying")
            self.session.vehicle = vehicle
            self.session.law_available = None  # this vehicle's, found out when first needed
            self.session.attach_recorder()
            self.event(f"connected to system {vehicle.sysid}" + "".join(f"; forwarding to {u}" for u in self.forward))
            await asyncio.gather(self._feed_positions(vehicle), self._feed_wind(vehicle))
        except (GcsError, TransportError, OSError) as exc:
            self.event(f"connection failed: {exc}")
            self.query_one("#status", Static).update(f"not connected: {exc}")
        finally:
            self.session.vehicle = None
            if vehicle is not None and vehicle is not self._given_vehicle:
                vehicle.recorder = None
                await vehicle.close()

    async def _feed_positions(self, v: Vehicle | ThreadedVehicle) -> None:
        async for m in v.messages("LOCAL_POSITION_NED"):
            t = m.time_boot_ms / 1000.0
            (e, n, u), _ = local_enu(m)
            self.session.track.add(t, e, n)
            self.session.hover.add_position(t, e, n, u)

    async def _feed_wind(self, v: Vehicle | ThreadedVehicle) -> None:
        async for m in v.messages("WIND_COV"):
            self.session.hover.add_wind(m.time_usec / 1e6, math.hypot(m.wind_x, m.wind_y))

    def refresh_status(self) -> None:
        """The 10 Hz timer: redraw the panels from the latest state, log new STATUSTEXT."""
        v = self.vehicle
        if v is None:
            return
        state, link = v.state, v.link
        self.query_one("#status", Static).update("\n".join(status_lines(state, link)))
        self.query_one("#signing", SigningBanner).show(link)
        self.query_one("#ready", ReadyIndicator).show(state, link)
        self._log_statustext(state.statustext)
        hover = self.session.hover
        if hover.update() is not None:
            self.session.record_score()
        if hover.scores != self._drawn_scores:
            self._drawn_scores = hover.scores
            self.query_one("#spark", Sparkline).data = list(hover.history)
        rec = self.session.record_path if self.session.recorder is not None else None
        self.query_one("#hover", Static).update("\n".join(hover_lines(hover, rec)))

    def refresh_plot(self) -> None:
        """The plot timer (PLOT_HZ): redraw the track plot."""
        track = self.query_one("#track", TrackPlot)
        track.show(self.track_view())
        wind = self.vehicle.state.wind if self.vehicle is not None else None
        track.border_subtitle = (None if wind is None or wind.speed_m_s < 0.05
                                 else f"wind {wind.speed_m_s:.1f} m/s from {wind.from_deg:03.0f}°")

    def track_view(self) -> TrackView:
        """The plot's data from the models and the latest state."""
        v, sess = self.vehicle, self.session
        east, north = sess.track.east_north()
        wind = None
        current = None
        if v is not None:
            if v.state.wind is not None:
                wind = enu(v.state.wind.ned)[:2]
            if v.state.mission is not None and v.state.mission.total > 0:
                current = v.state.mission.seq
        return TrackView(east, north, sess.objective_enu_m[:2], [(w.e_m, w.n_m) for w in sess.plan.waypoints],
                         wind, current, sess.fence.shapes, [(p[0], p[1]) for p in sess.rally.points])

    def _log_statustext(self, entries: list[StatusText]) -> None:
        new, self._last_statustext = new_statustexts(entries, self._last_statustext)
        for st in new:
            self.event(statustext_line(st))
        notify_alerts(self.app, new)

    # ------------------------------------------------------------------ commands

    def run_command(self, what: str, call: Callable[[Vehicle], Awaitable[object]]) -> None:
        """Run ``call(vehicle)`` in a worker; log ``what…`` now and the answer when it comes."""
        v = self.vehicle
        if v is None:
            self.event(f"{what}: not connected")
            return
        self.event(f"{what}…")
        self.run_worker(self._run_command(what, v, call), group="commands", exit_on_error=False)

    async def _run_command(self, what: str, v: Vehicle, call: Callable[[Vehicle], Awaitable[object]]) -> None:
        try:
            await call(v)
        except CommandUnsupported as exc:
            self.event(f"{what}: not available on this vehicle ({exc})")
        except (GcsError, ValueError, OSError) as exc:
            self.event(f"{what}: {type(exc).__name__}: {exc}")
        except Exception as exc:  # never a traceback on screen
            log.exception("%s failed", what)
            self.event(f"{what}: unexpected {type(exc).__name__}: {exc}")
        else:
            self.event(f"{what}: accepted")

    def action_arm(self) -> None:
        self.run_command("arm", lambda v: v.arm())

    def action_disarm(self) -> None:
        self.run_command("disarm", lambda v: v.disarm())

    def action_takeoff(self) -> None:
        self.run_command("take off", lambda v: v.takeoff())

    def action_land(self) -> None:
        self.run_command("land", lambda v: v.land())

    def action_rtl(self) -> None:
        self.run_command("return to launch", lambda v: v.rtl())

    def action_hold(self) -> None:
        self.run_command("hold", lambda v: v.hold())

    def action_gust(self) -> None:
        """The gust form (min/max speed, direction, duration), with the Experiment I preset; on a vehicle
        that cannot take a gust (nothing streams WIND_COV: PX4 SIH) only a line in the event log."""
        v = self.vehicle
        if v is not None and v.wind_component is None:
            self.event(NO_GUST)
            return
        form = FormScreen(
            "Wind gust (MAV_CMD_USER_1)",
            [Field("min", "min speed m/s", "3"), Field("max", "max speed m/s", "5"),
             Field("from", "from deg (0 = N)", "225"), Field("duration", "duration s (0: no end)", "25")],
            parse_gust, buttons=[("send", "Send"), ("stop", "Stop gust")],
            presets={"Send Experiment I": _gust_fields(*GUST_PRESET)})
        self.app.push_screen(form, self._on_gust_form)

    def _on_gust_form(self, result: tuple[str, object] | None) -> None:
        if result is None:
            return
        button, value = result
        if button == "stop":
            self.run_command("gust stop", lambda v: v.clear_gust())
            return
        assert isinstance(value, GustCommand)
        g = value
        self.run_command(f"gust {g.min_m_s:g}–{g.max_m_s:g} m/s from {g.from_deg:g}° for {g.duration_s:g} s",
                         lambda v: v.send_gust(g))

    def action_objective(self) -> None:
        """The objective form: set the point the hover score measures against, optionally fly there."""
        e, n, u = self.session.objective_enu_m
        form = FormScreen("Objective point (ENU m from home)", [Field("enu", "E, N, U m", f"{e:g}, {n:g}, {u:g}")],
                          lambda texts: parse_triple(texts["enu"], "objective"),
                          buttons=[("go", "Set & fly"), ("set", "Set only")])
        self.app.push_screen(form, self._on_objective_form)

    def _on_objective_form(self, result: tuple[str, object] | None) -> None:
        if result is None:
            return
        button, enu = result
        e, n, u = enu  # type: ignore[misc]
        self.session.set_objective((e, n, u))
        self.event(f"objective ({e:g}, {n:g}, {u:g}) m ENU; hover score restarted")
        if button == "go":
            self.run_command(f"go to ({e:g}, {n:g}, {u:g})", lambda v: v.goto(e, n, u))

    def action_mission(self) -> None:
        from gcs.tui.mission import MissionScreen

        self.app.push_screen(MissionScreen(self.session))

    def action_params(self) -> None:
        from gcs.tui.params import ParamsScreen

        self.app.push_screen(ParamsScreen(self.session))

    def action_inspector(self) -> None:
        from gcs.tui.inspector import InspectorScreen

        self.app.push_screen(InspectorScreen(self.session))

    def action_cycle_law(self) -> None:
        """The next law (``CTL_LAW``); a vehicle whose law is not known yet is asked for ``CTL_LAW`` first,
        and one without it (PX4, ArduPilot) gets only a line in the event log, then and every later time."""
        v = self.vehicle
        if v is None:
            self.event("control law: not connected")
        elif self.session.law_available is False:
            self.event(NO_LAW)
        elif v.state.law is not None:
            law = next_law(v.state.law)
            self.run_command(f"control law {law_name(v.state.law) or '?'} → {law}", lambda v: v.set_law(law))
        else:
            self.event(f"control law: asking the vehicle for {LAW_PARAM}…")
            self.run_worker(self._probe_then_cycle_law(v), group="commands", exit_on_error=False)

    async def _probe_then_cycle_law(self, v: Vehicle) -> None:
        try:
            code = await v.get_param(LAW_PARAM)
        except ParamNotFound:
            self.session.law_available = False
            self.event(NO_LAW)
            return
        except GcsError as exc:
            self.event(f"control law: {type(exc).__name__}: {exc}")
            return
        self.session.law_available = True
        law = next_law(int(code))
        self.run_command(f"control law {law_name(code) or '?'} → {law}", lambda v: v.set_law(law))

    def action_record(self) -> None:
        """Start or stop recording (``--record`` path first, then numbered; else flights/<UTC>.mcap)."""
        if self.session.recorder is not None:
            self.event(f"recording stopped: {self.session.stop_recording()}")
        else:
            self._start_recording()

    def _start_recording(self) -> None:
        try:
            path = self.session.start_recording()
        except OSError as exc:
            self.event(f"cannot record: {exc}")
        else:
            self.event(f"recording to {path}")

    def action_help(self) -> None:
        """Toggle Textual's key panel (every binding of the screen, with its description)."""
        with contextlib.suppress(Exception):
            if self.app.screen.query("HelpPanel"):
                self.app.action_hide_help_panel()
                return
        self.app.action_show_help_panel()
