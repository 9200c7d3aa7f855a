"""What ``gcs plot`` plots, read from a recording: named fields as time series, the vehicle's mode changes and the
ground station's events.

Names (``TOPIC.FIELD``):

- ``TOPIC`` is a topic of the recording (``/mavlink/ATTITUDE``, ``/gcs/tx/COMMAND_LONG``, ``/gcs/hover_score``,
  ``/gcs/location``…) or, without a leading ``/``, a MAVLink message name standing for ``/mavlink/<NAME>``
  (``ATTITUDE``). ``TOPIC[NAME]`` keeps only the messages whose ``name`` field is NAME: ``NAMED_VALUE_FLOAT[U1]``,
  ``DEBUG_FLOAT_ARRAY[CTL]``.
- ``FIELD`` is a field of the recorded JSON: ``roll``, an array element ``data[3]`` / ``repr_offset_q[2]``, a nested
  one ``pose.position.x``. Only numbers plot; ``null`` (NaN or ±inf on the wire) is a gap.
- ``@SYSID`` or ``@SYSID:COMPID`` at the end picks the sender (``ATTITUDE.roll@1:25``). Without it a MAVLink topic
  plots the vehicle's system only (the one that sent the most autopilot HEARTBEATs, else the topic's most
  frequent one): one series per component of it. What other systems sent (a second vehicle, forged frames) needs ``@``.

Time: s since the first message read (the receive clock, ``log_time``, which every topic has). Units: the MAVLink XML's
for ``/mavlink/*`` and ``/gcs/tx/*``; elsewhere the unit in the field's name (``rms_3d_m``: m, ``window_s``: s).
"""

from __future__ import annotations

import math
import re
from collections import Counter
from dataclasses import dataclass, field
from os import PathLike
from typing import Any

import numpy as np

from gcs.recorder.reader import TopicMessages, read_filtered
from gcs.recorder.writer import EVENTS_TOPIC, RAW_TOPIC, RX_PREFIX, TX_PREFIX
from link.dialect import mav
from link.profile import px4_mode_name

HEARTBEAT_TOPIC = RX_PREFIX + "HEARTBEAT"
_SPEC = re.compile(r"^(?P<topic>/?[A-Za-z0-9_]+(?:/[A-Za-z0-9_]+)*)(?:\[(?P<name>[^\]\[]+)\])?\.(?P<field>[^@]+)"
                   r"(?:@(?P<sysid>\d+)(?::(?P<compid>\d+))?)?$")
_SEGMENT = re.compile(r"^(?P<key>[A-Za-z_][A-Za-z0-9_]*)(?P<idx>(?:\[\d+\])*)$")
_CLASSES = {c.msgname: c for c in mav.mavlink_map.values()}
#: unit suffixes of field names outside MAVLink (the project's habit: ``t_s``, ``pos_enu_m``)
_SUFFIX_UNITS = (("_m_s", "m/s"), ("_rad_s", "rad/s"), ("_deg", "deg"), ("_rad", "rad"), ("_ns", "ns"),
                 ("_ms", "ms"), ("_hz", "Hz"), ("_m", "m"), ("_s", "s"))
_NAMED_UNITS = {"latitude": "deg", "longitude": "deg", "altitude": "m"}


class PlotError(ValueError):
    """A name that does not parse or names nothing in the file (the message says what there is)."""


@dataclass(frozen=True)
class FieldSpec:
    """One parsed name: ``topic`` (full), ``name_filter`` (the ``[NAME]`` or None), ``path`` of (key, indices),
    ``sysid``/``compid`` (the ``@`` part, or None)."""

    text: str
    topic: str
    name_filter: str | None
    path: tuple[tuple[str, tuple[int, ...]], ...]
    sysid: int | None = None
    compid: int | None = None

    @property
    def field(self) -> str:
        return self.text.split(".", 1)[1].split("@", 1)[0] if "." in self.text else ""


@dataclass(frozen=True)
class Series:
    """One plotted line: ``t_s`` (s since the first message read) and ``values`` (NaN: a null), shape (N,)."""

    label: str
    unit: str
    t_s: np.ndarray
    values: np.ndarray


