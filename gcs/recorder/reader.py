"""Reading recordings back: finished files through the MCAP index, truncated ones (a killed recorder, a
copy taken mid-flight) through a non-seeking stream read of the chunks that made it to disk.

``read_topics(path)`` -> ``{topic: [(log_time_ns, publish_time_ns, obj), ...]}`` with each topic's
messages sorted by log time; ``columns(messages, fields)`` -> numpy columns (pyulog's ``get_dataset``).
``read_recording(path)`` -> ``(topics, recovered)`` also says whether the stream fallback was needed;
``read_filtered(path, topics=...)`` decodes only the topics asked for and reports what was recovered.
"""

from __future__ import annotations

import base64
import json
import logging
import os
from collections.abc import Callable, Collection, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from os import PathLike
from typing import IO, Any

import numpy as np
from mcap.reader import make_reader
from mcap.records import Channel, Message
from mcap.stream_reader import StreamReader

MCAP_MAGIC = b"\x89MCAP0\r\n"

log = logging.getLogger(__name__)

TopicMessages = list[tuple[int, int, dict[str, Any]]]

#: Pseudo-fields of :func:`columns` taken from the MCAP record instead of the JSON object.
LOG_TIME = "log_time_ns"
PUBLISH_TIME = "publish_time_ns"


class RecordingReadError(ValueError):
    """The file is not an MCAP recording at all (not even its start is readable)."""


def _read_indexed(path: str | PathLike[str]) -> dict[str, TopicMessages]:
    out: dict[str, TopicMessages] = {}
    with open(path, "rb") as f:
        for _schema, channel, message in make_reader(f).iter_messages(log_time_order=True):
            out.setdefault(channel.topic, []).append(
                (message.log_time, message.publish_time, json.loads(message.data)))
    return out


def _read_stream(path: str | PathLike[str]) -> tuple[dict[str, TopicMessages], bool]:
    """Non-seeking read up to the first damaged record. Returns (topics, complete)."""
    out: dict[str, TopicMessages] = {}
    channels: dict[int, str] = {}
    complete = True
    with open(path, "rb") as f:
        try:
            for record in StreamReader(f, emit_chunks=False).records:
                if isinstance(record, Channel):
                    channels[record.id] = record.topic
                elif isinstance(record, Message):
                    topic = channels.get(record.channel_id)
                    if topic is not None:
                        out.setdefault(topic, []).append(
                            (record.log_time, record.publish_time, json.loads(record.data)))
        except Exception as exc:  # truncated or damaged tail: keep what was read before it
            log.info("recording %s ends early (%s: %s); kept the records before it", path,
                     type(exc).__name__, exc)
            complete = False
            if not out and not channels:
                raise RecordingReadError(f"{path}: no readable MCAP records") from exc
    for msgs in out.values():
        msgs.sort(key=lambda m: m[0])
    return out, complete


def read_topics(path: str | PathLike[str]) -> dict[str, TopicMessages]:
    """All messages of a recording by topic, each list sorted by log time.

    Finished files are read through their summary (``make_reader(...).iter_messages()``); if that fails
    (no footer or summary: the recorder was killed, the file is truncated), the file is read again as a
    stream of records and everything before the damage is returned.
    """
    try:
        return _read_indexed(path)
    except Exception as exc:
        log.info("recording %s has no usable index (%s); reading it as a stream", path, exc)
    return _read_stream(path)[0]


def raw_frames(messages: Iterable[tuple[int, int, dict[str, Any]]]) -> list[tuple[int, str, bytes]]:
    """``/mavlink/raw`` messages -> [(log_time_ns, "rx"|"tx", frame bytes)], for tlog export."""
    return [(t, obj["dir"], base64.b64decode(obj["b64"])) for t, _pub, obj in messages]


