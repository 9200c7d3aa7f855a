"""The two conversions: tlog -> MCAP (our full layout, through :class:`gcs.recorder.Recorder`) and
MCAP -> tlog (every ``/mavlink/raw`` frame of both directions, in log-time order).

Direction of a tlog frame: a tlog does not record it, so a frame whose source system id is the ground
station's (``gcs_sysid``, 255 for MAVProxy, QGroundControl, Mission Planner and our ``gcs``) is taken as
sent by the ground station (``/gcs/tx/<NAME>``), every other frame as received (``/mavlink/<NAME>`` and the
Foxglove topics). Clocks: MCAP ``log_time`` = the tlog timestamp × 1000 (µs -> ns); the tlog timestamp =
``log_time // 1000``. MCAP -> tlog -> MCAP therefore keeps every frame byte for byte and every log time to
the µs; a received frame from sysid ``gcs_sysid`` (another ground station) comes back as sent.
"""

from __future__ import annotations

import contextlib
import logging
import os
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

from gcs.convert import DEFAULT_GCS_SYSID
from gcs.convert.errors import ConvertError, NoRawFramesError, NotATlogError
from gcs.convert.mcap_raw import RawFrame, Skipped, check_magic, indexed_raw_count, iter_indexed, read_stream
from gcs.convert.tlog import TlogRecord, TlogStats, iter_tlog, tlog_record
from gcs.recorder.writer import RAW_TOPIC, Recorder, frame_header
from link.codec import Frame

log = logging.getLogger(__name__)

#: Offline conversion has no killed-recorder risk: chunks end on size, not every 0.5 s of log time.
_FLUSH_INTERVAL_NS = 60_000_000_000


@dataclass(frozen=True)
class TlogToMcap:
    """Result of :func:`tlog_to_mcap`.

    Attributes:
        rx, tx: frames written as received / as sent by the ground station.
        unknown: of those, frames whose message id the dialect does not know (``/mavlink/raw`` only).
        first_us, last_us: smallest and largest tlog timestamp, Unix µs.
        stats: the tlog reader's counts (bytes total and skipped).
    """

    rx: int
    tx: int
    unknown: int
    first_us: int
    last_us: int
    stats: TlogStats

    @property
    def frames(self) -> int:
        return self.rx + self.tx


@dataclass(frozen=True)
class McapToTlog:
    """Result of :func:`mcap_to_tlog`.

    Attributes:
        rx, tx: frames written per direction.
        first_ns, last_ns: log time of the first and last frame, Unix ns.
        bytes_written: size of the tlog, bytes.
        complete: False if the MCAP was truncated or damaged (its readable part was converted).
        bytes_total, bytes_read: the MCAP's size and how far its stream read got (equal when complete).
        problem: what stopped the read of a damaged file ("" when complete).
        skipped: ``/mavlink/raw`` messages that were not raw frames (left out); ``skipped_why``: the first's.
    """

    rx: int
    tx: int
    first_ns: int
    last_ns: int
    bytes_written: int
    complete: bool
    bytes_total: int
    bytes_read: int
    problem: str = ""
    skipped: int = 0
    skipped_why: str = ""

    @property
    def frames(self) -> int:
        return self.rx + self.tx


