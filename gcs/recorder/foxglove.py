"""Foxglove well-known messages derived from MAVLink telemetry, for the Map and 3D panels.

* ``foxglove.LocationFix`` from GLOBAL_POSITION_INT: latitude/longitude in deg, altitude in m (AMSL, as
  MAVLink's ``alt``), covariance unknown (type 0, nine zeros), heading in rad clockwise from north when
  ``hdg`` is known, velocity in ENU m/s.
* ``foxglove.FrameTransform`` (parent ``world``: ENU; child ``base_link``: FLU, as Foxglove's 3D panel
  expects) and ``foxglove.PoseInFrame`` (frame ``world``) from the latest LOCAL_POSITION_NED and ATTITUDE
  of one system: translation = NED position turned into ENU, rotation = quaternion (x, y, z, w) of FLU in
  ENU from :func:`link.frames.euler_ned_to_enu` and :func:`link.frames.quaternion_from_euler` (which
  returns (w, x, y, z)).
* ``foxglove.Log`` (Foxglove's Log panel) from STATUSTEXT, a chunked text once whole: ``level`` from the MAVLink
  severity by :data:`LOG_LEVELS`, ``message`` the text, ``name`` its source ``sysid<S>/compid<C>``, ``file`` ""
  and ``line`` 0 (the schema requires both; a vehicle's text has neither).

Every ``timestamp`` is the log time (Unix epoch, wall clock of the ground station) of the message that
produced it. Non-finite inputs produce no Foxglove message (the schemas do not allow ``null``).

The schema texts are vendored from the npm package ``@foxglove/schemas`` (``dist/jsonschema``) into
``gcs/schemas/foxglove/`` and registered unchanged as the channels' schemas.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np

from link.dialect import MAVLinkMessage
from link.frames import euler_ned_to_enu, ned_to_enu, quaternion_from_euler
from link.statustext import StatusTextJoiner

SCHEMA_DIR = Path(__file__).resolve().parent.parent / "schemas" / "foxglove"

LOCATION_FIX = "foxglove.LocationFix"
FRAME_TRANSFORM = "foxglove.FrameTransform"
POSE_IN_FRAME = "foxglove.PoseInFrame"
LOG = "foxglove.Log"

WORLD_FRAME = "world"  # ENU
BODY_FRAME = "base_link"  # FLU

_SCHEMA_FILES = {LOCATION_FIX: "LocationFix.json", FRAME_TRANSFORM: "FrameTransform.json",
                 POSE_IN_FRAME: "PoseInFrame.json", LOG: "Log.json"}

#: MAV_SEVERITY (index) -> foxglove.LogLevel: EMERGENCY, ALERT, CRITICAL -> FATAL 5; ERROR -> ERROR 4;
#: WARNING -> WARNING 3; NOTICE, INFO -> INFO 2; DEBUG -> DEBUG 1. Any other value -> UNKNOWN 0.
LOG_LEVELS = (5, 5, 5, 4, 3, 2, 2, 1)


@cache
def schema_bytes(name: str) -> bytes:
    """Vendored JSON Schema text of a Foxglove schema, e.g. ``schema_bytes("foxglove.LocationFix")``."""
    return (SCHEMA_DIR / _SCHEMA_FILES[name]).read_bytes()


def timestamp(t_ns: int) -> dict[str, int]:
    """Foxglove time ``{"sec", "nsec"}`` of a non-negative time in ns."""
    sec, nsec = divmod(int(t_ns), 1_000_000_000)
    return {"sec": sec, "nsec": nsec}


def _finite(*xs: float) -> bool:
    return all(math.isfinite(x) for x in xs)


def location_fix(gpi: MAVLinkMessage, log_time_ns: int) -> dict[str, Any] | None:
    """``foxglove.LocationFix`` of a GLOBAL_POSITION_INT, or None if it carries no fix (lat = lon = 0)."""
    if gpi.lat == 0 and gpi.lon == 0:
        return None
    fix: dict[str, Any] = {
        "timestamp": timestamp(log_time_ns),
        "frame_id": BODY_FRAME,
        "latitude": gpi.lat * 1e-7,
        "longitude": gpi.lon * 1e-7,
        "altitude": gpi.alt * 1e-3,
        "position_covariance": [0.0] * 9,
        "position_covariance_type": 0,
        # MAVLink velocity is NED cm/s; Foxglove's is ENU m/s
        "velocity": dict(zip("xyz", ned_to_enu(np.array((gpi.vx, gpi.vy, gpi.vz)) * 1e-2).tolist(),
                             strict=True)),
    }
    if gpi.hdg != 65535:
        fix["heading"] = math.radians(gpi.hdg * 1e-2)
    return fix


@dataclass(frozen=True)
class BodyPose:
    """Body FLU in world ENU. ``position_enu_m``: (e, n, u) in m; ``quat_xyzw``: (x, y, z, w)."""

    position_enu_m: tuple[float, float, float]
    quat_xyzw: tuple[float, float, float, float]


def body_pose(lpos: MAVLinkMessage, att: MAVLinkMessage) -> BodyPose | None:
    """Pose of FLU in ENU from LOCAL_POSITION_NED (x, y, z in m, NED) and ATTITUDE (rad, FRD in NED)."""
    if not _finite(lpos.x, lpos.y, lpos.z, att.roll, att.pitch, att.yaw):
        return None
    roll, pitch, yaw = euler_ned_to_enu(att.roll, att.pitch, att.yaw)
    w, x, y, z = quaternion_from_euler(roll, pitch, yaw)
    return BodyPose(position_enu_m=(float(lpos.y), float(lpos.x), -float(lpos.z)), quat_xyzw=(x, y, z, w))


def _vec(v: tuple[float, float, float]) -> dict[str, float]:
    return {"x": v[0], "y": v[1], "z": v[2]}


def _quat(q: tuple[float, float, float, float]) -> dict[str, float]:
    return {"x": q[0], "y": q[1], "z": q[2], "w": q[3]}


def frame_transform(pose: BodyPose, log_time_ns: int) -> dict[str, Any]:
    """``foxglove.FrameTransform`` world (ENU) -> base_link (FLU)."""
    return {
        "timestamp": timestamp(log_time_ns),
        "parent_frame_id": WORLD_FRAME,
        "child_frame_id": BODY_FRAME,
        "translation": _vec(pose.position_enu_m),
        "rotation": _quat(pose.quat_xyzw),
    }


def pose_in_frame(pose: BodyPose, log_time_ns: int) -> dict[str, Any]:
    """``foxglove.PoseInFrame`` of base_link in world (ENU)."""
    return {
        "timestamp": timestamp(log_time_ns),
        "frame_id": WORLD_FRAME,
        "pose": {"position": _vec(pose.position_enu_m), "orientation": _quat(pose.quat_xyzw)},
    }


class PoseTracker:
    """Latest LOCAL_POSITION_NED and ATTITUDE per system id; a :class:`BodyPose` once both are known."""

    def __init__(self) -> None:
        self._lpos: dict[int, MAVLinkMessage] = {}
        self._att: dict[int, MAVLinkMessage] = {}

    def update(self, sysid: int, msg: MAVLinkMessage) -> BodyPose | None:
        """Feed a LOCAL_POSITION_NED or ATTITUDE; returns the new pose, or None (other types, one missing)."""
        name = msg.get_type()
        if name == "LOCAL_POSITION_NED":
            self._lpos[sysid] = msg
        elif name == "ATTITUDE":
            self._att[sysid] = msg
        else:
            return None
        lpos, att = self._lpos.get(sysid), self._att.get(sysid)
        if lpos is None or att is None:
            return None
        return body_pose(lpos, att)


def log_level(severity: int) -> int:
    """The ``foxglove.LogLevel`` of a MAVLink severity (:data:`LOG_LEVELS`; UNKNOWN 0 outside 0..7)."""
    return LOG_LEVELS[severity] if 0 <= severity < len(LOG_LEVELS) else 0


def log_message(severity: int, text: str, sysid: int, compid: int, log_time_ns: int) -> dict[str, Any]:
    """``foxglove.Log`` of one (whole) STATUSTEXT from ``sysid``/``compid``, stamped with its log time."""
    return {"timestamp": timestamp(log_time_ns), "level": log_level(severity), "message": text,
            "name": f"sysid{sysid}/compid{compid}", "file": "", "line": 0}


class LogTracker:
    """STATUSTEXT -> ``foxglove.Log``: a single text at once, a chunked one (MAVLink 2 ``id`` != 0) when its
    last chunk arrives (``link.statustext.StatusTextJoiner``, per sender and id)."""

    def __init__(self) -> None:
        self._joiner = StatusTextJoiner()

    def update(self, sysid: int, compid: int, msg: MAVLinkMessage, log_time_ns: int) -> dict[str, Any] | None:
        if msg.get_type() != "STATUSTEXT":
            return None
        text = self._joiner.feed(msg, (sysid, compid))
        if text is None:
            return None
        return log_message(int(msg.severity), text, sysid, compid, log_time_ns)
