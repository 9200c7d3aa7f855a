"""PX4 ULog -> MCAP in our layout: the MAVLink messages PX4 would have streamed, built from the topics it
logged the way PX4's own streams build them (``src/modules/mavlink/streams/*.hpp``), and written through
:class:`gcs.recorder.Recorder` as received from PX4 (sysid 1, compid 1): ``/mavlink/<NAME>``,
``/mavlink/raw`` and the Foxglove topics, exactly as a live recording.

One message per logged sample (the log's rates, not the stream's):

=================================  ===========================================================================
ULog topic                         MAVLink message
=================================  ===========================================================================
vehicle_local_position             LOCAL_POSITION_NED (time_boot_ms = timestamp // 1000; x y z vx vy vz NED)
vehicle_attitude                   ATTITUDE (Euler angles of q as PX4's matrix::Eulerf; body rates from the
                                   latest vehicle_angular_velocity) and ATTITUDE_QUATERNION (q, rates)
vehicle_global_position            GLOBAL_POSITION_INT (lat/lon 1e-7 deg, alt mm AMSL, relative_alt mm above
                                   the latest home_position, vx vy vz cm/s and hdg from the latest
                                   vehicle_local_position)
home_position (valid_hpos)         HOME_POSITION
vehicle_local_position_setpoint    POSITION_TARGET_LOCAL_NED (type_mask: IGNORE for non-finite fields);
  (else trajectory_setpoint)       MAV_FRAME_LOCAL_NED
vehicle_status (+ control mode,    HEARTBEAT at 1 Hz and at every change (base_mode: armed, HIL, manual,
  actuator_armed)                  stabilize, auto/guided; custom_mode from nav_state_display; MAV_STATE)
vehicle_land_detected              EXTENDED_SYS_STATE (on ground / in air / takeoff / landing)
wind                               WIND_COV (EKF2's wind estimate, as PX4 streams it)
logged messages                    STATUSTEXT (severity = log level; ANSI colours removed; 50-byte chunks)
=================================  ===========================================================================

Clock: a message's log time is ``(boot_utc_us + timestamp) × 1000`` ns (``gcs.convert.ulog_read``);
``publish_time`` the message's own ``time_boot_ms``/``time_usec`` as in a live recording.
"""

from __future__ import annotations

import math
import re
from collections import Counter
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from gcs.convert.core import _output
from gcs.convert.errors import NoUlogDataError
from gcs.convert.ulog_read import Clock, Loss, MissingFieldError, boot_utc_us, check_header, dataset, load, scan
from gcs.recorder.writer import Recorder
from link.codec import Codec, Frame
from link.dialect import MAVLinkMessage, mav
from link.frames import quaternion_from_euler
from link.heartbeat import px4_custom_mode

PX4_SYSID, PX4_COMPID = 1, 1
LPOS = "vehicle_local_position"
TOPICS = [LPOS, "vehicle_attitude", "vehicle_angular_velocity", "vehicle_global_position", "home_position",
          "vehicle_local_position_setpoint", "trajectory_setpoint", "vehicle_status", "vehicle_control_mode",
          "actuator_armed", "vehicle_land_detected", "position_setpoint_triplet", "wind", "vehicle_gps_position"]
_FLUSH_INTERVAL_NS = 60_000_000_000  # offline: chunks end on size (as gcs.convert.core)
_ANSI = re.compile(r"\x1b\[[0-9;]*[A-Za-z]")
_TEXT_LEN = 50

#: nav_state -> (PX4 main mode, sub mode): get_px4_custom_mode() in src/modules/commander/px4_custom_mode.h.
_AUTO, _POSCTL = 4, 3
NAV_STATE_MODE: dict[int, tuple[int, int]] = {
    0: (1, 0), 1: (2, 0), 8: (11, 0), 2: (_POSCTL, 0), 6: (_POSCTL, 2), 3: (_AUTO, 4), 4: (_AUTO, 3),
    5: (_AUTO, 5), 10: (5, 0), 12: (_AUTO, 6), 13: (10, 0), 14: (6, 0), 15: (7, 0), 17: (_AUTO, 2),
    18: (_AUTO, 6), 19: (_AUTO, 8), 20: (_AUTO, 9), 21: (_POSCTL, 1), 22: (_AUTO, 10), 7: (_AUTO, 19),
    **{23 + k: (_AUTO, 11 + k) for k in range(8)},  # EXTERNAL1..8
}

Item = tuple[int, MAVLinkMessage]  # (ULog timestamp µs, message)
Data = dict[str, np.ndarray]


