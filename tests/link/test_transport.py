"""Transports over loopback (127.0.0.1, port 0) and a pseudo-terminal: exact bytes, bounded waits."""

from __future__ import annotations

import asyncio
import os
import socket
from collections.abc import Awaitable
from typing import TypeVar

import pytest

from link.errors import TransportError
from link.transport import Endpoint, Transport, open_transport, parse_url
from link.transport_tcp import TcpOutTransport
from link.transport_udp import UdpInTransport, UdpOutTransport

T = TypeVar("T")
TIMEOUT_S = 2.0


async def bounded(aw: Awaitable[T]) -> T:
    return await asyncio.wait_for(aw, timeout=TIMEOUT_S)


async def recv(t: Transport) -> tuple[bytes, object]:
    return await bounded(t.recv())


async def expect_stream(t: Transport, expected: bytes, peer: object) -> None:
    """Read a byte stream until len(expected) bytes have arrived; assert they are expected, from peer."""
    data = b""
    while len(data) < len(expected):
        chunk, got_peer = await recv(t)
        assert got_peer == peer
        data += chunk
    assert data == expected


async def nothing_arrives(t: Transport, wait_s: float = 0.2) -> None:
    with pytest.raises(TimeoutError):
        await asyncio.wait_for(t.recv(), timeout=wait_s)


async def until(predicate, poll_s: float = 0.02) -> None:  # type: ignore[no-untyped-def]
    async def loop() -> None:
        while not predicate():
            await asyncio.sleep(poll_s)

    await bounded(loop())


def free_port(kind: int) -> int:
    """A loopback port nobody listens on right now (bound to 0, then released)."""
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


async def close_all(*transports: Transport) -> None:
    for t in transports:
        await bounded(t.close())


# --- parse_url -------------------------------------------------------------------------------------


@pytest.mark.timeout(20)
@pytest.mark.parametrize(
    ("url", "expected"),
    [
        ("udpin://0.0.0.0:14550", Endpoint("udpin", "0.0.0.0", 14550)),
        ("udp://:14540", Endpoint("udpin", "0.0.0.0", 14540)),
        ("udp://127.0.0.1:14540", Endpoint("udpin", "127.0.0.1", 14540)),
        ("udpin://127.0.0.1:0", Endpoint("udpin", "127.0.0.1", 0)),
        ("udpout://127.0.0.1:14550", Endpoint("udpout", "127.0.0.1", 14550)),
        ("tcpin://0.0.0.0:5760", Endpoint("tcpin", "0.0.0.0", 5760)),
        ("tcpout://localhost:65535", Endpoint("tcpout", "localhost", 65535)),
        ("udpout://[::1]:14550", Endpoint("udpout", "::1", 14550)),
        ("serial:///dev/ttyUSB0:57600", Endpoint("serial", "", 0, device="/dev/ttyUSB0", baud=57600)),
        ("serial://COM3:115200", Endpoint("serial", "", 0, device="COM3", baud=115200)),
        (
            "serial:///dev/serial/by-id/usb-3D_Robotics-if00:921600",
            Endpoint("serial", "", 0, device="/dev/serial/by-id/usb-3D_Robotics-if00", baud=921600),
        ),
    ],
)
def test_parse_url_good(url: str, expected: Endpoint) -> None:
    assert parse_url(url) == expected


