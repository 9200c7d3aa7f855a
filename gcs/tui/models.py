"""Pure models behind the TUI's widgets (no Textual here; docs/style.md: models are tested alone).

* :class:`TrackHistory` — the last 30 s of horizontal track, vehicle time.
* :class:`LiveHover` — the live hover score, from ``controllers.metrics.hover_score`` (the function offline
  analysis uses), and its history for the sparkline.
* :class:`MissionPlan` — the mission editor: waypoints in ENU metres from home, to and from MISSION_ITEM_INTs.
* :func:`parse_triple`, :func:`parse_number` — form input with one-line errors.

Times are vehicle seconds (``time_boot_ms / 1000``); positions ENU metres from the local origin (home).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
import pymap3d

from controllers.metrics import HoverScore, MetricsError, hover_score
from gcs.client.state import Home
from link.dialect import mav
from link.mission import MissionItem

#: s of track the plot shows.
TRACK_SPAN_S = 30.0
#: s of vehicle time between two live hover scores.
SCORE_PERIOD_S = 0.5
#: scores kept for the sparkline.
SCORE_HISTORY = 240
#: the default objective point, ENU m (docs/architecture.md).
DEFAULT_OBJECTIVE = (1.0, 1.0, 1.0)


class TrackHistory:
    """Horizontal track (east, north) of the last ``span_s`` seconds of vehicle time."""

    def __init__(self, span_s: float = TRACK_SPAN_S) -> None:
        self.span_s = span_s
        self._points: deque[tuple[float, float, float]] = deque()

    def add(self, t_s: float, e_m: float, n_m: float) -> None:
        """One sample; a time before the last one (a vehicle reboot) starts the track afresh."""
        if self._points and t_s < self._points[-1][0]:
            self._points.clear()
        self._points.append((t_s, e_m, n_m))
        while self._points and self._points[0][0] < t_s - self.span_s:
            self._points.popleft()

    def east_north(self, max_points: int = 300) -> tuple[list[float], list[float]]:
        """(east m, north m) lists, oldest first, thinned to at most ``max_points`` (the newest kept)."""
        pts = list(self._points)
        step = max(1, math.ceil(len(pts) / max_points))
        pts = pts[::-1][::step][::-1]
        return [p[1] for p in pts], [p[2] for p in pts]

    def __len__(self) -> int:
        return len(self._points)


class _Growing:
    """An append-only float array of fixed width (amortised O(1) appends, views without copies)."""

    def __init__(self, width: int) -> None:
        self._a = np.empty((1024, width))
        self.n = 0

    def append(self, row: Sequence[float]) -> None:
        if self.n == len(self._a):
            self._a = np.concatenate([self._a, np.empty_like(self._a)])
        self._a[self.n] = row
        self.n += 1

    def view(self) -> np.ndarray:
        return self._a[: self.n]

    def clear(self) -> None:
        self.n = 0


class LiveHover:
    """Positions and wind since the objective was set, scored every ``SCORE_PERIOD_S`` of vehicle time.

    The score is ``controllers.metrics.hover_score`` over everything since the objective was (re)set,
    with its default window: the span of the gust seen in WIND_COV, else all of it (docs/architecture.md).
    Window times are vehicle boot seconds here (offline analysis counts from the file's first sample instead).
    """

    def __init__(self, objective_enu_m: tuple[float, float, float] = DEFAULT_OBJECTIVE) -> None:
        self.objective_enu_m = objective_enu_m
        self.objective_set = False  # True once someone chose it (else the default of docs/architecture.md)
        self._pos = _Growing(4)  # t, e, n, u
        self._wind = _Growing(2)  # t, horizontal speed
        self.score: HoverScore | None = None
        self.history: deque[float] = deque(maxlen=SCORE_HISTORY)
        self.scores = 0  # scores computed so far (a widget redraws when it changes)
        self._next_score_s = -math.inf

    def set_objective(self, objective_enu_m: tuple[float, float, float]) -> None:
        """A new objective point: the score starts over."""
        self.objective_enu_m = objective_enu_m
        self.objective_set = True
        self._pos.clear()
        self._wind.clear()
        self.score = None
        self.history.clear()
        self.scores += 1
        self._next_score_s = -math.inf

    def add_position(self, t_s: float, e_m: float, n_m: float, u_m: float) -> None:
        if self._pos.n and t_s < self._pos.view()[-1, 0]:  # vehicle rebooted: start over
            was_set = self.objective_set
            self.set_objective(self.objective_enu_m)
            self.objective_set = was_set
        self._pos.append((t_s, e_m, n_m, u_m))

    def add_wind(self, t_s: float, speed_m_s: float) -> None:
        self._wind.append((t_s, speed_m_s))

    def update(self) -> HoverScore | None:
        """Rescore if ``SCORE_PERIOD_S`` of vehicle time passed since the last score; the new score or None."""
        if self._pos.n == 0:
            return None
        p = self._pos.view()
        if p[-1, 0] < self._next_score_s:
            return None
        self._next_score_s = p[-1, 0] + SCORE_PERIOD_S
        w = self._wind.view()
        try:
            score = hover_score(p[:, 0], p[:, 1:], self.objective_enu_m,
                                wind_t_s=w[:, 0] if len(w) else None, wind_h_speed_m_s=w[:, 1] if len(w) else None)
        except MetricsError:
            return None
        self.score = score
        self.history.append(score.rms_3d_m)
        self.scores += 1
        return score

    @property
    def samples(self) -> int:
        return self._pos.n


# ---------------------------------------------------------------------------------------- mission

#: Limits of the editor's fields.
MAX_HEIGHT_M = 120.0
MAX_OFFSET_M = 10_000.0
WAYPOINT_ACCEPT_M = 0.3


@dataclass(frozen=True)
class Waypoint:
    """One mission item as the editor shows it: ENU m from home, height above home, hold s."""

    e_m: float
    n_m: float
    u_m: float
    hold_s: float = 0.0
    command: int = mav.MAV_CMD_NAV_WAYPOINT

    @property
    def command_name(self) -> str:
        entry = mav.enums["MAV_CMD"].get(self.command)
        name = entry.name if entry is not None else str(self.command)
        return name.removeprefix("MAV_CMD_NAV_").removeprefix("MAV_CMD_")


def check_waypoint(wp: Waypoint) -> Waypoint:
    """``wp`` if its fields are in range, else ValueError naming the field and its range."""
    for name, value, lo, hi in (("east", wp.e_m, -MAX_OFFSET_M, MAX_OFFSET_M),
                                ("north", wp.n_m, -MAX_OFFSET_M, MAX_OFFSET_M),
                                ("height", wp.u_m, 0.0, MAX_HEIGHT_M), ("hold", wp.hold_s, 0.0, 3600.0)):
        if not (math.isfinite(value) and lo <= value <= hi):
            raise ValueError(f"{name} must be in [{lo:g}, {hi:g}], got {value!r}")
    return wp


class MissionPlan:
    """The editor's waypoints (a list of :class:`Waypoint`) and their conversion to MISSION_ITEM_INTs."""

    def __init__(self, waypoints: Sequence[Waypoint] = ()) -> None:
        self.waypoints: list[Waypoint] = [check_waypoint(w) for w in waypoints]

    def add(self, after: int | None = None) -> int:
        """A new waypoint after index ``after`` (default: at the end), 1 m east of it (or (0, 0, 2.5) first).

        Returns its index."""
        if not self.waypoints:
            self.waypoints.append(Waypoint(0.0, 0.0, 2.5))
            return 0
        i = len(self.waypoints) - 1 if after is None else max(0, min(after, len(self.waypoints) - 1))
        src = self.waypoints[i]
        self.waypoints.insert(i + 1, Waypoint(src.e_m + 1.0, src.n_m, src.u_m, src.hold_s))
        return i + 1

    def remove(self, i: int) -> None:
        self._index(i)
        del self.waypoints[i]

    def move(self, i: int, delta: int) -> int:
        """Move waypoint ``i`` by ``delta`` places (clamped); returns its new index."""
        self._index(i)
        j = max(0, min(len(self.waypoints) - 1, i + delta))
        self.waypoints.insert(j, self.waypoints.pop(i))
        return j

    def set(self, i: int, **fields: float) -> Waypoint:
        """Change fields of waypoint ``i`` (``e_m``, ``n_m``, ``u_m``, ``hold_s``); ValueError if out of range."""
        self._index(i)
        unknown = set(fields) - {"e_m", "n_m", "u_m", "hold_s"}
        if unknown:
            raise ValueError(f"unknown waypoint fields: {sorted(unknown)}")
        self.waypoints[i] = check_waypoint(replace(self.waypoints[i], **fields))
        return self.waypoints[i]

    def _index(self, i: int) -> None:
        if not 0 <= i < len(self.waypoints):
            raise IndexError(f"no waypoint {i} (the mission has {len(self.waypoints)})")

    def to_items(self, home: Home) -> list[MissionItem]:
        """MISSION_ITEM_INTs in MAV_FRAME_GLOBAL_RELATIVE_ALT_INT around ``home`` (QGroundControl's form)."""
        items = []
        for seq, w in enumerate(self.waypoints):
            lat, lon, _ = pymap3d.enu2geodetic(w.e_m, w.n_m, 0.0, home.lat_deg, home.lon_deg, home.alt_m)
            items.append(MissionItem(seq=seq, frame=mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, command=w.command,
                                     current=int(seq == 0), autocontinue=1, param1=w.hold_s,
                                     param2=WAYPOINT_ACCEPT_M, param3=0.0, param4=math.nan,
                                     x=round(float(lat) * 1e7), y=round(float(lon) * 1e7), z=w.u_m))
        return items

    @classmethod
    def from_items(cls, items: Sequence[MissionItem], home: Home) -> MissionPlan:
        """The editor's view of downloaded items; items without a position keep (0, 0, z)."""
        wps = []
        for it in items:
            e = n = 0.0
            if it.frame in (mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mav.MAV_FRAME_GLOBAL_INT,
                            mav.MAV_FRAME_GLOBAL_RELATIVE_ALT, mav.MAV_FRAME_GLOBAL) and (it.x or it.y):
                e, n, _ = pymap3d.geodetic2enu(it.x / 1e7, it.y / 1e7, home.alt_m, home.lat_deg, home.lon_deg,
                                               home.alt_m)
            hold = it.param1 if it.command in (mav.MAV_CMD_NAV_WAYPOINT, mav.MAV_CMD_NAV_LOITER_TIME) else 0.0
            z = it.z if math.isfinite(it.z) else 0.0
            wps.append(Waypoint(float(e), float(n), float(z), float(hold) if math.isfinite(hold) else 0.0,
                                it.command))
        plan = cls()
        plan.waypoints = wps  # downloaded as they are, even if outside the editor's limits
        return plan


# ---------------------------------------------------------------------------------------- forms

def parse_number(text: str, what: str) -> float:
    """A finite float from a form field; ValueError "<what>: ..." otherwise."""
    try:
        value = float(text.strip())
    except ValueError:
        raise ValueError(f"{what}: not a number: {text.strip()!r}") from None
    if not math.isfinite(value):
        raise ValueError(f"{what}: must be finite, got {text.strip()!r}")
    return value


def parse_triple(text: str, what: str) -> tuple[float, float, float]:
    """``"E,N,U"`` (commas or spaces) -> three finite floats; ValueError otherwise."""
    parts = [p for p in text.replace(",", " ").split() if p]
    if len(parts) != 3:
        raise ValueError(f"{what}: expected three numbers E,N,U, got {text.strip()!r}")
    e, n, u = (parse_number(p, what) for p in parts)
    return e, n, u