def columns(messages: Sequence[tuple[int, int, dict[str, Any]]],
            fields: Iterable[str]) -> dict[str, np.ndarray]:
    """Numpy columns of one topic's messages.

    Args:
        messages: one topic's ``[(log_time_ns, publish_time_ns, obj)]`` from :func:`read_topics`.
        fields: JSON field names, plus the pseudo-fields ``"log_time_ns"`` / ``"publish_time_ns"``.

    Returns:
        ``{field: array}``, each of shape (N,) — or (N, n) for a fixed-length array field. Times and
        integer fields stay int64 (uint64 where they do not fit); a field with any ``null`` (NaN/±inf
        on the wire) or a missing value becomes float64 with NaN there.
    """
    out: dict[str, np.ndarray] = {}
    for name in fields:
        if name == LOG_TIME:
            out[name] = np.array([m[0] for m in messages], dtype=np.int64)
            continue
        if name == PUBLISH_TIME:
            out[name] = np.array([m[1] for m in messages], dtype=np.int64)
            continue
        values = [m[2].get(name) for m in messages]
        if any(v is None or (isinstance(v, list) and None in v) for v in values):
            out[name] = _float_column(values)
        else:
            try:
                out[name] = np.array(values)
            except OverflowError:
                out[name] = np.array(values, dtype=np.uint64)
    return out


def _float_column(values: list[Any]) -> np.ndarray:
    width = next((len(v) for v in values if isinstance(v, list)), None)
    if width is None:
        return np.array([np.nan if v is None else v for v in values], dtype=float)
    nan_row = [np.nan] * width
    return np.array([nan_row if v is None else [np.nan if x is None else x for x in v] for v in values],
                    dtype=float)


# ---------------------------------------------------------------- filtered reads, with recovery status

Wrap = Callable[[IO[bytes], int], IO[bytes]]


@dataclass(frozen=True)
class Recording:
    """What :func:`read_filtered` got out of one file.

    Attributes:
        topics: ``{topic: [(log_time_ns, publish_time_ns, obj)]}`` of the requested topics, each sorted by
            log time (stable).
        recovered: True when the file had no usable index (truncated, killed recorder) and was read as a
            stream of records up to the first damaged one.
        messages: message records in the file (finished) or read before the damage (recovered), of every
            topic, requested or not.
        bytes_read: bytes of the file that were parsed (= ``file_bytes`` for a finished file).
        file_bytes: size of the file.
        order: ``{topic: int64 array}`` aligned with ``topics[topic]``: each message's place in the file
            among the requested topics' messages (0, 1, ...). The recorder writes in receive order, so this is
            the receive order across topics, whatever the log times say (equal or stepped back).
        skipped: ``{topic: messages left out}``: messages of requested topics that could not be decoded (not
            UTF-8 JSON, not a JSON object), and under ``"(unknown channel)"`` messages of a channel never defined
            in the readable part (a skipped damaged record held it).
    """

    topics: dict[str, TopicMessages]
    recovered: bool
    messages: int
    bytes_read: int
    file_bytes: int
    order: dict[str, np.ndarray] = field(default_factory=dict)
    skipped: dict[str, int] = field(default_factory=dict)


def _decode_batch(datas: list[bytes]) -> list[dict[str, Any] | None]:
    """One ``json.loads`` for many JSON objects (each message's data is one object). When the batch does not
    parse (a damaged message), each one is decoded alone and the bad ones (not UTF-8 JSON, not an object)
    become None."""
    if not datas:
        return []
    try:
        out = json.loads(b"[" + b",".join(datas) + b"]")
        if len(out) == len(datas) and all(isinstance(o, dict) for o in out):
            return out
    except (ValueError, RecursionError):
        pass
    return [_decode_one(d) for d in datas]


def _decode_one(data: bytes) -> dict[str, Any] | None:
    try:
        obj = json.loads(data)
    except (ValueError, RecursionError):
        return None
    return obj if isinstance(obj, dict) else None


Raw = dict[str, tuple[list[int], list[int], list[bytes], list[int]]]
#: ``{topic: sink(log_time_ns, data)}``: topics handed over message by message, in file order, never kept
Sinks = Mapping[str, Callable[[int, bytes], None]]


