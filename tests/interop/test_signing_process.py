"""The signing policy of a real ``sim-vehicle`` process across SETUP_SIGNING, restarts and bad options (issue 15,
items 1 and 6): a key set by SETUP_SIGNING over the trusted link (loopback) is kept in the state file (mode 0600) and
a restart with the same command line still signs and refuses unsigned commands; a second SETUP_SIGNING rotates the
key (the old one is then refused); ``--signing-clear`` deletes the state; a SETUP_SIGNING over a link that is not a
trusted one is refused; a bad key option is one line on stderr and exit 2.

Every probe is a COMMAND_LONG REQUEST_MESSAGE(AUTOPILOT_VERSION): harmless, and ACKed when accepted.
"""

from __future__ import annotations

import hashlib
import json
import os
import signal
import stat
import subprocess
from pathlib import Path
from typing import Any

import pytest

from tests.interop.conftest import BIN, free_port
from tests.interop.mavclient import Client, mavlink
from tests.interop.signing_util import (
    is_signed,
    no_ack,
    packer,
    request_frame,
    send_and_ack,
    setup_signing_frame,
)

REQUEST = mavlink.MAV_CMD_REQUEST_MESSAGE
K1 = hashlib.sha256(b"first key").digest()
K2 = hashlib.sha256(b"second key").digest()


def key_id(key: bytes) -> str:
    return hashlib.sha256(key).hexdigest()[:8]


def heartbeat_signed(c: Client) -> bool:
    return is_signed(c.heartbeat())


def accepted(c: Client, frame: bytes) -> bool:
    ack = send_and_ack(c, frame, REQUEST)
    return ack is not None and ack.result == mavlink.MAV_RESULT_ACCEPTED


def refused(c: Client, frame: bytes) -> bool:
    return not no_ack(c, [frame], REQUEST, wait_s=1.0)


def statustext(c: Client, text: str, timeout: float = 5.0) -> Any:
    return c.expect("STATUSTEXT", lambda m: m.text == text, timeout, f"STATUSTEXT {text!r}")


@pytest.mark.timeout(90)
def test_setup_signing_survives_a_restart_rotates_and_is_cleared(vehicle_process: Any, tmp_path: Path) -> None:
    env = {"XDG_STATE_HOME": str(tmp_path / "xdg")}
    state = tmp_path / "xdg" / "astrl-flight" / "signing-sysid1.json"
    port = free_port()
    vp = vehicle_process(port=port, env=env)
    c = Client(port)
    try:
        c.connect()
        assert not heartbeat_signed(c)
        assert accepted(c, request_frame(packer(None))), "unsigned request before any key"

        # SETUP_SIGNING over loopback (trusted by default), sent unsigned as MAVProxy's `signing setup` does
        c.m.write(setup_signing_frame(packer(None), K1))
        c.m.setup_signing(K1, sign_outgoing=True)  # before reading on: the vehicle's next frames are signed
        statustext(c, f"Signing on, key {key_id(K1)}")
        assert heartbeat_signed(c)
        assert refused(c, request_frame(packer(None))), "an unsigned request after SETUP_SIGNING was ACKed"
        assert accepted(c, request_frame(c.m.mav))
        assert stat.S_IMODE(state.stat().st_mode) == 0o600
        assert json.loads(state.read_text())["key_hex"] == K1.hex()

        # rotation: a SETUP_SIGNING signed with the current key; afterwards the old key is refused
        c.m.write(setup_signing_frame(c.m.mav, K2))
        c.m.setup_signing(K2, sign_outgoing=True)
        statustext(c, f"Signing on, key {key_id(K2)}")
        assert refused(c, request_frame(packer(K1, link_id=3))), "the old key still commands the vehicle"
        assert accepted(c, request_frame(c.m.mav))
        assert json.loads(state.read_text())["key_hex"] == K2.hex()
    finally:
        c.close()
    vp.proc.send_signal(signal.SIGINT)
    assert vp.proc.wait(timeout=10) == 0, vp.log()[-2000:]
    assert json.loads(state.read_text())["key_hex"] == K2.hex()

    # the same command line again: it still signs, refuses unsigned commands, and takes the rotated key
    vp2 = vehicle_process(port=port, env=env)
    c = Client(port)
    try:
        c.connect()
        assert heartbeat_signed(c), "the restarted vehicle does not sign"
        assert refused(c, request_frame(packer(None))), "the restarted vehicle ACKed an unsigned request"
        assert refused(c, request_frame(packer(K1))), "the restarted vehicle took the old key"
        c.m.setup_signing(K2, sign_outgoing=True)
        assert accepted(c, request_frame(c.m.mav))
    finally:
        c.close()
        vp2.stop()
    assert f"signing with the key {key_id(K2)} from {state}" in vp2.log(), vp2.log()[-2000:]
    assert stat.S_IMODE(state.stat().st_mode) == 0o600

    clear = [str(BIN), "--signing-clear"]
    r = subprocess.run(clear, capture_output=True, text=True, timeout=30, env={**os.environ, **env})
    assert (r.returncode, r.stdout.strip(), r.stderr) == (0, f"removed {state}", ""), r
    assert not state.exists()
    r = subprocess.run(clear, capture_output=True, text=True, timeout=30, env={**os.environ, **env})
    assert (r.returncode, r.stdout.strip()) == (0, f"no signing state at {state}"), r


