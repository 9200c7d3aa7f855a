"""Transport URLs and the common async byte-transport interface.

URLs follow MAVSDK's form (docs/architecture.md, "Processes, ports and identity"):

* ``udpin://0.0.0.0:14550``  bind and listen; answer every peer that wrote to us (``udp://`` is
  MAVSDK's deprecated alias; an empty host means ``0.0.0.0``, as in ``udp://:14540``).
* ``udpout://127.0.0.1:14550`` send to a target from an ephemeral local port; replies come back on it.
* ``tcpin://0.0.0.0:5760``  TCP server, any number of clients.
* ``tcpout://127.0.0.1:5760`` TCP client, reconnecting every 0.5 s.
* ``serial:///dev/ttyUSB0:57600`` serial device (the path may contain slashes; the baud follows the
  last colon).

Each scheme lives in its own small module (``transport_udp``, ``transport_tcp``, ``transport_serial``,
like crazyflie-lib's ``crtp`` drivers). Transports only move bytes; MAVLink framing is ``link.codec``'s job.
"""

from __future__ import annotations

import abc
import asyncio
import importlib
import logging
from collections.abc import Callable
from dataclasses import dataclass

from link.errors import TransportError

logger = logging.getLogger(__name__)

#: Scheme -> (module, class) of its transport; the alias ``udp`` is folded into ``udpin`` by parse_url.
_TRANSPORTS: dict[str, tuple[str, str]] = {
    "udpin": ("link.transport_udp", "UdpInTransport"),
    "udpout": ("link.transport_udp", "UdpOutTransport"),
    "tcpin": ("link.transport_tcp", "TcpInTransport"),
    "tcpout": ("link.transport_tcp", "TcpOutTransport"),
    "serial": ("link.transport_serial", "SerialTransport"),
}
_ALIASES = {"udp": "udpin"}
_LISTENING = frozenset({"udpin", "tcpin"})  # may bind port 0 and default an empty host to 0.0.0.0

#: Received chunks held for recv() before new ones are dropped (counted in ``recv_dropped``).
MAX_QUEUED_CHUNKS = 1024


@dataclass(frozen=True)
class Endpoint:
    """A parsed transport URL.

    Attributes:
        scheme: One of ``udpin``, ``udpout``, ``tcpin``, ``tcpout``, ``serial`` (aliases resolved).
        host: Host name or IP address (no brackets for IPv6); ``""`` for serial.
        port: UDP/TCP port, 0..65535 (0 only for the listening schemes: the OS picks); 0 for serial.
        device: Serial device path, e.g. ``/dev/ttyUSB0``; ``""`` for the network schemes.
        baud: Serial baud rate in bit/s; 0 for the network schemes.
    """

    scheme: str
    host: str
    port: int
    device: str = ""
    baud: int = 0


def _bad(url: str, problem: str) -> TransportError:
    return TransportError(f"bad transport URL {url!r}: {problem}")


def _parse_int(url: str, text: str, what: str, low: int, high: int) -> int:
    if not text:
        raise _bad(url, f"missing {what}")
    if not text.isdigit():
        raise _bad(url, f"invalid {what} {text!r} (not a number)")
    value = int(text)
    if not low <= value <= high:
        raise _bad(url, f"invalid {what} {value} (must be {low}..{high})")
    return value


def _parse_serial(url: str, rest: str) -> Endpoint:
    device, colon, baud = rest.rpartition(":")
    if not colon:
        raise _bad(url, "serial URL without baud rate (expected serial://<device>:<baud>)")
    if not device:
        raise _bad(url, "serial URL without device (expected serial://<device>:<baud>)")
    return Endpoint("serial", "", 0, device=device, baud=_parse_int(url, baud, "baud rate", 1, 100_000_000))


def _parse_host_port(url: str, scheme: str, rest: str) -> Endpoint:
    if rest.startswith("["):  # [IPv6]:port
        host, bracket, tail = rest[1:].partition("]")
        if not bracket or not tail.startswith(":"):
            raise _bad(url, "missing port (expected [host]:port)")
        port_text = tail[1:]
    else:
        host, colon, port_text = rest.rpartition(":")
        if not colon:
            raise _bad(url, "missing port (expected host:port)")
        if ":" in host:
            raise _bad(url, f"ambiguous host {host!r} (write IPv6 addresses in brackets: [::1]:14550)")
    if any(c in host for c in "/?#@ "):
        raise _bad(url, f"invalid host {host!r}")
    listening = scheme in _LISTENING
    if not host:
        if not listening:
            raise _bad(url, f"missing host ({scheme} needs the address to reach)")
        host = "0.0.0.0"
    port = _parse_int(url, port_text, "port", 0 if listening else 1, 65535)
    return Endpoint(scheme, host, port)


