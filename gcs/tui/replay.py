"""The flight screen driven by a recording (``gcs tui --replay FILE.mcap [--rate X]``).

The same screen as live (status, track, hover score, events, and any screen fed from the client's receive
path), over a ``gcs.client.replay.ReplayVehicle``: the recorded frames go through the live client's receive path
at log time × rate. Extra keys: space pause / resume, comma / full stop seek 10 s back / forward, minus / plus
(or =) halve / double the rate. Seeking forward catches up at full speed; seeking back starts a fresh vehicle and
fresh models and replays from the start at full speed up to the new position (the state, the track and the hover
score are exactly what they were at that moment of the recording). ``/gcs/events`` entries go to the event log,
and a recorded objective is the hover score's objective from then on, as it was live. Every command is refused
with one line in the event log: nothing is sent.
"""

from __future__ import annotations

import asyncio
import math
from collections.abc import Sequence
from typing import Any, ClassVar

from textual import work
from textual.binding import Binding, BindingType
from textual.widgets import Log, Static

from gcs.client import ConnectTimeout, GcsError, ThreadedVehicle
from gcs.client.replay import ReplayClock, ReplaySource, ReplayVehicle, open_replay
from gcs.client.state import local_enu
from gcs.tui.flight import FlightScreen
from gcs.tui.models import DEFAULT_OBJECTIVE, LiveHover, TrackHistory
from link.errors import TransportError

#: s of recording per seek key.
SEEK_S = 10.0


def clock_text(seconds: float) -> str:
    """``m:ss.s`` (``h:mm:ss`` from an hour on)."""
    seconds = max(seconds, 0.0)
    if seconds >= 3600:
        return f"{int(seconds // 3600)}:{int(seconds % 3600 // 60):02d}:{int(seconds % 60):02d}"
    return f"{int(seconds // 60)}:{seconds % 60:04.1f}"


def replay_title(clock: ReplayClock, duration_s: float) -> str:
    """The status panel's title: ``Vehicle · REPLAY 1:02.3 / 5:00.0 ×2`` and PAUSED or END OF RECORDING."""
    state = " END OF RECORDING" if clock.at_end else " PAUSED" if clock.paused else ""
    return f"Vehicle · REPLAY {clock_text(clock.elapsed_s)} / {clock_text(duration_s)} ×{clock.rate:g}{state}"


def event_text(log_time_s: float, kind: str, data: dict[str, Any]) -> str:
    """One recorded ``/gcs/events`` entry as an event-log line (``log_time_s``: s into the recording)."""
    if kind == "objective" and isinstance(data.get("enu_m"), list):
        what = "objective (" + ", ".join(f"{float(x):g}" for x in data["enu_m"]) + ") m ENU"
    elif kind == "command":
        what = f"command {data.get('command')} → {data.get('result')}"
    elif kind == "law" and "law" in data:
        what = f"law {data['law']}" + (f" (CTL_LAW {data['ctl_law']})" if "ctl_law" in data else "")
    else:
        what = kind + " " + ", ".join(f"{k} {v}" for k, v in data.items())
    return f"[rec {clock_text(log_time_s)}] {what}"


