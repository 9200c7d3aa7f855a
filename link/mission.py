"""MAVLink mission microservice, sans-IO: ``MissionServer`` (vehicle) and ``MissionClient`` (GCS).

Both sides are fed decoded ``Frame``s with ``handle(frame, now_s)`` and woken with ``poll(now_s)``;
both return ``link.service.Output``. One transaction runs at a time on each side, and every state
transition is a row of the side's table (``_SERVER_TABLE``, ``_CLIENT_TABLE``): ``(state, input) ->
(handler, next state)``. A handler answers ``_Step.STAY`` (ignored, duplicate or retried),
``_Step.NEXT`` (go to the row's next state) or ``_Step.END`` (back to idle). Inputs are message names,
the client's calls ("upload", "download", "clear") and ``TIMEOUT`` from ``poll``.

The protocol (https://mavlink.io/en/services/mission.html and /work/shared/MAVLINK_CLIENTS.md §3D):
upload is COUNT -> REQUEST_INT(0..n-1) / ITEM_INT -> ACK, driven by the receiver; download is
REQUEST_LIST -> COUNT -> REQUEST_INT / ITEM_INT -> ACK, driven by the client; clear is CLEAR_ALL ->
ACK. Legacy MISSION_REQUEST is answered with legacy MISSION_ITEM (as the spec, PX4 and ArduPilot do:
a client that asks with MISSION_REQUEST waits for MISSION_ITEM), and legacy MISSION_ITEM is accepted.

Timers (seconds of the caller's ``now_s``):

* ``item_timeout_s`` (0.25 s): silence after which the waiting side re-sends its last request. The
  server re-requests the missing item; the client re-sends MISSION_COUNT, MISSION_REQUEST_LIST,
  MISSION_CLEAR_ALL, the item request it waits on, or, once every item is sent, the last item (so a
  lost final ACK is sent again). Each re-send uses one of ``retries`` (5); the budget refills whenever
  the peer answers. When a re-send is due and none is left, the operation fails (server: ACK
  OPERATION_CANCELLED and ``MissionUploadFailed``; client: ``MissionTimeout``).
* ``total_timeout_s`` (1.5 s): deadline, from the start of an operation, for the peer's first answer
  (server: item 0; client: the first request, COUNT or ACK). It caps the wait for a dead peer however
  large ``retries`` is; once the peer has answered only the per-item retries apply.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from enum import Enum
from typing import Any

from link.codec import Frame
from link.dialect import MAVLinkMessage, mav
from link.errors import LocalProtocolError
from link.service import Output, addressed_to_us

MISSION, FENCE, RALLY = mav.MAV_MISSION_TYPE_MISSION, mav.MAV_MISSION_TYPE_FENCE, mav.MAV_MISSION_TYPE_RALLY
TIMEOUT = "timeout"
_GLOBAL_FRAMES = frozenset({mav.MAV_FRAME_GLOBAL, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT, mav.MAV_FRAME_GLOBAL_INT,
                            mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mav.MAV_FRAME_GLOBAL_TERRAIN_ALT,
                            mav.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT})
_LOCAL_FRAMES = frozenset({mav.MAV_FRAME_LOCAL_NED, mav.MAV_FRAME_LOCAL_ENU, mav.MAV_FRAME_LOCAL_OFFSET_NED,
                           mav.MAV_FRAME_BODY_NED, mav.MAV_FRAME_BODY_OFFSET_NED, mav.MAV_FRAME_BODY_FRD,
                           mav.MAV_FRAME_LOCAL_FRD, mav.MAV_FRAME_LOCAL_FLU})


def _xy_scale(frame: int) -> float:
    """MISSION_ITEM_INT x/y per legacy float unit: degE7 (global), m*1e4 (local), 1 (params 5/6)."""
    return 1e7 if frame in _GLOBAL_FRAMES else 1e4 if frame in _LOCAL_FRAMES else 1.0


def _to_int32(value: float, frame: int) -> int:
    """Legacy float x/y -> MISSION_ITEM_INT x/y; NaN/inf (unused params 5/6) becomes 0, int32-clamped."""
    if not math.isfinite(value):
        return 0
    return max(-(2**31), min(2**31 - 1, round(value * _xy_scale(frame))))


@dataclass(frozen=True)
class MissionItem:
    """One MISSION_ITEM_INT with the values exactly as on the wire.

    ``x``/``y`` are lat/lon in degE7 for global frames, local x/y in m*1e4 for local frames and raw
    params 5/6 otherwise (MAV_FRAME_MISSION); ``z`` is param 7 (m for positions). NaN params are legal.
    """

    seq: int
    frame: int
    command: int
    current: int
    autocontinue: int
    param1: float
    param2: float
    param3: float
    param4: float
    x: int
    y: int
    z: float
    mission_type: int = MISSION

    def to_message(self, target_system: int, target_component: int) -> MAVLinkMessage:
        """This item as MISSION_ITEM_INT addressed to (target_system, target_component)."""
        return mav.MAVLink_mission_item_int_message(
            target_system, target_component, self.seq, self.frame, self.command, self.current,
            self.autocontinue, self.param1, self.param2, self.param3, self.param4, self.x, self.y, self.z,
            self.mission_type)

    def _to_legacy_message(self, target_system: int, target_component: int) -> MAVLinkMessage:
        scale = _xy_scale(self.frame)
        return mav.MAVLink_mission_item_message(
            target_system, target_component, self.seq, self.frame, self.command, self.current,
            self.autocontinue, self.param1, self.param2, self.param3, self.param4, self.x / scale,
            self.y / scale, self.z, self.mission_type)

    @classmethod
    def from_message(cls, msg: Any) -> MissionItem:
        """From MISSION_ITEM_INT, or legacy MISSION_ITEM (float x/y scaled to ints by frame)."""
        kind = msg.get_type()
        if kind not in ("MISSION_ITEM_INT", "MISSION_ITEM"):
            raise LocalProtocolError(f"not a mission item: {kind}")
        frame = int(msg.frame)
        x, y = (int(msg.x), int(msg.y)) if kind == "MISSION_ITEM_INT" else (
            _to_int32(msg.x, frame), _to_int32(msg.y, frame))
        return cls(seq=int(msg.seq), frame=frame, command=int(msg.command), current=int(msg.current),
                   autocontinue=int(msg.autocontinue), param1=float(msg.param1), param2=float(msg.param2),
                   param3=float(msg.param3), param4=float(msg.param4), x=x, y=y, z=float(msg.z),
                   mission_type=int(getattr(msg, "mission_type", MISSION)))


# --- events: server side -------------------------------------------------------------------------
@dataclass(frozen=True)
class MissionUploaded:
    """A complete upload was stored (``items`` is empty for MISSION_COUNT 0)."""

    mission_type: int
    items: tuple[MissionItem, ...]


@dataclass(frozen=True)
class MissionCleared:
    """MISSION_CLEAR_ALL emptied the store of this type (one event per type for MAV_MISSION_TYPE_ALL)."""

    mission_type: int


@dataclass(frozen=True)
class MissionSetCurrent:
    """MISSION_SET_CURRENT for an existing item; the autopilot answers with MISSION_CURRENT."""

    seq: int


@dataclass(frozen=True)
class MissionUploadFailed:
    """An upload ended without storing anything; the previous mission of this type is kept."""

    mission_type: int
    reason: str


# --- events: client side -------------------------------------------------------------------------
@dataclass(frozen=True)
class MissionUploadDone:
    """The vehicle's MISSION_ACK ended the upload; ``result`` is a MAV_MISSION_RESULT."""

    mission_type: int
    result: int