@pytest.mark.timeout(20)
@pytest.mark.parametrize(
    ("url", "problem"),
    [
        ("", "missing '://'"),
        ("udpin:0.0.0.0:14550", "missing '://'"),
        ("http://0.0.0.0:80", "unknown scheme 'http'"),
        ("udpin://0.0.0.0", "missing port"),
        ("udpin://0.0.0.0:", "missing port"),
        ("udpout://127.0.0.1:abc", "invalid port 'abc'"),
        ("udpout://127.0.0.1:-5", "invalid port '-5'"),
        ("udpout://127.0.0.1:0", r"invalid port 0 \(must be 1\.\.65535\)"),
        ("tcpout://127.0.0.1:0", r"invalid port 0 \(must be 1\.\.65535\)"),
        ("tcpin://0.0.0.0:65536", r"invalid port 65536 \(must be 0\.\.65535\)"),
        ("udpout://:14550", "missing host"),
        ("tcpout://:5760", "missing host"),
        ("udpin://0.0.0.0:14550/path", "invalid port '14550/path'"),
        ("udpin://a/b:14550", "invalid host 'a/b'"),
        ("udpout://::1:14550", "ambiguous host"),
        ("udpout://[::1]", "missing port"),
        ("serial:///dev/ttyUSB0", "without baud rate"),
        ("serial:///dev/ttyUSB0:", "missing baud rate"),
        ("serial:///dev/ttyUSB0:fast", "invalid baud rate 'fast'"),
        ("serial:///dev/ttyUSB0:0", "invalid baud rate 0"),
        ("serial://:57600", "without device"),
    ],
)
def test_parse_url_bad(url: str, problem: str) -> None:
    with pytest.raises(TransportError, match=problem) as info:
        parse_url(url)
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(f"bad transport URL {url!r}: ")


@pytest.mark.timeout(20)
def test_open_transport_rejects_bad_url_and_busy_port() -> None:
    async def main() -> None:
        with pytest.raises(TransportError, match="unknown scheme"):
            await bounded(open_transport("ftp://127.0.0.1:21"))
        first = await bounded(open_transport("udpin://127.0.0.1:0"))
        try:
            port = first.local_address[1]  # type: ignore[index]
            with pytest.raises(TransportError, match="cannot open UDP socket"):
                await bounded(open_transport(f"udpin://127.0.0.1:{port}"))
            with pytest.raises(TransportError, match="cannot open /nonexistent/tty"):
                await bounded(open_transport("serial:///nonexistent/tty:57600"))
        finally:
            await close_all(first)

    asyncio.run(main())


# --- UDP -------------------------------------------------------------------------------------------


@pytest.mark.timeout(20)
def test_udp_sockets_ask_for_a_large_receive_buffer() -> None:
    """A burst waits in the kernel while the reader is busy: the socket asks for RECV_BUFFER_BYTES (4 MiB),
    granted in full to root (SO_RCVBUFFORCE), else up to net.core.rmem_max. Linux reports twice the size."""
    import os
    import socket as so

    from link import transport_udp

    async def main() -> None:
        t = await bounded(open_transport("udpin://127.0.0.1:0"))
        try:
            got = t._transport.get_extra_info("socket").getsockopt(so.SOL_SOCKET, so.SO_RCVBUF)  # type: ignore[union-attr]
            cap = int(open("/proc/sys/net/core/rmem_max").read()) if os.geteuid() != 0 else 1 << 40
            assert got >= min(transport_udp.RECV_BUFFER_BYTES, cap)
        finally:
            await close_all(t)

    asyncio.run(main())


@pytest.mark.timeout(30)
def test_udpin_keeps_at_most_max_peers_the_most_recently_heard() -> None:
    """A flood from many source ports (a fuzzer, a spoofer) must not make every send fan out without bound:
    beyond MAX_PEERS the peer heard from least recently is forgotten; one that keeps talking stays."""
    async def main() -> None:
        server = await bounded(open_transport("udpin://127.0.0.1:0"))
        assert isinstance(server, UdpInTransport)
        port = server.local_address[1]  # type: ignore[index]
        keeper = await bounded(open_transport(f"udpout://127.0.0.1:{port}"))
        others = [await bounded(open_transport(f"udpout://127.0.0.1:{port}")) for _ in range(2 * server.MAX_PEERS)]
        try:
            for i, o in enumerate(others):
                keeper.send(b"\xfd still here")
                assert (await recv(server))[1] == keeper.local_address
                o.send(b"\xfd %d" % i)
                assert (await recv(server))[1] == o.local_address
                assert len(server.peers) <= server.MAX_PEERS
            assert keeper.local_address in server.peers
            assert server.peers[-1] == others[-1].local_address
            assert others[0].local_address not in server.peers
        finally:
            await close_all(keeper, *others, server)

    asyncio.run(main())


