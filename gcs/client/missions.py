"""``Missions``: mission, fence and rally upload, download and clear of ``gcs.client.Vehicle``
(``vehicle.mission``), over ``link.mission.MissionClient``; ``mission_type=`` picks the plan (``link.mission``
MISSION, FENCE, RALLY), and ``upload_fence`` / ``download_fence`` / ``upload_rally`` / ``download_rally`` take
and give regions and points (``gcs.client.geofence``), checked before anything is sent. Collaborators: ``send``
for outputs and the event loop."""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Callable, Sequence

from gcs.client.commands import GCS_COMPID, GCS_SYSID, Send
from gcs.client.errors import GcsError, MissionError
from link.codec import Frame
from link.dialect import mav
from link.mission import (
    FENCE,
    MISSION,
    RALLY,
    MissionClearDone,
    MissionClient,
    MissionDownloadDone,
    MissionItem,
    MissionTimeout,
    MissionTimeouts,
    MissionUploadDone,
)
from link.mission.fence import RallyPoint, Region, fence_items, parse_fence, parse_rally, rally_items
from link.service import Output

log = logging.getLogger(__name__)

#: The events that end a mission operation.
_END_EVENTS = (MissionUploadDone, MissionDownloadDone, MissionClearDone, MissionTimeout)
_NAMES = {MISSION: "mission", FENCE: "fence", RALLY: "rally"}


def _reason(ev: object) -> str:
    if isinstance(ev, MissionTimeout):
        return f"{ev.operation} timed out ({ev.reason})" if ev.reason else f"{ev.operation} timed out"
    result = getattr(ev, "result", None)
    if result is not None:
        entry = mav.enums["MAV_MISSION_RESULT"].get(result)
        return str(entry.name) if entry is not None else str(result)
    return repr(ev)


