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
    MissionUploadDone,
)
from link.params import REAL32, ParamClient, ParamListDone, ParamSetDone, ParamTimeout, ParamValue
from link.params import ParamError as _ParamErrorEvent
from link.service import Output

log = logging.getLogger(__name__)

PARAM_BOUND_S = 5.0  # s, overall bound of one parameter operation
MISSION_BOUND_S = 10.0  # s, overall bound of one mission operation


class ParamMissionMixin:
    """get/set params and upload/download/clear missions, waiting on link's sans-IO clients."""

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

    async def upload_mission(self, items: Sequence[MissionItem]) -> None:
        """Upload ``items`` (seq 0..n-1). Raises MissionError if refused or unanswered."""
        ev = await self._mission_op(lambda m, now: m.upload(items, now))
        if not isinstance(ev, MissionUploadDone) or ev.result != mav.MAV_MISSION_ACCEPTED:
            raise MissionError(f"mission upload failed: {self._mission_reason(ev)}")

    async def download_mission(self) -> list[MissionItem]:
        """The vehicle's mission items. Raises MissionError if refused or unanswered."""
        ev = await self._mission_op(lambda m, now: m.download(now))
        if not isinstance(ev, MissionDownloadDone) or ev.result != mav.MAV_MISSION_ACCEPTED:
            raise MissionError(f"mission download failed: {self._mission_reason(ev)}")
        return list(ev.items)

    async def clear_mission(self) -> None:
        """MISSION_CLEAR_ALL. Raises MissionError if refused or unanswered."""
        ev = await self._mission_op(lambda m, now: m.clear(now))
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
        fut: asyncio.Future[object] = self._loop.create_future()
        entry = (name, op, fut, component)
        self._param_waiters.append(entry)
        try:
            self._send(out)
            try:
                return await asyncio.wait_for(asyncio.shield(fut), PARAM_BOUND_S + 1.0)
            except TimeoutError:
                raise ParamError(f"parameter {name!r}: no answer") from None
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

    async def _mission_op(self, start: Callable[[MissionClient, float], Output]) -> object:
        mission = self._mission
        if mission is None or mission.busy or self._mission_waiter is not None:
            raise MissionError("a mission operation is already running" if mission else "not connected")
        fut: asyncio.Future[object] = self._loop.create_future()
        self._mission_waiter = fut
        try:
            self._send(start(mission, self._loop.time()))
            try:
                return await asyncio.wait_for(asyncio.shield(fut), MISSION_BOUND_S)
            except TimeoutError:
                raise MissionError("mission operation: no answer") from None
        finally:
            self._mission_waiter = None

    @staticmethod
    def _mission_reason(ev: object) -> str:
        if isinstance(ev, MissionTimeout):
            return f"{ev.operation} timed out"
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
            if op == "read" and isinstance(ev, (ParamValue, _ParamErrorEvent)):
                fut.set_result(ev)
            elif op == "set" and isinstance(ev, ParamSetDone):
                fut.set_result(ev)
            elif op == "list" and isinstance(ev, ParamListDone):
                fut.set_result(ev)
            elif isinstance(ev, ParamTimeout) and ev.operation == op:
                fut.set_result(ev)

