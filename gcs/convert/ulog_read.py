"""Reading a PX4 ULog (https://docs.px4.io/main/en/dev_log/ulog_file_format.html) for ``gcs convert``:
pyulog parses it; this module checks what pyulog does not report and sets the clock.

* :func:`scan` walks the message headers (``uint16 size, uint8 type``) from byte 16: a message that runs
  past the end of the file is a cut-off tail (pyulog silently stops there), a header with an unknown type
  is damage, skipped up to the next sync marker as pyulog does (the bytes counted; a damaged payload
  behind a good header is seen by pyulog only, through its ``file_corruption`` flag). A file cut exactly
  between two messages cannot be told from a complete one: a ULog has no end marker.
* :func:`load` runs pyulog on the topics asked for, with its diagnostic prints (stdout) kept off our
  output.
* :func:`boot_utc_us` is PX4's boot time, Unix µs: the ``boot_time_utc_us`` info (the logger's wall clock
  minus the time since boot, plus ``SDLOG_UTC_OFFSET``, which ``time_ref_utc`` holds in s and which is
  taken back off), else the first GPS fix's ``time_utc_usec`` minus its boot timestamp, else 0 (log times
  are then the boot clock, counted from the Unix epoch).
"""

from __future__ import annotations

import contextlib
import io
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from gcs.convert.errors import NotAUlogError

ULOG_MAGIC = b"ULog\x01\x12\x35"
HEADER_LEN = 16
SYNC_MAGIC = b"\x2f\x73\x13\x20\x25\x0c\xbb\x12"
_MSG_TYPES = frozenset(b"BFIMPQARDLCSO")  # flag bits, format, info, info multiple, param, default, add,
_HDR = struct.Struct("<HB")  # remove, data, logging, tagged logging, sync, dropout
_MAX_UNKNOWN = 10_000  # pyulog: an unknown type with a larger size is damage


@dataclass
class Scan:
    """What :func:`scan` found. ``cut_at``: offset of the incomplete last message (None: none seen);
    ``skipped_bytes`` / ``skipped_runs`` / ``first_skip``: damaged stretches passed over to a sync marker."""

    file_bytes: int
    messages: int = 0
    cut_at: int | None = None
    skipped_bytes: int = 0
    skipped_runs: int = 0
    first_skip: int | None = None


def check_header(data: bytes) -> None:
    """Raise NotAUlogError unless ``data`` starts with a ULog file header."""
    if not data:
        raise NotAUlogError("not a ULog (empty file)")
    if len(data) < HEADER_LEN:
        raise NotAUlogError(f"not a ULog ({len(data)} bytes, shorter than the {HEADER_LEN}-byte file header)")
    if not data.startswith(ULOG_MAGIC):
        raise NotAUlogError("not a ULog (no ULog magic at its start)")


def scan(data: bytes) -> Scan:
    """Walk the messages of a ULog's bytes (see the module docstring). The rules are pyulog's: a message of
    an unknown type with a plausible size (1..10000) is skipped (a newer ULog may add types) unless a sync
    marker lies in it; type 0, size 0 or a size above 10000 is damage, skipped up to the next sync marker."""
    n = len(data)
    out = Scan(file_bytes=n)
    pos = HEADER_LEN
    while pos + 3 <= n:
        size, kind = _HDR.unpack_from(data, pos)
        known = kind in _MSG_TYPES and size > 0
        if not known:
            end = min(pos + 3 + size, n) if 0 < size <= _MAX_UNKNOWN and kind else pos + 1
            sync = data.find(SYNC_MAGIC, pos + 1, end if end > pos + 1 else n)
            if sync < 0 and end > pos + 1:  # an unknown message type: skipped whole
                known = True
            else:
                nxt = n if sync < 0 else sync + len(SYNC_MAGIC)
                out.skipped_bytes += (n if sync < 0 else max(sync - 3, pos)) - pos
                out.skipped_runs += 1
                out.first_skip = pos if out.first_skip is None else out.first_skip
                pos = nxt
                continue
        if pos + 3 + size > n:
            out.cut_at = pos
            return out
        out.messages += 1
        pos += 3 + size
    if pos < n:
        out.cut_at = pos
    return out


