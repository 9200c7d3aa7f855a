"""The fields of a MAVLink message as the inspector shows them: every numeric field, array elements as
``field[i]``, units from the MAVLink XML (pymavlink's ``fieldunits_by_name``), enum entry names."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

from link.dialect import MAVLinkMessage, mav


@dataclass(frozen=True)
class FieldValue:
    """A field's last value (float; NaN stays NaN) and unit ("" when the XML gives none); ``enum``: the value's
    name when the field is an enum and the value one of its entries, without the enum's prefix (``ACTIVE`` of
    ``MAV_STATE_ACTIVE``)."""

    name: str
    value: float
    unit: str
    enum: str | None = None


def unit_of(msg_type: type, field_name: str) -> str:
    """The unit of ``field_name`` (``repr_offset_q[2]`` takes its array's) from the MAVLink XML, else ""."""
    units: dict[str, str] = getattr(msg_type, "fieldunits_by_name", {}) or {}
    return units.get(field_name.split("[", 1)[0], "")


def numeric_fields(msg: MAVLinkMessage) -> Iterator[tuple[str, float]]:
    """``(name, value)`` of every numeric field of ``msg`` in the XML's order; array elements as ``name[i]``."""
    for name in msg.get_fieldnames():
        value = getattr(msg, name, None)
        if isinstance(value, (list, tuple)):
            for i, v in enumerate(value):
                if isinstance(v, (int, float)) and not isinstance(v, bool):
                    yield f"{name}[{i}]", float(v)
        elif isinstance(value, (int, float)) and not isinstance(value, bool):
            yield name, float(value)


def field_value(msg: MAVLinkMessage, name: str) -> float | None:
    """The value of field ``name`` (``roll``, ``data[3]``) of ``msg``; None if it has no such numeric field."""
    base, _, rest = name.partition("[")
    value = getattr(msg, base, None) if base in msg.get_fieldnames() else None
    if rest:
        if not rest.endswith("]") or not rest[:-1].isdigit() or not isinstance(value, (list, tuple)):
            return None
        i = int(rest[:-1])
        value = value[i] if i < len(value) else None
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return float(value)
    return None


def _enum_name(msg_type: type, name: str, value: float) -> str | None:
    enum = (getattr(msg_type, "fieldenums_by_name", {}) or {}).get(name)
    if enum is None or not value.is_integer():
        return None
    entry = mav.enums.get(enum, {}).get(int(value))
    if entry is None or entry.name.endswith("_ENUM_END"):
        return None
    return str(entry.name).removeprefix(f"{enum}_")


def fields_of(msg: MAVLinkMessage) -> list[FieldValue]:
    """Every numeric field of ``msg`` with its value, unit and enum name."""
    t = type(msg)
    return [FieldValue(n, v, unit_of(t, n), _enum_name(t, n, v)) for n, v in numeric_fields(msg)]


def summary_text(msg: MAVLinkMessage, width: int = 60) -> str:
    """``roll=0.012 pitch=-0.003 …``: the numeric fields but the timestamps (``time_*``), cut to ``width``."""
    out = " ".join(f"{name}={value:.4g}" for name, value in numeric_fields(msg) if not name.startswith("time_"))
    return out if len(out) <= width else out[:max(width - 1, 0)] + "…"