@dataclass(frozen=True)
class UlogToMcap:
    """Result of :func:`ulog_to_mcap`. ``counts``: messages written per MAVLink name; ``first_us`` /
    ``last_us``: their boot-time span, µs; ``t0_boot_s``: boot time of the first vehicle_local_position
    sample, s (``gcs analyse``'s vehicle time 0; None without one); ``clock``: how log times were set;
    ``loss``: what the log lacks (truncated, damaged, dropouts)."""

    counts: dict[str, int]
    first_us: int
    last_us: int
    t0_boot_s: float | None
    clock: Clock
    loss: Loss

    @property
    def messages(self) -> int:
        return sum(self.counts.values())


def _f32(x: Any) -> float:
    """A float as MAVLink's float32 carries it (NaN stays NaN: JSON null)."""
    return float(np.float32(x))


def _latest(t_ref: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Index of the latest ``t_ref`` sample at or before each ``t`` (-1: none yet)."""
    return np.searchsorted(t_ref, t, side="right") - 1


def euler_from_q(q: np.ndarray) -> np.ndarray:
    """(N, 4) quaternions (w, x, y, z) -> (N, 3) roll, pitch, yaw rad, as PX4's ``matrix::Euler(Dcm)``."""
    a, b, c, d = (q[:, i].astype(float) for i in range(4))
    d20 = 2 * (b * d - a * c)
    theta = np.arcsin(np.clip(-d20, -1.0, 1.0))
    phi = np.arctan2(2 * (a * b + c * d), a * a - b * b - c * c + d * d)
    psi = np.arctan2(2 * (b * c + a * d), a * a + b * b - c * c - d * d)
    d02, d12 = 2 * (a * c + b * d), 2 * (c * d - a * b)
    up, down = np.abs(theta - math.pi / 2) < 1e-3, np.abs(theta + math.pi / 2) < 1e-3
    psi = np.where(up, np.arctan2(d12, d02), np.where(down, np.arctan2(-d12, -d02), psi))
    return np.stack([np.where(up | down, 0.0, phi), theta, psi], axis=1)


def _lpos(d: Data) -> Iterator[Item]:
    for k, t in enumerate(d["timestamp"].tolist()):
        yield t, mav.MAVLink_local_position_ned_message(
            t // 1000, *(_f32(d[f][k]) for f in ("x", "y", "z", "vx", "vy", "vz")))


def _attitude(att: Data, rates: Data | None) -> Iterator[Item]:
    t = att["timestamp"]
    q = np.stack([att[f"q[{i}]"] for i in range(4)], axis=1)
    rpy = euler_from_q(q)
    if rates is None:
        w = np.zeros((t.size, 3))
    else:
        idx = _latest(rates["timestamp"], t)
        w = np.stack([rates[f"xyz[{i}]"] for i in range(3)], axis=1)[np.clip(idx, 0, None)].astype(float)
        w[idx < 0] = 0.0  # PX4 copies a zeroed struct before the first sample
    for k, tk in enumerate(t.tolist()):
        body = [_f32(v) for v in w[k]]
        yield tk, mav.MAVLink_attitude_message(tk // 1000, *(_f32(v) for v in rpy[k]), *body)
        yield tk, mav.MAVLink_attitude_quaternion_message(tk // 1000, *(_f32(v) for v in q[k]), *body,
                                                          [0.0, 0.0, 0.0, 0.0])


def _int(x: float, lo: int, hi: int) -> int:
    """C's float -> int conversion (toward zero), kept in the field's range (NaN -> 0)."""
    return 0 if not math.isfinite(x) else min(max(int(x), lo), hi)


def _gpos(g: Data, lpos: Data | None, home: Data | None) -> Iterator[Item]:
    t = g["timestamp"]
    li = _latest(lpos["timestamp"], t) if lpos is not None else np.full(t.size, -1)
    hi = _latest(home["timestamp"], t) if home is not None else np.full(t.size, -1)
    i32 = (-(2**31), 2**31 - 1)
    for k, tk in enumerate(t.tolist()):
        alt = float(np.float32(g["alt"][k]))
        rel = alt
        if home is not None and hi[k] >= 0 and home["valid_alt"][hi[k]]:
            rel = alt - float(home["alt"][hi[k]])
        v, hdg = (0.0, 0.0, 0.0), 65535
        if lpos is not None and li[k] >= 0:
            j = li[k]
            v = (float(lpos["vx"][j]) * 100, float(lpos["vy"][j]) * 100, float(lpos["vz"][j]) * 100)
            h = float(lpos["heading"][j])
            hdg = _int(math.degrees(h % (2 * math.pi)) * 100, 0, 65535) if math.isfinite(h) else 65535
        yield tk, mav.MAVLink_global_position_int_message(
            tk // 1000, _int(float(g["lat"][k]) * 1e7, *i32), _int(float(g["lon"][k]) * 1e7, *i32),
            _int(alt * 1000, *i32), _int(rel * 1000, *i32), *(_int(x, -32768, 32767) for x in v), hdg)


def _home(h: Data) -> Iterator[Item]:
    i32 = (-(2**31), 2**31 - 1)
    for k, tk in enumerate(h["timestamp"].tolist()):
        if not h["valid_hpos"][k]:
            continue
        q = quaternion_from_euler(float(h["roll"][k]), float(h["pitch"][k]), float(h["yaw"][k]))
        yield tk, mav.MAVLink_home_position_message(
            _int(float(h["lat"][k]) * 1e7, *i32), _int(float(h["lon"][k]) * 1e7, *i32),
            _int(float(h["alt"][k]) * 1e3, *i32), *(_f32(h[f][k]) for f in ("x", "y", "z")),
            [_f32(v) for v in q], 0.0, 0.0, 0.0, tk)


#: POSITION_TARGET_TYPEMASK bits of x y z vx vy vz ax ay az (yaw 1024, yaw rate 2048).
_SP_BITS = (1, 2, 4, 8, 16, 32, 64, 128, 256)


def _setpoint(d: Data, names: tuple[str, ...]) -> Iterator[Item]:
    """POSITION_TARGET_LOCAL_NED from the 11 fields ``names`` (x y z vx vy vz ax ay az yaw yawspeed)."""
    for k, tk in enumerate(d["timestamp"].tolist()):
        vals = [_f32(d[f][k]) for f in names]
        mask = sum(bit for bit, v in zip((*_SP_BITS, 1024, 2048), vals, strict=True) if not math.isfinite(v))
        yield tk, mav.MAVLink_position_target_local_ned_message(tk // 1000, mav.MAV_FRAME_LOCAL_NED, mask, *vals)


LPOS_SP_FIELDS = ("x", "y", "z", "vx", "vy", "vz", "acceleration[0]", "acceleration[1]", "acceleration[2]",
                  "yaw", "yawspeed")
TRAJ_SP_FIELDS = ("position[0]", "position[1]", "position[2]", "velocity[0]", "velocity[1]", "velocity[2]",
                  "acceleration[0]", "acceleration[1]", "acceleration[2]", "yaw", "yawspeed")


def _col(d: Data | None, name: str, idx: np.ndarray, default: int = 0) -> np.ndarray:
    """``d[name]`` at the indexes ``idx`` (-1 or a missing topic/field: ``default``), as int."""
    if d is None or name not in d:
        return np.full(idx.size, default, dtype=np.int64)
    v = d[name].astype(np.int64)[np.clip(idx, 0, None)]
    return np.where(idx < 0, default, v)


def _heartbeats(st: Data, mode: Data | None, armed: Data | None, end_us: int) -> Iterator[Item]:
    """HEARTBEAT (HEARTBEAT.hpp) at 1 Hz from the first vehicle_status sample to ``end_us`` and at each change."""
    ts = st["timestamp"].astype(np.int64)
    ticks = np.arange(int(ts[0]), max(int(end_us), int(ts[0])) + 1, 1_000_000, dtype=np.int64)
    t = np.union1d(ticks, ts)
    si = _latest(ts, t)
    mi = _latest(mode["timestamp"], t) if mode is not None else np.full(t.size, -1)
    ai = _latest(armed["timestamp"], t) if armed is not None else np.full(t.size, -1)
    is_armed = _col(st, "arming_state", si) == 2
    base = mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED + np.where(is_armed, mav.MAV_MODE_FLAG_SAFETY_ARMED, 0)
    base |= np.where(_col(st, "hil_state", si) == 1, mav.MAV_MODE_FLAG_HIL_ENABLED, 0)
    base |= np.where(_col(mode, "flag_control_manual_enabled", mi) != 0, mav.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED, 0)
    base |= np.where(_col(mode, "flag_control_attitude_enabled", mi) != 0, mav.MAV_MODE_FLAG_STABILIZE_ENABLED, 0)
    auto = mav.MAV_MODE_FLAG_AUTO_ENABLED | mav.MAV_MODE_FLAG_STABILIZE_ENABLED | mav.MAV_MODE_FLAG_GUIDED_ENABLED
    base |= np.where(_col(mode, "flag_control_auto_enabled", mi) != 0, auto, 0)
    nav = _col(st, "nav_state_display" if "nav_state_display" in st else "nav_state", si)
    state = np.where(is_armed, np.where(_col(st, "failsafe", si) != 0, mav.MAV_STATE_CRITICAL, mav.MAV_STATE_ACTIVE),
                     np.where(_col(st, "calibration_enabled", si) | _col(st, "rc_calibration_in_progress", si)
                              | _col(armed, "in_esc_calibration_mode", ai), mav.MAV_STATE_CALIBRATING,
                              np.where(_col(st, "pre_flight_checks_pass", si) != 0, mav.MAV_STATE_STANDBY,
                                       mav.MAV_STATE_UNINIT)))
    term = _col(armed, "termination", ai) | _col(armed, "kill", ai) | (
        _col(armed, "lockdown", ai) & (_col(st, "hil_state", si) == 0))
    state = np.where(term != 0, mav.MAV_STATE_FLIGHT_TERMINATION, state)
    vtype = _col(st, "system_type", si, mav.MAV_TYPE_QUADROTOR)
    tick = set(ticks.tolist())
    last: tuple[int, ...] | None = None
    for k, tk in enumerate(t.tolist()):
        custom = px4_custom_mode(*NAV_STATE_MODE.get(int(nav[k]), (0, 0)))
        now = (int(vtype[k]), int(base[k]), custom, int(state[k]))
        if tk in tick or now != last:
            yield tk, mav.MAVLink_heartbeat_message(now[0], mav.MAV_AUTOPILOT_PX4, now[1], now[2], now[3], 3)
        last = now


def _ext_state(land: Data, mode: Data | None, triplet: Data | None) -> Iterator[Item]:
    """EXTENDED_SYS_STATE (EXTENDED_SYS_STATE.hpp) at each vehicle_land_detected sample (not VTOL)."""
    t = land["timestamp"]
    mi = _latest(mode["timestamp"], t) if mode is not None else np.full(t.size, -1)
    pi = _latest(triplet["timestamp"], t) if triplet is not None else np.full(t.size, -1)
    auto, valid = _col(mode, "flag_control_auto_enabled", mi), _col(triplet, "current.valid", pi)
    kind = _col(triplet, "current.type", pi, -1)
    for k, tk in enumerate(t.tolist()):
        landed = mav.MAV_LANDED_STATE_ON_GROUND if land["landed"][k] else mav.MAV_LANDED_STATE_IN_AIR
        if landed == mav.MAV_LANDED_STATE_IN_AIR and auto[k] and valid[k] and pi[k] >= 0 and mi[k] >= 0:
            landed = {3: mav.MAV_LANDED_STATE_TAKEOFF, 4: mav.MAV_LANDED_STATE_LANDING}.get(int(kind[k]), landed)
        yield tk, mav.MAVLink_extended_sys_state_message(mav.MAV_VTOL_STATE_UNDEFINED, landed)


def _wind(w: Data, lpos: Data | None) -> Iterator[Item]:
    t = w["timestamp"]
    li = _latest(lpos["timestamp"], t) if lpos is not None else np.full(t.size, -1)
    for k, tk in enumerate(t.tolist()):
        alt = math.nan
        if lpos is not None and li[k] >= 0 and lpos["z_valid"][li[k]] and lpos["z_global"][li[k]]:
            alt = float(lpos["ref_alt"][li[k]]) - float(lpos["z"][li[k]])
        yield tk, mav.MAVLink_wind_cov_message(
            tk, _f32(w["windspeed_north"][k]), _f32(w["windspeed_east"][k]), 0.0,
            _f32(float(w["variance_north"][k]) + float(w["variance_east"][k])), 0.0, _f32(alt), 0.0, 0.0)


def _statustext(ulog: Any) -> Iterator[Item]:
    msgs = list(ulog.logged_messages) + [m for v in ulog.logged_messages_tagged.values() for m in v]
    chunked = 0
    for m in sorted(msgs, key=lambda m: m.timestamp):
        level = m.log_level - ord("0") if m.log_level >= ord("0") else m.log_level
        text = _ANSI.sub("", m.message).encode("ascii", "replace")
        chunks = [text[i:i + _TEXT_LEN] for i in range(0, max(len(text), 1), _TEXT_LEN)]
        if len(chunks) > 1:
            chunked = chunked % 65535 + 1
        for seq, chunk in enumerate(chunks):
            yield int(m.timestamp), mav.MAVLink_statustext_message(min(max(level, 0), 7), chunk,
                                                                   chunked if len(chunks) > 1 else 0, seq)


def _items(ulog: Any, notes: list[str]) -> tuple[list[Item], Data | None]:
    """Every converted message, sorted by ULog timestamp (stable), and the vehicle_local_position data. A topic
    that lacks a field it needs is left out and said in ``notes``."""
    get: Callable[[str], Data | None] = lambda name: dataset(ulog, name)  # noqa: E731
    lpos, home, mode, armed = get(LPOS), get("home_position"), get("vehicle_control_mode"), get("actuator_armed")
    parts: list[tuple[str, Callable[[], Iterator[Item]]]] = []
    if lpos is not None:
        parts.append((LPOS, lambda: _lpos(lpos)))
    if (att := get("vehicle_attitude")) is not None:
        parts.append(("vehicle_attitude", lambda: _attitude(att, get("vehicle_angular_velocity"))))
    if (gpos := get("vehicle_global_position")) is not None:
        parts.append(("vehicle_global_position", lambda: _gpos(gpos, lpos, home)))
    if home is not None:
        parts.append(("home_position", lambda: _home(home)))
    if (sp := get("vehicle_local_position_setpoint")) is not None:
        parts.append(("vehicle_local_position_setpoint", lambda: _setpoint(sp, LPOS_SP_FIELDS)))
    elif (traj := get("trajectory_setpoint")) is not None:
        parts.append(("trajectory_setpoint", lambda: _setpoint(traj, TRAJ_SP_FIELDS)))
    if (st := get("vehicle_status")) is not None:
        parts.append(("vehicle_status", lambda: _heartbeats(st, mode, armed, int(ulog.last_timestamp))))
    if (land := get("vehicle_land_detected")) is not None:
        parts.append(("vehicle_land_detected", lambda: _ext_state(land, mode, get("position_setpoint_triplet"))))
    if (wind := get("wind")) is not None:
        parts.append(("wind", lambda: _wind(wind, lpos)))
    parts.append(("logged messages", lambda: _statustext(ulog)))
    items: list[Item] = []
    for topic, make in parts:
        try:
            items += list(make())
        except MissingFieldError as exc:
            notes.append(f"{topic} not converted: {exc.topic} has no field {exc.name!r} (another PX4 version?)")
    items.sort(key=lambda it: it[0])
    return items, lpos


def ulog_to_mcap(src: Path, dst: Path, *, overwrite: bool = False) -> UlogToMcap:
    """Convert a PX4 ULog to an MCAP recording in our layout (module docstring).

    Raises:
        NotAUlogError: not a ULog, or pyulog cannot parse it. NoUlogDataError: no sample of a mapped topic.
        OSError: ``src`` unreadable, ``dst`` exists (without ``overwrite``) or unwritable.
    """
    data = src.read_bytes()
    check_header(data)
    found = scan(data)
    del data
    ulog = load(src, TOPICS)
    loss = Loss(scan=found, pyulog_corrupt=bool(ulog.file_corruption), dropouts=len(ulog.dropouts),
                dropout_ms=int(sum(d.duration for d in ulog.dropouts)))
    items, lpos = _items(ulog, loss.notes)
    if not items:
        where = " in its readable part" if loss.truncated or loss.damaged else ""
        raise NoUlogDataError(f"no sample of any topic it converts ({LPOS}, vehicle_attitude, ..., or a logged "
                              f"message){where}")
    clock = boot_utc_us(ulog)
    codec, counts = Codec(sysid=PX4_SYSID, compid=PX4_COMPID), Counter[str]()
    with _output(dst, overwrite) as f, Recorder(f, flush_interval_ns=_FLUSH_INTERVAL_NS) as rec:
        for t_us, msg in items:
            raw = codec.encode(msg)
            rec.record_rx(Frame(msg=msg, src_system=PX4_SYSID, src_component=PX4_COMPID, seq=raw[4],
                                msg_id=msg.id, raw=raw), (clock.boot_utc_us + t_us) * 1000)
            counts[msg.msgname] += 1
    t0 = None if lpos is None else float(lpos["timestamp"][0]) / 1e6
    return UlogToMcap(counts=dict(counts), first_us=items[0][0], last_us=items[-1][0], t0_boot_s=t0, clock=clock,
                      loss=loss)
