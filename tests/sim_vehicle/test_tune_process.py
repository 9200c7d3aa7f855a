"""``python -m sim_vehicle tune`` as a process: on a LocalCluster of two workers (the same bytes as in this
process), an unreachable scheduler, and Ctrl+C (a real SIGINT). Each starts processes on a 2-core machine."""

from __future__ import annotations

import json
import os
import re
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from sim_vehicle.campaign import cli as campaign_cli
from sim_vehicle.cli import main
from sim_vehicle.tune import TuneConfig, run_tune, write_outputs
from tests.cli_main import call_main

pytestmark = pytest.mark.process

ROOT = Path(__file__).resolve().parents[2]


def _env() -> dict[str, str]:
    """The environment of a child: this checkout first on the path, one numba thread."""
    env = dict(os.environ, NUMBA_NUM_THREADS="1")
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])])
    return env


def test_tune_on_a_local_cluster_writes_what_in_process_writes(tmp_path: Path) -> None:
    out = tmp_path / "dask"
    proc = subprocess.run([sys.executable, "-m", "sim_vehicle", "tune", "--law", "tsta", "--scenario", "exp1",
                           "--train-seeds", "0:6", "--test-seeds", "50:56", "--trials", "3", "--duration", "8",
                           "--workers", "2", "--out", str(out)],
                          env=_env(), capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, proc.stderr
    assert len(re.findall(r"^tune tsta trial \d \(\d/3\)", proc.stderr, re.M)) == 3, proc.stderr
    assert "best trial" in proc.stdout or "no feasible trial" in proc.stdout
    here = write_outputs(run_tune(TuneConfig(law="tsta", train_seeds=(0, 6), test_seeds=(50, 56), trials=3,
                                             duration_s=8.0)), tmp_path / "here")
    for path in here:
        assert (out / path.name).read_bytes() == path.read_bytes(), path.name  # Dask == in process, bit for bit
    doc = json.loads((out / "report.json").read_text())
    assert doc["start"]["test"]["n"] == 6 and len(doc["trials"]) == 3


def test_an_unreachable_scheduler_is_one_line_and_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                                         monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(campaign_cli, "CONNECT_TIMEOUT_S", 1.0)
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        addr = f"tcp://127.0.0.1:{s.getsockname()[1]}"  # nothing listens there once closed
    code, _, err = call_main(main, ["tune", "--law", "astrl", "--scenario", "exp1", "--scheduler", addr,
                                    "--out", tmp_path / "o"], capsys)
    assert code == 2
    assert f"cannot reach scheduler {addr}" in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "o" / "report.json").exists()


def test_ctrl_c_stops_writes_the_trials_done_and_exits_130(tmp_path: Path) -> None:
    out = tmp_path / "t"
    p = subprocess.Popen([sys.executable, "-m", "sim_vehicle", "tune", "--law", "astrl", "--scenario", "exp1",
                          "--train-seeds", "0:4", "--trials", "1000", "--workers", "0", "--out", str(out)],
                         env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        assert p.stderr is not None
        os.set_blocking(p.stderr.fileno(), False)
        seen = b""
        deadline = time.monotonic() + 120.0
        while not re.search(rb"trial +2 \(", seen):  # three trials done
            assert p.poll() is None and time.monotonic() < deadline, seen.decode(errors="replace")
            seen += p.stderr.read() or b""
            time.sleep(0.05)
        p.send_signal(signal.SIGINT)
        stdout, rest = p.communicate(timeout=30)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait(timeout=10)
    err = (seen + rest).decode(errors="replace")
    assert p.returncode == 130, err
    m = re.search(r"interrupted: (\d+) of 1000 trials finished and written", err)
    assert m is not None, err
    n = int(m.group(1))
    assert 3 <= n < 1000
    doc = json.loads((out / "report.json").read_text())
    assert doc["interrupted"] is True and len(doc["trials"]) == n and doc["tuned"]["test"] is None
    tuned = json.loads((out / "preset.json").read_text())["tuned"]
    assert tuned["trials"] == n and tuned["interrupted"] is True
    assert b"wrote" in stdout
