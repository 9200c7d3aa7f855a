"""A corpus of bad recordings for ``gcs analyse`` / ``gcs convert`` (tests/gcs/test_bad_files.py).

Every case is built from one good synthetic flight (``analyse_logs.write_flight``) or written with the ``mcap``
library as another program would. ``expect`` says what the command must do with it:

* ``"error"``: exit 2 and exactly one ``gcs analyse: error: ...`` line on stderr;
* ``"recovered"``: exit 0 and a stdout line containing ``recovered`` (what was skipped);
* ``"ok"``: exit 0 (nothing was lost: the data is all there, e.g. only the footer is damaged).
"""

from __future__ import annotations

import json
import random
import struct
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from mcap.reader import make_reader
from mcap.records import Chunk
from mcap.stream_reader import breakup_chunk
from mcap.writer import Writer

from tests.gcs.analyse_logs import SynthFlight, constant, write_flight

MAGIC = b"\x89MCAP0\r\n"
OP_CHUNK = 0x06
LPOS = "/mavlink/LOCAL_POSITION_NED"


@dataclass(frozen=True)
class Case:
    name: str
    build: Callable[[Path, Path], Path]  # (good file, directory) -> the bad file
    expect: str  # "error" | "recovered" | "ok"


def copy_messages(src: Path, w: Writer) -> int:
    """Every message of the MCAP file ``src`` into the started writer ``w`` (schemas and channels on first use);
    the log time of the first, ns."""
    with open(src, "rb") as f:
        msgs = list(make_reader(f).iter_messages(log_time_order=False))
    schemas: dict[int, int] = {}
    channels: dict[int, int] = {}
    for schema, channel, message in msgs:
        if schema.id not in schemas:
            schemas[schema.id] = w.register_schema(schema.name, schema.encoding, schema.data)
        if channel.id not in channels:
            channels[channel.id] = w.register_channel(channel.topic, "json", schemas[schema.id])
        w.add_message(channels[channel.id], message.log_time, message.data, message.publish_time)
    return msgs[0][2].log_time


def good_flight(path: Path) -> Path:
    return write_flight(path, SynthFlight(pos=constant((0.01, 0.0, 0.0)), duration_s=6.0, gust_s=None))


def records(data: bytes) -> list[tuple[int, int, int]]:
    """(opcode, start, end) of each top-level MCAP record after the leading magic."""
    out, pos = [], len(MAGIC)
    while pos + 9 <= len(data):
        op, length = data[pos], struct.unpack_from("<Q", data, pos + 1)[0]
        out.append((op, pos, pos + 9 + length))
        pos += 9 + length
        if op == 0x02:  # footer: the trailing magic follows
            break
    return out


def first_position_chunk_end(data: bytes, topic: str = LPOS) -> int:
    """End offset of the first chunk that holds a ``topic`` message (the test's own oracle, with the mcap
    library's chunk parser): a file cut before it holds no such message."""
    channels: dict[int, str] = {}
    for op, start, end in records(data):
        if op != OP_CHUNK:
            continue
        chunk = Chunk.read(_Stream(data[start + 9:end]))
        for rec in breakup_chunk(chunk):
            if type(rec).__name__ == "Channel":
                channels[rec.id] = rec.topic
            elif type(rec).__name__ == "Message" and channels.get(rec.channel_id) == topic:
                return end
    raise AssertionError("no position chunk")


class _Stream:
    def __init__(self, data: bytes) -> None:
        import io

        from mcap.data_stream import ReadDataStream

        self._s = ReadDataStream(io.BytesIO(data))

    def __getattr__(self, name: str) -> object:
        return getattr(self._s, name)


def _bytes(data: bytes, name: str) -> Callable[[Path, Path], Path]:
    def build(_good: Path, d: Path) -> Path:
        p = d / name
        p.write_bytes(data)
        return p
    return build


def truncated(offset: int) -> Callable[[Path, Path], Path]:
    def build(good: Path, d: Path) -> Path:
        p = d / f"cut{offset}.mcap"
        p.write_bytes(good.read_bytes()[:offset])
        return p
    return build


def patched(name: str, patch: Callable[[bytearray], None]) -> Callable[[Path, Path], Path]:
    def build(good: Path, d: Path) -> Path:
        data = bytearray(good.read_bytes())
        patch(data)
        p = d / name
        p.write_bytes(bytes(data))
        return p
    return build


def _second_chunk(data: bytearray) -> tuple[int, int]:
    chunks = [(s, e) for op, s, e in records(bytes(data)) if op == OP_CHUNK]
    return chunks[1]


