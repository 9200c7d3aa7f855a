"""Following the vehicle's LOCAL_POSITION_NED during an experiment: vehicle time, position, and the settle
rule of :mod:`gcs.experiment.settle` fed with every sample (see :mod:`gcs.experiment.runner` for the phases)."""

from __future__ import annotations

import asyncio
import contextlib
import math
from collections.abc import Callable
from typing import Any

from gcs.client.state import local_enu
from gcs.experiment.settle import SettleRule

STALL_S = 5.0  # wall s without a position sample


class FlightError(Exception):
    """A phase that did not complete: ``phase`` and the reason (the message)."""

    def __init__(self, phase: str, reason: str) -> None:
        super().__init__(f"{phase}: {reason}")
        self.phase = phase
        self.reason = reason


class VehicleRefused(Exception):
    """The vehicle process we started exited at once with status 2: it refused its arguments (an unknown preset
    name, a preset file it cannot use). The message is the vehicle's own one-line error."""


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
        self.samples = 0
        self.rule = SettleRule()
        self._event = asyncio.Event()
        self._task = asyncio.create_task(self._follow(), name="experiment-telemetry")

    @property
    def distance_m(self) -> float:
        """3-D distance to the objective (nan without either)."""
        if self.objective is None or self.pos_enu is None:
            return math.nan
        return math.dist(self.pos_enu, self.objective)

    @property
    def objective(self) -> tuple[float, float, float] | None:
        return self.rule.objective

    @property
    def mean_distance_m(self) -> float:
        """3-D distance of the time-weighted 1-s mean position to the objective (nan without either)."""
        return self.rule.mean_distance_m

    @property
    def speed_m_s(self) -> float:
        """|velocity averaged over the 1-s window|, m/s (nan before a sample)."""
        return self.rule.mean_speed_m_s

    @property
    def inside_since(self) -> float | None:
        """Vehicle s since when the settle rule's hold runs (None outside)."""
        return self.rule.inside_since

    @property
    def settled(self) -> bool:
        return self.rule.settled

    def track(self, objective: tuple[float, float, float]) -> None:
        """Start the settle rule against ``objective`` (ENU m) from the next sample."""
        self.rule.track(objective)

    async def _follow(self) -> None:
        async for m in self._v.messages("LOCAL_POSITION_NED"):
            t = float(m.time_boot_ms) / 1000.0
            pos, vel = local_enu(m)
            self.rule.add(t, pos, vel)  # ENU, as the objective
            self.t_s = t
            self.pos_enu = pos
            self.samples += 1
            self._event.set()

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
