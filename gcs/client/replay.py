"""Replaying a recording through the client's own receive path: ``gcs tui --replay FILE.mcap``.

``ReplaySource.load(path)`` reads what the client received (``/mavlink/raw`` with ``dir`` rx; frames the live
signing check refused are left out, as the live client dropped them) and the ground station's ``/gcs/events``;
a truncated file gives what the reader's recovery gets back (``recovered``). ``ReplayTransport`` hands the
frames to a ``Vehicle`` as a live transport would, each group of frames received together as one datagram, at
their log time × ``ReplayClock.rate``; it has no socket and sends nothing. ``ReplayVehicle`` is a ``Vehicle`` on
it whose link clock is the recording's (pausing the replay pauses the link's time: no LOST alarm, and the end
of the recording is no lost link), whose commands, parameter and mission operations raise ``ReplayRefused``
at once, and whose HEARTBEATs go nowhere. Everything that feeds on the client's receive path (state, link
health, signing counters, ``messages()`` streams, an inspector) sees the recorded frames.

Seeking forward delivers the frames up to the new position as fast as the client takes them; seeking back
needs a fresh vehicle (its state holds the past): ``open_replay`` again with the clock moved back, which
replays from the start at full speed up to the position.
"""

from __future__ import annotations

import asyncio
import base64
import logging
import math
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import orjson

from gcs.client.errors import ConnectTimeout, GcsError
from gcs.client.vehicle import Vehicle
from gcs.recorder.reader import RecordingReadError, read_filtered
from link.errors import TransportError
from link.service import Output
from link.transport import Endpoint, Transport

log = logging.getLogger(__name__)

RAW_TOPIC = "/mavlink/raw"
EVENTS_TOPIC = "/gcs/events"
#: datagrams handed to the client per loop turn while catching up (a seek forward); then it drains them.
CATCH_UP_BATCH = 64
#: the replay rate's bounds (the keys halve and double it within them).
MIN_RATE, MAX_RATE = 1.0 / 64, 64.0
_ACCEPTED = frozenset({"ok", "unsigned_allowed"})
_EVENT = "replay-event"  # the peer of an inbox item that is a /gcs/events entry, not a datagram
PEER = "replay"  # the peer address the replayed datagrams come from


class ReplayFileError(ValueError):
    """The file cannot be replayed: missing, not an MCAP, or no received MAVLink frames in it."""


class ReplayRefused(GcsError):
    """A command, parameter or mission operation during a replay: nothing is ever sent."""


@dataclass(frozen=True)
class ReplaySource:
    """A recording's received frames and events, in log-time order.

    Attributes:
        path: the file.
        datagrams: ``[(log_time_ns, bytes)]``: the frames received together (one log time) joined.
        events: ``[(log_time_ns, kind, data)]`` of ``/gcs/events``.
        frames: received frames kept; refused: frames the live signing check had refused (left out).
        recovered: the file had no usable index (truncated) and was read up to its first damaged record.
        bytes_read, file_bytes: how much of the file that was.
    """

    path: Path
    datagrams: list[tuple[int, bytes]]
    events: list[tuple[int, str, dict[str, Any]]]
    frames: int
    refused: int
    recovered: bool
    bytes_read: int
    file_bytes: int

    @property
    def start_ns(self) -> int:
        return self.datagrams[0][0]

    @property
    def end_ns(self) -> int:
        return self.datagrams[-1][0]

    @property
    def duration_s(self) -> float:
        return (self.end_ns - self.start_ns) / 1e9

    @classmethod
    def load(cls, path: str | Path) -> ReplaySource:
        """Read ``path``. Raises ReplayFileError (one line) for a missing or unreadable file, one that is not an
        MCAP recording, or one with no received frame."""
        path = Path(path)
        frames: list[tuple[int, bytes]] = []
        refused = 0

        def raw(log_ns: int, data: bytes) -> None:
            nonlocal refused
            try:
                obj = orjson.loads(data)
                if obj.get("dir") != "rx":
                    return
                verdict = obj.get("verdict")
                if verdict is not None and verdict not in _ACCEPTED:
                    refused += 1
                    return
                frames.append((log_ns, base64.b64decode(obj["b64"])))
            except (ValueError, KeyError, TypeError, AttributeError):
                return  # a damaged record: skipped (the codec would drop its bytes anyway)

        def reset() -> None:
            nonlocal refused
            frames.clear()
            refused = 0

        try:
            rec = read_filtered(path, topics={EVENTS_TOPIC}, sinks={RAW_TOPIC: raw}, reset=reset)
        except FileNotFoundError:
            raise ReplayFileError(f"{path}: no such file") from None
        except IsADirectoryError:
            raise ReplayFileError(f"{path}: is a directory") from None
        except RecordingReadError as exc:
            raise ReplayFileError(str(exc)) from None
        except OSError as exc:
            raise ReplayFileError(f"{path}: cannot read: {exc.strerror or exc}") from None
        if not frames:
            raise ReplayFileError(f"{path}: no received MAVLink frames in it ({RAW_TOPIC}, dir rx)")
        frames.sort(key=lambda f: f[0])  # stable: frames of one log time keep their order
        datagrams: list[tuple[int, bytes]] = []
        i = 0
        while i < len(frames):
            j = i + 1
            while j < len(frames) and frames[j][0] == frames[i][0]:
                j += 1
            datagrams.append((frames[i][0], b"".join(f[1] for f in frames[i:j])))
            i = j
        events = [(t, str(obj.get("kind", "?")), dict(obj.get("data") or {}))
                  for t, _p, obj in rec.topics.get(EVENTS_TOPIC, [])]
        return cls(path, datagrams, events, len(frames), refused, rec.recovered, rec.bytes_read, rec.file_bytes)


