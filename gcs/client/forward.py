"""Sharing the vehicle's link with other programs: ``Vehicle.connect(url, forward=[URL, ...])``, like MAVProxy's
``--out``.

Every frame the client's codec accepted from the vehicle link (a valid CRC, a message id our dialect knows, and,
with a signing key, passed the signing check) is sent, bytes unchanged, to every forward output; every frame a
forward peer sends that decodes with a valid CRC is sent, bytes unchanged, to the vehicle. Nothing is re-encoded:
sequence numbers, system/component ids and signatures stay the sender's. Garbage, bad CRCs and frames of message
ids our dialect does not know (their CRC cannot be checked) are dropped and counted, never relayed. A peer's frames
are not fed into our own client (its services, state, signing counters or recording): the vehicle's answers to it
come back addressed to its sysid/compid, and our command, parameter and mission transactions ignore answers
addressed to another system or component (``link.service.addressed_to_us``). A peer that uses our own identity
(255/190, QGroundControl's default) cannot be told apart: that is logged once per output and counted in
``same_identity``.

URLs are the transports' (``link.transport``): ``udpout://host:port`` sends to a program listening there (MAVSDK's
``udpin://``, QGroundControl's UDP port), ``udpin://host:port`` listens and answers every peer that sent a valid
frame, ``tcpin://``, ``tcpout://``, ``serial://``. Peers' frames go to the vehicle only (not to the other outputs).
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from gcs.client.commands import GCS_COMPID, GCS_SYSID
from link.codec import Codec, Frame
from link.errors import TransportError
from link.transport import Transport, open_transport
from link.transport_udp import UdpInTransport

log = logging.getLogger(__name__)

#: stream peers (tcpin clients) whose partial frames are kept apart, at most; the oldest is forgotten beyond.
MAX_STREAM_PEERS = 16


@dataclass(frozen=True)
class ForwardHealth:
    """Counters of one forward output.

    Attributes:
        url: the output's URL.
        to_peer_frames: vehicle frames sent to this output.
        from_peer_frames: frames from this output's peers sent on to the vehicle.
        from_peer_dropped: garbage, bad-CRC frames and unknown message ids from its peers, not relayed.
        same_identity: frames from its peers that carry our own sysid/compid (255/190).
        send_errors: the transport's sends that went nowhere (nobody listening yet is normal).
    """

    url: str
    to_peer_frames: int
    from_peer_frames: int
    from_peer_dropped: int
    same_identity: int
    send_errors: int


class _Output:
    def __init__(self, transport: Transport) -> None:
        self.transport = transport
        self.udpin = transport if isinstance(transport, UdpInTransport) else None
        if self.udpin is not None:
            self.udpin.learn_peers = False  # a peer only once it sent a valid frame (no reflection)
        self._codecs: dict[object, Codec] = {}
        self.to_peer = 0
        self.from_peer = 0
        self.dropped = 0
        self.same_identity = 0

    def codec(self, peer: object) -> Codec:
        """The decoder of ``peer`` (its own partial-frame buffer on a stream with several clients)."""
        codec = self._codecs.get(peer)
        if codec is None:
            if len(self._codecs) >= MAX_STREAM_PEERS:
                del self._codecs[next(iter(self._codecs))]
            codec = self._codecs[peer] = Codec(sysid=GCS_SYSID, compid=GCS_COMPID)
        return codec

    def health(self) -> ForwardHealth:
        return ForwardHealth(self.transport.url, self.to_peer, self.from_peer, self.dropped, self.same_identity,
                             self.transport.send_errors)


class Forwarder:
    """The forward outputs of one vehicle link. ``to_vehicle(data)`` sends bytes on the vehicle link."""

    def __init__(self, transports: Sequence[Transport], to_vehicle: Callable[[bytes], None]) -> None:
        self._outputs = [_Output(t) for t in transports]
        self._to_vehicle = to_vehicle
        self._tasks: list[asyncio.Task[None]] = []

    @classmethod
    async def open(cls, urls: Sequence[str], to_vehicle: Callable[[bytes], None]) -> Forwarder:
        """Open every URL (all or none) and start relaying their peers' frames to the vehicle.

        Raises:
            TransportError: ``forward URL: why`` for the first that cannot be parsed or opened.
        """
        opened: list[Transport] = []
        try:
            for url in urls:
                try:
                    opened.append(await open_transport(url))
                except TransportError as exc:
                    raise TransportError(f"forward {url}: {exc}") from exc
        except BaseException:
            for t in opened:
                await t.close()
            raise
        fwd = cls(opened, to_vehicle)
        fwd._tasks = [asyncio.create_task(fwd._relay_peers(out), name=f"gcs-forward-{out.transport.url}")
                      for out in fwd._outputs]
        for out in fwd._outputs:
            log.info("forwarding the vehicle link to %s", out.transport.url)
        return fwd

    @property
    def health(self) -> tuple[ForwardHealth, ...]:
        """Counters of each output, in the order given."""
        return tuple(out.health() for out in self._outputs)

    def from_vehicle(self, frames: Sequence[Frame]) -> None:
        """Send the accepted frames of one received datagram (or stream chunk) to every output, as one write."""
        if not frames:
            return
        data = frames[0].raw if len(frames) == 1 else b"".join(f.raw for f in frames)
        for out in self._outputs:
            out.transport.send(data)
            out.to_peer += len(frames)

    async def _relay_peers(self, out: _Output) -> None:
        transport = out.transport
        while True:
            try:
                data, peer = await transport.recv()
            except TransportError:
                return
            codec = out.codec(peer)
            before = codec.stats.bad + codec.stats.unknown
            frames = codec.decode_datagram(data) if transport.datagram else codec.decode(data)
            out.dropped += codec.stats.bad + codec.stats.unknown - before
            if not frames:
                continue
            if out.udpin is not None:
                out.udpin.admit(peer)
            ours = sum(1 for f in frames if f.src_system == GCS_SYSID and f.src_component == GCS_COMPID)
            if ours:
                if not out.same_identity:
                    log.warning("forward %s: a peer sends as %d/%d, our own identity: the vehicle's answers to it"
                                " cannot be told from ours (give it another system id)", transport.url,
                                GCS_SYSID, GCS_COMPID)
                out.same_identity += ours
            out.from_peer += len(frames)
            self._to_vehicle(frames[0].raw if len(frames) == 1 else b"".join(f.raw for f in frames))

    async def close(self) -> None:
        """Stop relaying and close every output; idempotent."""
        for t in self._tasks:
            t.cancel()
        for t in self._tasks:
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await t
        self._tasks = []
        for out in self._outputs:
            await out.transport.close()