@dataclass(frozen=True)
class Span:
    """The vehicle in one mode from ``t0_s`` to ``t1_s`` (``label``: ``AUTO.LOITER``, ``… armed``)."""

    t0_s: float
    t1_s: float
    label: str


@dataclass(frozen=True)
class Mark:
    """A ground-station event at ``t_s`` (``arm ACCEPTED``, ``gust``, ``law tsta``, ``objective``)."""

    t_s: float
    label: str


@dataclass
class PlotData:
    """Everything one ``gcs plot`` draws, and what reading the file recovered (``recovered`` text, or None)."""

    series: list[Series] = field(default_factory=list)
    modes: list[Span] = field(default_factory=list)
    events: list[Mark] = field(default_factory=list)
    recovered: str | None = None


def parse_spec(text: str) -> FieldSpec:
    """``ATTITUDE.roll``, ``/gcs/pose.pose.position.x``, ``DEBUG_FLOAT_ARRAY[CTL].data[0]`` -> FieldSpec.

    Raises:
        PlotError: not of the form TOPIC.FIELD.
    """
    m = _SPEC.match(text.strip())
    if m is None:
        raise PlotError(f"{text!r} is not TOPIC.FIELD (e.g. ATTITUDE.roll, /gcs/hover_score.rms_3d_m, "
                        "DEBUG_FLOAT_ARRAY[CTL].data[0])")
    path = []
    for seg in m.group("field").split("."):
        s = _SEGMENT.match(seg)
        if s is None:
            raise PlotError(f"{text!r}: {seg!r} is not a field name (letters, digits, _, then [i] indices)")
        path.append((s.group("key"), tuple(int(i) for i in re.findall(r"\d+", s.group("idx")))))
    topic = m.group("topic")
    sysid, compid = (None if m.group(g) is None else int(m.group(g)) for g in ("sysid", "compid"))
    return FieldSpec(text.strip(), topic if topic.startswith("/") else RX_PREFIX + topic, m.group("name"),
                     tuple(path), sysid, compid)


def _get(obj: Any, path: tuple[tuple[str, tuple[int, ...]], ...]) -> tuple[bool, float]:
    """(found, value) of ``path`` in a JSON object: a number as float, ``null`` as NaN; (False, NaN) if absent or
    not a number."""
    for key, idx in path:
        if not isinstance(obj, dict) or key not in obj:
            return False, math.nan
        obj = obj[key]
        for i in idx:
            if not isinstance(obj, list) or i >= len(obj):
                return False, math.nan
            obj = obj[i]
    if obj is None:
        return True, math.nan
    if isinstance(obj, (int, float)):
        return True, float(obj)
    return False, math.nan


def field_names(obj: Any, prefix: str = "") -> list[str]:
    """The numeric leaves of a JSON object as names (``roll``, ``data[0..57]`` for a whole array, ``pose.position.x``);
    the recorder's ``_sysid``/``_compid``/``_seq`` left out."""
    out: list[str] = []
    if not isinstance(obj, dict):
        return out
    for key, value in obj.items():
        if key.startswith("_"):
            continue
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            out += field_names(value, name + ".")
        elif isinstance(value, list):
            if value and all(v is None or isinstance(v, (int, float)) for v in value):
                out.append(f"{name}[0..{len(value) - 1}]" if len(value) > 1 else f"{name}[0]")
        elif value is None or isinstance(value, (int, float)) and not isinstance(value, bool):
            out.append(name)
    return out


def unit_of(spec: FieldSpec) -> str:
    """The unit of the spec's field: the MAVLink XML's for a MAVLink topic, else its name's suffix."""
    for prefix in (RX_PREFIX, TX_PREFIX):
        cls = _CLASSES.get(spec.topic.removeprefix(prefix)) if spec.topic.startswith(prefix) else None
        if cls is not None and len(spec.path) == 1:
            return str((getattr(cls, "fieldunits_by_name", {}) or {}).get(spec.path[0][0], ""))
    leaf = spec.path[-1][0]
    if leaf in _NAMED_UNITS:
        return _NAMED_UNITS[leaf]
    if spec.topic.endswith("pose") and leaf in "xyz" and any(k == "position" for k, _ in spec.path):
        return "m"
    return next((unit for suffix, unit in _SUFFIX_UNITS if leaf.endswith(suffix)), "")


