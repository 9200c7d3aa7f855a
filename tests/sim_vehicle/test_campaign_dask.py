"""``sim-vehicle campaign`` on Dask: a LocalCluster, a real ``dask scheduler`` with two ``dask worker``
processes on loopback, an unreachable scheduler, and Ctrl+C (a real SIGINT). Few and small: each starts
processes on a 2-core machine."""

from __future__ import annotations

import json
import os
import re
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from sim_vehicle.campaign import CampaignSpec, run_campaign
from sim_vehicle.campaign import cli as campaign_cli
from sim_vehicle.cli import main
from tests.cli_main import call_main

pytestmark = pytest.mark.process

ROOT = Path(__file__).resolve().parents[2]
SPEC = CampaignSpec("exp1", ("astrl", "pid"), (4, 7), duration_s=6.0)


def _env() -> dict[str, str]:
    """The environment of a child: this checkout first on the path, one numba thread."""
    env = dict(os.environ, NUMBA_NUM_THREADS="1")
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])])
    return env


def _tcp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _rms(rows: list[dict]) -> dict[tuple[str, int], float]:
    return {(r["law"], r["seed"]): r["rms_3d_m"] for r in rows}


def test_local_cluster_rows_equal_in_process_rows() -> None:
    in_process = run_campaign(SPEC).rows
    with campaign_cli.dask_client(None, 2) as (client, threads):
        assert threads == 1  # workers x numba threads <= cores
        result = run_campaign(SPEC, client, numba_threads=threads)
    assert not result.interrupted
    assert result.rows == in_process  # every column, bit for bit, in the same order


@pytest.fixture
def dask_cluster() -> Iterator[str]:
    """A ``dask scheduler`` and two ``dask worker`` processes on 127.0.0.1; stopped afterwards."""
    port = _tcp_port()
    addr = f"tcp://127.0.0.1:{port}"
    dask = [sys.executable, "-m", "dask"]
    procs = [subprocess.Popen([*dask, "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
                              env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        for _ in range(2):
            procs.append(subprocess.Popen([*dask, "worker", addr, "--nthreads", "1", "--no-dashboard",
                                           "--no-nanny", "--host", "127.0.0.1"],
                                          env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        from distributed import Client

        with Client(addr, timeout=60) as c:
            c.wait_for_workers(2, timeout=120)
        yield addr
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in reversed(procs):
            try:
                p.wait(timeout=5)  # they hold nothing to save: a slow graceful close is not waited for
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(timeout=10)


def test_remote_scheduler_rows_equal_in_process_and_reproduce(dask_cluster: str, tmp_path: Path,
                                                               capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = call_main(main, ["campaign", "exp1", "--laws", "astrl,pid", "--seeds", "4:7", "--duration", "6",
                                    "--scheduler", dask_cluster, "--out", tmp_path], capsys)
    assert code == 0, err
    remote = _rms(pq.read_table(tmp_path / "runs.parquet").to_pylist())
    assert remote == _rms(run_campaign(SPEC).rows)
    code, _, err = call_main(main, ["reproduce", "exp1", "--law", "pid", "--seed", "5", "--duration", "6",
                                    "--json", tmp_path / "rep.json"], capsys)
    assert code == 0, err
    assert remote[("pid", 5)] == json.loads((tmp_path / "rep.json").read_text())["laws"]["pid"]["hover"]["rms_3d_m"]


def test_an_unreachable_scheduler_is_one_line_and_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                                         monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(campaign_cli, "CONNECT_TIMEOUT_S", 1.0)
    addr = f"tcp://127.0.0.1:{_tcp_port()}"  # nothing listens there any more
    code, _, err = call_main(main, ["campaign", "exp1", "--laws", "astrl", "--seeds", "0:2",
                                    "--scheduler", addr, "--out", tmp_path], capsys)
    assert code == 2
    assert f"cannot reach scheduler {addr}" in err and len(err.strip().splitlines()) == 1, err


def test_ctrl_c_cancels_writes_what_finished_and_exits(tmp_path: Path) -> None:
    out = tmp_path / "camp"
    p = subprocess.Popen([sys.executable, "-m", "sim_vehicle", "campaign", "exp1", "--laws", "astrl",
                          "--seeds", "0:400", "--workers", "1", "--out", str(out)],
                         env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        assert p.stderr is not None
        os.set_blocking(p.stderr.fileno(), False)
        seen = b""
        deadline = time.monotonic() + 120.0
        while not re.search(rb"campaign +[1-9]\d*/400", seen):  # some runs finished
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
    m = re.search(r"interrupted: (\d+) of 400 runs finished and written", err)
    assert m is not None, err
    n = int(m.group(1))
    assert 0 < n < 400
    rows = pq.read_table(out / "runs.parquet").to_pylist()
    assert len(rows) == n and json.loads((out / "report.json").read_text())["laws"]["astrl"]["n"] == n
    assert b"runs " in stdout
