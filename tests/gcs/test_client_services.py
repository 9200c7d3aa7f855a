"""gcs.client's services in-process: a ``Vehicle`` over an in-memory transport and a scripted autopilot.

No sockets and no processes: the scripted side answers what the client sends through the same codec. It
shows what the composition promises: the flat methods delegate to ``vehicle.action`` / ``.param`` /
``.commands``, a gust is validated by ``link.profile.GustCommand`` before anything is sent, and the
services' answers (ACKs, PARAM_VALUEs) reach the right waiter. Every await is bounded.
"""

from __future__ import annotations

import asyncio
import math
from collections.abc import Awaitable
from typing import Any, TypeVar

import pytest

from gcs.client import CommandDenied, CommandUnsupported, GcsError, Vehicle
from link.codec import Codec, Frame
from link.dialect import MAVLinkMessage, mav
from link.heartbeat import heartbeat_message
from link.profile import MAV_CMD_GUST, GustCommand, GustError
from link.transport import Transport

T = TypeVar("T")
STEP_S = 5.0


def bounded(aw: Awaitable[T]) -> Awaitable[T]:
    return asyncio.wait_for(aw, STEP_S)


class MemoryTransport(Transport):
    """A transport whose sends are kept and whose receives are what the test delivers."""

    datagram = True

    def __init__(self) -> None:
        super().__init__("udpin://127.0.0.1:0")
        self.sent: list[bytes] = []

    async def start(self) -> None:
        pass

    def send(self, data: bytes, address: object | None = None) -> None:
        self.sent.append(data)

    async def close(self) -> None:
        self._stopped = "closed"
        self._inbox.put_nowait(None)  # wakes recv(), which then raises TransportError

    @property
    def local_address(self) -> tuple[str, int] | None:
        return None


class Autopilot:
    """System 1: a HEARTBEAT from component 1, WIND_COV from ``wind_compid`` (None: no wind)."""

    def __init__(self, transport: MemoryTransport) -> None:
        self.transport = transport
        self.codecs: dict[int, Codec] = {}
        self.rx = Codec(sysid=1, compid=1)
        self.read = 0  # how many of transport.sent have been looked at

    def say(self, msg: MAVLinkMessage, compid: int = 1) -> None:
        codec = self.codecs.setdefault(compid, Codec(sysid=1, compid=compid))
        self.transport._deliver(codec.encode(msg), ("127.0.0.1", 14540))

    def sent_frames(self) -> list[Frame]:
        """Frames the client sent since the last call, ours to answer."""
        new, self.read = self.transport.sent[self.read:], len(self.transport.sent)
        return [f for raw in new for f in self.rx.decode_datagram(raw)]

    async def next_command(self) -> Frame:
        """The next COMMAND_LONG/INT the client sends (bounded)."""
        async def wait() -> Frame:
            while True:
                for f in self.sent_frames():
                    if f.name in ("COMMAND_LONG", "COMMAND_INT"):
                        return f
                await asyncio.sleep(0.001)
        return await bounded(wait())

    def ack(self, cmd: Frame, result: int) -> None:
        self.say(mav.MAVLink_command_ack_message(int(cmd.msg.command), result, 0, 0, 255, 190),
                 compid=cmd.msg.target_component)


class Events:
    """A recorder that keeps only the ``/gcs/events`` entries (the client's RecorderLike)."""

    def __init__(self) -> None:
        self.events: list[tuple[str, dict[str, Any]]] = []

    def record_rx(self, frame: Frame, log_time_ns: int, publish_time_ns: int | None = None, *,
                  verdict: str | None = None) -> None:
        pass

    def record_tx(self, msg: MAVLinkMessage, raw: bytes, log_time_ns: int) -> None:
        pass

    def event(self, kind: str, data: dict[str, Any], log_time_ns: int) -> None:
        self.events.append((kind, data))

    def maybe_flush(self, log_time_ns: int) -> None:
        pass


