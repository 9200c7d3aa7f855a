"""Run a ``HilClient`` on asyncio transports: the simulator link, the ground-station outputs, shutdown.

The simulator link is ``--sim URL``: ``tcpout://HOST:PORT`` (PX4's way: the simulator listens, we connect,
retrying every 0.5 s until one listens and again after it goes away) or ``serial://DEVICE:BAUD`` (a
board-style link: the same protocol, and the simulator routes ground-station traffic over it). There is no
pacing here: the simulator's HIL_SENSOR stream is the clock (lockstep), so a paused simulator pauses the
autopilot, ground-station time stamps included, as with PX4.

The TCP link is the hot path of lockstep (one round trip per 4 ms of simulation): it is an asyncio
``Protocol`` whose ``data_received`` runs the client and writes the answer in the same callback (TCP_NODELAY,
one write per answer), with no task switch in between; the serial link and the ground-station links use
``link.transport``.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import os
import socket
import time

from link.errors import TransportError
from link.transport import Transport, open_transport, parse_url
from sim_vehicle.hil.fc.client import HilClient
from sim_vehicle.signing import SigningKeeper, TrustedLinks
from sim_vehicle.vehicle.runner import admit_peer, open_outputs, prime_kernels, stop_on_signals

log = logging.getLogger(__name__)

DEFAULT_SIM = "tcpout://127.0.0.1:4560"
DEFAULT_OUTPUTS = ("udpout://127.0.0.1:14550", "udpout://127.0.0.1:14540")
WATCH_S = 0.05  # wall s between checks of the simulator connection
SIM_SILENT_S = 1.0  # wall s without simulator bytes on a live connection before the autopilot says so
GARBAGE_REPORT_S = 5.0  # wall s between reports of new garbage on the simulator link
RETRY_S = 0.5  # wall s between connection attempts (PX4 retries too)
CONNECT_TIMEOUT_S = 2.0


class _SimProtocol(asyncio.Protocol):
    """The TCP simulator link: bytes straight into the runner, in the event loop's callback."""

    def __init__(self, runner: AutopilotRunner) -> None:
        self.runner = runner
        self.lost: asyncio.Future[None] = asyncio.get_running_loop().create_future()
        self.transport: asyncio.Transport | None = None

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        assert isinstance(transport, asyncio.Transport)
        self.transport = transport
        sock = transport.get_extra_info("socket")
        if sock is not None:
            with contextlib.suppress(OSError):
                sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        if transport.get_extra_info("sockname") != transport.get_extra_info("peername"):
            self.runner._tcp = self  # at once: the simulator's first bytes may come before _tcp_link resumes
            self.runner._tcp_local = transport.get_extra_info("sockname")[:2]

    def data_received(self, data: bytes) -> None:
        self.runner._on_sim_data(data)

    def connection_lost(self, exc: Exception | None) -> None:
        if not self.lost.done():
            self.lost.set_result(None)


