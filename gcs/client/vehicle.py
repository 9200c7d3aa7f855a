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
import math
import time
from collections.abc import AsyncIterator
from types import TracebackType
from typing import Any, Protocol

from gcs.client.errors import (
    CommandDenied,
    CommandFailed,
    CommandTimeout,
    CommandUnsupported,
    ConnectTimeout,
    GcsError,
)
from gcs.client.health import HealthMonitor, LinkHealth
from gcs.client.state import State, apply
from gcs.client.store import ParamMissionMixin
from link import frames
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
from link.params import ParamClient, ParamSetDone, ParamTimeout, ParamValue
from link.params import ParamError as _ParamErrorEvent
from link.service import Output
from link.transport import Transport, open_transport

log = logging.getLogger(__name__)

GCS_SYSID = 255
GCS_COMPID = 190
#: s between service polls.
POLL_PERIOD_S = 0.05
#: s between our HEARTBEATs (wall clock).
HEARTBEAT_PERIOD_S = 1.0
#: s, the overall bound on one command (CommandClient resends 3 times after 0.5 s each).
COMMAND_BOUND_S = 3.0
#: s, the overall bound on a parameter read/set and a mission operation.
#: MAV_CMD_USER_1: the vehicle's wind gust (README).
MAV_CMD_GUST = 31010
#: CTL_LAW values.
LAWS: dict[str, int] = {"csmc": 0, "tsta": 1, "astrl": 2, "pid": 3}
#: Raw-message queue depth per ``messages()`` subscriber (oldest dropped).
MESSAGE_QUEUE = 256

_CLOSED = object()  # ends the messages() streams

_RESULT_ERRORS: dict[int, type[CommandDenied | CommandFailed | CommandUnsupported]] = {
    mav.MAV_RESULT_DENIED: CommandDenied,
    mav.MAV_RESULT_TEMPORARILY_REJECTED: CommandDenied,
    mav.MAV_RESULT_UNSUPPORTED: CommandUnsupported,
    mav.MAV_RESULT_FAILED: CommandFailed,
}


class RecorderLike(Protocol):
    """What the client needs of ``gcs.recorder.Recorder`` (kept as a protocol: the client does not import it)."""

    def record_rx(self, frame: Frame, log_time_ns: int, publish_time_ns: int | None = None) -> None: ...
    def record_tx(self, msg: MAVLinkMessage, raw: bytes, log_time_ns: int) -> None: ...
    def event(self, kind: str, data: dict[str, Any], log_time_ns: int) -> None: ...
    def maybe_flush(self, log_time_ns: int) -> None: ...


def _result_name(result: int) -> str:
    entry = mav.enums["MAV_RESULT"].get(result)
    return str(entry.name) if entry is not None else str(result)


def _is_autopilot_heartbeat(frame: Frame) -> bool:
    m = frame.msg
    return (frame.name == "HEARTBEAT" and frame.src_component == mav.MAV_COMP_ID_AUTOPILOT1
            and int(m.autopilot) != mav.MAV_AUTOPILOT_INVALID and int(m.type) != mav.MAV_TYPE_GCS)


