"""The ``/mavlink/raw`` frames of an MCAP recording (layout: ``gcs.recorder.writer``), finished or truncated.

A finished file (:func:`indexed_raw_count` > 0) is read through its index, only the raw channel, in
log-time order, one frame at a time (:func:`iter_indexed`: constant memory). A file without a usable
summary (a killed recorder, a copy taken mid-flight, a cut download) is read by :func:`read_stream` as a
stream of records up to the first damaged one, and what was read is sorted by log time (stable, so frames
logged at the same time keep their file order). A raw message that is not a raw frame (not JSON, no ``dir`` /
``b64``, bad base64) is skipped and counted in a :class:`Skipped`, never the end of the conversion.
"""

from __future__ import annotations

import base64
import json
import logging
import os
from collections.abc import Iterator
from dataclasses import dataclass

from mcap.reader import make_reader
from mcap.records import Channel, Message
from mcap.stream_reader import StreamReader

from gcs.convert.errors import BadRawFrameError, ConvertError, NoRawFramesError, NotAnMcapError
from gcs.recorder.writer import RAW_TOPIC

log = logging.getLogger(__name__)

MCAP_MAGIC = b"\x89MCAP0\r\n"

#: One raw frame: (log_time_ns, "rx" | "tx", frame bytes).
RawFrame = tuple[int, str, bytes]


@dataclass(frozen=True)
class StreamRead:
    """Raw frames of an MCAP file read as a stream, and how far the read got.

    Attributes:
        frames: ``[(log_time_ns, direction, bytes)]`` sorted by log time.
        complete: False if the file ended early or is damaged (only the part before was read).
        bytes_total: the file's size, bytes.
        bytes_read: how far the read got before the damage (= ``bytes_total`` when complete).
        problem: what stopped the read ("" when complete).
    """

    frames: list[RawFrame]
    complete: bool
    bytes_total: int
    bytes_read: int
    problem: str = ""


@dataclass
class Skipped:
    """Raw messages skipped because they are not raw frames; ``first``: why the first one was."""

    count: int = 0
    first: str = ""


def _decode(data: bytes) -> tuple[str, bytes]:
    """(direction, frame bytes) of one raw-frame JSON message. Raises BadRawFrameError."""
    try:
        obj = json.loads(data)
        direction, raw = obj["dir"], base64.b64decode(obj["b64"], validate=True)
    except (ValueError, KeyError, TypeError, IndexError, RecursionError) as exc:  # binascii.Error: ValueError
        raise BadRawFrameError(f"a {RAW_TOPIC} message is not a raw frame ({type(exc).__name__}: {exc})"
                               ) from exc
    if direction not in ("rx", "tx") or not raw:
        raise BadRawFrameError(f"a {RAW_TOPIC} message has dir {direction!r} and {len(raw)} bytes")
    return direction, raw


def _frame(log_time: int, data: bytes, skipped: Skipped) -> RawFrame | None:
    try:
        return (log_time, *_decode(data))
    except BadRawFrameError as exc:
        skipped.count += 1
        skipped.first = skipped.first or str(exc)
        return None


def check_magic(path: str | os.PathLike[str]) -> None:
    """Raise NotAnMcapError unless the file starts with the MCAP magic."""
    with open(path, "rb") as f:
        if f.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
            raise NotAnMcapError("not an MCAP file (no MCAP magic at its start)")


def indexed_raw_count(path: str | os.PathLike[str]) -> int | None:
    """Number of ``/mavlink/raw`` messages by the file's summary, or None without a usable summary.

    Raises:
        NoRawFramesError: the summary is there and counts no raw frame.
    """
    try:
        with open(path, "rb") as f:
            summary = make_reader(f).get_summary()
    except Exception as exc:  # noqa: BLE001 - no footer or summary (truncated): read as a stream
        log.info("%s has no usable summary (%s); reading it as a stream", path, exc)
        return None
    if summary is None or summary.statistics is None:
        return None
    ids = [cid for cid, ch in summary.channels.items() if ch.topic == RAW_TOPIC]
    count = sum(summary.statistics.channel_message_counts.get(cid, 0) for cid in ids)
    if not count:
        raise NoRawFramesError(f"no {RAW_TOPIC} frames (nothing to write to a tlog)")
    return count


def iter_indexed(path: str | os.PathLike[str], skipped: Skipped | None = None) -> Iterator[RawFrame]:
    """The raw frames of a finished file through its index, in log-time order (bad ones counted)."""
    skipped = Skipped() if skipped is None else skipped
    with open(path, "rb") as f:
        for _s, _c, m in make_reader(f).iter_messages(topics=[RAW_TOPIC], log_time_order=True):
            fr = _frame(m.log_time, m.data, skipped)
            if fr is not None:
                yield fr


def read_stream(path: str | os.PathLike[str], skipped: Skipped | None = None) -> StreamRead:
    """The raw frames of any MCAP file read as a stream up to its first damaged record, by log time.

    Raises:
        NotAnMcapError: no readable MCAP record at all.
        NoRawFramesError: no raw frame in the readable part.
    """
    skipped = Skipped() if skipped is None else skipped
    size = os.path.getsize(path)
    frames: list[RawFrame] = []
    raw_ids: set[int] = set()
    records = 0
    problem = ""
    with open(path, "rb") as f:
        try:
            for record in StreamReader(f, emit_chunks=False, validate_crcs=True).records:
                records += 1
                if isinstance(record, Channel) and record.topic == RAW_TOPIC:
                    raw_ids.add(record.id)
                elif isinstance(record, Message) and record.channel_id in raw_ids:
                    fr = _frame(record.log_time, record.data, skipped)
                    if fr is not None:
                        frames.append(fr)
        except ConvertError:
            raise
        except Exception as exc:  # noqa: BLE001 - a truncated/damaged tail: keep what came before it
            problem = f"{type(exc).__name__}: {exc}".strip().rstrip(":")
        read = size if not problem else min(f.tell(), size)
    if not records:
        raise NotAnMcapError(f"no readable MCAP records{f' ({problem})' if problem else ''}")
    if not frames:
        where = " in its readable part" if problem else ""
        raise NoRawFramesError(f"no {RAW_TOPIC} frames{where} (nothing to write to a tlog)")
    frames.sort(key=lambda fr: fr[0])
    return StreamRead(frames, not problem, size, read, problem)
