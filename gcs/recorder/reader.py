"""Reading recordings back: finished files through the MCAP index, truncated ones (a killed recorder, a
copy taken mid-flight) through a non-seeking stream read of the chunks that made it to disk.

``read_topics(path)`` -> ``{topic: [(log_time_ns, publish_time_ns, obj), ...]}`` with each topic's
messages sorted by log time; ``columns(messages, fields)`` -> numpy columns (pyulog's ``get_dataset``).
"""

from __future__ import annotations

import base64
import json
import logging
from collections.abc import Iterable, Sequence
from os import PathLike
from typing import Any

import numpy as np
from mcap.reader import make_reader
from mcap.records import Channel, Message
from mcap.stream_reader import StreamReader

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
    for field in fields:
        if field == LOG_TIME:
            out[field] = np.array([m[0] for m in messages], dtype=np.int64)
            continue
        if field == PUBLISH_TIME:
            out[field] = np.array([m[1] for m in messages], dtype=np.int64)
            continue
        values = [m[2].get(field) for m in messages]
        if any(v is None or (isinstance(v, list) and None in v) for v in values):
            out[field] = _float_column(values)
        else:
            try:
                out[field] = np.array(values)
            except OverflowError:
                out[field] = np.array(values, dtype=np.uint64)
    return out


def _float_column(values: list[Any]) -> np.ndarray:
    width = next((len(v) for v in values if isinstance(v, list)), None)
    if width is None:
        return np.array([np.nan if v is None else v for v in values], dtype=float)
    nan_row = [np.nan] * width
    return np.array([nan_row if v is None else [np.nan if x is None else x for x in v] for v in values],
                    dtype=float)
