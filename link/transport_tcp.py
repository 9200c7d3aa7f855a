"""TCP transports: ``tcpin://host:port`` (server, many clients) and ``tcpout://host:port`` (client).

Byte streams (``datagram = False``): a received chunk is whatever the socket delivered, not a message.
tcpout keeps trying to (re)connect every 0.5 s in a background task, so start() never waits for the
server; while it is not connected, sends are dropped and counted in ``send_errors``.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
from collections.abc import Callable
from typing import cast

from link.errors import TransportError
from link.transport import Transport

logger = logging.getLogger(__name__)

RETRY_S = 0.5  #: tcpout: pause between connection attempts, s
CONNECT_TIMEOUT_S = 2.0  #: tcpout: limit of one connection attempt, s
MAX_WRITE_BUFFER = 1 << 20  #: bytes queued for a slow peer before new sends to it are dropped
_READ_SIZE = 65536
_CLOSE_TIMEOUT_S = 1.0


async def _pump(reader: asyncio.StreamReader, peer: object, deliver: Callable[[bytes, object], None]) -> None:
    """Hand every chunk read from ``reader`` to ``deliver`` until EOF or a connection error."""
    try:
        while chunk := await reader.read(_READ_SIZE):
            deliver(chunk, peer)
    except OSError as exc:  # ConnectionResetError and friends
        logger.info("connection to %s lost: %s", peer, exc)


def _write(owner: Transport, writer: asyncio.StreamWriter, data: bytes) -> None:
    """Write without blocking; drop (and count) if the stream is closing or its buffer is full."""
    if writer.is_closing():
        owner._count_send_error("connection closing")
    elif writer.transport.get_write_buffer_size() > MAX_WRITE_BUFFER:
        owner._count_send_error("peer not reading (write buffer full)")
    else:
        writer.write(data)


async def _wait_tasks(tasks: set[asyncio.Task[None]]) -> None:
    for task in tasks:
        task.cancel()
    if tasks:
        await asyncio.wait(tasks, timeout=_CLOSE_TIMEOUT_S)


class TcpInTransport(Transport):
    """``tcpin://host:port``: a TCP server (port 0: the OS picks); recv() reports each client's address.

    ``send(data)`` goes to every connected client, ``send(data, addr)`` to that one; with no client,
    or to an unknown or departed one, the send is counted in ``send_errors``.
    """

    datagram = False

    def __init__(self, url: str) -> None:
        super().__init__(url)
        self._server: asyncio.Server | None = None
        self._clients: dict[object, asyncio.StreamWriter] = {}
        self._tasks: set[asyncio.Task[None]] = set()

    @property
    def clients(self) -> tuple[object, ...]:
        """Addresses of the connected clients, in order of connection."""
        return tuple(self._clients)

    async def start(self) -> None:
        if self._server is not None:
            raise TransportError(f"{self.url}: already started")
        try:
            self._server = await asyncio.start_server(self._serve, self.endpoint.host, self.endpoint.port)
        except OSError as exc:
            raise TransportError(f"{self.url}: cannot listen: {exc}") from exc
        logger.info("%s: listening on %s", self.url, self.local_address)

    async def _serve(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        peer = writer.get_extra_info("peername")
        if self._stopped is not None:
            writer.close()
            return
        task = asyncio.current_task()
        assert task is not None
        self._tasks.add(task)
        self._clients[peer] = writer
        logger.info("%s: client %s connected", self.url, peer)
        try:
            await _pump(reader, peer, self._deliver)
        except asyncio.CancelledError:
            # close() cancels the client tasks. Ending normally matters: Python 3.11's start_server callback
            # reads a cancelled handler's exception and logs "Exception in callback ..." with a traceback.
            pass
        finally:
            self._clients.pop(peer, None)
            self._tasks.discard(task)
            writer.close()
            logger.info("%s: client %s disconnected", self.url, peer)

    def send(self, data: bytes, address: object | None = None) -> None:
        if address is None:
            if not self._clients:
                self._count_send_error("no client connected")
            for writer in list(self._clients.values()):
                _write(self, writer, data)
        elif (client := self._clients.get(address)) is not None:
            _write(self, client, data)
        else:
            self._count_send_error(f"no client {address}")

    @property
    def local_address(self) -> tuple[str, int] | None:
        if self._server is None or not self._server.sockets:
            return None
        return cast("tuple[str, int]", self._server.sockets[0].getsockname()[:2])

    async def close(self) -> None:
        self._stop("closed")
        if self._server is not None:
            self._server.close()
        for writer in list(self._clients.values()):
            writer.close()
        await _wait_tasks(set(self._tasks))
        if self._server is not None:
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(self._server.wait_closed(), _CLOSE_TIMEOUT_S)


class TcpOutTransport(Transport):
    """``tcpout://host:port``: a TCP client that connects in the background and reconnects when dropped.

    recv() reports the fixed peer ``(host, port)`` of the URL; the ``address`` of send() is ignored.
    """

    datagram = False

    def __init__(self, url: str) -> None:
        super().__init__(url)
        self._peer = (self.endpoint.host, self.endpoint.port)
        self._task: asyncio.Task[None] | None = None
        self._writer: asyncio.StreamWriter | None = None

    @property
    def connected(self) -> bool:
        """True while a connection to the server is up."""
        return self._writer is not None and not self._writer.is_closing()

    async def start(self) -> None:
        if self._task is not None:
            raise TransportError(f"{self.url}: already started")
        self._task = asyncio.create_task(self._run(), name=f"tcpout {self._peer}")

    async def _run(self) -> None:
        waiting_logged = False
        while True:
            streams = await self._connect(log=not waiting_logged)
            if streams is None:
                waiting_logged = True
                await asyncio.sleep(RETRY_S)
                continue
            reader, writer = streams
            self._writer = writer
            logger.info("%s: connected from %s", self.url, self.local_address)
            try:
                await _pump(reader, self._peer, self._deliver)
            finally:
                self._writer = None
                writer.close()
            logger.info("%s: disconnected, reconnecting every %.1f s", self.url, RETRY_S)
            waiting_logged = True
            await asyncio.sleep(RETRY_S)

    async def _connect(self, *, log: bool) -> tuple[asyncio.StreamReader, asyncio.StreamWriter] | None:
        """One connection attempt; None if it failed."""
        try:
            reader, writer = await asyncio.wait_for(asyncio.open_connection(*self._peer), CONNECT_TIMEOUT_S)
        except (OSError, TimeoutError) as exc:
            (logger.info if log else logger.debug)("%s: cannot connect yet (%s), retrying", self.url, exc)
            return None
        if writer.get_extra_info("sockname") == writer.get_extra_info("peername"):
            writer.close()  # TCP simultaneous open onto our own ephemeral port: not a server
            return None
        return reader, writer

    def send(self, data: bytes, address: object | None = None) -> None:
        if self._writer is None:
            self._count_send_error("not connected")
        else:
            _write(self, self._writer, data)

    @property
    def local_address(self) -> tuple[str, int] | None:
        if self._writer is None:
            return None
        return cast("tuple[str, int]", self._writer.get_extra_info("sockname")[:2])

    async def close(self) -> None:
        self._stop("closed")
        if self._task is not None:
            await _wait_tasks({self._task})
        if self._writer is not None:
            self._writer.close()
            self._writer = None
