"""MAVLink parameter microservice: a sans-IO server (the vehicle) and client (the ground station).

Both sides are state machines: ``handle(frame, now_s)`` for each decoded frame, ``poll(now_s)`` for
timers, each returning an ``Output``. Parameter indices follow the order of the specs, 0..count−1.

Integer parameters travel **bytewise** (PX4 identity, MAVLINK_CLIENTS.md §3E): the 4 bytes of
``param_value`` are the little-endian integer, so INT32 4001 is the float 5.6e-42 on the wire.
Limitation: an integer whose bytes form a *signalling* NaN (INT32 −8388607..−4194305 and
2139095041..2143289343) cannot be carried, because CPython quiets such NaNs when a float32 becomes a
Python float; ``encode_value`` raises ``ValueError`` for them.

Server rejections (DESIGN.md, "Bad input"): NaN, ±inf, values outside [min, max] or the type's range,
non-integers for integer types and any type other than the parameter's own get PARAM_ERROR, then PARAM_VALUE with
the unchanged value.
"""

from __future__ import annotations

import logging
import math
import struct
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

from link.codec import Frame
from link.dialect import MAVLinkMessage, mav
from link.service import Output, addressed_to_us

log = logging.getLogger(__name__)

REAL32 = mav.MAV_PARAM_TYPE_REAL32
INT32 = mav.MAV_PARAM_TYPE_INT32

#: Integer types: (struct format, lowest, highest). Bytes beyond the integer's size are zero.
_INT_TYPES: dict[int, tuple[str, int, int]] = {
    mav.MAV_PARAM_TYPE_UINT8: ("<B", 0, 2**8 - 1),
    mav.MAV_PARAM_TYPE_INT8: ("<b", -(2**7), 2**7 - 1),
    mav.MAV_PARAM_TYPE_UINT16: ("<H", 0, 2**16 - 1),
    mav.MAV_PARAM_TYPE_INT16: ("<h", -(2**15), 2**15 - 1),
    mav.MAV_PARAM_TYPE_UINT32: ("<I", 0, 2**32 - 1),
    mav.MAV_PARAM_TYPE_INT32: ("<i", -(2**31), 2**31 - 1),
}
SUPPORTED_TYPES = frozenset({REAL32, *_INT_TYPES})

ERR_DOES_NOT_EXIST = mav.MAV_PARAM_ERROR_DOES_NOT_EXIST
ERR_VALUE_OUT_OF_RANGE = mav.MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE
#: Newer dialects define TYPE_MISMATCH; ours (pymavlink common) does not, so fall back to OUT_OF_RANGE.
ERR_TYPE_MISMATCH = getattr(mav, "MAV_PARAM_ERROR_TYPE_MISMATCH", ERR_VALUE_OUT_OF_RANGE)

MAX_NAME_LEN = 16


# ----------------------------------------------------------------------------------------- wire values

def _f32(x: float) -> float:
    try:
        return float(struct.unpack("<f", struct.pack("<f", x))[0])
    except OverflowError as exc:
        raise ValueError(f"{x!r} is outside the float32 range") from exc


def _f32_bound(x: float) -> float:
    """A [min, max] bound in float32; bounds beyond the float32 range become ±inf."""
    try:
        return _f32(x)
    except ValueError:
        return math.copysign(math.inf, x)


def encode_value(value: float, ptype: int) -> float:
    """Value -> PARAM_VALUE/PARAM_SET ``param_value``: REAL32 rounded to float32, integers bytewise.

    Raises:
        ValueError: unsupported type, non-integer or out-of-range integer, float beyond float32, or an
            integer whose bytes are a signalling NaN (see the module docstring).
    """
    if ptype == REAL32:
        return _f32(float(value))
    if ptype not in _INT_TYPES:
        raise ValueError(f"unsupported parameter type {ptype}")
    fmt, lo, hi = _INT_TYPES[ptype]
    if not math.isfinite(value) or value != int(value):
        raise ValueError(f"{value!r} is not an integer")
    if not lo <= int(value) <= hi:
        raise ValueError(f"{int(value)} is outside [{lo}, {hi}] of type {ptype}")
    raw = struct.pack(fmt, int(value)).ljust(4, b"\0")
    wire = float(struct.unpack("<f", raw)[0])
    if struct.pack("<f", wire) != raw:
        raise ValueError(f"{int(value)} is a signalling-NaN bit pattern; it cannot be carried bytewise")
    return wire