def _short(items: list[str], limit: int = 40) -> str:
    head = ", ".join(items[:limit])
    return head + (f", … ({len(items) - limit} more)" if len(items) > limit else "")


def _pick_sources(spec: FieldSpec, msgs: TopicMessages, vehicle_sysid: int | None) -> TopicMessages:
    """The messages of the sender ``spec`` names (``@``), else of the vehicle's system (when they carry _sysid)."""
    senders = Counter((o.get("_sysid"), o.get("_compid")) for _l, _p, o in msgs)
    if spec.sysid is not None:
        out = [m for m in msgs if m[2].get("_sysid") == spec.sysid
               and (spec.compid is None or m[2].get("_compid") == spec.compid)]
        if not out:
            have = sorted(f"{s}:{c}" for s, c in senders if s is not None)
            raise PlotError(f"{spec.text}: nothing on {spec.topic} from {spec.sysid}"
                            f"{'' if spec.compid is None else f':{spec.compid}'}; senders: {_short(have) or '(none)'}")
        return out
    if all(s is None for s, _c in senders):
        return msgs
    systems = Counter({s: 0 for s, _c in senders})
    for (s, _c), n in senders.items():
        systems[s] += n
    sysid = vehicle_sysid if vehicle_sysid in systems else systems.most_common(1)[0][0]
    return [m for m in msgs if m[2].get("_sysid") == sysid]


def extract(spec: FieldSpec, msgs: TopicMessages, t0_ns: int, vehicle_sysid: int | None = None) -> list[Series]:
    """The spec's series from its topic's messages: of the sender it names, else of the vehicle's system
    (``vehicle_sysid``, else the topic's most frequent), one per component when there are several.

    Raises:
        PlotError: no message has the field (or none passes the ``[NAME]`` filter or is from the ``@`` sender): the
            message lists what there is.
    """
    msgs = _pick_sources(spec, msgs, vehicle_sysid)
    if spec.name_filter is not None:
        names = sorted({str(o.get("name")) for _l, _p, o in msgs if "name" in o})
        msgs = [m for m in msgs if m[2].get("name") == spec.name_filter]
        if not msgs:
            raise PlotError(f"{spec.text}: no {spec.topic} message is named {spec.name_filter!r}; names: "
                            f"{_short(names) or '(none: it has no name field)'}")
    groups: dict[tuple[Any, Any], tuple[list[int], list[float]]] = {}
    for log_ns, _pub, obj in msgs:
        found, value = _get(obj, spec.path)
        if found:
            ts, vs = groups.setdefault((obj.get("_sysid"), obj.get("_compid")), ([], []))
            ts.append(log_ns)
            vs.append(value)
    if not groups:
        raise PlotError(f"{spec.text}: {spec.topic} has no numeric field {spec.field!r}; its fields: "
                        f"{_short(field_names(msgs[0][2]))}")
    unit = unit_of(spec)
    out = []
    for (sysid, compid), (ts, vs) in sorted(groups.items(), key=lambda g: (str(g[0][0]), str(g[0][1]))):
        label = spec.text if len(groups) == 1 or sysid is None else f"{spec.text}@{sysid}:{compid}"
        out.append(Series(label, unit, (np.array(ts, dtype=np.int64) - t0_ns) / 1e9, np.array(vs, dtype=float)))
    return out


def _is_autopilot(o: dict[str, Any]) -> bool:
    return (o.get("_compid") == mav.MAV_COMP_ID_AUTOPILOT1 and o.get("type") != mav.MAV_TYPE_GCS
            and o.get("autopilot") != mav.MAV_AUTOPILOT_INVALID)


