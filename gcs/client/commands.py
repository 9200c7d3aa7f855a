"""Commands of ``gcs.client.Vehicle`` (a mixin: ``self`` is the Vehicle): send one, wait for its final
COMMAND_ACK through ``link.command.CommandClient`` (one per target component), map the result to an error."""

from __future__ import annotations

import asyncio
import math

from gcs.client.errors import CommandDenied, CommandFailed, CommandTimeout, CommandUnsupported
from link.command import CommandClient, CommandResult
from link.command import CommandTimeout as _CmdTimeout
from link.dialect import mav

#: our MAVLink identity: a ground station (sysid 255 by convention, compid 190 MAV_COMP_ID_MISSIONPLANNER)
GCS_SYSID = 255
GCS_COMPID = 190
#: s, the overall bound on one command (CommandClient resends 3 times after 0.5 s each).
COMMAND_BOUND_S = 3.0

_RESULT_ERRORS: dict[int, type[CommandDenied | CommandFailed | CommandUnsupported]] = {
    mav.MAV_RESULT_DENIED: CommandDenied,
    mav.MAV_RESULT_TEMPORARILY_REJECTED: CommandDenied,
    mav.MAV_RESULT_UNSUPPORTED: CommandUnsupported,
    mav.MAV_RESULT_FAILED: CommandFailed,
}


def _result_name(result: int) -> str:
    entry = mav.enums["MAV_RESULT"].get(result)
    return str(entry.name) if entry is not None else str(result)


class CommandMixin:
    """``command()`` and the COMMAND_ACK bookkeeping (state lives on the Vehicle: ``_commands``,
    ``_cmd_waiters``, ``_cmd_sent_s``, ``_health``)."""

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
        client = self._command_client(compid)
        key = (compid, command)
        if key in self._cmd_waiters:
            raise CommandFailed(f"command {command} already in progress", command=command)
        p: list[float] = list(params)
        if use_int:
            p += [0] * (6 - len(p))  # x, y: integers on the wire
        p += [math.nan] * (7 - len(p))
        fut: asyncio.Future[CommandResult] = self._loop.create_future()
        self._cmd_waiters[key] = fut
        self._cmd_sent_s[key] = self._loop.time()
        try:
            self._send(client.send(command, p, self._loop.time(), use_int=use_int, frame=frame))
            try:
                result = await asyncio.wait_for(asyncio.shield(fut), COMMAND_BOUND_S + 1.0)
            except TimeoutError:
                self.record_event("command", {"command": command, "params": p, "component": compid,
                                              "result": "TIMEOUT"})
                raise CommandTimeout(f"no COMMAND_ACK for command {command}", command=command) from None
        finally:
            self._cmd_waiters.pop(key, None)
            self._cmd_sent_s.pop(key, None)
        self.record_event("command", {"command": command, "params": p, "component": compid,
                                      "result": _result_name(result.result)})
        if result.result == mav.MAV_RESULT_ACCEPTED:
            return result
        err = _RESULT_ERRORS.get(result.result, CommandFailed)
        raise err(f"command {command} {_result_name(result.result)}", command=command, result=result.result)

    def _command_client(self, compid: int) -> CommandClient:
        client = self._commands.get(compid)
        if client is None:
            client = CommandClient(sysid=GCS_SYSID, compid=GCS_COMPID, target_system=self.sysid,
                                   target_component=compid)
            self._commands[compid] = client
        return client

    def _on_command_event(self, ev: CommandResult | _CmdTimeout, now_s: float) -> None:
        for key, fut in self._cmd_waiters.items():
            if key[1] != ev.command or fut.done():
                continue
            if isinstance(ev, CommandResult):
                sent = self._cmd_sent_s.get(key)
                if sent is not None:
                    self._health.rtt_s = now_s - sent
                fut.set_result(ev)
            else:
                fut.set_exception(CommandTimeout(f"no COMMAND_ACK for command {ev.command}",
                                                 command=ev.command))
            return
