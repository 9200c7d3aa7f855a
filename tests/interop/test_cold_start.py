"""A cold numba cache (a fresh ``pip install``, an edited controller): the vehicle flies at once, uncompiled.

The real ``sim-vehicle`` process with ``NUMBA_CACHE_DIR`` at an empty directory of its own (the shared cache is
not touched), at ``--speed 10`` as ``gcs experiment`` runs it, read by pymavlink's parser from a loopback socket:
it answers arm and takeoff and climbs to the takeoff height *before* its flight code is compiled (it says so in
its log), a pymavlink receiver sees no sequence gap, telemetry datagrams carry several frames each, and every
COMMAND_ACK travels alone in its datagram. No wall-clock duration is asserted (``bench/cold_start.py`` measures
the silences and the first HEARTBEAT).
"""

from __future__ import annotations

import itertools
import os
import socket
import subprocess
import threading
import time
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import common as mav

from tests.interop.conftest import BIN
from tests.interop.proc_util import stop_process

os.environ.setdefault("MAVLINK20", "1")
COMPILED_MARK = "compiled into the cache by a child process"
PYTHON_MARK = "run as plain Python until numba has compiled them"


class _Stderr:
    """The vehicle's log lines with their arrival times (a reader thread)."""

    def __init__(self, proc: subprocess.Popen[bytes]) -> None:
        self.lines: list[tuple[float, str]] = []
        self._t = threading.Thread(target=self._read, args=(proc,), daemon=True)
        self._t.start()

    def _read(self, proc: subprocess.Popen[bytes]) -> None:
        assert proc.stderr is not None
        for raw in proc.stderr:
            self.lines.append((time.monotonic(), raw.decode(errors="replace").rstrip()))

    def first(self, needle: str) -> float | None:
        return next((t for t, ln in self.lines if needle in ln), None)

    def text(self) -> str:
        return "\n".join(ln for _, ln in self.lines)


@pytest.mark.timeout(240)
def test_cold_cache_vehicle_flies_before_it_is_compiled_with_no_gaps(tmp_path: Path) -> None:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.settimeout(0.2)
    port = sock.getsockname()[1]
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "numba-cold")}
    proc = subprocess.Popen([str(BIN), "--out", f"udpout://127.0.0.1:{port}", "--speed", "10", "-v"], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    log = _Stderr(proc)
    parser = mav.MAVLink(None, srcSystem=255, srcComponent=190)
    acks: dict[int, int] = {}
    ack_datagram_sizes: list[int] = []
    frames_per_datagram: list[int] = []
    seqs: list[int] = []
    t_height: float | None = None
    sent = False
    try:
        deadline = time.monotonic() + 180.0
        while time.monotonic() < deadline:
            try:
                data, addr = sock.recvfrom(65535)
            except TimeoutError:
                assert proc.poll() is None, log.text()
                continue
            msgs = parser.parse_buffer(data) or []
            frames_per_datagram.append(len(msgs))
            for m in msgs:
                seqs.append(m.get_seq())
                if m.get_type() == "COMMAND_ACK":
                    acks[m.command] = m.result
                    ack_datagram_sizes.append(len(msgs))
                if m.get_type() == "LOCAL_POSITION_NED" and -m.z > 2.0 and t_height is None:
                    t_height = time.monotonic()
            if not sent:  # the first datagram came: arm, then take off (as MAVSDK does)
                sent = True
                for cmd, params in ((mav.MAV_CMD_COMPONENT_ARM_DISARM, (1, 0, 0, 0, 0, 0, 0)),
                                    (mav.MAV_CMD_NAV_TAKEOFF, (0, 0, 0) + (float("nan"),) * 4)):
                    sock.sendto(mav.MAVLink_command_long_message(1, 1, cmd, 0, *params).pack(parser), addr)
            if t_height is not None and time.monotonic() > t_height + 2.0:
                break
    finally:
        sock.close()
        rc = stop_process(proc)
    text = log.text()
    assert rc == 0, text
    assert "Traceback" not in text, text
    assert acks.get(mav.MAV_CMD_COMPONENT_ARM_DISARM) == mav.MAV_RESULT_ACCEPTED, acks
    assert acks.get(mav.MAV_CMD_NAV_TAKEOFF) == mav.MAV_RESULT_ACCEPTED, acks
    assert t_height is not None, "never reached 2 m"
    assert log.first(PYTHON_MARK) is not None, text
    compiled_at = log.first(COMPILED_MARK)
    assert compiled_at is None or compiled_at > t_height, text  # it flew on the plain-Python path first
    gaps = sum((b - a - 1) % 256 for a, b in itertools.pairwise(seqs))
    assert gaps == 0 and len(seqs) > 500, (gaps, len(seqs))
    assert max(frames_per_datagram) >= 5 and len(seqs) / len(frames_per_datagram) > 2.0
    assert ack_datagram_sizes and set(ack_datagram_sizes) == {1}
