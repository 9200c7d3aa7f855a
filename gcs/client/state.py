"""The latest-state snapshot and the pure function that folds a received message into it.

Frames: ``position_ned`` / ``velocity_ned`` as LOCAL_POSITION_NED sends them (m, m/s, north-east-down from
the local origin); ``position_enu`` the same point east-north-up. Attitude is roll/pitch/yaw of body FRD in
NED, degrees (yaw clockwise from north). Wind is WIND_COV's, NED m/s the air moves *toward*; its
``from_deg`` is where it comes from, clockwise from north (METAR).
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field

import numpy as np

from link.codec import Frame
from link.dialect import MAVLinkMessage, mav
from link.frames import ned_to_enu
from link.profile import CTL_ARRAY_NAME, Ctl, px4_mode_name
from link.statustext import StatusTextJoiner

#: STATUSTEXT entries kept in ``State.statustext``.
MAX_STATUSTEXT = 200


@dataclass(frozen=True)
class Wind:
    """WIND_COV: ``ned`` m/s toward (x north, y east, z down); horizontal ``speed_m_s``; ``from_deg``."""

    ned: tuple[float, float, float]
    speed_m_s: float
    from_deg: float


@dataclass(frozen=True)
class Home:
    """HOME_POSITION: latitude, longitude (deg) and altitude AMSL (m)."""

    lat_deg: float
    lon_deg: float
    alt_m: float


@dataclass(frozen=True)
class Geodetic:
    """GLOBAL_POSITION_INT: latitude, longitude (deg), altitude AMSL and above home (m)."""

    lat_deg: float
    lon_deg: float
    alt_m: float
    relative_alt_m: float


@dataclass(frozen=True)
class MissionProgress:
    """MISSION_CURRENT: current item ``seq``, ``total`` items, ``state`` (MISSION_STATE name or None)."""

    seq: int
    total: int
    state: str | None


@dataclass(frozen=True)
class StatusText:
    """One STATUSTEXT: ``severity`` (MAV_SEVERITY, 0 emergency .. 7 debug) and its text."""

    severity: int
    text: str


@dataclass
class State:
    """What we last heard from the vehicle; None where nothing has been received yet."""

    mode: str | None = None
    armed: bool = False
    landed_state: str | None = None
    position_ned: tuple[float, float, float] | None = None
    position_enu: tuple[float, float, float] | None = None
    velocity_ned: tuple[float, float, float] | None = None
    geodetic: Geodetic | None = None
    home: Home | None = None
    attitude_deg: tuple[float, float, float] | None = None
    battery_fraction: float | None = None
    #: the vehicle's pre-arm checks (SYS_STATUS bit MAV_SYS_STATUS_PREARM_CHECK, as MAVSDK's is_armable reads
    #: it): True passing, False failing, None when the vehicle does not report the bit (or before SYS_STATUS)
    prearm_ok: bool | None = None
    #: SYS_STATUS ``onboard_control_sensors_present`` / ``_enabled`` / ``_health`` (MAV_SYS_STATUS_SENSOR bits),
    #: None before the first SYS_STATUS
    sensors: tuple[int, int, int] | None = None
    #: HEARTBEAT ``system_status`` (MAV_STATE: 3 STANDBY, 4 ACTIVE, 5 CRITICAL = a failsafe, 6 EMERGENCY)
    system_status: int | None = None
    wind: Wind | None = None
    law: int | None = None
    ctl: tuple[float, ...] | None = None
    mission: MissionProgress | None = None
    time_boot_ms: int | None = None
    statustext: list[StatusText] = field(default_factory=list)
    #: Messages whose values were not finite (NaN, ±inf) and so were not applied, per message name (the
    #: recording keeps them raw). A position, velocity, attitude or wind in the state is always finite.
    nonfinite: dict[str, int] = field(default_factory=dict)

    def snapshot(self) -> State:
        """A copy that later messages do not change."""
        s = copy.copy(self)
        s.statustext = list(self.statustext)
        s.nonfinite = dict(self.nonfinite)
        return s


def enum_name(enum: str, value: int) -> str | None:
    """``enum_name("MAV_LANDED_STATE", 1)`` -> ``"ON_GROUND"`` (prefix stripped); None if unknown."""
    entry = mav.enums.get(enum, {}).get(value)
    if entry is None:
        return None
    name = str(entry.name)
    return name[len(enum) + 1:] if name.startswith(enum + "_") else name


def wind_from_ned(x: float, y: float, z: float) -> Wind:
    """A Wind from NED m/s toward; ``from_deg`` in [0, 360), 0 when calm."""
    speed = math.hypot(x, y)
    from_deg = math.degrees(math.atan2(-y, -x)) % 360.0 if speed > 0 else 0.0
    return Wind(ned=(x, y, z), speed_m_s=speed, from_deg=from_deg)


def enu(ned: tuple[float, float, float]) -> tuple[float, float, float]:
    """A NED triple (north, east, down) as ENU (east, north, up), through ``link.frames.ned_to_enu``."""
    e, n, u = ned_to_enu(np.array(ned, dtype=float)).tolist()
    return e, n, u


def local_enu(m: MAVLinkMessage) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """LOCAL_POSITION_NED -> (position ENU m, velocity ENU m/s)."""
    return enu((float(m.x), float(m.y), float(m.z))), enu((float(m.vx), float(m.vy), float(m.vz)))


def apply(state: State, msg: MAVLinkMessage) -> bool:
    """Fold ``msg`` (from the vehicle) into ``state`` in place; True if it changed something we keep."""
    kind = msg.get_type()
    t = getattr(msg, "time_boot_ms", None)
    if t is not None:
        state.time_boot_ms = int(t)
    handler = _HANDLERS.get(kind)
    if handler is None:
        return t is not None
    handler(state, msg)
    return True


def _finite(s: State, m: MAVLinkMessage, *values: float) -> bool:
    """True if every value is finite; else counts ``m`` in ``s.nonfinite``."""
    if all(math.isfinite(v) for v in values):
        return True
    name = str(m.get_type())
    s.nonfinite[name] = s.nonfinite.get(name, 0) + 1
    return False


def _heartbeat(s: State, m: MAVLinkMessage) -> None:
    s.armed = bool(m.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED)
    s.system_status = int(m.system_status)
    if m.base_mode & mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
        s.mode = px4_mode_name(int(m.custom_mode))


def _local_position(s: State, m: MAVLinkMessage) -> None:
    x, y, z, vx, vy, vz = (float(v) for v in (m.x, m.y, m.z, m.vx, m.vy, m.vz))
    if not _finite(s, m, x, y, z, vx, vy, vz):  # one bad field: the whole sample is suspect
        return
    s.position_ned = (x, y, z)
    s.position_enu = enu((x, y, z))
    s.velocity_ned = (vx, vy, vz)


def _global_position(s: State, m: MAVLinkMessage) -> None:
    s.geodetic = Geodetic(m.lat / 1e7, m.lon / 1e7, m.alt / 1000.0, m.relative_alt / 1000.0)


def _home(s: State, m: MAVLinkMessage) -> None:
    s.home = Home(m.latitude / 1e7, m.longitude / 1e7, m.altitude / 1000.0)


def _attitude(s: State, m: MAVLinkMessage) -> None:
    if _finite(s, m, m.roll, m.pitch, m.yaw):
        s.attitude_deg = (math.degrees(m.roll), math.degrees(m.pitch), math.degrees(m.yaw))


def _battery(s: State, m: MAVLinkMessage) -> None:
    if int(m.battery_remaining) >= 0:
        s.battery_fraction = int(m.battery_remaining) / 100.0


_PREARM = 0x10000000  # MAV_SYS_STATUS_PREARM_CHECK


def _sys_status(s: State, m: MAVLinkMessage) -> None:
    _battery(s, m)
    s.sensors = (int(m.onboard_control_sensors_present), int(m.onboard_control_sensors_enabled),
                 int(m.onboard_control_sensors_health))
    if int(m.onboard_control_sensors_present) & _PREARM:
        s.prearm_ok = bool(int(m.onboard_control_sensors_health) & _PREARM)
    else:
        s.prearm_ok = None


def _extended(s: State, m: MAVLinkMessage) -> None:
    s.landed_state = enum_name("MAV_LANDED_STATE", int(m.landed_state))


def _wind(s: State, m: MAVLinkMessage) -> None:
    x, y, z = float(m.wind_x), float(m.wind_y), float(m.wind_z)
    if _finite(s, m, x, y, z):
        s.wind = wind_from_ned(x, y, z)


def _debug_array(s: State, m: MAVLinkMessage) -> None:
    name = m.name.decode(errors="replace") if isinstance(m.name, bytes) else str(m.name)
    if name.rstrip("\x00") != CTL_ARRAY_NAME:
        return
    data = tuple(float(v) for v in m.data)
    s.ctl = data
    if len(data) > Ctl.LAW and math.isfinite(data[Ctl.LAW]) and abs(data[Ctl.LAW]) < 2**31:
        s.law = int(round(data[Ctl.LAW]))


def _mission_current(s: State, m: MAVLinkMessage) -> None:
    total = int(getattr(m, "total", 0))
    state = enum_name("MISSION_STATE", int(getattr(m, "mission_state", 0)))
    s.mission = MissionProgress(int(m.seq), total, state)


def _statustext(s: State, m: MAVLinkMessage) -> None:
    text = m.text.decode(errors="replace") if isinstance(m.text, bytes) else str(m.text)
    add_statustext(s, int(m.severity), text.rstrip("\x00"))


def fold_chunk(s: State, joiner: StatusTextJoiner, frame: Frame) -> bool:
    """A chunked STATUSTEXT (MAVLink 2 ``id`` != 0) goes into the state once whole (False: not applied as it
    is); a single one is True (applied as usual)."""
    if not getattr(frame.msg, "id", 0):
        return True
    text = joiner.feed(frame.msg, (frame.src_system, frame.src_component))
    if text is not None:
        add_statustext(s, int(frame.msg.severity), text)
    return False


def add_statustext(s: State, severity: int, text: str) -> None:
    """One STATUSTEXT (a single message, or chunks already joined by ``link.statustext``)."""
    s.statustext.append(StatusText(severity, text))
    del s.statustext[:-MAX_STATUSTEXT]


_HANDLERS = {
    "HEARTBEAT": _heartbeat,
    "LOCAL_POSITION_NED": _local_position,
    "GLOBAL_POSITION_INT": _global_position,
    "HOME_POSITION": _home,
    "ATTITUDE": _attitude,
    "SYS_STATUS": _sys_status,
    "BATTERY_STATUS": _battery,
    "EXTENDED_SYS_STATE": _extended,
    "WIND_COV": _wind,
    "DEBUG_FLOAT_ARRAY": _debug_array,
    "MISSION_CURRENT": _mission_current,
    "STATUSTEXT": _statustext,
}
