"""Drive a real ``mavproxy.py`` through a pipe (docs/clients.md §4 "Automating MAVProxy").

MAVProxy runs in its normal interactive mode with stdin as a pipe and stdout (stderr merged) read by a
thread into a queue, so every wait is a bounded ``expect(regex, timeout)``. Closing stdin makes it shut
down (``exit`` would be "Unknown command" without ``requireexit``). It writes only below ``workdir``: HOME
and ``--state-basedir`` point there, and the telemetry log is ``workdir/flight.tlog``.

Every output line is kept. ``expect`` searches from an *event cursor* and moves it past the match, so
events are matched in order; ``command`` moves the cursor to the point where the command was sent (what
was printed before it is not an answer to it). ``poll`` repeats a query without moving the cursor, so an
event printed while polling can still be expected afterwards.
"""

from __future__ import annotations

import os
import queue
import re
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

from tests.interop.proc_util import stop_process

VENV_BIN = Path(sys.executable).parent
MAVPROXY = VENV_BIN / "mavproxy.py"
MAVLOGDUMP = VENV_BIN / "mavlogdump.py"

Pattern = str | re.Pattern[str]


#: MAVProxy's prompt glued to the end of a printed line ("SYS_AUTOSTART    4001LOITER>").
TRAILING_PROMPT = re.compile(r"(?<=\S)(?<![A-Z_])(?:[A-Z][A-Z_]*> ?)+$")

class ExpectTimeout(AssertionError):
    pass