def load(path: Path, topics: list[str]) -> Any:
    """``pyulog.ULog`` of ``path`` with only ``topics`` decoded. Raises NotAUlogError if pyulog refuses it."""
    from pyulog import ULog
    from pyulog.exceptions import ULogException

    sink = io.StringIO()
    try:
        with contextlib.redirect_stdout(sink):  # pyulog prints its warnings ("File corruption detected ...")
            return ULog(str(path), message_name_filter_list=topics, disable_str_exceptions=True)
    except ULogException as exc:
        raise NotAUlogError(f"pyulog cannot read it ({exc})") from exc
    except (ValueError, KeyError, IndexError, struct.error, UnicodeDecodeError, MemoryError) as exc:
        raise NotAUlogError(f"pyulog cannot read it ({type(exc).__name__}: {exc})") from exc


@dataclass(frozen=True)
class Clock:
    """PX4 boot time as Unix µs (``boot_utc_us``) and where it came from (``source``)."""

    boot_utc_us: int
    source: str

    def describe(self) -> str:
        return {"boot_time_utc_us": "the log's boot_time_utc_us (PX4's wall clock at boot)",
                "gps": "GPS UTC time (vehicle_gps_position.time_utc_usec) minus its boot timestamp",
                "boot": "PX4 boot time from the Unix epoch (no wall clock in the log)"}[self.source]


def boot_utc_us(ulog: Any) -> Clock:
    """PX4's boot time, Unix µs (module docstring)."""
    info = ulog.msg_info_dict
    boot = info.get("boot_time_utc_us")
    if isinstance(boot, int) and boot > 0:
        offset = info.get("time_ref_utc", 0)
        return Clock(boot - int(offset if isinstance(offset, int) else 0) * 1_000_000, "boot_time_utc_us")
    gps = dataset(ulog, "vehicle_gps_position")
    if gps is not None and "time_utc_usec" in gps:
        utc = gps["time_utc_usec"].astype(np.int64)
        stamp = gps.get("timestamp_sample", gps["timestamp"]).astype(np.int64)
        ok = np.flatnonzero((utc > 0) & (stamp > 0))
        if ok.size:
            return Clock(int(utc[ok[0]] - stamp[ok[0]]), "gps")
    return Clock(0, "boot")


class MissingFieldError(KeyError):
    """A topic lacks a field the converter needs (a PX4 version it does not know): that topic is skipped."""

    def __init__(self, topic: str, name: str) -> None:
        super().__init__(name)
        self.topic, self.name = topic, name


class Fields(dict[str, np.ndarray]):
    """One topic's ``{field: array}``; a missing field raises :class:`MissingFieldError`."""

    topic = ""

    def __missing__(self, key: str) -> np.ndarray:
        raise MissingFieldError(self.topic, key)


def dataset(ulog: Any, name: str) -> Fields | None:
    """Instance 0 of a logged topic as ``{field: array}`` (sorted by timestamp), or None if not logged."""
    for d in ulog.data_list:
        if d.name == name and d.multi_id == 0 and len(d.data.get("timestamp", ())):
            data = d.data
            ts = data["timestamp"]
            if np.any(np.diff(ts.astype(np.int64)) < 0):
                order = np.argsort(ts, kind="stable")
                data = {k: v[order] for k, v in data.items()}
            out = Fields(data)
            out.topic = name
            return out
    return None


@dataclass
class Loss:
    """What the converted file lacks of the flight, for the stderr warnings."""

    scan: Scan
    pyulog_corrupt: bool
    dropouts: int = 0
    dropout_ms: int = 0
    notes: list[str] = field(default_factory=list)

    @property
    def truncated(self) -> bool:
        return self.scan.cut_at is not None

    @property
    def damaged(self) -> bool:
        return self.pyulog_corrupt or self.scan.skipped_runs > 0