class Missions:
    """One mission operation at a time; ``attach(sysid)`` once the vehicle is found."""

    def __init__(self, send: Send, loop: asyncio.AbstractEventLoop) -> None:
        self._send = send
        self._loop = loop
        self._client: MissionClient | None = None
        self._waiter: asyncio.Future[object] | None = None
        #: Timeouts of mission operations (``link.mission.MissionTimeouts``); assign another to change them
        #: for this vehicle, or pass ``timeouts=`` to one call.
        self.timeouts = MissionTimeouts()

    def attach(self, target_system: int) -> None:
        self._client = MissionClient(sysid=GCS_SYSID, compid=GCS_COMPID, target_system=target_system,
                                     target_component=mav.MAV_COMP_ID_AUTOPILOT1)

    @property
    def client(self) -> MissionClient | None:
        """The sans-IO MissionClient (its ``progress``, ``busy``); None before the vehicle is found."""
        return self._client

    async def upload(self, items: Sequence[MissionItem], *, timeouts: MissionTimeouts | None = None,
                     mission_type: int = MISSION) -> None:
        """Upload ``items`` (seq 0..n-1, all of ``mission_type``). Raises MissionError if refused or unanswered.

        An upload that fails or whose task is cancelled is cancelled on the vehicle too (MISSION_ACK
        OPERATION_CANCELLED; a vehicle that had already stored it restores its previous mission)."""
        ev = await self._operate(lambda m, t, now: m.upload(items, now, mission_type, timeouts=t), timeouts)
        if not isinstance(ev, MissionUploadDone) or ev.result != mav.MAV_MISSION_ACCEPTED:
            raise MissionError(f"{_NAMES.get(mission_type, 'mission')} upload failed: {_reason(ev)}")

    async def download(self, *, timeouts: MissionTimeouts | None = None,
                       mission_type: int = MISSION) -> list[MissionItem]:
        """The vehicle's items of ``mission_type``. Raises MissionError if refused or unanswered."""
        ev = await self._operate(lambda m, t, now: m.download(now, mission_type, timeouts=t), timeouts)
        if not isinstance(ev, MissionDownloadDone) or ev.result != mav.MAV_MISSION_ACCEPTED:
            raise MissionError(f"{_NAMES.get(mission_type, 'mission')} download failed: {_reason(ev)}")
        return list(ev.items)

    async def clear(self, *, timeouts: MissionTimeouts | None = None, mission_type: int = MISSION) -> None:
        """MISSION_CLEAR_ALL of ``mission_type``. Raises MissionError if refused or unanswered."""
        ev = await self._operate(lambda m, t, now: m.clear(now, mission_type, timeouts=t), timeouts)
        if not isinstance(ev, MissionClearDone) or ev.result != mav.MAV_MISSION_ACCEPTED:
            raise MissionError(f"{_NAMES.get(mission_type, 'mission')} clear failed: {_reason(ev)}")

    async def upload_fence(self, regions: Sequence[Region], *, timeouts: MissionTimeouts | None = None) -> None:
        """Upload fence regions (an empty list clears). Raises ``FenceError`` (a ValueError: nothing sent) for a
        bad region, MissionError if the vehicle refuses or does not answer."""
        await self.upload(fence_items(regions), timeouts=timeouts, mission_type=FENCE)

    async def download_fence(self, *, timeouts: MissionTimeouts | None = None) -> list[Region]:
        """The vehicle's fence regions. Raises MissionError, or ``FenceError`` for items that are no fence."""
        return parse_fence(await self.download(timeouts=timeouts, mission_type=FENCE))

    async def upload_rally(self, points: Sequence[RallyPoint], *, timeouts: MissionTimeouts | None = None) -> None:
        """Upload rally points (as ``upload_fence``)."""
        await self.upload(rally_items(points), timeouts=timeouts, mission_type=RALLY)

    async def download_rally(self, *, timeouts: MissionTimeouts | None = None) -> list[RallyPoint]:
        """The vehicle's rally points (as ``download_fence``)."""
        return parse_rally(await self.download(timeouts=timeouts, mission_type=RALLY))

    # ------------------------------------------------------------------ driven by the Vehicle's tasks

    def handle(self, frame: Frame, now_s: float) -> None:
        if self._client is not None:
            self._run(self._client.handle(frame, now_s))

    def poll(self, now_s: float) -> None:
        if self._client is not None:
            self._run(self._client.poll(now_s))

    def close(self, exc: GcsError) -> None:
        if self._waiter is not None and not self._waiter.done():
            self._waiter.set_exception(exc)

    # ------------------------------------------------------------------ internals

    def _run(self, out: Output) -> None:
        self._send(out)
        for ev in out.events:
            if isinstance(ev, _END_EVENTS) and self._waiter is not None and not self._waiter.done():
                self._waiter.set_result(ev)

    async def _operate(self, start: Callable[[MissionClient, MissionTimeouts, float], Output],
                       timeouts: MissionTimeouts | None) -> object:
        """Run one operation until its end event. No fixed bound: the sans-IO client ends it (2.5 s without
        a first answer, ``silence_s`` without progress); the loop below only guards against a timer that
        stopped running. Failure or cancellation of this task cancels the transaction on the wire."""
        mission = self._client
        if mission is None:
            raise MissionError("not connected")
        if mission.busy or self._waiter is not None:
            raise MissionError("a mission operation is already running")
        t = timeouts or self.timeouts
        fut: asyncio.Future[object] = self._loop.create_future()
        self._waiter = fut
        try:
            self._send(start(mission, t, self._loop.time()))
            while not fut.done():
                await asyncio.wait([fut], timeout=t.silence_s)
                now = self._loop.time()
                if not fut.done() and now - mission.last_progress_s > t.first_answer_s + t.silence_s + 1.0:
                    done, total = mission.progress
                    self._send(mission.cancel(now))
                    raise MissionError(f"mission operation: no end after {done} of {total} items"
                                       " (timer stalled?); cancelled on the vehicle")
            return fut.result()
        except asyncio.CancelledError:
            if mission.busy:
                log.info("mission operation cancelled by the caller: cancelling it on the vehicle")
                self._send(mission.cancel(self._loop.time()))
            raise
        finally:
            self._waiter = None