async def connected(wind_compid: int | None = 1) -> tuple[Vehicle, Autopilot, Events]:
    """A Vehicle that has found system 1 (and its WIND_COV component), its receive task running."""
    transport, events = MemoryTransport(), Events()
    v = Vehicle(transport, events)
    v._tasks = [asyncio.create_task(v._receive_loop())]  # what connect() starts, without the timer
    ap = Autopilot(transport)
    ap.say(heartbeat_message(mav_type=mav.MAV_TYPE_QUADROTOR, autopilot=mav.MAV_AUTOPILOT_PX4,
                             base_mode=mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, custom_mode=0,
                             system_status=mav.MAV_STATE_STANDBY))
    if wind_compid is not None:
        ap.say(mav.MAVLink_wind_cov_message(0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0), compid=wind_compid)
    for _ in range(1000):
        await asyncio.sleep(0.001)
        if v.sysid == 1 and (wind_compid is None or v.wind_component == wind_compid):
            break
    assert v.sysid == 1 and v.wind_component == wind_compid
    ap.sent_frames()  # nothing the client sent so far matters
    return v, ap, events


# what each bad gust gets: GustError (a ValueError) naming the rule, and nothing on the wire
BAD_GUSTS = [
    ((5.0, 3.0, 0.0), "0 <= min <= max <= 30"),  # min above max
    ((-1.0, 3.0, 0.0), "0 <= min <= max <= 30"),  # negative speed
    ((1.0, 31.0, 0.0), "0 <= min <= max <= 30"),  # faster than the profile allows
    ((math.nan, 3.0, 0.0), "min speed must be finite"),
    ((1.0, 3.0, math.inf), "direction must be finite"),
    ((1.0, 3.0, 0.0, -1.0), "duration must be >= 0"),
    ((1.0, 3.0, 0.0, 0.0, 10.5), "vertical speed must be within"),
]


@pytest.mark.timeout(30)
@pytest.mark.parametrize(("args", "err"), BAD_GUSTS)
def test_a_bad_gust_raises_gust_error_and_sends_nothing(args: tuple[float, ...], err: str) -> None:
    async def main() -> None:
        for wind in (1, None):  # the values are checked first, with or without a gust target
            v, ap, events = await connected(wind)
            try:
                with pytest.raises(GustError, match=err) as info:
                    await bounded(v.gust(*args))
                assert isinstance(info.value, ValueError) and not isinstance(info.value, GcsError)
                await asyncio.sleep(0.01)
                assert [f.name for f in ap.sent_frames()] == []
                assert events.events == []
            finally:
                await v.close()

    asyncio.run(main())


@pytest.mark.timeout(30)
def test_a_gust_goes_to_the_wind_component_as_the_profile_encodes_it() -> None:
    async def main() -> None:
        v, ap, events = await connected(wind_compid=25)  # the HIL bridge's component
        try:
            task = asyncio.create_task(v.gust(3.0, 5.0, 585.0, 25.0, -1.0))  # 585 deg is 225 deg
            cmd = await ap.next_command()
            assert cmd.name == "COMMAND_LONG" and cmd.msg.command == MAV_CMD_GUST == 31010
            assert cmd.msg.target_system == 1 and cmd.msg.target_component == 25
            sent = [cmd.msg.param1, cmd.msg.param2, cmd.msg.param3, cmd.msg.param4, cmd.msg.param5]
            assert sent == [3.0, 5.0, 225.0, 25.0, -1.0]
            want = GustCommand(3.0, 5.0, 225.0, 25.0, -1.0)
            assert GustCommand.from_params([*sent, math.nan, math.nan]) == want
            ap.ack(cmd, mav.MAV_RESULT_ACCEPTED)
            await bounded(task)
            assert ("gust", {"min_m_s": 3.0, "max_m_s": 5.0, "from_deg": 225.0, "duration_s": 25.0,
                             "vertical_m_s": -1.0}) in events.events
            # the same through the service, with a built command; a clear is p1 = p2 = 0
            task = asyncio.create_task(v.action.send_gust(GustCommand(0.0, 0.0, 0.0)))
            cmd = await ap.next_command()
            assert (cmd.msg.param1, cmd.msg.param2, cmd.msg.target_component) == (0.0, 0.0, 25)
            ap.ack(cmd, mav.MAV_RESULT_ACCEPTED)
            await bounded(task)
        finally:
            await v.close()

    asyncio.run(main())


