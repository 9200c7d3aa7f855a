"""``ThreadedVehicle``: a ``Vehicle`` whose link runs on an event loop of its own, in a thread of its own.

A user interface's event loop stalls while it lays out and renders a screen: tens of milliseconds on an idle
laptop, far more on a loaded one. A client on that loop reads nothing meanwhile; the socket's queue fills, the
kernel drops datagrams, COMMAND_ACKs and HEARTBEATs wait behind the screen, and the link looks lost while the
vehicle is fine. Here the transport, the decoding, the MAVLink services, the state and the recorder live on a
private loop in a daemon thread (``gcs-link``); the caller's loop only awaits results and reads snapshots.

The surface is ``Vehicle``'s: every coroutine method (``arm()``, ``upload_mission()``…), and those of its
services (``action``, ``param``, ``mission``, ``commands``: ``await tv.param.get("CTL_LAW")``), runs on the
link loop and is awaited from the caller's loop (cancelling the caller's await cancels the operation on the
link loop); the async streams (``messages()``, ``telemetry()``) are carried across the threads; ``state`` and
``link`` are snapshots that the link thread publishes every ``PUBLISH_PERIOD_S`` (the link's counters live in
deques that only their own thread may walk); other attributes read the vehicle directly. Synchronous methods
that write to the recorder (``set_objective``, ``record_event``) are safe because ``Recorder`` locks.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import contextlib
import functools
import inspect
import logging
import threading
from collections import deque
from collections.abc import AsyncIterator, Awaitable, Callable, Coroutine, Sequence
from types import TracebackType
from typing import Any, TypeVar

from gcs.client.health import LinkHealth
from gcs.client.inspector_thread import ThreadedInspector
from gcs.client.recording import RecorderLike
from gcs.client.signing import SigningHealth
from gcs.client.state import State
from gcs.client.vehicle import Vehicle

log = logging.getLogger(__name__)

T = TypeVar("T")

#: Messages buffered per ``messages()`` subscriber between the threads (the oldest are dropped beyond).
STREAM_BUFFER = 4096
#: s between two snapshots of ``state`` and ``link`` published by the link thread.
PUBLISH_PERIOD_S = 0.02
#: s to wait for the link thread to stop.
STOP_TIMEOUT_S = 2.0

_END = object()


class LinkThread:
    """An asyncio event loop running forever in a daemon thread; ``run()`` awaits a coroutine on it."""

    def __init__(self, name: str = "gcs-link") -> None:
        self.loop = asyncio.new_event_loop()
        self._thread = threading.Thread(target=self._main, name=name, daemon=True)
        self._thread.start()

    def _main(self) -> None:
        asyncio.set_event_loop(self.loop)
        try:
            self.loop.run_forever()
        finally:
            with contextlib.suppress(Exception):
                pending = asyncio.all_tasks(self.loop)
                for task in pending:
                    task.cancel()
                self.loop.run_until_complete(asyncio.gather(*pending, return_exceptions=True))
            self.loop.close()

    @property
    def alive(self) -> bool:
        return self._thread.is_alive()

    def submit(self, coro: Coroutine[Any, Any, T]) -> concurrent.futures.Future[T]:
        """Schedule ``coro`` on the link loop (from any thread)."""
        return asyncio.run_coroutine_threadsafe(coro, self.loop)

    async def run(self, coro: Coroutine[Any, Any, T]) -> T:
        """Await ``coro`` on the link loop from another loop; cancelling this await cancels it there."""
        return await asyncio.wrap_future(self.submit(coro))

    def stop(self) -> None:
        """Stop the loop (its tasks are cancelled) and join the thread; idempotent."""
        if self._thread.is_alive():
            self.loop.call_soon_threadsafe(self.loop.stop)
            if threading.current_thread() is not self._thread:
                self._thread.join(STOP_TIMEOUT_S)


class ThreadedVehicle:
    """``await ThreadedVehicle.connect(url)``: a ``Vehicle`` on its own I/O thread, same methods."""

    def __init__(self, thread: LinkThread, vehicle: Vehicle) -> None:
        self._thread = thread
        self._vehicle = vehicle
        self._closed = False
        self._published: tuple[State, LinkHealth] | None = None  # replaced whole: one atomic store
        self._publisher = thread.submit(self._publish())
        self._inspector = ThreadedInspector(thread.loop, vehicle.inspector)
        self._inspector_publisher = thread.submit(self._inspector.publish())

    async def _publish(self) -> None:  # link loop
        while True:
            self._published = (self._vehicle.state, self._vehicle.link)
            await asyncio.sleep(PUBLISH_PERIOD_S)

    def _snapshot(self) -> tuple[State, LinkHealth]:
        published = self._published
        while published is None:  # the first one is being made: at most one period
            threading.Event().wait(0.001)
            published = self._published
        return published

    @classmethod
    async def connect(cls, url: str = "udpin://0.0.0.0:14550", *, timeout_s: float = 10.0,
                      recorder: RecorderLike | None = None, signing_key: bytes | None = None,
                      signing_link_id: int | None = None, forward: Sequence[str] = ()) -> ThreadedVehicle:
        """As ``Vehicle.connect`` (same arguments and errors), with the link on a new thread."""
        return await cls.start(lambda: Vehicle.connect(url, timeout_s=timeout_s, recorder=recorder,
                                                       signing_key=signing_key, signing_link_id=signing_link_id,
                                                       forward=forward))

    @classmethod
    async def start(cls, connect: Callable[[], Coroutine[Any, Any, Vehicle]]) -> ThreadedVehicle:
        """Run ``connect()`` (any coroutine that returns a connected ``Vehicle``, e.g. ``gcs.client.replay``'s) on a
        new link thread and wrap its vehicle."""
        thread = LinkThread()
        try:
            vehicle = await thread.run(connect())
        except BaseException:
            thread.stop()
            raise
        return cls(thread, vehicle)

    async def close(self) -> None:
        """Close the vehicle on its loop, then stop the thread; idempotent."""
        if self._closed:
            return
        self._closed = True
        self._publisher.cancel()
        self._inspector_publisher.cancel()
        try:
            if self._thread.alive:
                await self._thread.run(self._vehicle.close())
        finally:
            self._thread.stop()

    async def __aenter__(self) -> ThreadedVehicle:
        return self

    async def __aexit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                        tb: TracebackType | None) -> None:
        await self.close()

    # ------------------------------------------------------------------ what the vehicle is, now

    @property
    def vehicle(self) -> Vehicle:
        """The ``Vehicle`` itself (touch it only from the link thread: ``call()``)."""
        return self._vehicle

    @property
    def state(self) -> State:
        """The latest state published by the link thread (at most PUBLISH_PERIOD_S old)."""
        return self._snapshot()[0]

    @property
    def link(self) -> LinkHealth:
        """The latest link health published by the link thread (at most PUBLISH_PERIOD_S old)."""
        return self._snapshot()[1]

    @property
    def inspector(self) -> ThreadedInspector:
        """The link's ``MessageInspector`` through snapshots the link thread publishes (gcs.client.inspector_thread)."""
        return self._inspector

    @property
    def signing(self) -> SigningHealth:
        """The link's signing, from the latest published link health (``link.signing``)."""
        return self._snapshot()[1].signing

    @property
    def sysid(self) -> int:
        return self._vehicle.sysid

    @property
    def wind_component(self) -> int | None:
        return self._vehicle.wind_component

    @property
    def recorder(self) -> RecorderLike | None:
        return self._vehicle.recorder

    @recorder.setter
    def recorder(self, recorder: RecorderLike | None) -> None:
        # one attribute store (atomic); the Recorder locks, so a frame being written as it changes is safe
        self._vehicle.recorder = recorder

    async def call(self, fn: Callable[[Vehicle], Awaitable[T]]) -> T:
        """Await ``fn(vehicle)`` on the link loop (for anything the proxy does not forward)."""
        async def _go() -> T:
            return await fn(self._vehicle)
        return await self._thread.run(_go())

    # ------------------------------------------------------------------ streams across the threads

    async def messages(self, name: str) -> AsyncIterator[Any]:
        """As ``Vehicle.messages``: every message ``name`` from now on (at most STREAM_BUFFER queued)."""
        async for m in self._stream(lambda v: v.messages(name)):
            yield m

    async def telemetry(self, rate_hz: float = 10.0) -> AsyncIterator[State]:
        """As ``Vehicle.telemetry``."""
        if not rate_hz > 0:
            raise ValueError(f"rate_hz must be > 0, got {rate_hz!r}")
        async for s in self._stream(lambda v: v.telemetry(rate_hz)):
            yield s

    async def _stream(self, open_stream: Callable[[Vehicle], AsyncIterator[Any]]) -> AsyncIterator[Any]:
        here = asyncio.get_running_loop()
        buf: deque[object] = deque(maxlen=STREAM_BUFFER)
        ready = asyncio.Event()
        woken = threading.Event()  # set while a wake-up is on its way to this loop (one per batch)

        def wake() -> None:
            woken.clear()
            ready.set()

        def push(item: object) -> None:  # link thread
            buf.append(item)
            if not woken.is_set():
                woken.set()
                with contextlib.suppress(RuntimeError):  # this loop closed
                    here.call_soon_threadsafe(wake)

        async def pump() -> None:  # link loop
            try:
                async for item in open_stream(self._vehicle):
                    push(item)
            finally:
                push(_END)

        fut = self._thread.submit(pump())
        try:
            while True:
                await ready.wait()
                ready.clear()
                while buf:
                    item = buf.popleft()
                    if item is _END:
                        return
                    yield item
        finally:
            fut.cancel()

    # ------------------------------------------------------------------ everything else: forwarded

    def __getattr__(self, name: str) -> Any:
        if name in Vehicle.SERVICES:  # vehicle.action, .param, .mission, .commands: forwarded the same way
            return ServiceProxy(self._thread, getattr(self._vehicle, name))
        return _forward(self._thread, self._vehicle, name)


class ServiceProxy:
    """A service of the vehicle (``tv.action``, ``tv.param``…) seen from another loop: its coroutine
    methods run on the link loop; its other attributes are read directly."""

    def __init__(self, thread: LinkThread, service: object) -> None:
        self._thread = thread
        self._service = service

    def __getattr__(self, name: str) -> Any:
        return _forward(self._thread, self._service, name)


def _forward(thread: LinkThread, obj: object, name: str) -> Any:
    """``obj.name``; a coroutine method wrapped to run on ``thread``'s loop and be awaited from this one."""
    attr = getattr(type(obj), name, None)
    if inspect.iscoroutinefunction(attr):
        method = getattr(obj, name)

        @functools.wraps(method)
        async def on_link_loop(*args: Any, **kwargs: Any) -> Any:
            return await thread.run(method(*args, **kwargs))
        return on_link_loop
    return getattr(obj, name)
