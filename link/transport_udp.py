"""UDP transports: ``udpin://host:port`` (listen, answer peers) and ``udpout://host:port`` (send to a target).

Both keep one socket for sending and receiving, so a peer always sees us write from the port it wrote
to (MAVLINK_CLIENTS.md §2). Each received chunk is one datagram (``datagram = True``).

A target nobody listens on is normal (DESIGN.md): the ICMP port-unreachable that comes back surfaces
as ECONNREFUSED on a later send or receive; it is counted in ``send_errors`` and sending goes on.
"""

from __future__ import annotations

import asyncio
import logging
import socket

from link.errors import TransportError
from link.transport import Transport

logger = logging.getLogger(__name__)

_CLOSE_TIMEOUT_S = 1.0
#: bytes of kernel receive buffer we ask for: ~1.5 s of the vehicle's stream at --speed 20 (Linux's default,
#: 208 KiB, holds 0.3 s). Root gets it whatever net.core.rmem_max says (SO_RCVBUFFORCE); others up to that cap.
RECV_BUFFER_BYTES = 4 * 1024 * 1024


def _grow_receive_buffer(sock: socket.socket | None, url: str) -> None:
    """Ask the kernel for RECV_BUFFER_BYTES of receive buffer (a burst waits there while we are busy)."""
    if sock is None:
        return
    force = getattr(socket, "SO_RCVBUFFORCE", None)
    for opt in ([force] if force is not None else []) + [socket.SO_RCVBUF]:
        try:
            sock.setsockopt(socket.SOL_SOCKET, opt, RECV_BUFFER_BYTES)
            break
        except OSError:
            continue
    got = sock.getsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF)
    logger.debug("%s: receive buffer %d bytes", url, got)


class _Protocol(asyncio.DatagramProtocol):
    """Forwards asyncio's datagram callbacks to the owning transport."""

    def __init__(self, owner: _UdpTransport) -> None:
        self._owner = owner

    def datagram_received(self, data: bytes, addr: tuple[str, int]) -> None:
        self._owner._on_datagram(data, addr)

    def error_received(self, exc: Exception) -> None:
        self._owner._on_error(exc)

    def connection_lost(self, exc: Exception | None) -> None:
        self._owner._on_lost(exc)


class _UdpTransport(Transport):
    """What udpin and udpout share: the asyncio datagram endpoint, errors, close."""

    datagram = True

    def __init__(self, url: str) -> None:
        super().__init__(url)
        self._transport: asyncio.DatagramTransport | None = None
        self._lost: asyncio.Future[None] | None = None

    async def _open(self, **addresses: tuple[str, int]) -> None:
        """Create the datagram endpoint (``local_addr=`` or ``remote_addr=``)."""
        if self._transport is not None:
            raise TransportError(f"{self.url}: already started")
        loop = asyncio.get_running_loop()
        try:
            self._transport, _ = await loop.create_datagram_endpoint(lambda: _Protocol(self), **addresses)
        except OSError as exc:
            raise TransportError(f"{self.url}: cannot open UDP socket: {exc}") from exc
        self._lost = loop.create_future()  # set by connection_lost, which can only follow a success
        _grow_receive_buffer(self._transport.get_extra_info("socket"), self.url)

    def _on_datagram(self, data: bytes, addr: tuple[str, int]) -> None:
        self._deliver(data, addr)

    def _on_error(self, exc: Exception) -> None:
        if isinstance(exc, ConnectionRefusedError):
            self._count_send_error("nobody listening (ECONNREFUSED)")
        else:
            self.send_errors += 1
            logger.warning("%s: socket error: %s", self.url, exc)

    def _on_lost(self, exc: Exception | None) -> None:
        if exc is not None:
            logger.error("%s: socket failed: %s", self.url, exc)
        self._stop("closed" if exc is None else f"socket failed: {exc}")
        if self._lost is not None and not self._lost.done():
            self._lost.set_result(None)

    def _sendto(self, data: bytes, address: object | None) -> None:
        if self._transport is None or self._transport.is_closing():
            self._count_send_error("not open")
            return
        self._transport.sendto(data, address)  # OSErrors go to error_received, never raised

    @property
    def local_address(self) -> tuple[str, int] | None:
        if self._transport is None:
            return None
        return self._transport.get_extra_info("sockname")[:2]

    async def close(self) -> None:
        self._stop("closed")
        if self._transport is not None and not self._transport.is_closing():
            self._transport.close()
        if self._lost is not None:
            try:
                await asyncio.wait_for(asyncio.shield(self._lost), _CLOSE_TIMEOUT_S)
            except TimeoutError:
                logger.warning("%s: socket did not report closing", self.url)


class UdpInTransport(_UdpTransport):
    """``udpin://host:port``: bind (port 0: the OS picks) and answer every peer that writes to us.

    ``send(data)`` goes to every peer seen so far, ``send(data, addr)`` to that one. Before any peer
    has written, send(data) has nowhere to go and is counted in ``send_errors``.
    """

    def __init__(self, url: str) -> None:
        super().__init__(url)
        self._peers: dict[object, None] = {}  # insertion-ordered set of source addresses

    @property
    def peers(self) -> tuple[object, ...]:
        """The source addresses that have written to us, in order of first datagram."""
        return tuple(self._peers)

    async def start(self) -> None:
        await self._open(local_addr=(self.endpoint.host, self.endpoint.port))
        logger.info("%s: listening on %s", self.url, self.local_address)

    def _on_datagram(self, data: bytes, addr: tuple[str, int]) -> None:
        if addr not in self._peers:
            self._peers[addr] = None
            logger.info("%s: new peer %s", self.url, addr)
        self._deliver(data, addr)

    def send(self, data: bytes, address: object | None = None) -> None:
        if address is not None:
            self._sendto(data, address)
        elif not self._peers:
            self._count_send_error("no peer yet")
        else:
            for peer in self._peers:
                self._sendto(data, peer)


class UdpOutTransport(_UdpTransport):
    """``udpout://host:port``: send to the target from an ephemeral local port; replies come back on it.

    The socket is connected to the target, so the kernel reports ICMP port-unreachable (counted in
    ``send_errors``) and only the target's datagrams are received. Consequently a broadcast target
    (whose replies come from other addresses) is not supported.
    """

    def __init__(self, url: str) -> None:
        super().__init__(url)
        self._target: tuple[str, int] | None = None

    @property
    def target(self) -> tuple[str, int] | None:
        """The resolved (host, port) datagrams are sent to (None before start)."""
        return self._target

    async def start(self) -> None:
        await self._open(remote_addr=(self.endpoint.host, self.endpoint.port))
        assert self._transport is not None
        self._target = self._transport.get_extra_info("peername")[:2]
        logger.info("%s: sending to %s from %s", self.url, self._target, self.local_address)

    def send(self, data: bytes, address: object | None = None) -> None:
        if address is not None and not (isinstance(address, tuple) and address[:2] == self._target):
            logger.warning("%s: cannot send to %s, only to the target %s", self.url, address, self._target)
            self._count_send_error("not the target")
            return
        self._sendto(data, None)