@dataclass(frozen=True)
class MissionDownloadDone:
    """Download finished; ``result`` is MAV_MISSION_ACCEPTED or the vehicle's error ACK (items empty)."""

    mission_type: int
    items: tuple[MissionItem, ...]
    result: int = mav.MAV_MISSION_ACCEPTED


@dataclass(frozen=True)
class MissionClearDone:
    """The vehicle's MISSION_ACK to MISSION_CLEAR_ALL."""

    mission_type: int
    result: int


@dataclass(frozen=True)
class MissionTimeout:
    """The vehicle stopped answering; ``operation`` is "upload", "download" or "clear"."""

    mission_type: int
    operation: str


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


class MissionServer(_Machine):
    """Vehicle side: stores mission, fence and rally items and serves them.

    Args:
        sysid: our system id. compid: our component id.
        item_timeout_s, total_timeout_s, retries: see the module docstring.
    """

    _table = _SERVER_TABLE
    _idle = _Up.IDLE

    def __init__(self, *, sysid: int, compid: int, item_timeout_s: float = 0.25,
                 total_timeout_s: float = 1.5, retries: int = 5) -> None:
        super().__init__(sysid, compid, _Timer(item_timeout_s, total_timeout_s, retries))
        self._store: dict[int, tuple[MissionItem, ...]] = {MISSION: (), FENCE: (), RALLY: ()}
        self._peer = (0, 0)  # the uploader's (sysid, compid)
        self._type, self._count = MISSION, 0
        self._got: list[MissionItem] = []
        self._done: tuple[tuple[int, int], int, int] | None = None  # (peer, type, last seq) last accepted

    def items(self, mission_type: int = MISSION) -> tuple[MissionItem, ...]:
        """The stored items of ``mission_type`` (0 mission, 1 fence, 2 rally)."""
        return self._store.get(mission_type, ())

    def _to_peer(self, frame: Frame) -> tuple[int, int]:
        return frame.src_system, frame.src_component

    def _request(self, seq: int) -> MAVLinkMessage:
        return mav.MAVLink_mission_request_int_message(*self._peer, seq, self._type)

    def _finish(self, out: Output, result: int, event: object) -> _Step:
        out.messages.append(_ack(*self._peer, result, self._type))
        out.events.append(event)
        return _Step.END

    def _on_count(self, frame: Frame, now_s: float, out: Output) -> _Step:
        mission_type = frame.msg.mission_type
        if mission_type not in self._store:
            out.messages.append(_ack(*self._to_peer(frame), mav.MAV_MISSION_UNSUPPORTED, mission_type))
            return _Step.STAY
        self._peer, self._type, self._count = self._to_peer(frame), mission_type, frame.msg.count
        self._got, self._done = [], None
        if self._count == 0:
            self._store[mission_type] = ()
            return self._finish(out, mav.MAV_MISSION_ACCEPTED, MissionUploaded(mission_type, ()))
        self._timer.start(now_s)
        out.messages.append(self._request(0))
        return _Step.NEXT

    def _on_item(self, frame: Frame, now_s: float, out: Output) -> _Step:
        item = MissionItem.from_message(frame.msg)
        if self._to_peer(frame) != self._peer or item.mission_type != self._type:
            return _Step.STAY
        expected = len(self._got)
        if item.seq >= self._count:
            return self._finish(out, mav.MAV_MISSION_INVALID_SEQUENCE, MissionUploadFailed(
                self._type, f"item seq {item.seq} out of range 0..{self._count - 1}"))
        if item.seq < expected:  # duplicate: the timer re-requests if needed
            return _Step.STAY
        if item.seq > expected:  # out of order: ask again for the one we need
            if not self._timer.use_retry(now_s):
                return self._give_up(out, expected)
            out.messages.append(self._request(expected))
            return _Step.STAY
        self._got.append(item)
        self._timer.answered(now_s)
        if len(self._got) < self._count:
            out.messages.append(self._request(len(self._got)))
            return _Step.STAY
        self._store[self._type] = tuple(self._got)
        self._done = (self._peer, self._type, self._count - 1)
        return self._finish(out, mav.MAV_MISSION_ACCEPTED, MissionUploaded(self._type, tuple(self._got)))

    def _on_late_item(self, frame: Frame, now_s: float, out: Output) -> _Step:
        item = MissionItem.from_message(frame.msg)
        if self._done == (self._to_peer(frame), item.mission_type, item.seq):
            out.messages.append(_ack(*self._to_peer(frame), mav.MAV_MISSION_ACCEPTED, item.mission_type))
        return _Step.STAY

    def _on_cancel(self, frame: Frame, now_s: float, out: Output) -> _Step:
        if self._to_peer(frame) != self._peer or frame.msg.mission_type != self._type:
            return _Step.STAY
        out.events.append(MissionUploadFailed(self._type, f"uploader sent MISSION_ACK {frame.msg.type}"))
        return _Step.END

    def _on_timeout(self, arg: None, now_s: float, out: Output) -> _Step:
        expected = len(self._got)
        if not self._timer.use_retry(now_s):
            return self._give_up(out, expected)
        out.messages.append(self._request(expected))
        return _Step.STAY

    def _give_up(self, out: Output, seq: int) -> _Step:
        return self._finish(out, mav.MAV_MISSION_OPERATION_CANCELLED, MissionUploadFailed(
            self._type, f"item {seq} not received in time ({self._timer.retries} retries)"))

    def _on_request_list(self, frame: Frame, now_s: float, out: Output) -> _Step:
        mission_type, to = frame.msg.mission_type, self._to_peer(frame)
        if mission_type not in self._store:
            out.messages.append(_ack(*to, mav.MAV_MISSION_UNSUPPORTED, mission_type))
        else:
            out.messages.append(mav.MAVLink_mission_count_message(*to, len(self._store[mission_type]),
                                                                  mission_type))
        return _Step.STAY

    def _on_request(self, frame: Frame, now_s: float, out: Output) -> _Step:
        msg, to = frame.msg, self._to_peer(frame)
        items = self._store.get(msg.mission_type)
        if items is None:
            out.messages.append(_ack(*to, mav.MAV_MISSION_UNSUPPORTED, msg.mission_type))
        elif not 0 <= msg.seq < len(items):
            out.messages.append(_ack(*to, mav.MAV_MISSION_INVALID_SEQUENCE, msg.mission_type))
        elif frame.name == "MISSION_REQUEST_INT":
            out.messages.append(items[msg.seq].to_message(*to))
        else:
            out.messages.append(items[msg.seq]._to_legacy_message(*to))
        return _Step.STAY

    def _on_clear(self, frame: Frame, now_s: float, out: Output) -> _Step:
        mission_type, to = frame.msg.mission_type, self._to_peer(frame)
        types = list(self._store) if mission_type == mav.MAV_MISSION_TYPE_ALL else [mission_type]
        if not all(t in self._store for t in types):
            out.messages.append(_ack(*to, mav.MAV_MISSION_UNSUPPORTED, mission_type))
            return _Step.STAY
        for t in types:
            self._store[t] = ()
            out.events.append(MissionCleared(t))
        out.messages.append(_ack(*to, mav.MAV_MISSION_ACCEPTED, mission_type))
        return _Step.STAY

    def _on_set_current(self, frame: Frame, now_s: float, out: Output) -> _Step:
        if 0 <= frame.msg.seq < len(self._store[MISSION]):
            out.events.append(MissionSetCurrent(frame.msg.seq))
        return _Step.STAY