def _assemble(raw: Raw) -> tuple[dict[str, TopicMessages], dict[str, np.ndarray], dict[str, int]]:
    """(topics, order, skipped): decoded messages sorted by log time (stable: equal times keep file order)."""
    out: dict[str, TopicMessages] = {}
    orders: dict[str, np.ndarray] = {}
    skipped: dict[str, int] = {}
    for topic, (logs, pubs, datas, idx) in raw.items():
        objs = _decode_batch(datas)
        rows = [(lt, pt, o, i) for lt, pt, o, i in zip(logs, pubs, objs, idx, strict=True) if o is not None]
        if len(rows) < len(objs):
            skipped[topic] = len(objs) - len(rows)
        if any(rows[i][0] > rows[i + 1][0] for i in range(len(rows) - 1)):
            rows.sort(key=lambda m: m[0])
        if rows:
            out[topic] = [(lt, pt, o) for lt, pt, o, _i in rows]
            orders[topic] = np.fromiter((r[3] for r in rows), dtype=np.int64, count=len(rows))
    return out, orders, skipped


def _wanted(topic: str, topics: Collection[str] | Callable[[str], bool] | None) -> bool:
    if topics is None:
        return True
    if callable(topics):
        return bool(topics(topic))
    return topic in topics


def _json_channel(channel: Channel, topics: Collection[str] | Callable[[str], bool] | None) -> bool:
    """A requested topic in JSON (a recording of another program may use protobuf, ros1msg, cdr, ...)."""
    return channel.message_encoding == "json" and _wanted(channel.topic, topics)


def _append(raw: Raw, topic: str, message: Message, index: int) -> None:
    logs, pubs, datas, idx = raw.setdefault(topic, ([], [], [], []))
    logs.append(message.log_time)
    pubs.append(message.publish_time)
    datas.append(message.data)
    idx.append(index)


def _read_indexed_filtered(f: IO[bytes], topics: Collection[str] | Callable[[str], bool] | None,
                           sinks: Sinks) -> tuple[dict[str, TopicMessages], dict[str, np.ndarray], dict[str, int], int]:
    """(topics, order, skipped, messages in the file) through the summary; file order (chunk offset, then
    record) is kept in ``order``."""
    reader = make_reader(f)
    summary = reader.get_summary()
    if summary is None or not summary.chunk_indexes:
        raise RecordingReadError("no summary or chunk index")
    names = [ch.topic for ch in summary.channels.values() if _json_channel(ch, topics) or ch.topic in sinks]
    raw: Raw = {}
    if names:
        for k, (_schema, channel, message) in enumerate(reader.iter_messages(topics=names, log_time_order=False)):
            sink = sinks.get(channel.topic)
            if sink is not None:
                sink(message.log_time, message.data)
            else:
                _append(raw, channel.topic, message, k)
    stats = summary.statistics
    total = stats.message_count if stats is not None else sum(len(v[0]) for v in raw.values())
    return (*_assemble(raw), int(total))


def _read_stream_filtered(f: IO[bytes], topics: Collection[str] | Callable[[str], bool] | None, name: str,
                          sinks: Sinks,
                          ) -> tuple[dict[str, TopicMessages], dict[str, np.ndarray], dict[str, int], int, bool]:
    """Non-seeking read up to the first damaged record: (topics, order, skipped, messages seen, complete)."""
    raw: Raw = {}
    channels: dict[int, str | None] = {}
    count, kept, orphans, complete = 0, 0, 0, True
    try:
        for record in StreamReader(f, emit_chunks=False).records:
            if isinstance(record, Message):
                count += 1
                if record.channel_id not in channels:  # its Channel record was in a skipped, damaged part
                    orphans += 1
                    continue
                topic = channels[record.channel_id]
                if topic is not None:
                    sink = sinks.get(topic)
                    if sink is not None:
                        sink(record.log_time, record.data)
                    else:
                        _append(raw, topic, record, kept)
                        kept += 1
            elif isinstance(record, Channel):
                channels[record.id] = (record.topic if _json_channel(record, topics) or record.topic in sinks
                                       else None)
    except Exception as exc:  # truncated or damaged tail: keep what was read before it
        log.info("recording %s ends early (%s: %s); kept the records before it", name, type(exc).__name__, exc)
        complete = False
        if not count and not channels:
            raise RecordingReadError(f"{name}: no readable MCAP records") from exc
    topics_, order, skipped = _assemble(raw)
    if orphans:
        skipped["(unknown channel)"] = orphans
    return topics_, order, skipped, count, complete


