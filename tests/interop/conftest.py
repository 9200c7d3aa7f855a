"""A real ``sim-vehicle`` process on loopback for interop tests.

``vehicle_process(*extra_args)`` starts the vehicle sending to a UDP port chosen here (free at the time
of choosing), waits until its first datagram can be expected, and stops it (SIGTERM, then SIGKILL) at the
end of the test. Tests run the vehicle a few times faster than real time to keep ``make test`` short.
"""

from __future__ import annotations

import contextlib
import os
import socket
import subprocess
import sys
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

from tests.interop.proc_util import stop_process

BIN = Path(sys.executable).parent / "sim-vehicle"
SPEED = "4"


def free_port(kind: int = socket.SOCK_DGRAM) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@dataclass
class VehicleProc:
    proc: subprocess.Popen[bytes]
    port: int  # the UDP port the vehicle sends to (the client listens there: udpin://127.0.0.1:<port>)
    log_path: Path

    def stop(self) -> int:
        return stop_process(self.proc)

    def log(self) -> str:
        return self.log_path.read_text(errors="replace") if self.log_path.exists() else ""


@pytest.fixture
def vehicle_process(tmp_path: Path) -> Iterator[Callable[..., VehicleProc]]:
    started: list[VehicleProc] = []

    def start(*extra: str, port: int | None = None, speed: str = SPEED,
              env: dict[str, str] | None = None) -> VehicleProc:
        """``env``: variables added to the test's environment (e.g. its own XDG_STATE_HOME)."""
        p = port or free_port()
        log_path = tmp_path / f"vehicle-{p}-{len(started)}.log"
        with log_path.open("wb") as log:
            proc = subprocess.Popen([str(BIN), "--out", f"udpout://127.0.0.1:{p}", "--speed", speed, "-v", *extra],
                                    stdout=log, stderr=subprocess.STDOUT,
                                    env=None if env is None else {**os.environ, **env})
        vp = VehicleProc(proc, p, log_path)
        started.append(vp)
        return vp

    yield start
    for vp in started:
        with contextlib.suppress(Exception):
            vp.stop()
