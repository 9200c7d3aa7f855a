"""``MessageInspector``: every message type seen per component, its rate and last values, and live series of
picked fields (QGroundControl's MAVLink inspector, sans-IO: frames and times in, snapshots out).

It is fed from ``gcs.client.Vehicle``'s receive path with every frame the codec accepted (valid CRC, the signing
policy passed): garbage and refused frames never reach it, so they never create an entry. Per source
``(sysid, compid)`` and message name it keeps a count, the receive times of the last ``RATE_SAMPLES`` frames and
frame counts per ``RATE_BUCKET_S`` (the rate over the last ``RATE_WINDOW_S``), the last time and the last message
(its fields are read only when a snapshot asks for them).

Bounds, whatever arrives: at most ``MAX_SOURCES`` sources (a new source beyond it is refused and counted, except
one of the vehicle's own system, which takes the place of the least recently heard source of another system: a
flood of forged system ids never evicts the vehicle); per source at most as many message types as the dialect
knows; at most ``MAX_SERIES`` picked fields, each a ring of ``SERIES_POINTS`` samples. Times are s on any
monotonic clock (the Vehicle's loop time); ``clock`` gives "now" to snapshots that are not handed one.

Field names: every numeric field of the message (``roll``), array elements as ``field[i]`` (``data[3]``,
``repr_offset_q[2]``); char arrays (``STATUSTEXT.text``) are not numeric. Units come from the MAVLink XML
(pymavlink's ``fieldunits_by_name``), an array element's from its array.
"""

from __future__ import annotations

import math
from array import array
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from gcs.client.inspector_fields import FieldValue, field_value, fields_of, numeric_fields, summary_text, unit_of
from link.codec import Frame
from link.dialect import MAVLinkMessage, mav

__all__ = ["FieldKey", "FieldValue", "InspectorSnapshot", "MessageInspector", "MessageKey", "Row", "Series",
           "SeriesView", "field_value", "fields_of", "numeric_fields", "summary_text", "unit_of"]

#: Sources (sysid, compid) tracked at most.
MAX_SOURCES = 64
#: Message types per source at most: as many as the dialect knows (only known ids are decoded).
MAX_TYPES = len(mav.mavlink_map)
#: s over which a rate is measured.
RATE_WINDOW_S = 5.0
#: Receive times kept per (source, message) for the rate of a slow stream.
RATE_SAMPLES = 32
#: s per bucket of the frame counts that measure a fast stream's rate.
RATE_BUCKET_S = 0.25
_BUCKETS = round(RATE_WINDOW_S / RATE_BUCKET_S)
#: Picked fields (live series) at most.
MAX_SERIES = 8
#: Samples per series (30 s of a 50 Hz message fit 2.7 times; a faster one keeps fewer seconds).
SERIES_POINTS = 4096
#: Default length of a series snapshot, s.
DEFAULT_SPAN_S = 30.0
#: Refused sources remembered (to count them) at most.
MAX_REFUSED_KEPT = 4096
#: Rows in a snapshot's table at most (the vehicle's system first).
MAX_ROWS = 400

#: Messages that carry a name beside their values (our U1..U4, σ, CTL): one row per name, ``NAMED_VALUE_FLOAT[U1]``
#: (``gcs plot``'s spelling), else U1..U4 would share a row and a plot of ``value`` would interleave them.
NAMED_TYPES = frozenset({"NAMED_VALUE_FLOAT", "NAMED_VALUE_INT", "DEBUG_FLOAT_ARRAY", "DEBUG_VECT"})
#: Names per named message type and source at most; frames of further names share the type's plain row.
MAX_NAMES = 32

Source = tuple[int, int]


def _safe_name(raw: object) -> str:
    """A sender's name as a row label: printable ASCII letters, digits, ``_ . -`` kept, anything else ``?``
    (no markup, no brackets, no control characters reach a screen)."""
    text = raw.decode("ascii", "replace") if isinstance(raw, bytes) else str(raw)
    text = text.split("\0", 1)[0].strip()
    return "".join(c if c.isascii() and (c.isalnum() or c in "_.-") else "?" for c in text) or "?"


