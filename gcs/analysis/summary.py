"""Flight summary: duration, the vehicle's mode timeline and the ground station's events.

Modes come from the vehicle's own HEARTBEATs only (received ``/mavlink/HEARTBEAT`` from the vehicle's
(sysid, compid), autopilot not MAV_AUTOPILOT_INVALID), PX4 ``custom_mode`` decoded by
``link.profile.px4_mode_name``; armed from MAV_MODE_FLAG_SAFETY_ARMED. Each entry is a change of
mode or of the armed state, at the vehicle time of the HEARTBEAT that showed it (placed by receive time).

Heartbeat gaps: where the vehicle's HEARTBEATs were missing, so that the timeline does not claim a mode
it never saw. A gap is a receive-time interval between two consecutive vehicle HEARTBEATs longer than
``HEARTBEAT_GAP_FACTOR`` × their median interval (a 1 Hz heartbeat: more than 1.5 s, at least one missing).
The text report draws the gaps of ``LOST_AFTER_S`` (3.5 s, when the client calls the link lost) or more into
the timeline and counts the others.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from gcs.analysis.load import Flight
from gcs.client.health import LOST_AFTER_S
from gcs.recorder.writer import EVENTS_TOPIC
from link.dialect import mav
from link.profile import px4_mode_name


@dataclass(frozen=True)
class Summary:
    """``duration_s``: vehicle s from the first to the last position sample; ``log_duration_s``: wall s
    from the first to the last message read; ``modes``: [{t_s, mode, armed}]; ``events``: [{t_s, kind,
    data}] from ``/gcs/events`` (t_s on the vehicle time base); ``heartbeat_gaps``: [{t_s (vehicle s of the
    last HEARTBEAT before the gap), end_t_s (of the first after it), duration_s (wall s between them)}];
    ``lost_after_s``: the gap the text report draws into the timeline."""

    duration_s: float
    log_duration_s: float
    modes: list[dict[str, Any]]
    events: list[dict[str, Any]]
    heartbeat_gaps: list[dict[str, float]] = field(default_factory=list)
    lost_after_s: float = LOST_AFTER_S

    def to_dict(self) -> dict[str, object]:
        return asdict(self)


HEARTBEAT_GAP_FACTOR = 1.5


def _beats(flight: Flight) -> list[tuple[int, int, dict[str, Any]]]:
    return [m for m in flight.vehicle_messages("HEARTBEAT")
            if m[2].get("autopilot") != mav.MAV_AUTOPILOT_INVALID and m[2].get("type") != mav.MAV_TYPE_GCS]


def heartbeat_gaps(flight: Flight) -> list[dict[str, float]]:
    """Where the vehicle's HEARTBEATs were missing (see the module docstring)."""
    beats = _beats(flight)
    if len(beats) < 3:
        return []
    log = np.sort(np.array([m[0] for m in beats], dtype=np.int64))
    dt_s = np.diff(log) / 1e9
    nominal = float(np.median(dt_s))
    idx = np.flatnonzero(dt_s > HEARTBEAT_GAP_FACTOR * nominal) if nominal > 0 else np.array([], dtype=int)
    if not idx.size:
        return []
    t0, t1 = flight.to_vehicle_time(log[idx]), flight.to_vehicle_time(log[idx + 1])
    return [{"t_s": float(a), "end_t_s": float(b), "duration_s": float(dt_s[i])}
            for a, b, i in zip(t0, t1, idx.tolist(), strict=True)]


def mode_timeline(flight: Flight) -> list[dict[str, Any]]:
    """Changes of (mode, armed) in the vehicle's HEARTBEATs (see the module docstring)."""
    beats = _beats(flight)
    if not beats:
        return []
    t = flight.to_vehicle_time([m[0] for m in beats])
    out: list[dict[str, Any]] = []
    last: tuple[str, bool] | None = None
    for t_s, (_log, _pub, hb) in zip(t, beats, strict=True):
        state = (px4_mode_name(int(hb["custom_mode"])), bool(hb["base_mode"] & mav.MAV_MODE_FLAG_SAFETY_ARMED))
        if state != last:
            out.append({"t_s": float(t_s), "mode": state[0], "armed": state[1]})
            last = state
    return out


def events(flight: Flight) -> list[dict[str, Any]]:
    """The ``/gcs/events`` entries with their vehicle time."""
    msgs = flight.topics.get(EVENTS_TOPIC, [])
    if not msgs:
        return []
    t = flight.to_vehicle_time([m[0] for m in msgs])
    return [{"t_s": float(ts), "kind": obj.get("kind"), "data": obj.get("data", {})}
            for ts, (_log, _pub, obj) in zip(t, msgs, strict=True)]


def summary(flight: Flight) -> Summary:
    """The flight summary of a recording."""
    logs = [m[0] for msgs in flight.topics.values() for m in (msgs[:1] + msgs[-1:])]
    first, last = flight.span_s
    return Summary(duration_s=last - first, log_duration_s=(max(logs) - min(logs)) / 1e9 if logs else 0.0,
                   modes=mode_timeline(flight), events=events(flight), heartbeat_gaps=heartbeat_gaps(flight))