def parse_url(url: str) -> Endpoint:
    """Parse a MAVSDK-style transport URL.

    Args:
        url: e.g. ``udpin://0.0.0.0:14550``, ``udpout://127.0.0.1:14550``, ``tcpin://0.0.0.0:5760``,
            ``tcpout://127.0.0.1:5760``, ``serial:///dev/ttyUSB0:57600``; ``udp://`` means ``udpin://``.

    Returns:
        The endpoint, with the alias resolved.

    Raises:
        TransportError: one line naming the problem (unknown scheme, missing or invalid port,
            serial without baud rate, ...).
    """
    if not isinstance(url, str):
        raise TransportError(f"bad transport URL {url!r}: not a string")
    scheme, sep, rest = url.partition("://")
    if not sep:
        raise _bad(url, "missing '://' (expected e.g. udpin://0.0.0.0:14550)")
    scheme = _ALIASES.get(scheme.lower(), scheme.lower())
    if scheme not in _TRANSPORTS:
        known = ", ".join(_TRANSPORTS)
        raise _bad(url, f"unknown scheme {scheme!r} (expected one of {known}, or udp)")
    if scheme == "serial":
        return _parse_serial(url, rest)
    return _parse_host_port(url, scheme, rest)


_CLOSED = object()  # sentinel in the receive queue: wakes recv() waiters after close or failure


class Transport(abc.ABC):
    """One async byte transport per URL.

    Subclasses open their endpoint in ``start()``, hand every received chunk to ``_deliver()`` and
    implement ``send()``, ``close()`` and ``local_address``.

    Attributes:
        url: The URL this transport was made from.
        endpoint: ``parse_url(url)``.
        datagram: True when each received chunk is one datagram (UDP), False for byte streams.
        send_errors: Sends that went nowhere: nobody listening (ECONNREFUSED), no peer yet, not
            connected, unknown peer, full buffer, or after close. send() never raises for these.
        recv_dropped: Received chunks dropped because recv() was not called often enough.
    """

    datagram: bool = False

    def __init__(self, url: str) -> None:
        self.url = url
        self.endpoint = parse_url(url)
        self.send_errors = 0
        self.recv_dropped = 0
        #: Optional ``on_data(data, peer)``: when set, received chunks go straight to it (in the event loop's
        #: read callback, no queue and no task switch: a lockstep hot path) instead of to recv(); recv() then
        #: only reports the end of the transport.
        self.on_data: Callable[[bytes, object], None] | None = None
        self._inbox: asyncio.Queue[object] = asyncio.Queue()
        self._stopped: str | None = None  # why recv() now raises: closed, or the device failed

    @abc.abstractmethod
    async def start(self) -> None:
        """Open the endpoint (bind, listen, begin connecting, open the device).

        Raises:
            TransportError: the endpoint cannot be opened (address in use, no such device, ...).
        """

    @abc.abstractmethod
    def send(self, data: bytes, address: object | None = None) -> None:
        """Queue ``data`` for sending without blocking.

        Args:
            data: The bytes (for UDP: one datagram).
            address: A peer address as returned by recv(), or None for every peer (udpout: the target;
                udpin: every peer that has written to us; tcpin: every client; tcpout/serial: the stream).
        """

    @abc.abstractmethod
    async def close(self) -> None:
        """Release the endpoint; idempotent. Pending and later recv() calls raise TransportError."""

    @property
    @abc.abstractmethod
    def local_address(self) -> tuple[str, int] | None:
        """The bound (host, port) of the local socket, or None (serial, or not bound/connected yet)."""

    async def recv(self) -> tuple[bytes, object]:
        """Wait for the next received chunk.

        Returns:
            ``(data, peer)``: the bytes (one datagram for UDP) and where they came from: a socket
            address for UDP and tcpin, the target ``(host, port)`` for tcpout, the device path for serial.

        Raises:
            TransportError: the transport is closed (or its device failed).
        """
        if self._stopped is not None:
            raise TransportError(f"{self.url}: {self._stopped}")
        item = await self._inbox.get()
        if item is _CLOSED:
            self._inbox.put_nowait(_CLOSED)  # wake the next waiter too
            raise TransportError(f"{self.url}: {self._stopped}")
        assert isinstance(item, tuple)
        return item

    def _deliver(self, data: bytes, peer: object) -> None:
        """Queue a received chunk for recv(), dropping it if the queue is full."""
        if self._stopped is not None:
            return
        if self.on_data is not None:
            self.on_data(data, peer)
            return
        if self._inbox.qsize() >= MAX_QUEUED_CHUNKS:
            self.recv_dropped += 1
            if self.recv_dropped == 1 or self.recv_dropped % 1000 == 0:
                logger.warning("%s: receive queue full, %d chunks dropped", self.url, self.recv_dropped)
            return
        self._inbox.put_nowait((data, peer))

    def _stop(self, reason: str) -> None:
        """Make recv() raise TransportError(reason) from now on and wake its waiters."""
        if self._stopped is None:
            self._stopped = reason
            self._inbox.put_nowait(_CLOSED)

    def _count_send_error(self, reason: str) -> None:
        self.send_errors += 1
        logger.debug("%s: send dropped (%s), %d so far", self.url, reason, self.send_errors)

    def __repr__(self) -> str:
        return f"<{type(self).__name__} {self.url} local={self.local_address}>"


async def open_transport(url: str) -> Transport:
    """Parse ``url``, construct its transport, start it and return it.

    Raises:
        TransportError: the URL is malformed or the endpoint cannot be opened.
    """
    endpoint = parse_url(url)
    module_name, class_name = _TRANSPORTS[endpoint.scheme]
    cls: type[Transport] = getattr(importlib.import_module(module_name), class_name)
    transport = cls(url)
    try:
        await transport.start()
    except BaseException:
        await transport.close()
        raise
    logger.info("opened %r", transport)
    return transport
