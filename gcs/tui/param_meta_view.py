"""What the params screen shows of a parameter's metadata (pure, no Textual): its columns, the details line under
the table, the default marking, and the check of a typed value before anything is sent.

Metadata comes from ``gcs.client.metadata`` (PX4's parameter JSON); a parameter without any still shows and is
still checked as before (a finite number; a whole number for integer types). Floats are compared with the
default in float32, the precision the value travels in, so 0.7 read back as 0.699999988 is not "changed".
"""

from __future__ import annotations

import math
import struct

from gcs.tui.models import parse_number
from link.component_metadata import ParamMeta
from link.dialect import mav

#: MAV_PARAM_TYPE values that hold floats.
FLOAT_TYPES = (mav.MAV_PARAM_TYPE_REAL32, mav.MAV_PARAM_TYPE_REAL64)
#: the mark of a value that differs from its default
CHANGED = "*"


def type_name(ptype: int | None) -> str:
    if ptype is None:
        return "?"
    entry = mav.enums["MAV_PARAM_TYPE"].get(ptype)
    return entry.name.removeprefix("MAV_PARAM_TYPE_") if entry is not None else str(ptype)


def _f32(x: float) -> float:
    try:
        return float(struct.unpack("<f", struct.pack("<f", x))[0])
    except OverflowError:
        return x


def is_float(ptype: int | None, meta: ParamMeta | None) -> bool:
    if ptype is None:
        return meta is None or not meta.is_integer
    return ptype in FLOAT_TYPES


def number_text(value: float, ptype: int | None, meta: ParamMeta | None = None) -> str:
    if not is_float(ptype, meta):
        return str(int(value))
    if meta is not None and meta.decimal_places is not None and math.isfinite(value):
        text = f"{value:.{min(meta.decimal_places, 7)}f}"  # the file's decimal places, unless they hide the value
        if abs(float(text) - value) <= 1e-6 * max(1.0, abs(value)):
            return text
    return f"{value:g}"


def value_text(value: float, ptype: int | None, meta: ParamMeta | None = None) -> str:
    """The value, with an enumeration's name (``2 ASTRL``)."""
    text = number_text(value, ptype, meta)
    name = meta.value_name(value) if meta is not None else None
    return f"{text} {name}" if name else text


def differs(value: float, ptype: int | None, meta: ParamMeta | None) -> bool:
    """True if the metadata gives a default and the value is not it (in float32 for floats)."""
    if meta is None or meta.default is None:
        return False
    if is_float(ptype, meta):
        return _f32(value) != _f32(meta.default)
    return value != meta.default


def default_text(ptype: int | None, meta: ParamMeta | None) -> str:
    if meta is None or meta.default is None:
        return ""
    return value_text(meta.default, ptype, meta)


def range_text(meta: ParamMeta | None) -> str:
    if meta is None:
        return ""
    if meta.values:
        return f"{len(meta.values)} values"
    return meta.range_text()


def details(name: str, meta: ParamMeta | None, reason: str = "") -> str:
    """The line under the table for the highlighted row: description, unit, range, default, enumeration."""
    if meta is None:
        return f"{name}: no metadata" + (f" ({reason})" if reason else "")
    parts = [f"{name}: {meta.short_desc or '(no description)'}"]
    if meta.units:
        parts.append(f"unit {meta.units}")
    if meta.range_text():
        parts.append(f"range {meta.range_text()}")
    if meta.default is not None:
        parts.append(f"default {meta.default:g}")
    if meta.values:
        parts.append("values " + ", ".join(f"{v:g} {d}" for v, d in meta.values))
    if meta.bitmask:
        parts.append("bits " + ", ".join(f"{i} {d}" for i, d in meta.bitmask))
    if meta.reboot_required:
        parts.append("reboot required")
    text = "; ".join(parts)
    if meta.long_desc:
        text += " — " + " ".join(meta.long_desc.split())
    return text


def parse_value(text: str, ptype: int | None, meta: ParamMeta | None = None, name: str = "value") -> float:
    """Form text -> the value to send. Raises ValueError (one line) for non-numbers, NaN/inf, fractions for
    integer types, and with metadata for values outside [min, max] or not among an enumeration's values; an
    enumeration also takes a value's name (any case, or a unique prefix)."""
    if meta is not None:
        value = meta.parse(text)
    else:
        value = parse_number(text, "value")
    if not is_float(ptype, meta) and not value.is_integer():
        raise ValueError(f"{name}: {type_name(ptype)} takes a whole number, got {text.strip()!r}")
    return value
