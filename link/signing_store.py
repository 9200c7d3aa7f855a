"""Signing keys and state on disk: key files, passphrases, and the stored key + last timestamp of a vehicle.

``load_key(key_file=..., passphrase=...)`` reads the command line's ``--signing-key FILE`` (32 raw bytes or 64 hex
characters, refused when group/others may read it, as ssh refuses a loose private key) or derives the key of
``--signing-passphrase TEXT`` (SHA-256, as MAVProxy and QGroundControl).

:class:`SigningState` is the state file of a vehicle that got its key by SETUP_SIGNING (no key option): JSON
``{"version": 1, "sysid": N, "key_id": "…", "key_hex": "…", "timestamp": T, "saved_unix_s": …}``, mode 0600,
written atomically (temporary file + rename). Default path: ``$XDG_STATE_HOME/astrl-flight/signing-sysid<N>.json``
(``~/.local/state/…`` when XDG_STATE_HOME is unset or not absolute, as the XDG spec says).
"""

from __future__ import annotations

import json
import os
import stat
from pathlib import Path

from link.errors import SigningError
from link.signing import TIMESTAMP_MAX, key_from_bytes, key_from_passphrase, load_key_file
from link.signing_session import key_id

STATE_VERSION = 1
SAVE_EVERY_S = 60.0  # the state's timestamp is written at least this often while signing (and at exit)


def default_state_path(sysid: int, environ: dict[str, str] | None = None) -> Path:
    """``$XDG_STATE_HOME/astrl-flight/signing-sysid<N>.json``, ``~/.local/state/…`` when unset or relative."""
    env = os.environ if environ is None else environ
    base = env.get("XDG_STATE_HOME", "")
    root = Path(base) if base and os.path.isabs(base) else Path(env.get("HOME") or Path.home()) / ".local" / "state"
    return root / "astrl-flight" / f"signing-sysid{sysid}.json"


def read_key_file(path: Path) -> bytes:
    """The key in ``path``. Raises SigningError (one line) if missing, unreadable, too open or malformed."""
    try:
        with open(path, "rb") as f:
            mode = os.fstat(f.fileno()).st_mode
            if not stat.S_ISREG(mode):
                raise SigningError(f"key file {path}: not a regular file")
            data = f.read(4097)
    except FileNotFoundError:
        raise SigningError(f"key file {path}: no such file") from None
    except IsADirectoryError:
        raise SigningError(f"key file {path}: is a directory") from None
    except PermissionError:
        raise SigningError(f"key file {path}: permission denied") from None
    except OSError as exc:
        raise SigningError(f"key file {path}: {exc.strerror or exc}") from None
    return load_key_file(mode, data, name=f"key file {path}")


def load_key(*, key_file: Path | None = None, passphrase: str | None = None) -> bytes | None:
    """The key of the command line's options, or None when neither is given. Raises SigningError."""
    if key_file is not None and passphrase is not None:
        raise SigningError("give --signing-key or --signing-passphrase, not both")
    if key_file is not None:
        return read_key_file(key_file)
    if passphrase is not None:
        return key_from_passphrase(passphrase)
    return None


class SigningState:
    """The stored key and last timestamp of one system (see the module docstring)."""

    def __init__(self, path: Path, sysid: int) -> None:
        self.path = Path(path)
        self.sysid = sysid

    def load(self) -> tuple[bytes, int] | None:
        """(key, timestamp), or None when there is no state file.

        Raises:
            SigningError: the file is too open, unreadable or malformed (one line; never silently ignored:
                a vehicle that should sign must not start unsigned).
        """
        try:
            with open(self.path, "rb") as f:
                mode = os.fstat(f.fileno()).st_mode
                data = f.read(1 << 16)
        except FileNotFoundError:
            return None
        except OSError as exc:
            raise SigningError(f"signing state {self.path}: {exc.strerror or exc}") from None
        if stat.S_IMODE(mode) & 0o077:
            raise SigningError(f"signing state {self.path}: permissions 0{stat.S_IMODE(mode):03o} are too open; "
                               f"chmod 600 it")
        try:
            doc = json.loads(data)
            key = key_from_bytes(str(doc["key_hex"]).encode("ascii"))
            ts = int(doc["timestamp"])
        except (ValueError, KeyError, TypeError, UnicodeError, SigningError) as exc:
            raise SigningError(f"signing state {self.path}: malformed ({exc}); delete it with "
                               f"sim-vehicle --signing-clear") from None
        if not 0 <= ts <= TIMESTAMP_MAX:
            raise SigningError(f"signing state {self.path}: timestamp {ts} out of range")
        return key, ts

    def save(self, key: bytes | None, timestamp: int, now_unix_s: float = 0.0) -> None:
        """Write the state (or delete it when ``key`` is None: signing was turned off). Raises OSError."""
        if key is None:
            self.clear()
            return
        self.path.parent.mkdir(parents=True, exist_ok=True, mode=0o700)
        doc = {"version": STATE_VERSION, "sysid": self.sysid, "key_id": key_id(key), "key_hex": key.hex(),
               "timestamp": int(timestamp), "saved_unix_s": round(now_unix_s, 3)}
        tmp = self.path.with_name(self.path.name + f".tmp{os.getpid()}")
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
        try:
            os.fchmod(fd, 0o600)  # the umask never loosens it; an old file of another mode is replaced
            os.write(fd, (json.dumps(doc, indent=1) + "\n").encode())
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, self.path)

    def clear(self) -> bool:
        """Delete the state file; True if there was one."""
        try:
            self.path.unlink()
        except FileNotFoundError:
            return False
        return True