class ReplayClock:
    """Where a replay is, in the recording's log time, and how fast it goes. Thread-safe (the UI steers it while
    the link thread reads it). ``rate`` is recording seconds per wall second."""

    def __init__(self, start_ns: int, end_ns: int, rate: float = 1.0) -> None:
        if not (math.isfinite(rate) and rate > 0):
            raise ValueError(f"replay rate must be a finite number > 0, got {rate!r}")
        self.start_ns, self.end_ns = start_ns, end_ns
        self._lock = threading.Lock()
        self._pos_ns = start_ns  # at _wall_s
        self._wall_s = time.monotonic()
        self._rate = rate
        self._paused = False
        self.wake: Callable[[], None] = lambda: None  # set by the transport: it re-plans at once

    def _now_locked(self) -> int:
        if self._paused:
            return self._pos_ns
        pos = self._pos_ns + int((time.monotonic() - self._wall_s) * self._rate * 1e9)
        return min(pos, self.end_ns)

    def now_ns(self) -> int:
        with self._lock:
            return self._now_locked()

    def now_s(self) -> float:
        """The position in s of log time (the replayed link's clock)."""
        return self.now_ns() / 1e9

    @property
    def elapsed_s(self) -> float:
        return (self.now_ns() - self.start_ns) / 1e9

    @property
    def rate(self) -> float:
        return self._rate

    @property
    def paused(self) -> bool:
        return self._paused

    @property
    def at_end(self) -> bool:
        return self.now_ns() >= self.end_ns

    def _rebase(self) -> None:
        self._pos_ns, self._wall_s = self._now_locked(), time.monotonic()

    def set_rate(self, rate: float) -> float:
        """Clamp ``rate`` to [MIN_RATE, MAX_RATE] and go on at it; the rate set."""
        with self._lock:
            self._rebase()
            self._rate = min(max(rate, MIN_RATE), MAX_RATE)
        self.wake()
        return self._rate

    def set_paused(self, paused: bool) -> None:
        with self._lock:
            self._rebase()
            self._paused = paused
        self.wake()

    def seek(self, pos_ns: int) -> int:
        """Move to ``pos_ns`` (clamped to the recording); the new position. Back is only meaningful with a fresh
        vehicle (``open_replay``)."""
        with self._lock:
            self._pos_ns, self._wall_s = min(max(pos_ns, self.start_ns), self.end_ns), time.monotonic()
            pos = self._pos_ns
        self.wake()
        return pos


