"""The ground-station side of the param microservice (sans-IO): list, read and set with retries."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from link.codec import Frame
from link.dialect import MAVLinkMessage, mav
from link.params.values import (
    REAL32,
    ParamError,
    ParamListDone,
    ParamSetDone,
    ParamTimeout,
    ParamValue,
    _check_name,
    _error_name,
    _id_bytes,
    _param_id,
    decode_value,
    encode_value,
)
from link.service import Output, addressed_to_us

# ----------------------------------------------------------------------------------------- client

#: PARAM_ERROR codes that answer a PARAM_REQUEST_READ (the others refuse a PARAM_SET).
_READ_ERRORS = frozenset({mav.MAV_PARAM_ERROR_DOES_NOT_EXIST, mav.MAV_PARAM_ERROR_PERMISSION_DENIED,
                          mav.MAV_PARAM_ERROR_COMPONENT_NOT_FOUND})

@dataclass
class _Pending:
    messages: list[MAVLinkMessage]  # what to resend on timeout
    deadline_s: float
    tries_left: int
    value: float = math.nan  # sets only: the value (as encoded then decoded) and type we wait for
    ptype: int = REAL32


@dataclass
class _ListState:
    pending: _Pending
    count: int | None = None  # param_count, once the first PARAM_VALUE told us
    names: dict[int, str] = field(default_factory=dict)  # index -> name received so far
    progress_s: float = 0.0  # now_s of the request or of the last new index


class ParamClient:
    """The ground station's side: list, read and set the target's parameters, with retries.

    Args:
        sysid, compid: our identity (PARAM_ERROR must be addressed to us).
        target_system, target_component: the parameter server (component 0: any of that system).
        timeout_s: time without an answer before a resend.
        retries: resends before ``ParamTimeout``.
    """

    #: PARAM_REQUEST_READs sent at once for the missing indices of a list.
    MISSING_BATCH = 32

    def __init__(self, *, sysid: int, compid: int, target_system: int, target_component: int,
                 timeout_s: float = 1.0, retries: int = 3) -> None:
        self.sysid, self.compid = sysid, compid
        self.target_system, self.target_component = target_system, target_component
        self.timeout_s, self.retries = timeout_s, retries
        self.values: dict[str, float] = {}
        self.types: dict[str, int] = {}
        self._list: _ListState | None = None
        self._reads: dict[str, _Pending] = {}
        self._index_reads: dict[int, _Pending] = {}
        self._sets: dict[str, _Pending] = {}
        self._handlers: dict[str, Callable[[Frame, float], Output]] = {
            "PARAM_VALUE": self._on_value, "PARAM_ERROR": self._on_error}

    def request_list(self, now_s: float) -> Output:
        """PARAM_REQUEST_LIST. Indices still missing ``timeout_s`` after the last new one are re-read with
        PARAM_REQUEST_READ by index (as QGroundControl does), at most ``MISSING_BATCH`` at a time; every
        new index refills ``retries``, so a list that still advances is never given up."""
        msg = mav.MAVLink_param_request_list_message(self.target_system, self.target_component)
        self._list = _ListState(_Pending([msg], now_s + self.timeout_s, self.retries), progress_s=now_s)
        return Output(messages=[msg])

    @property
    def list_progress(self) -> tuple[int, int | None, float] | None:
        """(indices received, param_count or None, now_s of the last new index) of the running list."""
        lst = self._list
        return None if lst is None else (len(lst.names), lst.count, lst.progress_s)

    def read(self, name: str, now_s: float) -> Output:
        """PARAM_REQUEST_READ by name. Raises ValueError for a name that is not 1..16 ASCII characters."""
        _check_name(name)
        msg = self._read_msg(name, -1)
        self._reads[name] = _Pending([msg], now_s + self.timeout_s, self.retries)
        return Output(messages=[msg])

    def read_index(self, index: int, now_s: float) -> Output:
        msg = self._read_msg("", index)
        self._index_reads[index] = _Pending([msg], now_s + self.timeout_s, self.retries)
        return Output(messages=[msg])

    def set(self, name: str, value: float, ptype: int, now_s: float) -> Output:
        """PARAM_SET. Raises ValueError for a bad name or a value ``ptype`` cannot carry (encode_value)."""
        _check_name(name)
        wire = encode_value(value, ptype)
        msg = mav.MAVLink_param_set_message(self.target_system, self.target_component, _id_bytes(name),
                                            wire, ptype)
        self._sets[name] = _Pending([msg], now_s + self.timeout_s, self.retries,
                                    value=decode_value(wire, ptype), ptype=ptype)
        return Output(messages=[msg])

    def handle(self, frame: Frame, now_s: float) -> Output:
        handler = self._handlers.get(frame.name)
        if handler is None or frame.src_system != self.target_system or (
                self.target_component != 0 and frame.src_component != self.target_component):
            return Output()
        return handler(frame, now_s)

    def poll(self, now_s: float) -> Output:
        out = Output()
        tables: tuple[tuple[dict[Any, _Pending], str, Callable[[Any], str]], ...] = (
            (self._reads, "read", str), (self._index_reads, "read_index", "#{}".format), (self._sets, "set", str))
        for table, op, label in tables:
            for key, p in list(table.items()):
                if now_s >= p.deadline_s and not self._retry(p, now_s, out):
                    del table[key]
                    out.events.append(ParamTimeout(label(key), op))
        lst = self._list
        if lst is not None and now_s >= lst.pending.deadline_s:
            if lst.count is not None:  # ask for the missing ones by index
                missing = [i for i in range(lst.count) if i not in lst.names][: self.MISSING_BATCH]
                lst.pending.messages = [self._read_msg("", i) for i in missing]
            if not self._retry(lst.pending, now_s, out):
                self._list = None
                out.events.append(ParamTimeout("", "list"))
        return out

    # -- handlers

    def _on_value(self, frame: Frame, now_s: float) -> Output:
        msg = frame.msg
        name, ptype = _param_id(msg.param_id), int(msg.param_type)
        index, count = int(msg.param_index), int(msg.param_count)
        try:
            value = decode_value(float(msg.param_value), ptype)
        except ValueError:  # a type we do not decode (e.g. REAL64): keep the raw wire float
            value = float(msg.param_value)
        self.values[name], self.types[name] = value, ptype
        out = Output(events=[ParamValue(name, value, ptype, index, count)])
        self._reads.pop(name, None)
        self._index_reads.pop(index, None)
        pending_set = self._sets.get(name)
        if pending_set is not None and ptype == pending_set.ptype and value == pending_set.value:
            del self._sets[name]
            out.events.append(ParamSetDone(name, value, ok=True))
        lst = self._list
        if lst is not None and 0 <= index < count:
            lst.count = count
            if index not in lst.names:  # progress: restart the timer and refill the retries
                lst.pending.tries_left = self.retries
                lst.progress_s = now_s
            lst.names[index] = name
            lst.pending.deadline_s = now_s + self.timeout_s
            if all(i in lst.names for i in range(count)):
                self._list = None
                names = [lst.names[i] for i in range(count)]
                out.events.append(ParamListDone({n: self.values[n] for n in names}))
        return out

    def _on_error(self, frame: Frame, now_s: float) -> Output:
        msg = frame.msg
        if not addressed_to_us(msg.target_system, msg.target_component, self.sysid, self.compid):
            return Output()
        name, index, error = _param_id(msg.param_id), msg.param_index, int(msg.error)
        read_error = error in _READ_ERRORS
        was_read = False
        if read_error:  # a set's refusal does not end a read of the same name (the value answers that)
            # By index if we read that index, else by name: PX4 v1.18 leaves the other field uninitialised
            # (a read of CTL_LAW by name came back with param_index 1448, a read by index with any param_id).
            if index >= 0 and index in self._index_reads:
                was_read = self._index_reads.pop(index) is not None
            else:
                was_read = self._reads.pop(name, None) is not None
        out = Output(events=[ParamError(name, index, error, answers_read=was_read)])
        pending_set = self._sets.pop(name, None)
        if pending_set is not None:
            out.events.append(ParamSetDone(name, pending_set.value, ok=False, reason=_error_name(error)))
        return out

    # -- helpers

    def _retry(self, p: _Pending, now_s: float, out: Output) -> bool:
        """Resend ``p`` if it has tries left; False when it is used up."""
        if p.tries_left <= 0:
            return False
        p.tries_left -= 1
        p.deadline_s = now_s + self.timeout_s
        out.messages.extend(p.messages)
        return True

    def _read_msg(self, name: str, index: int) -> MAVLinkMessage:
        return mav.MAVLink_param_request_read_message(self.target_system, self.target_component,
                                                      _id_bytes(name), index)
