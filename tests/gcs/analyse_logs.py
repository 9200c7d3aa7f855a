"""Synthetic MCAP flights for the ``gcs analyse`` tests, written with our Recorder from pymavlink frames."""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from gcs.recorder import Recorder
from link.codec import Codec
from link.dialect import MAVLinkMessage, mav
from link.params.values import encode_value

T0_NS = 1_765_000_000_000_000_000
BOOT0_MS = 5_000  # the vehicle had been up 5 s when the file starts: t = 0 there
RATE_HZ = 50
LOITER = (4 << 16) | (3 << 24)
MISSION_MODE = (4 << 16) | (4 << 24)


@dataclass
class SynthFlight:
    """Positions pos(t) ENU m sampled at RATE_HZ for ``duration_s``; optional gust span and extras."""

    pos: Callable[[np.ndarray], np.ndarray]
    duration_s: float = 40.0
    gust_s: tuple[float, float] | None = (10.0, 30.0)
    objectives: list[tuple[float, float, float]] = field(default_factory=list)
    ctl: Callable[[float], list[float]] | None = None
    params: dict[str, float] = field(default_factory=dict)
    param_types: dict[str, int] = field(default_factory=dict)  # name -> MAV_PARAM_TYPE (default REAL32)
    drop_every: int = 0  # drop every n-th vehicle frame after encoding (seq gap of 1)
    modes: Callable[[float], tuple[int, bool]] = lambda t: (LOITER, True)
    mission_local_ned: list[tuple[float, float, float]] = field(default_factory=list)  # ENU points
    mission_current: Callable[[float], int] | None = None
    wind_compid: int = 1  # the component that sends WIND_COV (25: the HIL bridge)
    restart_s: float | None = None  # the vehicle's clock restarts (from 0) at this time (a reboot)
    dropped: int = 0  # set by write_flight: frames lost to drop_s
    drop_s: tuple[float, float] | None = None  # every vehicle frame sent in [t0, t1) is lost on the link
    bogus_boot_s: float | None = None  # the LOCAL_POSITION_NED sent at this time says time_boot_ms = 0


def _msgs(f: SynthFlight, k: int) -> list[MAVLinkMessage]:
    t = k / RATE_HZ
    ms = BOOT0_MS + k * 1000 // RATE_HZ
    if f.restart_s is not None and t >= f.restart_s:
        ms = (k - round(f.restart_s * RATE_HZ)) * 1000 // RATE_HZ
    us = ms * 1000
    e, n, u = (float(v) for v in f.pos(np.array([t]))[0])
    lpos_ms = 0 if f.bogus_boot_s is not None and k == round(f.bogus_boot_s * RATE_HZ) else ms
    out: list[MAVLinkMessage] = [mav.MAVLink_local_position_ned_message(lpos_ms, n, e, -u, 0.0, 0.0, 0.0),
                                 mav.MAVLink_attitude_message(ms, 0.1, -0.2, 0.3, 0.0, 0.0, 0.0)]
    if f.ctl is not None:
        out.append(mav.MAVLink_debug_float_array_message(us, b"CTL", 1, (f.ctl(t) + [0.0] * 58)[:58]))
    if k % (RATE_HZ // 10) == 0:
        on = f.gust_s is not None and f.gust_s[0] <= t < f.gust_s[1]
        out.append(mav.MAVLink_wind_cov_message(us, 3.0 if on else 0.1, 3.0 if on else 0.0, 0.0, 0, 0, 1, 0, 0))
    if k % RATE_HZ == 0:
        mode, armed = f.modes(t)
        out.append(mav.MAVLink_heartbeat_message(mav.MAV_TYPE_QUADROTOR, mav.MAV_AUTOPILOT_PX4,
                                                 0x19 | (0x80 if armed else 0), mode, 4, 3))
    if f.mission_current is not None and k % (RATE_HZ // 5) == 0:
        out.append(mav.MAVLink_mission_current_message(f.mission_current(t), len(f.mission_local_ned), 3, 0))
    return out


def _mission(rec: Recorder, gcs: Codec, points: Iterable[tuple[float, float, float]]) -> None:
    pts = list(points)
    count = mav.MAVLink_mission_count_message(1, 1, len(pts), 0)
    rec.record_tx(count, gcs.encode(count), T0_NS + 1000)
    for seq, (e, n, u) in enumerate(pts):
        item = mav.MAVLink_mission_item_int_message(1, 1, seq, mav.MAV_FRAME_LOCAL_NED, mav.MAV_CMD_NAV_WAYPOINT,
                                                    0, 1, 0.0, 0.3, 0.0, float("nan"), round(n * 1e4),
                                                    round(e * 1e4), -u, 0)
        rec.record_tx(item, gcs.encode(item), T0_NS + 2000 + seq)


def write_flight(path: Path, f: SynthFlight) -> Path:
    """Write the flight; log time advances 1/RATE_HZ s per sample (1x real time)."""
    vehicle, gcs = Codec(sysid=1, compid=1), Codec(sysid=255, compid=190)
    wind_src = vehicle if f.wind_compid == 1 else Codec(sysid=1, compid=f.wind_compid)
    n_sent = 0
    f.dropped = 0
    with Recorder(path) as rec:
        if f.mission_local_ned:
            _mission(rec, gcs, f.mission_local_ned)
        for name, value in f.params.items():
            ptype = f.param_types.get(name, mav.MAV_PARAM_TYPE_REAL32)
            pv = mav.MAVLink_param_value_message(name.encode(), encode_value(value, ptype), ptype, 100, 0)
            for fr in gcs.decode(vehicle.encode(pv)):
                rec.record_rx(fr, T0_NS + 3000)
        for i, obj in enumerate(f.objectives):
            rec.event("objective", {"enu_m": list(obj)}, T0_NS + 10_000 + i)
        for k in range(int(f.duration_s * RATE_HZ) + 1):
            log_ns = T0_NS + k * 1_000_000_000 // RATE_HZ + 1_000_000
            for m in _msgs(f, k):
                raw = (wind_src if m.get_type() == "WIND_COV" else vehicle).encode(m)
                n_sent += 1
                if f.drop_every and n_sent % f.drop_every == 0:
                    continue
                if f.drop_s is not None and f.drop_s[0] <= k / RATE_HZ < f.drop_s[1]:
                    f.dropped += 1
                    continue
                for fr in gcs.decode(raw):
                    rec.record_rx(fr, log_ns)
    return path


def constant(offset: tuple[float, float, float], obj: tuple[float, float, float] = (1.0, 1.0, 1.0),
             ) -> Callable[[np.ndarray], np.ndarray]:
    return lambda t: np.tile(np.add(obj, offset), (len(t), 1))