class Vehicle(ParamMissionMixin):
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
        self._param_waiters: list[tuple[str, str, asyncio.Future[object]]] = []
        self._mission: MissionClient | None = None
        self._mission_waiter: asyncio.Future[object] | None = None
        self._wind_compid: int | None = None
        self._state_events: list[asyncio.Event] = []
        self._message_queues: dict[str, list[asyncio.Queue[object]]] = {}
        self._tasks: list[asyncio.Task[None]] = []
        self._closed = False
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
        waiters: list[asyncio.Future[object]] = [f for _, _, f in self._param_waiters]
        waiters += [*self._cmd_waiters.values(), *([self._mission_waiter] if self._mission_waiter else [])]
        for fut in waiters:
            if not fut.done():
                fut.set_exception(GcsError("vehicle connection closed"))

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
        return self._health.snapshot(peers, self._loop.time())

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

    # ------------------------------------------------------------------ commands

    async def arm(self) -> None:
        """COMPONENT_ARM_DISARM 1. Raises CommandDenied when the arming checks fail."""
        await self.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)

    async def disarm(self) -> None:
        """COMPONENT_ARM_DISARM 0 (refused in the air)."""
        await self.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 0)

    async def takeoff(self, alt_m: float | None = None) -> None:
        """NAV_TAKEOFF to ``alt_m`` m above home; None: the vehicle's MIS_TAKEOFF_ALT (param7 NaN).

        Returns when the command is accepted, not when the height is reached.
        """
        alt = math.nan
        if alt_m is not None:
            home = self._state.home
            alt = home.alt_m + alt_m if home is not None else float(alt_m)  # AMSL, as PX4; else height
        await self.command(mav.MAV_CMD_NAV_TAKEOFF, math.nan, math.nan, math.nan, math.nan, math.nan,
                           math.nan, alt)

    async def land(self) -> None:
        """NAV_LAND here."""
        await self.command(mav.MAV_CMD_NAV_LAND, math.nan, math.nan, math.nan, math.nan, math.nan, math.nan,
                           math.nan)

    async def rtl(self) -> None:
        """NAV_RETURN_TO_LAUNCH."""
        await self.command(mav.MAV_CMD_NAV_RETURN_TO_LAUNCH)

    async def hold(self) -> None:
        """DO_SET_MODE to AUTO.LOITER (1, 4, 3)."""
        await self.set_mode(4, 3)

    async def set_mode(self, main_mode: int, sub_mode: int = 0) -> None:
        """DO_SET_MODE with PX4 main/sub mode (custom mode flag set)."""
        await self.command(mav.MAV_CMD_DO_SET_MODE, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, main_mode,
                           sub_mode)

    async def goto(self, e_m: float, n_m: float, u_m: float, *, yaw_deg: float | None = None) -> None:
        """DO_REPOSITION to the local ENU point (m from home) as COMMAND_INT, GLOBAL_RELATIVE_ALT_INT.

        Raises:
            CommandFailed: no HOME_POSITION received yet (the ENU origin is unknown).
        """
        home = self._state.home
        if home is None:
            raise CommandFailed("goto needs the vehicle's HOME_POSITION, none received yet",
                                command=mav.MAV_CMD_DO_REPOSITION)
        lat, lon, _ = frames.enu_to_geodetic([e_m, n_m, 0.0], (home.lat_deg, home.lon_deg, home.alt_m))
        yaw = math.nan if yaw_deg is None else float(yaw_deg)
        await self.command(mav.MAV_CMD_DO_REPOSITION, -1.0, mav.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE, 0.0, yaw,
                           round(lat * 1e7), round(lon * 1e7), float(u_m), use_int=True,
                           frame=mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT)

    async def start_mission(self) -> None:
        """MISSION_START 0, 0: fly the whole mission from its first item."""
        await self.command(mav.MAV_CMD_MISSION_START, 0, 0)

    async def set_message_rate(self, msg_id: int, hz: float) -> None:
        """SET_MESSAGE_INTERVAL: ``hz`` > 0 a rate, 0 the default, < 0 off."""
        interval = -1.0 if hz < 0 else 0.0 if hz == 0 else 1e6 / hz
        await self.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, interval)

    async def gust(self, min_m_s: float, max_m_s: float, from_deg: float, duration_s: float = 0.0,
                   vertical_m_s: float = 0.0) -> None:
        """The vehicle's wind gust (MAV_CMD_USER_1 31010), sent to the component that streams WIND_COV.

        Args:
            min_m_s, max_m_s: horizontal speed range, m/s (redrawn every 0.1 s of vehicle time).
            from_deg: where the wind comes from, deg clockwise from north (225: blows toward NE).
            duration_s: s of vehicle time, 0 until cleared.
            vertical_m_s: vertical wind, m/s, up +.

        Raises:
            CommandUnsupported: no component streams WIND_COV (nothing is sent), or the vehicle says so.
        """
        if self._wind_compid is None:
            raise CommandUnsupported("no component streams WIND_COV: the vehicle has no gust command",
                                     command=MAV_CMD_GUST)
        await self.command(MAV_CMD_GUST, min_m_s, max_m_s, from_deg, duration_s, vertical_m_s, math.nan,
                           math.nan, component=self._wind_compid)
        self.record_event("gust", {"min_m_s": min_m_s, "max_m_s": max_m_s, "from_deg": from_deg,
                                   "duration_s": duration_s, "vertical_m_s": vertical_m_s})

    async def clear_gust(self) -> None:
        """End the gust (p1 = p2 = 0)."""
        await self.gust(0.0, 0.0, 0.0)

    async def set_law(self, name: str) -> None:
        """Set CTL_LAW: ``"csmc"``, ``"tsta"``, ``"astrl"`` or ``"pid"``. Raises ValueError otherwise."""
        key = name.lower()
        if key not in LAWS:
            raise ValueError(f"unknown control law {name!r} (expected one of {', '.join(LAWS)})")
        await self.set_param("CTL_LAW", LAWS[key])
        self._state.law = LAWS[key]
        self.record_event("law", {"law": key, "ctl_law": LAWS[key]})

    def set_objective(self, e_m: float, n_m: float, u_m: float) -> None:
        """Record the objective point (ENU m) that the hover score measures against (``/gcs/events``)."""
        self.record_event("objective", {"enu_m": [float(e_m), float(n_m), float(u_m)]})

    async def command(self, command: int, *params: float, use_int: bool = False, frame: int = 0,
                      component: int | None = None) -> CommandResult:
        """Send any command and wait for its final ACK.

        Params are padded with NaN to 7 (for ``use_int``, the x/y integers params[4]/[5] with 0).
        ``component`` is the target component (default the autopilot, 1).

        Raises:
            CommandDenied, CommandFailed, CommandUnsupported: the ACK's result.
            CommandTimeout: no ACK after every retry (about ``COMMAND_BOUND_S``).
        """
        compid = mav.MAV_COMP_ID_AUTOPILOT1 if component is None else component
        client = self._command_client(compid)
        key = (compid, command)
        if key in self._cmd_waiters:
            raise CommandFailed(f"command {command} already in progress", command=command)
        p: list[float] = list(params)
        if use_int:
            p += [0] * (6 - len(p))  # x, y: integers on the wire
        p += [math.nan] * (7 - len(p))
        fut: asyncio.Future[CommandResult] = self._loop.create_future()
        self._cmd_waiters[key] = fut
        self._cmd_sent_s[key] = self._loop.time()
        try:
            self._send(client.send(command, p, self._loop.time(), use_int=use_int, frame=frame))
            try:
                result = await asyncio.wait_for(asyncio.shield(fut), COMMAND_BOUND_S + 1.0)
            except TimeoutError:
                self.record_event("command", {"command": command, "params": p, "component": compid,
                                              "result": "TIMEOUT"})
                raise CommandTimeout(f"no COMMAND_ACK for command {command}", command=command) from None
        finally:
            self._cmd_waiters.pop(key, None)
            self._cmd_sent_s.pop(key, None)
        self.record_event("command", {"command": command, "params": p, "component": compid,
                                      "result": _result_name(result.result)})
        if result.result == mav.MAV_RESULT_ACCEPTED:
            return result
        err = _RESULT_ERRORS.get(result.result, CommandFailed)
        raise err(f"command {command} {_result_name(result.result)}", command=command, result=result.result)

    # ------------------------------------------------------------------ internals: services

    def _command_client(self, compid: int) -> CommandClient:
        client = self._commands.get(compid)
        if client is None:
            client = CommandClient(sysid=GCS_SYSID, compid=GCS_COMPID, target_system=self.sysid,
                                   target_component=compid)
            self._commands[compid] = client
        return client

    def _dispatch(self, events: list[object], now_s: float) -> None:
        for ev in events:
            if isinstance(ev, (CommandResult, _CmdTimeout)):
                self._on_command_event(ev, now_s)
            elif isinstance(ev, CommandProgress):
                log.debug("command %d in progress: %d%%", ev.command, ev.progress)
            elif isinstance(ev, (ParamValue, ParamSetDone, _ParamErrorEvent, ParamTimeout)):
                self._on_param_event(ev)
            elif isinstance(ev, (MissionUploadDone, MissionDownloadDone, MissionClearDone, MissionTimeout)):
                if self._mission_waiter is not None and not self._mission_waiter.done():
                    self._mission_waiter.set_result(ev)

    def _on_command_event(self, ev: CommandResult | _CmdTimeout, now_s: float) -> None:
        for key, fut in self._cmd_waiters.items():
            if key[1] != ev.command or fut.done():
                continue
            if isinstance(ev, CommandResult):
                sent = self._cmd_sent_s.get(key)
                if sent is not None:
                    self._health.rtt_s = now_s - sent
                fut.set_result(ev)
            else:
                fut.set_exception(CommandTimeout(f"no COMMAND_ACK for command {ev.command}",
                                                 command=ev.command))
            return

    def record_event(self, kind: str, data: dict[str, object]) -> None:
        """Write an entry to ``/gcs/events`` when recording (e.g. kind "objective" with enu_m)."""
        if self._recorder is not None:
            self._recorder.event(kind, data, time.time_ns())

    def _send(self, out: Output) -> None:
        for msg in out.messages:
            raw = self._codec.encode(msg)
            self._transport.send(raw)
            if self._recorder is not None:
                self._recorder.record_tx(msg, raw, time.time_ns())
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
            for frame in decode(data):
                if self._recorder is not None:
                    self._recorder.record_rx(frame, time.time_ns())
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
        self._health.on_message(frame.name, now)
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
            self._dispatch(out.events, now)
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
                    self._dispatch(out.events, now)
                except Exception:
                    log.exception("error polling %s", type(svc).__name__)
            if self._recorder is not None:
                self._recorder.maybe_flush(time.time_ns())
            if self._health.check(now):
                log.warning("link to system %d lost (no heartbeat for %.1f s)", self.sysid, now - (
                    self._health.last_heartbeat_s or now))
                for ev in self._state_events:
                    ev.set()
            await asyncio.sleep(POLL_PERIOD_S)
