"""The vehicle side of the mission microservice (sans-IO): upload, download, clear, set current."""

from __future__ import annotations

from link.mission.items import (
    FENCE,
    MISSION,
    RALLY,
    MissionCleared,
    MissionItem,
    MissionSetCurrent,
    MissionUploaded,
    MissionUploadFailed,
)
from link.mission.machine import (
    _SERVER_TABLE,
    _ack,
    _Machine,
    _Step,
    _Timer,
    _Up,
)

from link.codec import Frame
from link.dialect import MAVLinkMessage, mav
from link.service import Output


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