def _row_name(msg: MAVLinkMessage, entries: dict[str, _Entry]) -> str:
    """The row a message goes to: its type, or ``TYPE[name]`` for the named types (at most MAX_NAMES each)."""
    kind = str(msg.get_type())
    if kind not in NAMED_TYPES:
        return kind
    row = f"{kind}[{_safe_name(getattr(msg, 'name', ''))}]"
    if row in entries or sum(1 for k in entries if k.startswith(kind + "[")) < MAX_NAMES:
        return row
    return kind


@dataclass(frozen=True, order=True)
class MessageKey:
    """One message type of one source."""

    sysid: int
    compid: int
    name: str

    @property
    def source(self) -> Source:
        return self.sysid, self.compid

    def __str__(self) -> str:
        return f"{self.sysid}:{self.compid} {self.name}"


@dataclass(frozen=True, order=True)
class FieldKey:
    """One numeric field (``roll``, ``data[3]``) of one message type of one source."""

    message: MessageKey
    field: str

    @property
    def label(self) -> str:
        """``ATTITUDE.roll`` (the ``gcs plot`` name of the same field)."""
        return f"{self.message.name}.{self.field}"


class _Entry:
    """One (source, message type): count, the last RATE_SAMPLES receive times (a ring), frames per RATE_BUCKET_S
    over the last RATE_WINDOW_S (a ring of counts), the last message."""

    __slots__ = ("bucket", "count", "counts", "first_s", "last", "last_s", "times", "_i")

    def __init__(self, msg: MAVLinkMessage, now_s: float) -> None:
        self.count = 0
        self.first_s = now_s
        self.times = array("d", [-math.inf]) * RATE_SAMPLES
        self._i = 0
        self.counts = array("I", [0]) * _BUCKETS
        self.bucket = math.floor(now_s / RATE_BUCKET_S)  # the absolute index of the newest bucket
        self.last = msg
        self.last_s = now_s

    def add(self, msg: MAVLinkMessage, now_s: float) -> None:
        self.count += 1
        self.last = msg
        self.last_s = now_s
        self.times[self._i] = now_s
        self._i = (self._i + 1) % RATE_SAMPLES
        b = math.floor(now_s / RATE_BUCKET_S)
        if b != self.bucket:
            for j in range(max(self.bucket + 1, b - _BUCKETS + 1), b + 1):  # the buckets passed since: empty
                self.counts[j % _BUCKETS] = 0
            self.bucket = max(b, self.bucket)
        self.counts[b % _BUCKETS] += 1

    def rate_hz(self, now_s: float) -> float:
        """Frames per second over the last RATE_WINDOW_S; after the stream stops it decays as 1 / (time since the
        last frame), then 0.

        A slow stream (fewer than RATE_SAMPLES frames in the window) is measured by its mean interval, a fast one by
        the frames counted in the window's buckets over the time they cover (receive bursts after a stall of the
        link thread then do not inflate it)."""
        since = now_s - RATE_WINDOW_S
        k, oldest = 0, self.last_s
        for j in range(1, RATE_SAMPLES + 1):  # newest to oldest
            t = self.times[(self._i - j) % RATE_SAMPLES]
            if t < since:
                break
            k, oldest = k + 1, t
        if k == RATE_SAMPLES:  # fast: count the window's buckets
            b_now = math.floor(now_s / RATE_BUCKET_S)
            first = b_now - _BUCKETS + 1
            n = sum(self.counts[j % _BUCKETS] for j in range(max(first, self.bucket - _BUCKETS + 1),
                                                               min(b_now, self.bucket) + 1))
            span = now_s - max(first * RATE_BUCKET_S, self.first_s)
            return n / span if span > 0 else math.inf
        if k == 0:
            return 0.0
        if k == 1:
            return 1.0 / max(now_s - self.last_s, RATE_WINDOW_S / 2)
        interval = (self.last_s - oldest) / (k - 1)
        gap = now_s - self.last_s
        if gap > 2 * interval:  # slower than it was, or stopped
            interval = gap
        return 1.0 / interval if interval > 0 else math.inf


