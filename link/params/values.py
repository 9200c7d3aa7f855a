"""Parameter values on the wire (PX4 bytewise integers), specs and events of the param microservice."""

from __future__ import annotations

import logging
import math
import struct
from dataclasses import dataclass

from link.dialect import mav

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
    """param_id as pymavlink gives it (str or bytes, maybe NUL padded) -> name: exactly the characters before the
    first NUL (as PX4 compares them; " CTL_LAW" is not CTL_LAW)."""
    if isinstance(raw, bytes):
        raw = raw.decode("ascii", errors="replace")
    return raw.split("\x00", 1)[0]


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
    """One parameter: name (≤ 16 ASCII chars), default, MAV_PARAM_TYPE, inclusive [min, max], and what a ground
    station shows of it (``link.component_metadata``): a one-line description, its unit, for an enumeration the
    (value, name) pairs it takes, a group and a longer text.

    Raises:
        ValueError: bad name, unsupported type, min > max, a default the parameter itself would reject, or
            enumeration values it would reject or that repeat.
    """

    name: str
    default: float
    type: int = REAL32
    min: float = -math.inf
    max: float = math.inf
    description: str = ""
    units: str = ""
    values: tuple[tuple[int, str], ...] = ()  # an enumeration: (value, name)
    group: str = ""
    long_desc: str = ""

    def __post_init__(self) -> None:
        _check_name(self.name)
        if self.type not in SUPPORTED_TYPES:
            raise ValueError(f"{self.name}: unsupported parameter type {self.type}")
        if not self.min <= self.max:
            raise ValueError(f"{self.name}: min {self.min} > max {self.max}")
        _, reason = _check(self, self.default)
        if reason:
            raise ValueError(f"{self.name}: default {self.default!r} {reason}")
        for value, _ in self.values:
            if _check(self, value)[1]:
                raise ValueError(f"{self.name}: enumeration value {value!r} {_check(self, value)[1]}")
        if len({v for v, _ in self.values}) != len(self.values):
            raise ValueError(f"{self.name}: enumeration values repeat")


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
    """Client event: PARAM_ERROR from the target (index −1 when it names the parameter by id).

    ``answers_read``: the error can answer a read of ours that was pending (a read fails only as
    DOES_NOT_EXIST, PERMISSION_DENIED or COMPONENT_NOT_FOUND); False for a set's refusal (out of range, read
    only), which a retried PARAM_SET can bring in after a read of the same name was sent."""

    name: str
    index: int
    error: int
    answers_read: bool = False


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
