"""Real PX4 SITL in the loop (``make test-px4``): PX4 v1.18 airframe 10016 (``none_iris``, stock parameters)
flying our Iris through ``sim-vehicle hil --airframe iris`` (``px4_iris``), and airframe 10040 (SIH, PX4's
built-in simulator, no simulator of ours: ``px4_sih``).

PX4 is not part of this repository and CI never builds it (docs/px4-sitl.md says how). These tests run only
when ``PX4_BUILD`` names a build directory (``.../build/px4_sitl_default``) *and* ``PX4_NETNS=1`` says they
run in a private network namespace, as ``make test-px4`` arranges: PX4 binds 0.0.0.0 on fixed ports (4560,
14550, 14540, 18570, ...) that a private namespace keeps off the machine's network. Otherwise every test here
is skipped, and says why.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

from tests.interop.proc_util import stop_process

PX4_BUILD = os.environ.get("PX4_BUILD", "")
IN_NETNS = os.environ.get("PX4_NETNS") == "1"
AIRFRAME_IRIS = 10016
#: PX4's instance (-i N, env PX4_INSTANCE, default 0): it locks /tmp/px4-sock-N and /tmp/px4_lock-N (left behind
#: by a PX4 that crashed) and connects to the simulator on TCP 4560 + N; a network namespace does not separate /tmp
INSTANCE = int(os.environ.get("PX4_INSTANCE", "0"))
PX4_LOCKS = (f"/tmp/px4-sock-{INSTANCE}", f"/tmp/px4_lock-{INSTANCE}")
GCS_PORT = 14550  # PX4's ground-station link sends here (QGroundControl's port, any instance); the bridge's --out too
API_PORT = 14540 + INSTANCE  # PX4's API link (MAVSDK's port)
AIRFRAME_SIH = 10040


def px4_skip_reason() -> str | None:
    if not PX4_BUILD:
        return "PX4_BUILD is not set (a PX4 SITL build directory; docs/px4-sitl.md): PX4 flights skipped"
    if not (Path(PX4_BUILD) / "bin" / "px4").is_file():
        return f"PX4_BUILD={PX4_BUILD} has no bin/px4: PX4 flights skipped"
    if not IN_NETNS:
        return "not in a private network namespace (PX4 binds fixed ports on 0.0.0.0): run `make test-px4`"
    return None


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    reason = px4_skip_reason()
    if reason is None:
        return
    for item in items:
        if "tests/px4/" in str(item.fspath).replace(os.sep, "/"):
            item.add_marker(pytest.mark.skip(reason=reason))


@dataclass
class Px4Sitl:
    """A running PX4 and the bridge it flies; ``log`` is PX4's console log, ``wd`` its working directory
    (its ULogs are under ``wd/log``)."""

    px4: subprocess.Popen[bytes]
    bridge: subprocess.Popen[bytes]
    wd: Path
    log: Path
    bridge_log: Path

    def px4_text(self) -> str:
        return self.log.read_text(errors="replace")

    def ulogs(self) -> list[Path]:
        return sorted(self.wd.glob("log/*/*.ulg"))


def _start_px4(tmp: Path, *, seed: int = 0, speed: float = 0.0) -> Px4Sitl:
    for lock in PX4_LOCKS:
        Path(lock).unlink(missing_ok=True)
    wd = tmp / "px4-wd"
    wd.mkdir()
    bridge_log = tmp / "hil.log"
    repo = Path(__file__).resolve().parents[2]
    bridge = subprocess.Popen(
        [sys.executable, "-m", "sim_vehicle", "hil", "--airframe", "iris", "--seed", str(seed),
         "--speed", str(speed), "--autopilot", f"tcpin://127.0.0.1:{4560 + INSTANCE}",
         "--out", f"udpout://127.0.0.1:{GCS_PORT}"],
        cwd=repo, stdout=bridge_log.open("wb"), stderr=subprocess.STDOUT)
    deadline = time.monotonic() + 30.0
    while "sim-vehicle hil up" not in bridge_log.read_text(errors="replace"):
        if bridge.poll() is not None or time.monotonic() > deadline:
            stop_process(bridge)
            raise RuntimeError(f"sim-vehicle hil did not start: {bridge_log.read_text(errors='replace')}")
        time.sleep(0.1)
    log = tmp / "px4.log"
    px4 = _launch_px4(AIRFRAME_IRIS, wd, log, PX4_SIM_HOST_ADDR="127.0.0.1")
    return Px4Sitl(px4, bridge, wd, log, bridge_log)


def _launch_px4(airframe: int, wd: Path, log: Path, **env: str) -> subprocess.Popen[bytes]:
    """``px4 -i INSTANCE -d -w WD ETC`` with PX4_SYS_AUTOSTART=airframe (and ``env``), its console into ``log``."""
    build = Path(PX4_BUILD)
    return subprocess.Popen([str(build / "bin" / "px4"), "-i", str(INSTANCE), "-d", "-w", str(wd), str(build / "etc")],
                            cwd=wd, env=dict(os.environ, PX4_SYS_AUTOSTART=str(airframe), **env),
                            stdout=log.open("wb"), stderr=subprocess.STDOUT)


def _stop_px4(px4: subprocess.Popen[bytes]) -> None:
    if px4.poll() is None:
        px4.send_signal(signal.SIGINT)  # PX4 shuts down cleanly on SIGINT (its ULog is closed)
        try:
            px4.wait(timeout=15.0)
        except subprocess.TimeoutExpired:
            stop_process(px4)


def _stop(sitl: Px4Sitl) -> None:
    _stop_px4(sitl.px4)
    stop_process(sitl.bridge)
    for lock in PX4_LOCKS:
        Path(lock).unlink(missing_ok=True)


@pytest.fixture
def px4_iris(tmp_path: Path) -> Iterator[Px4Sitl]:
    """PX4 10016 + ``sim-vehicle hil --airframe iris`` (seed 0, as fast as PX4 answers), stopped afterwards."""
    sitl = _start_px4(tmp_path)
    try:
        yield sitl
    finally:
        _stop(sitl)


@dataclass
class Px4Sih:
    """A running PX4 SIH (10040): ``log`` is its console log, ``wd`` its working directory, ``sysid`` its
    MAVLink system id (instance + 1)."""

    px4: subprocess.Popen[bytes]
    wd: Path
    log: Path
    sysid: int

    def px4_text(self) -> str:
        return self.log.read_text(errors="replace")


@pytest.fixture
def px4_sih(tmp_path: Path) -> Iterator[Px4Sih]:
    """PX4 SIH (airframe 10040, instance ``INSTANCE``), stock parameters, stopped afterwards. It sends to
    udp 127.0.0.1:GCS_PORT from its first seconds; connecting (and waiting for its home) is the test's."""
    for lock in PX4_LOCKS:
        Path(lock).unlink(missing_ok=True)
    wd = tmp_path / "px4-sih-wd"
    wd.mkdir()
    log = tmp_path / "px4-sih.log"
    px4 = _launch_px4(AIRFRAME_SIH, wd, log)
    try:
        yield Px4Sih(px4, wd, log, INSTANCE + 1)
    finally:
        _stop_px4(px4)
        for lock in PX4_LOCKS:
            Path(lock).unlink(missing_ok=True)
