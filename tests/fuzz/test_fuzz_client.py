"""5 000 seeded hostile datagrams at ``gcs.client.Vehicle`` connected to a real ``sim-vehicle`` over 127.0.0.1
UDP, with a recorder (the full 100 000: ``python -m tests.fuzz``). The client's tasks survive, the state never
holds a non-finite position, peers / queues / STATUSTEXT stay bounded, real telemetry and a parameter round
trip work afterwards, and ``gcs analyse`` reads the recording without a traceback."""

from __future__ import annotations

import asyncio
from pathlib import Path

import pytest

from tests.fuzz.client_fuzz import fuzz_client
from tests.fuzz.datagrams import Fuzzer

COUNT = 5_000
SEED = 11


@pytest.mark.timeout(400)
def test_the_client_holds_up_under_fuzz(tmp_path: Path) -> None:
    rep = asyncio.run(fuzz_client(COUNT, SEED, tmp_path))
    assert rep.problems() == [], rep
    assert set(rep.sent) >= set(Fuzzer(0).kinds), rep.sent  # every kind was sent
    assert sum(rep.sent.values()) == COUNT
    # the hostile input was actually read: bad frames, unknown ids and non-finite values were seen and counted
    assert rep.bad > 500 and rep.unknown > 50 and rep.frames_in > COUNT
    assert rep.nonfinite.get("LOCAL_POSITION_NED", 0) > 10, rep.nonfinite
    # the monitor sampled the state while the fuzz ran (every 20 ms: how many times depends on the machine's speed,
    # 12 with two pytest workers on two cores, 40+ alone; it only has to have run) and spoofed sources were
    # tracked, within the cap
    assert rep.state_checks >= 3 and rep.max_peers > 10


def test_the_fuzzer_is_seeded() -> None:
    a, b, c = Fuzzer(5), Fuzzer(5), Fuzzer(6)
    one = [a.datagram() for _ in range(300)]
    assert one == [b.datagram() for _ in range(300)]
    assert one != [c.datagram() for _ in range(300)]
    assert max(len(d) for _, d in one) <= 65_507
