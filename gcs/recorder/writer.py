"""MCAP recorder: every MAVLink frame of a session, in the layout docs/architecture.md ("Ground station")
fixes.

Topics (all ``message_encoding`` ``json``, all schemas ``jsonschema``):

========================  ==========================  ==================================================
topic                     schema                      content
========================  ==========================  ==================================================
``/mavlink/<NAME>``       ``mavlink.<NAME>``          received messages: fields + ``_sysid/_compid/_seq``
``/gcs/tx/<NAME>``        ``mavlink.<NAME>``          messages this ground station sent, the same way
``/mavlink/raw``          ``mavlink.RawFrame``        every frame of both directions, byte for byte
``/gcs/location``         ``foxglove.LocationFix``    from GLOBAL_POSITION_INT
``/gcs/tf``               ``foxglove.FrameTransform`` world (ENU) -> base_link (FLU)
``/gcs/pose``             ``foxglove.PoseInFrame``    base_link in world
``/gcs/log``              ``foxglove.Log``            every STATUSTEXT (chunks joined), for the Log panel
``/gcs/events``           ``gcs.Event``               ``{"kind": str, "data": {...}}``
``/gcs/hover_score``      ``gcs.HoverScore``          the hover score's dict
========================  ==========================  ==================================================

Raw frame encoding (``/mavlink/raw``): one JSON object per frame,
``{"dir": "rx"|"tx", "b64": <standard base64 of the frame bytes>, "len": <bytes>, "msg_id": int,
"_sysid": int, "_compid": int, "_seq": int, "signed": bool}``, plus for a signed MAVLink 2 frame its signature
``"link_id": int, "sig_timestamp": int`` (10 µs units since 2015-01-01 UTC) and ``"signature": <12 hex digits>``
(the 6 signature bytes), and for a received frame that the client checked with its key the live ``"verdict"``
(``link.signing`` reasons: ``ok``, ``unsigned_allowed``, or the reason it was refused: ``unsigned``,
``bad_signature``, ``replay``, ``stale_stream``, ``future``). Frames the policy refused are only here (never on
``/mavlink/<NAME>``): the log stays lossless. No key is ever written. ``base64.b64decode(obj["b64"])`` gives the
frame exactly as it crossed the link (MAVLink 1 or 2, signature included). A tlog exporter writes, per message in
log-time order, the 8-byte big-endian ``log_time_ns // 1000`` (Unix µs) followed by those bytes.

Clocks: ``log_time`` = the receive (or send) time, Unix epoch ns from the ground station's wall clock,
always passed in by the caller; ``publish_time`` = the vehicle's own timestamp (``time_usec`` or
``time_boot_ms``, in ns) when the message has one, else the log time. Foxglove and event messages use
the log time for both.

Durability: chunks of at most ``chunk_size`` bytes (64 KiB), and every ``flush_interval_ns`` of log time
(0.5 s) the open chunk is closed and the file flushed (on a record call, or :meth:`Recorder.maybe_flush`
from a timer), so a killed recorder loses at most about that much.
A path is opened and written in place from the first message; the summary is written by :meth:`close`.

Memory stays flat however long the recording: the mcap writer keeps one chunk index (with an offset per
channel) for every chunk until ``finish()`` writes the summary, about 13 bytes per message at our chunk rate —
an all-day recording would run out of memory. Here the writer's list of chunk indexes is replaced by
:class:`SpilledList`, which pickles each index to an anonymous temporary file as it is made and reads them
back once, in :meth:`close`; the file's summary is unchanged.

Threads: every public method takes the recorder's lock, so a client's link thread can record while a user
interface on another thread writes events and scores, starts or stops the recording.
"""

from __future__ import annotations

import base64
import functools
import logging
import os
import pickle
import tempfile
import threading
from collections.abc import Callable, Iterator
from types import TracebackType
from typing import IO, Any

from mcap.writer import CompressionType, Writer