def _bad_opcode(data: bytearray) -> None:
    data[_second_chunk(data)[0]] = 0x00  # opcode 0 is reserved / invalid


def _bad_opcode_no_footer(data: bytearray) -> None:
    _bad_opcode(data)
    del data[len(data) - 30:]


def _huge_length(data: bytearray) -> None:
    s, _e = _second_chunk(data)
    struct.pack_into("<Q", data, s + 1, 2**62)


def _huge_length_no_footer(data: bytearray) -> None:
    _huge_length(data)
    del data[len(data) - 30:]


def _bad_footer(data: bytearray) -> None:
    struct.pack_into("<Q", data, len(data) - len(MAGIC) - 20 - 4, 2**40)  # the footer's summary_start


def injected(name: str, topic: str, payload: bytes | Callable[[dict], bytes], *, every: bool = False,
             ) -> Callable[[Path, Path], Path]:
    """The good file rewritten message by message (mcap library), with one bad message on ``topic`` in the
    middle (``every``: each message of ``topic`` replaced). ``payload`` may derive the bad bytes from a good
    message's object."""
    def build(good: Path, d: Path) -> Path:
        p = d / name
        with open(good, "rb") as f:
            msgs = list(make_reader(f).iter_messages(log_time_order=False))
        hits = [k for k, (_s, c, _m) in enumerate(msgs) if c.topic == topic]
        targets = set(hits) if every else {hits[len(hits) // 2]}
        with open(p, "wb") as out:
            w = Writer(out)
            w.start()
            schemas: dict[int, int] = {}
            channels: dict[int, int] = {}
            for k, (schema, channel, message) in enumerate(msgs):
                if schema.id not in schemas:
                    schemas[schema.id] = w.register_schema(schema.name, schema.encoding, schema.data)
                if channel.id not in channels:
                    channels[channel.id] = w.register_channel(channel.topic, channel.message_encoding,
                                                              schemas[schema.id])
                data = message.data
                if k in targets:
                    data = payload(json.loads(message.data)) if callable(payload) else payload
                w.add_message(channels[channel.id], message.log_time, data, message.publish_time)
            w.finish()
        return p
    return build


def _with(**changes: object) -> Callable[[dict], bytes]:
    def make(obj: dict) -> bytes:
        obj = dict(obj)
        for k, v in changes.items():
            if v is _DROP:
                obj.pop(k, None)
            else:
                obj[k] = v
        return json.dumps(obj).encode()
    return make


_DROP = object()


def foreign(name: str, encoding: str, schema_encoding: str, topic: str) -> Callable[[Path, Path], Path]:
    """An MCAP of another program (written with the mcap library): binary messages in ``encoding``."""
    def build(_good: Path, d: Path) -> Path:
        p = d / name
        rng = random.Random(3)
        with open(p, "wb") as out:
            w = Writer(out)
            w.start(profile="ros1" if encoding == "ros1" else "", library="another program")
            sid = w.register_schema("pkg/Msg", schema_encoding, b"int32 x\nfloat64 y\n")
            cid = w.register_channel(topic, encoding, sid)
            for k in range(200):
                w.add_message(cid, 1_000_000_000 + k * 10_000_000, rng.randbytes(24), 1_000_000_000 + k)
            w.finish()
        return p
    return build


def foreign_json(name: str) -> Callable[[Path, Path], Path]:
    """A JSON MCAP of another program (Foxglove-style topics, none of ours)."""
    def build(_good: Path, d: Path) -> Path:
        p = d / name
        with open(p, "wb") as out:
            w = Writer(out)
            w.start()
            sid = w.register_schema("foxglove.Log", "jsonschema", b'{"type": "object"}')
            cid = w.register_channel("/log", "json", sid)
            for k in range(50):
                w.add_message(cid, 10 + k, json.dumps({"level": 1, "message": f"m{k}"}).encode(), 10 + k)
            w.finish()
        return p
    return build


def unchunked(name: str) -> Callable[[Path, Path], Path]:
    """Our messages in an MCAP written without chunks (a valid file other writers produce)."""
    def build(good: Path, d: Path) -> Path:
        p = d / name
        with open(p, "wb") as out:
            w = Writer(out, use_chunking=False)
            w.start()
            copy_messages(good, w)
            w.finish()
        return p
    return build


def content_cases() -> list[Case]:
    """Cases of one file whose outcome does not depend on the good file's layout."""
    rng = random.Random(11)
    return [
        Case("empty", _bytes(b"", "empty.mcap"), "error"),
        Case("random-bytes", _bytes(rng.randbytes(4096), "random.mcap"), "error"),
        Case("magic-only", _bytes(MAGIC, "magic.mcap"), "error"),
        Case("magic-then-random", _bytes(MAGIC + rng.randbytes(4096), "magic-random.mcap"), "error"),
        Case("magic-then-zeros", _bytes(MAGIC + bytes(4096), "magic-zeros.mcap"), "error"),
        Case("text-file", _bytes(b"hello, this is not a recording\n" * 20, "text.mcap"), "error"),
        # through the index the chunk is still found (its offset is known) and whole: nothing lost
        Case("second-chunk-bad-opcode", patched("opcode.mcap", _bad_opcode), "ok"),
        # without an index a reader skips a record of unknown opcode (MCAP spec): the messages whose channel
        # was defined in it are skipped and said so
        Case("second-chunk-bad-opcode-no-footer", patched("opcode2.mcap", _bad_opcode_no_footer), "recovered"),
        Case("second-chunk-length-2^62", patched("huge.mcap", _huge_length), "ok"),  # the index knows its size
        Case("second-chunk-length-2^62-no-footer", patched("huge2.mcap", _huge_length_no_footer), "recovered"),
        Case("footer-summary-offset-damaged", patched("footer.mcap", _bad_footer), "ok"),
        Case("non-utf8-payload", injected("nonutf8.mcap", LPOS, b"\xff\xfe\x00\x81"), "recovered"),
        Case("non-json-payload", injected("nonjson.mcap", LPOS, b'{"x": 1,'), "recovered"),
        Case("json-null", injected("null.mcap", LPOS, b"null"), "recovered"),
        Case("json-list", injected("list.mcap", LPOS, b"[1, 2, 3]"), "recovered"),
        Case("json-string", injected("string.mcap", LPOS, b'"LOCAL_POSITION_NED"'), "recovered"),
        Case("json-number", injected("number.mcap", LPOS, b"42"), "recovered"),
        Case("deep-nesting", injected("deep.mcap", LPOS, b"[" * 100_000 + b"]" * 100_000), "recovered"),
        Case("string-for-number", injected("strnum.mcap", LPOS, _with(x="1.5")), "recovered"),
        Case("bool-for-number", injected("bool.mcap", LPOS, _with(z=True)), "recovered"),
        Case("missing-sysid", injected("nosysid.mcap", LPOS, _with(_sysid=_DROP)), "recovered"),
        Case("missing-field", injected("nox.mcap", LPOS, _with(x=_DROP)), "recovered"),
        Case("time-boot-2^70", injected("bigtime.mcap", LPOS, _with(time_boot_ms=2**70)), "recovered"),
        Case("negative-time", injected("negtime.mcap", LPOS, _with(time_boot_ms=-5)), "recovered"),
        Case("sysid-300", injected("sysid300.mcap", LPOS, _with(_sysid=300)), "recovered"),
        Case("heartbeat-mode-string", injected("hbmode.mcap", "/mavlink/HEARTBEAT", _with(custom_mode="AUTO")),
             "recovered"),
        Case("attitude-list-for-number", injected("att.mcap", "/mavlink/ATTITUDE", _with(roll=[1.0])), "recovered"),
        Case("wind-null-object", injected("wind.mcap", "/mavlink/WIND_COV", b"null"), "recovered"),
        Case("every-position-malformed", injected("allbad.mcap", LPOS, _with(_sysid=_DROP), every=True), "error"),
        Case("protobuf-mcap", foreign("proto.mcap", "protobuf", "protobuf", "/camera/image"), "error"),
        Case("ros1-mcap", foreign("ros1.mcap", "ros1", "ros1msg", "/tf"), "error"),
        Case("ros1-on-our-topic-name", foreign("ros1ours.mcap", "ros1", "ros1msg", LPOS), "error"),
        Case("json-mcap-of-another-program", foreign_json("other.mcap"), "error"),
        Case("unchunked-mcap-of-ours", unchunked("unchunked.mcap"), "ok"),
    ]


def truncation_offsets(data: bytes, count: int = 40) -> list[int]:
    """Offsets to cut the good file at: the first bytes, every record boundary ± 1 of the first records and
    of the end, and ``count`` evenly spread ones."""
    recs = records(data)
    size = len(data)
    cuts = {0, 1, 4, 7, 8, 9, 12, 16, 17, size - 1, size - 8, size - 9}
    for _op, start, end in recs[:6] + recs[-8:]:
        cuts |= {start - 1, start, start + 1, end - 1, end, end + 1}
    cuts |= {size * k // count for k in range(1, count)}
    return sorted(c for c in cuts if 0 <= c < size)
