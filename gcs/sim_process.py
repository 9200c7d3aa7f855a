"""A ``sim-vehicle`` subprocess for the ground station (``gcs tui --sim``, ``gcs experiment``).

The vehicle sends to ``udpout://127.0.0.1:<port>`` (a port free when chosen); the ground station listens
on ``udpin://127.0.0.1:<port>`` (:attr:`SimVehicle.url`). Its stdout and stderr go to a log file. The
process never outlives us: ``stop()`` (idempotent: SIGTERM, then SIGKILL after a grace period) runs at
interpreter exit for every vehicle still running, and on Linux the child asks the kernel for SIGTERM when
its parent dies (``PR_SET_PDEATHSIG``), so even a ``gcs`` killed with SIGKILL leaves no vehicle behind.

Signing: every vehicle gets a private temporary directory (mode 0700, removed by ``stop()``). Given a key
(``signing_key``), the vehicle is started with ``--signing-key`` on a 0600 key file there (never the key or a
passphrase on its command line, which other users can read in ``ps``); without one, with ``--signing-state`` on a
fresh file there, so a key that an earlier session left in ``~/.local/state`` never makes our vehicle sign, and a
SETUP_SIGNING it receives dies with it.
"""

from __future__ import annotations

import atexit
import contextlib
import ctypes
import logging
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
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
        signing_key: the 32-byte key the vehicle signs with and requires (None: no key; see the module docstring).
    """

    def __init__(self, *, speed: float = 1.0, log_path: Path, extra_args: Sequence[str] = (),
                 binary: Path = SIM_BIN, signing_key: bytes | None = None) -> None:
        self.speed = speed
        self.log_path = log_path
        self.extra_args = list(extra_args)
        self.binary = binary
        self.signing_key = signing_key
        self.port = 0
        self.proc: subprocess.Popen[bytes] | None = None
        self.private_dir: Path | None = None  # the key file or the signing state, while running

    @property
    def url(self) -> str:
        """The URL the ground station listens on."""
        return f"udpin://127.0.0.1:{self.port}"

    @property
    def argv(self) -> list[str]:
        return [str(self.binary), *self.extra_args, "--speed", f"{self.speed:g}",
                "--out", f"udpout://127.0.0.1:{self.port}", *self._signing_args()]

    def _signing_args(self) -> list[str]:
        if self.private_dir is None:
            return []
        if self.signing_key is not None:
            return ["--signing-key", str(self.private_dir / "signing.key")]
        return ["--signing-state", str(self.private_dir / "signing-state.json")]

    def _make_private_dir(self) -> None:
        """The 0700 directory, and the 0600 key file in it when there is a key."""
        self.private_dir = Path(tempfile.mkdtemp(prefix="gcs-sim-signing-"))
        if self.signing_key is not None:
            fd = os.open(self.private_dir / "signing.key", os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
            with os.fdopen(fd, "w") as f:
                f.write(self.signing_key.hex() + "\n")

    @property
    def pid(self) -> int | None:
        return None if self.proc is None else self.proc.pid

    def start(self) -> None:
        """Launch the process (raises OSError if the executable cannot be started); once only."""
        if self.proc is not None:
            return
        self.port = free_udp_port()
        self.log_path.parent.mkdir(parents=True, exist_ok=True)
        self._make_private_dir()
        try:
            with self.log_path.open("wb") as out:
                self.proc = subprocess.Popen(self.argv, stdin=subprocess.DEVNULL, stdout=out,
                                             stderr=subprocess.STDOUT,
                                             preexec_fn=_die_with_parent if sys.platform == "linux" else None)
        except BaseException:
            self._remove_private_dir()
            raise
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
        self._remove_private_dir()

    def _remove_private_dir(self) -> None:
        if self.private_dir is not None:
            shutil.rmtree(self.private_dir, ignore_errors=True)
            self.private_dir = None