class ReplayFlightScreen(FlightScreen):
    """``FlightScreen`` over a replay of ``source`` at ``rate``."""

    BINDINGS: ClassVar[list[BindingType]] = [
        Binding("space", "replay_pause", "Pause"),
        Binding("comma", "replay_seek(-1)", "-10 s", key_display=","),
        Binding("full_stop", "replay_seek(1)", "+10 s", key_display="."),
        Binding("minus", "replay_rate(0.5)", "Slower", key_display="-"),
        Binding("plus,equals_sign", "replay_rate(2)", "Faster", key_display="+"),
    ]

    def __init__(self, source: ReplaySource, rate: float = 1.0) -> None:
        super().__init__(url=f"replay of {source.path}")
        self.source = source
        self.clock = ReplayClock(source.start_ns, source.end_ns, rate)
        self._generation = 0  # bumped by a seek back: an older link's end must not clear the newer one

    # ------------------------------------------------------------------ the link: a replay

    @work(exclusive=True, group="link")
    async def connect_link(self) -> None:
        """Open the replay (from the start, catching up to the clock's position) and hold it until cancelled."""
        generation = self._generation
        tv: ThreadedVehicle | None = None
        try:
            tv = await ThreadedVehicle.start(lambda: open_replay(self.source, self.clock))
            if generation != self._generation:
                return
            self.session.vehicle = tv
            if generation == 0:
                self.event(self._opening_line())
            await asyncio.Event().wait()
        except (ConnectTimeout, GcsError, TransportError, OSError) as exc:
            self.event(f"replay failed: {exc}")
            self.query_one("#status", Static).update(f"not replaying: {exc}")
        finally:
            if tv is not None and self.session.vehicle is tv:
                self.session.vehicle = None
            if tv is not None:
                await tv.close()

    def _opening_line(self) -> str:
        s = self.source
        line = (f"replaying {s.path} ({clock_text(s.duration_s)}, {s.frames:,} frames, ×{self.clock.rate:g}):"
                " nothing is sent")
        if s.refused:
            line += f"; {s.refused:,} frames the live signing check refused are left out"
        if s.recovered:
            line += (f"; the file is truncated: replaying what was recovered ({s.bytes_read:,} of {s.file_bytes:,}"
                     " bytes)")
        return line

    def _drain_feed(self) -> None:
        """Positions, wind and events the link thread put in the replay's feed, in receive order."""
        tv = self.session.vehicle
        if not isinstance(tv, ThreadedVehicle) or not isinstance(tv.vehicle, ReplayVehicle):
            return
        feed, sess = tv.vehicle.feed, self.session
        start_s = self.source.start_ns / 1e9
        while feed:
            tag, item = feed.popleft()
            if tag == "pos":
                t = item.time_boot_ms / 1000.0
                (e, n, u), _ = local_enu(item)
                sess.track.add(t, e, n)
                sess.hover.add_position(t, e, n, u)
            elif tag == "wind":
                sess.hover.add_wind(item.time_usec / 1e6, math.hypot(item.wind_x, item.wind_y))
            else:
                log_ns, kind, data = item
                if kind == "objective" and _triple(data.get("enu_m")) is not None:
                    sess.objective_enu_m = _triple(data["enu_m"])  # type: ignore[assignment]
                    sess.hover.set_objective(sess.objective_enu_m)
                self.event(event_text(log_ns / 1e9 - start_s, kind, data))

    def refresh_status(self) -> None:
        self._drain_feed()
        super().refresh_status()
        self.query_one("#status", Static).border_title = replay_title(self.clock, self.source.duration_s)

    # ------------------------------------------------------------------ replay keys

    def action_replay_pause(self) -> None:
        paused = not self.clock.paused
        self.clock.set_paused(paused)
        self.event(f"replay {'paused' if paused else 'resumed'} at {clock_text(self.clock.elapsed_s)}")

    def action_replay_seek(self, direction: int) -> None:
        now = self.clock.now_ns()
        target = self.clock.seek(now + int(direction * SEEK_S * 1e9))
        self.event(f"replay: seek to {clock_text((target - self.source.start_ns) / 1e9)}")
        if target < now:  # back: a fresh vehicle and fresh models, replayed fast up to the target
            self._generation += 1
            self.session.vehicle = None  # the old link's worker is cancelled by the new one and closes it
            self.session.track = TrackHistory()
            self.session.hover = LiveHover()
            self.session.objective_enu_m = DEFAULT_OBJECTIVE
            self._drawn_scores = -1
            self._last_statustext = None
            self.query_one("#events", Log).clear()
            self.event(f"replay: from the start at full speed up to {clock_text(self.clock.elapsed_s)}")
            self.connect_link()

    def action_replay_rate(self, factor: float) -> None:
        rate = self.clock.set_rate(self.clock.rate * factor)
        self.event(f"replay rate ×{rate:g}")

    def action_record(self) -> None:
        self.event("recording: not while replaying (the file replayed is the recording)")


def _triple(value: object) -> tuple[float, float, float] | None:
    if isinstance(value, Sequence) and len(value) == 3:
        try:
            e, n, u = (float(x) for x in value)
        except (TypeError, ValueError):
            return None
        return (e, n, u)
    return None