class Series:
    """A ring of (t_s, value) samples of one field: ``SERIES_POINTS`` at most."""

    def __init__(self, key: FieldKey, unit: str, capacity: int = SERIES_POINTS) -> None:
        self.key = key
        self.unit = unit
        self._t = np.full(capacity, np.nan)
        self._v = np.full(capacity, np.nan)
        self._n = 0  # samples written so far

    def add(self, t_s: float, value: float) -> None:
        i = self._n % self._t.size
        self._t[i] = t_s
        self._v[i] = value
        self._n += 1

    def window(self, now_s: float, span_s: float) -> tuple[np.ndarray, np.ndarray]:
        """(t − now s, values) of the samples of the last ``span_s`` s, oldest first (copies), shape (K,)."""
        cap = self._t.size
        if self._n <= cap:
            t, v = self._t[:self._n], self._v[:self._n]
        else:
            i = self._n % cap
            t, v = np.concatenate((self._t[i:], self._t[:i])), np.concatenate((self._v[i:], self._v[:i]))
        keep = t >= now_s - span_s
        return t[keep] - now_s, v[keep].copy()


@dataclass(frozen=True)
class Row:
    """One (source, message type) of the table: ``rate_hz`` over the last RATE_WINDOW_S, ``age_s`` since the
    last one, ``summary`` its first numeric fields as text."""

    key: MessageKey
    count: int
    rate_hz: float
    age_s: float
    summary: str


@dataclass(frozen=True)
class SeriesView:
    """A picked field's last samples: ``t_s`` (s before the snapshot, ≤ 0) and ``values``, shape (K,)."""

    key: FieldKey
    unit: str
    t_s: np.ndarray
    values: np.ndarray


@dataclass(frozen=True)
class InspectorSnapshot:
    """What the inspector holds at ``now_s``: the table (the vehicle's system first, then by sysid, compid,
    name; at most MAX_ROWS, ``rows_left_out`` beyond), the asked message's fields, every picked series."""

    now_s: float
    rows: list[Row] = field(default_factory=list)
    rows_left_out: int = 0
    detail: MessageKey | None = None
    fields: list[FieldValue] = field(default_factory=list)
    series: list[SeriesView] = field(default_factory=list)
    sources: int = 0
    refused_sources: int = 0
    refused_frames: int = 0
    frames: int = 0


