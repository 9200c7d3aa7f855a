"""``--forward`` with signing, against a signing ``sim-vehicle``: the vehicle's signed frames reach the peer with
their signatures intact; a peer without the key is refused by the vehicle (counted by its own SIGN_* counters),
a peer with the key flies it (arm, disarm); our own client's signing state is untouched by the peer's frames."""

from __future__ import annotations

import asyncio
import socket
import time
from typing import Any

import pytest

from gcs.client import Vehicle
from tests.interop.signing_util import arm_frame, packer, passphrase_key

pytestmark = [pytest.mark.process]
PASSPHRASE = "forward-me"
SIGNED = 0x01  # MAVLINK_IFLAG_SIGNED


async def _until(cond: Any, timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while not cond():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        await asyncio.sleep(0.05)


@pytest.mark.timeout(90)
def test_signed_frames_pass_through_and_only_a_peer_with_the_key_commands(vehicle_process: Any) -> None:
    vp = vehicle_process("--signing-passphrase", PASSPHRASE)
    key = passphrase_key(PASSPHRASE)
    peer = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    peer.bind(("127.0.0.1", 0))
    peer.setblocking(False)
    peer_port = peer.getsockname()[1]

    async def main() -> None:
        v = await Vehicle.connect(f"udpin://127.0.0.1:{vp.port}", timeout_s=20, signing_key=key,
                                  forward=[f"udpout://127.0.0.1:{peer_port}"])
        try:
            got: list[tuple[bytes, tuple[str, int]]] = []

            def read() -> None:
                while True:
                    try:
                        got.append(peer.recvfrom(4096))
                    except BlockingIOError:
                        return

            await _until(lambda: (read(), len(got) > 20)[1], 10, "the vehicle's frames at the peer")
            mavlink2 = [d for d, _ in got if d[0] == 0xFD]
            assert mavlink2 and all(d[2] & SIGNED for d in mavlink2)  # the vehicle's signatures, passed on
            fwd_addr = got[0][1]

            def refused_unsigned() -> int:
                return v.signing.vehicle.get("unsigned", 0)

            await _until(lambda: "ok" in v.signing.vehicle, 10, "the vehicle's SIGN_* counters")
            before = refused_unsigned()
            for _ in range(3):
                peer.sendto(arm_frame(packer(None, sysid=245)), fwd_addr)  # no key: refused by the vehicle
                await asyncio.sleep(0.3)
            await _until(lambda: refused_unsigned() >= before + 3, 10, "the vehicle's refusals counted")
            assert not v.state.armed

            signer = packer(key, link_id=77, sysid=245)  # the key: the vehicle takes the peer's command
            peer.sendto(arm_frame(signer), fwd_addr)
            await _until(lambda: v.state.armed, 10, "armed by the peer's signed command")
            peer.sendto(arm_frame(signer, arm=False), fwd_addr)
            await _until(lambda: not v.state.armed, 10, "disarmed by the peer")
            assert sum(v.signing.rejected.values()) == 0  # our client refused nothing: the peer is not us
            h = v.forwarding[0]
            assert h.from_peer_frames == 5 and h.from_peer_dropped == 0
        finally:
            await v.close()

    try:
        asyncio.run(asyncio.wait_for(main(), 80))
    finally:
        peer.close()
