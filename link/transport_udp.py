"""UDP transports: ``udpin://host:port`` (listen, answer peers) and ``udpout://host:port`` (send to a target).

Both keep one socket for sending and receiving, so a peer always sees us write from the port it wrote
to (docs/clients.md §2). Each received chunk is one datagram (``datagram = True``).

A target nobody listens on is normal (docs/architecture.md): the ICMP port-unreachable that comes back
surfaces as ECONNREFUSED on a later send or receive; it is counted in ``send_errors`` and sending goes on.
"""

from __future__ import annotations

import asyncio
import logging
import socket
from typing import cast

from link.errors import TransportError
from link.transport import Transport

logger = logging.getLogger(__name__)

_CLOSE_TIMEOUT_S = 1.0
#: bytes of kernel receive buffer we ask for: ~1.5 s of the vehicle's stream at --speed 20 (Linux's default,
#: 208 KiB, holds 0.3 s). Root gets it whatever net.core.rmem_max says (SO_RCVBUFFORCE); others up to that cap.
RECV_BUFFER_BYTES = 4 * 1024 * 1024


#: datagrams read per wake-up at most (then the loop runs its other callbacks before reading on).
READ_BATCH = 256
#: bytes per recvfrom: the largest IPv4 UDP payload, so no datagram is ever cut.
MAX_DATAGRAM = 65_535


def _read_in_batches(transport: asyncio.DatagramTransport, protocol: asyncio.DatagramProtocol,
                     sock: socket.socket) -> None:
    """Replace the transport's one-datagram-per-wake-up reader with one that drains up to READ_BATCH.

    asyncio's datagram transport reads one datagram, then goes back to the selector. A thread that has to
    retake the GIL after every select() (our client's link thread, beside a user interface that keeps the
    GIL busy rendering) then pays up to the interpreter's switch interval (5 ms) per datagram: at most ~200
    datagrams a second, while a vehicle at --speed 4 sends over 1,000, and the kernel drops the rest. Reading
    every queued datagram per wake-up pays that once per batch. This swaps the reader the selector loop
    registered for the transport's socket (``_remove_reader``/``_add_reader``: the public ``add_reader``
    refuses a descriptor a transport owns); the transport's own close() removes it by file descriptor. On a
    loop without them (not a selector loop) asyncio's reader stays.
    """
    loop = asyncio.get_running_loop()
    remove, add = getattr(loop, "_remove_reader", None), getattr(loop, "_add_reader", None)
    if remove is None or add is None:
        logger.debug("batched reads unavailable on this loop")
        return
    fd = sock.fileno()

    def read_ready() -> None:
        for _ in range(READ_BATCH):
            try:
                data, addr = sock.recvfrom(MAX_DATAGRAM)
            except (BlockingIOError, InterruptedError):
                return
            except OSError as exc:
                protocol.error_received(exc)
                return
            protocol.datagram_received(data, addr)

    remove(fd)
    add(fd, read_ready)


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

    async def _open(self, *, local_addr: tuple[str, int] | None = None,
                    remote_addr: tuple[str, int] | None = None) -> None:
        """Create the socket (bound to ``local_addr`` or connected to ``remote_addr``) and its endpoint."""
        if self._transport is not None:
            raise TransportError(f"{self.url}: already started")
        loop = asyncio.get_running_loop()
        host, port = local_addr if local_addr is not None else remote_addr  # type: ignore[misc]
        sock: socket.socket | None = None
        try:
            infos = await loop.getaddrinfo(host, port, type=socket.SOCK_DGRAM)
            family, kind, proto, _, sockaddr = infos[0]
            sock = socket.socket(family, kind, proto)
            sock.setblocking(False)
            _grow_receive_buffer(sock, self.url)
            if local_addr is not None:
                sock.bind(sockaddr)
            else:
                sock.connect(sockaddr)  # UDP: no handshake, returns at once
            self._transport, protocol = await loop.create_datagram_endpoint(lambda: _Protocol(self), sock=sock)
        except OSError as exc:
            if sock is not None:
                sock.close()
            raise TransportError(f"{self.url}: cannot open UDP socket: {exc}") from exc
        _read_in_batches(self._transport, protocol, sock)
        self._lost = loop.create_future()  # set by connection_lost, which can only follow a success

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
        # OSErrors go to error_received, never raised
        self._transport.sendto(data, cast("tuple[str, int] | None", address))

    @property
    def local_address(self) -> tuple[str, int] | None:
        if self._transport is None:
            return None
        return cast("tuple[str, int]", self._transport.get_extra_info("sockname")[:2])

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
    has written, send(data) has nowhere to go and is counted in ``send_errors``. At most ``MAX_PEERS``
    addresses are kept: a new one beyond that replaces the one heard from least recently (a flood of
    datagrams from random source ports must not make every send fan out without bound).

    ``learn_peers`` False: a source address becomes a peer only by ``admit(addr)``, the caller's word that a
    frame from it was accepted (decoded, and signed with the key when signing is on). A UDP source address is
    easy to forge: learning it from any datagram lets one forged datagram make us stream to a third party
    (a reflection; docs/security.md). Our vehicle, bridge and autopilot admit on an accepted frame.
    """

    MAX_PEERS = 16

    def __init__(self, url: str) -> None:
        super().__init__(url)
        self._peers: dict[object, None] = {}  # source addresses, least recently heard first
        self.learn_peers = True

    @property
    def peers(self) -> tuple[object, ...]:
        """The source addresses that have written to us (at most MAX_PEERS), least recently heard first."""
        return tuple(self._peers)

    async def start(self) -> None:
        await self._open(local_addr=(self.endpoint.host, self.endpoint.port))
        logger.info("%s: listening on %s", self.url, self.local_address)

    def _on_datagram(self, data: bytes, addr: tuple[str, int]) -> None:
        if self.learn_peers:
            self.admit(addr)
        self._deliver(data, addr)

    def admit(self, addr: object) -> None:
        """``addr`` is a peer (the newest heard from): ``send(data)`` reaches it."""
        peers = self._peers
        if addr in peers:
            if next(reversed(peers)) != addr:  # keep the order by last datagram (cheap when it is the newest)
                del peers[addr]
                peers[addr] = None
        else:
            if len(peers) >= self.MAX_PEERS:
                old = next(iter(peers))
                del peers[old]
                logger.warning("%s: more than %d peers: forgetting %s", self.url, self.MAX_PEERS, old)
            peers[addr] = None
            logger.info("%s: new peer %s", self.url, addr)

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