from gcs.recorder import foxglove as fg
from gcs.recorder.mcap_fast import FastWriter
from gcs.recorder.schemas import (
    EVENT_SCHEMA,
    HOVER_SCORE_SCHEMA,
    RAW_FRAME_SCHEMA,
    UNKNOWN_ID_SCHEMA,
    dumps,
    message_schema_bytes,
    message_to_dict,
    schema_name,
    vehicle_time_ns,
)
from link.codec import Frame
from link.dialect import MAVLinkMessage
from link.signing import REASONS

log = logging.getLogger(__name__)

RAW_TOPIC = "/mavlink/raw"
#: the headers of received frames of message ids the dialect does not know (a PX4's own messages)
UNKNOWN_ID_TOPIC = "/mavlink/UNKNOWN_ID"
EVENTS_TOPIC = "/gcs/events"
HOVER_SCORE_TOPIC = "/gcs/hover_score"
LOCATION_TOPIC = "/gcs/location"
TF_TOPIC = "/gcs/tf"
POSE_TOPIC = "/gcs/pose"
LOG_TOPIC = "/gcs/log"
RX_PREFIX = "/mavlink/"
TX_PREFIX = "/gcs/tx/"

DEFAULT_CHUNK_SIZE = 64 * 1024
DEFAULT_FLUSH_INTERVAL_NS = 500_000_000
PROFILE = ""  # no MCAP well-known profile covers this layout

_RAW_SCHEMA_BYTES = dumps(RAW_FRAME_SCHEMA)
_UNKNOWN_SCHEMA_BYTES = dumps(UNKNOWN_ID_SCHEMA)
_EVENT_SCHEMA_BYTES = dumps(EVENT_SCHEMA)
_HOVER_SCHEMA_BYTES = dumps(HOVER_SCORE_SCHEMA)


class RecorderError(RuntimeError):
    """Base of the recorder's errors."""


class RecorderClosedError(RecorderError):
    """A record call after :meth:`Recorder.close`."""


def frame_header(raw: bytes) -> tuple[int, int, int, int]:
    """(sysid, compid, seq, msg_id) from a MAVLink 1 (0xFE) or 2 (0xFD) frame's header."""
    if len(raw) >= 10 and raw[0] == 0xFD:
        return raw[5], raw[6], raw[4], raw[7] | raw[8] << 8 | raw[9] << 16
    if len(raw) >= 6 and raw[0] == 0xFE:
        return raw[3], raw[4], raw[2], raw[5]
    raise RecorderError(f"not a MAVLink frame: {raw[:10]!r}")


_SIGNATURE_LEN = 13  # link_id 1 + timestamp 6 + signature 6 (link.signing.SIGNATURE_LEN)
_VERDICTS = frozenset(REASONS)


def _signature_json(raw: bytes) -> str:
    """The raw record's signing fields: ``"signed":false``, or ``"signed":true`` and, when the frame is whole, its
    ``link_id``, ``sig_timestamp`` and ``signature`` (hex)."""
    if len(raw) < 3 or raw[0] != 0xFD or not raw[2] & 0x01:
        return '"signed":false'
    if len(raw) != raw[1] + 12 + _SIGNATURE_LEN:
        return '"signed":true'
    sig = raw[-_SIGNATURE_LEN:]
    return (f'"signed":true,"link_id":{sig[0]},"sig_timestamp":{int.from_bytes(sig[1:7], "little")},'
            f'"signature":"{sig[7:].hex()}"')


def _verdict(verdict: str) -> str:
    if verdict not in _VERDICTS:
        raise RecorderError(f"not a signing verdict: {verdict!r}")
    return verdict


