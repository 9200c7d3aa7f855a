"""Recorder throughput: ``gcs.recorder.Recorder.record_rx`` against the bare ``mcap`` writer, same run.

Data: ``-n`` (50,000) decoded frames cycling through a telemetry mix (ATTITUDE, LOCAL_POSITION_NED,
GLOBAL_POSITION_INT, HEARTBEAT, WIND_COV, DEBUG_FLOAT_ARRAY, STATUSTEXT, COMMAND_ACK), 0.5 ms of log time
apart (2 kHz). The recorder turns each frame into its JSON object, the ``/mavlink/raw`` record and, for
GLOBAL_POSITION_INT / LOCAL_POSITION_NED / ATTITUDE, the Foxglove records. The baseline replays exactly
the MCAP records the recorder wrote (pre-encoded bytes, same channels, schemas, times) through
``mcap.writer.Writer`` with the same chunk size and compression and no periodic flush: the difference is
the recorder's own work (JSON encoding, NaN cleaning, base64, flushes). Both write to memory.

Prints frames/s and MCAP records/s of each (best of ``-r`` repeats), the ratio, and the target
recorder >= 20,000 frames/s (not asserted).

Usage: python bench/recorder_speed.py [-n N] [-r REPEATS]
"""

from __future__ import annotations

import argparse
import io
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from mcap.reader import make_reader  # noqa: E402
from mcap.writer import CompressionType, Writer  # noqa: E402

from gcs.recorder import Recorder  # noqa: E402
from gcs.recorder.writer import DEFAULT_CHUNK_SIZE  # noqa: E402
from link.codec import Codec, Frame  # noqa: E402
from link.dialect import mav  # noqa: E402

T0_NS = 1_765_000_000_000_000_000
DT_NS = 500_000  # 2 kHz
TARGET_FRAMES_S = 20_000


def telemetry_frames(n: int) -> list[Frame]:
    """``n`` decoded frames from sysid 1 / compid 1, a mix of telemetry with changing values."""
    vehicle, gcs = Codec(sysid=1, compid=1), Codec(sysid=255, compid=190)
    out: list[Frame] = []
    i = 0
    while len(out) < n:
        t_ms = i
        msgs = [
            mav.MAVLink_attitude_message(t_ms, 0.01 * i % 1, -0.02, 0.3, 0.1, 0.2, 0.3),
            mav.MAVLink_local_position_ned_message(t_ms, 1.0, 2.0, -3.0 - 1e-4 * i, 0.1, 0.2, 0.3),
            mav.MAVLink_global_position_int_message(t_ms, 372939000 + i, 1269754000, 63000, 3000, 1, 2, 3,
                                                    9000),
            mav.MAVLink_heartbeat_message(2, 12, 0x81, 0x30000, 4, 3),
            mav.MAVLink_wind_cov_message(t_ms * 1000, 1.0, -2.0, 0.5, 0.1, 0.2, 3.0, float("nan"), 0.4),
            mav.MAVLink_debug_float_array_message(t_ms * 1000, b"smc", 7, [0.5 * i] * 58),
            mav.MAVLink_statustext_message(6, b"bench", 0, 0),
            mav.MAVLink_command_ack_message(400, 0, 0, 0, 255, 190),
        ]
        for m in msgs:
            out.extend(gcs.decode(vehicle.encode(m)))
        i += 1
    return out[:n]


def run_recorder(frames: list[Frame]) -> tuple[float, bytes]:
    buf = io.BytesIO()
    t = time.perf_counter()
    with Recorder(buf) as rec:
        for k, fr in enumerate(frames):
            rec.record_rx(fr, T0_NS + k * DT_NS)
    return time.perf_counter() - t, buf.getvalue()


def pre_encoded(mcap_bytes: bytes) -> tuple[list[tuple[str, str, bytes]], list[tuple[str, int, int, bytes]]]:
    """The channels (topic, schema name, schema text) and records (topic, log, publish, data) of a file."""
    channels: dict[str, tuple[str, str, bytes]] = {}
    records: list[tuple[str, int, int, bytes]] = []
    for schema, ch, m in make_reader(io.BytesIO(mcap_bytes)).iter_messages(log_time_order=False):
        channels.setdefault(ch.topic, (ch.topic, schema.name, schema.data))
        records.append((ch.topic, m.log_time, m.publish_time, m.data))
    return list(channels.values()), records


def run_baseline(channels: list[tuple[str, str, bytes]], records: list[tuple[str, int, int, bytes]]) -> float:
    buf = io.BytesIO()
    t = time.perf_counter()
    w = Writer(buf, chunk_size=DEFAULT_CHUNK_SIZE, compression=CompressionType.ZSTD)
    w.start()
    schema_ids: dict[str, int] = {}
    ids: dict[str, int] = {}
    for topic, sname, sdata in channels:
        if sname not in schema_ids:
            schema_ids[sname] = w.register_schema(name=sname, encoding="jsonschema", data=sdata)
        ids[topic] = w.register_channel(topic=topic, message_encoding="json", schema_id=schema_ids[sname])
    for topic, log_ns, pub_ns, data in records:
        w.add_message(channel_id=ids[topic], log_time=log_ns, data=data, publish_time=pub_ns)
    w.finish()
    return time.perf_counter() - t


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-n", type=int, default=50_000, help="frames per run")
    ap.add_argument("-r", "--repeats", type=int, default=3)
    args = ap.parse_args()
    frames = telemetry_frames(args.n)
    rec_s, data = min(run_recorder(frames) for _ in range(args.repeats))
    channels, records = pre_encoded(data)
    base_s = min(run_baseline(channels, records) for _ in range(args.repeats))
    n, m = len(frames), len(records)
    print(f"{n} frames -> {m} MCAP records ({len(channels)} channels), {len(data) / 1e6:.1f} MB, "
          f"best of {args.repeats}")
    print(f"recorder    : {n / rec_s:10,.0f} frames/s  {m / rec_s:10,.0f} records/s  ({rec_s * 1e3:.0f} ms)")
    print(f"mcap writer : {n / base_s:10,.0f} frames/s  {m / base_s:10,.0f} records/s  "
          f"({base_s * 1e3:.0f} ms)  [same records, pre-encoded]")
    print(f"ratio recorder/writer throughput: {base_s / rec_s:.2f}  "
          f"(recorder costs {rec_s / base_s:.2f}x the bare writer)")
    verdict = "meets" if n / rec_s >= TARGET_FRAMES_S else "MISSES"
    print(f"target >= {TARGET_FRAMES_S:,} frames/s: {verdict}")


if __name__ == "__main__":
    main()
