"""The ground-station app shell: one flight screen, and the simulated vehicle's lifetime for ``--sim``."""

from __future__ import annotations

import math
import time
from collections.abc import Iterable
from pathlib import Path

from textual.app import App, SystemCommand
from textual.binding import Binding
from textual.screen import Screen

from gcs.client import Vehicle
from gcs.client.replay import ReplaySource
from gcs.tui.flight import FlightScreen
from gcs.tui.sim import SimVehicle, sim_log_path

DEFAULT_URL = "udpin://0.0.0.0:14550"
#: s within which a second ctrl+q quits while the vehicle flies.
QUIT_CONFIRM_S = 3.0


class GcsApp(App[None]):
    """``GcsApp(url=..., sim=False, record=None, sim_speed=1.0, signing_key=None)``.

    With ``vehicle`` (already connected, e.g. by a script), the app uses it and leaves it open.
    With ``sim``, a ``sim-vehicle`` process is started on mount (``url`` is then ignored) and stopped on
    unmount (and at interpreter exit, should the app die first). With ``signing_key`` (32 bytes) the link signs
    and checks (``gcs.client.signing``); a ``sim`` vehicle is started with the same key.
    """

    TITLE = "gcs"
    SUB_TITLE = "flight"
    BINDINGS = [Binding("ctrl+q", "quit", "Quit", priority=True)]

    def __init__(self, *, url: str = DEFAULT_URL, sim: bool = False, record: Path | None = None,
                 sim_speed: float = 1.0, vehicle: Vehicle | None = None, signing_key: bytes | None = None,
                 forward: tuple[str, ...] = (), replay: ReplaySource | None = None, replay_rate: float = 1.0) -> None:
        super().__init__()
        self.replay, self.replay_rate = replay, replay_rate  # a recording to replay instead of a link
        self.url = url
        self.forward = forward  # the link is shared with these URLs (gcs.client.forward)
        self.vehicle = vehicle
        self.record = record
        self.signing_key = signing_key
        self.sim: SimVehicle | None = None
        self._quit_asked_s = -math.inf
        if sim:
            self.sim = SimVehicle(speed=sim_speed, log_path=sim_log_path(record), signing_key=signing_key)

    def on_mount(self) -> None:
        url = self.url
        if self.replay is not None:
            from gcs.tui.replay import ReplayFlightScreen

            self.sub_title = f"replay of {self.replay.path}"
            self.push_screen(ReplayFlightScreen(self.replay, self.replay_rate))
            return
        if self.sim is not None:
            try:
                self.sim.start()
            except OSError as exc:
                self.exit(return_code=1, message=f"gcs: cannot start {self.sim.binary}: {exc}")
                return
            url = self.sim.url
            self.sub_title = f"sim ×{self.sim.speed:g} (log {self.sim.log_path})"
        self.push_screen(FlightScreen(url=url, record=self.record, vehicle=self.vehicle,
                                      signing_key=self.signing_key, forward=self.forward))

    async def action_quit(self) -> None:
        """Quit; while the vehicle is armed and in the air, only on a second ctrl+q within QUIT_CONFIRM_S."""
        flight = next((s for s in self.screen_stack if isinstance(s, FlightScreen)), None)
        v = flight.vehicle if flight is not None else None
        flying = (self.replay is None and v is not None and v.state.armed
                  and v.state.landed_state not in (None, "ON_GROUND"))
        now = time.monotonic()
        if flying and now - self._quit_asked_s > QUIT_CONFIRM_S:
            self._quit_asked_s = now
            what = "the simulated vehicle stops" if self.sim is not None else "the vehicle keeps flying without us"
            text = f"the vehicle is flying: ctrl+q again within {QUIT_CONFIRM_S:g} s quits ({what})"
            assert flight is not None
            flight.event(text)
            self.notify(text, severity="warning")
            return
        self.exit()

    def get_system_commands(self, screen: Screen[object]) -> Iterable[SystemCommand]:
        """The command palette (ctrl+p): every key binding of the current screen, then Textual's own."""
        for binding in screen.BINDINGS:
            if isinstance(binding, Binding) and binding.description:
                action = getattr(screen, f"action_{binding.action.split('(')[0]}", None)
                if action is not None and "(" not in binding.action:
                    key = binding.key_display or binding.key
                    yield SystemCommand(binding.description, f"{binding.action.replace('_', ' ')} (key {key})",
                                        action)
        yield from super().get_system_commands(screen)

    def on_unmount(self) -> None:
        if self.sim is not None:
            self.sim.stop()
