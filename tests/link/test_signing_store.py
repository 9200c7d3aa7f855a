"""Key files, passphrases and the signing state file (link/signing_store.py), and the session's bookkeeping
(link/signing_session.py): what each bad file gets."""

from __future__ import annotations

import hashlib
import json
import os
import stat
from pathlib import Path

import pytest

from link.codec import Codec
from link.dialect import mav
from link.errors import SigningError
from link.signing import timestamp_from_unix
from link.signing_session import REPORT_EVERY_S, SigningSession, key_id
from link.signing_store import SigningState, default_state_path, load_key, read_key_file

KEY = bytes(range(1, 33))


def write(path: Path, data: bytes, mode: int = 0o600) -> Path:
    path.write_bytes(data)
    path.chmod(mode)
    return path


def test_a_raw_or_hex_key_file_of_mode_0600_is_read(tmp_path: Path) -> None:
    assert read_key_file(write(tmp_path / "raw", KEY)) == KEY
    assert read_key_file(write(tmp_path / "hex", KEY.hex().encode() + b"\n")) == KEY
    assert load_key(passphrase="secret") == hashlib.sha256(b"secret").digest()
    assert load_key() is None


@pytest.mark.parametrize("case, message", [
    ("missing", "no such file"), ("directory", "is a directory"), ("0644", "permissions 0644 are too open"),
    ("0640", "permissions 0640 are too open"), ("31 bytes", "32 raw bytes or 64 hex"),
    ("63 hex", "32 raw bytes or 64 hex"), ("not hex", "not hexadecimal"), ("zero", "all-zero"),
])
def test_a_bad_key_file_gets_one_line_naming_the_file(tmp_path: Path, case: str, message: str) -> None:
    path = tmp_path / "key"
    if case == "directory":
        path.mkdir()
    elif case in ("0644", "0640"):
        write(path, KEY, int(case, 8))
    elif case == "31 bytes":
        write(path, KEY[:31])
    elif case == "63 hex":
        write(path, KEY.hex()[:63].encode())
    elif case == "not hex":
        write(path, b"z" * 64)
    elif case == "zero":
        write(path, bytes(32))
    with pytest.raises(SigningError) as exc:
        read_key_file(path)
    text = str(exc.value)
    assert message in text and str(path) in text and "\n" not in text


def test_key_and_passphrase_together_are_refused() -> None:
    with pytest.raises(SigningError, match="not both"):
        load_key(key_file=Path("/nonexistent"), passphrase="x")


def test_the_default_state_path_follows_xdg() -> None:
    assert default_state_path(1, {"XDG_STATE_HOME": "/s", "HOME": "/h"}) == Path("/s/astrl-flight/signing-sysid1.json")
    assert default_state_path(7, {"HOME": "/h"}) == Path("/h/.local/state/astrl-flight/signing-sysid7.json")
    assert default_state_path(1, {"XDG_STATE_HOME": "rel", "HOME": "/h"}).parts[:3] == ("/", "h", ".local")


def test_the_state_is_saved_0600_and_loaded_back(tmp_path: Path) -> None:
    old_umask = os.umask(0)  # a permissive umask must not loosen the file
    try:
        state = SigningState(tmp_path / "d" / "signing-sysid1.json", 1)
        state.save(KEY, 12345)
    finally:
        os.umask(old_umask)
    assert stat.S_IMODE(state.path.stat().st_mode) == 0o600
    doc = json.loads(state.path.read_text())
    assert doc["key_id"] == key_id(KEY) and doc["timestamp"] == 12345 and doc["sysid"] == 1
    assert state.load() == (KEY, 12345)
    state.save(None, 0)  # signing off: the file goes
    assert state.load() is None and not state.clear()


@pytest.mark.parametrize("content, mode, message", [
    (b"{}", 0o600, "malformed"), (b"not json", 0o600, "malformed"),
    (json.dumps({"key_hex": KEY.hex(), "timestamp": -1}).encode(), 0o600, "out of range"),
    (json.dumps({"key_hex": KEY.hex(), "timestamp": 1}).encode(), 0o644, "too open"),
])
def test_a_bad_state_file_is_an_error_never_a_silent_unsigned_start(tmp_path: Path, content: bytes, mode: int,
                                                                    message: str) -> None:
    with pytest.raises(SigningError, match=message):
        SigningState(write(tmp_path / "s.json", content, mode), 1).load()


def test_the_session_advances_to_the_newest_verified_timestamp_and_never_back() -> None:
    now = [1_800_000_000.0]
    ours = SigningSession(KEY, clock=lambda: now[0])
    peer_now = [now[0] + 30.0]  # a peer whose clock is 30 s ahead (within the window)
    peer = Codec(sysid=255, compid=190, signing=SigningSession(KEY, link_id=2, clock=lambda: peer_now[0]))
    rx = Codec(sysid=1, compid=1, signing=ours)
    assert len(rx.decode_datagram(peer.encode(mav.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3)))) == 1
    assert ours.timestamp >= timestamp_from_unix(peer_now[0])
    tx = Codec(sysid=1, compid=1, signing=ours)
    sent = tx.encode(mav.MAVLink_heartbeat_message(2, 12, 0, 0, 0, 3))
    assert int.from_bytes(sent[-12:-6], "little") > timestamp_from_unix(peer_now[0])


def test_reports_are_rate_limited_and_name_the_new_refusals_only() -> None:
    s = SigningSession(KEY, clock=lambda: 1_800_000_000.0)
    unsigned = Codec(sysid=255, compid=190).encode(mav.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3))
    rx = Codec(sysid=1, compid=1, signing=s)
    assert s.report_due(0.0) is None  # nothing refused yet
    rx.decode_datagram(unsigned)
    assert s.report_due(0.0) == "Signing: refused 1 unsigned (last 255/190 msg 0)"
    rx.decode_datagram(unsigned)
    assert s.report_due(REPORT_EVERY_S - 0.1) is None
    assert s.report_due(REPORT_EVERY_S) == "Signing: refused 1 unsigned (last 255/190 msg 0)"
    assert s.report_due(3 * REPORT_EVERY_S) is None
