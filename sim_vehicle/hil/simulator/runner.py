"""Run a ``Bridge`` on asyncio transports: the flight-controller link, the ground-station outputs, pacing.

The flight controller's link is ``--autopilot URL``: ``tcpin://`` (the default, port 4560: PX4 SITL, or any
controller, connects to us; the newest connection is the controller, older ones are ignored), or
``serial://`` (a board in HITL, always present). Pacing: in lockstep the plant steps once per reply, never
faster than ``speed`` × real time (``speed`` 0: as fast as the controller answers); in free-run (before the
controller's first reply) at ``speed`` × real time, or 1× when ``speed`` is 0, as jMAVSim and Gazebo do.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import time

from link.errors import TransportError
from link.transport import Transport, open_transport
from sim_vehicle.hil.simulator.bridge import H_S, Bridge, BridgeOutput, Phase
from sim_vehicle.signing import SigningKeeper, TrustedLinks
from sim_vehicle.vehicle.runner import admit_peer, open_outputs, prime_plant, stop_on_signals

log = logging.getLogger(__name__)

DEFAULT_AUTOPILOT = "tcpin://127.0.0.1:4560"  # loopback: the simulator link is unsigned (docs/security.md)
DEFAULT_OUTPUTS = ("udpout://127.0.0.1:14550",)
TIMER_S = 0.05  # wall s between polls of the bridge's timers and the controller's connection
RESYNC_S = 0.25  # wall s behind the pace after which the pace restarts instead of catching up


class BridgeRunner:
    """Owns the transports, the simulation loop and the timers of one bridge."""

    def __init__(self, bridge: Bridge, *, autopilot: str = DEFAULT_AUTOPILOT,
                 outputs: tuple[str, ...] = DEFAULT_OUTPUTS, speed: float = 1.0,
                 keeper: SigningKeeper | None = None, trusted: TrustedLinks | None = None) -> None:
        self.bridge = bridge
        self.keeper = keeper  # saves the signing state a SETUP_SIGNING changed (None: nothing to keep)
        self.trusted = trusted or TrustedLinks(None, outputs)  # who may send SETUP_SIGNING: ground-station links
        self.autopilot_url = autopilot
        self.outputs = outputs
        self.speed = speed
        self.fc: Transport | None = None
        self.gcs: list[Transport] = []
        self.peer: object | None = None  # the controller's address on tcpin (None: serial / no controller)
        self._stop = asyncio.Event()
        self._wake = asyncio.Event()

    # ------------------------------------------------------------------ sending
    def _send(self, out: BridgeOutput, *, to_gcs: bool = True) -> None:
        if self.fc is not None and out.to_fc and self.bridge.phase is not Phase.NO_FC:
            # one write per step: HIL_SENSOR and the HIL_GPS / HIL_STATE_QUATERNION of the same step reach the
            # controller together (fewer syscalls; a controller answering at the end of a read sees them all)
            self.fc.send(out.to_fc[0] if len(out.to_fc) == 1 else b"".join(out.to_fc), self.peer)
        if to_gcs:
            for t in self.gcs:
                for f in out.to_gcs:
                    t.send(f)

    # ------------------------------------------------------------------ the controller's connection
    def _check_fc(self) -> None:
        """Follow tcpin connections: the newest client is the controller."""
        clients = getattr(self.fc, "clients", None)
        if clients is None:
            return
        newest = clients[-1] if clients else None
        if newest == self.peer:
            return
        self.peer = newest
        if newest is None:
            self.bridge.fc_disconnected()
        else:
            if len(clients) > 1:
                log.warning("%d controllers connected: only the newest (%s) is served", len(clients), newest)
            self.bridge.fc_connected(newest)
        self._wake.set()

    def _on_fc_data(self, data: bytes, peer: object) -> None:
        """Bytes from the controller, in the transport's read callback (no queue, no task switch)."""
        self._check_fc()
        if self.peer is not None and peer != self.peer:
            return  # an older connection that has not gone yet
        b = self.bridge
        self._send(b.receive_fc(data, time.monotonic()))
        if b.ready and self.speed == 0 and b.phase is Phase.LOCKSTEP:
            self._send(b.step(time.monotonic()))  # as fast as the controller answers: no task switch
        elif b.ready:
            self._wake.set()

    async def _fc_reader(self) -> None:
        """Waits for the end of the controller link (its bytes go to ``_on_fc_data``)."""
        assert self.fc is not None
        self.fc.on_data = self._on_fc_data
        while not self._stop.is_set():
            try:
                data, peer = await self.fc.recv()  # only what was queued before on_data was set
                self._on_fc_data(data, peer)
            except TransportError as exc:
                log.error("flight-controller link failed: %s", exc)
                self.bridge.fc_disconnected()
                self._stop.set()
                return

    # ------------------------------------------------------------------ ground stations
    async def _gcs_reader(self, transport: Transport) -> None:
        while not self._stop.is_set():
            try:
                data, addr = await transport.recv()
            except TransportError:
                return
            trusted = self.trusted.trusted(transport.url, transport.endpoint.scheme, addr)
            self._send(self.bridge.receive_gcs(data, time.monotonic(), link=transport.url,
                                               datagram=transport.datagram, trusted=trusted))
            admit_peer(transport, addr, self.bridge.gcs.accepted_last)
            if self.keeper is not None:
                self.keeper.poll(time.monotonic())

    async def _timers(self) -> None:
        while not self._stop.is_set():
            self._check_fc()
            self._send(self.bridge.poll(time.monotonic()))
            if self.keeper is not None:
                self.keeper.poll(time.monotonic())  # the signing state, at least once a minute while signing
            if self.bridge.ready:
                self._wake.set()
            await asyncio.sleep(TIMER_S)

    # ------------------------------------------------------------------ simulation
    async def _sim(self) -> None:
        b = self.bridge
        anchor: tuple[float, int, Phase] | None = None  # (wall s, steps, phase) the pace counts from
        n = 0
        while not self._stop.is_set():
            if not b.ready:
                self._wake.clear()
                with contextlib.suppress(TimeoutError):
                    await asyncio.wait_for(self._wake.wait(), TIMER_S)
                continue
            rate = self.speed if self.speed > 0 else (1.0 if b.phase is Phase.FREE_RUN else 0.0)
            if rate > 0:
                now = time.monotonic()
                if anchor is None or anchor[2] is not b.phase:
                    anchor = (now, b.steps, b.phase)
                target = anchor[0] + (b.steps - anchor[1]) * H_S / rate
                if target > now:
                    await asyncio.sleep(target - now)
                    continue
                if now - target > RESYNC_S:  # the controller was slow or gone: do not burst to catch up
                    anchor = (now, b.steps, b.phase)
            else:
                anchor = None
            self._send(b.step(time.monotonic()))
            n += 1
            if n % 32 == 0:
                await asyncio.sleep(0)

    async def run(self) -> None:
        """Open the links, serve until SIGINT/SIGTERM (or a failed serial link), close everything."""
        self.fc = await open_transport(self.autopilot_url)
        self.fc.on_data = self._on_fc_data
        try:
            self.gcs = await open_outputs(self.outputs)
        except BaseException:
            await self.close()
            raise
        stop_on_signals(self._stop)
        prime_plant(self.bridge.plant)
        if getattr(self.fc, "clients", None) is None:
            self.bridge.fc_connected(self.autopilot_url)  # serial: the board is always there
        log.warning("sim-vehicle hil up: airframe %s, flight controller on %s (local %s), ground stations %s, "
                    "speed %s", self.bridge.config.airframe, self.autopilot_url, self.fc.local_address,
                    ", ".join(self.outputs), self.speed)
        tasks = [asyncio.create_task(self._fc_reader()), asyncio.create_task(self._sim()),
                 asyncio.create_task(self._timers())]
        tasks += [asyncio.create_task(self._gcs_reader(t)) for t in self.gcs]
        await self._stop.wait()
        for t in tasks:
            t.cancel()
        await asyncio.gather(*tasks, return_exceptions=True)
        s = self.bridge.stats
        log.warning("sim-vehicle hil stopping at time_usec=%d: %d HIL_SENSOR, %d replies (%d stale), %d refused "
                    "and %d clamped controls, %d garbage frames", self.bridge.time_usec, s.sensors_sent, s.replies,
                    s.stale_replies, s.refused_controls, s.clamped_controls, self.bridge.garbage)
        await self.close()
        if self.keeper is not None:
            self.keeper.save()

    async def close(self) -> None:
        for t in ([self.fc] if self.fc is not None else []) + self.gcs:
            with contextlib.suppress(Exception):
                await t.close()

    def stop(self) -> None:
        self._stop.set()
