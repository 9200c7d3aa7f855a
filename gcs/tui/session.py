"""What every screen of one TUI session shares: the vehicle, the recording, the mission plan, the live
hover score and the track (plain object; the flight screen owns it and hands it down to the others)."""

from __future__ import annotations

import time
from datetime import UTC, datetime
from pathlib import Path

from gcs.client import ThreadedVehicle, Vehicle
from gcs.recorder import Recorder
from gcs.tui.fence_models import FencePlan, RallyPlan
from gcs.tui.models import DEFAULT_OBJECTIVE, LiveHover, MissionPlan, TrackHistory

#: Where ``s`` records when no ``--record`` path was given (relative to the working directory).
DEFAULT_RECORD_DIR = Path("flights")


def utc_record_path(directory: Path = DEFAULT_RECORD_DIR) -> Path:
    """``flights/<UTC time>.mcap``, the name ``make run`` uses."""
    return directory / f"{datetime.now(UTC).strftime('%Y-%m-%dT%H-%M-%SZ')}.mcap"


class Session:
    """The vehicle (None until connected), the recorder (None when not recording) and the models."""

    def __init__(self, record: Path | None = None) -> None:
        self.vehicle: Vehicle | ThreadedVehicle | None = None
        self.recorder: Recorder | None = None
        self.record_path: Path | None = None
        self._first_record = record
        self._recordings = 0
        self.plan = MissionPlan()
        self.fence, self.rally = FencePlan(), RallyPlan()  # the mission screen's Fence and Rally views
        self.hover = LiveHover()
        self.track = TrackHistory()
        self.objective_enu_m: tuple[float, float, float] = DEFAULT_OBJECTIVE
        #: whether the vehicle has the law switch (CTL_LAW): None until asked or seen in the parameter list
        self.law_available: bool | None = None

    def next_record_path(self) -> Path:
        """``--record PATH`` the first time, then ``PATH-2.mcap``, ``PATH-3.mcap``…; else a UTC name."""
        if self._first_record is None:
            return utc_record_path()
        if self._recordings == 0:
            return self._first_record
        p = self._first_record
        return p.with_name(f"{p.stem}-{self._recordings + 1}{p.suffix}")

    def start_recording(self, path: Path | None = None) -> Path:
        """Open a recorder (OSError if the path cannot be written) and attach it to the vehicle."""
        if self.recorder is not None:
            raise RuntimeError(f"already recording to {self.record_path}")
        path = self.next_record_path() if path is None else path
        path.parent.mkdir(parents=True, exist_ok=True)
        self.recorder = Recorder(path)
        self.record_path = path
        self._recordings += 1
        if self.vehicle is not None:
            self.attach_recorder()
        return path

    def attach_recorder(self) -> None:
        """Hand the recorder to the connected vehicle, and record the current objective in it."""
        if self.vehicle is None or self.recorder is None:
            return
        self.vehicle.recorder = self.recorder
        e, n, u = self.objective_enu_m
        self.vehicle.set_objective(e, n, u)

    def stop_recording(self) -> Path | None:
        """Close the recording; the path it was written to (None if there was none)."""
        rec, path = self.recorder, self.record_path
        if rec is None:
            return None
        if self.vehicle is not None:
            self.vehicle.recorder = None
        self.recorder = None
        rec.close()
        return path

    def set_objective(self, enu_m: tuple[float, float, float]) -> None:
        self.objective_enu_m = enu_m
        self.hover.set_objective(enu_m)
        if self.vehicle is not None:
            self.vehicle.set_objective(*enu_m)

    def record_score(self) -> None:
        """Write the latest hover score to ``/gcs/hover_score`` when recording."""
        if self.recorder is not None and self.hover.score is not None:
            self.recorder.hover_score(self.hover.score.to_dict(), time.time_ns())