@pytest.mark.timeout(20)
def test_udpin_that_does_not_learn_peers_streams_only_to_the_admitted() -> None:
    """learn_peers False: a datagram is delivered but its source is no peer until admit() (our programs admit on
    an accepted frame), so a forged source address cannot draw our stream."""
    async def main() -> None:
        server = await bounded(open_transport("udpin://127.0.0.1:0"))
        assert isinstance(server, UdpInTransport)
        server.learn_peers = False
        port = server.local_address[1]  # type: ignore[index]
        a = await bounded(open_transport(f"udpout://127.0.0.1:{port}"))
        try:
            a.send(b"\xfd refused by the caller")
            assert await recv(server) == (b"\xfd refused by the caller", a.local_address)
            assert server.peers == ()
            server.send(b"stream")
            await nothing_arrives(a)
            assert server.send_errors == 1
            server.admit(a.local_address)
            server.send(b"stream")
            assert (await recv(a))[0] == b"stream" and server.peers == (a.local_address,)
        finally:
            await close_all(a, server)

    asyncio.run(main())


@pytest.mark.timeout(20)
def test_udpin_answers_each_peer_on_the_address_it_wrote_from() -> None:
    async def main() -> None:
        server = await bounded(open_transport("udpin://127.0.0.1:0"))
        assert isinstance(server, UdpInTransport) and server.datagram
        host, port = server.local_address  # type: ignore[misc]
        assert host == "127.0.0.1" and port > 0
        a = await bounded(open_transport(f"udpout://127.0.0.1:{port}"))
        b = await bounded(open_transport(f"udpout://127.0.0.1:{port}"))
        try:
            assert isinstance(a, UdpOutTransport) and a.datagram
            assert a.local_address != b.local_address
            server.send(b"before any peer")  # nowhere to go yet: counted, not raised
            assert server.send_errors == 1

            a.send(b"\xfd hello from a")
            assert await recv(server) == (b"\xfd hello from a", a.local_address)
            b.send(b"\xfe hello from b")
            assert await recv(server) == (b"\xfe hello from b", b.local_address)
            assert server.peers == (a.local_address, b.local_address)

            server.send(b"only a", a.local_address)
            server.send(b"only b", b.local_address)
            server.send(b"everyone")
            target = ("127.0.0.1", port)
            assert await recv(a) == (b"only a", target)
            assert await recv(a) == (b"everyone", target)
            assert await recv(b) == (b"only b", target)
            assert await recv(b) == (b"everyone", target)
            await nothing_arrives(a)
            await nothing_arrives(b)

            a.send(b"reply", target)  # udpout accepts its target as an explicit address
            assert await recv(server) == (b"reply", a.local_address)
            assert a.send_errors == 0 and b.send_errors == 0
        finally:
            await close_all(a, b, server)

    asyncio.run(main())


@pytest.mark.timeout(20)
def test_udp_datagram_boundaries_are_kept() -> None:
    async def main() -> None:
        server = await bounded(open_transport("udpin://127.0.0.1:0"))
        client = await bounded(open_transport(f"udpout://127.0.0.1:{server.local_address[1]}"))  # type: ignore[index]
        try:
            payloads = [bytes(range(256)), b"\x00", b"x" * 1400]
            for p in payloads:
                client.send(p)
            assert [(await recv(server))[0] for _ in payloads] == payloads
        finally:
            await close_all(client, server)

    asyncio.run(main())


@pytest.mark.timeout(20)
def test_udpout_to_nobody_counts_errors_and_keeps_sending() -> None:
    async def main() -> None:
        port = free_port(socket.SOCK_DGRAM)
        out = await bounded(open_transport(f"udpout://127.0.0.1:{port}"))
        try:
            for i in range(5):
                out.send(b"heartbeat %d" % i)  # must not raise
                await asyncio.sleep(0.05)
            assert out.send_errors >= 1  # ICMP port-unreachable came back as ECONNREFUSED
            await nothing_arrives(out, 0.05)  # and recv() still works (no error raised to the reader)

            listener = await bounded(open_transport(f"udpin://127.0.0.1:{port}"))  # someone appears
            try:
                out.send(b"still sending")
                assert await recv(listener) == (b"still sending", out.local_address)
            finally:
                await close_all(listener)
        finally:
            await close_all(out)

    asyncio.run(main())


