"""The table-driven transaction machine and timers shared by the mission server and client."""

from __future__ import annotations

import math
from enum import Enum
from typing import Any

from link.mission.items import (
    TIMEOUT,
)

from link.codec import Frame
from link.dialect import MAVLinkMessage, mav
from link.service import Output, addressed_to_us


class _Step(Enum):
    STAY = "stay"
    NEXT = "next"
    END = "end"


class _Timer:
    """Re-send deadline, retry budget and first-answer deadline of the one running transaction."""

    def __init__(self, item_timeout_s: float, total_timeout_s: float, retries: int) -> None:
        self.item_timeout_s, self.total_timeout_s, self.retries = item_timeout_s, total_timeout_s, retries
        self.deadline_s = self.first_deadline_s = math.inf
        self.left = 0

    def start(self, now_s: float) -> None:
        self.deadline_s, self.first_deadline_s = now_s + self.item_timeout_s, now_s + self.total_timeout_s
        self.left = self.retries

    def answered(self, now_s: float) -> None:
        self.deadline_s, self.first_deadline_s = now_s + self.item_timeout_s, math.inf
        self.left = self.retries

    def due(self, now_s: float) -> bool:
        return now_s >= min(self.deadline_s, self.first_deadline_s)

    def use_retry(self, now_s: float) -> bool:
        """Spend one retry (True) or report the budget or first-answer deadline exhausted (False)."""
        if self.left <= 0 or now_s >= self.first_deadline_s:
            return False
        self.left -= 1
        self.deadline_s = now_s + self.item_timeout_s
        return True


class _Machine:
    """Table-driven dispatch shared by server and client."""

    _table: dict[tuple[Any, str], tuple[str, Any]]
    _idle: Any

    def __init__(self, sysid: int, compid: int, timer: _Timer) -> None:
        self.sysid, self.compid, self._timer = sysid, compid, timer
        self._state = self._idle
        self._inputs = {key for _, key in self._table}

    def _run(self, key: str, arg: Any, now_s: float) -> Output | None:
        """Feed one input; None if the current state has no row for it."""
        row = self._table.get((self._state, key))
        if row is None:
            return None
        out = Output()
        step = getattr(self, row[0])(arg, now_s, out)
        if step is _Step.NEXT:
            self._state = row[1]
        elif step is _Step.END:
            self._state = self._idle
        return out

    def _accepts(self, frame: Frame) -> bool:
        msg = frame.msg
        return addressed_to_us(msg.target_system, msg.target_component, self.sysid, self.compid)

    def handle(self, frame: Frame, now_s: float) -> Output:
        """Feed one decoded frame; messages not for this service or not addressed to us are ignored."""
        if frame.name not in self._inputs or not self._accepts(frame):
            return Output()
        return self._run(frame.name, frame, now_s) or Output()

    def poll(self, now_s: float) -> Output:
        """Run the retry timers at ``now_s``."""
        if self._state is self._idle or not self._timer.due(now_s):
            return Output()
        return self._run(TIMEOUT, None, now_s) or Output()


def _ack(ts: int, tc: int, result: int, mission_type: int) -> MAVLinkMessage:
    return mav.MAVLink_mission_ack_message(ts, tc, result, mission_type)


class _Up(Enum):
    IDLE = "idle"
    RECEIVING = "receiving"


_STATELESS = {"MISSION_REQUEST_LIST": "_on_request_list", "MISSION_REQUEST_INT": "_on_request",
              "MISSION_REQUEST": "_on_request", "MISSION_CLEAR_ALL": "_on_clear",
              "MISSION_SET_CURRENT": "_on_set_current"}
_SERVER_TABLE: dict[tuple[Any, str], tuple[str, Any]] = {
    (_Up.IDLE, "MISSION_COUNT"): ("_on_count", _Up.RECEIVING),
    (_Up.RECEIVING, "MISSION_COUNT"): ("_on_count", _Up.RECEIVING),  # restarts the upload
    (_Up.RECEIVING, "MISSION_ITEM_INT"): ("_on_item", _Up.RECEIVING),
    (_Up.RECEIVING, "MISSION_ITEM"): ("_on_item", _Up.RECEIVING),
    (_Up.RECEIVING, "MISSION_ACK"): ("_on_cancel", _Up.IDLE),
    (_Up.RECEIVING, TIMEOUT): ("_on_timeout", _Up.RECEIVING),
    (_Up.IDLE, "MISSION_ITEM_INT"): ("_on_late_item", _Up.IDLE),  # re-ACK a repeated last item
    (_Up.IDLE, "MISSION_ITEM"): ("_on_late_item", _Up.IDLE),
    **{(state, name): (handler, state) for state in _Up for name, handler in _STATELESS.items()},
}