class MessageInspector:
    """Feed ``on_frame(frame, now_s)`` with accepted frames; read ``snapshot(...)``; ``watch``/``unwatch`` fields.

    Args:
        clock: "now" (s) for a snapshot not handed ``now_s`` (the Vehicle passes its loop's ``time``).
        max_sources: sources tracked at most.
    """

    def __init__(self, clock: Callable[[], float] | None = None, *, max_sources: int = MAX_SOURCES) -> None:
        self._clock = clock
        self.max_sources = max_sources
        self._sources: dict[Source, dict[str, _Entry]] = {}
        self._last_heard: dict[Source, float] = {}
        self._series: dict[FieldKey, Series] = {}
        self._watched: dict[MessageKey, list[Series]] = {}
        #: frames fed so far, sources refused (distinct, counted once each), frames of refused sources
        self.frames = 0
        self.refused_frames = 0
        self._refused: set[Source] = set()
        self.evicted_sources = 0
        #: the vehicle's system: its sources are always admitted (``Vehicle`` sets it when it finds the vehicle)
        self.vehicle_sysid: int | None = None

    # ------------------------------------------------------------------ feeding

    def on_frame(self, frame: Frame, now_s: float) -> None:
        """One accepted frame, received at ``now_s``."""
        self.feed(frame.src_system, frame.src_component, frame.msg, now_s)

    def feed(self, sysid: int, compid: int, msg: MAVLinkMessage, now_s: float) -> None:
        """One message of ``(sysid, compid)`` received at ``now_s`` (``on_frame`` without a frame)."""
        self.frames += 1
        src = (sysid, compid)
        entries = self._sources.get(src)
        if entries is None:
            entries = self._admit(src)
            if entries is None:
                self.refused_frames += 1
                return
        self._last_heard[src] = now_s
        name = _row_name(msg, entries)
        entry = entries.get(name)
        if entry is None:
            if len(entries) >= MAX_TYPES + len(NAMED_TYPES) * MAX_NAMES:
                self.refused_frames += 1
                return
            entry = entries[name] = _Entry(msg, now_s)
        entry.add(msg, now_s)
        if self._watched:
            watchers = self._watched.get(MessageKey(sysid, compid, name))
            if watchers:
                for s in watchers:
                    v = field_value(msg, s.key.field)
                    s.add(now_s, math.nan if v is None else v)

    def _admit(self, src: Source) -> dict[str, _Entry] | None:
        if len(self._sources) < self.max_sources:
            entries: dict[str, _Entry] = {}
            self._sources[src] = entries
            return entries
        others = ([] if self.vehicle_sysid is None or src[0] != self.vehicle_sysid
                  else [s for s in self._sources if s[0] != self.vehicle_sysid])
        if not others:  # refused (a 65th source, or a 65th component of the vehicle itself)
            if len(self._refused) < MAX_REFUSED_KEPT:
                self._refused.add(src)
            return None
        victim = min(others, key=lambda s: self._last_heard.get(s, -math.inf))
        self._forget(victim)
        self.evicted_sources += 1
        entries = {}
        self._sources[src] = entries
        return entries

    def _forget(self, src: Source) -> None:
        del self._sources[src]
        self._last_heard.pop(src, None)
        for key in [k for k in self._series if k.message.source == src]:
            self.unwatch(key)

    @property
    def refused_sources(self) -> int:
        """Distinct sources refused for want of room (counted up to MAX_REFUSED_KEPT)."""
        return len(self._refused)

    # ------------------------------------------------------------------ picking fields

    def watch(self, key: FieldKey) -> bool:
        """Start a live series of ``key``; False when MAX_SERIES are already picked (True if it already is)."""
        if key in self._series:
            return True
        if len(self._series) >= MAX_SERIES:
            return False
        entries = self._sources.get(key.message.source, {})
        entry = entries.get(key.message.name)
        unit = unit_of(type(entry.last), key.field) if entry is not None else ""
        s = Series(key, unit)
        self._series[key] = s
        self._watched.setdefault(key.message, []).append(s)
        return True

    def unwatch(self, key: FieldKey) -> None:
        """Stop and drop the series of ``key`` (nothing if it is not picked)."""
        s = self._series.pop(key, None)
        if s is None:
            return
        lst = self._watched.get(key.message, [])
        lst.remove(s)
        if not lst:
            del self._watched[key.message]

    @property
    def watched(self) -> list[FieldKey]:
        return list(self._series)

    # ------------------------------------------------------------------ reading

    @property
    def sources(self) -> list[Source]:
        return sorted(self._sources)

    def message_keys(self) -> list[MessageKey]:
        """Every (source, message type) seen, in the table's order."""
        vs = self.vehicle_sysid
        keys = [MessageKey(s, c, n) for (s, c), entries in self._sources.items() for n in entries]
        keys.sort(key=lambda k: (k.sysid != vs, k.sysid, k.compid, k.name))
        return keys

    def fields(self, key: MessageKey) -> list[FieldValue]:
        """The last values of ``key``'s message (empty if never seen)."""
        entry = self._sources.get(key.source, {}).get(key.name)
        return [] if entry is None else fields_of(entry.last)

    def snapshot(self, now_s: float | None = None, *, detail: MessageKey | None = None,
                 span_s: float = DEFAULT_SPAN_S, summary_width: int = 60) -> InspectorSnapshot:
        """The table, ``detail``'s fields and the series of the last ``span_s`` s, at ``now_s`` (else the clock)."""
        if now_s is None:
            now_s = self._clock() if self._clock is not None else 0.0
        keys = self.message_keys()
        rows = []
        for k in keys[:MAX_ROWS]:
            e = self._sources[k.source][k.name]
            rows.append(Row(k, e.count, e.rate_hz(now_s), now_s - e.last_s, summary_text(e.last, summary_width)))
        series = [SeriesView(s.key, s.unit, *s.window(now_s, span_s)) for s in self._series.values()]
        return InspectorSnapshot(now_s, rows, max(len(keys) - MAX_ROWS, 0), detail,
                                 self.fields(detail) if detail is not None else [], series, len(self._sources),
                                 self.refused_sources, self.refused_frames, self.frames)