class MavProxy:
    """One MAVProxy process listening on ``udpin:127.0.0.1:<port>``."""

    def __init__(self, port: int, workdir: Path, *extra: str) -> None:
        self.workdir = Path(workdir)
        self.workdir.mkdir(parents=True, exist_ok=True)
        self.tlog = self.workdir / "flight.tlog"
        env = dict(os.environ, PYTHONUNBUFFERED="1", HOME=str(self.workdir))
        env.pop("DISPLAY", None)  # no map/console windows, ever
        self.argv = [sys.executable, str(MAVPROXY), f"--master=udpin:127.0.0.1:{port}",
                     "--logfile", str(self.tlog), "--state-basedir", str(self.workdir), *extra]
        self.t0 = time.monotonic()
        self.lines: list[str] = []  # MAVProxy's output, one entry a line
        self.transcript: list[str] = []  # output and our commands, with times, for failure messages
        self.cursor = 0  # index into self.lines where the next event expect starts
        self.eof = False
        self.exited_by_itself: bool | None = None  # set by close()
        self._q: queue.Queue[str | None] = queue.Queue()
        self.proc = subprocess.Popen(self.argv, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     stderr=subprocess.STDOUT, env=env, cwd=str(self.workdir))
        self._reader = threading.Thread(target=self._read, name="mavproxy-reader", daemon=True)
        self._reader.start()

    # -- output -------------------------------------------------------------------------------------
    def _read(self) -> None:
        assert self.proc.stdout is not None
        for raw in iter(self.proc.stdout.readline, b""):
            self._q.put(raw.decode("utf-8", errors="replace").rstrip("\r\n"))
        self._q.put(None)

    def _log(self, text: str) -> None:
        self.transcript.append(f"[{time.monotonic() - self.t0:7.2f}] {text}")

    def _pull(self, timeout: float) -> bool:
        """Move one line (waiting up to ``timeout``) and then all pending lines into self.lines."""
        got = False
        block = timeout > 0
        while not self.eof:
            try:
                line = self._q.get(timeout=timeout) if block else self._q.get_nowait()
            except queue.Empty:
                break
            block = False
            if line is None:
                self.eof = True
                self._log("<EOF>")
                break
            # MAVProxy's console may print its prompt ("LOITER>") right after a line, before the newline:
            # drop such a trailing prompt so that patterns anchored with $ see the line itself
            self.lines.append(TRAILING_PROMPT.sub("", line))
            self._log(line)
            got = True
        return got

    def tail(self, n: int = 50) -> str:
        return "\n".join(self.transcript[-n:])

    def _fail(self, what: str, why: str) -> ExpectTimeout:
        return ExpectTimeout(f"{what}: {why}\n--- MAVProxy output (tail) ---\n{self.tail()}")

    def expect(self, pattern: Pattern, timeout: float, what: str = "",
               start: int | None = None) -> re.Match[str]:
        """First line from the event cursor (or from ``start``) that matches ``pattern`` (re.search).

        Waits at most ``timeout`` s for it. Without ``start`` the cursor moves past the matched line.
        """
        rx = re.compile(pattern) if isinstance(pattern, str) else pattern
        i = self.cursor if start is None else start
        deadline = time.monotonic() + timeout
        while True:
            while i < len(self.lines):
                m = rx.search(self.lines[i])
                i += 1
                if m:
                    if start is None:
                        self.cursor = i
                    return m
            left = deadline - time.monotonic()
            if self.eof:
                raise self._fail(what or "expect", f"MAVProxy exited before /{rx.pattern}/")
            if left <= 0:
                raise self._fail(what or "expect", f"no /{rx.pattern}/ within {timeout:g} s")
            self._pull(min(left, 0.25))

    def seen(self, pattern: Pattern) -> bool:
        """Whether any line printed so far matches (no waiting, cursor unchanged)."""
        self._pull(0)
        rx = re.compile(pattern) if isinstance(pattern, str) else pattern
        return any(rx.search(line) for line in self.lines)

    def idle(self, seconds: float) -> None:
        """Collect output for ``seconds`` (the pause between two queries of a bounded polling loop)."""
        end = time.monotonic() + seconds
        while not self.eof and (left := end - time.monotonic()) > 0:
            self._pull(left)

    # -- input --------------------------------------------------------------------------------------
    def send(self, command: str) -> int:
        """Send one command line; returns the index of the first output line that can answer it."""
        assert self.proc.stdin is not None
        self._pull(0)
        mark = len(self.lines)
        self._log(f">>> {command}")
        self.proc.stdin.write((command + "\n").encode())
        self.proc.stdin.flush()
        return mark

    def command(self, command: str, pattern: Pattern, timeout: float, what: str = "",
                advance: bool = True) -> re.Match[str]:
        """Send a command and expect ``pattern`` among the lines printed after it.

        With ``advance`` the event cursor moves to where the command was sent.
        """
        mark = self.send(command)
        if advance:
            self.cursor = max(self.cursor, mark)
        return self.expect(pattern, timeout, what or command, start=mark)

    def poll(self, command: str, pattern: Pattern, ok: Callable[[re.Match[str]], bool], timeout: float,
             what: str = "", every: float = 0.1) -> re.Match[str]:
        """Repeat ``command`` until its answer matches ``pattern`` and ``ok(match)``, for at most ``timeout``
        s. The event cursor does not move."""
        deadline = time.monotonic() + timeout
        while True:
            m = self.command(command, pattern, 3.0, what or command, advance=False)
            if ok(m):
                return m
            if time.monotonic() >= deadline:
                raise self._fail(what or command, f"last answer {m[0]!r} not acceptable after {timeout:g} s")
            self.idle(every)

    # -- end ----------------------------------------------------------------------------------------
    def close(self, timeout: float = 10.0) -> int | None:
        """Close stdin (MAVProxy's way to quit), wait, then terminate/kill. Returns the exit status."""
        if self.proc.stdin is not None and not self.proc.stdin.closed:
            try:
                self.proc.stdin.close()
            except OSError:
                pass
        try:
            self.proc.wait(timeout=timeout)
            if self.exited_by_itself is None:
                self.exited_by_itself = True
        except subprocess.TimeoutExpired:
            self.exited_by_itself = False
            stop_process(self.proc)
        self._reader.join(timeout=2)
        self._pull(0)
        return self.proc.returncode


def mavlogdump(tlog: Path, types: str, timeout: float = 30.0) -> str:
    """``mavlogdump.py --show-source --types TYPES TLOG`` (bounded); returns its stdout."""
    r = subprocess.run([sys.executable, str(MAVLOGDUMP), "--show-source", "--types", types, str(tlog)],
                       capture_output=True, text=True, timeout=timeout)
    assert r.returncode == 0, f"mavlogdump.py failed ({r.returncode}):\n{r.stderr[-2000:]}"
    return r.stdout
