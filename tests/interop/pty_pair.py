"""A null-modem for serial-link tests: two pseudo-terminals joined by a thread that copies between their masters."""

from __future__ import annotations

import contextlib
import os
import pty
import select
import threading
import tty
from collections.abc import Iterator


@contextlib.contextmanager
def null_modem() -> Iterator[tuple[str, str]]:
    """Two pty slaves joined by a thread copying between their masters: (device A, device B)."""
    m1, s1 = pty.openpty()
    m2, s2 = pty.openpty()
    fds = [m1, s1, m2, s2]
    for fd in fds:
        tty.setraw(fd)
    stop = threading.Event()

    def pump() -> None:
        while not stop.is_set():
            r, _, _ = select.select([m1, m2], [], [], 0.1)
            for fd in r:
                try:
                    data = os.read(fd, 65536)
                except OSError:
                    return
                os.write(m2 if fd == m1 else m1, data)

    th = threading.Thread(target=pump, daemon=True)
    th.start()
    try:
        yield os.ttyname(s1), os.ttyname(s2)
    finally:
        stop.set()
        th.join(timeout=2)
        for fd in fds:
            with contextlib.suppress(OSError):
                os.close(fd)
