"""``Vehicle``: an asyncio MAVLink client for one PX4-profile vehicle, MAVSDK-like in shape.

One transport, one codec (sysid 255, compid 190), peer tracking, and three services composed like MAVSDK's
``drone.action`` / ``drone.param`` / ``drone.mission``: ``vehicle.action`` (``Actions``), ``vehicle.param``
(``Params``), ``vehicle.mission`` (``Missions``), over ``vehicle.commands`` (``Commands``, the COMMAND_LONG
transaction). Each service gets only what it needs (a ``send``, the event loop, the state, the recorder
hook); the flat methods (``arm()``, ``set_param()``, ``upload_mission()``…) delegate to them. A receive
task decodes every datagram and feeds the services and the state; a timer task polls the services every
``POLL_PERIOD_S``, sends our HEARTBEAT at 1 Hz and watches the link. Times handed to the services are the
event loop's monotonic clock, s.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import time
from collections.abc import AsyncIterator, Callable, Sequence
from types import TracebackType
from typing import Any

from gcs.client.actions import Actions
from gcs.client.commands import GCS_COMPID, GCS_SYSID, Commands
from gcs.client.errors import ConnectTimeout, GcsError
from gcs.client.flat import FlatApi
from gcs.client.forward import Forwarder, ForwardHealth
from gcs.client.health import HealthMonitor, LinkHealth
from gcs.client.inspector import MessageInspector
from gcs.client.metadata import Metadata
from gcs.client.missions import Missions
from gcs.client.params import Params
from gcs.client.recording import RecorderLike, RecordHook
from gcs.client.signing import SigningHealth, SigningMonitor
from gcs.client.state import State, apply, fold_chunk
from link.codec import Codec, Frame
from link.dialect import MAVLinkMessage, mav
from link.errors import TransportError
from link.heartbeat import PeerTracker, heartbeat_message
from link.service import Output
from link.statustext import StatusTextJoiner
from link.transport import Transport, open_transport
from link.transport_udp import UdpInTransport

log = logging.getLogger(__name__)

#: s between service polls.
POLL_PERIOD_S = 0.05
#: s between our HEARTBEATs (wall clock).
HEARTBEAT_PERIOD_S = 1.0
#: Raw-message queue depth per ``messages()`` subscriber (oldest dropped).
MESSAGE_QUEUE = 256

_CLOSED = object()  # ends the messages() streams

def _is_autopilot_heartbeat(frame: Frame) -> bool:
    m = frame.msg
    return (frame.name == "HEARTBEAT" and frame.src_component == mav.MAV_COMP_ID_AUTOPILOT1
            and int(m.autopilot) != mav.MAV_AUTOPILOT_INVALID and int(m.type) != mav.MAV_TYPE_GCS)


class Vehicle(FlatApi):
    """A connected vehicle: ``await Vehicle.connect(url)``, then ``await close()`` (or ``async with``).

    Services: ``action`` (flight actions), ``param`` (parameters), ``mission`` (mission transfer),
    ``commands`` (any command, its ACK); the flat methods (``gcs.client.flat``) are one-line delegations to them.
    """

    #: The service attributes (``ThreadedVehicle`` forwards their coroutine methods to its link thread).
    SERVICES = ("action", "param", "mission", "commands", "metadata")

    def __init__(self, transport: Transport, recorder: RecorderLike | None = None,
                 signing: SigningMonitor | None = None) -> None:
        self._transport = transport
        #: a udpin link learns a peer only from a datagram with an accepted frame, never from any datagram: a
        #: forged source address must not make us send to a third party (docs/security.md)
        self._udpin = transport if isinstance(transport, UdpInTransport) else None
        if self._udpin is not None:
            self._udpin.learn_peers = False
        self._hook = RecordHook(recorder)
        self._loop = asyncio.get_running_loop()
        self._signing = signing if signing is not None else SigningMonitor(None)
        self._codec = Codec(sysid=GCS_SYSID, compid=GCS_COMPID, signing=self._signing.session)
        self._peers = PeerTracker(own_sysid=GCS_SYSID, own_compid=GCS_COMPID)
        self._health = HealthMonitor()
        self._state = State()
        #: every accepted frame's message type per component, its rate and last values (gcs.client.inspector)
        self.inspector = MessageInspector(clock=lambda: self._now())  # a replay swaps _now for its clock
        self._found: asyncio.Future[int] = self._loop.create_future()
        self.sysid = 0
        self._wind_compid: int | None = None
        self.commands = Commands(self._send, self._loop, record_event=self.record_event, on_rtt=self._on_rtt)
        self.param = Params(self._send, self._loop, self._state)
        self.mission = Missions(self._send, self._loop)
        self.action = Actions(self.commands, self.param, self._state, record_event=self.record_event,
                              wind_component=lambda: self._wind_compid)
        self.metadata = Metadata(self._send, self._loop, self.commands)  # parameter metadata (component information)
        self._services: tuple[Commands | Params | Missions | Metadata, ...] = (self.commands, self.param, self.mission,
                                                                               self.metadata)
        self._state_events: list[asyncio.Event] = []
        self._message_queues: dict[str, list[asyncio.Queue[object]]] = {}
        self._tasks: list[asyncio.Task[None]] = []
        self._closed = False
        self._next_heartbeat_s = 0.0  # loop time of our next HEARTBEAT
        self._forward: Forwarder | None = None  # the forward outputs (gcs.client.forward), if any
        #: the clock of the link's health and timers, s (a replay's is the recording's: gcs.client.replay)
        self._now: Callable[[], float] = self._loop.time
        #: per message name, a hook run before the services; False stops the frame there.
        self._texts = StatusTextJoiner()  # MAVLink 2 chunks of a long STATUSTEXT, joined
        self._frame_hooks: dict[str, Callable[[Frame, float], bool]] = {
            "HEARTBEAT": self._on_heartbeat, "WIND_COV": self._on_wind_cov,
            "STATUSTEXT": lambda frame, now: fold_chunk(self._state, self._texts, frame),
            "NAMED_VALUE_INT": lambda frame, now: self._signing.on_named_int(frame)}

    # ------------------------------------------------------------------ lifecycle
    @classmethod
    async def connect(cls, url: str = "udpin://0.0.0.0:14550", *, timeout_s: float = 10.0,
                      recorder: RecorderLike | None = None, signing_key: bytes | None = None,
                      signing_link_id: int | None = None, forward: Sequence[str] = ()) -> Vehicle:
        """Open ``url`` and wait for an autopilot HEARTBEAT (compid 1, not a GCS).

        With ``recorder`` (a ``gcs.recorder.Recorder``), every frame received and sent is recorded, and
        every command, its result, gusts and law switches go to ``/gcs/events``; the caller owns and
        closes the recorder.

        With ``signing_key`` (32 bytes: ``link.signing_store.load_key``) every frame we send is signed (link id
        ``signing_link_id``, random 0..255 by default) and every received frame the signing policy refuses is
        dropped, counted in ``link.signing`` by reason and recorded raw with its verdict (``gcs.client.signing``).

        With ``forward`` (URLs), every frame accepted from the vehicle goes to each of them unchanged and every
        valid frame their peers send goes to the vehicle (``gcs.client.forward``; counters in ``forwarding``).

        Raises:
            ConnectTimeout: none within ``timeout_s`` (s, wall).
            link.errors.TransportError: the URL (or a forward URL) is malformed or cannot be opened.
        """
        signing = SigningMonitor(signing_key, signing_link_id)  # a bad key raises before anything opens
        transport = await open_transport(url)
        try:
            fwd = await Forwarder.open(forward, transport.send) if forward else None
        except BaseException:
            await transport.close()
            raise
        v = cls(transport, recorder, signing)
        v._forward = fwd
        v._tasks = [asyncio.create_task(v._receive_loop(), name="gcs-rx"),
                    asyncio.create_task(v._timer_loop(), name="gcs-timer")]
        try:
            await asyncio.wait_for(asyncio.shield(v._found), timeout_s)
        except TimeoutError:
            await v.close()
            why = signing.why_silent()  # a vehicle that does not sign, or signs with another key
            raise ConnectTimeout(f"no autopilot heartbeat on {url} within {timeout_s} s{why}") from None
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
        if self._forward is not None:
            await self._forward.close()
        for ev in self._state_events:
            ev.set()
        for queues in self._message_queues.values():
            for q in queues:
                if q.full():
                    q.get_nowait()
                q.put_nowait(_CLOSED)
        for svc in self._services:
            svc.close(GcsError("vehicle connection closed"))

    @property
    def recorder(self) -> RecorderLike | None:
        """The recorder in use (None: not recording). Assign to start or stop recording mid-session;
        the caller closes the one it replaces."""
        return self._hook.recorder

    @recorder.setter
    def recorder(self, recorder: RecorderLike | None) -> None:
        self._hook.recorder = recorder

    @property
    def wind_component(self) -> int | None:
        """The component that streams WIND_COV and takes gusts and ``SIM_WIND_*``: 1 for ``sim-vehicle``, 25 for
        the HIL bridge; None before any WIND_COV."""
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
    def autopilot(self) -> int | None:
        """MAV_AUTOPILOT of the vehicle's autopilot (its compid-1 HEARTBEAT; None before one): 12 PX4,
        3 ArduPilot. Our sim-vehicle says 12 too (docs/clients.md); its ``CTL_LAW`` parameter tells it apart."""
        peer = self._peers.peers.get((self.sysid, 1))
        return None if peer is None else peer.autopilot

    @property
    def link(self) -> LinkHealth:
        """Link health of this vehicle's system, computed now."""
        peers = [p for (sysid, _), p in self._peers.peers.items() if sysid == self.sysid]
        return self._health.snapshot(peers, self._now(), self._codec.stats, self._signing.snapshot())

    @property
    def forwarding(self) -> tuple[ForwardHealth, ...]:
        """Counters of each forward output (``connect(forward=...)``); empty without any."""
        return () if self._forward is None else self._forward.health

    @property
    def signing(self) -> SigningHealth:
        """Signing of this connection now (``link.signing`` too): key id, frames verified, refused by reason."""
        return self._signing.snapshot()

    async def telemetry(self, rate_hz: float = 10.0) -> AsyncIterator[State]:
        """State snapshots, at most ``rate_hz`` per second (a newer one replaces one not yet taken), until
        the vehicle closes. Raises ValueError for ``rate_hz`` <= 0."""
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
        """Every message of type ``name`` (e.g. ``"WIND_COV"``) received from now on, from any peer; a slow
        consumer loses the oldest of ``MESSAGE_QUEUE`` queued ones. Ends when the vehicle closes."""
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

    def record_event(self, kind: str, data: dict[str, Any]) -> None:
        """Write an entry to ``/gcs/events`` when recording (e.g. kind "objective" with enu_m)."""
        self._hook.event(kind, data)

    # ------------------------------------------------------------------ internals
    def _send(self, out: Output) -> None:
        for msg in out.messages:
            raw = self._codec.encode(msg)
            self._transport.send(raw)
            self._hook.tx(msg, raw)

    def _on_rtt(self, rtt_s: float) -> None:
        self._health.rtt_s = rtt_s

    def _on_target(self, sysid: int) -> None:
        self.sysid = sysid
        self.inspector.vehicle_sysid = sysid
        for svc in self._services:
            svc.attach(sysid)
        # our HEARTBEAT before connect() returns: a command sent at once must not overtake it (the vehicle's
        # GCS-loss failsafe would judge the link by an earlier station's HEARTBEAT and hold a takeoff)
        self._send_heartbeat(self._now())
        self._found.set_result(sysid)

    async def _receive_loop(self) -> None:
        while True:
            try:
                data, addr = await self._transport.recv()
            except TransportError:
                return
            now = self._now()
            self._health.on_datagram(len(data), now)
            decode = self._codec.decode_datagram if self._transport.datagram else self._codec.decode
            changed = False
            log_ns = time.time_ns() if self._hook.recorder is not None else 0
            signing = self._signing
            frames = decode(data)
            if self._forward is not None:
                self._forward.from_vehicle(frames)  # as received: CRC-valid, known ids, signing-accepted
            if self._udpin is not None and (frames or self._codec.unknown_frames):
                self._udpin.admit(addr)  # a peer only once a frame of it was accepted (signed, with a key)
            for frame in frames:
                self._hook.rx(frame, log_ns, signing.verdict(frame))
                try:
                    changed |= self._on_frame(frame, addr, now)
                except Exception:  # one bad message must not stop the link
                    log.exception("error handling %s", frame.name)
                try:
                    self.inspector.on_frame(frame, now)
                except Exception:
                    log.exception("inspector: error on %s", frame.name)
            for frame in self._codec.unknown_frames:  # another dialect's (PX4's own): not lost, and logged raw
                self._hook.rx_raw(frame.raw, log_ns, signing.verdict(frame))
                self._peers.handle(frame, now, addr)
                if frame.src_system == self.sysid:
                    self._health.on_frame(frame, now)
            for frame, verdict in self._codec.rejected_frames:  # refused by signing: dropped, but logged raw
                self._hook.rx_raw(frame.raw, log_ns, signing.refused(frame, verdict), refused=True)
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
        hook = self._frame_hooks.get(frame.name)
        if hook is not None and not hook(frame, now):
            return False
        for svc in self._services:
            svc.handle(frame, now)
        for q in self._message_queues.get(frame.name, ()):  # newest wins: drop the oldest
            if q.full():
                q.get_nowait()
            q.put_nowait(frame.msg)
        return apply(self._state, frame.msg)

    def _on_heartbeat(self, frame: Frame, now: float) -> bool:
        """Only the autopilot's HEARTBEAT goes on (to the services, streams and state)."""
        if frame.src_component != mav.MAV_COMP_ID_AUTOPILOT1:
            return False
        if self._health.on_heartbeat(now):
            log.warning("link to system %d regained", self.sysid)
        return True

    def _on_wind_cov(self, frame: Frame, now: float) -> bool:
        if self._wind_compid is None:  # the first component that streams WIND_COV takes the gusts
            self._wind_compid = frame.src_component
        return True

    def _send_heartbeat(self, now: float) -> None:
        self._next_heartbeat_s = now + HEARTBEAT_PERIOD_S
        self._send(Output(messages=[heartbeat_message(mav_type=mav.MAV_TYPE_GCS, autopilot=mav.MAV_AUTOPILOT_INVALID,
                                                      base_mode=0, custom_mode=0, system_status=mav.MAV_STATE_ACTIVE)]))

    async def _timer_loop(self) -> None:
        while True:
            now = self._now()
            if now >= self._next_heartbeat_s:
                self._send_heartbeat(now)
            for svc in self._services:
                try:
                    svc.poll(now)
                except Exception:
                    log.exception("error polling %s", type(svc).__name__)
            self._hook.flush()
            if self._health.check(now):
                log.warning("link to system %d lost (no heartbeat for %.1f s)", self.sysid, now - (
                    self._health.last_heartbeat_s or now))
                for ev in self._state_events:
                    ev.set()
            await asyncio.sleep(POLL_PERIOD_S)
