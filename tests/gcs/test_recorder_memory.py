"""The recorder's memory does not grow with the length of the recording, and it can be shared by threads.

The mcap writer keeps one chunk index per chunk until ``finish()``; the recorder spills them to a temporary
file (``gcs.recorder.writer.SpilledList``). Measured with tracemalloc over many chunks (a flush per message
makes a chunk per message), then the file is read back with the ``mcap`` library: its summary still holds
every chunk index and every message.
"""

from __future__ import annotations

import threading
import tracemalloc
from pathlib import Path

from mcap.reader import make_reader

from gcs.recorder import Recorder, read_topics
from gcs.recorder.writer import SpilledList
from tests.gcs.test_recorder import T0_NS, make_frames, vehicle_messages


def _record(rec: Recorder, frames: list, n: int, start: int) -> None:
    for i in range(start, start + n):
        rec.record_rx(frames[i % len(frames)], T0_NS + i * 1_000_000)


def test_memory_stays_flat_over_thousands_of_chunks(tmp_path: Path) -> None:
    frames = make_frames(vehicle_messages())
    path = tmp_path / "long.mcap"
    rec = Recorder(path, flush_interval_ns=0)  # a chunk per record call: the index grows fastest
    assert isinstance(rec._writer._Writer__chunk_indices, SpilledList)
    _record(rec, frames, 500, 0)  # warm-up: channels, schemas, caches
    tracemalloc.start()
    _record(rec, frames, 1000, 500)
    early, _ = tracemalloc.get_traced_memory()
    _record(rec, frames, 8000, 1500)
    late, _ = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    rec.close()
    chunks = len(rec._index) if rec._index is not None else 0
    assert chunks >= 9000
    # 8,000 more chunks: with the indexes in memory this grew by ~1.5 kB per chunk (12 MB); spilled, by
    # what the interpreter's caches hold (measured a few kB)
    assert late - early < 200_000, f"grew {late - early} bytes over 8000 chunks"

    with path.open("rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None and len(summary.chunk_indexes) == chunks
    assert summary.statistics is not None
    n_topics = sum(len(v) for k, v in read_topics(path).items() if k.startswith("/mavlink/") and k != "/mavlink/raw")
    assert n_topics == 9500


def test_records_from_two_threads_and_close_from_a_third(tmp_path: Path) -> None:
    frames = make_frames(vehicle_messages())
    path = tmp_path / "threads.mcap"
    rec = Recorder(path)
    errors: list[BaseException] = []

    def writer(offset: int) -> None:
        try:
            for i in range(3000):
                rec.record_rx(frames[i % len(frames)], T0_NS + offset + i)
                if i % 100 == 0:
                    rec.event("tick", {"i": i, "offset": offset}, T0_NS + offset + i)
        except BaseException as exc:  # noqa: BLE001 - reported below
            errors.append(exc)

    threads = [threading.Thread(target=writer, args=(k * 10_000_000,)) for k in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(60)
    assert not errors
    rec.close()
    topics = read_topics(path)
    assert sum(len(v) for k, v in topics.items() if k.startswith("/mavlink/") and k != "/mavlink/raw") == 6000
    assert len(topics["/mavlink/raw"]) == 6000 and len(topics["/gcs/events"]) == 60


def test_fast_writer_writes_the_same_bytes_as_mcaps_writer() -> None:
    import io
    import random

    from mcap.writer import CompressionType, Writer

    from gcs.recorder.mcap_fast import FastWriter

    rng = random.Random(7)
    files = []
    for cls in (Writer, FastWriter):
        out = io.BytesIO()
        w = cls(out, chunk_size=4096, compression=CompressionType.ZSTD)
        w.start(profile="", library="test")
        sid = w.register_schema(name="s", encoding="jsonschema", data=b"{}")
        chans = [w.register_channel(topic=f"/t{i}", message_encoding="json", schema_id=sid) for i in range(5)]
        rng.seed(7)
        for i in range(5000):
            t = 1_000_000 + i * 1000 - rng.randrange(0, 3000)  # log times slightly out of order
            w.add_message(channel_id=rng.choice(chans), log_time=t, publish_time=t // 2,
                          data=bytes(rng.randrange(256) for _ in range(rng.randrange(0, 300))), sequence=i)
            if i % 777 == 0:
                w.flush()
        w.finish()
        files.append(out.getvalue())
    assert len(files[0]) > 100_000 and files[0] == files[1]
