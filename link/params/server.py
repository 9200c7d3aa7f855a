"""The vehicle side of the param microservice (sans-IO): list, read, set with echo, PARAM_ERROR."""

from __future__ import annotations

import logging
from collections.abc import Callable, Sequence

from link.codec import Frame
from link.dialect import MAVLinkMessage, mav
from link.params.values import (
    ERR_DOES_NOT_EXIST,
    ERR_TYPE_MISMATCH,
    ERR_VALUE_OUT_OF_RANGE,
    ParamChanged,
    ParamRejected,
    ParamSpec,
    _check,
    _id_bytes,
    _param_id,
    decode_value,
    encode_value,
)
from link.service import Output, addressed_to_us

log = logging.getLogger(__name__)


# ----------------------------------------------------------------------------------------- server

class ParamServer:
    """The vehicle's parameter table and its PARAM_* protocol.

    Args:
        specs: the parameters, in index order; names must be unique.
        sysid, compid: our identity, for addressing.
    """

    #: PARAM_VALUEs sent per ``poll`` while answering PARAM_REQUEST_LIST.
    LIST_BATCH = 20

    def __init__(self, specs: Sequence[ParamSpec], *, sysid: int, compid: int) -> None:
        self._specs = tuple(specs)
        self._index = {s.name: i for i, s in enumerate(self._specs)}
        if len(self._index) != len(self._specs):
            raise ValueError("parameter names must be unique")
        self._values = {s.name: _check(s, s.default)[0] for s in self._specs}
        self.sysid, self.compid = sysid, compid
        self._list_queue: list[int] = []
        self._handlers: dict[str, Callable[[Frame], Output]] = {
            "PARAM_REQUEST_LIST": self._on_request_list,
            "PARAM_REQUEST_READ": self._on_request_read,
            "PARAM_SET": self._on_set,
        }

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(s.name for s in self._specs)

    @property
    def count(self) -> int:
        return len(self._specs)

    def get(self, name: str) -> float:
        """Current value. Raises KeyError for an unknown name."""
        return self._values[name]

    def set(self, name: str, value: float) -> Output:
        """Local change, validated like PARAM_SET; broadcasts PARAM_VALUE.

        Raises:
            KeyError: unknown name.
            ValueError: a value PARAM_SET would reject.
        """
        spec = self._specs[self._index[name]]
        v, reason = _check(spec, value)
        if reason:
            raise ValueError(f"{name}: {value!r} {reason}")
        return self._store(spec, v)

    def handle(self, frame: Frame, now_s: float) -> Output:
        handler = self._handlers.get(frame.name)
        msg = frame.msg
        if handler is None or not addressed_to_us(msg.target_system, msg.target_component,
                                                  self.sysid, self.compid):
            return Output()
        return handler(frame)

    def poll(self, now_s: float) -> Output:
        batch, self._list_queue = self._list_queue[: self.LIST_BATCH], self._list_queue[self.LIST_BATCH:]
        return Output(messages=[self._value_msg(i) for i in batch])

    # -- handlers

    def _on_request_list(self, frame: Frame) -> Output:
        self._list_queue = list(range(self.count))  # a new request restarts the list
        return Output()

    def _on_request_read(self, frame: Frame) -> Output:
        msg = frame.msg
        name = _param_id(msg.param_id)
        index = msg.param_index if msg.param_index >= 0 else self._index.get(name, -1)
        if not 0 <= index < self.count:
            return Output(messages=[self._error_msg(frame, name, msg.param_index, ERR_DOES_NOT_EXIST)])
        return Output(messages=[self._value_msg(index)])

    def _on_set(self, frame: Frame) -> Output:
        msg = frame.msg
        name = _param_id(msg.param_id)
        if name not in self._index:
            return Output(messages=[self._error_msg(frame, name, -1, ERR_DOES_NOT_EXIST)])
        index = self._index[name]
        spec = self._specs[index]
        wire, ptype = float(msg.param_value), int(msg.param_type)
        if ptype != spec.type:  # PX4 refuses any type mismatch ("param types mismatch")
            return self._reject(frame, index, wire, f"type {ptype} does not match type {spec.type}",
                                ERR_TYPE_MISMATCH)
        value, reason = _check(spec, decode_value(wire, ptype))
        if reason:
            return self._reject(frame, index, value, f"{value!r} {reason}", ERR_VALUE_OUT_OF_RANGE)
        return self._store(spec, value)

    # -- helpers

    def _store(self, spec: ParamSpec, value: float) -> Output:
        old = self._values[spec.name]
        self._values[spec.name] = value
        out = Output(messages=[self._value_msg(self._index[spec.name])])
        if value != old:
            out.events.append(ParamChanged(spec.name, old, value))
        return out

    def _reject(self, frame: Frame, index: int, value: float, reason: str, error: int) -> Output:
        name = self._specs[index].name
        log.info("PARAM_SET %s from %d/%d rejected: %s", name, frame.src_system, frame.src_component, reason)
        return Output(messages=[self._error_msg(frame, name, index, error), self._value_msg(index)],
                      events=[ParamRejected(name, value, reason)])

    def _value_msg(self, index: int) -> MAVLinkMessage:
        spec = self._specs[index]
        wire = encode_value(self._values[spec.name], spec.type)
        return mav.MAVLink_param_value_message(_id_bytes(spec.name), wire, spec.type, self.count, index)

    @staticmethod
    def _error_msg(frame: Frame, name: str, index: int, error: int) -> MAVLinkMessage:
        return mav.MAVLink_param_error_message(frame.src_system, frame.src_component, _id_bytes(name),
                                               max(-1, min(index, 32767)), error)
