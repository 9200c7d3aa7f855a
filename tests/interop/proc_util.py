"""Stopping the processes a test started (every test stops what it starts)."""

from __future__ import annotations

import subprocess


def stop_process(proc: subprocess.Popen, timeout_s: float = 3.0) -> int:
    """SIGTERM, then SIGKILL if it has not exited within ``timeout_s``; always reaps it. Its exit status."""
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=timeout_s)
    return int(proc.returncode)
