"""Flight summary: duration, the vehicle's mode timeline and the ground station's events.

Modes come from the vehicle's own HEARTBEATs only (received ``/mavlink/HEARTBEAT`` from the vehicle's
(sysid, compid), autopilot not MAV_AUTOPILOT_INVALID), PX4 ``custom_mode`` decoded by
``gcs.client.modes.px4_mode_name``; armed from MAV_MODE_FLAG_SAFETY_ARMED. Each entry is a change of
mode or of the armed state, at the vehicle time of the HEARTBEAT that showed it (placed by receive time).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

from gcs.analysis.load import Flight
from gcs.client.modes import px4_mode_name
from gcs.recorder.writer import EVENTS_TOPIC
from link.dialect import mav


@dataclass(frozen=True)
class Summary:
    """``duration_s``: vehicle s from the first to the last position sample; ``log_duration_s``: wall s
    from the first to the last message read; ``modes``: [{t_s, mode, armed}]; ``events``: [{t_s, kind,
    data}] from ``/gcs/events`` (t_s on the vehicle time base)."""

    duration_s: float
    log_duration_s: float
    modes: list[dict[str, Any]]
    events: list[dict[str, Any]]

    def to_dict(self) -> dict[str, object]:
        return asdict(self)


def mode_timeline(flight: Flight) -> list[dict[str, Any]]:
    """Changes of (mode, armed) in the vehicle's HEARTBEATs (see the module docstring)."""
    beats = [m for m in flight.vehicle_messages("HEARTBEAT")
             if m[2].get("autopilot") != mav.MAV_AUTOPILOT_INVALID and m[2].get("type") != mav.MAV_TYPE_GCS]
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
                   modes=mode_timeline(flight), events=events(flight))
