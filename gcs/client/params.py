"""``Params``: parameters of ``gcs.client.Vehicle`` (``vehicle.param``), over ``link.params.ParamClient``.

One ParamClient for the autopilot, and one per other component asked (the HIL bridge's ``SIM_WIND_*``: 25).
Collaborators: ``send`` for outputs, the event loop, and the ``State`` (a CTL_LAW echo updates its law).
"""

from __future__ import annotations

import asyncio
import math
from collections.abc import Callable
from typing import Any

from gcs.client.commands import GCS_COMPID, GCS_SYSID, Send
from gcs.client.errors import GcsError, ParamError, ParamNotFound
from gcs.client.state import State
from link.codec import Frame
from link.dialect import mav
from link.params import REAL32, ParamClient, ParamListDone, ParamSetDone, ParamTimeout, ParamValue
from link.params import ParamError as _ParamErrorEvent
from link.profile import LAW_PARAM
from link.service import Output

PARAM_BOUND_S = 5.0  # s, bound of one parameter read or set
#: s without a new parameter after which a list is given up (it re-reads meanwhile)
PARAM_LIST_SILENCE_S = 10.0

#: event type -> the operation ("read", "set", "list") it ends, or None (not an answer).
_ANSWERS: dict[type, Callable[[Any], str | None]] = {
    ParamValue: lambda ev: "read",
    _ParamErrorEvent: lambda ev: "read" if ev.answers_read else None,
    ParamSetDone: lambda ev: "set",
    ParamListDone: lambda ev: "list",
    ParamTimeout: lambda ev: str(ev.operation),
}


def _reason(ev: object) -> str:
    if isinstance(ev, _ParamErrorEvent):
        entry = mav.enums.get("MAV_PARAM_ERROR", {}).get(ev.error)
        return str(entry.name) if entry is not None else f"error {ev.error}"
    if isinstance(ev, ParamSetDone):
        return ev.reason or "refused"
    if isinstance(ev, ParamTimeout):
        return "no answer"
    return repr(ev)