@pytest.mark.timeout(60)
@pytest.mark.parametrize("setup_link", ["none", "the other link"])
def test_setup_signing_over_an_untrusted_link_is_refused(vehicle_process: Any, tmp_path: Path,
                                                         setup_link: str) -> None:
    """Only 127.0.0.1 can be tested here, so the link is made untrusted by ``--signing-setup-link``: ``none``, or
    the vehicle's second link (then the same SETUP_SIGNING over that link is taken)."""
    state = tmp_path / "signing.json"
    other = free_port()
    other_url = f"udpout://127.0.0.1:{other}"
    vp = vehicle_process("--out", other_url, "--signing-state", str(state),
                         "--signing-setup-link", "none" if setup_link == "none" else other_url)
    c, c_other = Client(vp.port), Client(other)
    try:
        c.connect()
        c_other.connect()
        c.m.write(setup_signing_frame(packer(None), K1))
        statustext(c, "SETUP_SIGNING refused: not a trusted link")
        assert not heartbeat_signed(c)
        assert accepted(c, request_frame(packer(None))), "unsigned commands refused after a refused SETUP_SIGNING"
        assert not state.exists()
        if setup_link != "none":
            c_other.m.write(setup_signing_frame(packer(None), K1))
            c.m.setup_signing(K1, sign_outgoing=True)
            statustext(c, f"Signing on, key {key_id(K1)}")
            assert refused(c, request_frame(packer(None)))
            assert state.exists()
    finally:
        c.close()
        c_other.close()
        vp.stop()


def _key_file(tmp: Path, name: str, data: bytes, mode: int = 0o600) -> Path:
    p = tmp / name
    p.write_bytes(data)
    p.chmod(mode)
    return p


BAD_KEYS = {
    "missing": (lambda t: ["--signing-key", str(t / "nothing-here")], "no such file"),
    "directory": (lambda t: ["--signing-key", str(t)], "is a directory"),
    "mode 0644": (lambda t: ["--signing-key", str(_key_file(t, "k", bytes(range(1, 33)), 0o644))],
                  "permissions 0644 are too open"),
    "31 bytes": (lambda t: ["--signing-key", str(_key_file(t, "k", bytes(range(1, 32))))], "got 31 bytes"),
    "63 hex characters": (lambda t: ["--signing-key", str(_key_file(t, "k", b"ab" * 31 + b"c\n"))],
                          "63 hex characters"),
    "key and passphrase": (lambda t: ["--signing-key", str(_key_file(t, "k", bytes(range(1, 33)))),
                                      "--signing-passphrase", "p"], "not both"),
}


@pytest.mark.parametrize("case", sorted(BAD_KEYS))
def test_a_bad_key_option_is_one_line_and_exit_2(tmp_path: Path, case: str) -> None:
    args, fragment = BAD_KEYS[case]
    argv = [str(BIN), "--out", f"udpout://127.0.0.1:{free_port()}", *args(tmp_path)]
    r = subprocess.run(argv, capture_output=True, text=True, timeout=30)
    lines = r.stderr.splitlines()
    assert r.returncode == 2, (r.returncode, r.stderr)
    assert len(lines) == 1 and lines[0].startswith("sim-vehicle: error: ") and fragment in lines[0], r.stderr
    assert r.stdout == ""