class SpilledList:
    """An append-only list kept in an anonymous temporary file (pickled items), iterated once at the end.

    Stands in for the mcap writer's in-memory list of chunk indexes (``append`` and iteration are all it
    uses), so that memory does not grow with the length of the recording.
    """

    def __init__(self) -> None:
        self._file = tempfile.TemporaryFile(prefix="gcs-recorder-index-")  # noqa: SIM115 - closed in close()
        self._count = 0

    def append(self, item: object) -> None:
        pickle.dump(item, self._file, protocol=pickle.HIGHEST_PROTOCOL)
        self._count += 1

    def __len__(self) -> int:
        return self._count

    def __iter__(self) -> Iterator[object]:
        self._file.flush()
        self._file.seek(0)
        for _ in range(self._count):
            yield pickle.load(self._file)
        self._file.seek(0, os.SEEK_END)

    def close(self) -> None:
        self._file.close()


def _locked(method: Callable[..., None]) -> Callable[..., None]:
    """Run a record method under the recorder's lock, its messages in one chunk, then flush if one is due."""
    @functools.wraps(method)
    def wrapper(self: Recorder, *args: Any, **kwargs: Any) -> None:
        with self._lock:
            self._written_ns = None
            self._writer.hold = True
            try:
                method(self, *args, **kwargs)
            finally:
                if not self._closed:
                    self._writer.release()
                    if self._written_ns is not None:
                        self.maybe_flush(self._written_ns)
    return wrapper


def _spill_chunk_indexes(writer: Writer) -> SpilledList | None:
    """Swap the writer's chunk-index list for a SpilledList; None (and a warning) if this mcap lacks it."""
    attr = "_Writer__chunk_indices"
    current = getattr(writer, attr, None)
    if not isinstance(current, list):
        log.warning("mcap %s keeps its chunk indexes differently: recorder memory grows with the recording",
                    getattr(__import__("mcap"), "__version__", "?"))
        return None
    spilled = SpilledList()
    for item in current:
        spilled.append(item)
    setattr(writer, attr, spilled)
    return spilled