def decode_value(wire: float, ptype: int) -> float:
    """``param_value`` -> value; the inverse of :func:`encode_value`. Integers come back as whole floats.

    Raises:
        ValueError: unsupported type, or a wire value beyond float32.
    """
    if ptype == REAL32:
        return _f32(wire)
    if ptype not in _INT_TYPES:
        raise ValueError(f"unsupported parameter type {ptype}")
    fmt = _INT_TYPES[ptype][0]
    try:
        raw = struct.pack("<f", wire)
    except OverflowError as exc:
        raise ValueError(f"{wire!r} is outside the float32 range") from exc
    return float(struct.unpack(fmt, raw[: struct.calcsize(fmt)])[0])


def _param_id(raw: str | bytes) -> str:
    """param_id as pymavlink gives it (str or bytes, maybe NUL padded) -> name."""
    if isinstance(raw, bytes):
        raw = raw.decode("ascii", errors="replace")
    return raw.split("\x00", 1)[0].strip()


def _id_bytes(name: str) -> bytes:
    return name.encode("ascii", errors="replace")[:MAX_NAME_LEN]


def _check_name(name: str) -> None:
    if not name or len(name) > MAX_NAME_LEN or not name.isascii() or "\x00" in name:
        raise ValueError(f"parameter name must be 1..{MAX_NAME_LEN} ASCII characters, got {name!r}")


def _error_name(error: int) -> str:
    entry = mav.enums["MAV_PARAM_ERROR"].get(error)
    return entry.name if entry is not None else f"MAV_PARAM_ERROR {error}"


# ----------------------------------------------------------------------------------------- specs, events

@dataclass(frozen=True)
class ParamSpec:
    """One parameter: name (≤ 16 ASCII chars), default, MAV_PARAM_TYPE, inclusive [min, max].

    Raises:
        ValueError: bad name, unsupported type, min > max, or a default the parameter itself would reject.
    """

    name: str
    default: float
    type: int = REAL32
    min: float = -math.inf
    max: float = math.inf
    description: str = ""

    def __post_init__(self) -> None:
        _check_name(self.name)
        if self.type not in SUPPORTED_TYPES:
            raise ValueError(f"{self.name}: unsupported parameter type {self.type}")
        if not self.min <= self.max:
            raise ValueError(f"{self.name}: min {self.min} > max {self.max}")
        _, reason = _check(self, self.default)
        if reason:
            raise ValueError(f"{self.name}: default {self.default!r} {reason}")


def _check(spec: ParamSpec, value: float) -> tuple[float, str]:
    """(value as stored, "") or (value, reason for rejecting it)."""
    if not math.isfinite(value):
        return value, "is not finite"
    if spec.type == REAL32:
        try:
            v = _f32(value)
        except ValueError:
            return value, "is outside the float32 range"
        if not _f32_bound(spec.min) <= v <= _f32_bound(spec.max):
            return value, f"is outside [{spec.min}, {spec.max}]"
        return v, ""
    if value != int(value):
        return value, "is not an integer"
    _, lo, hi = _INT_TYPES[spec.type]
    if not max(spec.min, lo) <= value <= min(spec.max, hi):
        return value, f"is outside [{max(spec.min, lo)}, {min(spec.max, hi)}]"
    try:
        encode_value(value, spec.type)
    except ValueError as exc:
        return value, str(exc)
    return float(value), ""


@dataclass(frozen=True)
class ParamChanged:
    """Server event: a parameter took a new value (from PARAM_SET or ``ParamServer.set``)."""

    name: str
    old: float
    new: float


@dataclass(frozen=True)
class ParamRejected:
    """Server event: a PARAM_SET was refused; ``value`` is as decoded from the wire."""

    name: str
    value: float
    reason: str


