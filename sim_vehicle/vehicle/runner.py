"""Run a ``Vehicle`` on asyncio transports: outputs by URL, pacing by ``--speed``, clean shutdown.

The simulation advances in 10 ms control periods. At ``speed`` X > 0 the loop keeps simulation time at
X × wall time, never running ahead; at X = 0 it runs as fast as it can. Either way it yields to the event
loop at least every ``SLICE_S`` of wall time, so that a command waits for at most about one slice before
the vehicle reads it.

Falling behind (a starved CPU, a cold numba cache while the flight code runs as plain Python): a lag of up
to ``MAX_LAG_S`` of wall time is caught up by ticking without sleeping; anything beyond it is dropped, i.e.
simulation time slips (runs slower than X × wall time) instead of bursting through the backlog and flooding
the link. The first slip is announced once (STATUSTEXT WARNING and a log line); the total slip is logged at
exit.

Datagrams: the telemetry of one tick goes out packed into as few datagrams as fit ``DATAGRAM_BUDGET_B``
(one Ethernet MTU's UDP payload, as PX4 packs its streams); answers (command ACKs, parameter and mission
traffic, status texts) go out at once, one frame per datagram, never packed with telemetry, so a lost
telemetry datagram never takes an answer with it. Stream links (TCP, serial) get the same bytes.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import signal
import sys
import time
from collections.abc import Iterable, Sequence

import numpy as np

from controllers._jit import compile_in_child, release
from link.dialect import mav
from link.transport import Transport, open_transport
from link.transport_udp import UdpInTransport
from sim_vehicle.autopilot import flight
from sim_vehicle.physics import plant as plant_mod
from sim_vehicle.physics.plant import PlantSim
from sim_vehicle.signing import SigningKeeper, TrustedLinks
from sim_vehicle.vehicle.core import H_S, Vehicle

log = logging.getLogger(__name__)

DEFAULT_OUTPUTS = ("udpout://127.0.0.1:14550", "udpout://127.0.0.1:14540")
SLICE_S = 0.0005  # wall time the simulation runs between two yields to the event loop (commands wait at most ~this)
MAX_LAG_S = 0.1  # wall s the simulation may be behind before the rest is dropped (simulation time slips)
DATAGRAM_BUDGET_B = 1472  # 1500 B Ethernet MTU - 20 B IPv4 - 8 B UDP


def pack(frames: Iterable[bytes], budget_b: int = DATAGRAM_BUDGET_B) -> list[bytes]:
    """Frames joined, in order, into as few datagrams of at most ``budget_b`` bytes as a greedy fill gives
    (a frame is never split; one larger than the budget goes alone)."""
    out: list[bytes] = []
    cur: list[bytes] = []
    size = 0
    for f in frames:
        if cur and size + len(f) > budget_b:
            out.append(b"".join(cur))
            cur, size = [], 0
        cur.append(f)
        size += len(f)
    if cur:
        out.append(b"".join(cur))
    return out


def stop_on_signals(stop: asyncio.Event) -> None:
    """Set ``stop`` on SIGINT and SIGTERM (where the loop can take signal handlers)."""
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGINT, signal.SIGTERM):
        with contextlib.suppress(NotImplementedError, RuntimeError):  # not on the main thread
            loop.add_signal_handler(sig, stop.set)


def learn_peers_on_accept(transport: Transport) -> Transport:
    """A udpin link learns a peer only from a frame we accepted (``admit_peer``), never from any datagram: a
    forged source address must not make us stream to a third party (docs/security.md)."""
    if isinstance(transport, UdpInTransport):
        transport.learn_peers = False
    return transport


def admit_peer(transport: Transport, addr: object, accepted: int) -> None:
    """After a datagram from ``addr`` with ``accepted`` frames that act: ``addr`` is a peer of the link."""
    if accepted and isinstance(transport, UdpInTransport):
        transport.admit(addr)


async def open_outputs(urls: Sequence[str]) -> list[Transport]:
    """Open every ground-station link (a udpin one learning peers only by ``admit_peer``); on a failure close those
    already open and re-raise."""
    opened: list[Transport] = []
    try:
        for url in urls:
            opened.append(learn_peers_on_accept(await open_transport(url)))
    except BaseException:
        for t in opened:
            with contextlib.suppress(Exception):
                await t.close()
        raise
    return opened


def child_compiles() -> None:
    """From now on the background compilations start with a child process filling numba's cache (and run)."""
    compile_in_child([sys.executable, "-m", "sim_vehicle.precompile", "--vehicle"])
    release()


