"""A ``sim-vehicle`` subprocess for the ground station (``gcs tui --sim``, ``gcs experiment``).

The vehicle sends to ``udpout://127.0.0.1:<port>`` (a port free when chosen); the ground station listens
on ``udpin://127.0.0.1:<port>`` (:attr:`SimVehicle.url`). Its stdout and stderr go to a log file. The
process never outlives us: ``stop()`` (idempotent: SIGTERM, then SIGKILL after a grace period) runs at
interpreter exit for every vehicle still running, and on Linux the child asks the kernel for SIGTERM when
its parent dies (``PR_SET_PDEATHSIG``), so even a ``gcs`` killed with SIGKILL leaves no vehicle behind.
"""

from __future__ import annotations

import atexit
import contextlib
import ctypes
import logging
import signal
import socket
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path

log = logging.getLogger(__name__)

#: The simulated vehicle's executable, installed next to the interpreter.
SIM_BIN = Path(sys.executable).parent / "sim-vehicle"
#: s to wait after SIGTERM (and again after SIGKILL).
STOP_GRACE_S = 3.0
#: prctl option PR_SET_PDEATHSIG (linux/prctl.h).
_PR_SET_PDEATHSIG = 1


def free_udp_port() -> int:
    """A loopback UDP port that was free when asked."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _die_with_parent() -> None:  # runs in the child between fork and exec
    with contextlib.suppress(Exception):
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0)


_RUNNING: list[SimVehicle] = []


def stop_all() -> None:
    """Stop every vehicle process still running (idempotent; also registered with atexit)."""
    for sim in list(_RUNNING):
        sim.stop()


atexit.register(stop_all)


class SimVehicle:
    """One ``sim-vehicle`` process: ``start()``, then ``url`` to connect to, ``stop()`` at the end.

    Args:
        speed: its ``--speed`` (× real time).
        log_path: where its output goes.
        extra_args: more arguments (e.g. ``["--preset", "default", "--seed", "3"]``).
    """

    def __init__(self, *, speed: float = 1.0, log_path: Path, extra_args: Sequence[str] = (),
                 binary: Path = SIM_BIN) -> None:
        self.speed = speed
        self.log_path = log_path
        self.extra_args = list(extra_args)
        self.binary = binary
        self.port = 0
        self.proc: subprocess.Popen[bytes] | None = None

    @property
    def url(self) -> str:
        """The URL the ground station listens on."""
        return f"udpin://127.0.0.1:{self.port}"

    @property
    def argv(self) -> list[str]:
        return [str(self.binary), *self.extra_args, "--speed", f"{self.speed:g}",
                "--out", f"udpout://127.0.0.1:{self.port}"]

    @property
    def pid(self) -> int | None:
        return None if self.proc is None else self.proc.pid

    def start(self) -> None:
        """Launch the process (raises OSError if the executable cannot be started); once only."""
        if self.proc is not None:
            return
        self.port = free_udp_port()
        self.log_path.parent.mkdir(parents=True, exist_ok=True)
        with self.log_path.open("wb") as out:
            self.proc = subprocess.Popen(self.argv, stdin=subprocess.DEVNULL, stdout=out, stderr=subprocess.STDOUT,
                                         preexec_fn=_die_with_parent if sys.platform == "linux" else None)
        _RUNNING.append(self)
        log.info("sim-vehicle pid %d sending to port %d (log %s)", self.proc.pid, self.port, self.log_path)

    @property
    def returncode(self) -> int | None:
        """Its exit status once it has exited (2: it refused its arguments, one line in its log), else None."""
        return None if self.proc is None else self.proc.poll()

    def last_log_line(self) -> str:
        """The last non-empty line of its log ('' if none)."""
        with contextlib.suppress(OSError):
            lines = self.log_path.read_text(errors="replace").strip().splitlines()
            return lines[-1].strip() if lines else ""
        return ""

    def exit_reason(self) -> str | None:
        """None while running (or never started); else its exit status and the last line of its log."""
        if self.returncode is None:
            return None
        tail = self.last_log_line()
        return f"sim-vehicle exited with status {self.returncode}" + (f" ({tail})" if tail else "")

    def stop(self) -> None:
        """SIGTERM, wait, then SIGKILL; always reaps the process; idempotent."""
        proc = self.proc
        if proc is not None and proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(timeout=STOP_GRACE_S)
            except subprocess.TimeoutExpired:
                proc.kill()
                with contextlib.suppress(subprocess.TimeoutExpired):
                    proc.wait(timeout=STOP_GRACE_S)
        if self in _RUNNING:
            _RUNNING.remove(self)
