"""The vehicle as a process: fast start, clean stop, clear errors for wrong arguments (checked in-process
through ``main(argv)``, and once through the console script)."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import time

import pytest

from sim_vehicle.cli import main
from tests.cli_main import call_main
from tests.interop.conftest import BIN, free_port

os.environ.setdefault("MAVLINK20", "1")


def _first_datagram(port: int, proc: subprocess.Popen[bytes], timeout: float) -> bytes:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", port))
        s.settimeout(0.2)
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            try:
                return s.recv(4096)
            except TimeoutError:
                assert proc.poll() is None, "vehicle exited"
    raise AssertionError(f"no datagram within {timeout} s")


@pytest.mark.timeout(30)
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_first_heartbeat_fast_and_clean_exit(sig: int) -> None:
    port = free_port()
    proc = subprocess.Popen([str(BIN), "--out", f"udpout://127.0.0.1:{port}"], stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE)
    try:
        data = _first_datagram(port, proc, 5.0)  # the first HEARTBEAT within 5 s, or AssertionError
        assert data[0] == 0xFD and data[7:10] == b"\x00\x00\x00"  # MAVLink 2, message id 0: HEARTBEAT first
        proc.send_signal(sig)
        rc = proc.wait(timeout=5)  # a clean exit within 5 s, or TimeoutExpired
        assert rc == 0, proc.stderr.read() if proc.stderr else b""
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


@pytest.mark.parametrize(("args", "needle"), [
    (["--speed", "-1"], "speed must be >= 0"),
    (["--speed", "fast"], "speed must be a number"),
    (["--out", "bogus://x:1"], "bad transport URL 'bogus://x:1'"),
    (["--out", "udpout://127.0.0.1"], "bad transport URL"),
    (["--home", "91,0,0"], "home out of range"),
    (["--home", "1,2"], "home must be LAT,LON,ALT"),
    (["--law", "lqr"], "unknown law 'lqr'"),
    (["--seed", "-2"], "seed must be a non-negative integer"),
])
def test_wrong_arguments_one_line_exit_2(args: list[str], needle: str, capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = call_main(main, args, capsys)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], err
    assert out == ""


def test_the_console_script_exits_2_on_a_wrong_argument() -> None:
    """End to end, once: the installed ``sim-vehicle`` script gives main()'s exit code and its one line."""
    r = subprocess.run([str(BIN), "--speed", "-1"], capture_output=True, text=True, timeout=30, check=False)
    assert r.returncode == 2
    assert r.stderr.strip().splitlines() == ["sim-vehicle: error: argument --speed: speed must be >= 0 "
                                             "(0 = as fast as possible), got -1"], r.stderr
