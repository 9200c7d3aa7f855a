"""Following the vehicle's LOCAL_POSITION_NED during an experiment: vehicle time, position, the 1-s means of
position and velocity, and the settle rule (see :mod:`gcs.experiment.runner` for the phases)."""

from __future__ import annotations

import asyncio
import contextlib
import math
from collections import deque
from collections.abc import Callable
from typing import Any

SETTLE_RADIUS_M = 0.1
SETTLE_SPEED_M_S = 0.1
SETTLE_HOLD_S = 2.0
SPEED_AVERAGE_S = 1.0
STALL_S = 5.0  # wall s without a position sample


class FlightError(Exception):
    """A phase that did not complete: ``phase`` and the reason (the message)."""

    def __init__(self, phase: str, reason: str) -> None:
        super().__init__(f"{phase}: {reason}")
        self.phase = phase
        self.reason = reason


class Interrupt:
    """Ctrl+C, as seen by the waits. ``run_experiment``'s SIGINT handler sets it and cancels the flight's task;
    but Python 3.11's ``asyncio.wait_for`` loses a cancellation that lands just as its awaitable completes — at
    ~50 telemetry samples a second of waiting it did, now and then, and the experiment flew on to the end — so
    every telemetry wait also checks this and raises CancelledError itself."""

    def __init__(self) -> None:
        self._set = False

    def set(self) -> None:
        self._set = True

    def clear(self) -> None:
        self._set = False

    def is_set(self) -> bool:
        return self._set


INTERRUPT = Interrupt()


class Telemetry:
    """Follows every LOCAL_POSITION_NED of the vehicle: vehicle time, position, speed, the settle rule."""

    def __init__(self, vehicle: Any, *, stall_s: float = STALL_S,
                 dead: Callable[[], str | None] = lambda: None) -> None:
        self._v = vehicle
        self._stall_s = stall_s
        self._dead = dead
        self.t_s: float | None = None  # vehicle boot s of the latest sample
        self.pos_enu: tuple[float, float, float] | None = None
        self.speed_m_s = math.nan  # |velocity averaged over SPEED_AVERAGE_S|, m/s
        self._vel: deque[tuple[float, float, float, float]] = deque()
        self._vsum = [0.0, 0.0, 0.0]
        self._pos: deque[tuple[float, float, float, float]] = deque()
        self._psum = [0.0, 0.0, 0.0]
        self.samples = 0
        self.objective: tuple[float, float, float] | None = None
        self.inside_since: float | None = None  # vehicle s since when every sample met the settle rule
        self._event = asyncio.Event()
        self._task = asyncio.create_task(self._follow(), name="experiment-telemetry")

    @property
    def distance_m(self) -> float:
        """3-D distance to the objective (nan without either)."""
        if self.objective is None or self.pos_enu is None:
            return math.nan
        return math.dist(self.pos_enu, self.objective)

    @property
    def mean_distance_m(self) -> float:
        """3-D distance of the position averaged over SPEED_AVERAGE_S to the objective (nan without either)."""
        if self.objective is None or not self._pos:
            return math.nan
        n = len(self._pos)
        return math.dist([v / n for v in self._psum], self.objective)

    def _mean_pos(self, t: float) -> None:
        """Add the latest position to the running mean over SPEED_AVERAGE_S (sensor noise averages out)."""
        if self._pos and t < self._pos[-1][0]:
            self._pos.clear()
            self._psum = [0.0, 0.0, 0.0]
        assert self.pos_enu is not None
        self._pos.append((t, *self.pos_enu))
        for i, x in enumerate(self.pos_enu):
            self._psum[i] += x
        while t - self._pos[0][0] > SPEED_AVERAGE_S:
            old = self._pos.popleft()
            for i in range(3):
                self._psum[i] -= old[i + 1]

    @property
    def settled(self) -> bool:
        return (self.inside_since is not None and self.t_s is not None
                and self.t_s - self.inside_since >= SETTLE_HOLD_S)

    def track(self, objective: tuple[float, float, float]) -> None:
        """Start the settle rule against ``objective`` (ENU m) from the next sample."""
        self.objective = objective
        self.inside_since = None

    async def _follow(self) -> None:
        async for m in self._v.messages("LOCAL_POSITION_NED"):
            t = float(m.time_boot_ms) / 1000.0
            self.t_s = t
            self.pos_enu = (float(m.y), float(m.x), -float(m.z))
            full = self._average(t, float(m.vx), float(m.vy), float(m.vz))
            self.samples += 1
            self._mean_pos(t)
            if self.objective is not None:
                ok = (full and self.mean_distance_m <= SETTLE_RADIUS_M
                      and self.speed_m_s < SETTLE_SPEED_M_S)
                if not ok:
                    self.inside_since = None
                elif self.inside_since is None:
                    self.inside_since = t
            self._event.set()

    def _average(self, t: float, vx: float, vy: float, vz: float) -> bool:
        """Add a velocity sample to the running mean over SPEED_AVERAGE_S; True once the span is covered."""
        if self._vel and t < self._vel[-1][0]:  # time went back (a reboot): start over
            self._vel.clear()
            self._vsum = [0.0, 0.0, 0.0]
        self._vel.append((t, vx, vy, vz))
        for i, x in enumerate((vx, vy, vz)):
            self._vsum[i] += x
        while t - self._vel[0][0] > SPEED_AVERAGE_S:
            _, *old = self._vel.popleft()
            for i, x in enumerate(old):
                self._vsum[i] -= x
        n = len(self._vel)
        self.speed_m_s = math.sqrt(sum((x / n) ** 2 for x in self._vsum))
        return t - self._vel[0][0] >= SPEED_AVERAGE_S - 0.05

    async def first_sample(self, phase: str) -> float:
        """Vehicle time of the first sample (waits for it, bounded by the stall time)."""
        while self.t_s is None:
            await self._next(phase)
        return self.t_s

    async def _next(self, phase: str) -> None:
        self._event.clear()
        try:
            await asyncio.wait_for(self._event.wait(), self._stall_s)
        except TimeoutError:
            why = self._dead() or "vehicle stopped or link lost"
            raise FlightError(phase, f"no position telemetry for {self._stall_s:g} s ({why})") from None
        if INTERRUPT.is_set():  # a Ctrl+C whose cancellation wait_for swallowed (see Interrupt)
            raise asyncio.CancelledError

    async def wait_until(self, phase: str, cond: Callable[[], bool], timeout_s: float, what: str) -> float:
        """Wait until ``cond()`` holds after a sample; at most ``timeout_s`` of vehicle time. Returns the
        vehicle time. Raises FlightError (``"<what> within <timeout> s of vehicle time"``)."""
        start = await self.first_sample(phase)
        while True:
            if cond():
                return float(self.t_s)  # type: ignore[arg-type]
            if self.t_s - start > timeout_s:  # type: ignore[operator]
                raise FlightError(phase, f"not {what} within {timeout_s:g} s of vehicle time")
            await self._next(phase)

    async def close(self) -> None:
        self._task.cancel()
        with contextlib.suppress(asyncio.CancelledError, Exception):
            await self._task
