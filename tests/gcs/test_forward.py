"""``gcs.client.forward``: what a forward output relays and what it drops (loopback UDP, ports chosen by the OS).

Every wait is bounded; every socket is closed.
"""

from __future__ import annotations

import asyncio
import socket

import pytest

from gcs.client.commands import Commands
from gcs.client.forward import Forwarder
from link.codec import Codec, Frame
from link.dialect import mav


def _heartbeat(codec: Codec) -> bytes:
    return codec.encode(mav.MAVLink_heartbeat_message(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 4, 3))


@pytest.mark.timeout(30)
def test_forward_relays_valid_frames_unchanged_and_drops_garbage() -> None:
    async def main() -> None:
        to_vehicle: list[bytes] = []
        fwd = await Forwarder.open(["udpin://127.0.0.1:0"], to_vehicle.append)
        peer = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        peer.bind(("127.0.0.1", 0))
        peer.setblocking(False)
        try:
            out = fwd._outputs[0].transport
            addr = out.local_address
            assert addr is not None
            # before the peer sent a valid frame, the vehicle's frames have nowhere to go (no reflection)
            vehicle = Codec(sysid=1, compid=1)
            raw = vehicle.encode(mav.MAVLink_attitude_message(1, 0.1, 0.2, 0.3, 0, 0, 0))
            frame = Codec(sysid=255, compid=190).decode(raw)
            fwd.from_vehicle(frame)
            assert out.send_errors == 1
            # garbage, a bad CRC and an unknown message id: dropped, never relayed
            mavsdk = Codec(sysid=245, compid=190)
            bad = bytearray(_heartbeat(mavsdk))
            bad[-1] ^= 0xFF
            unknown = bytes([0xFD, 1, 0, 0, 7, 245, 190, 0x39, 0x30, 0x00, 0x00, 0x12, 0x34])  # id 12345
            for data in (b"hello, not mavlink", bytes(bad), unknown):
                peer.sendto(data, addr)
            good = _heartbeat(mavsdk)
            peer.sendto(good + b"\x00garbage", addr)
            deadline = asyncio.get_running_loop().time() + 5
            while not to_vehicle and asyncio.get_running_loop().time() < deadline:
                await asyncio.sleep(0.01)
            await asyncio.sleep(0.1)
            assert to_vehicle == [good]  # bytes unchanged, the trailing garbage cut off
            h = fwd.health[0]
            assert h.from_peer_frames == 1 and h.from_peer_dropped >= 3 and h.same_identity == 0
            # now the peer is known: the vehicle's frame reaches it as it was received
            fwd.from_vehicle(frame)
            got = b""
            for _ in range(100):
                try:
                    got = peer.recv(65535)
                    break
                except BlockingIOError:
                    await asyncio.sleep(0.02)
            assert got == raw and fwd.health[0].to_peer_frames == 2
            # a peer using our own identity is counted (its answers cannot be told from ours)
            peer.sendto(_heartbeat(Codec(sysid=255, compid=190)), addr)
            for _ in range(100):
                if fwd.health[0].same_identity:
                    break
                await asyncio.sleep(0.02)
            assert fwd.health[0].same_identity == 1
        finally:
            peer.close()
            await fwd.close()

    asyncio.run(main())


@pytest.mark.process
def test_forward_output_that_cannot_be_opened_raises_one_line() -> None:
    from link.errors import TransportError

    async def main() -> None:
        with pytest.raises(TransportError, match=r"^forward udpin://8\.8\.8\.8:5: .*cannot open"):
            await Forwarder.open(["udpin://8.8.8.8:5"], lambda data: None)

    asyncio.run(main())


def test_our_commands_ignore_an_ack_meant_for_a_forward_peer() -> None:
    """The vehicle answers a MAVSDK (245/190) behind our forward: that COMMAND_ACK must not end our command."""

    async def main() -> None:
        sent: list[object] = []
        loop = asyncio.get_running_loop()
        cmds = Commands(lambda out: sent.extend(out.messages), loop, record_event=lambda k, d: None,
                        on_rtt=lambda rtt: None)
        cmds.attach(1)
        task = asyncio.create_task(cmds.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1.0))
        await asyncio.sleep(0.01)
        vehicle, rx = Codec(sysid=1, compid=1), Codec(sysid=255, compid=190)

        def ack(target_sys: int, target_comp: int) -> Frame:
            m = mav.MAVLink_command_ack_message(mav.MAV_CMD_COMPONENT_ARM_DISARM, mav.MAV_RESULT_DENIED, 0, 0,
                                                target_sys, target_comp)
            return rx.decode(vehicle.encode(m))[0]

        cmds.handle(ack(245, 190), loop.time())
        await asyncio.sleep(0.01)
        assert not task.done()  # MAVSDK's answer: not ours
        ok = mav.MAVLink_command_ack_message(mav.MAV_CMD_COMPONENT_ARM_DISARM, mav.MAV_RESULT_ACCEPTED, 0, 0, 255, 190)
        cmds.handle(rx.decode(vehicle.encode(ok))[0], loop.time())
        result = await asyncio.wait_for(task, 2)
        assert result.result == mav.MAV_RESULT_ACCEPTED and len(sent) == 1  # sent once, answered once

    asyncio.run(main())