class Params:
    """get/set/list parameters, waiting on link's sans-IO ParamClients; ``attach(sysid)`` once found."""

    def __init__(self, send: Send, loop: asyncio.AbstractEventLoop, state: State) -> None:
        self._send = send
        self._loop = loop
        self._state = state
        self._main: ParamClient | None = None
        self._others: dict[int, ParamClient] = {}  # other components' parameters (compid -> client)
        self._waiters: list[tuple[str, str, asyncio.Future[object], int]] = []

    def attach(self, target_system: int) -> None:
        self._main = ParamClient(sysid=GCS_SYSID, compid=GCS_COMPID, target_system=target_system,
                                 target_component=mav.MAV_COMP_ID_AUTOPILOT1)

    @property
    def client(self) -> ParamClient | None:
        """The autopilot's ParamClient (its ``values``, ``types``); None before the vehicle is found."""
        return self._main

    async def get(self, name: str, *, component: int | None = None) -> float:
        """The parameter's value (integers as exact floats). Raises ParamError if unknown or unanswered.

        ``component``: the MAVLink component to ask (default the autopilot, 1; e.g. 25 for the HIL bridge's
        ``SIM_WIND_*``, see ``Vehicle.wind_component``)."""
        params = self._require(component)
        try:
            out = params.read(name, self._loop.time())
        except ValueError as exc:
            raise ParamError(str(exc)) from None
        ev = await self._wait(name, "read", out, params)
        if isinstance(ev, ParamValue):
            return ev.value
        if isinstance(ev, _ParamErrorEvent) and ev.error == mav.MAV_PARAM_ERROR_DOES_NOT_EXIST:
            raise ParamNotFound(f"parameter {name!r}: {_reason(ev)}")
        raise ParamError(f"parameter {name!r}: {_reason(ev)}")

    async def set(self, name: str, value: float, *, component: int | None = None) -> None:
        """Set a parameter in its own type (read first if unknown; INT32 bytewise); ``component`` as get.

        Raises:
            ParamError: unknown name, value refused, or no answer.
        """
        params = self._require(component)
        if name not in params.types:
            await self.get(name, component=component)
        ptype = params.types[name]
        if ptype != REAL32 and not (math.isfinite(value) and float(value).is_integer()):
            raise ParamError(f"parameter {name!r} is an integer, got {value!r}")
        try:
            out = params.set(name, value, ptype, self._loop.time())
        except ValueError as exc:
            raise ParamError(f"parameter {name!r}: {exc}") from None
        ev = await self._wait(name, "set", out, params)
        if isinstance(ev, ParamSetDone) and ev.ok:
            return
        raise ParamError(f"set {name!r} = {value!r}: {_reason(ev)}")

    async def get_all(self, *, component: int | None = None) -> dict[str, float]:
        """Every parameter (PARAM_REQUEST_LIST, missing indices re-read), name -> value; ``component`` as get.

        Raises ParamError if the list does not complete.
        """
        params = self._require(component)
        ev = await self._wait("", "list", params.request_list(self._loop.time()), params)
        if isinstance(ev, ParamListDone):
            return dict(ev.values)
        raise ParamError(f"parameter list: {_reason(ev)}")

    def list_progress(self, *, component: int | None = None) -> tuple[int, int | None] | None:
        """(parameters received, the vehicle's param_count or None before the first) of the list being
        downloaded from ``component`` (as get), or None when none is. Safe to read from another thread (a
        display's): it only reads sizes."""
        if self._main is None:
            return None
        progress = self._require(component).list_progress
        return None if progress is None else (progress[0], progress[1])

    def type_of(self, name: str, *, component: int | None = None) -> int | None:
        """MAV_PARAM_TYPE of a parameter we have heard of, else None."""
        if self._main is None:
            return None
        return self._require(component).types.get(name)

    # ------------------------------------------------------------------ driven by the Vehicle's tasks

    def handle(self, frame: Frame, now_s: float) -> None:
        for client in self._clients():
            self._run(client, client.handle(frame, now_s))

    def poll(self, now_s: float) -> None:
        for client in self._clients():
            self._run(client, client.poll(now_s))

    def close(self, exc: GcsError) -> None:
        for _, _, fut, _ in self._waiters:
            if not fut.done():
                fut.set_exception(exc)

    # ------------------------------------------------------------------ internals

    def _clients(self) -> list[ParamClient]:
        return ([self._main] if self._main is not None else []) + list(self._others.values())

    def _require(self, component: int | None = None) -> ParamClient:
        main = self._main
        if main is None:
            raise ParamError("not connected")
        if component is None or component == main.target_component:
            return main
        if not 1 <= component <= 255:
            raise ParamError(f"component must be 1..255, got {component}")
        client = self._others.get(component)
        if client is None:  # another component of the vehicle's system (the HIL bridge: 25)
            client = ParamClient(sysid=main.sysid, compid=main.compid, target_system=main.target_system,
                                 target_component=component)
            self._others[component] = client
        return client

    async def _wait(self, name: str, op: str, out: Output, params: ParamClient) -> object:
        """The ParamClient's answer event. A read or set is bounded by ``PARAM_BOUND_S``; a list by
        ``PARAM_LIST_SILENCE_S`` without a new index (the ParamClient re-reads missing indices meanwhile
        and gives up itself after its retries without progress), so a long list on a lossy link completes."""
        fut: asyncio.Future[object] = self._loop.create_future()
        entry = (name, op, fut, params.target_component)
        self._waiters.append(entry)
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
            self._waiters.remove(entry)

    def _run(self, client: ParamClient, out: Output) -> None:
        self._send(out)
        for ev in out.events:
            self._on_event(ev, client.target_component)

    def _on_event(self, ev: object, component: int) -> None:
        name = getattr(ev, "name", "")
        if isinstance(ev, ParamValue) and name == LAW_PARAM:
            self._state.law = int(ev.value)
        answer = _ANSWERS.get(type(ev))
        op = answer(ev) if answer is not None else None
        if op is None:
            return
        for want, wop, fut, comp in self._waiters:
            if want == name and comp == component and wop == op and not fut.done():
                fut.set_result(ev)
