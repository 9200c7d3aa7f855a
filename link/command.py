"""MAVLink command microservice (COMMAND_LONG / COMMAND_INT -> COMMAND_ACK), both ends, sans-IO.

``CommandServer`` (the vehicle side) turns each new command addressed to us into a ``CommandRequest``
event; the application executes it and answers with ``ack``. Every command gets exactly one
COMMAND_ACK (docs/clients.md §3C-11): a client's retry — a COMMAND_LONG with confirmation > 0 (or
a COMMAND_INT, which has no confirmation field) with the same source, command and params within
``dedupe_window_s`` of the first copy — never reaches the application again; it gets the ACK already
sent, or nothing while the application has not answered yet. A COMMAND_LONG with confirmation 0 is a
first transmission and always a new command. Params are floats that may be NaN
(§3C.12); this module never converts them to ``int``.

``CommandClient`` (the GCS side) sends a command, resends it with ``confirmation + 1`` after
``timeout_s`` without an ACK, up to ``retries`` times, and reports ``CommandResult``,
``CommandProgress`` or ``CommandTimeout``.

States of one command on the server (key: requester sysid, compid and command id)::

    (none) --COMMAND--> PENDING --ack(IN_PROGRESS)--> IN_PROGRESS --ack(final)--> ANSWERED
                           '----------------ack(final)-------------------------------^
    retry in PENDING: nothing;  retry in IN_PROGRESS / ANSWERED: the last ACK again.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from numbers import Integral
from typing import cast

from link.codec import Frame
from link.dialect import MAVLinkMessage, mav
from link.errors import LocalProtocolError
from link.service import Output, addressed_to_us

log = logging.getLogger(__name__)

Params7 = tuple[float, float, float, float, float, float, float]

_INT32_MIN, _INT32_MAX = -(2**31), 2**31 - 1


# --- events -------------------------------------------------------------------------------------


@dataclass(frozen=True)
class CommandRequest:
    """Server event: a new command for the application to execute.

    ``params`` are COMMAND_LONG param1..7 as floats (unused ones may be NaN). For COMMAND_INT they are
    ``(param1, param2, param3, param4, float(x), float(y), z)`` and ``x``/``y`` (degrees·1e7 for
    global frames) and ``frame`` also carry the raw fields.
    """

    command: int
    params: Params7
    src_system: int
    src_component: int
    confirmation: int
    is_int: bool = False
    frame: int = 0
    x: int = 0
    y: int = 0


@dataclass(frozen=True)
class CommandResult:
    """Client event: the final COMMAND_ACK for ``command`` (any result but IN_PROGRESS)."""

    command: int
    result: int
    progress: int
    result_param2: int


@dataclass(frozen=True)
class CommandProgress:
    """Client event: an IN_PROGRESS COMMAND_ACK; ``progress`` is 0..100 or 255 (unknown)."""

    command: int
    progress: int


@dataclass(frozen=True)
class CommandTimeout:
    """Client event: no (further) ACK for ``command`` after all retries."""

    command: int


# --- server -------------------------------------------------------------------------------------


def _same_floats(a: Sequence[float], b: Sequence[float]) -> bool:
    """Element-wise equality where NaN equals NaN (MAVSDK's unused params are NaN)."""
    if len(a) != len(b):
        return False
    return all(x == y or (math.isnan(x) and math.isnan(y)) for x, y in zip(a, b, strict=True))


def _same_command(a: CommandRequest, b: CommandRequest) -> bool:
    """True if ``b`` is a copy (a retry) of ``a``: everything but ``confirmation`` matches."""
    return (
        (a.command, a.src_system, a.src_component, a.is_int, a.frame, a.x, a.y)
        == (b.command, b.src_system, b.src_component, b.is_int, b.frame, b.x, b.y)
        and _same_floats(a.params, b.params)
    )


@dataclass
class _Entry:
    """The server's memory of one command: its request, when it first came, the last ACK sent."""

    request: CommandRequest
    first_s: float
    ack: MAVLinkMessage | None = None  # None: PENDING (the application has not answered)
    final: bool = False  # True: ANSWERED; False with an ack: IN_PROGRESS
    # Earlier copies still open when this one replaced them (came after the dedupe window): their
    # answers are still sent, but are not the ACK retries of this copy get.
    superseded: list[CommandRequest] = field(default_factory=list)


def _request_from_long(frame: Frame) -> CommandRequest:
    m = frame.msg
    params: Params7 = (float(m.param1), float(m.param2), float(m.param3), float(m.param4),
                       float(m.param5), float(m.param6), float(m.param7))
    return CommandRequest(command=int(m.command), params=params, src_system=frame.src_system,
                          src_component=frame.src_component, confirmation=int(m.confirmation))


def _request_from_int(frame: Frame) -> CommandRequest:
    m = frame.msg
    x, y = int(m.x), int(m.y)  # wire int32 fields, not params
    params: Params7 = (float(m.param1), float(m.param2), float(m.param3), float(m.param4),
                       float(x), float(y), float(m.z))
    return CommandRequest(command=int(m.command), params=params, src_system=frame.src_system,
                          src_component=frame.src_component, confirmation=0, is_int=True,
                          frame=int(m.frame), x=x, y=y)


_PARSERS: dict[str, Callable[[Frame], CommandRequest]] = {
    "COMMAND_LONG": _request_from_long,
    "COMMAND_INT": _request_from_int,
}


class CommandServer:
    """Receives commands addressed to (sysid, compid) and sends exactly one COMMAND_ACK for each.

    Args:
        sysid: our system id.
        compid: our component id.
        dedupe_window_s: s; a copy of a command arriving this long after the first copy or less is a
            retry, a later one is a new command.
    """

    def __init__(self, *, sysid: int, compid: int, dedupe_window_s: float = 3.0) -> None:
        self.sysid = sysid
        self.compid = compid
        self.dedupe_window_s = dedupe_window_s
        self._entries: dict[tuple[int, int, int], _Entry] = {}

    def handle(self, frame: Frame, now_s: float) -> Output:
        """Feed one decoded frame; COMMAND_LONG/COMMAND_INT addressed to us are acted on.

        Returns:
            A new command: ``events=[CommandRequest]``. A retry of an answered (or IN_PROGRESS)
            command: ``messages=[the last COMMAND_ACK]``. A retry of a pending command, anything else:
            an empty Output.
        """
        parse = _PARSERS.get(frame.name)
        if parse is None:
            return Output()
        m = frame.msg
        if not addressed_to_us(int(m.target_system), int(m.target_component), self.sysid, self.compid):
            return Output()
        self._prune(now_s)
        req = parse(frame)
        key = (req.src_system, req.src_component, req.command)
        entry = self._entries.get(key)
        # COMMAND_LONG says which copy it is: confirmation 0 is a first transmission (a new command,
        # even if identical to a recent one), 1..255 a retransmission. COMMAND_INT has no such field.
        may_be_retry = req.is_int or req.confirmation > 0
        if (may_be_retry and entry is not None and now_s - entry.first_s <= self.dedupe_window_s
                and _same_command(entry.request, req)):
            if entry.ack is None:
                log.debug("retry of pending command %d from %d/%d: ignored", req.command, *key[:2])
                return Output()
            log.debug("retry of command %d from %d/%d: ACK re-sent", req.command, *key[:2])
            return Output(messages=[entry.ack])
        older = [] if entry is None else entry.superseded + ([] if entry.final else [entry.request])
        # A client retries a command only while it waits for its ACK, so once the same requester has sent
        # another new command, an identical copy of an answered one is a new command (a second goto to the
        # same point after arming again), not a retry: forget that requester's answered commands.
        for k in [k for k, e in self._entries.items() if k[:2] == key[:2] and k != key and e.final]:
            del self._entries[k]
        self._entries[key] = _Entry(request=req, first_s=now_s, superseded=older)
        return Output(events=[req])

    def ack(self, req: CommandRequest, result: int, now_s: float, *, progress: int = 0,
            result_param2: int = 0) -> Output:
        """Answer ``req`` with COMMAND_ACK addressed to the requester.

        ``result`` MAV_RESULT_IN_PROGRESS keeps the command open; a later final ack closes it. The
        ACK is remembered so that retries get it again.

        Raises:
            LocalProtocolError: ``req`` already has its final ACK.
        """
        msg = mav.MAVLink_command_ack_message(
            command=req.command, result=result, progress=progress, result_param2=result_param2,
            target_system=req.src_system, target_component=req.src_component)
        entry = self._entries.get((req.src_system, req.src_component, req.command))
        if entry is None:
            return Output(messages=[msg])
        old = next((i for i, r in enumerate(entry.superseded) if r is req), None)
        if old is not None:  # the answer to an earlier copy: send it, remember nothing
            if result != mav.MAV_RESULT_IN_PROGRESS:
                del entry.superseded[old]
            return Output(messages=[msg])
        if entry.request is req or _same_command(entry.request, req):
            if entry.final:
                raise LocalProtocolError(f"command {req.command} from {req.src_system}/{req.src_component}"
                                         " already has its final COMMAND_ACK")
            entry.ack = msg
            entry.final = result != mav.MAV_RESULT_IN_PROGRESS
        return Output(messages=[msg])

    def _prune(self, now_s: float) -> None:
        """Forget answered commands whose dedupe window has passed (open ones stay until answered)."""
        old = [k for k, e in self._entries.items() if e.final and now_s - e.first_s > self.dedupe_window_s]
        for k in old:
            del self._entries[k]


# --- client -------------------------------------------------------------------------------------


@dataclass
class _Outstanding:
    """One command the client is waiting on."""

    command: int
    params: Params7
    use_int: bool
    frame: int
    x: int
    y: int
    confirmation: int
    deadline_s: float
    resends: int = 0
    in_progress: bool = False


def _wire_int32(value: float, name: str) -> int:
    """COMMAND_INT x/y: must be an integral number in int32 range (never NaN)."""
    if isinstance(value, Integral) and not isinstance(value, bool):
        out = int(value)
    elif isinstance(value, float) and math.isfinite(value) and value.is_integer():
        out = int(value)
    else:
        raise LocalProtocolError(f"COMMAND_INT {name} must be an integer, got {value!r}")
    if not _INT32_MIN <= out <= _INT32_MAX:
        raise LocalProtocolError(f"COMMAND_INT {name} out of int32 range: {out}")
    return out


class CommandClient:
    """Sends commands to one target and follows them to their ACK, resending on timeout.

    Args:
        sysid: our system id.
        compid: our component id.
        target_system: the vehicle's system id.
        target_component: the vehicle's component id (0: accept ACKs from any of its components).
        timeout_s: s to wait for an ACK (and between IN_PROGRESS ACKs) before resending / giving up.
        retries: resends after the first send before CommandTimeout.
    """

    def __init__(self, *, sysid: int, compid: int, target_system: int, target_component: int,
                 timeout_s: float = 0.5, retries: int = 3) -> None:
        self.sysid = sysid
        self.compid = compid
        self.target_system = target_system
        self.target_component = target_component
        self.timeout_s = timeout_s
        self.retries = retries
        self._out: dict[int, _Outstanding] = {}

    @property
    def pending(self) -> tuple[int, ...]:
        """Command ids still waiting for their final ACK, in the order they were sent."""
        return tuple(self._out)

    def send(self, command: int, params: Sequence[float], now_s: float, *, use_int: bool = False,
             frame: int = 0) -> Output:
        """Send ``command`` (confirmation 0) with 7 ``params``.

        For ``use_int`` the command goes as COMMAND_INT in ``frame``; params[4]/params[5] are its x/y
        integers (degrees·1e7 for global frames), params[6] is z.

        Raises:
            LocalProtocolError: not 7 params, non-integer x/y, or ``command`` already outstanding.
        """
        if len(params) != 7:
            raise LocalProtocolError(f"a command takes 7 params, got {len(params)}")
        if command in self._out:
            raise LocalProtocolError(f"command {command} is already outstanding")
        p = cast(Params7, tuple(float(v) for v in params))
        x = y = 0
        if use_int:
            x, y = _wire_int32(params[4], "x"), _wire_int32(params[5], "y")
        o = _Outstanding(command=command, params=p, use_int=use_int, frame=frame, x=x, y=y,
                         confirmation=0, deadline_s=now_s + self.timeout_s)
        self._out[command] = o
        return Output(messages=[self._message(o)])

    def handle(self, frame: Frame, now_s: float) -> Output:
        """Feed one decoded frame; COMMAND_ACKs from the target for an outstanding command count."""
        if frame.name != "COMMAND_ACK" or frame.src_system != self.target_system:
            return Output()
        if self.target_component not in (0, frame.src_component):
            return Output()
        m = frame.msg
        if not addressed_to_us(int(m.target_system), int(m.target_component), self.sysid, self.compid):
            return Output()
        o = self._out.get(int(m.command))
        if o is None:
            return Output()
        if int(m.result) == mav.MAV_RESULT_IN_PROGRESS:
            o.in_progress = True
            o.deadline_s = now_s + self.timeout_s
            return Output(events=[CommandProgress(command=o.command, progress=int(m.progress))])
        del self._out[o.command]
        return Output(events=[CommandResult(command=o.command, result=int(m.result),
                                            progress=int(m.progress), result_param2=int(m.result_param2))])

    def poll(self, now_s: float) -> Output:
        """Resend commands whose ACK is overdue (confirmation + 1) or report CommandTimeout.

        A command that reported IN_PROGRESS is not resent: its timeout expiring means CommandTimeout.
        """
        out = Output()
        for o in list(self._out.values()):
            if now_s < o.deadline_s:
                continue
            if o.in_progress or o.resends >= self.retries:
                del self._out[o.command]
                out.events.append(CommandTimeout(command=o.command))
                continue
            o.resends += 1
            o.confirmation = min(o.confirmation + 1, 255)
            o.deadline_s = now_s + self.timeout_s
            out.messages.append(self._message(o))
        return out

    def _message(self, o: _Outstanding) -> MAVLinkMessage:
        p = o.params
        if o.use_int:
            return mav.MAVLink_command_int_message(
                target_system=self.target_system, target_component=self.target_component, frame=o.frame,
                command=o.command, current=0, autocontinue=0, param1=p[0], param2=p[1], param3=p[2],
                param4=p[3], x=o.x, y=o.y, z=p[6])
        return mav.MAVLink_command_long_message(
            target_system=self.target_system, target_component=self.target_component, command=o.command,
            confirmation=o.confirmation, param1=p[0], param2=p[1], param3=p[2], param4=p[3], param5=p[4],
            param6=p[5], param7=p[6])