@pytest.mark.timeout(20)
def test_udpout_refuses_a_foreign_address_without_raising() -> None:
    async def main() -> None:
        server = await bounded(open_transport("udpin://127.0.0.1:0"))
        out = await bounded(open_transport(f"udpout://127.0.0.1:{server.local_address[1]}"))  # type: ignore[index]
        try:
            out.send(b"elsewhere", ("127.0.0.1", 9))
            assert out.send_errors == 1
            await nothing_arrives(server)
        finally:
            await close_all(out, server)

    asyncio.run(main())


@pytest.mark.timeout(20)
def test_recv_raises_after_close_and_wakes_a_waiting_reader() -> None:
    async def main() -> None:
        t = await bounded(open_transport("udpin://127.0.0.1:0"))
        waiter = asyncio.create_task(t.recv())
        await asyncio.sleep(0.01)
        await bounded(t.close())
        with pytest.raises(TransportError, match="closed"):
            await bounded(waiter)
        with pytest.raises(TransportError, match="closed"):
            await bounded(t.recv())
        t.send(b"late", ("127.0.0.1", 9))  # counted, not raised
        assert t.send_errors == 1
        await bounded(t.close())  # idempotent

    asyncio.run(main())


# --- TCP -------------------------------------------------------------------------------------------


@pytest.mark.timeout(20)
def test_tcpin_tcpout_both_ways_with_two_clients() -> None:
    async def main() -> None:
        server = await bounded(open_transport("tcpin://127.0.0.1:0"))
        assert not server.datagram
        port = server.local_address[1]  # type: ignore[index]
        a = await bounded(open_transport(f"tcpout://127.0.0.1:{port}"))
        b = await bounded(open_transport(f"tcpout://127.0.0.1:{port}"))
        try:
            assert isinstance(a, TcpOutTransport) and isinstance(b, TcpOutTransport)
            await until(lambda: a.connected and b.connected and len(server.clients) == 2)  # type: ignore[attr-defined]
            assert set(server.clients) == {a.local_address, b.local_address}  # type: ignore[attr-defined]

            a.send(b"\xfd from a \x00\r\n")
            await expect_stream(server, b"\xfd from a \x00\r\n", a.local_address)
            b.send(bytes(range(256)))
            await expect_stream(server, bytes(range(256)), b.local_address)

            server.send(b"to a", a.local_address)
            server.send(b"to b", b.local_address)
            server.send(b"+all")
            peer = ("127.0.0.1", port)
            await expect_stream(a, b"to a+all", peer)
            await expect_stream(b, b"to b+all", peer)
            assert a.send_errors == b.send_errors == server.send_errors == 0

            await bounded(a.close())  # a leaves: the server forgets it, b is unaffected
            await until(lambda: server.clients == (b.local_address,))  # type: ignore[attr-defined]
            server.send(b"after a left")
            await expect_stream(b, b"after a left", peer)
            assert server.send_errors == 0
        finally:
            await close_all(a, b, server)

    asyncio.run(main())


@pytest.mark.timeout(20)
def test_tcpout_started_before_the_server_connects_once_it_appears() -> None:
    async def main() -> None:
        port = free_port(socket.SOCK_STREAM)
        client = await bounded(open_transport(f"tcpout://127.0.0.1:{port}"))  # returns at once
        server: Transport | None = None
        try:
            assert isinstance(client, TcpOutTransport)
            await asyncio.sleep(0.6)  # at least one refused attempt and a retry pause
            assert not client.connected and client.local_address is None
            client.send(b"dropped")
            assert client.send_errors == 1

            server = await bounded(open_transport(f"tcpin://127.0.0.1:{port}"))
            await until(lambda: client.connected)
            client.send(b"hello server")
            await expect_stream(server, b"hello server", client.local_address)
            server.send(b"hello client")
            await expect_stream(client, b"hello client", ("127.0.0.1", port))
        finally:
            await close_all(client, *([server] if server else []))

    asyncio.run(main())