class ReplayTransport(Transport):
    """The recorded datagrams from the start, at the clock's pace; ``send`` drops (and counts) everything.

    ``/gcs/events`` entries go to ``on_event(log_time_ns, kind, data)`` in order with the frames: when the
    client's receive loop reaches them."""

    datagram = True

    def __init__(self, source: ReplaySource, clock: ReplayClock,
                 on_event: Callable[[int, str, dict[str, Any]], None] | None = None) -> None:
        # no URL and no socket: Transport's own __init__ parses a URL, so its attributes are set here
        self.url = f"replay://{source.path}"
        self.endpoint = Endpoint("replay", "", 0)
        self.send_errors = 0
        self.recv_dropped = 0
        self.on_data = None
        self._inbox: asyncio.Queue[object] = asyncio.Queue()
        self._stopped: str | None = None
        self.source, self.clock, self.on_event = source, clock, on_event
        self.delivered = 0  # datagrams handed to the client
        self.ended = False  # every datagram delivered
        self._task: asyncio.Task[None] | None = None
        self._wake = asyncio.Event()

    async def start(self) -> None:
        loop = asyncio.get_running_loop()

        def wake() -> None:
            try:
                loop.call_soon_threadsafe(self._wake.set)
            except RuntimeError:  # the loop closed
                pass

        self.clock.wake = wake
        self._task = asyncio.create_task(self._run(), name="gcs-replay")

    async def _run(self) -> None:
        dgs, events = self.source.datagrams, self.source.events
        i = k = 0
        while i < len(dgs):
            target = self.clock.now_ns()
            batch = 0
            while i < len(dgs) and dgs[i][0] <= target:
                while k < len(events) and events[k][0] <= dgs[i][0]:
                    self._inbox.put_nowait((k, _EVENT))
                    k += 1
                self._inbox.put_nowait((dgs[i][1], PEER))
                i += 1
                batch += 1
                if batch >= CATCH_UP_BATCH:  # catching up: let the client take these first
                    while not self._inbox.empty():
                        await asyncio.sleep(0.001)
                    batch, target = 0, self.clock.now_ns()
            self.delivered = i
            if i >= len(dgs):
                break
            self._wake.clear()
            wait_s = None if self.clock.paused else max((dgs[i][0] - target) / 1e9 / self.clock.rate, 0.0)
            try:
                await asyncio.wait_for(self._wake.wait(), wait_s)
            except TimeoutError:
                pass
        for k2 in range(k, len(events)):
            self._inbox.put_nowait((k2, _EVENT))
        self.ended = True
        log.info("replay of %s: end of the recording", self.source.path)

    async def recv(self) -> tuple[bytes, object]:
        while True:
            data, peer = await super().recv()
            if peer is not _EVENT:
                return data, peer
            if self.on_event is not None:
                t, kind, obj = self.source.events[int(data)]  # type: ignore[call-overload]
                self.on_event(t, kind, obj)

    def send(self, data: bytes, address: object | None = None) -> None:
        self._count_send_error("replay: nothing is sent")

    async def close(self) -> None:
        self._stop("closed")
        if self._task is not None:
            self._task.cancel()
            try:
                await self._task
            except (asyncio.CancelledError, Exception):
                pass

    @property
    def local_address(self) -> tuple[str, int] | None:
        return None


_REFUSED = ("replaying a recording: nothing is sent (commands, parameters and missions are refused)")


class ReplayVehicle(Vehicle):
    """A ``Vehicle`` on a ``ReplayTransport``: the recording's frames through the live receive path, the
    recording's clock for the link, nothing sent. ``feed`` gets, in receive order, ``("pos", LOCAL_POSITION_NED)``,
    ``("wind", WIND_COV)`` and ``("event", (log_time_ns, kind, data))`` for a display to drain (a deque: one
    thread appends, another pops; unbounded, so a catch-up loses nothing)."""

    def __init__(self, transport: ReplayTransport) -> None:
        super().__init__(transport)
        self.replay = transport
        self._now = transport.clock.now_s
        self.feed: deque[tuple[str, Any]] = deque()
        transport.on_event = lambda t, kind, data: self.feed.append(("event", (t, kind, data)))
        for name, tag in (("LOCAL_POSITION_NED", "pos"), ("WIND_COV", "wind")):
            old = self._frame_hooks.get(name)
            self._frame_hooks[name] = self._feeding(tag, old)

        async def refused(*_args: object, **_kwargs: object) -> Any:
            raise ReplayRefused(_REFUSED)

        for svc, names in ((self.commands, ("command",)), (self.param, ("get", "set", "get_all")),
                           (self.mission, ("upload", "download", "clear"))):
            for name in names:
                setattr(svc, name, refused)

    def _feeding(self, tag: str, then: Callable[[Any, float], bool] | None) -> Callable[[Any, float], bool]:
        def hook(frame: Any, now: float) -> bool:
            self.feed.append((tag, frame.msg))
            return True if then is None else then(frame, now)
        return hook

    def _send(self, out: Output) -> None:
        """Nothing leaves a replay (our HEARTBEAT included)."""


async def open_replay(source: ReplaySource, clock: ReplayClock, *, timeout_s: float = 10.0) -> ReplayVehicle:
    """A ``ReplayVehicle`` replaying ``source`` from its start at ``clock``'s pace (from its position: what lies
    before is replayed at full speed), once the recording's first autopilot HEARTBEAT went through.

    Raises:
        ConnectTimeout: no autopilot HEARTBEAT in the recording (by its end, or within ``timeout_s`` of wall time).
    """
    transport = ReplayTransport(source, clock)
    await transport.start()
    v = ReplayVehicle(transport)
    v._tasks = [asyncio.create_task(v._receive_loop(), name="gcs-rx"),
                asyncio.create_task(v._timer_loop(), name="gcs-timer")]
    deadline = time.monotonic() + timeout_s
    while not v._found.done():
        if (transport.ended and transport._inbox.empty()) or time.monotonic() > deadline:
            await v.close()
            raise ConnectTimeout(f"no autopilot HEARTBEAT in {source.path}"
                                 + ("" if transport.ended else f" within {timeout_s:g} s"))
        await asyncio.sleep(0.01)
    return v


__all__ = ["ReplayClock", "ReplayFileError", "ReplayRefused", "ReplaySource", "ReplayTransport", "ReplayVehicle",
           "TransportError", "open_replay"]
