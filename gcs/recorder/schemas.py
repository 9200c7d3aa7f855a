"""JSON shapes of what the recorder writes: one JSON Schema (draft 2020-12) per MAVLink message type,
generated from pymavlink's field definitions, and the matching value encoding.

A MAVLink message becomes a JSON object with every field of the message (``msg.fieldnames``, extension
fields included) plus the frame header: ``_sysid``, ``_compid``, ``_seq`` (integers). Field types:

* integer C types -> ``integer`` with the C type's range;
* ``float`` / ``double`` -> ``["number", "null"]``: NaN and ±inf are written as ``null`` (JSON has no
  NaN and Foxglove rejects it);
* ``char[n]`` -> ``string`` (``maxLength`` n), as pymavlink decodes it (cut at the first NUL);
* other ``T[n]`` -> an array with ``minItems`` = ``maxItems`` = n of the element type above.

Units (``msg.fieldunits_by_name``), enums (``msg.fieldenums_by_name``) and bitmask displays go into each
property's ``description``; enums also as ``x-enum`` (the enum's name) and ``x-enum-values``
(value -> entry name). Schemas and encoding plans are cached per message class.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Mapping
from functools import cache
from typing import Any

import orjson

from link.dialect import MAVLinkMessage, mav
from link.signing import REASONS

JSON_SCHEMA_DIALECT = "https://json-schema.org/draft/2020-12/schema"

#: (minimum, maximum) of MAVLink's integer C types.
INT_RANGES: dict[str, tuple[int, int]] = {
    "uint8_t": (0, 2**8 - 1), "int8_t": (-(2**7), 2**7 - 1),
    "uint16_t": (0, 2**16 - 1), "int16_t": (-(2**15), 2**15 - 1),
    "uint32_t": (0, 2**32 - 1), "int32_t": (-(2**31), 2**31 - 1),
    "uint64_t": (0, 2**64 - 1), "int64_t": (-(2**63), 2**63 - 1),
    "uint8_t_mavlink_version": (0, 2**8 - 1),
}
FLOAT_TYPES = frozenset({"float", "double"})

_HEADER_PROPERTIES: dict[str, dict[str, Any]] = {
    "_sysid": {"type": "integer", "minimum": 0, "maximum": 255,
               "description": "frame header: source system id"},
    "_compid": {"type": "integer", "minimum": 0, "maximum": 255,
                "description": "frame header: source component id"},
    "_seq": {"type": "integer", "minimum": 0, "maximum": 255, "description": "frame header: sequence number"},
}

MsgClass = type[MAVLinkMessage]


def schema_name(msg_name: str) -> str:
    """MCAP schema name of a MAVLink message type, e.g. ``"mavlink.HEARTBEAT"``."""
    return f"mavlink.{msg_name}"


def finite_or_none(x: float) -> float | None:
    """``x`` if finite, else ``None`` (JSON ``null``)."""
    return x if math.isfinite(x) else None


def json_safe(obj: Any) -> Any:
    """Deep copy of ``obj`` with NaN/±inf -> None, bytes -> list of ints, tuples and numpy arrays -> lists."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, bool | int | str) or obj is None:
        return obj
    if isinstance(obj, Mapping):
        return {str(k): json_safe(v) for k, v in obj.items()}
    if isinstance(obj, bytes | bytearray):
        return list(obj)
    if hasattr(obj, "tolist"):  # numpy arrays and scalars
        return json_safe(obj.tolist())
    if isinstance(obj, list | tuple | set | frozenset):
        return [json_safe(v) for v in obj]
    raise TypeError(f"cannot write {type(obj).__name__} as JSON")


def dumps(obj: Any) -> bytes:
    """Compact JSON bytes; never emits NaN (orjson writes NaN/±inf as null; anything it cannot write is
    cleaned with :func:`json_safe` first). orjson is ~4x faster than ``json`` on our messages, and the
    recorder writes one JSON object per received message."""
    try:
        return orjson.dumps(obj)
    except TypeError:  # orjson.JSONEncodeError: numpy values, int keys, ints beyond 64 bits, bytes
        return orjson.dumps(json_safe(obj))


def _array_lengths(cls: MsgClass) -> dict[str, int]:
    # pymavlink lists array_lengths in wire order (ordered_fieldnames), fieldtypes in fieldnames order
    return dict(zip(cls.ordered_fieldnames, cls.array_lengths, strict=True))