@pytest.mark.timeout(30)
def test_flat_methods_and_services_share_one_transaction() -> None:
    """``v.arm()`` is ``v.action.arm()`` is one COMMAND_LONG on ``v.commands``; a DENIED ACK raises
    CommandDenied; a gust with no WIND_COV component is unsupported and not sent."""

    async def main() -> None:
        v, ap, events = await connected(wind_compid=None)
        try:
            for arm in (v.arm, v.action.arm):
                task = asyncio.create_task(arm())
                cmd = await ap.next_command()
                assert (cmd.msg.command, cmd.msg.param1, cmd.msg.target_component) == (
                    mav.MAV_CMD_COMPONENT_ARM_DISARM, 1.0, 1)
                ap.ack(cmd, mav.MAV_RESULT_DENIED)
                with pytest.raises(CommandDenied) as info:
                    await bounded(task)
                assert info.value.command == mav.MAV_CMD_COMPONENT_ARM_DISARM
            results = [d["result"] for kind, d in events.events if kind == "command"]
            assert results == ["MAV_RESULT_DENIED", "MAV_RESULT_DENIED"]
            with pytest.raises(CommandUnsupported):
                await bounded(v.gust(3.0, 5.0, 225.0))
            assert [f.name for f in ap.sent_frames()] == []
        finally:
            await v.close()

    asyncio.run(main())


@pytest.mark.timeout(30)
def test_set_law_reads_then_sets_ctl_law_and_unknown_laws_send_nothing() -> None:
    async def main() -> None:
        v, ap, events = await connected()
        try:
            with pytest.raises(ValueError, match="unknown control law 'nope'"):
                await bounded(v.set_law("nope"))
            assert [f.name for f in ap.sent_frames()] == []
            task = asyncio.create_task(v.set_law("TSTA"))

            async def answer() -> None:  # the type is unknown: a read, then the set
                answered = 0
                while answered < 2:
                    for f in ap.sent_frames():
                        if f.name in ("PARAM_REQUEST_READ", "PARAM_SET"):
                            value = 2.0 if f.name == "PARAM_REQUEST_READ" else float(f.msg.param_value)
                            real32 = mav.MAV_PARAM_TYPE_REAL32
                            ap.say(mav.MAVLink_param_value_message(b"CTL_LAW", value, real32, 1, 0))
                            answered += 1
                    await asyncio.sleep(0.001)

            await bounded(answer())
            await bounded(task)
            assert v.state.law == 1
            assert v.param_type("CTL_LAW") == mav.MAV_PARAM_TYPE_REAL32 == v.param.type_of("CTL_LAW")
            assert ("law", {"law": "tsta", "ctl_law": 1}) in events.events
        finally:
            await v.close()

    asyncio.run(main())


def test_our_heartbeat_goes_out_before_connect_returns_and_before_any_command() -> None:
    """A script that arms the moment connect() returns: the vehicle must have our HEARTBEAT first, or its
    GCS-loss failsafe judges the link by an earlier station's last HEARTBEAT (found by a new user: a
    takeoff held on the ground by "GCS connection lost")."""
    async def main() -> list[str]:
        transport = MemoryTransport()
        v = Vehicle(transport, Events())
        v._tasks = [asyncio.create_task(v._receive_loop())]  # no timer task: only what _on_target sends
        ap = Autopilot(transport)
        ap.say(heartbeat_message(mav_type=mav.MAV_TYPE_QUADROTOR, autopilot=mav.MAV_AUTOPILOT_PX4,
                                 base_mode=mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, custom_mode=0,
                                 system_status=mav.MAV_STATE_STANDBY))
        await bounded(asyncio.shield(v._found))  # what connect() waits for
        arm = asyncio.create_task(v.arm())
        ap.ack(await ap.next_command(), mav.MAV_RESULT_ACCEPTED)
        await bounded(arm)
        names = [f.name for f in ap.rx.decode_datagram(b"".join(transport.sent))]
        await v.close()
        return names

    names = asyncio.run(main())
    assert names[0] == "HEARTBEAT" and names[0:2] == ["HEARTBEAT", "COMMAND_LONG"], names
