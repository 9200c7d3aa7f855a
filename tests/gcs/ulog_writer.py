"""A minimal PX4 ULog writer for tests: pyulog reads ULog but cannot write it, and the tests may not read a real
log (CI has none). It follows the ULog file format (https://docs.px4.io/main/en/dev_log/ulog_file_format.html):

* file header: the magic ``ULog`` 0x01 0x12 0x35, version 1 and the uint64 start time (µs);
* messages: ``uint16 msg_size`` (payload bytes), ``uint8 msg_type``, payload; little-endian throughout;
* the definitions section: a flag-bits message ``B`` (first), formats ``F`` (``name:type field;type[n] field;``),
  infos ``I`` (``uint8 key_len``, ``"type name"``, value), parameters ``P``;
* the data section (from the first ``A``): subscriptions ``A`` (``uint8 multi_id``, ``uint16 msg_id``, name),
  data ``D`` (``uint16 msg_id`` then the fields packed in format order, no padding), logged strings ``L``
  (``uint8 level``, ``uint64 timestamp``, text), tagged ones ``C``, sync ``S`` (the 8 magic bytes) and
  dropouts ``O`` (``uint16 ms``).

Only what the converter's tests need: flat topics of basic types and arrays of them (no nested types).
:attr:`ULogWriter.data_ends` records where each data message ends, so a test can tell which samples a cut
at a given byte keeps.
"""

from __future__ import annotations

import struct
from collections.abc import Mapping, Sequence

MAGIC = b"ULog\x01\x12\x35"
SYNC = b"\x2f\x73\x13\x20\x25\x0c\xbb\x12"
_CODES = {"uint64_t": "Q", "int64_t": "q", "uint32_t": "I", "int32_t": "i", "uint16_t": "H", "int16_t": "h",
          "uint8_t": "B", "int8_t": "b", "float": "f", "double": "d", "bool": "?", "char": "c"}


def _message(kind: str, payload: bytes) -> bytes:
    return struct.pack("<HB", len(payload), ord(kind)) + payload


def _field(spec: str) -> tuple[str, int, str]:
    """``"float[4] q"`` -> ("float", 4, "q"); ``"float x"`` -> ("float", 0, "x")."""
    ctype, name = spec.split(" ")
    if "[" in ctype:
        base, n = ctype[:-1].split("[")
        return base, int(n), name
    return ctype, 0, name


class ULogWriter:
    """Builds one ULog in memory; :meth:`to_bytes` gives the file."""

    def __init__(self, start_us: int = 0) -> None:
        self._head = MAGIC + b"\x01" + struct.pack("<Q", start_us) + _message("B", bytes(40))
        self._defs = bytearray()
        self._data = bytearray()
        self._fields: dict[str, list[tuple[str, int, str]]] = {}
        self._ids: dict[tuple[str, int], int] = {}
        #: (byte offset in the file where the message ends, topic) of each data message, in file order.
        self.data_ends: list[tuple[int, str]] = []
        #: where every message ends (the file header's flag-bits message included), in file order.
        self.message_ends: list[int] = [len(self._head)]

    def _offset(self) -> int:
        return len(self._head) + len(self._defs) + len(self._data)

    def _definition(self, kind: str, payload: bytes) -> None:
        if self._data:
            raise ValueError("definitions (formats, infos, parameters) come before the data section")
        self._defs += _message(kind, payload)
        self.message_ends.append(self._offset())

    # -- definitions -------------------------------------------------------------------------------------
    def info(self, ctype: str, key: str, value: str | int | float) -> None:
        """An info message, e.g. ``info("uint64_t", "boot_time_utc_us", t)`` or ``info("char[3]", "sys_name",
        "PX4")`` (a string's length is taken from the value)."""
        if isinstance(value, str):
            raw = value.encode()
            ctype = f"char[{len(raw)}]"
        else:
            raw = struct.pack("<" + _CODES[ctype], value)
        key_b = f"{ctype} {key}".encode()
        self._definition("I", bytes([len(key_b)]) + key_b + raw)

    def param(self, name: str, value: float | int) -> None:
        ctype = "int32_t" if isinstance(value, int) else "float"
        key_b = f"{ctype} {name}".encode()
        self._definition("P", bytes([len(key_b)]) + key_b + struct.pack("<" + _CODES[ctype], value))

    def topic(self, name: str, fields: Sequence[str]) -> None:
        """A format: ``fields`` like ``["uint64_t timestamp", "float x", "float[4] q"]`` (timestamp first)."""
        self._fields[name] = [_field(f) for f in fields]
        self._definition("F", f"{name}:{''.join(f + ';' for f in fields)}".encode())

    # -- data ----------------------------------------------------------------------------------------------
    def subscribe(self, name: str, multi_id: int = 0) -> int:
        msg_id = len(self._ids)
        self._ids[(name, multi_id)] = msg_id
        self._add("A", struct.pack("<BH", multi_id, msg_id) + name.encode())
        return msg_id

    def _add(self, kind: str, payload: bytes) -> None:
        self._data += _message(kind, payload)
        self.message_ends.append(self._offset())

    def data(self, name: str, values: Mapping[str, object], multi_id: int = 0) -> None:
        """One sample; every field of the format must be in ``values`` (arrays as sequences)."""
        if (name, multi_id) not in self._ids:
            self.subscribe(name, multi_id)
        payload = bytearray(struct.pack("<H", self._ids[(name, multi_id)]))
        for ctype, n, field in self._fields[name]:
            v = values[field]
            code = _CODES[ctype]
            payload += struct.pack(f"<{n}{code}", *v) if n else struct.pack("<" + code, v)  # type: ignore[misc]
        self._add("D", bytes(payload))
        self.data_ends.append((self._offset(), name))

    def log(self, level: int, t_us: int, text: str) -> None:
        """A logged string; ``level`` 0..7 (written as the ASCII digit, as PX4 does)."""
        self._add("L", struct.pack("<BQ", ord("0") + level, t_us) + text.encode())

    def log_tagged(self, level: int, tag: int, t_us: int, text: str) -> None:
        self._add("C", struct.pack("<BHQ", ord("0") + level, tag, t_us) + text.encode())

    def sync(self) -> None:
        self._add("S", SYNC)

    def dropout(self, ms: int) -> None:
        self._add("O", struct.pack("<H", ms))

    def to_bytes(self) -> bytes:
        return self._head + bytes(self._defs) + bytes(self._data)