class Recorder:
    """Writes one MCAP file. Use as a context manager; every record call takes an explicit ``log_time_ns``.

    Args:
        path_or_stream: file path (created or truncated, written in place) or a writable binary stream
            (not closed by the recorder).
        chunk_size: MCAP chunk size in bytes.
        flush_interval_ns: log time between forced chunk ends + flushes.
        foxglove: also publish the Foxglove LocationFix / FrameTransform / PoseInFrame / Log topics.
    """

    def __init__(self, path_or_stream: str | os.PathLike[str] | IO[bytes], *,
                 chunk_size: int = DEFAULT_CHUNK_SIZE, flush_interval_ns: int = DEFAULT_FLUSH_INTERVAL_NS,
                 foxglove: bool = True) -> None:
        if isinstance(path_or_stream, str | os.PathLike):
            self._stream: IO[bytes] = open(path_or_stream, "wb")  # noqa: SIM115 - closed in close()
            self._owns_stream = True
        else:
            self._stream = path_or_stream
            self._owns_stream = False
        self._writer = FastWriter(self._stream, chunk_size=chunk_size, compression=CompressionType.ZSTD)
        self._writer.start(profile=PROFILE, library="astrl-flight gcs.recorder")
        self._index = _spill_chunk_indexes(self._writer)
        self._stream.flush()
        self._lock = threading.RLock()
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._flush_interval_ns = flush_interval_ns
        self._last_flush_ns: int | None = None
        self._foxglove = foxglove
        self._poses = fg.PoseTracker()
        self._logs = fg.LogTracker()
        self._closed = False
        self._written_ns: int | None = None  # log time of the latest message of the record call in progress
        self.messages_written = 0

    # -- context manager -------------------------------------------------------------------------
    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()

    def close(self) -> None:
        """Write the summary and footer; close the file if the recorder opened it. Idempotent."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            try:
                self._writer.finish()
                self._stream.flush()
            finally:
                if self._index is not None:
                    self._index.close()
                if self._owns_stream:
                    self._stream.close()

    @property
    def closed(self) -> bool:
        return self._closed

    def flush(self) -> None:
        """End the open chunk and flush the stream now."""
        with self._lock:
            if not self._closed:
                self._writer.flush()

    def maybe_flush(self, log_time_ns: int) -> None:
        """Flush if ``flush_interval_ns`` of log time has passed since the last flush. Record calls do this
        themselves; call it from a periodic timer too, so a link gone quiet does not leave a chunk open."""
        with self._lock:
            last = self._last_flush_ns
            if self._closed:
                return
            if last is None or log_time_ns - last >= self._flush_interval_ns or log_time_ns < last:
                self._writer.flush()
                self._last_flush_ns = log_time_ns

    # -- records ---------------------------------------------------------------------------------
    @_locked
    def record_rx(self, frame: Frame, log_time_ns: int, publish_time_ns: int | None = None, *,
                  verdict: str | None = None) -> None:
        """A received frame: ``/mavlink/<NAME>``, ``/mavlink/raw`` (dir rx, with the signing ``verdict`` when the
        client checked it) and the Foxglove topics."""
        msg = frame.msg
        if publish_time_ns is None:
            vt = vehicle_time_ns(msg)
            publish_time_ns = log_time_ns if vt is None else vt
        obj = message_to_dict(msg, frame.src_system, frame.src_component, frame.seq)
        self._write(self._mavlink_channel(RX_PREFIX, msg), log_time_ns, publish_time_ns, dumps(obj))
        self._write_raw("rx", frame.raw, (frame.src_system, frame.src_component, frame.seq, frame.msg_id),
                        log_time_ns, verdict)
        if self._foxglove:
            self._write_foxglove(frame.src_system, frame.src_component, msg, log_time_ns)

    @_locked
    def record_tx(self, msg: MAVLinkMessage, raw: bytes, log_time_ns: int,
                  publish_time_ns: int | None = None) -> None:
        """A frame this ground station sent (``raw`` = its bytes): ``/gcs/tx/<NAME>`` and ``/mavlink/raw``."""
        header = frame_header(raw)
        if publish_time_ns is None:
            vt = vehicle_time_ns(msg)
            publish_time_ns = log_time_ns if vt is None else vt
        obj = message_to_dict(msg, header[0], header[1], header[2])
        self._write(self._mavlink_channel(TX_PREFIX, msg), log_time_ns, publish_time_ns, dumps(obj))
        self._write_raw("tx", raw, header, log_time_ns)

    @_locked
    def record_raw(self, direction: str, raw: bytes, log_time_ns: int, *, verdict: str | None = None,
                   refused: bool = False) -> None:
        """A frame with no decoded message (a message id the dialect does not know, e.g. a PX4's own messages
        or a converted tlog's): ``/mavlink/raw``, and for ``"rx"`` its header in ``/mavlink/UNKNOWN_ID`` (so
        that the sender's sequence numbers it used are not counted as lost). ``direction``: ``"rx"``/``"tx"``.
        ``refused``: a received frame the signing policy refused (``verdict`` says why): ``/mavlink/raw`` only."""
        if direction not in ("rx", "tx"):
            raise RecorderError(f"direction must be 'rx' or 'tx', got {direction!r}")
        header = frame_header(raw)
        self._write_raw(direction, raw, header, log_time_ns, verdict)
        if direction == "rx" and not refused:
            ch = self._channels.get(UNKNOWN_ID_TOPIC)
            if ch is None:
                ch = self._channel(UNKNOWN_ID_TOPIC, "mavlink.UnknownId", _UNKNOWN_SCHEMA_BYTES)
            data = (f'{{"msg_id":{header[3]},"_sysid":{header[0]},"_compid":{header[1]},'
                    f'"_seq":{header[2]}}}').encode()
            self._write(ch, log_time_ns, log_time_ns, data)

    @_locked
    def event(self, kind: str, data: dict[str, Any], log_time_ns: int) -> None:
        """A ground-station event on ``/gcs/events``: ``{"kind": kind, "data": data}``."""
        ch = self._channel(EVENTS_TOPIC, "gcs.Event", _EVENT_SCHEMA_BYTES)
        self._write(ch, log_time_ns, log_time_ns, dumps({"kind": str(kind), "data": dict(data)}))

    @_locked
    def hover_score(self, score: dict[str, Any], log_time_ns: int) -> None:
        """A hover score dict (``HoverScore.to_dict()``) on ``/gcs/hover_score``."""
        ch = self._channel(HOVER_SCORE_TOPIC, "gcs.HoverScore", _HOVER_SCHEMA_BYTES)
        self._write(ch, log_time_ns, log_time_ns, dumps(dict(score)))

    # -- internals -------------------------------------------------------------------------------
    def _schema(self, name: str, data: bytes) -> int:
        sid = self._schemas.get(name)
        if sid is None:
            sid = self._writer.register_schema(name=name, encoding="jsonschema", data=data)
            self._schemas[name] = sid
        return sid

    def _channel(self, topic: str, schema: str, schema_data: bytes) -> int:
        cid = self._channels.get(topic)
        if cid is None:
            cid = self._writer.register_channel(topic=topic, message_encoding="json",
                                                schema_id=self._schema(schema, schema_data))
            self._channels[topic] = cid
        return cid

    def _mavlink_channel(self, prefix: str, msg: MAVLinkMessage) -> int:
        name = msg.msgname
        cid = self._channels.get(prefix + name)
        if cid is None:
            cid = self._channel(prefix + name, schema_name(name), message_schema_bytes(type(msg)))
        return cid

    def _write_raw(self, direction: str, raw: bytes, header: tuple[int, int, int, int],
                   log_time_ns: int, verdict: str | None = None) -> None:
        ch = self._channels.get(RAW_TOPIC)
        if ch is None:
            ch = self._channel(RAW_TOPIC, "mavlink.RawFrame", _RAW_SCHEMA_BYTES)
        b64 = base64.b64encode(raw).decode("ascii")
        data = (f'{{"dir":"{direction}","b64":"{b64}","len":{len(raw)},"msg_id":{header[3]},'
                f'"_sysid":{header[0]},"_compid":{header[1]},"_seq":{header[2]},{_signature_json(raw)}'
                + ("" if verdict is None else f',"verdict":"{_verdict(verdict)}"') + "}").encode()
        self._write(ch, log_time_ns, log_time_ns, data)

    def _write_foxglove(self, sysid: int, compid: int, msg: MAVLinkMessage, log_time_ns: int) -> None:
        name = msg.msgname
        if name == "STATUSTEXT":
            entry = self._logs.update(sysid, compid, msg, log_time_ns)
            if entry is not None:
                self._write(self._channel(LOG_TOPIC, fg.LOG, fg.schema_bytes(fg.LOG)), log_time_ns, log_time_ns,
                            dumps(entry))
            return
        if name == "GLOBAL_POSITION_INT":
            fix = fg.location_fix(msg, log_time_ns)
            if fix is not None:
                ch = self._channel(LOCATION_TOPIC, fg.LOCATION_FIX, fg.schema_bytes(fg.LOCATION_FIX))
                self._write(ch, log_time_ns, log_time_ns, dumps(fix))
            return
        pose = self._poses.update(sysid, msg)
        if pose is None:
            return
        ch = self._channel(TF_TOPIC, fg.FRAME_TRANSFORM, fg.schema_bytes(fg.FRAME_TRANSFORM))
        self._write(ch, log_time_ns, log_time_ns, dumps(fg.frame_transform(pose, log_time_ns)))
        ch = self._channel(POSE_TOPIC, fg.POSE_IN_FRAME, fg.schema_bytes(fg.POSE_IN_FRAME))
        self._write(ch, log_time_ns, log_time_ns, dumps(fg.pose_in_frame(pose, log_time_ns)))

    def _write(self, channel_id: int, log_time_ns: int, publish_time_ns: int, data: bytes) -> None:
        if self._closed:
            raise RecorderClosedError("recorder is closed")
        self._writer.add_message(channel_id=channel_id, log_time=log_time_ns, data=data,
                                 publish_time=publish_time_ns)
        self.messages_written += 1
        self._written_ns = log_time_ns  # the flush check follows the whole record call (_locked)
