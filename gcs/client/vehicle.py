"""``Vehicle``: an asyncio MAVLink client for one PX4-profile vehicle, MAVSDK-like in shape.

One transport, one codec (sysid 255, compid 190), and the sans-IO services of ``link`` (commands,
parameters, missions, peer tracking). A receive task decodes every datagram and feeds the services and
the state; a timer task polls the services every ``POLL_PERIOD_S``, sends our HEARTBEAT at 1 Hz and
watches the link. Times handed to the services are the event loop's monotonic clock, s.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import time
from collections.abc import AsyncIterator
from types import TracebackType
from typing import Any, Protocol

from gcs.client.actions import ActionsMixin
from gcs.client.commands import GCS_COMPID, GCS_SYSID, CommandMixin
from gcs.client.errors import (
    ConnectTimeout,
    GcsError,
)
from gcs.client.health import HealthMonitor, LinkHealth
from gcs.client.state import State, apply
from gcs.client.store import ParamMissionMixin
from link.codec import Codec, Frame
from link.command import CommandClient, CommandProgress, CommandResult
from link.command import CommandTimeout as _CmdTimeout
from link.dialect import MAVLinkMessage, mav
from link.errors import TransportError
from link.heartbeat import PeerTracker, heartbeat_message
from link.mission import (
    MissionClearDone,
    MissionClient,
    MissionDownloadDone,
    MissionTimeout,
    MissionUploadDone,
)
from link.params import ParamClient, ParamListDone, ParamSetDone, ParamTimeout, ParamValue
from link.params import ParamError as _ParamErrorEvent
from link.service import Output
from link.transport import Transport, open_transport

log = logging.getLogger(__name__)

#: s between service polls.
POLL_PERIOD_S = 0.05
#: s between our HEARTBEATs (wall clock).
HEARTBEAT_PERIOD_S = 1.0
#: Raw-message queue depth per ``messages()`` subscriber (oldest dropped).
MESSAGE_QUEUE = 256

_CLOSED = object()  # ends the messages() streams

class RecorderLike(Protocol):
    """What the client needs of ``gcs.recorder.Recorder`` (kept as a protocol: the client does not import it)."""

    def record_rx(self, frame: Frame, log_time_ns: int, publish_time_ns: int | None = None) -> None: ...
    def record_tx(self, msg: MAVLinkMessage, raw: bytes, log_time_ns: int) -> None: ...
    def event(self, kind: str, data: dict[str, Any], log_time_ns: int) -> None: ...
    def maybe_flush(self, log_time_ns: int) -> None: ...


def _is_autopilot_heartbeat(frame: Frame) -> bool:
    m = frame.msg
    return (frame.name == "HEARTBEAT" and frame.src_component == mav.MAV_COMP_ID_AUTOPILOT1
            and int(m.autopilot) != mav.MAV_AUTOPILOT_INVALID and int(m.type) != mav.MAV_TYPE_GCS)


class Vehicle(ActionsMixin, CommandMixin, ParamMissionMixin):
    """A connected vehicle: ``await Vehicle.connect(url)``, then ``await close()`` (or ``async with``)."""

    def __init__(self, transport: Transport, recorder: RecorderLike | None = None) -> None:
        self._transport = transport
        self._recorder = recorder
        self._loop = asyncio.get_running_loop()
        self._codec = Codec(sysid=GCS_SYSID, compid=GCS_COMPID)
        self._peers = PeerTracker(own_sysid=GCS_SYSID, own_compid=GCS_COMPID)
        self._health = HealthMonitor()
        self._state = State()
        self._found: asyncio.Future[int] = self._loop.create_future()
        self.sysid = 0
        self._commands: dict[int, CommandClient] = {}  # per target component
        self._cmd_waiters: dict[tuple[int, int], asyncio.Future[CommandResult]] = {}
        self._cmd_sent_s: dict[tuple[int, int], float | None] = {}
        self._params: ParamClient | None = None
        self._other_params: dict[int, ParamClient] = {}  # other components' parameters (compid -> client)
        self._param_waiters: list[tuple[str, str, asyncio.Future[object], int]] = []
        self._mission: MissionClient | None = None
        self._mission_waiter: asyncio.Future[object] | None = None
        self._wind_compid: int | None = None
        self._state_events: list[asyncio.Event] = []
        self._message_queues: dict[str, list[asyncio.Queue[object]]] = {}
        self._tasks: list[asyncio.Task[None]] = []
        self._closed = False
        self._record_failed = False  # a recorder error was logged (once per recorder)
        self._next_heartbeat_s = 0.0  # loop time of our next HEARTBEAT

    # ------------------------------------------------------------------ lifecycle

    @classmethod
    async def connect(cls, url: str = "udpin://0.0.0.0:14550", *, timeout_s: float = 10.0,
                      recorder: RecorderLike | None = None) -> Vehicle:
        """Open ``url`` and wait for an autopilot HEARTBEAT (compid 1, not a GCS).

        With ``recorder`` (a ``gcs.recorder.Recorder``), every frame received and sent is recorded, and
        every command, its result, gusts and law switches go to ``/gcs/events``; the caller owns and
        closes the recorder.

        Raises:
            ConnectTimeout: none within ``timeout_s`` (s, wall).
            link.errors.TransportError: the URL is malformed or cannot be opened.
        """
        transport = await open_transport(url)
        v = cls(transport, recorder)
        v._tasks = [asyncio.create_task(v._receive_loop(), name="gcs-rx"),
                    asyncio.create_task(v._timer_loop(), name="gcs-timer")]
        try:
            await asyncio.wait_for(asyncio.shield(v._found), timeout_s)
        except TimeoutError:
            await v.close()
            raise ConnectTimeout(f"no autopilot heartbeat on {url} within {timeout_s} s") from None
        except BaseException:
            await v.close()
            raise
        log.info("connected to system %d on %s", v.sysid, url)
        return v

    async def close(self) -> None:
        """Stop the tasks and close the transport; idempotent. Pending waits fail with their errors."""
        if self._closed:
            return
        self._closed = True
        for t in self._tasks:
            t.cancel()
        for t in self._tasks:
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await t
        await self._transport.close()
        for ev in self._state_events:
            ev.set()
        for queues in self._message_queues.values():
            for q in queues:
                if q.full():
                    q.get_nowait()
                q.put_nowait(_CLOSED)
        waiters: list[asyncio.Future[object]] = [f for _, _, f, _ in self._param_waiters]
        waiters += [*self._cmd_waiters.values(), *([self._mission_waiter] if self._mission_waiter else [])]
        for fut in waiters:
            if not fut.done():
                fut.set_exception(GcsError("vehicle connection closed"))

    @property
    def recorder(self) -> RecorderLike | None:
        """The recorder in use (None: not recording). Assign to start or stop recording mid-session;
        the caller closes the one it replaces."""
        return self._recorder

    @recorder.setter
    def recorder(self, recorder: RecorderLike | None) -> None:
        self._recorder = recorder
        self._record_failed = False

    @property
    def wind_component(self) -> int | None:
        """The component of the vehicle's system that streams WIND_COV (it takes the gust command and the
        ``SIM_WIND_*`` parameters): 1 for ``sim-vehicle``, 25 for the HIL bridge; None before any WIND_COV."""
        return self._wind_compid

    async def __aenter__(self) -> Vehicle:
        return self

    async def __aexit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                        tb: TracebackType | None) -> None:
        await self.close()

    # ------------------------------------------------------------------ state and streams

    @property
    def state(self) -> State:
        """A snapshot of the latest state (a copy: later messages do not change it)."""
        return self._state.snapshot()

    @property
    def link(self) -> LinkHealth:
        """Link health of this vehicle's system, computed now."""
        peers = [p for (sysid, _), p in self._peers.peers.items() if sysid == self.sysid]
        return self._health.snapshot(peers, self._loop.time(), self._codec.stats)

    async def telemetry(self, rate_hz: float = 10.0) -> AsyncIterator[State]:
        """State snapshots, at most ``rate_hz`` per second; a newer state replaces one not yet taken.

        Ends when the vehicle is closed. Raises ValueError for ``rate_hz`` <= 0.
        """
        if not rate_hz > 0:
            raise ValueError(f"rate_hz must be > 0, got {rate_hz!r}")
        period = 1.0 / rate_hz
        ev = asyncio.Event()
        self._state_events.append(ev)
        try:
            while not self._closed:
                await ev.wait()
                if self._closed:
                    return
                ev.clear()
                yield self._state.snapshot()
                await asyncio.sleep(period)
        finally:
            self._state_events.remove(ev)

    async def messages(self, name: str) -> AsyncIterator[MAVLinkMessage]:
        """Every message of type ``name`` (e.g. ``"WIND_COV"``) received from now on, from any peer.

        A slow consumer loses the oldest of ``MESSAGE_QUEUE`` queued messages; ends when the vehicle closes.
        """
        q: asyncio.Queue[object] = asyncio.Queue(MESSAGE_QUEUE)
        self._message_queues.setdefault(name, []).append(q)
        try:
            while not self._closed:
                item = await q.get()
                if item is _CLOSED:
                    return
                yield item  # type: ignore[misc]
        finally:
            self._message_queues[name].remove(q)

    # ------------------------------------------------------------------ internals: services

    def _dispatch(self, events: list[object], now_s: float, source: object = None) -> None:
        for ev in events:
            if isinstance(ev, (CommandResult, _CmdTimeout)):
                self._on_command_event(ev, now_s)
            elif isinstance(ev, CommandProgress):
                log.debug("command %d in progress: %d%%", ev.command, ev.progress)
            elif isinstance(ev, (ParamValue, ParamSetDone, ParamListDone, _ParamErrorEvent, ParamTimeout)):
                self._on_param_event(ev, int(getattr(source, "target_component", mav.MAV_COMP_ID_AUTOPILOT1)))
            elif isinstance(ev, (MissionUploadDone, MissionDownloadDone, MissionClearDone, MissionTimeout)):
                if self._mission_waiter is not None and not self._mission_waiter.done():
                    self._mission_waiter.set_result(ev)

    def record_event(self, kind: str, data: dict[str, object]) -> None:
        """Write an entry to ``/gcs/events`` when recording (e.g. kind "objective" with enu_m)."""
        rec = self._recorder
        if rec is not None:
            self._record(rec.event, kind, data, time.time_ns())

    def _record(self, write: Any, *args: Any) -> None:
        """Call a recorder method; a recorder that fails (closed under us by another thread, disk full)
        is logged once and never stops the link."""
        try:
            write(*args)
        except Exception as exc:
            if not self._record_failed:
                self._record_failed = True
                log.warning("recording failed (link goes on): %s: %s", type(exc).__name__, exc)

    def _send(self, out: Output) -> None:
        for msg in out.messages:
            raw = self._codec.encode(msg)
            self._transport.send(raw)
            rec = self._recorder
            if rec is not None:
                self._record(rec.record_tx, msg, raw, time.time_ns())
            if msg.get_type() in ("COMMAND_LONG", "COMMAND_INT"):
                key = (int(msg.target_component), int(msg.command))
                if key in self._cmd_sent_s and int(getattr(msg, "confirmation", 0)) > 0:
                    self._cmd_sent_s[key] = None  # a resend: its ACK's latency is not a round trip

    # ------------------------------------------------------------------ internals: tasks

    def _on_target(self, sysid: int) -> None:
        self.sysid = sysid
        kw = {"sysid": GCS_SYSID, "compid": GCS_COMPID, "target_system": sysid,
              "target_component": mav.MAV_COMP_ID_AUTOPILOT1}
        self._params = ParamClient(**kw)
        self._mission = MissionClient(**kw)
        self._next_heartbeat_s = 0.0  # announce ourselves at once (udpin had nobody to send to before)
        self._found.set_result(sysid)

    def _services(self) -> list[CommandClient | ParamClient | MissionClient]:
        out: list[CommandClient | ParamClient | MissionClient] = list(self._commands.values())
        if self._params is not None:
            out.append(self._params)
        out.extend(self._other_params.values())
        if self._mission is not None:
            out.append(self._mission)
        return out

    async def _receive_loop(self) -> None:
        while True:
            try:
                data, addr = await self._transport.recv()
            except TransportError:
                return
            now = self._loop.time()
            self._health.on_datagram(len(data), now)
            decode = self._codec.decode_datagram if self._transport.datagram else self._codec.decode
            changed = False
            rec = self._recorder
            log_ns = time.time_ns() if rec is not None else 0
            for frame in decode(data):
                if rec is not None:
                    self._record(rec.record_rx, frame, log_ns)
                try:
                    changed |= self._on_frame(frame, addr, now)
                except Exception:  # one bad message must not stop the link
                    log.exception("error handling %s", frame.name)
            if changed:
                for ev in self._state_events:
                    ev.set()

    def _on_frame(self, frame: Frame, addr: object, now: float) -> bool:
        self._peers.handle(frame, now, addr)
        if not self._found.done():
            if not _is_autopilot_heartbeat(frame):
                return False
            self._on_target(frame.src_system)
        if frame.src_system != self.sysid:
            return False
        self._health.on_frame(frame, now)
        if frame.name == "HEARTBEAT":
            if frame.src_component != mav.MAV_COMP_ID_AUTOPILOT1:
                return False
            if self._health.on_heartbeat(now):
                log.warning("link to system %d regained", self.sysid)
        elif frame.name == "WIND_COV" and self._wind_compid is None:
            self._wind_compid = frame.src_component
        for svc in self._services():
            out = svc.handle(frame, now)
            self._send(out)
            self._dispatch(out.events, now, svc)
        for q in self._message_queues.get(frame.name, ()):  # newest wins: drop the oldest
            if q.full():
                q.get_nowait()
            q.put_nowait(frame.msg)
        return apply(self._state, frame.msg)

    async def _timer_loop(self) -> None:
        while True:
            now = self._loop.time()
            if now >= self._next_heartbeat_s:
                self._next_heartbeat_s = now + HEARTBEAT_PERIOD_S
                self._send(Output(messages=[heartbeat_message(
                    mav_type=mav.MAV_TYPE_GCS, autopilot=mav.MAV_AUTOPILOT_INVALID, base_mode=0,
                    custom_mode=0, system_status=mav.MAV_STATE_ACTIVE)]))
            for svc in self._services():
                try:
                    out = svc.poll(now)
                    self._send(out)
                    self._dispatch(out.events, now, svc)
                except Exception:
                    log.exception("error polling %s", type(svc).__name__)
            rec = self._recorder
            if rec is not None:
                self._record(rec.maybe_flush, time.time_ns())
            if self._health.check(now):
                log.warning("link to system %d lost (no heartbeat for %.1f s)", self.sysid, now - (
                    self._health.last_heartbeat_s or now))
                for ev in self._state_events:
                    ev.set()
            await asyncio.sleep(POLL_PERIOD_S)