@pytest.mark.timeout(20)
def test_tcpout_reconnects_after_the_server_restarts() -> None:
    async def main() -> None:
        server = await bounded(open_transport("tcpin://127.0.0.1:0"))
        port = server.local_address[1]  # type: ignore[index]
        client = await bounded(open_transport(f"tcpout://127.0.0.1:{port}"))
        try:
            assert isinstance(client, TcpOutTransport)
            await until(lambda: client.connected)
            await bounded(server.close())
            await until(lambda: not client.connected)
            server = await bounded(open_transport(f"tcpin://127.0.0.1:{port}"))
            await until(lambda: client.connected)
            client.send(b"back again")
            await expect_stream(server, b"back again", client.local_address)
        finally:
            await close_all(client, server)

    asyncio.run(main())


@pytest.mark.timeout(20)
def test_tcpin_without_clients_counts_send_errors() -> None:
    async def main() -> None:
        server = await bounded(open_transport("tcpin://127.0.0.1:0"))
        try:
            server.send(b"nobody")
            server.send(b"nobody", ("127.0.0.1", 9))
            assert server.send_errors == 2
        finally:
            await close_all(server)

    asyncio.run(main())


# --- serial ----------------------------------------------------------------------------------------


async def read_fd(fd: int, n: int) -> bytes:
    """Read exactly n bytes from a non-blocking fd through the event loop."""
    loop = asyncio.get_running_loop()
    buf = bytearray()
    done: asyncio.Future[None] = loop.create_future()

    def on_readable() -> None:
        buf.extend(os.read(fd, 4096))
        if len(buf) >= n and not done.done():
            done.set_result(None)

    loop.add_reader(fd, on_readable)
    try:
        await bounded(done)
    finally:
        loop.remove_reader(fd)
    return bytes(buf)


@pytest.mark.timeout(20)
def test_serial_over_a_pseudo_terminal_both_ways() -> None:
    async def main() -> None:
        master, slave = os.openpty()
        os.set_blocking(master, False)
        port: Transport | None = None
        try:
            device = os.ttyname(slave)
            port = await bounded(open_transport(f"serial://{device}:57600"))
            assert not port.datagram and port.local_address is None

            every_byte = bytes(range(256))  # raw mode: no echo, no CR/LF mapping, no signals
            os.write(master, every_byte)
            await expect_stream(port, every_byte, device)

            port.send(every_byte[::-1])
            port.send(b"\xfd\x09")
            assert await read_fd(master, 258) == every_byte[::-1] + b"\xfd\x09"
            assert port.send_errors == 0

            await bounded(port.close())
            with pytest.raises(TransportError, match="closed"):
                await bounded(port.recv())
            port.send(b"late")
            assert port.send_errors == 1
        finally:
            if port is not None:
                await close_all(port)
            os.close(master)
            os.close(slave)

    asyncio.run(main())


@pytest.mark.timeout(20)
def test_serial_recv_raises_when_the_device_goes_away() -> None:
    async def main() -> None:
        master, slave = os.openpty()
        port: Transport | None = None
        try:
            port = await bounded(open_transport(f"serial://{os.ttyname(slave)}:115200"))
            os.close(slave)
            os.close(master)  # the other end hangs up: the slave side reads EIO
            master = slave = -1
            with pytest.raises(TransportError, match="read error|EOF"):
                await bounded(port.recv())
            port.send(b"into the void")
            assert port.send_errors == 1
        finally:
            if port is not None:
                await close_all(port)
            for fd in (master, slave):
                if fd >= 0:
                    os.close(fd)

    asyncio.run(main())


def test_tcpin_close_with_a_client_connected_logs_no_asyncio_error(caplog: pytest.LogCaptureFixture) -> None:
    """close() cancels the client tasks; Python 3.11's start_server callback logged each cancelled one as
    "Exception in callback ..." with a traceback (the bridge, stopped while a flight controller is connected)."""

    async def main() -> None:
        t = await bounded(open_transport("tcpin://127.0.0.1:0"))
        host, port = t.local_address  # type: ignore[misc]
        _r, w = await bounded(asyncio.open_connection(host, port))
        await asyncio.sleep(0.1)
        assert len(t.clients) == 1  # type: ignore[attr-defined]
        await t.close()
        await asyncio.sleep(0.1)
        w.close()

    with caplog.at_level("ERROR", logger="asyncio"):
        asyncio.run(main())
    assert "Exception in callback" not in caplog.text