def _enum_values(enum_name: str) -> dict[str, str]:
    entries = mav.enums.get(enum_name, {})
    return {str(v): e.name for v, e in sorted(entries.items()) if not e.name.endswith("_ENUM_END")}


def _element_schema(ctype: str) -> dict[str, Any]:
    if ctype in FLOAT_TYPES:
        return {"type": ["number", "null"]}
    lo, hi = INT_RANGES[ctype]
    return {"type": "integer", "minimum": lo, "maximum": hi}


def _field_schema(cls: MsgClass, name: str, ctype: str, length: int) -> dict[str, Any]:
    if ctype == "char":
        prop: dict[str, Any] = {"type": "string", "maxLength": max(length, 1)}
    elif length:
        prop = {"type": "array", "items": _element_schema(ctype), "minItems": length, "maxItems": length}
    else:
        prop = _element_schema(ctype)
    ctype_txt = "uint8_t" if ctype == "uint8_t_mavlink_version" else ctype
    desc = [f"{ctype_txt}[{length}]" if length else ctype_txt]
    unit = cls.fieldunits_by_name.get(name)
    if unit:
        desc.append(f"unit: {unit}")
    enum = cls.fieldenums_by_name.get(name)
    if enum:
        desc.append(f"enum: {enum}")
        prop["x-enum"] = enum
        prop["x-enum-values"] = _enum_values(enum)
    display = cls.fielddisplays_by_name.get(name)
    if display:
        desc.append(f"display: {display}")
    if ctype in FLOAT_TYPES:
        desc.append("NaN/±inf written as null")
    prop["description"] = "; ".join(desc)
    return prop


@cache
def message_schema(cls: MsgClass) -> dict[str, Any]:
    """JSON Schema (draft 2020-12) of one MAVLink message class, with the ``_sysid/_compid/_seq`` header."""
    lengths = _array_lengths(cls)
    props: dict[str, Any] = {}
    for name, ctype in zip(cls.fieldnames, cls.fieldtypes, strict=True):
        props[name] = _field_schema(cls, name, ctype, lengths[name])
    props.update(_HEADER_PROPERTIES)
    doc = " ".join((cls.__doc__ or "").split())
    return {
        "$schema": JSON_SCHEMA_DIALECT,
        "title": schema_name(cls.msgname),
        "description": f"MAVLink {cls.msgname} (id {cls.id}). {doc}".strip(),
        "type": "object",
        "properties": props,
        "required": [*cls.fieldnames, *_HEADER_PROPERTIES],
        "additionalProperties": False,
    }


@cache
def message_schema_bytes(cls: MsgClass) -> bytes:
    """:func:`message_schema` as the UTF-8 JSON text registered as the MCAP schema."""
    return json.dumps(message_schema(cls), separators=(",", ":")).encode()


def _char(v: Any) -> str:
    if isinstance(v, bytes | bytearray):
        return bytes(v).split(b"\0", 1)[0].decode("utf-8", errors="replace")
    return str(v)


def _float_list(v: Any) -> list[float | None]:
    return [x if math.isfinite(x) else None for x in v]


def _int_list(v: Any) -> list[int]:
    return list(v)


def _float(v: Any) -> float | None:
    return v if math.isfinite(v) else None


_Conv = Callable[[Any], Any] | None


@cache
def _plan(cls: MsgClass) -> tuple[tuple[str, _Conv], ...]:
    lengths = _array_lengths(cls)
    plan: list[tuple[str, _Conv]] = []
    for name, ctype in zip(cls.fieldnames, cls.fieldtypes, strict=True):
        if ctype == "char":
            conv: _Conv = _char
        elif lengths[name]:
            conv = _float_list if ctype in FLOAT_TYPES else _int_list
        elif ctype in FLOAT_TYPES:
            conv = _float
        else:
            conv = None
        plan.append((name, conv))
    return tuple(plan)


def message_to_dict(msg: MAVLinkMessage, sysid: int, compid: int, seq: int) -> dict[str, Any]:
    """The JSON object of ``msg`` described by :func:`message_schema` (NaN/±inf -> None)."""
    out: dict[str, Any] = {}
    for name, conv in _plan(type(msg)):
        v = getattr(msg, name)
        out[name] = v if conv is None else conv(v)
    out["_sysid"] = sysid
    out["_compid"] = compid
    out["_seq"] = seq
    return out