class _TlogSink:
    """Writes raw frames as tlog records and counts them."""

    def __init__(self, out: BinaryIO) -> None:
        self.out = out
        self.rx = self.tx = self.size = 0
        self.first_ns = self.last_ns = 0

    def add(self, frame: RawFrame) -> None:
        t_ns, direction, raw = frame
        rec = tlog_record(t_ns // 1000, raw)
        self.out.write(rec)
        self.size += len(rec)
        if not self.rx + self.tx:
            self.first_ns = t_ns
        self.last_ns = t_ns
        if direction == "tx":
            self.tx += 1
        else:
            self.rx += 1

    def result(self, *, complete: bool, bytes_total: int, bytes_read: int, skipped: Skipped,
               problem: str = "") -> McapToTlog:
        return McapToTlog(rx=self.rx, tx=self.tx, first_ns=self.first_ns, last_ns=self.last_ns,
                          bytes_written=self.size, complete=complete, bytes_total=bytes_total,
                          bytes_read=bytes_read, problem=problem, skipped=skipped.count,
                          skipped_why=skipped.first)


def _open_out(path: Path, overwrite: bool) -> BinaryIO:
    """Open the output for writing; without ``overwrite`` an existing file raises FileExistsError."""
    return open(path, "wb" if overwrite else "xb")  # noqa: SIM115 - closed by the caller's with


@contextlib.contextmanager
def _output(path: Path, overwrite: bool) -> Iterator[BinaryIO]:
    """The output stream; the file is removed again if the conversion fails half way."""
    f = _open_out(path, overwrite)
    try:
        with f:
            yield f
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(path)
        raise


def _record(rec: Recorder, r: TlogRecord, gcs_sysid: int) -> bool:
    """Write one tlog record; returns True if it was taken as sent by the ground station."""
    sysid, compid, seq, msg_id = frame_header(r.raw)
    tx = sysid == gcs_sysid
    t_ns = r.time_us * 1000
    if r.msg is None:
        rec.record_raw("tx" if tx else "rx", r.raw, t_ns)
    elif tx:
        rec.record_tx(r.msg, r.raw, t_ns)
    else:
        rec.record_rx(Frame(msg=r.msg, src_system=sysid, src_component=compid, seq=seq, msg_id=msg_id,
                            raw=r.raw), t_ns)
    return tx


def tlog_to_mcap(src: Path, dst: Path, *, gcs_sysid: int = DEFAULT_GCS_SYSID,
                 overwrite: bool = False) -> TlogToMcap:
    """Convert a tlog file to an MCAP recording in our layout.

    Raises:
        NotATlogError: no valid tlog record anywhere in ``src`` (nothing is written).
        OSError: ``src`` unreadable, ``dst`` exists (without ``overwrite``) or unwritable.
    """
    data = src.read_bytes()
    stats = TlogStats()
    records = iter_tlog(data, stats)
    first = next(records, None)
    if first is None:
        what = "empty file" if not data else f"no MAVLink frame in its {len(data)} bytes"
        raise NotATlogError(f"not a tlog ({what})")
    rx = tx = unknown = 0
    lo = hi = first.time_us
    with _output(dst, overwrite) as f, Recorder(f, flush_interval_ns=_FLUSH_INTERVAL_NS) as rec:
        for r in _chain(first, records):
            if _record(rec, r, gcs_sysid):
                tx += 1
            else:
                rx += 1
            unknown += r.msg is None
            lo, hi = min(lo, r.time_us), max(hi, r.time_us)
    return TlogToMcap(rx=rx, tx=tx, unknown=unknown, first_us=lo, last_us=hi, stats=stats)


def _chain(first: TlogRecord, rest: Iterator[TlogRecord]) -> Iterator[TlogRecord]:
    yield first
    yield from rest


def mcap_to_tlog(src: Path, dst: Path, *, overwrite: bool = False) -> McapToTlog:
    """Write every ``/mavlink/raw`` frame of an MCAP recording, in log-time order, as a tlog.

    A finished file streams through its index (constant memory); a truncated or damaged one, or one
    whose index fails half way, is read as a stream up to the damage and its readable part converted.

    Raises:
        NotAnMcapError, NoRawFramesError, BadRawFrameError: see :mod:`gcs.convert.mcap_raw`.
        OSError: ``src`` unreadable, ``dst`` exists (without ``overwrite``) or unwritable.
    """
    check_magic(src)
    size = src.stat().st_size
    skipped = Skipped()
    stream = None if indexed_raw_count(src) else read_stream(src, skipped)
    if stream is not None and not stream.frames:
        raise NoRawFramesError(f"no readable {RAW_TOPIC} frame ({skipped.count} not raw frames: {skipped.first})")
    with _output(dst, overwrite) as out:
        if stream is None:
            sink = _TlogSink(out)
            try:
                for frame in iter_indexed(src, skipped):
                    sink.add(frame)
                if not sink.rx + sink.tx:
                    raise NoRawFramesError(f"no readable {RAW_TOPIC} frame ({skipped.count} not raw frames: "
                                           f"{skipped.first})")
                return sink.result(complete=True, bytes_total=size, bytes_read=size, skipped=skipped)
            except ConvertError:
                raise
            except Exception as exc:  # noqa: BLE001 - a damaged chunk behind a good summary
                log.info("%s: indexed read failed (%s); reading it as a stream", src, exc)
                out.seek(0)
                out.truncate()
                skipped = Skipped()
                stream = read_stream(src, skipped)
        sink = _TlogSink(out)
        for frame in stream.frames:
            sink.add(frame)
        return sink.result(complete=stream.complete, bytes_total=stream.bytes_total,
                           bytes_read=stream.bytes_read, problem=stream.problem, skipped=skipped)
