"""Messages the analysis can trust: each decoded JSON object is checked against its MAVLink message's fields
(from the dialect) before any figure is computed, so one damaged message is skipped and counted instead of
ending the analysis in a traceback.

A ``/mavlink/<NAME>`` or ``/gcs/tx/<NAME>`` object is kept when every field of NAME is there with the JSON
type our recorder writes (``gcs.recorder.schemas``): integers for integer fields, numbers or null (NaN/±inf)
for float fields, a string for char arrays, a list of the right length for the other arrays, and integer
``_sysid`` / ``_compid`` / ``_seq`` header fields. ``/gcs/events`` objects need a string ``kind`` and an
object ``data`` when present. A topic whose NAME the dialect does not know is dropped whole.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import cache
from typing import Any

import numpy as np

from gcs.recorder.reader import TopicMessages
from gcs.recorder.writer import EVENTS_TOPIC, RX_PREFIX, TX_PREFIX, UNKNOWN_ID_TOPIC
from link.dialect import mav

FLOAT_TYPES = frozenset({"float", "double"})
HEADER = ("_sysid", "_compid", "_seq")

Check = Callable[[dict[str, Any]], bool]


def _is_int(v: Any) -> bool:
    return type(v) is int and -(2**63) <= v < 2**63


def _is_num(v: Any) -> bool:
    return v is None or type(v) is float or _is_int(v)


def _is_str(v: Any) -> bool:
    return type(v) is str


@cache
def _classes() -> dict[str, type]:
    return {cls.msgname: cls for cls in mav.mavlink_map.values()}


_NUM = frozenset({float, int, type(None)})
_MISSING = object()


def _bounds(ctype: str) -> tuple[int, int]:
    bits = int("".join(ch for ch in ctype if ch.isdigit()) or 32)
    return (0, 2**bits) if ctype.startswith("uint") else (-(2 ** (bits - 1)), 2 ** (bits - 1))


@cache
def _message_check(name: str) -> Check | None:
    cls = _classes().get(name)
    if cls is None:
        return None
    ints: list[tuple[str, int, int]] = [(h, 0, 256) for h in HEADER]
    floats: list[str] = []
    strs: list[str] = []
    arrays: list[tuple[str, int, bool, int, int]] = []  # (field, length, float?, lo, hi)
    lengths = dict(zip(cls.ordered_fieldnames, cls.array_lengths, strict=True))  # array_lengths: wire order
    for field, ctype in zip(cls.fieldnames, cls.fieldtypes, strict=True):
        n = lengths[field]
        if ctype == "char":
            strs.append(field)
        elif n:
            arrays.append((field, n, ctype in FLOAT_TYPES, *_bounds(ctype)))
        elif ctype in FLOAT_TYPES:
            floats.append(field)
        else:
            ints.append((field, *_bounds(ctype)))

    def check(obj: dict[str, Any]) -> bool:  # inlined type tests: this runs once per message
        get = obj.get
        for field, lo, hi in ints:
            v = get(field)
            if type(v) is not int or not lo <= v < hi:
                return False
        for field in floats:
            v = get(field, _MISSING)  # null (NaN/±inf on the wire) is fine, a missing field is not
            if type(v) is not float and v is not None and not _is_int(v):
                return False
        for field in strs:
            if type(get(field)) is not str:
                return False
        for field, n, is_float, lo, hi in arrays:
            v = get(field)
            if type(v) is not list or len(v) != n:
                return False
            kinds = set(map(type, v))
            if is_float:
                if not kinds <= _NUM or (int in kinds and not all(_is_num(x) for x in v)):
                    return False
            elif kinds != {int} or not all(lo <= x < hi for x in v):
                return False
        return True

    return check


def _unknown_ok(obj: dict[str, Any]) -> bool:
    return all(type(obj.get(k)) is int and 0 <= obj[k] < 256 for k in HEADER) and type(obj.get("msg_id")) is int


def _event_ok(obj: dict[str, Any]) -> bool:
    return _is_str(obj.get("kind")) and isinstance(obj.get("data", {}), dict)


def topic_check(topic: str) -> Check | None:
    """The check of one topic's objects (None: a topic the analysis cannot use)."""
    if topic == EVENTS_TOPIC:
        return _event_ok
    if topic == UNKNOWN_ID_TOPIC:
        return _unknown_ok
    for prefix in (RX_PREFIX, TX_PREFIX):
        if topic.startswith(prefix):
            return _message_check(topic[len(prefix):])
    return None


def clean_topics(topics: dict[str, TopicMessages], order: dict[str, np.ndarray],
                 ) -> tuple[dict[str, TopicMessages], dict[str, np.ndarray], dict[str, int]]:
    """(topics, order, skipped per topic) with every message that fails its topic's check left out."""
    out: dict[str, TopicMessages] = {}
    out_order: dict[str, np.ndarray] = {}
    skipped: dict[str, int] = {}
    for topic, msgs in topics.items():
        check = topic_check(topic)
        idx = order.get(topic)
        if check is None:
            skipped[topic] = len(msgs)
            continue
        keep = [check(m[2]) for m in msgs]
        if all(keep):
            out[topic] = msgs
            if idx is not None:
                out_order[topic] = idx
            continue
        skipped[topic] = keep.count(False)
        kept = [m for m, k in zip(msgs, keep, strict=True) if k]
        if kept:
            out[topic] = kept
            if idx is not None:
                out_order[topic] = idx[np.asarray(keep, dtype=bool)]
    return out, out_order, skipped