def vehicle_time_ns(msg: MAVLinkMessage) -> int | None:
    """The message's own timestamp in ns (``time_usec`` or ``time_boot_ms``), or None if it has none."""
    names = msg.fieldnames
    if "time_usec" in names:
        t_ns = int(msg.time_usec) * 1000
    elif "time_boot_ms" in names:
        t_ns = int(msg.time_boot_ms) * 1_000_000
    else:
        return None
    return t_ns if 0 <= t_ns < 2**64 else None  # MCAP times are uint64


#: MCAP schema of ``/mavlink/raw`` (see :mod:`gcs.recorder.writer` for the encoding).
UNKNOWN_ID_SCHEMA: dict[str, Any] = {
    "$schema": JSON_SCHEMA_DIALECT,
    "title": "mavlink.UnknownId",
    "description": "The header of a received frame whose message id our dialect does not know (its bytes are in "
                   "/mavlink/raw): a sender's sequence number it used, so that it does not count as lost.",
    "type": "object",
    "properties": {
        "msg_id": {"type": "integer", "minimum": 0},
        "_sysid": _HEADER_PROPERTIES["_sysid"],
        "_compid": _HEADER_PROPERTIES["_compid"],
        "_seq": _HEADER_PROPERTIES["_seq"],
    },
    "required": ["msg_id", "_sysid", "_compid", "_seq"],
    "additionalProperties": False,
}

RAW_FRAME_SCHEMA: dict[str, Any] = {
    "$schema": JSON_SCHEMA_DIALECT,
    "title": "mavlink.RawFrame",
    "description": "One MAVLink frame exactly as received or sent; b64 is the standard base64 of its bytes.",
    "type": "object",
    "properties": {
        "dir": {"enum": ["rx", "tx"], "description": "rx: received from a vehicle; tx: sent by this GCS"},
        "b64": {"type": "string", "contentEncoding": "base64", "description": "frame bytes, base64"},
        "len": {"type": "integer", "minimum": 0, "description": "frame length in bytes"},
        "msg_id": {"type": "integer", "minimum": 0},
        "_sysid": _HEADER_PROPERTIES["_sysid"],
        "_compid": _HEADER_PROPERTIES["_compid"],
        "_seq": _HEADER_PROPERTIES["_seq"],
        "signed": {"type": "boolean", "description": "a MAVLink 2 frame with the signed flag (incompat_flags 0x01)"},
        "link_id": {"type": "integer", "minimum": 0, "maximum": 255,
                    "description": "the signature's link id (signed frames only)"},
        "sig_timestamp": {"type": "integer", "minimum": 0, "maximum": 2**48 - 1,
                          "description": "the signature's timestamp, 10 us units since 2015-01-01 UTC"},
        "signature": {"type": "string", "pattern": "^[0-9a-f]{12}$",
                      "description": "the 6 signature bytes, hex (never the key)"},
        "verdict": {"enum": list(REASONS),
                    "description": "rx only, when the ground station had a key: the signing policy's verdict; "
                                   "ok and unsigned_allowed were accepted, the others refused (dropped, kept only "
                                   "here). Absent: not verified"},
    },
    "required": ["dir", "b64", "len", "msg_id", "_sysid", "_compid", "_seq"],
    "additionalProperties": False,
}

EVENT_SCHEMA: dict[str, Any] = {
    "$schema": JSON_SCHEMA_DIALECT,
    "title": "gcs.Event",
    "description": "A ground-station event: command sent and its result, gust, law switch, objective point.",
    "type": "object",
    "properties": {
        "kind": {"type": "string", "description": "event kind, e.g. command, command_result, gust"},
        "data": {"type": "object", "description": "kind-specific payload; NaN/±inf written as null"},
    },
    "required": ["kind", "data"],
    "additionalProperties": False,
}

HOVER_SCORE_SCHEMA: dict[str, Any] = {
    "$schema": JSON_SCHEMA_DIALECT,
    "title": "gcs.HoverScore",
    "description": "controllers.metrics.HoverScore.to_dict(); NaN/±inf written as null.",
    "type": "object",
}
