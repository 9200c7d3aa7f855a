"""Offline analysis throughput: ``gcs.analysis.analyse_file`` against a naive MCAP read, same run, same file.

Data: a synthetic flight of ``--minutes`` (60) minutes of vehicle time written with ``gcs.recorder.Recorder``
from real pymavlink-encoded frames (``link.codec.Codec`` encode -> decode): LOCAL_POSITION_NED and ATTITUDE
at 100 Hz, DEBUG_FLOAT_ARRAY ``CTL`` at 50 Hz, WIND_COV and GLOBAL_POSITION_INT at 10 Hz, HEARTBEAT,
SYS_STATUS and MISSION_CURRENT at 1 Hz, the ground station's HEARTBEAT at 1 Hz (tx), an objective and a gust
event. The recorder also writes ``/mavlink/raw`` and the Foxglove topics, as in a real session. The file
goes into a temporary directory that is removed at the end.

Baseline: ``mcap.reader.make_reader(f).iter_messages()`` + ``json.loads`` of every message into per-topic
Python lists (what a first script would do). Ours: the whole analysis (hover score, controller, link,
summary; no plots). Both rates are MCAP messages of the file per second of wall time (best of ``-r``).

Usage: python bench/analyse_speed.py [--minutes M] [-r REPEATS]
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from mcap.reader import make_reader  # noqa: E402

from gcs.analysis import analyse_file  # noqa: E402
from gcs.recorder import Recorder  # noqa: E402
from link.codec import Codec  # noqa: E402
from link.dialect import MAVLinkMessage, mav  # noqa: E402

T0_NS = 1_765_000_000_000_000_000
TARGET_RATIO = 2.0
GUST_S = (600.0, 1800.0)


def _tick_messages(k: int) -> list[MAVLinkMessage]:
    """Vehicle messages of the 10 ms tick ``k`` (t = k/100 s of vehicle time)."""
    t_s = k / 100.0
    ms, us = k * 10, k * 10_000
    e, n = 1.0 + 0.05 * math.sin(0.3 * t_s), 1.0 + 0.05 * math.cos(0.3 * t_s)
    out = [mav.MAVLink_local_position_ned_message(ms, n, e, -1.0, 0.01, 0.02, 0.0),
           mav.MAVLink_attitude_message(ms, 0.01 * math.sin(t_s), -0.01, 1.5, 0.0, 0.0, 0.0)]
    if k % 2 == 0:
        ctl = [0.62, 0.0, 0.0, 0.0] + [0.01 * math.sin(t_s + i) for i in range(33)] + [2.0]
        out.append(mav.MAVLink_debug_float_array_message(us, b"CTL", 1, ctl + [0.0] * 20))
    if k % 10 == 0:
        gust = 4.0 if GUST_S[0] <= t_s < GUST_S[1] else 0.0
        out.append(mav.MAVLink_wind_cov_message(us, gust * 0.7, gust * 0.7, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0))
        out.append(mav.MAVLink_global_position_int_message(ms, 372939000, 1269754000, 61000, 1000, 0, 0, 0, 9000))
    if k % 100 == 0:
        out.append(mav.MAVLink_heartbeat_message(mav.MAV_TYPE_QUADROTOR, mav.MAV_AUTOPILOT_PX4, 0x99,
                                                 (4 << 16) | (3 << 24), mav.MAV_STATE_ACTIVE, 3))
        out.append(mav.MAVLink_sys_status_message(0, 0, 0, 100, 4000, -1, 90, 0, 0, 0, 0, 0, 0))
        out.append(mav.MAVLink_mission_current_message(0, 0, 0, 0))
    return out


def write_log(path: Path, minutes: float) -> int:
    """The synthetic flight; returns the number of frames received."""
    vehicle, gcs = Codec(sysid=1, compid=1), Codec(sysid=255, compid=190)
    hb = mav.MAVLink_heartbeat_message(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3)
    n_frames = 0
    with Recorder(path) as rec:
        rec.event("objective", {"enu_m": [1.0, 1.0, 1.0]}, T0_NS)
        for k in range(int(minutes * 60 * 100)):
            log_ns = T0_NS + k * 10_000_000
            for m in _tick_messages(k):
                for fr in gcs.decode(vehicle.encode(m)):
                    rec.record_rx(fr, log_ns)
                    n_frames += 1
            if k % 100 == 50:
                rec.record_tx(hb, gcs.encode(hb), log_ns)
            if k == int(GUST_S[0] * 100):
                rec.event("gust", {"min_m_s": 3.0, "max_m_s": 5.0, "from_deg": 225.0}, log_ns)
    return n_frames


def naive(path: Path) -> tuple[float, int]:
    """Baseline: iter_messages + json.loads into per-topic lists. Returns (seconds, messages)."""
    t = time.perf_counter()
    topics: dict[str, list[tuple[int, int, object]]] = {}
    n = 0
    with open(path, "rb") as f:
        for _s, ch, m in make_reader(f).iter_messages():
            topics.setdefault(ch.topic, []).append((m.log_time, m.publish_time, json.loads(m.data)))
            n += 1
    return time.perf_counter() - t, n


def ours(path: Path) -> tuple[float, int]:
    t = time.perf_counter()
    report = analyse_file(path)
    dt = time.perf_counter() - t
    return dt, report.messages


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=60.0, help="vehicle time of the synthetic flight")
    ap.add_argument("-r", "--repeats", type=int, default=2)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "hour.mcap"
        t = time.perf_counter()
        n_frames = write_log(path, args.minutes)
        print(f"wrote {n_frames:,} frames, {path.stat().st_size / 1e6:.1f} MB in {time.perf_counter() - t:.0f} s")
        base_s, n_base = min(naive(path) for _ in range(args.repeats))
        our_s, n_ours = min(ours(path) for _ in range(args.repeats))
    assert n_base == n_ours, (n_base, n_ours)
    print(f"{n_base:,} MCAP messages, best of {args.repeats}")
    print(f"naive (iter_messages + json.loads): {n_base / base_s:10,.0f} messages/s  ({base_s:.2f} s)")
    print(f"gcs analyse (whole analysis)      : {n_ours / our_s:10,.0f} messages/s  ({our_s:.2f} s)")
    ratio = base_s / our_s
    verdict = "meets" if ratio >= TARGET_RATIO else "MISSES"
    print(f"ratio ours/naive: {ratio:.2f}x  (target >= {TARGET_RATIO:.0f}x: {verdict})")


if __name__ == "__main__":
    main()
