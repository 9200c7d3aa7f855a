"""MAVLink's component information protocol, the file side: CRCs, xz, the general and parameter JSON (pure).

A ground station asks a component for COMPONENT_METADATA (MAV_CMD_REQUEST_MESSAGE 397); the answer names the
*general* metadata file (``mftp://etc/extras/component_general.json.xz`` on PX4) and its CRC. The general file
lists one URI (and CRC) per metadata type; type 1 (COMP_METADATA_TYPE_PARAMETER) is PX4's parameter file, a JSON
object ``{"version": 1, "parameters": [{name, type, shortDesc, longDesc, units, default, min, max, decimalPlaces,
values: [{value, description}], bitmask: [{index, description}], group, category, rebootRequired, ...}]}``
(MAVLink's ``component_metadata/parameter.schema.json``). Files ending in ``.xz`` are xz (LZMA2) compressed.

CRCs: MAVLink's CRC32 (``crc32``: reflected polynomial 0xEDB88320, initial 0, no final xor; not zlib's). PX4 v1.18
computes the general file's CRC over its *uncompressed* JSON and each type's ``fileCrc`` over the *compressed*
file it serves (``src/lib/component_information/`` in PX4). We write both the same way, and a reader accepts a
file whose CRC matches either its bytes or their decompressed form (``crc_matches``).
"""

from __future__ import annotations

import json
import lzma
import math
import zlib
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

from link.dialect import mav

#: COMP_METADATA_TYPE values (MAVLink common)
TYPE_GENERAL = 0
TYPE_PARAMETER = 1

#: Where we serve the files (PX4's paths), and the URIs that name them.
GENERAL_PATH = "etc/extras/component_general.json.xz"
PARAMETER_PATH = "etc/extras/parameters.json.xz"
MFTP = "mftp://"

#: Largest metadata file a reader takes (decompressed), bytes: PX4 SIH's parameters.json is 0.75 MB.
MAX_FILE_BYTES = 16 * 1024 * 1024

#: MAV_PARAM_TYPE -> the JSON ``type`` name, and back.
TYPE_NAMES: dict[int, str] = {
    mav.MAV_PARAM_TYPE_UINT8: "Uint8", mav.MAV_PARAM_TYPE_INT8: "Int8", mav.MAV_PARAM_TYPE_UINT16: "Uint16",
    mav.MAV_PARAM_TYPE_INT16: "Int16", mav.MAV_PARAM_TYPE_UINT32: "Uint32", mav.MAV_PARAM_TYPE_INT32: "Int32",
    mav.MAV_PARAM_TYPE_REAL32: "Float",
}
_KNOWN_KEYS = frozenset({"name", "type", "shortDesc", "longDesc", "units", "default", "decimalPlaces", "min", "max",
                         "increment", "rebootRequired", "group", "category", "volatile", "values", "bitmask",
                         "readOnly"})


class MetadataError(ValueError):
    """A metadata file that cannot be used: bad xz, bad JSON, wrong shape, wrong CRC (the message says which)."""


def crc32(data: bytes) -> int:
    """MAVLink's CRC32 of ``data`` (as PX4's ``generate_crc.py``): zlib's CRC without its pre- and post-inversion."""
    return (~zlib.crc32(data, 0xFFFFFFFF)) & 0xFFFFFFFF


def compress(data: bytes) -> bytes:
    """xz, as PX4 writes its metadata (preset 9); deterministic for the same input."""
    return lzma.compress(data, format=lzma.FORMAT_XZ, preset=9)


def decompress(data: bytes, what: str = "file") -> bytes:
    """xz -> bytes, at most ``MAX_FILE_BYTES``. Raises MetadataError for anything that is not a whole xz file."""
    dec = lzma.LZMADecompressor(format=lzma.FORMAT_XZ)
    try:
        out = dec.decompress(data, max_length=MAX_FILE_BYTES + 1)
    except lzma.LZMAError as exc:
        raise MetadataError(f"{what}: not a valid xz file ({exc})") from None
    if len(out) > MAX_FILE_BYTES:
        raise MetadataError(f"{what}: larger than {MAX_FILE_BYTES} bytes decompressed")
    if not dec.eof:
        raise MetadataError(f"{what}: truncated xz file ({len(data)} bytes)")
    return out


def decode_file(data: bytes, path: str) -> bytes:
    """The file's JSON bytes: decompressed when ``path`` ends in ``.xz``."""
    return decompress(data, path) if path.endswith(".xz") else data


def crc_matches(data: bytes, path: str, crc: int | None) -> bool:
    """True if ``crc`` is None (none given) or the CRC of the file's bytes or of its decompressed form."""
    if crc is None:
        return True
    if crc32(data) == crc:
        return True
    return path.endswith(".xz") and crc32(decode_file(data, path)) == crc


