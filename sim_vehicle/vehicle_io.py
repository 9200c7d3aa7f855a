"""Run a ``Vehicle`` on asyncio transports: outputs by URL, pacing by ``--speed``, clean shutdown.

The simulation advances in 10 ms control periods. At ``speed`` X > 0 the loop keeps simulation time at
X × wall time (catching up when late, never running ahead); at X = 0 it runs as fast as it can. Either
way it yields to the event loop at least every ``SLICE_S`` of wall time, so that a command waits for at
most about one slice before the vehicle reads it.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import signal
import time
from collections.abc import Sequence

from link.transport import Transport, open_transport
from sim_vehicle.vehicle import H_S, Vehicle

log = logging.getLogger(__name__)

DEFAULT_OUTPUTS = ("udpout://127.0.0.1:14550", "udpout://127.0.0.1:14540")
SLICE_S = 0.0005  # wall time the simulation runs between two yields to the event loop (commands wait at most ~this)



def stop_on_signals(stop: asyncio.Event) -> None:
    """Set ``stop`` on SIGINT and SIGTERM (where the loop can take signal handlers)."""
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGINT, signal.SIGTERM):
        with contextlib.suppress(NotImplementedError, RuntimeError):  # not on the main thread
            loop.add_signal_handler(sig, stop.set)


async def open_outputs(urls: Sequence[str]) -> list[Transport]:
    """Open every ground-station link; on a failure close those already open and re-raise."""
    opened: list[Transport] = []
    try:
        for url in urls:
            opened.append(await open_transport(url))
    except BaseException:
        for t in opened:
            with contextlib.suppress(Exception):
                await t.close()
        raise
    return opened

class VehicleRunner:
    """Owns the transports and the simulation loop of one vehicle."""

    def __init__(self, vehicle: Vehicle, outputs: tuple[str, ...] = DEFAULT_OUTPUTS, speed: float = 1.0) -> None:
        self.vehicle = vehicle
        self.outputs = outputs
        self.speed = speed
        self.transports: list[Transport] = []
        self._stop = asyncio.Event()

    def _send_all(self, frames: list[bytes]) -> None:
        for t in self.transports:
            for f in frames:
                t.send(f)

    async def _reader(self, transport: Transport) -> None:
        while not self._stop.is_set():
            try:
                data, addr = await transport.recv()
            except Exception:  # closed
                return
            replies = self.vehicle.receive(data, time.monotonic(), datagram=transport.datagram, address=addr)
            for f in replies:
                transport.send(f)  # answer on the link the request came from ...
            for other in self.transports:  # ... and let the other links see it too (PX4 forwards)
                if other is not transport:
                    for f in replies:
                        other.send(f)

    async def _sim(self) -> None:
        wall0 = time.monotonic()
        sim0 = self.vehicle.t_s
        while not self._stop.is_set():
            slice_end = time.monotonic() + SLICE_S
            while time.monotonic() < slice_end:
                if self.speed > 0:
                    target = sim0 + (time.monotonic() - wall0) * self.speed
                    if self.vehicle.t_s + H_S > target + 1e-9:
                        break
                self._send_all(self.vehicle.tick(time.monotonic()))
            if self.speed > 0:
                ahead = self.vehicle.t_s - (sim0 + (time.monotonic() - wall0) * self.speed)
                await asyncio.sleep(ahead / self.speed if ahead > 0 else 0.0)  # behind: only yield
            else:
                await asyncio.sleep(0)

    async def run(self) -> None:
        for url in self.outputs:
            self.transports.append(await open_transport(url))
        stop_on_signals(self._stop)
        log.info("sim-vehicle up: outputs %s, speed %s", ", ".join(self.outputs), self.speed)
        tasks = [asyncio.create_task(self._reader(t)) for t in self.transports]
        tasks.append(asyncio.create_task(self._sim()))
        await self._stop.wait()
        for t in tasks:
            t.cancel()
        await asyncio.gather(*tasks, return_exceptions=True)
        for tr in self.transports:
            await tr.close()

    def stop(self) -> None:
        self._stop.set()
