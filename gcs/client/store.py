"""Parameter and mission operations of ``gcs.client.Vehicle`` (a mixin: ``self`` is the Vehicle)."""

from __future__ import annotations

import asyncio
import logging
import math
from collections.abc import Callable, Sequence

from gcs.client.errors import (
    MissionError,
    ParamError,
)
from link.dialect import mav
from link.mission import (
    MissionClearDone,
    MissionClient,
    MissionDownloadDone,
    MissionItem,
    MissionTimeout,
    MissionTimeouts,
    MissionUploadDone,
)
from link.params import REAL32, ParamClient, ParamListDone, ParamSetDone, ParamTimeout, ParamValue
from link.params import ParamError as _ParamErrorEvent
from link.service import Output

log = logging.getLogger(__name__)

PARAM_BOUND_S = 5.0  # s, bound of one parameter read or set
PARAM_LIST_SILENCE_S = 10.0  # s without a new parameter after which a list is given up (it re-reads meanwhile)


class ParamMissionMixin:
    """get/set params and upload/download/clear missions, waiting on link's sans-IO clients."""

    #: Timeouts of mission operations (``link.mission.MissionTimeouts``); assign another to change them
    #: for this vehicle, or pass ``timeouts=`` to one call.
    mission_timeouts: MissionTimeouts = MissionTimeouts()

    # ------------------------------------------------------------------ parameters

    async def get_param(self, name: str, *, component: int | None = None) -> float:
        """The parameter's value (integers as exact floats). Raises ParamError if unknown or unanswered.

        ``component``: the MAVLink component to ask (default the autopilot, 1; e.g. 25 for the HIL bridge's
        ``SIM_WIND_*``, see ``wind_component``)."""
        params = self._require_params(component)
        try:
            out = params.read(name, self._loop.time())
        except ValueError as exc:
            raise ParamError(str(exc)) from None
        ev = await self._param_wait(name, "read", out, params.target_component)
        if isinstance(ev, ParamValue):
            return ev.value
        raise ParamError(f"parameter {name!r}: {self._param_reason(ev)}")

    async def set_param(self, name: str, value: float, *, component: int | None = None) -> None:
        """Set a parameter in its own type (read first if unknown; INT32 bytewise); ``component`` as get_param.

        Raises:
            ParamError: unknown name, value refused, or no answer.
        """
        params = self._require_params(component)
        if name not in params.types:
            await self.get_param(name, component=component)
        ptype = params.types[name]
        if ptype != REAL32 and not (math.isfinite(value) and float(value).is_integer()):
            raise ParamError(f"parameter {name!r} is an integer, got {value!r}")
        try:
            out = params.set(name, value, ptype, self._loop.time())
        except ValueError as exc:
            raise ParamError(f"parameter {name!r}: {exc}") from None
        ev = await self._param_wait(name, "set", out, params.target_component)
        if isinstance(ev, ParamSetDone) and ev.ok:
            return
        raise ParamError(f"set {name!r} = {value!r}: {self._param_reason(ev)}")

    async def get_all_params(self, *, component: int | None = None) -> dict[str, float]:
        """Every parameter of the vehicle (PARAM_REQUEST_LIST, missing indices re-read), name -> value;
        ``component`` as get_param.

        Raises ParamError if the list does not complete.
        """
        params = self._require_params(component)
        ev = await self._param_wait("", "list", params.request_list(self._loop.time()), params.target_component)
        if isinstance(ev, ParamListDone):
            return dict(ev.values)
        raise ParamError(f"parameter list: {self._param_reason(ev)}")

    def param_type(self, name: str, *, component: int | None = None) -> int | None:
        """MAV_PARAM_TYPE of a parameter we have heard of, else None."""
        if self._params is None:
            return None
        return self._require_params(component).types.get(name)

    # ------------------------------------------------------------------ missions

    async def upload_mission(self, items: Sequence[MissionItem], *, timeouts: MissionTimeouts | None = None) -> None:
        """Upload ``items`` (seq 0..n-1). Raises MissionError if refused or unanswered.

        An upload that fails or whose task is cancelled is cancelled on the vehicle too (MISSION_ACK
        OPERATION_CANCELLED; a vehicle that had already stored it restores its previous mission)."""
        ev = await self._mission_op(lambda m, t, now: m.upload(items, now, timeouts=t), timeouts)
        if not isinstance(ev, MissionUploadDone) or ev.result != mav.MAV_MISSION_ACCEPTED:
            raise MissionError(f"mission upload failed: {self._mission_reason(ev)}")

    async def download_mission(self, *, timeouts: MissionTimeouts | None = None) -> list[MissionItem]:
        """The vehicle's mission items. Raises MissionError if refused or unanswered."""
        ev = await self._mission_op(lambda m, t, now: m.download(now, timeouts=t), timeouts)
        if not isinstance(ev, MissionDownloadDone) or ev.result != mav.MAV_MISSION_ACCEPTED:
            raise MissionError(f"mission download failed: {self._mission_reason(ev)}")
        return list(ev.items)

    async def clear_mission(self, *, timeouts: MissionTimeouts | None = None) -> None:
        """MISSION_CLEAR_ALL. Raises MissionError if refused or unanswered."""
        ev = await self._mission_op(lambda m, t, now: m.clear(now, timeouts=t), timeouts)
        if not isinstance(ev, MissionClearDone) or ev.result != mav.MAV_MISSION_ACCEPTED:
            raise MissionError(f"mission clear failed: {self._mission_reason(ev)}")

    def _require_params(self, component: int | None = None) -> ParamClient:
        if self._params is None:
            raise ParamError("not connected")
        if component is None or component == self._params.target_component:
            return self._params
        if not 1 <= component <= 255:
            raise ParamError(f"component must be 1..255, got {component}")
        client = self._other_params.get(component)
        if client is None:  # another component of the vehicle's system (the HIL bridge: 25)
            client = ParamClient(sysid=self._params.sysid, compid=self._params.compid,
                                 target_system=self._params.target_system, target_component=component)
            self._other_params[component] = client
        return client

    async def _param_wait(self, name: str, op: str, out: Output, component: int) -> object:
        """The ParamClient's answer event. A read or set is bounded by ``PARAM_BOUND_S``; a list by
        ``PARAM_LIST_SILENCE_S`` without a new index (the ParamClient re-reads missing indices meanwhile
        and gives up itself after its retries without progress), so a long list on a lossy link completes."""
        fut: asyncio.Future[object] = self._loop.create_future()
        entry = (name, op, fut, component)
        self._param_waiters.append(entry)
        params = self._require_params(component)
        try:
            self._send(out)
            if op != "list":
                try:
                    return await asyncio.wait_for(asyncio.shield(fut), PARAM_BOUND_S + 1.0)
                except TimeoutError:
                    raise ParamError(f"parameter {name!r}: no answer") from None
            while not fut.done():
                await asyncio.wait([fut], timeout=1.0)
                progress = params.list_progress
                last_s = progress[2] if progress is not None else -math.inf
                if not fut.done() and self._loop.time() - last_s > PARAM_LIST_SILENCE_S:
                    got = f"{progress[0]} of {progress[1]}" if progress is not None else "none"
                    raise ParamError(f"parameter list: no new parameter for {PARAM_LIST_SILENCE_S:g} s"
                                     f" ({got} received)")
            return fut.result()
        finally:
            self._param_waiters.remove(entry)

    @staticmethod
    def _param_reason(ev: object) -> str:
        if isinstance(ev, _ParamErrorEvent):
            entry = mav.enums.get("MAV_PARAM_ERROR", {}).get(ev.error)
            return str(entry.name) if entry is not None else f"error {ev.error}"
        if isinstance(ev, ParamSetDone):
            return ev.reason or "refused"
        if isinstance(ev, ParamTimeout):
            return "no answer"
        return repr(ev)

    async def _mission_op(self, start: Callable[[MissionClient, MissionTimeouts, float], Output],
                          timeouts: MissionTimeouts | None) -> object:
        """Run one operation until its end event. No fixed bound: the sans-IO client ends it (2.5 s without
        a first answer, ``silence_s`` without progress); the loop below only guards against a timer that
        stopped running. Failure or cancellation of this task cancels the transaction on the wire."""
        mission = self._mission
        if mission is None:
            raise MissionError("not connected")
        if mission.busy or self._mission_waiter is not None:
            raise MissionError("a mission operation is already running")
        t = timeouts or self.mission_timeouts
        fut: asyncio.Future[object] = self._loop.create_future()
        self._mission_waiter = fut
        try:
            self._send(start(mission, t, self._loop.time()))
            while not fut.done():
                await asyncio.wait([fut], timeout=t.silence_s)
                now = self._loop.time()
                if not fut.done() and now - mission.last_progress_s > t.first_answer_s + t.silence_s + 1.0:
                    done, total = mission.progress
                    self._send(mission.cancel(now))
                    raise MissionError(f"mission operation: no end after {done} of {total} items (timer stalled?);"
                                       " cancelled on the vehicle")
            return fut.result()
        except asyncio.CancelledError:
            if mission.busy:
                log.info("mission operation cancelled by the caller: cancelling it on the vehicle")
                self._send(mission.cancel(self._loop.time()))
            raise
        finally:
            self._mission_waiter = None

    @staticmethod
    def _mission_reason(ev: object) -> str:
        if isinstance(ev, MissionTimeout):
            return f"{ev.operation} timed out ({ev.reason})" if ev.reason else f"{ev.operation} timed out"
        result = getattr(ev, "result", None)
        if result is not None:
            entry = mav.enums["MAV_MISSION_RESULT"].get(result)
            return str(entry.name) if entry is not None else str(result)
        return repr(ev)


    def _on_param_event(self, ev: object, component: int) -> None:
        name = getattr(ev, "name", "")
        if isinstance(ev, ParamValue) and name == "CTL_LAW":
            self._state.law = int(ev.value)
        for want, op, fut, comp in self._param_waiters:
            if want != name or comp != component or fut.done():
                continue
            if op == "read" and (isinstance(ev, ParamValue) or (isinstance(ev, _ParamErrorEvent) and ev.answers_read)):
                fut.set_result(ev)
            elif op == "set" and isinstance(ev, ParamSetDone):
                fut.set_result(ev)
            elif op == "list" and isinstance(ev, ParamListDone):
                fut.set_result(ev)
            elif isinstance(ev, ParamTimeout) and ev.operation == op:
                fut.set_result(ev)

