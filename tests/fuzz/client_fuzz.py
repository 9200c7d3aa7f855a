"""The client fuzz: a real ``sim-vehicle`` process, ``gcs.client.Vehicle`` connected to it over 127.0.0.1 UDP
with a recorder, and ``count`` hostile datagrams (tests/fuzz/datagrams.py) sent to the client's port from
another socket. Measured while and after: the client's tasks stay alive, no non-finite position in the state,
bounded peers / queues / STATUSTEXT list, real telemetry and a parameter round trip afterwards, and the
recording analyses with ``gcs analyse``. Used by tests/fuzz/test_fuzz_client.py and ``python -m tests.fuzz``."""

from __future__ import annotations

import asyncio
import math
import os
import subprocess
import sys
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

from tests.fuzz.datagrams import send

BIN = Path(sys.executable).parent


def rss_mb() -> float:
    """This process's resident memory, MB (Linux /proc)."""
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 1e6


@dataclass
class FuzzReport:
    count: int
    seed: int
    sent: Counter[str] = field(default_factory=Counter)
    wall_s: float = 0.0
    frames_in: int = 0
    bad: int = 0
    unknown: int = 0
    recv_dropped: int = 0
    nonfinite: dict[str, int] = field(default_factory=dict)
    state_checks: int = 0
    nonfinite_positions_seen: int = 0  # must be 0
    tasks_alive: bool = True
    max_peers: int = 0
    evicted: int = 0
    max_inbox: int = 0
    max_queue: int = 0
    max_statustext: int = 0
    rss_before_mb: float = 0.0
    rss_after_mb: float = 0.0
    positions_after: int = 0  # real LOCAL_POSITION_NED samples in the 3 s after the fuzz
    position_after_enu: tuple[float, float, float] | None = None
    time_boot_advancing: bool = False
    param_after: float | None = None  # CTL_LAW read back after the fuzz
    analyse_rc: int | None = None
    analyse_out: str = ""
    recording: Path | None = None

    def problems(self) -> list[str]:
        """What went wrong (empty: the client held up)."""
        p = []
        if not self.tasks_alive:
            p.append("a client task ended")
        if self.nonfinite_positions_seen:
            p.append(f"{self.nonfinite_positions_seen} non-finite positions in the state")
        if self.max_peers > 64:
            p.append(f"{self.max_peers} peers tracked")
        if self.max_statustext > 200 or self.max_queue > 256 or self.max_inbox > 1024:
            p.append(f"queues: statustext {self.max_statustext}, messages {self.max_queue}, inbox {self.max_inbox}")
        if self.positions_after < 20 or not self.time_boot_advancing:
            p.append(f"after the fuzz: {self.positions_after} positions, clock advancing {self.time_boot_advancing}")
        pos = self.position_after_enu
        if pos is None or not all(math.isfinite(x) and abs(x) < 1.0 for x in pos):
            p.append(f"state position after the fuzz {pos} (the vehicle sits at home)")
        if self.param_after is None:
            p.append("no parameter answer after the fuzz")
        if self.analyse_rc != 0 or "Traceback" in self.analyse_out:
            p.append(f"gcs analyse exit {self.analyse_rc}: {self.analyse_out[-300:]}")
        return p


async def _monitor(v: object, rep: FuzzReport, stop: asyncio.Event) -> None:
    while not stop.is_set():
        s = v.state  # type: ignore[attr-defined]
        rep.state_checks += 1
        for pos in (s.position_enu, s.position_ned, s.velocity_ned, s.attitude_deg):
            if pos is not None and not all(math.isfinite(x) for x in pos):
                rep.nonfinite_positions_seen += 1
        rep.tasks_alive &= not any(t.done() for t in v._tasks)  # type: ignore[attr-defined]
        rep.max_peers = max(rep.max_peers, len(v._peers.peers))  # type: ignore[attr-defined]
        rep.max_inbox = max(rep.max_inbox, v._transport._inbox.qsize())  # type: ignore[attr-defined]
        qs = [q.qsize() for qq in v._message_queues.values() for q in qq]  # type: ignore[attr-defined]
        rep.max_queue = max([rep.max_queue, *qs])
        rep.max_statustext = max(rep.max_statustext, len(s.statustext))
        await asyncio.sleep(0.02)


async def _positions(v: object, n: int, timeout_s: float) -> list[object]:
    got: list[object] = []

    async def take() -> None:
        async for m in v.messages("LOCAL_POSITION_NED"):  # type: ignore[attr-defined]
            got.append(m)
            if len(got) >= n:
                return

    try:
        await asyncio.wait_for(take(), timeout_s)
    except TimeoutError:
        pass
    return got


async def fuzz_client(count: int, seed: int, out_dir: Path) -> FuzzReport:
    from gcs.client import Vehicle
    from gcs.recorder import Recorder
    from gcs.sim_process import SimVehicle

    rep = FuzzReport(count=count, seed=seed, recording=out_dir / "fuzz.mcap")
    sim = SimVehicle(speed=1.0, log_path=out_dir / "sim-vehicle.log")
    rec = Recorder(rep.recording)
    v = None
    try:
        sim.start()
        v = await Vehicle.connect(sim.url, recorder=rec, timeout_s=60.0)
        before = await _positions(v, 10, 10.0)
        assert len(before) >= 10, "no position telemetry before the fuzz"
        rep.rss_before_mb = rss_mb()
        stop = asyncio.Event()
        mon = asyncio.create_task(_monitor(v, rep, stop))
        t0 = time.monotonic()
        rep.sent = await asyncio.to_thread(send, sim.port, count, seed)
        rep.wall_s = time.monotonic() - t0
        # the datagrams still queued in the kernel (up to its 4-MiB buffer) are handled: wait until the
        # bad-frame counter has stood still for 1 s (bounded)
        last, quiet_since = -1, time.monotonic()
        while time.monotonic() - quiet_since < 1.0 and time.monotonic() - t0 < rep.wall_s + 120.0:
            if v._codec.stats.bad != last:
                last, quiet_since = v._codec.stats.bad, time.monotonic()
            await asyncio.sleep(0.1)
        stop.set()
        await mon
        rep.rss_after_mb = rss_mb()
        after = await _positions(v, 150, 3.0)  # 50 Hz: 3 s of real telemetry
        times = [int(m.time_boot_ms) for m in after]  # type: ignore[attr-defined]
        rep.positions_after = len(after)
        rep.time_boot_advancing = len(times) > 1 and all(b > a for a, b in zip(times, times[1:], strict=False))
        rep.position_after_enu = v.state.position_enu
        try:
            rep.param_after = await v.get_param("CTL_LAW")
        except Exception:  # noqa: BLE001 - reported as a problem
            rep.param_after = None
        st = v._codec.stats
        rep.frames_in, rep.bad, rep.unknown = st.frames_in, st.bad, st.unknown
        rep.recv_dropped = v._transport.recv_dropped
        rep.nonfinite = dict(v.state.nonfinite)
        rep.evicted = v._peers.evicted
    finally:
        if v is not None:
            await v.close()
        rec.close()
        sim.stop()
    proc = subprocess.run([str(BIN / "gcs"), "analyse", str(rep.recording)], capture_output=True, text=True,
                          timeout=300, env={**os.environ})
    rep.analyse_rc, rep.analyse_out = proc.returncode, proc.stdout + proc.stderr
    return rep
