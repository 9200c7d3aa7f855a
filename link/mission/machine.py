"""The table-driven transaction machine, the client's timeouts and round-trip estimate, shared helpers."""

from __future__ import annotations

import math
import statistics
from collections import deque
from dataclasses import dataclass
from enum import Enum
from typing import Any

from link.codec import Frame
from link.dialect import MAVLinkMessage, mav
from link.mission.items import (
    TIMEOUT,
)
from link.service import Output, addressed_to_us


class _Step(Enum):
    STAY = "stay"
    NEXT = "next"
    END = "end"


def _positive(name: str, value: float) -> None:
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")


@dataclass(frozen=True)
class MissionTimeouts:
    """The ground station's mission timers, in seconds (the vehicle's are ``MissionServer`` arguments).

    Attributes:
        item_s: shortest wait before a re-send (the mission protocol's item timeout, 250 ms). The client
            measures the round trip of every request answered at the first try and waits
            ``max(item_s, rtt_factor x smoothed RTT)``, at most ``max_item_s``.
        first_answer_s: how long a vehicle that never answered gets (the protocol's 1.5 s, raised to
            2.5 s so that ten re-sends fit: at 20 % loss each way six tries fail 1 time in 500).
        silence_s: once the vehicle has answered, the operation fails only after this long without
            progress (a new item requested or received); an operation that still advances never
            times out, whatever its length. 5 s, as PX4's mission transfer timeout.
        rtt_factor, max_item_s: see ``item_s``.
        cancel_copies: MISSION_ACK(OPERATION_CANCELLED) messages sent when an operation fails or is
            cancelled (each its own datagram), so that one lost datagram does not leave the vehicle
            holding a transaction we reported as failed.
    """

    item_s: float = 0.25
    first_answer_s: float = 2.5
    silence_s: float = 5.0
    rtt_factor: float = 4.0
    max_item_s: float = 2.0
    cancel_copies: int = 3

    def __post_init__(self) -> None:
        for name in ("item_s", "first_answer_s", "silence_s", "rtt_factor", "max_item_s"):
            _positive(name, getattr(self, name))
        if self.max_item_s < self.item_s:
            raise ValueError(f"max_item_s {self.max_item_s} < item_s {self.item_s}")
        if not 1 <= self.cancel_copies <= 10:
            raise ValueError(f"cancel_copies must be 1..10, got {self.cancel_copies!r}")


class RttEstimator:
    """The link's round trip: the median of the last ``window`` unambiguous samples (first-try answers).

    A median, not RFC 6298's smoothed mean: the vehicle repeats answers 0.1 s later when the first copy
    may be lost, and those late copies must not stretch the estimate (a mean grew to 0.1 s at 20 % loss)."""

    def __init__(self, window: int = 16) -> None:
        self._samples: deque[float] = deque(maxlen=window)
        self.samples = 0

    @property
    def rtt_s(self) -> float | None:
        """The median round trip, None before the first sample."""
        return statistics.median(self._samples) if self._samples else None

    def sample(self, rtt_s: float) -> None:
        if not (math.isfinite(rtt_s) and rtt_s >= 0):
            return
        self.samples += 1
        self._samples.append(rtt_s)

    def wait_s(self, t: MissionTimeouts) -> float:
        """The re-send interval: ``item_s`` on a fast link, ``rtt_factor`` round trips on a slow one."""
        rtt = self.rtt_s
        if rtt is None:
            return t.item_s
        return min(t.max_item_s, max(t.item_s, t.rtt_factor * rtt))


class _Machine:
    """Table-driven dispatch shared by server and client; each side says when its timer is ``_due``."""

    _table: dict[tuple[Any, str], tuple[str, Any]]
    _idle: Any

    def __init__(self, sysid: int, compid: int) -> None:
        self.sysid, self.compid = sysid, compid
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

    def _due(self, now_s: float) -> bool:
        raise NotImplementedError

    def handle(self, frame: Frame, now_s: float) -> Output:
        """Feed one decoded frame; messages not for this service or not addressed to us are ignored."""
        if frame.name not in self._inputs or not self._accepts(frame):
            return Output()
        return self._run(frame.name, frame, now_s) or Output()

    def poll(self, now_s: float) -> Output:
        """Run the retry timers at ``now_s``."""
        if self._state is self._idle or not self._due(now_s):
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
    (_Up.IDLE, "MISSION_ACK"): ("_on_late_cancel", _Up.IDLE),  # the uploader gave up after we stored
    **{(state, name): (handler, state) for state in _Up for name, handler in _STATELESS.items()},
}