class _Op(Enum):
    IDLE = "idle"
    UP_COUNT = "upload: COUNT sent"
    UP_ITEMS = "upload: sending items"
    DL_COUNT = "download: REQUEST_LIST sent"
    DL_ITEMS = "download: requesting items"
    CLEARING = "clear: CLEAR_ALL sent"


_OPERATION = {_Op.UP_COUNT: "upload", _Op.UP_ITEMS: "upload", _Op.DL_COUNT: "download",
              _Op.DL_ITEMS: "download", _Op.CLEARING: "clear"}
_CLIENT_TABLE: dict[tuple[Any, str], tuple[str, Any]] = {
    (_Op.IDLE, "upload"): ("_start_upload", _Op.UP_COUNT),
    (_Op.IDLE, "download"): ("_start_download", _Op.DL_COUNT),
    (_Op.IDLE, "clear"): ("_start_clear", _Op.CLEARING),
    (_Op.UP_COUNT, "MISSION_REQUEST_INT"): ("_on_request", _Op.UP_ITEMS),
    (_Op.UP_COUNT, "MISSION_REQUEST"): ("_on_request", _Op.UP_ITEMS),
    (_Op.UP_ITEMS, "MISSION_REQUEST_INT"): ("_on_request", _Op.UP_ITEMS),
    (_Op.UP_ITEMS, "MISSION_REQUEST"): ("_on_request", _Op.UP_ITEMS),
    (_Op.UP_COUNT, "MISSION_ACK"): ("_on_upload_ack", _Op.IDLE),
    (_Op.UP_ITEMS, "MISSION_ACK"): ("_on_upload_ack", _Op.IDLE),
    (_Op.DL_COUNT, "MISSION_COUNT"): ("_on_count", _Op.DL_ITEMS),
    (_Op.DL_ITEMS, "MISSION_ITEM_INT"): ("_on_item", _Op.DL_ITEMS),
    (_Op.DL_ITEMS, "MISSION_ITEM"): ("_on_item", _Op.DL_ITEMS),
    (_Op.DL_COUNT, "MISSION_ACK"): ("_on_download_ack", _Op.IDLE),
    (_Op.DL_ITEMS, "MISSION_ACK"): ("_on_download_ack", _Op.IDLE),
    (_Op.CLEARING, "MISSION_ACK"): ("_on_clear_ack", _Op.IDLE),
    **{(op, TIMEOUT): ("_on_timeout", op) for op in _OPERATION},
}


