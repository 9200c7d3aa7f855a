"""Start and stop a ``sim-vehicle`` subprocess for ``gcs tui --sim``.

The vehicle sends to ``udpout://127.0.0.1:<port>`` (a port free when chosen); the ground station listens
on ``udpin://127.0.0.1:<port>``. Its stdout and stderr go to a log file. ``stop()`` is idempotent and also
registered with ``atexit``: SIGTERM, then SIGKILL after a grace period.
"""

from __future__ import annotations

import atexit
import contextlib
import logging
import socket
import subprocess
import sys
import tempfile
from pathlib import Path

log = logging.getLogger(__name__)

#: The simulated vehicle's executable, installed next to the interpreter.
SIM_BIN = Path(sys.executable).parent / "sim-vehicle"
#: s to wait after SIGTERM (and again after SIGKILL).
STOP_GRACE_S = 3.0


def free_udp_port() -> int:
    """A loopback UDP port that was free when asked."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def sim_log_path(record: Path | None) -> Path:
    """Where the vehicle's output goes: beside the recording, else in a new temporary directory."""
    if record is not None:
        return record.with_name(record.stem + "-sim-vehicle.log")
    return Path(tempfile.mkdtemp(prefix="gcs-sim-")) / "sim-vehicle.log"


class SimVehicle:
    """One ``sim-vehicle`` process: ``start()``, then ``url`` to connect to, ``stop()`` at the end."""

    def __init__(self, *, speed: float = 1.0, log_path: Path, binary: Path = SIM_BIN) -> None:
        self.speed = speed
        self.log_path = log_path
        self.binary = binary
        self.port = 0
        self.proc: subprocess.Popen[bytes] | None = None

    @property
    def url(self) -> str:
        """The URL the ground station listens on."""
        return f"udpin://127.0.0.1:{self.port}"

    def start(self) -> None:
        """Launch the process (raises OSError if the executable cannot be started)."""
        if self.proc is not None:
            return
        self.port = free_udp_port()
        self.log_path.parent.mkdir(parents=True, exist_ok=True)
        with self.log_path.open("wb") as out:
            self.proc = subprocess.Popen(
                [str(self.binary), "--out", f"udpout://127.0.0.1:{self.port}", "--speed", f"{self.speed:g}"],
                stdin=subprocess.DEVNULL, stdout=out, stderr=subprocess.STDOUT)
        atexit.register(self.stop)
        log.info("sim-vehicle pid %d sending to port %d (log %s)", self.proc.pid, self.port, self.log_path)

    def stop(self) -> None:
        """SIGTERM, wait, then SIGKILL; idempotent."""
        proc = self.proc
        if proc is None or proc.poll() is not None:
            return
        proc.terminate()
        try:
            proc.wait(timeout=STOP_GRACE_S)
        except subprocess.TimeoutExpired:
            proc.kill()
            with contextlib.suppress(subprocess.TimeoutExpired):
                proc.wait(timeout=STOP_GRACE_S)
