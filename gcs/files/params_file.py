"""Parameter files: QGroundControl's ``.params`` and MAVProxy's ``NAME VALUE`` format, read and written.

QGroundControl (``ParameterManager::writeParametersToStream``) writes ``#`` header lines, then one line per
parameter, tab-separated: ``Vehicle-Id  Component-Id  Name  Value  Type`` (Type is MAV_PARAM_TYPE; floats at
full precision, 18 decimals). MAVProxy (``param save``, pymavlink's ``mavparm.save``) writes ``NAME VALUE``
(``%-16.16s %f``), and its ``param load`` takes ``#`` comments anywhere on a line and commas for spaces (Mission
Planner's ``NAME,VALUE``). :func:`parse_params` tells the two apart by their lines, not by the file name.

Every value is checked when read: a finite number, a known MAV_PARAM_TYPE, a whole number in range for an
integer type, names of 1..16 printable characters, no name twice. The first bad line raises
:class:`~gcs.files.errors.FileFormatError` (``PATH:LINE: reason``), so a file is used whole or not at all.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from gcs.files.errors import FileFormatError, read_text, write_text_atomic
from gcs.files.plan import f32_text
from link.dialect import mav
from link.params import MAX_NAME_LEN, REAL32, SUPPORTED_TYPES, encode_value

QGC, MAVPROXY = "qgc", "mavproxy"
#: QGroundControl's column header line (its loader skips every ``#`` line).
QGC_COLUMNS = "# Vehicle-Id Component-Id Name Value Type"


@dataclass(frozen=True)
class ParamEntry:
    """One parameter of a file (or of a vehicle's list, to be written to one).

    ``ptype`` is the MAV_PARAM_TYPE, None when the file does not say (MAVProxy's format); ``compid`` the
    component that owns it (1, the autopilot, when the file does not say); ``line`` the line it was read from
    (0 when it does not come from a file)."""

    name: str
    value: float
    ptype: int | None = None
    compid: int = 1
    sysid: int = 1
    line: int = 0

    @property
    def key(self) -> tuple[int, str]:
        return self.compid, self.name


@dataclass(frozen=True)
class ParamFile:
    """A parsed parameter file: its ``format`` (``"qgc"`` or ``"mavproxy"``) and entries in file order."""

    path: str
    format: str
    entries: tuple[ParamEntry, ...]


def type_name(ptype: int | None) -> str:
    if ptype is None:
        return "?"
    entry = mav.enums["MAV_PARAM_TYPE"].get(ptype)
    return entry.name.removeprefix("MAV_PARAM_TYPE_") if entry is not None else str(ptype)


def is_float_type(ptype: int | None) -> bool:
    return ptype is None or ptype == REAL32


def check_value(value: float, ptype: int | None) -> str | None:
    """Why ``value`` cannot be a parameter of type ``ptype`` (None: it can)."""
    if not math.isfinite(value):
        return f"value {value!r} is not finite"
    if ptype is None:
        try:
            encode_value(value, REAL32)
        except ValueError as exc:
            return str(exc)
        return None
    try:
        encode_value(value, ptype)
    except ValueError as exc:
        return f"{exc} ({type_name(ptype)})"
    return None


# ------------------------------------------------------------------------------------------------- reading

def _check_name(name: str) -> str | None:
    if not name:
        return "empty parameter name"
    if len(name) > MAX_NAME_LEN:
        return f"parameter name {name!r} is longer than {MAX_NAME_LEN} characters"
    if not all(33 <= ord(c) < 127 for c in name):
        return f"parameter name {name!r} has characters other than printable ASCII"
    return None


def _number(text: str) -> float:
    """A value as MAVProxy reads one (``0x`` hex too); ValueError otherwise."""
    t = text.strip()
    if t.lower().startswith(("0x", "-0x")):
        return float(int(t, 16))
    return float(t)


def _is_qgc_line(line: str) -> bool:
    fields = line.split("\t")
    return len(fields) >= 3 and fields[0].strip().isdigit() and fields[1].strip().isdigit()


def _qgc_entry(line: str) -> ParamEntry:
    fields = line.split("\t")
    if len(fields) != 5:
        raise ValueError(f"expected 5 tab-separated fields (Vehicle-Id, Component-Id, Name, Value, Type), "
                         f"got {len(fields)}")
    sys_t, comp_t, name, value_t, type_t = (f.strip() for f in fields)
    try:
        sysid, compid = int(sys_t), int(comp_t)
    except ValueError:
        raise ValueError(f"Vehicle-Id and Component-Id must be integers, got {sys_t!r}, {comp_t!r}") from None
    if not (1 <= sysid <= 255 and 1 <= compid <= 255):
        raise ValueError(f"Vehicle-Id and Component-Id must be 1..255, got {sysid}, {compid}")
    try:
        ptype = int(type_t)
    except ValueError:
        raise ValueError(f"Type must be a MAV_PARAM_TYPE number, got {type_t!r}") from None
    if ptype not in SUPPORTED_TYPES:
        raise ValueError(f"Type {ptype} ({type_name(ptype)}) is not a supported parameter type")
    try:
        value = _number(value_t)
    except ValueError:
        raise ValueError(f"value of {name} is not a number: {value_t!r}") from None
    return ParamEntry(name=name, value=value, ptype=ptype, compid=compid, sysid=sysid)


def _mavproxy_entry(line: str) -> ParamEntry:
    fields = line.replace(",", " ").split()
    if len(fields) != 2:
        raise ValueError(f"expected NAME VALUE, got {len(fields)} fields")
    name, value_t = fields
    try:
        value = _number(value_t)
    except ValueError:
        raise ValueError(f"value of {name} is not a number: {value_t!r}") from None
    return ParamEntry(name=name, value=value)


def parse_params(text: str, path: str | Path = "<text>") -> ParamFile:
    """Parse a QGroundControl or MAVProxy parameter file (autodetected). Raises FileFormatError."""
    lines = text.splitlines()
    body = [(i, ln) for i, ln in enumerate(lines, 1) if ln.strip() and not ln.lstrip().startswith("#")]
    if not body:
        raise FileFormatError(path, None, "no parameters in the file (empty, or only comments)")
    fmt = QGC if (any(QGC_COLUMNS.lower() in ln.lower() for ln in lines) or _is_qgc_line(body[0][1])) \
        else MAVPROXY
    entries: list[ParamEntry] = []
    seen: dict[tuple[int, str], int] = {}
    for n, raw in body:
        line = raw if fmt == QGC else raw.split("#")[0]
        if not line.strip():
            continue
        try:
            e = _qgc_entry(line.rstrip("\r\n")) if fmt == QGC else _mavproxy_entry(line)
            why = _check_name(e.name) or check_value(e.value, e.ptype)
        except ValueError as exc:
            why = str(exc)
        if why is not None:
            raise FileFormatError(path, n, why)
        if e.key in seen:
            raise FileFormatError(path, n, f"{e.name} appears twice (first on line {seen[e.key]})")
        seen[e.key] = n
        entries.append(ParamEntry(e.name, e.value, e.ptype, e.compid, e.sysid, n))
    return ParamFile(str(path), fmt, tuple(entries))


def read_params(path: str | Path) -> ParamFile:
    """Read and parse a parameter file. Raises FileFormatError (unreadable files too)."""
    return parse_params(read_text(path), path)


# ------------------------------------------------------------------------------------------------- writing

def value_text(value: float, ptype: int | None, *, qgc: bool) -> str:
    """A value as written: integers as integers; floats at QGroundControl's full precision (``%.18f``) or,
    for MAVProxy's format, the shortest text that reads back as the same float32 (``0.3``)."""
    if not is_float_type(ptype):
        return str(int(value))
    return f"{value:.18f}" if qgc else f32_text(value)


def format_qgc(entries: Iterable[ParamEntry], *, sysid: int = 1, stack: str = "PX4 Pro",
               vehicle: str = "Multi-Rotor", version: str | None = None) -> str:
    """QGroundControl's ``.params`` text: its header, then entries sorted by (component, name). Entries
    without a type are written as REAL32 (what QGroundControl assumes too)."""
    head = [f"# Onboard parameters for Vehicle {sysid}", "#", f"# Stack: {stack}", f"# Vehicle: {vehicle}"]
    if version:
        head.append(f"# Version: {version}")
    head += ["#", QGC_COLUMNS]
    rows = [f"{sysid}\t{e.compid}\t{e.name}\t{value_text(e.value, e.ptype, qgc=True)}\t"
            f"{REAL32 if e.ptype is None else e.ptype}" for e in sorted(entries, key=lambda e: e.key)]
    return "\n".join(head + rows) + "\n"


def format_mavproxy(entries: Iterable[ParamEntry]) -> str:
    """MAVProxy's ``param save`` text (``NAME VALUE``, names padded to 16, sorted by name)."""
    return "".join(f"{e.name:<16} {value_text(e.value, e.ptype, qgc=False)}\n"
                   for e in sorted(entries, key=lambda e: e.name))


def format_params(entries: Iterable[ParamEntry], fmt: str, **qgc_header: str | int | None) -> str:
    if fmt == QGC:
        return format_qgc(entries, **qgc_header)  # type: ignore[arg-type]
    if fmt == MAVPROXY:
        return format_mavproxy(entries)
    raise ValueError(f"unknown parameter file format {fmt!r} (expected {QGC} or {MAVPROXY})")


def write_params(path: str | Path, entries: Iterable[ParamEntry], fmt: str,
                 **qgc_header: str | int | None) -> None:
    """Write a parameter file atomically (temporary file + rename). Raises OSError, ValueError."""
    write_text_atomic(path, format_params(entries, fmt, **qgc_header))