@dataclass(frozen=True)
class ParamValue:
    """Client event: one PARAM_VALUE from the target, decoded."""

    name: str
    value: float
    type: int
    index: int
    count: int


@dataclass(frozen=True)
class ParamSetDone:
    """Client event: a set finished; ok=False with the PARAM_ERROR's name as ``reason``."""

    name: str
    value: float
    ok: bool
    reason: str = ""


@dataclass(frozen=True)
class ParamError:
    """Client event: PARAM_ERROR from the target (index −1 when it names the parameter by id)."""

    name: str
    index: int
    error: int


@dataclass(frozen=True)
class ParamListDone:
    """Client event: every index 0..count−1 of a list request arrived; values in index order."""

    values: dict[str, float]


@dataclass(frozen=True)
class ParamTimeout:
    """Client event: no answer after all retries.

    operation: "list" (name ""), "read", "read_index" (name "#<index>") or "set".
    """

    name: str
    operation: str


# ----------------------------------------------------------------------------------------- server

class ParamServer:
    """The vehicle's parameter table and its PARAM_* protocol.

    Args:
        specs: the parameters, in index order; names must be unique.
        sysid, compid: our identity, for addressing.
    """

    #: PARAM_VALUEs sent per ``poll`` while answering PARAM_REQUEST_LIST.
    LIST_BATCH = 20

    def __init__(self, specs: Sequence[ParamSpec], *, sysid: int, compid: int) -> None:
        self._specs = tuple(specs)
        self._index = {s.name: i for i, s in enumerate(self._specs)}
        if len(self._index) != len(self._specs):
            raise ValueError("parameter names must be unique")
        self._values = {s.name: _check(s, s.default)[0] for s in self._specs}
        self.sysid, self.compid = sysid, compid
        self._list_queue: list[int] = []
        self._handlers: dict[str, Callable[[Frame], Output]] = {
            "PARAM_REQUEST_LIST": self._on_request_list,
            "PARAM_REQUEST_READ": self._on_request_read,
            "PARAM_SET": self._on_set,
        }

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(s.name for s in self._specs)

    @property
    def count(self) -> int:
        return len(self._specs)

    def get(self, name: str) -> float:
        """Current value. Raises KeyError for an unknown name."""
        return self._values[name]

    def set(self, name: str, value: float) -> Output:
        """Local change, validated like PARAM_SET; broadcasts PARAM_VALUE.

        Raises:
            KeyError: unknown name.
            ValueError: a value PARAM_SET would reject.
        """
        spec = self._specs[self._index[name]]
        v, reason = _check(spec, value)
        if reason:
            raise ValueError(f"{name}: {value!r} {reason}")
        return self._store(spec, v)

    def handle(self, frame: Frame, now_s: float) -> Output:
        handler = self._handlers.get(frame.name)
        msg = frame.msg
        if handler is None or not addressed_to_us(msg.target_system, msg.target_component,
                                                  self.sysid, self.compid):
            return Output()
        return handler(frame)

    def poll(self, now_s: float) -> Output:
        batch, self._list_queue = self._list_queue[: self.LIST_BATCH], self._list_queue[self.LIST_BATCH:]
        return Output(messages=[self._value_msg(i) for i in batch])

    # -- handlers

    def _on_request_list(self, frame: Frame) -> Output:
        self._list_queue = list(range(self.count))  # a new request restarts the list
        return Output()

    def _on_request_read(self, frame: Frame) -> Output:
        msg = frame.msg
        name = _param_id(msg.param_id)
        index = msg.param_index if msg.param_index >= 0 else self._index.get(name, -1)
        if not 0 <= index < self.count:
            return Output(messages=[self._error_msg(frame, name, msg.param_index, ERR_DOES_NOT_EXIST)])
        return Output(messages=[self._value_msg(index)])

    def _on_set(self, frame: Frame) -> Output:
        msg = frame.msg
        name = _param_id(msg.param_id)
        if name not in self._index:
            return Output(messages=[self._error_msg(frame, name, -1, ERR_DOES_NOT_EXIST)])
        index = self._index[name]
        spec = self._specs[index]
        wire, ptype = float(msg.param_value), int(msg.param_type)
        if ptype != spec.type:  # PX4 refuses any type mismatch ("param types mismatch")
            return self._reject(frame, index, wire, f"type {ptype} does not match type {spec.type}",
                                ERR_TYPE_MISMATCH)
        value, reason = _check(spec, decode_value(wire, ptype))
        if reason:
            return self._reject(frame, index, value, f"{value!r} {reason}", ERR_VALUE_OUT_OF_RANGE)
        return self._store(spec, value)

    # -- helpers

    def _store(self, spec: ParamSpec, value: float) -> Output:
        old = self._values[spec.name]
        self._values[spec.name] = value
        out = Output(messages=[self._value_msg(self._index[spec.name])])
        if value != old:
            out.events.append(ParamChanged(spec.name, old, value))
        return out

    def _reject(self, frame: Frame, index: int, value: float, reason: str, error: int) -> Output:
        name = self._specs[index].name
        log.info("PARAM_SET %s from %d/%d rejected: %s", name, frame.src_system, frame.src_component, reason)
        return Output(messages=[self._error_msg(frame, name, index, error), self._value_msg(index)],
                      events=[ParamRejected(name, value, reason)])

    def _value_msg(self, index: int) -> MAVLinkMessage:
        spec = self._specs[index]
        wire = encode_value(self._values[spec.name], spec.type)
        return mav.MAVLink_param_value_message(_id_bytes(spec.name), wire, spec.type, self.count, index)

    @staticmethod
    def _error_msg(frame: Frame, name: str, index: int, error: int) -> MAVLinkMessage:
        return mav.MAVLink_param_error_message(frame.src_system, frame.src_component, _id_bytes(name),
                                               max(-1, min(index, 32767)), error)


