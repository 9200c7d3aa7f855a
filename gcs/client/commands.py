"""``Commands``: the COMMAND_LONG / COMMAND_INT transaction of ``gcs.client.Vehicle`` (``vehicle.commands``).

Send one command, wait for its final COMMAND_ACK through ``link.command.CommandClient`` (one per target
component), map the result to an error. Its collaborators are small: a ``send`` for outputs, the event loop
(futures and its clock), an ``on_rtt`` sink for the link's round-trip time and ``record_event``.
"""

from __future__ import annotations

import asyncio
import logging
import math
from collections.abc import Callable
from typing import Any

from gcs.client.errors import CommandDenied, CommandFailed, CommandTimeout, CommandUnsupported, GcsError
from gcs.client.recording import RecordEvent
from link.codec import Frame
from link.command import CommandClient, CommandProgress, CommandResult
from link.command import CommandTimeout as _CmdTimeout
from link.dialect import mav
from link.service import Output

log = logging.getLogger(__name__)

#: our MAVLink identity: a ground station (sysid 255 by convention, compid 190 MAV_COMP_ID_MISSIONPLANNER)
GCS_SYSID = 255
GCS_COMPID = 190
#: s, the overall bound on one command (CommandClient resends 3 times after 0.5 s each).
COMMAND_BOUND_S = 3.0

#: ``send(output)``: encode and transmit an output's messages (the Vehicle's transport and recorder).
Send = Callable[[Output], None]

_RESULT_ERRORS: dict[int, type[CommandDenied | CommandFailed | CommandUnsupported]] = {
    mav.MAV_RESULT_DENIED: CommandDenied,
    mav.MAV_RESULT_TEMPORARILY_REJECTED: CommandDenied,
    mav.MAV_RESULT_UNSUPPORTED: CommandUnsupported,
    mav.MAV_RESULT_FAILED: CommandFailed,
}


def _result_name(result: int) -> str:
    entry = mav.enums["MAV_RESULT"].get(result)
    return str(entry.name) if entry is not None else str(result)


class Commands:
    """Commands to the components of one system; ``attach(sysid)`` once the vehicle is found."""

    def __init__(self, send: Send, loop: asyncio.AbstractEventLoop, *, record_event: RecordEvent,
                 on_rtt: Callable[[float], None]) -> None:
        self._send = send
        self._loop = loop
        self._record_event = record_event
        self._on_rtt = on_rtt
        self.target_system = 0
        self._clients: dict[int, CommandClient] = {}  # per target component
        self._waiters: dict[tuple[int, int], asyncio.Future[CommandResult]] = {}
        self._sent_s: dict[tuple[int, int], float | None] = {}  # None: resent, its ACK is no round trip
        self._on_event: dict[type, Callable[[Any, float], None]] = {
            CommandResult: self._on_result, _CmdTimeout: self._on_timeout, CommandProgress: self._on_progress}

    def attach(self, target_system: int) -> None:
        self.target_system = target_system

    async def command(self, command: int, *params: float, use_int: bool = False, frame: int = 0,
                      component: int | None = None) -> CommandResult:
        """Send any command and wait for its final ACK.

        Params are padded with NaN to 7 (for ``use_int``, the x/y integers params[4]/[5] with 0).
        ``component`` is the target component (default the autopilot, 1).

        Raises:
            CommandDenied, CommandFailed, CommandUnsupported: the ACK's result.
            CommandTimeout: no ACK after every retry (about ``COMMAND_BOUND_S``).
        """
        compid = mav.MAV_COMP_ID_AUTOPILOT1 if component is None else component
        client = self._client(compid)
        key = (compid, command)
        if key in self._waiters:
            raise CommandFailed(f"command {command} already in progress", command=command)
        p: list[float] = list(params)
        if use_int:
            p += [0] * (6 - len(p))  # x, y: integers on the wire
        p += [math.nan] * (7 - len(p))
        fut: asyncio.Future[CommandResult] = self._loop.create_future()
        self._waiters[key] = fut
        self._sent_s[key] = self._loop.time()
        try:
            self._emit(client.send(command, p, self._loop.time(), use_int=use_int, frame=frame))
            try:
                result = await asyncio.wait_for(asyncio.shield(fut), COMMAND_BOUND_S + 1.0)
            except TimeoutError:
                self._record_event("command", {"command": command, "params": p, "component": compid,
                                               "result": "TIMEOUT"})
                raise CommandTimeout(f"no COMMAND_ACK for command {command}", command=command) from None
        finally:
            self._waiters.pop(key, None)
            self._sent_s.pop(key, None)
        self._record_event("command", {"command": command, "params": p, "component": compid,
                                       "result": _result_name(result.result)})
        if result.result == mav.MAV_RESULT_ACCEPTED:
            return result
        err = _RESULT_ERRORS.get(result.result, CommandFailed)
        raise err(f"command {command} {_result_name(result.result)}", command=command, result=result.result)

    # ------------------------------------------------------------------ driven by the Vehicle's tasks

    def handle(self, frame: Frame, now_s: float) -> None:
        for client in list(self._clients.values()):
            self._run(client.handle(frame, now_s), now_s)

    def poll(self, now_s: float) -> None:
        for client in list(self._clients.values()):
            self._run(client.poll(now_s), now_s)

    def close(self, exc: GcsError) -> None:
        """Fail every pending command with ``exc``."""
        for fut in self._waiters.values():
            if not fut.done():
                fut.set_exception(exc)

    # ------------------------------------------------------------------ internals

    def _client(self, compid: int) -> CommandClient:
        client = self._clients.get(compid)
        if client is None:
            client = CommandClient(sysid=GCS_SYSID, compid=GCS_COMPID, target_system=self.target_system,
                                   target_component=compid)
            self._clients[compid] = client
        return client

    def _run(self, out: Output, now_s: float) -> None:
        self._emit(out)
        for ev in out.events:
            handler = self._on_event.get(type(ev))
            if handler is not None:
                handler(ev, now_s)

    def _emit(self, out: Output) -> None:
        for msg in out.messages:
            key = (int(msg.target_component), int(msg.command))
            if key in self._sent_s and int(getattr(msg, "confirmation", 0)) > 0:
                self._sent_s[key] = None  # a resend: its ACK's latency is not a round trip
        self._send(out)

    def _waiter(self, command: int) -> tuple[tuple[int, int], asyncio.Future[CommandResult]] | None:
        for key, fut in self._waiters.items():
            if key[1] == command and not fut.done():
                return key, fut
        return None

    def _on_result(self, ev: CommandResult, now_s: float) -> None:
        found = self._waiter(ev.command)
        if found is not None:
            key, fut = found
            sent = self._sent_s.get(key)
            if sent is not None:
                self._on_rtt(now_s - sent)
            fut.set_result(ev)

    def _on_timeout(self, ev: _CmdTimeout, now_s: float) -> None:
        found = self._waiter(ev.command)
        if found is not None:
            err = CommandTimeout(f"no COMMAND_ACK for command {ev.command}", command=ev.command)
            found[1].set_exception(err)

    @staticmethod
    def _on_progress(ev: CommandProgress, now_s: float) -> None:
        log.debug("command %d in progress: %d%%", ev.command, ev.progress)
