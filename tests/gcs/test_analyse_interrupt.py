"""Ctrl+C in ``gcs analyse`` (a real process and a real SIGINT): one file after the other, and on a LocalCluster;
either way it stops, prints one ``interrupted`` line, writes nothing and exits with 130, its Dask workers gone.
The one-by-one run starts with SIGINT ignored, as a shell's background job does."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.gcs.analyse_logs import SynthFlight, constant, write_flight

pytestmark = pytest.mark.process

ROOT = Path(__file__).resolve().parents[2]
COPIES = 40  # the same 60-s flight, given this many times: ~0.3 s each, far longer than the wait for SIGINT


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])])
    return env


def _ppid(pid: int) -> int | None:
    try:
        return int(Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[1])
    except (OSError, IndexError, ValueError):
        return None


def _descendants(pid: int) -> set[int]:
    parents = {int(p.name): _ppid(int(p.name)) for p in Path("/proc").iterdir() if p.name.isdigit()}
    found, frontier = set(), {pid}
    while frontier:
        frontier = {child for child, parent in parents.items() if parent in frontier} - found
        found |= frontier
    return found


def _alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except (OSError, IndexError):
        return False


@pytest.fixture(scope="module")
def flight(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_flight(tmp_path_factory.mktemp("interrupt") / "f60.mcap",
                        SynthFlight(pos=constant((0.05, 0.0, 1.0)), duration_s=60.0, gust_s=(10.0, 50.0)))


def _interrupt(argv: list[str], ready: object, *, ignore_sigint: bool, deadline_s: float = 120.0,
               ) -> tuple[int, str, str, set[int]]:
    """Run ``gcs analyse ARGV``, wait until ``ready(stderr so far)`` holds, send SIGINT; (exit status, stdout,
    stderr, the processes it had started)."""
    preexec = (lambda: signal.signal(signal.SIGINT, signal.SIG_IGN)) if ignore_sigint else None
    p = subprocess.Popen([sys.executable, "-m", "gcs", "analyse", *argv], env=_env(), stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, preexec_fn=preexec)
    try:
        assert p.stderr is not None
        os.set_blocking(p.stderr.fileno(), False)
        seen = b""
        deadline = time.monotonic() + deadline_s
        while not ready(seen.decode(errors="replace")):  # type: ignore[operator]
            assert p.poll() is None and time.monotonic() < deadline, seen.decode(errors="replace")
            seen += p.stderr.read() or b""
            time.sleep(0.05)
        children = _descendants(p.pid)
        p.send_signal(signal.SIGINT)
        out, rest = p.communicate(timeout=30)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait(timeout=10)
    return p.returncode, out.decode(errors="replace"), (seen + rest).decode(errors="replace"), children


def test_ctrl_c_one_file_after_the_other_started_with_sigint_ignored(flight: Path, tmp_path: Path) -> None:
    missing = tmp_path / "missing.mcap"  # its error line says the loop over the files has begun
    js = tmp_path / "r.json"
    rc, out, err, _ = _interrupt([str(missing), *[str(flight)] * COPIES, "--json", str(js), "--plot",
                                  str(tmp_path / "png")], lambda s: "missing.mcap: no such file" in s,
                                 ignore_sigint=True)
    assert rc == 130, err
    lines = err.strip().splitlines()
    assert "Traceback" not in err and len(lines) == 2, err
    m = re.fullmatch(r"gcs analyse: interrupted: (\d+) files analysed; no report, JSON or summary written", lines[-1])
    assert m is not None, lines[-1]
    assert int(m.group(1)) < COPIES  # stopped part-way
    assert out == "" and not js.exists() and not (tmp_path / "png").exists()


def test_ctrl_c_on_a_local_cluster_cancels_and_ends_the_workers(flight: Path, tmp_path: Path) -> None:
    png, summary, js = tmp_path / "png", tmp_path / "s.parquet", tmp_path / "r.json"
    rc, out, err, children = _interrupt(
        [*[str(flight)] * COPIES, "--workers", "1", "--summary", str(summary), "--json", str(js), "--plot", str(png)],
        lambda _s: png.is_dir() and any(png.glob("*.png")), ignore_sigint=False)  # a worker is through a file
    assert rc == 130, err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    m = re.fullmatch(rf"gcs analyse: interrupted: (\d+) of {COPIES} files analysed; no report, JSON or summary "
                     "written", err.strip())
    assert m is not None, err
    assert int(m.group(1)) < COPIES
    assert out == "" and not summary.exists() and not js.exists()
    assert children, "no worker process was seen"
    deadline = time.monotonic() + 10.0
    while any(_alive(pid) for pid in children) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not [pid for pid in children if _alive(pid)]