# ----------------------------------------------------------------------------------------- client

@dataclass
class _Pending:
    messages: list[MAVLinkMessage]  # what to resend on timeout
    deadline_s: float
    tries_left: int
    value: float = math.nan  # sets only: the value (as encoded then decoded) and type we wait for
    ptype: int = REAL32


@dataclass
class _ListState:
    pending: _Pending
    count: int | None = None  # param_count, once the first PARAM_VALUE told us
    names: dict[int, str] = field(default_factory=dict)  # index -> name received so far


class ParamClient:
    """The ground station's side: list, read and set the target's parameters, with retries.

    Args:
        sysid, compid: our identity (PARAM_ERROR must be addressed to us).
        target_system, target_component: the parameter server (component 0: any of that system).
        timeout_s: time without an answer before a resend.
        retries: resends before ``ParamTimeout``.
    """

    def __init__(self, *, sysid: int, compid: int, target_system: int, target_component: int,
                 timeout_s: float = 1.0, retries: int = 3) -> None:
        self.sysid, self.compid = sysid, compid
        self.target_system, self.target_component = target_system, target_component
        self.timeout_s, self.retries = timeout_s, retries
        self.values: dict[str, float] = {}
        self.types: dict[str, int] = {}
        self._list: _ListState | None = None
        self._reads: dict[str, _Pending] = {}
        self._index_reads: dict[int, _Pending] = {}
        self._sets: dict[str, _Pending] = {}
        self._handlers: dict[str, Callable[[Frame, float], Output]] = {
            "PARAM_VALUE": self._on_value, "PARAM_ERROR": self._on_error}

    def request_list(self, now_s: float) -> Output:
        msg = mav.MAVLink_param_request_list_message(self.target_system, self.target_component)
        self._list = _ListState(_Pending([msg], now_s + self.timeout_s, self.retries))
        return Output(messages=[msg])

    def read(self, name: str, now_s: float) -> Output:
        """PARAM_REQUEST_READ by name. Raises ValueError for a name that is not 1..16 ASCII characters."""
        _check_name(name)
        msg = self._read_msg(name, -1)
        self._reads[name] = _Pending([msg], now_s + self.timeout_s, self.retries)
        return Output(messages=[msg])

    def read_index(self, index: int, now_s: float) -> Output:
        msg = self._read_msg("", index)
        self._index_reads[index] = _Pending([msg], now_s + self.timeout_s, self.retries)
        return Output(messages=[msg])

    def set(self, name: str, value: float, ptype: int, now_s: float) -> Output:
        """PARAM_SET. Raises ValueError for a bad name or a value ``ptype`` cannot carry (encode_value)."""
        _check_name(name)
        wire = encode_value(value, ptype)
        msg = mav.MAVLink_param_set_message(self.target_system, self.target_component, _id_bytes(name),
                                            wire, ptype)
        self._sets[name] = _Pending([msg], now_s + self.timeout_s, self.retries,
                                    value=decode_value(wire, ptype), ptype=ptype)
        return Output(messages=[msg])

    def handle(self, frame: Frame, now_s: float) -> Output:
        handler = self._handlers.get(frame.name)
        if handler is None or frame.src_system != self.target_system or (
                self.target_component != 0 and frame.src_component != self.target_component):
            return Output()
        return handler(frame, now_s)

    def poll(self, now_s: float) -> Output:
        out = Output()
        for table, op, label in ((self._reads, "read", str), (self._index_reads, "read_index", "#{}".format),
                                 (self._sets, "set", str)):
            for key, p in list(table.items()):
                if now_s >= p.deadline_s and not self._retry(p, now_s, out):
                    del table[key]
                    out.events.append(ParamTimeout(label(key), op))
        lst = self._list
        if lst is not None and now_s >= lst.pending.deadline_s:
            if lst.count is not None:  # ask for the missing ones by index
                lst.pending.messages = [self._read_msg("", i) for i in range(lst.count) if i not in lst.names]
            if not self._retry(lst.pending, now_s, out):
                self._list = None
                out.events.append(ParamTimeout("", "list"))
        return out

    # -- handlers

    def _on_value(self, frame: Frame, now_s: float) -> Output:
        msg = frame.msg
        name, ptype = _param_id(msg.param_id), int(msg.param_type)
        index, count = int(msg.param_index), int(msg.param_count)
        try:
            value = decode_value(float(msg.param_value), ptype)
        except ValueError:  # a type we do not decode (e.g. REAL64): keep the raw wire float
            value = float(msg.param_value)
        self.values[name], self.types[name] = value, ptype
        out = Output(events=[ParamValue(name, value, ptype, index, count)])
        self._reads.pop(name, None)
        self._index_reads.pop(index, None)
        pending_set = self._sets.get(name)
        if pending_set is not None and ptype == pending_set.ptype and value == pending_set.value:
            del self._sets[name]
            out.events.append(ParamSetDone(name, value, ok=True))
        lst = self._list
        if lst is not None and 0 <= index < count:
            lst.count = count
            lst.names[index] = name
            lst.pending.deadline_s = now_s + self.timeout_s  # progress: restart the timer
            if all(i in lst.names for i in range(count)):
                self._list = None
                names = [lst.names[i] for i in range(count)]
                out.events.append(ParamListDone({n: self.values[n] for n in names}))
        return out

    def _on_error(self, frame: Frame, now_s: float) -> Output:
        msg = frame.msg
        if not addressed_to_us(msg.target_system, msg.target_component, self.sysid, self.compid):
            return Output()
        name, index, error = _param_id(msg.param_id), msg.param_index, int(msg.error)
        out = Output(events=[ParamError(name, index, error)])
        if index >= 0:
            self._index_reads.pop(index, None)
        else:
            self._reads.pop(name, None)
        pending_set = self._sets.pop(name, None)
        if pending_set is not None:
            out.events.append(ParamSetDone(name, pending_set.value, ok=False, reason=_error_name(error)))
        return out

    # -- helpers

    def _retry(self, p: _Pending, now_s: float, out: Output) -> bool:
        """Resend ``p`` if it has tries left; False when it is used up."""
        if p.tries_left <= 0:
            return False
        p.tries_left -= 1
        p.deadline_s = now_s + self.timeout_s
        out.messages.extend(p.messages)
        return True

    def _read_msg(self, name: str, index: int) -> MAVLinkMessage:
        return mav.MAVLink_param_request_read_message(self.target_system, self.target_component,
                                                      _id_bytes(name), index)