def mftp_path(uri: str) -> tuple[str, int | None]:
    """``mftp://[;comp=N]path`` -> (path, component or None). Raises MetadataError for other schemes."""
    if not uri.startswith(MFTP):
        raise MetadataError(f"URI {uri!r} is not MAVLink FTP (mftp://); only mftp:// is fetched")
    rest, comp = uri[len(MFTP):], None
    if rest.startswith("[;comp="):
        end = rest.find("]")
        try:
            comp = int(rest[len("[;comp="):end])
        except ValueError:
            raise MetadataError(f"URI {uri!r}: bad [;comp=N]") from None
        rest = rest[end + 1:]
    if not rest:
        raise MetadataError(f"URI {uri!r} names no file")
    return rest, comp


# ----------------------------------------------------------------------------------------- the general file

@dataclass(frozen=True)
class MetadataType:
    """One entry of the general file's ``metadataTypes``."""

    type: int
    uri: str
    crc: int | None = None


def general_json(types: Iterable[MetadataType]) -> bytes:
    """The general metadata file (COMP_METADATA_TYPE_GENERAL, version 1), as PX4 writes it (sorted keys)."""
    entries = [{"type": t.type, "uri": t.uri} | ({"fileCrc": t.crc} if t.crc is not None else {}) for t in types]
    return json.dumps({"version": 1, "metadataTypes": entries}, sort_keys=True).encode()


def parse_general(text: bytes) -> list[MetadataType]:
    """The general file's metadata types. Raises MetadataError for bad JSON or a wrong shape."""
    doc = _load_json(text, "general metadata")
    types = doc.get("metadataTypes")
    if not isinstance(types, list):
        raise MetadataError("general metadata: no metadataTypes list")
    out = []
    for i, t in enumerate(types):
        if not isinstance(t, dict) or not isinstance(t.get("type"), int) or not isinstance(t.get("uri"), str):
            raise MetadataError(f"general metadata: metadataTypes[{i}] needs an integer type and a string uri")
        crc = t.get("fileCrc")
        if crc is not None and (not isinstance(crc, int) or not 0 <= crc < 2**32):
            raise MetadataError(f"general metadata: metadataTypes[{i}].fileCrc is not a CRC32")
        out.append(MetadataType(t["type"], t["uri"], crc))
    return out


# ----------------------------------------------------------------------------------------- the parameter file

@dataclass(frozen=True)
class ParamMeta:
    """One parameter's metadata (PX4's parameter JSON); None where the file says nothing."""

    name: str
    type: str = ""  # "Float", "Int32", ...
    short_desc: str = ""
    long_desc: str = ""
    units: str = ""
    default: float | None = None
    min: float | None = None
    max: float | None = None
    decimal_places: int | None = None
    increment: float | None = None
    values: tuple[tuple[float, str], ...] = ()  # (value, description): an enumeration
    bitmask: tuple[tuple[int, str], ...] = ()  # (bit index, description)
    group: str = ""
    category: str = ""
    reboot_required: bool = False
    read_only: bool = False
    extra: dict[str, Any] = field(default_factory=dict, compare=False, repr=False)

    @property
    def is_integer(self) -> bool:
        return self.type not in ("", "Float")

    def value_name(self, value: float) -> str | None:
        """The enumeration's description of ``value``, or None."""
        return next((d for v, d in self.values if v == value), None)

    def range_text(self) -> str:
        lo = "" if self.min is None else f"{self.min:g}"
        hi = "" if self.max is None else f"{self.max:g}"
        return f"{lo}..{hi}" if lo or hi else ""

    def check(self, value: float) -> str:
        """"" if ``value`` is valid by this metadata (finite, an integer for integer types, within [min, max],
        one of ``values`` when they are given), else the reason, one line."""
        if not math.isfinite(value):
            return f"{self.name}: {value!r} is not a finite number"
        if self.is_integer and not float(value).is_integer():
            return f"{self.name} is an integer ({self.type}), got {value:g}"
        if self.min is not None and value < self.min:
            return f"{self.name}: {value:g} is below its minimum {self.min:g}"
        if self.max is not None and value > self.max:
            return f"{self.name}: {value:g} is above its maximum {self.max:g}"
        if self.values and self.value_name(value) is None:
            allowed = ", ".join(f"{v:g} {d}" for v, d in self.values)
            return f"{self.name}: {value:g} is not one of its values ({allowed})"
        return ""

    def parse(self, text: str) -> float:
        """Form text -> value: a number, or for an enumeration also a value's description (any case, or a unique
        prefix of one). Raises ValueError with the reason (``check``'s too)."""
        t = text.strip()
        try:
            value = float(t)
        except ValueError:
            value = self._by_name(t)
        reason = self.check(value)
        if reason:
            raise ValueError(reason)
        return value

    def _by_name(self, t: str) -> float:
        if not self.values:
            raise ValueError(f"{self.name}: {t!r} is not a number")
        low = t.lower()
        exact = [v for v, d in self.values if d.lower() == low]
        hits = exact or [v for v, d in self.values if d.lower().startswith(low)] if low else []
        if len(hits) == 1:
            return float(hits[0])
        names = ", ".join(d for _, d in self.values)
        why = "matches several of" if hits else "is none of"
        raise ValueError(f"{self.name}: {t!r} {why} its values ({names})")