def read_filtered(path: str | PathLike[str], *, topics: Collection[str] | Callable[[str], bool] | None = None,
                  wrap: Wrap | None = None, sinks: Sinks | None = None,
                  reset: Callable[[], None] | None = None) -> Recording:
    """Messages of the requested topics (all when ``topics`` is None; a collection of names or a predicate
    on the topic name), through the index when the file has one, else as a stream (see :class:`Recording`).

    Only the requested topics are JSON-decoded (one ``json.loads`` per topic), which is what makes a
    filtered read fast. ``wrap(file, size)`` may wrap the opened file, e.g. in a progress bar reader.
    ``sinks`` (``{topic: sink(log_time_ns, data)}``): those topics are handed over undecoded, one message at a
    time in file order, and not returned (a summary of ``/mavlink/raw`` without holding it in memory); should
    the indexed read fail part-way, ``reset()`` is called before the stream read hands them over again.

    Raises:
        RecordingReadError: not an MCAP file (not even its first record is readable).
        OSError: the file cannot be opened.
    """
    size = os.path.getsize(path)
    with open(path, "rb") as f0:
        if f0.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
            raise RecordingReadError(f"{path}: not an MCAP file (no MCAP magic at its start)")
    with open(path, "rb") as f0:
        f = _Position(wrap(f0, size) if wrap is not None else f0, size)
        sinks = sinks or {}
        try:
            got, order, skipped, total = _read_indexed_filtered(f, topics, sinks)
            return Recording(got, False, total, size, size, order, skipped)
        except Exception as exc:
            log.info("recording %s has no usable index (%s); reading it as a stream", path, exc)
        f.seek(0)
        f.good = 0
        if reset is not None:
            reset()
        got, order, skipped, count, complete = _read_stream_filtered(f, topics, str(path), sinks)
        return Recording(got, not complete, count, min(f.good, size) if not complete else size, size, order,
                         skipped)


def read_recording(path: str | PathLike[str]) -> tuple[dict[str, TopicMessages], bool]:
    """All topics of a recording and whether it had to be recovered (truncated file, stream fallback).
    Same messages as :func:`read_topics`."""
    rec = read_filtered(path)
    return rec.topics, rec.recovered


class _Position:
    """A read-only file proxy that remembers how far reads got before the last short one (for recovery), and
    never asks for more than the file holds (a damaged record length must not allocate gigabytes)."""

    def __init__(self, f: IO[bytes], size: int) -> None:
        self._f = f
        self._size = size
        self.good = 0

    def read(self, n: int = -1) -> bytes:
        if n is not None and n >= 0:
            left = max(self._size - self._f.tell(), 0)
            if n > left:
                return self._f.read(left)  # short: the caller sees the file end here
        data = self._f.read(n)
        if n < 0 or len(data) == n:
            self.good = self._f.tell()
        return data

    def readinto(self, b: Any) -> int:
        data = self.read(len(b))
        b[:len(data)] = data
        return len(data)

    def tell(self) -> int:
        return self._f.tell()

    def seekable(self) -> bool:
        return True

    def readable(self) -> bool:
        return True

    def seek(self, offset: int, whence: int = 0) -> int:
        return self._f.seek(offset, whence)
