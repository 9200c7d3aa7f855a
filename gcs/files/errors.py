"""Errors of ``gcs.files``: a file that cannot be read says where, in one line."""

from __future__ import annotations

import contextlib
import os
import stat
import tempfile
from pathlib import Path


class FileFormatError(ValueError):
    """A parameter or plan file that cannot be read. ``str()`` is one line, ``PATH:LINE: reason`` (``PATH:
    WHERE: reason`` for JSON, where WHERE names the key, e.g. ``mission.items[3]``)."""

    def __init__(self, path: str | Path, where: int | str | None, reason: str) -> None:
        self.path = str(path)
        self.where = where
        self.reason = reason
        loc = f"{self.path}:{where}" if where not in (None, "") else self.path
        super().__init__(f"{loc}: {reason}")


def read_text(path: str | Path) -> str:
    """The file's text (UTF-8, a BOM tolerated). Raises FileFormatError for unreadable or non-text files."""
    p = Path(path)
    try:
        data = p.read_bytes()
    except IsADirectoryError:
        raise FileFormatError(p, None, "is a directory") from None
    except OSError as exc:
        raise FileFormatError(p, None, exc.strerror or str(exc)) from None
    if b"\0" in data:
        raise FileFormatError(p, data[: data.index(b"\0")].count(b"\n") + 1, "binary data (NUL byte), not text")
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise FileFormatError(p, data[: exc.start].count(b"\n") + 1, "not UTF-8 text") from None


def _umask() -> int:
    """The process's umask, read without changing it (Linux's /proc; elsewhere set and restored at once)."""
    with contextlib.suppress(OSError, ValueError):
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def write_text_atomic(path: str | Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file in the same directory and a rename, so a failed
    write never leaves half a file where a good one was. The file gets the mode it had, or that of any new
    file (0666 less the umask), not the temporary file's 0600. Raises OSError."""
    p = Path(path)
    try:
        mode = stat.S_IMODE(p.stat().st_mode)
    except OSError:
        mode = 0o666 & ~_umask()
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=p.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="\n") as f:
            f.write(text)
        os.chmod(tmp, mode)
        os.replace(tmp, p)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