def parameter_entry(meta: ParamMeta) -> dict[str, Any]:
    """ParamMeta -> one entry of the parameter JSON (integers written as integers, as PX4 does)."""
    num = (lambda x: int(x)) if meta.is_integer else (lambda x: float(x))
    e: dict[str, Any] = {"name": meta.name, "type": meta.type, "shortDesc": meta.short_desc}
    if meta.long_desc:
        e["longDesc"] = meta.long_desc
    if meta.units:
        e["units"] = meta.units
    if meta.default is not None:
        e["default"] = num(meta.default)
    for key, v in (("min", meta.min), ("max", meta.max)):
        if v is not None and math.isfinite(v):
            e[key] = num(v)
    if meta.decimal_places is not None:
        e["decimalPlaces"] = meta.decimal_places
    if meta.values:
        e["values"] = [{"value": num(v), "description": d} for v, d in meta.values]
    if meta.bitmask:
        e["bitmask"] = [{"index": i, "description": d} for i, d in meta.bitmask]
    e["group"] = meta.group or "Standard"
    e["category"] = meta.category or "Standard"
    if meta.reboot_required:
        e["rebootRequired"] = True
    if meta.read_only:
        e["readOnly"] = True
    return e


def parameters_json(metas: Iterable[ParamMeta]) -> bytes:
    """The parameter metadata file (version 1, as PX4 v1.18 writes it; sorted keys)."""
    return json.dumps({"version": 1, "parameters": [parameter_entry(m) for m in metas]}, sort_keys=True).encode()


def parse_parameters(text: bytes) -> dict[str, ParamMeta]:
    """name -> ParamMeta from a parameter JSON. Raises MetadataError for bad JSON or a wrong shape; unknown keys
    of an entry are kept in ``extra``."""
    doc = _load_json(text, "parameter metadata")
    params = doc.get("parameters")
    if not isinstance(params, list):
        raise MetadataError("parameter metadata: no parameters list")
    out: dict[str, ParamMeta] = {}
    for i, p in enumerate(params):
        try:
            meta = _parse_entry(p)
        except (TypeError, ValueError, KeyError) as exc:
            raise MetadataError(f"parameter metadata: parameters[{i}]: {exc}") from None
        out[meta.name] = meta
    return out


def _parse_entry(p: Any) -> ParamMeta:
    if not isinstance(p, dict) or not isinstance(p.get("name"), str) or not p["name"]:
        raise ValueError("not an object with a name")
    def num(key: str) -> float | None:
        v = p.get(key)
        if v is None:
            return None
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise ValueError(f"{p['name']}.{key} is not a number")
        return float(v)
    def text(key: str) -> str:
        v = p.get(key, "")
        if not isinstance(v, str):
            raise ValueError(f"{p['name']}.{key} is not a string")
        return v
    values = tuple((float(v["value"]), str(v.get("description", ""))) for v in p.get("values", ()))
    bitmask = tuple((int(b["index"]), str(b.get("description", ""))) for b in p.get("bitmask", ()))
    dp = p.get("decimalPlaces")
    return ParamMeta(
        name=p["name"], type=text("type"), short_desc=text("shortDesc"), long_desc=text("longDesc"),
        units=text("units"), default=num("default"), min=num("min"), max=num("max"),
        decimal_places=int(dp) if isinstance(dp, int) else None, increment=num("increment"),
        values=values, bitmask=bitmask, group=text("group"), category=text("category"),
        reboot_required=bool(p.get("rebootRequired", False)), read_only=bool(p.get("readOnly", False)),
        extra={k: v for k, v in p.items() if k not in _KNOWN_KEYS})


def _load_json(text: bytes, what: str) -> Mapping[str, Any]:
    try:
        doc = json.loads(text)
    except (ValueError, UnicodeDecodeError) as exc:
        raise MetadataError(f"{what}: not valid JSON ({exc})") from None
    if not isinstance(doc, dict):
        raise MetadataError(f"{what}: not a JSON object")
    return doc
