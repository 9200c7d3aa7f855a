"""Mission items exactly as on the wire (MISSION_ITEM_INT) and the events of the mission microservice."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from link.dialect import MAVLinkMessage, mav
from link.errors import LocalProtocolError

MISSION, FENCE, RALLY = mav.MAV_MISSION_TYPE_MISSION, mav.MAV_MISSION_TYPE_FENCE, mav.MAV_MISSION_TYPE_RALLY
TIMEOUT = "timeout"
_GLOBAL_FRAMES = frozenset({mav.MAV_FRAME_GLOBAL, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT, mav.MAV_FRAME_GLOBAL_INT,
                            mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mav.MAV_FRAME_GLOBAL_TERRAIN_ALT,
                            mav.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT})
_LOCAL_FRAMES = frozenset({mav.MAV_FRAME_LOCAL_NED, mav.MAV_FRAME_LOCAL_ENU, mav.MAV_FRAME_LOCAL_OFFSET_NED,
                           mav.MAV_FRAME_BODY_NED, mav.MAV_FRAME_BODY_OFFSET_NED, mav.MAV_FRAME_BODY_FRD,
                           mav.MAV_FRAME_LOCAL_FRD, mav.MAV_FRAME_LOCAL_FLU})


def _xy_scale(frame: int) -> float:
    """MISSION_ITEM_INT x/y per legacy float unit: degE7 (global), m*1e4 (local), 1 (params 5/6)."""
    return 1e7 if frame in _GLOBAL_FRAMES else 1e4 if frame in _LOCAL_FRAMES else 1.0


def _to_int32(value: float, frame: int) -> int:
    """Legacy float x/y -> MISSION_ITEM_INT x/y; NaN/inf (unused params 5/6) becomes 0, int32-clamped."""
    if not math.isfinite(value):
        return 0
    return max(-(2**31), min(2**31 - 1, round(value * _xy_scale(frame))))


@dataclass(frozen=True)
class MissionItem:
    """One MISSION_ITEM_INT with the values exactly as on the wire.

    ``x``/``y`` are lat/lon in degE7 for global frames, local x/y in m*1e4 for local frames and raw
    params 5/6 otherwise (MAV_FRAME_MISSION); ``z`` is param 7 (m for positions). NaN params are legal.
    """

    seq: int
    frame: int
    command: int
    current: int
    autocontinue: int
    param1: float
    param2: float
    param3: float
    param4: float
    x: int
    y: int
    z: float
    mission_type: int = MISSION

    def to_message(self, target_system: int, target_component: int) -> MAVLinkMessage:
        """This item as MISSION_ITEM_INT addressed to (target_system, target_component)."""
        return mav.MAVLink_mission_item_int_message(
            target_system, target_component, self.seq, self.frame, self.command, self.current,
            self.autocontinue, self.param1, self.param2, self.param3, self.param4, self.x, self.y, self.z,
            self.mission_type)

    def _to_legacy_message(self, target_system: int, target_component: int) -> MAVLinkMessage:
        scale = _xy_scale(self.frame)
        return mav.MAVLink_mission_item_message(
            target_system, target_component, self.seq, self.frame, self.command, self.current,
            self.autocontinue, self.param1, self.param2, self.param3, self.param4, self.x / scale,
            self.y / scale, self.z, self.mission_type)

    @classmethod
    def from_message(cls, msg: Any) -> MissionItem:
        """From MISSION_ITEM_INT, or legacy MISSION_ITEM (float x/y scaled to ints by frame)."""
        kind = msg.get_type()
        if kind not in ("MISSION_ITEM_INT", "MISSION_ITEM"):
            raise LocalProtocolError(f"not a mission item: {kind}")
        frame = int(msg.frame)
        x, y = (int(msg.x), int(msg.y)) if kind == "MISSION_ITEM_INT" else (
            _to_int32(msg.x, frame), _to_int32(msg.y, frame))
        return cls(seq=int(msg.seq), frame=frame, command=int(msg.command), current=int(msg.current),
                   autocontinue=int(msg.autocontinue), param1=float(msg.param1), param2=float(msg.param2),
                   param3=float(msg.param3), param4=float(msg.param4), x=x, y=y, z=float(msg.z),
                   mission_type=int(getattr(msg, "mission_type", MISSION)))


# --- events: server side -------------------------------------------------------------------------
@dataclass(frozen=True)
class MissionUploaded:
    """A complete upload was stored (``items`` is empty for MISSION_COUNT 0); ``restored``: the uploader
    cancelled after we stored its upload, and ``items`` are the previous mission, stored again."""

    mission_type: int
    items: tuple[MissionItem, ...]
    restored: bool = False


@dataclass(frozen=True)
class MissionCleared:
    """MISSION_CLEAR_ALL emptied the store of this type (one event per type for MAV_MISSION_TYPE_ALL)."""

    mission_type: int


@dataclass(frozen=True)
class MissionSetCurrent:
    """MISSION_SET_CURRENT for an existing item; the autopilot answers with MISSION_CURRENT."""

    seq: int


@dataclass(frozen=True)
class MissionUploadFailed:
    """An upload ended without storing anything; the previous mission of this type is kept. ``refused``: the
    server's ``validate`` judged the items (``reason`` says why), rather than the transfer failing."""

    mission_type: int
    reason: str
    refused: bool = False


# --- events: client side -------------------------------------------------------------------------
@dataclass(frozen=True)
class MissionUploadDone:
    """The vehicle's MISSION_ACK ended the upload; ``result`` is a MAV_MISSION_RESULT."""

    mission_type: int
    result: int


@dataclass(frozen=True)
class MissionDownloadDone:
    """Download finished; ``result`` is MAV_MISSION_ACCEPTED or the vehicle's error ACK (items empty)."""

    mission_type: int
    items: tuple[MissionItem, ...]
    result: int = mav.MAV_MISSION_ACCEPTED


@dataclass(frozen=True)
class MissionClearDone:
    """The vehicle's MISSION_ACK to MISSION_CLEAR_ALL."""

    mission_type: int
    result: int


@dataclass(frozen=True)
class MissionTimeout:
    """The vehicle stopped answering; ``operation`` is "upload", "download" or "clear"; ``reason`` says
    where it stopped (and, for an upload, that it was cancelled on the wire)."""

    mission_type: int
    operation: str
    reason: str = ""