def prime_plant(plant: object, *, child: bool = True) -> None:
    """Queue the compilation of the plant's step (a ``PlantSim``; anything else has none) on throw-away copies."""
    if child:
        child_compiles()
    if isinstance(plant, PlantSim):
        p = plant
        plant_mod.plant_period(p.x.copy(), np.zeros(4), np.zeros(3), p.q.copy(), p.h_s, p.n_sub,
                               tuple(a.copy() for a in p.ws))


def prime_kernels(vehicle: Vehicle, *, child: bool = True) -> None:
    """Queue the compilation of the flight code (``controllers._jit.background``) now, each kernel called once on
    throw-away copies, instead of at its first use (the law's is the first armed period). The vehicle flies the
    plain-Python versions of the same functions until each is compiled. ``child``: numba compiles in a child
    process (``python -m sim_vehicle.precompile --vehicle``) that fills the cache, so that its compiler never
    holds this process's GIL; this process then only loads the cache (where none can be written: in-process)."""
    prime_plant(vehicle.plant, child=child)
    ap, loop = vehicle.autopilot, vehicle.autopilot.loop
    flight.control(ap.t_s, np.nan_to_num(ap.x_meas), loop.w.copy(), loop.ref.copy(), loop.p.copy(), loop.u.copy(),
                   loop.w_dot.copy(), loop.diag.copy())
    flight.rotor_commands(loop.u.copy(), loop.b, loop.k, loop.w_sq_min, loop.w_sq_max, loop.w_sq.copy())
    flight.wrap_pi(0.0)


class Pacer:
    """Simulation time against wall time at ``speed`` (> 0), with the lag rule above. Sans-IO: takes now_s."""

    def __init__(self, speed: float, sim0_s: float, wall0_s: float, max_lag_s: float = MAX_LAG_S) -> None:
        self.speed, self.max_lag_s = speed, max_lag_s
        self.sim0_s, self.wall0_s = sim0_s, wall0_s
        self.slip_s = 0.0  # simulation seconds dropped so far
        self.slips = 0

    def target(self, now_s: float) -> float:
        """The simulation time due at wall time ``now_s``."""
        return self.sim0_s + (now_s - self.wall0_s) * self.speed

    def due(self, sim_s: float, now_s: float) -> bool:
        """True when the next period (ending at ``sim_s + H_S``) is due; drops a lag beyond ``max_lag_s`` first."""
        lag_s = self.target(now_s) - sim_s
        if lag_s > self.max_lag_s * self.speed:
            drop = lag_s - self.max_lag_s * self.speed
            self.sim0_s -= drop
            self.slip_s += drop
            self.slips += 1
        return sim_s + H_S <= self.target(now_s) + 1e-9

    def ahead_wall_s(self, sim_s: float, now_s: float) -> float:
        """Wall seconds until simulation time ``sim_s`` is due (<= 0: due or late)."""
        return (sim_s - self.target(now_s)) / self.speed