class MissionClient(_Machine):
    """Ground-station side: upload, download and clear one mission type at a time.

    Args:
        sysid, compid: our ids. target_system, target_component: the vehicle's (compid 0 = any).
        item_timeout_s, total_timeout_s, retries: see the module docstring.
    """

    _table = _CLIENT_TABLE
    _idle = _Op.IDLE

    def __init__(self, *, sysid: int, compid: int, target_system: int, target_component: int,
                 item_timeout_s: float = 0.25, total_timeout_s: float = 1.5, retries: int = 5) -> None:
        super().__init__(sysid, compid, _Timer(item_timeout_s, total_timeout_s, retries))
        self.target_system, self.target_component = target_system, target_component
        self._type, self._count, self._sent_last = MISSION, 0, False
        self._items: tuple[MissionItem, ...] = ()
        self._opening: MAVLinkMessage | None = None  # COUNT, REQUEST_LIST or CLEAR_ALL of the operation
        self._got: list[MissionItem] = []

    @property
    def busy(self) -> bool:
        """True while an operation runs (a new one raises ``LocalProtocolError``)."""
        return self._state is not _Op.IDLE

    def upload(self, items: Sequence[MissionItem], now_s: float, mission_type: int = MISSION) -> Output:
        """Start uploading ``items`` (seq 0..n-1, all of ``mission_type``): sends MISSION_COUNT."""
        return self._call("upload", (tuple(items), mission_type), now_s)

    def download(self, now_s: float, mission_type: int = MISSION) -> Output:
        """Start downloading ``mission_type``: sends MISSION_REQUEST_LIST."""
        return self._call("download", mission_type, now_s)

    def clear(self, now_s: float, mission_type: int = MISSION) -> Output:
        """Clear ``mission_type`` on the vehicle: sends MISSION_CLEAR_ALL."""
        return self._call("clear", mission_type, now_s)

    def _call(self, key: str, arg: Any, now_s: float) -> Output:
        out = self._run(key, arg, now_s)
        if out is None:
            raise LocalProtocolError(f"mission {key} while busy ({self._state.value})")
        return out

    def _accepts(self, frame: Frame) -> bool:
        return (frame.src_system == self.target_system and self.target_component in (0, frame.src_component)
                and super()._accepts(frame) and frame.msg.mission_type == self._type)

    def _request(self, seq: int) -> MAVLinkMessage:
        return mav.MAVLink_mission_request_int_message(self.target_system, self.target_component, seq,
                                                       self._type)

    def _start_upload(self, arg: tuple[tuple[MissionItem, ...], int], now_s: float, out: Output) -> _Step:
        items, mission_type = arg
        for i, item in enumerate(items):
            if item.seq != i or item.mission_type != mission_type:
                raise LocalProtocolError(f"item {i} has seq {item.seq} and mission_type {item.mission_type};"
                                         f" expected seq {i} and mission_type {mission_type}")
        self._items, self._sent_last = items, False
        return self._open(mission_type, now_s, out, mav.MAVLink_mission_count_message(
            self.target_system, self.target_component, len(items), mission_type))

    def _start_download(self, mission_type: int, now_s: float, out: Output) -> _Step:
        self._count, self._got = 0, []
        return self._open(mission_type, now_s, out, mav.MAVLink_mission_request_list_message(
            self.target_system, self.target_component, mission_type))

    def _start_clear(self, mission_type: int, now_s: float, out: Output) -> _Step:
        return self._open(mission_type, now_s, out, mav.MAVLink_mission_clear_all_message(
            self.target_system, self.target_component, mission_type))

    def _open(self, mission_type: int, now_s: float, out: Output, opening: MAVLinkMessage) -> _Step:
        self._type, self._opening = mission_type, opening
        self._timer.start(now_s)
        out.messages.append(opening)
        return _Step.NEXT

    def _item_msg(self, seq: int, legacy: bool) -> MAVLinkMessage:
        item = self._items[seq]
        ts, tc = self.target_system, self.target_component
        return item._to_legacy_message(ts, tc) if legacy else item.to_message(ts, tc)

    def _on_request(self, frame: Frame, now_s: float, out: Output) -> _Step:
        seq = frame.msg.seq
        if not 0 <= seq < len(self._items):
            return _Step.STAY
        self._timer.answered(now_s)
        self._sent_last = self._sent_last or seq == len(self._items) - 1
        out.messages.append(self._item_msg(seq, legacy=frame.name == "MISSION_REQUEST"))
        return _Step.NEXT

    def _on_upload_ack(self, frame: Frame, now_s: float, out: Output) -> _Step:
        out.events.append(MissionUploadDone(self._type, frame.msg.type))
        return _Step.END

    def _on_count(self, frame: Frame, now_s: float, out: Output) -> _Step:
        self._count = frame.msg.count
        self._timer.answered(now_s)
        if self._count == 0:
            return self._download_done(out)
        out.messages.append(self._request(0))
        return _Step.NEXT

    def _on_item(self, frame: Frame, now_s: float, out: Output) -> _Step:
        item, expected = MissionItem.from_message(frame.msg), len(self._got)
        if item.seq < expected or item.seq >= self._count:  # duplicate or nonsense
            return _Step.STAY
        if item.seq > expected:  # out of order
            if not self._timer.use_retry(now_s):
                return self._time_out(out)
            out.messages.append(self._request(expected))
            return _Step.STAY
        self._got.append(item)
        self._timer.answered(now_s)
        if len(self._got) == self._count:
            return self._download_done(out)
        out.messages.append(self._request(len(self._got)))
        return _Step.STAY

    def _download_done(self, out: Output) -> _Step:
        out.messages.append(_ack(self.target_system, self.target_component, mav.MAV_MISSION_ACCEPTED,
                                 self._type))
        out.events.append(MissionDownloadDone(self._type, tuple(self._got)))
        return _Step.END

    def _on_download_ack(self, frame: Frame, now_s: float, out: Output) -> _Step:
        out.events.append(MissionDownloadDone(self._type, (), frame.msg.type))
        return _Step.END

    def _on_clear_ack(self, frame: Frame, now_s: float, out: Output) -> _Step:
        out.events.append(MissionClearDone(self._type, frame.msg.type))
        return _Step.END

    def _on_timeout(self, arg: None, now_s: float, out: Output) -> _Step:
        if not self._timer.use_retry(now_s):
            return self._time_out(out)
        if self._state is _Op.DL_ITEMS:
            out.messages.append(self._request(len(self._got)))
        elif self._state is not _Op.UP_ITEMS and self._opening is not None:  # COUNT, LIST or CLEAR_ALL
            out.messages.append(self._opening)
        elif self._sent_last:  # waiting for the ACK: it may be lost, and the last item re-triggers it
            out.messages.append(self._item_msg(len(self._items) - 1, legacy=False))
        return _Step.STAY  # (between items the vehicle drives the re-requests)

    def _time_out(self, out: Output) -> _Step:
        operation = _OPERATION[self._state]
        if operation == "upload":  # tell the vehicle to drop its half-done transaction
            out.messages.append(_ack(self.target_system, self.target_component,
                                     mav.MAV_MISSION_OPERATION_CANCELLED, self._type))
        out.events.append(MissionTimeout(self._type, operation))
        return _Step.END