def vehicle_sysid(heartbeats: TopicMessages) -> int | None:
    """The system that sent the most autopilot HEARTBEATs (compid 1, not a GCS; the first of equals): the vehicle,
    not a one-off forged or stray one."""
    counts = Counter(o.get("_sysid") for _l, _p, o in heartbeats if _is_autopilot(o))
    return counts.most_common(1)[0][0] if counts else None


def mode_spans(heartbeats: TopicMessages, t0_ns: int) -> list[Span]:
    """The vehicle's modes from its autopilot's HEARTBEATs (compid 1, not a GCS, ``vehicle_sysid``'s system), named
    as the client names them (PX4 custom mode; ``armed`` from base_mode): a span per (custom_mode, base_mode) change."""
    spans: list[Span] = []
    last: tuple[int, int] | None = None
    start = end = 0.0
    label = ""
    sysid = vehicle_sysid(heartbeats)
    for log_ns, _pub, o in heartbeats:
        if not _is_autopilot(o) or o.get("_sysid") != sysid:
            continue
        t = (log_ns - t0_ns) / 1e9
        key = (int(o.get("custom_mode") or 0), int(o.get("base_mode") or 0))
        if key != last:
            if last is not None:
                spans.append(Span(start, t, label))
            base = key[1]
            mode = px4_mode_name(key[0]) if base & mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED else f"base {base}"
            label = mode + (" armed" if base & mav.MAV_MODE_FLAG_SAFETY_ARMED else "")
            last, start = key, t
        end = t
    if last is not None:
        spans.append(Span(start, end, label))
    return spans


def _command_name(code: Any) -> str:
    entry = mav.enums["MAV_CMD"].get(code) if isinstance(code, int) else None
    return entry.name.removeprefix("MAV_CMD_") if entry is not None else str(code)


def event_marks(events: TopicMessages, t0_ns: int) -> list[Mark]:
    """``/gcs/events`` as marks: commands by name and result, gusts, law switches, objectives."""
    out = []
    for log_ns, _pub, o in events:
        kind, data = str(o.get("kind", "?")), o.get("data") or {}
        if kind == "command":
            label = f"{_command_name(data.get('command'))} {data.get('result', '')}".strip()
        elif kind == "law":
            label = f"law {data.get('law', '?')}"
        else:
            label = kind
        out.append(Mark((log_ns - t0_ns) / 1e9, label))
    return out


def load(path: str | PathLike[str], specs: list[FieldSpec]) -> PlotData:
    """Read what ``specs`` need from the recording (and its HEARTBEATs and events) into PlotData.

    Raises:
        PlotError: a topic the file does not have (the message lists those it has), or a field it lacks.
        gcs.recorder.reader.RecordingReadError: not an MCAP file. OSError: cannot be opened.
    """
    wanted = {s.topic for s in specs} | {HEARTBEAT_TOPIC, EVENTS_TOPIC}
    seen: set[str] = set()

    def pick(topic: str) -> bool:
        seen.add(topic)
        return topic in wanted

    rec = read_filtered(path, topics=pick)
    for s in specs:
        if s.topic not in rec.topics:
            have = sorted(t.removeprefix(RX_PREFIX) for t in seen if t != RAW_TOPIC)
            raise PlotError(f"{s.text}: no topic {s.topic} in {path}; it has: {_short(have, 60)}")
    t0_ns = min(m[0][0] for m in rec.topics.values() if m)
    data = PlotData()
    vehicle = vehicle_sysid(rec.topics.get(HEARTBEAT_TOPIC, []))
    for s in specs:
        data.series += extract(s, rec.topics[s.topic], t0_ns, vehicle)
    data.modes = mode_spans(rec.topics.get(HEARTBEAT_TOPIC, []), t0_ns)
    data.events = event_marks(rec.topics.get(EVENTS_TOPIC, []), t0_ns)
    if rec.recovered or rec.skipped:
        what = [f"read {rec.bytes_read:,} of {rec.file_bytes:,} bytes ({rec.messages:,} messages)"] \
            if rec.recovered else []
        what += [f"{n} undecodable {t} messages skipped" for t, n in sorted(rec.skipped.items())]
        data.recovered = ("truncated or damaged file: " if rec.recovered else "") + "; ".join(what)
    return data