class VehicleRunner:
    """Owns the transports and the simulation loop of one vehicle."""

    def __init__(self, vehicle: Vehicle, outputs: tuple[str, ...] = DEFAULT_OUTPUTS, speed: float = 1.0,
                 *, pack_telemetry: bool = True, keeper: SigningKeeper | None = None,
                 trusted: TrustedLinks | None = None) -> None:
        self.vehicle = vehicle
        self.keeper = keeper  # saves the signing state a SETUP_SIGNING changed (None: nothing to keep)
        self.trusted = trusted or TrustedLinks(None, outputs)
        self.outputs = outputs
        self.speed = speed
        self.pack_telemetry = pack_telemetry
        self.transports: list[Transport] = []
        self.datagrams_sent = 0  # per output link
        self.pacer: Pacer | None = None
        self._stop = asyncio.Event()
        self._warned_late = False

    def _send_tick(self, telemetry: list[bytes], answers: list[bytes]) -> None:
        """Answers first, each alone; then the tick's telemetry packed into MTU-sized datagrams."""
        packed = pack(telemetry) if self.pack_telemetry else telemetry
        for t in self.transports:
            for f in answers:
                t.send(f)
            for d in packed:
                t.send(d)
        self.datagrams_sent += len(answers) + len(packed)

    async def _reader(self, transport: Transport) -> None:
        while not self._stop.is_set():
            try:
                data, addr = await transport.recv()
            except Exception:  # closed
                return
            trusted = self.trusted.trusted(transport.url, transport.endpoint.scheme, addr)
            replies = self.vehicle.receive(data, time.monotonic(), datagram=transport.datagram, address=addr,
                                           link=transport.url, trusted=trusted)
            admit_peer(transport, addr, self.vehicle.accepted_last)
            if self.keeper is not None:
                self.keeper.poll(time.monotonic())
            for f in replies:
                transport.send(f)  # answer on the link the request came from ...
            for other in self.transports:  # ... and let the other links see it too (PX4 forwards)
                if other is not transport:
                    for f in replies:
                        other.send(f)

    def _late(self, pacer: Pacer) -> None:
        """Say once that the vehicle fell behind real time and simulation time slips."""
        if self._warned_late:
            return
        self._warned_late = True
        log.warning("sim-vehicle fell behind real time by more than %.0f ms (CPU starved?): simulation time "
                    "runs slower than %gx wall time until it keeps up", MAX_LAG_S * 1e3, self.speed)
        self.vehicle.autopilot.say("Sim behind real time: sim time slowed", mav.MAV_SEVERITY_WARNING)

    def _tick(self) -> None:
        self._send_tick(*self.vehicle.tick_split(time.monotonic()))

    async def _keep(self) -> None:
        """The signing state: written at least once a minute while signing (``SigningKeeper``)."""
        assert self.keeper is not None
        while not self._stop.is_set():
            self.keeper.poll(time.monotonic())
            await asyncio.sleep(1.0)

    async def _sim(self) -> None:
        self._tick()  # the first frames (HEARTBEAT) out before anything compiles
        prime_kernels(self.vehicle)
        if self.speed <= 0:
            while not self._stop.is_set():
                slice_end = time.monotonic() + SLICE_S
                while time.monotonic() < slice_end:
                    self._tick()
                await asyncio.sleep(0)
            return
        pacer = self.pacer = Pacer(self.speed, self.vehicle.t_s, time.monotonic())
        while not self._stop.is_set():
            slice_end = time.monotonic() + SLICE_S
            while (now := time.monotonic()) < slice_end:
                slips = pacer.slips
                if not pacer.due(self.vehicle.t_s, now):
                    break
                if pacer.slips != slips:
                    self._late(pacer)
                self._tick()
            ahead = pacer.ahead_wall_s(self.vehicle.t_s + H_S, time.monotonic())
            await asyncio.sleep(ahead if ahead > 0 else 0.0)  # behind: only yield

    async def run(self) -> None:
        for url in self.outputs:
            self.transports.append(learn_peers_on_accept(await open_transport(url)))
        stop_on_signals(self._stop)
        log.info("sim-vehicle up: outputs %s, speed %s", ", ".join(self.outputs), self.speed)
        tasks = [asyncio.create_task(self._reader(t)) for t in self.transports]
        tasks.append(asyncio.create_task(self._sim()))
        if self.keeper is not None:
            tasks.append(asyncio.create_task(self._keep()))
        await self._stop.wait()
        for t in tasks:
            t.cancel()
        await asyncio.gather(*tasks, return_exceptions=True)
        for tr in self.transports:
            await tr.close()
        if self.keeper is not None:
            self.keeper.save()
        if self.pacer is not None and self.pacer.slip_s > 0:
            log.warning("simulation time slipped %.2f s behind %gx wall time in %d late periods",
                        self.pacer.slip_s, self.speed, self.pacer.slips)

    def stop(self) -> None:
        self._stop.set()
