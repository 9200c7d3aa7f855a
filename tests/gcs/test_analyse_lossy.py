"""``gcs analyse`` of a real recording made through a lossy link: a real ``sim-vehicle``, our recording client,
and a proxy that drops a fixed, seeded pattern of the vehicle's datagrams (long bursts of up to 1,000 frames,
several 8-bit wraps, and 3 % scattered). The analysis must report exactly the frames that are missing between
the first and the last recorded frame: the proxy logs every frame of the vehicle in send order, byte for byte
(and whether it forwarded it), loopback UDP keeps the order, so the recorded frames (``/mavlink/raw``) are a
subsequence of that log; aligning the two by the frames' bytes gives the truth, kernel losses between proxy
and client included. (Matching by sequence number alone slips by 256 over a long kernel-dropped burst.)"""

from __future__ import annotations

import asyncio
import base64
import json
import random
import socket
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest
from mcap.reader import make_reader

from gcs.client import Vehicle
from gcs.recorder import Recorder
from link import transport_udp
from tests.gcs.lossy_proxy import DropProxy
from tests.interop.conftest import VehicleProc, vehicle_process  # noqa: F401  (fixture)

GCS = Path(sys.executable).parent / "gcs"
BURSTS = [(1000, 300), (2000, 257), (3000, 1000), (5000, 129), (6000, 600)]  # (first datagram, length)
TOTAL = 8000  # datagrams forwarded or dropped before the recording stops


def drop_pattern(seed: int = 5) -> set[int]:
    rng = random.Random(seed)
    out = {k for start, n in BURSTS for k in range(start, start + n)}
    out |= {k for k in range(200, TOTAL - 200) if rng.random() < 0.03}
    return out


def recorded_frames(path: Path) -> list[bytes]:
    """The bytes of system 1 component 1's received frames in the file, in file (receive) order."""
    out = []
    with open(path, "rb") as f:
        for _s, _ch, m in make_reader(f).iter_messages(topics=["/mavlink/raw"], log_time_order=False):
            o = json.loads(m.data)
            if o["dir"] == "rx" and (o["_sysid"], o["_compid"]) == (1, 1):
                out.append(base64.b64decode(o["b64"]))
    return out


def missing_between(log: list[tuple[int, int, bool, bytes]], frames: list[bytes]) -> int:
    """Frames of the proxy's log (compid 1) between the first and the last recorded frame that the recording
    lacks: the recording aligned, by bytes, as a subsequence of the forwarded frames."""
    sent = [(raw, fw) for comp, _seq, fw, raw in log if comp == 1]
    i, first, matched = 0, None, 0
    for raw in frames:
        while i < len(sent) and not (sent[i][1] and sent[i][0] == raw):
            i += 1
        assert i < len(sent), "the recording is not a subsequence of what the proxy forwarded"
        first = i if first is None else first
        matched += 1
        i += 1
    assert first is not None
    return (i - first) - matched


@pytest.mark.parametrize("case", ["proxy-drops", "starved-client"])
def test_recording_through_a_lossy_link_reports_every_lost_frame(
        case: str, vehicle_process: Callable[..., VehicleProc], tmp_path: Path,  # noqa: F811
        monkeypatch: pytest.MonkeyPatch) -> None:
    """proxy-drops: the seeded pattern above. starved-client: nothing dropped on purpose, but the client's
    event loop is blocked for 2.5 s twice (a busy UI): its socket queue fills and the kernel drops the rest,
    then the queued frames are read at once — a receiver stall and a burst hidden in it. (The client asks for
    a 4-MiB receive buffer, which holds 2.5 s of this stream; the case gives it Linux's usual 64 KiB.)"""
    if case == "starved-client":
        monkeypatch.setattr(transport_udp, "RECV_BUFFER_BYTES", 64 * 1024)
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    client_port = s.getsockname()[1]
    s.close()
    dropped = drop_pattern() if case == "proxy-drops" else set()
    proxy = DropProxy(client_port, drop=lambda k: k in dropped, paused=True)
    vp = vehicle_process(port=proxy.port)
    path = tmp_path / "lossy.mcap"

    async def main() -> None:
        with Recorder(path) as rec:
            connect = asyncio.create_task(Vehicle.connect(f"udpin://127.0.0.1:{client_port}", timeout_s=20,
                                                          recorder=rec))
            await asyncio.sleep(0.5)  # the client's socket is bound: from now on the proxy counts
            proxy.paused = False
            v = await asyncio.wait_for(connect, 25)
            try:
                deadline = time.monotonic() + 120
                blocks = [2000, 5000] if case == "starved-client" else []
                while proxy.datagrams < TOTAL:
                    if blocks and proxy.datagrams >= blocks[0]:
                        blocks.pop(0)
                        time.sleep(2.5)  # noqa: ASYNC251 - on purpose: the loop is starved
                    assert time.monotonic() < deadline, f"vehicle too slow: {proxy.datagrams} datagrams"
                    await asyncio.sleep(0.1)
                proxy.paused = True
                await asyncio.sleep(1.0)  # what was forwarded has arrived (or the kernel lost it)
            finally:
                await asyncio.wait_for(v.close(), 10)

    try:
        asyncio.run(main())
    finally:
        proxy.close()
        vp.stop()
    r = subprocess.run([str(GCS), "analyse", str(path), "--json", "-"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    (f,) = json.loads(r.stdout)["files"]
    (src,) = [x for x in f["link"]["sources"] if (x["sysid"], x["compid"]) == (1, 1)]
    frames = recorded_frames(path)
    (tmp_path / "proxy-log.json").write_text(json.dumps([(c, q, fw, raw.hex()) for c, q, fw, raw in proxy.log]))
    truth = missing_between(proxy.log, frames) + proxy.upstream_by[1]
    print(f"proxy dropped {proxy.dropped_by[1]} frames of 1/1, forwarded {proxy.forwarded_by[1]}, upstream "
          f"{proxy.upstream_by[1]}; recorded {len(frames)}, missing {truth}; analysis: {src}")
    assert src["received"] == len(frames)
    assert src["lost"] == truth
    if case == "proxy-drops":
        assert proxy.dropped_by[1] > 2000 and src["longest_burst"] >= 1000 and src["bursts"] >= len(BURSTS)
    else:
        assert truth > 256, "the starved client lost nothing: the case did not happen"
    assert f["skipped_messages"] == {}
