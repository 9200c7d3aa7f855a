"""The ground-station app shell: one flight screen, and the simulated vehicle's lifetime for ``--sim``."""

from __future__ import annotations

from pathlib import Path

from textual.app import App
from textual.binding import Binding

from gcs.tui.flight import FlightScreen
from gcs.tui.sim import SimVehicle, sim_log_path

DEFAULT_URL = "udpin://0.0.0.0:14550"


class GcsApp(App[None]):
    """``GcsApp(url=..., sim=False, record=None, sim_speed=1.0)``.

    With ``sim``, a ``sim-vehicle`` process is started on mount (``url`` is then ignored) and stopped on
    unmount (and at interpreter exit, should the app die first).
    """

    TITLE = "gcs"
    SUB_TITLE = "flight"
    ENABLE_COMMAND_PALETTE = False  # its footer entry would crowd the command keys out of 80 columns
    BINDINGS = [Binding("ctrl+q", "quit", "Quit", priority=True)]

    def __init__(self, *, url: str = DEFAULT_URL, sim: bool = False, record: Path | None = None,
                 sim_speed: float = 1.0) -> None:
        super().__init__()
        self.url = url
        self.record = record
        self.sim: SimVehicle | None = None
        if sim:
            self.sim = SimVehicle(speed=sim_speed, log_path=sim_log_path(record))

    def on_mount(self) -> None:
        url = self.url
        if self.sim is not None:
            try:
                self.sim.start()
            except OSError as exc:
                self.exit(return_code=1, message=f"gcs: cannot start {self.sim.binary}: {exc}")
                return
            url = self.sim.url
            self.sub_title = f"sim ×{self.sim.speed:g} (log {self.sim.log_path})"
        self.push_screen(FlightScreen(url=url, record=self.record))

    def on_unmount(self) -> None:
        if self.sim is not None:
            self.sim.stop()