class AutopilotRunner:
    """Owns the transports of one HIL-client autopilot."""

    def __init__(self, client: HilClient, *, sim: str = DEFAULT_SIM,
                 outputs: tuple[str, ...] = DEFAULT_OUTPUTS, keeper: SigningKeeper | None = None,
                 trusted: TrustedLinks | None = None) -> None:
        self.client = client
        self.keeper = keeper  # saves the signing state a SETUP_SIGNING changed (None: nothing to keep)
        self.trusted = trusted or TrustedLinks(None, outputs)  # ground-station links only
        self.sim_url = sim
        self.outputs = outputs
        self.sim: Transport | None = None  # serial
        self._tcp: _SimProtocol | None = None  # tcpout, while connected
        self._tcp_local: tuple[str, int] | None = None
        self.gcs: list[Transport] = []
        self._up = False
        self._stop = asyncio.Event()
        self._garbage_seen = 0
        self._last_sim_data_s: float | None = None  # wall s of the last bytes from the simulator
        self._silent_reported = False

    # ------------------------------------------------------------------ sending
    def _to_sim(self, frames: list[bytes]) -> None:
        if not frames:
            return
        data = frames[0] if len(frames) == 1 else b"".join(frames)  # one write per answer
        if self._tcp is not None and self._tcp.transport is not None:
            if not self._tcp.transport.is_closing():
                self._tcp.transport.write(data)
        elif self.sim is not None:
            self.sim.send(data)

    def _to_gcs(self, frames: list[bytes], skip: Transport | None = None) -> None:
        for t in self.gcs:
            if t is not skip:
                for f in frames:
                    t.send(f)

    # ------------------------------------------------------------------ the simulator's connection
    def _connected_now(self) -> bool:
        if self.sim is None:
            return self._tcp is not None
        c = getattr(self.sim, "connected", None)
        return True if c is None else bool(c)

    def _check_sim(self) -> None:
        up = self._connected_now()
        if up == self._up:
            return
        self._up = up
        if up:
            local = self._tcp_local if self.sim is None else self.sim.local_address
            log.warning("simulator connected on %s (local %s): asking for HIL_STATE_QUATERNION every 5000 us",
                        self.sim_url, local)
            self._to_sim(self.client.connected())
            self._last_sim_data_s, self._silent_reported = time.monotonic(), False
        else:
            log.warning("simulator on %s went away at time_usec=%s: the autopilot is paused; reconnecting every "
                        "0.5 s", self.sim_url, self.client.plant.time_usec)

    def _on_sim_data(self, data: bytes) -> None:
        if not self._up:
            self._check_sim()
        client = self.client
        now = time.monotonic()
        self._last_sim_data_s = now
        if self._silent_reported:
            self._silent_reported = False
            log.warning("simulator sending again")
        out = client.receive_sim(data, now, defer_report=True)
        self._to_sim(out.to_sim)  # the answer first: the simulator steps while we report
        rep = client.report()
        if rep.to_sim:
            self._to_sim(rep.to_sim)
        if out.to_gcs or rep.to_gcs:
            self._to_gcs(out.to_gcs + rep.to_gcs)

    async def _tcp_link(self) -> None:
        """tcpout: connect, serve until the simulator goes, retry every RETRY_S."""
        ep = parse_url(self.sim_url)
        loop = asyncio.get_running_loop()
        last_error: str | None = None
        while not self._stop.is_set():
            try:
                tr, proto = await asyncio.wait_for(
                    loop.create_connection(lambda: _SimProtocol(self), ep.host, ep.port), CONNECT_TIMEOUT_S)
            except (OSError, TimeoutError) as exc:
                error = ("timed out" if isinstance(exc, TimeoutError)
                         else os.strerror(exc.errno) if isinstance(exc.errno, int) and exc.errno > 0
                         else exc.strerror or str(exc))  # getaddrinfo's errors are negative
                if error != last_error:  # once per kind of failure, not every 0.5 s
                    last_error = error
                    log.warning("waiting for a simulator on %s (%s; retrying every %.1f s)", self.sim_url, error,
                                RETRY_S)
                await asyncio.sleep(RETRY_S)
                continue
            last_error = None
            if tr.get_extra_info("sockname") == tr.get_extra_info("peername"):
                tr.close()  # TCP simultaneous open onto our own ephemeral port: not a simulator
                await asyncio.sleep(RETRY_S)
                continue
            self._tcp = proto
            self._check_sim()
            try:
                await proto.lost
            finally:
                self._tcp = None
                tr.close()
            self._check_sim()
            await asyncio.sleep(RETRY_S)

    async def _sim_reader(self) -> None:
        assert self.sim is not None
        while not self._stop.is_set():
            try:
                data, _peer = await self.sim.recv()
            except TransportError as exc:
                log.error("simulator link failed: %s", exc)
                self._stop.set()
                return
            self._on_sim_data(data)

    async def _gcs_reader(self, transport: Transport) -> None:
        v = self.client.vehicle
        while not self._stop.is_set():
            try:
                data, addr = await transport.recv()
            except TransportError:
                return
            trusted = self.trusted.trusted(transport.url, transport.endpoint.scheme, addr)
            replies = v.receive(data, time.monotonic(), datagram=transport.datagram, address=addr,
                                link=transport.url, trusted=trusted)
            admit_peer(transport, addr, v.accepted_last)
            if self.keeper is not None:
                self.keeper.poll(time.monotonic())
            for f in replies:
                transport.send(f)  # answer on the link the request came from, and let the others see it
            self._to_gcs(replies, skip=transport)
            if self.client.route:
                self._to_sim(replies)

    async def _watch(self) -> None:
        next_report = time.monotonic() + GARBAGE_REPORT_S
        while not self._stop.is_set():
            self._check_sim()
            now = time.monotonic()
            if self.keeper is not None:
                self.keeper.poll(now)  # the signing state, at least once a minute while signing
            if (self._connected_now() and not self._silent_reported and self._last_sim_data_s is not None
                    and now - self._last_sim_data_s >= SIM_SILENT_S):
                self._silent_reported = True  # a paused simulator, or it serves another controller now
                log.warning("simulator connected but silent for %.1f s (paused? serving another controller?): "
                            "the autopilot waits, its clock stopped at time_usec=%s", now - self._last_sim_data_s,
                            self.client.plant.time_usec)
            if now >= next_report:
                next_report = now + GARBAGE_REPORT_S
                g = self.client.garbage
                if g > self._garbage_seen:
                    log.warning("simulator link: %d undecodable frames or byte runs ignored so far", g)
                    self._garbage_seen = g
            await asyncio.sleep(WATCH_S)

    async def run(self) -> None:
        """Open the links, serve until SIGINT/SIGTERM (or a failed serial link), close everything."""
        if parse_url(self.sim_url).scheme != "tcpout":
            self.sim = await open_transport(self.sim_url)
        try:
            self.gcs = await open_outputs(self.outputs)
        except BaseException:
            await self.close()
            raise
        stop_on_signals(self._stop)
        a = self.client.vehicle.airframe
        log.warning("sim-vehicle autopilot up: airframe %s, law %s, state %s, simulator %s, ground stations %s",
                    a.name, self.client.vehicle.autopilot.law, self.client.plant.source, self.sim_url,
                    ", ".join(self.outputs))
        prime_kernels(self.client.vehicle)  # compiled in a child process; plain Python until then, never silent
        self._check_sim()
        link = self._sim_reader() if self.sim is not None else self._tcp_link()
        tasks = [asyncio.create_task(link), asyncio.create_task(self._watch())]
        tasks += [asyncio.create_task(self._gcs_reader(t)) for t in self.gcs]
        await self._stop.wait()
        for t in tasks:
            t.cancel()
        await asyncio.gather(*tasks, return_exceptions=True)
        c, p = self.client, self.client.plant
        log.warning("sim-vehicle autopilot stopping at time_usec=%s: %d HIL_SENSOR answered (%d of them repeated "
                    "times), %d HIL_GPS, %d HIL_STATE_QUATERNION, %d steps on truth, %d on the estimator, %d garbage "
                    "frames, %d connections", p.time_usec, c.stats.replies, c.stats.repeats, p.stats.gps,
                    p.stats.states, p.stats.truth_steps, p.stats.estimator_steps, c.garbage, c.stats.connects)
        await self.close()
        if self.keeper is not None:
            self.keeper.save()

    async def close(self) -> None:
        if self._tcp is not None and self._tcp.transport is not None:
            self._tcp.transport.close()
        for t in ([self.sim] if self.sim is not None else []) + self.gcs:
            with contextlib.suppress(Exception):
                await t.close()

    def stop(self) -> None:
        self._stop.set()
