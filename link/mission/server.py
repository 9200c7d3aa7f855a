"""The vehicle side of the mission microservice (sans-IO): upload, download, clear, set current.

Loss handling (what PX4's ``mavlink_mission.cpp`` does, plus answer repeats for clients with few retries):

* Upload: the missing item is re-requested every ``item_timeout_s`` (250 ms; 4 median round trips of
  first-try requests on a slower link or a starved CPU, each needless re-request costing MAVSDK one of its
  5 tries; at most ``max_item_timeout_s``, 0.4 s, below MAVSDK's 0.5 s timeout, whose every expiry
  without a request costs a try too) until ``silence_timeout_s`` (5 s, PX4's transfer timeout) pass with no
  valid item from the uploader; only then the upload is cancelled (ACK OPERATION_CANCELLED, the previous
  mission kept). There is no per-item retry count.
* Answers the uploader or downloader cannot ask again for (MISSION_ITEM_INT to a download request, the
  final MISSION_ACK of an upload, the ACK of a clear) are sent again ``answer_repeats`` times,
  ``repeat_s`` apart, until that peer sends its next mission message: MAVSDK re-sends each request at
  most 5 times and never re-sends the last item, so one lost answer must not end its transaction.
  MISSION_COUNT is not repeated (MAVSDK restarts its download on every COUNT) nor are our requests
  (each one MAVSDK answers uses one of its 5 tries).
* An uploader that sends MISSION_ACK(OPERATION_CANCELLED) after we stored its upload, before it sent
  anything else (its ACK was lost and it gave up), gets the previous mission restored: the vehicle does
  not keep a mission its ground station reported as failed. Within ``rollback_window_s`` only.
* ``validate`` (optional) judges a complete upload before it is stored: a (MAV_MISSION_RESULT, reason) ends
  the upload with that ACK and ``MissionUploadFailed(reason)``, and the previous items of that type stay.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass

from link.codec import Frame
from link.dialect import MAVLinkMessage, mav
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
    MissionTimeouts,
    RttEstimator,
    _ack,
    _Machine,
    _positive,
    _Step,
    _Up,
)
from link.service import Output

log = logging.getLogger(__name__)

_Peer = tuple[int, int]
#: s without a poll or a frame beyond which the caller was stalled: a re-request due then waits STALL_S / 2.
STALL_S = 0.1
_KEEPS_DONE = frozenset({"MISSION_ITEM_INT", "MISSION_ITEM", "MISSION_ACK"})  # the uploader has not moved on
#: A complete upload's judge: (mission_type, items) -> None to store it, or (MAV_MISSION_RESULT, reason).
Validator = Callable[[int, tuple[MissionItem, ...]], "tuple[int, str] | None"]


@dataclass
class _Stored:
    """The last accepted upload: who, which type, its last seq, what it replaced, when."""

    peer: _Peer
    mission_type: int
    last_seq: int
    previous: tuple[MissionItem, ...]
    t_s: float


class MissionServer(_Machine):
    """Vehicle side: stores mission, fence and rally items and serves them.

    Args:
        sysid: our system id. compid: our component id.
        item_timeout_s, max_item_timeout_s, silence_timeout_s, answer_repeats, repeat_s, rollback_window_s:
            see the module docstring (seconds of the caller's ``now_s``).
        validate: judges each complete upload before it is stored (module docstring).
    """

    _table = _SERVER_TABLE
    _idle = _Up.IDLE

    def __init__(self, *, sysid: int, compid: int, item_timeout_s: float = 0.25, silence_timeout_s: float = 5.0,
                 answer_repeats: int = 2, repeat_s: float = 0.1, rollback_window_s: float = 30.0,
                 max_item_timeout_s: float = 0.4, validate: Validator | None = None) -> None:
        for name, value in (("item_timeout_s", item_timeout_s), ("silence_timeout_s", silence_timeout_s),
                            ("repeat_s", repeat_s), ("rollback_window_s", rollback_window_s)):
            _positive(name, value)
        if not 0 <= answer_repeats <= 10:
            raise ValueError(f"answer_repeats must be 0..10, got {answer_repeats!r}")
        super().__init__(sysid, compid)
        self.item_timeout_s, self.silence_timeout_s = item_timeout_s, silence_timeout_s
        self.answer_repeats, self.repeat_s, self.rollback_window_s = answer_repeats, repeat_s, rollback_window_s
        self._store: dict[int, tuple[MissionItem, ...]] = {MISSION: (), FENCE: (), RALLY: ()}
        self._peer: _Peer = (0, 0)  # the uploader's (sysid, compid)
        self._type, self._count = MISSION, 0
        self._got: list[MissionItem] = []
        self._next_request_s = self._progress_s = 0.0
        self._done: _Stored | None = None
        self._repeats: dict[_Peer, tuple[MAVLinkMessage, float, int]] = {}  # peer -> (answer, when, left)
        self.rtt = RttEstimator()  # request -> item, first tries only (kept across uploads)
        self._wait = MissionTimeouts(item_s=item_timeout_s, max_item_s=max(max_item_timeout_s, item_timeout_s))
        self._asked_s: float | None = None
        self._last_seen_s = -1e9  # now_s of the last poll or handle
        self.validate = validate

    def items(self, mission_type: int = MISSION) -> tuple[MissionItem, ...]:
        """The stored items of ``mission_type`` (0 mission, 1 fence, 2 rally)."""
        return self._store.get(mission_type, ())

    def handle(self, frame: Frame, now_s: float) -> Output:
        self._last_seen_s = max(self._last_seen_s, now_s)
        if frame.name in self._inputs and self._accepts(frame):
            peer = self._to_peer(frame)
            self._repeats.pop(peer, None)  # the peer spoke again: it got our answer or asks anew
            if self._done is not None and self._done.peer == peer and frame.name not in _KEEPS_DONE:
                self._done = None
        return super().handle(frame, now_s)

    def poll(self, now_s: float) -> Output:
        if now_s - self._last_seen_s > STALL_S and self._state is _Up.RECEIVING:
            # neither polled nor fed for a while (a starved CPU): the item may be waiting, unread, in the
            # socket; let the caller read it before we call it lost (a needless re-request costs MAVSDK a try)
            self._next_request_s = max(self._next_request_s, now_s + STALL_S / 2)
        self._last_seen_s = now_s
        out = super().poll(now_s)
        for peer, (msg, when_s, left) in list(self._repeats.items()):
            if now_s >= when_s:
                out.messages.append(msg)
                if left > 1:
                    self._repeats[peer] = (msg, now_s + self.repeat_s, left - 1)
                else:
                    del self._repeats[peer]
        return out

    def _due(self, now_s: float) -> bool:
        return now_s >= min(self._next_request_s, self._progress_s + self.silence_timeout_s)

    def _to_peer(self, frame: Frame) -> _Peer:
        return frame.src_system, frame.src_component

    def _answer(self, out: Output, to: _Peer, msg: MAVLinkMessage, now_s: float) -> None:
        out.messages.append(msg)
        if self.answer_repeats:
            self._repeats[to] = (msg, now_s + self.repeat_s, self.answer_repeats)

    def _request(self, seq: int, now_s: float, fresh: bool = False) -> MAVLinkMessage:
        self._asked_s = now_s if fresh else None
        self._next_request_s = now_s + self.rtt.wait_s(self._wait)
        return mav.MAVLink_mission_request_int_message(*self._peer, seq, self._type)

    def _finish(self, out: Output, result: int, event: object, now_s: float) -> _Step:
        self._answer(out, self._peer, _ack(*self._peer, result, self._type), now_s)
        out.events.append(event)
        return _Step.END

    def _on_count(self, frame: Frame, now_s: float, out: Output) -> _Step:
        mission_type = frame.msg.mission_type
        if mission_type not in self._store:
            out.messages.append(_ack(*self._to_peer(frame), mav.MAV_MISSION_UNSUPPORTED, mission_type))
            return _Step.STAY
        self._peer, self._type, self._count = self._to_peer(frame), mission_type, frame.msg.count
        self._got, self._done, self._progress_s = [], None, now_s
        if self._count == 0:
            self._store[mission_type] = ()
            return self._finish(out, mav.MAV_MISSION_ACCEPTED, MissionUploaded(mission_type, ()), now_s)
        out.messages.append(self._request(0, now_s, fresh=True))
        return _Step.NEXT

    def _on_item(self, frame: Frame, now_s: float, out: Output) -> _Step:
        item = MissionItem.from_message(frame.msg)
        if self._to_peer(frame) != self._peer or item.mission_type != self._type:
            return _Step.STAY
        expected = len(self._got)
        if item.seq >= self._count:
            return self._finish(out, mav.MAV_MISSION_INVALID_SEQUENCE, MissionUploadFailed(
                self._type, f"item seq {item.seq} out of range 0..{self._count - 1}"), now_s)
        if item.seq < expected:  # duplicate: the timer re-requests if needed
            return _Step.STAY
        if item.seq > expected:  # out of order: ask again for the one we need
            out.messages.append(self._request(expected, now_s))
            return _Step.STAY
        self._got.append(item)
        self._progress_s = now_s
        if self._asked_s is not None:
            self.rtt.sample(now_s - self._asked_s)
        if len(self._got) < self._count:
            out.messages.append(self._request(len(self._got), now_s, fresh=True))
            return _Step.STAY
        refused = self.validate(self._type, tuple(self._got)) if self.validate is not None else None
        if refused is not None:
            log.warning("upload of mission type %d refused: %s", self._type, refused[1])
            return self._finish(out, refused[0], MissionUploadFailed(self._type, refused[1], True), now_s)
        self._done = _Stored(self._peer, self._type, self._count - 1, self._store[self._type], now_s)
        self._store[self._type] = tuple(self._got)
        return self._finish(out, mav.MAV_MISSION_ACCEPTED, MissionUploaded(self._type, tuple(self._got)), now_s)

    def _on_late_item(self, frame: Frame, now_s: float, out: Output) -> _Step:
        item, done, to = MissionItem.from_message(frame.msg), self._done, self._to_peer(frame)
        if done is not None and (done.peer, done.mission_type, done.last_seq) == (to, item.mission_type, item.seq):
            self._answer(out, to, _ack(*to, mav.MAV_MISSION_ACCEPTED, item.mission_type), now_s)
        return _Step.STAY

    def _on_late_cancel(self, frame: Frame, now_s: float, out: Output) -> _Step:
        done, msg = self._done, frame.msg
        if (done is None or msg.type != mav.MAV_MISSION_OPERATION_CANCELLED or done.peer != self._to_peer(frame)
                or done.mission_type != msg.mission_type or now_s - done.t_s > self.rollback_window_s):
            return _Step.STAY
        self._done = None
        self._store[done.mission_type] = done.previous
        log.warning("mission upload from %d/%d cancelled after it was stored: previous %d items restored",
                    *done.peer, len(done.previous))
        out.events.append(MissionUploaded(done.mission_type, done.previous, restored=True))
        return _Step.STAY

    def _on_cancel(self, frame: Frame, now_s: float, out: Output) -> _Step:
        if self._to_peer(frame) != self._peer or frame.msg.mission_type != self._type:
            return _Step.STAY
        out.events.append(MissionUploadFailed(self._type, f"uploader sent MISSION_ACK {frame.msg.type}"))
        return _Step.END

    def _on_timeout(self, arg: None, now_s: float, out: Output) -> _Step:
        expected = len(self._got)
        if now_s >= self._progress_s + self.silence_timeout_s:
            return self._finish(out, mav.MAV_MISSION_OPERATION_CANCELLED, MissionUploadFailed(
                self._type, f"item {expected} not received within {self.silence_timeout_s:g} s"), now_s)
        out.messages.append(self._request(expected, now_s))
        return _Step.STAY

    def _on_request_list(self, frame: Frame, now_s: float, out: Output) -> _Step:
        mission_type, to = frame.msg.mission_type, self._to_peer(frame)
        if mission_type not in self._store:
            out.messages.append(_ack(*to, mav.MAV_MISSION_UNSUPPORTED, mission_type))
        else:  # not repeated: a second COUNT restarts MAVSDK's download without clearing what it has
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
            self._answer(out, to, items[msg.seq].to_message(*to), now_s)
        else:
            self._answer(out, to, items[msg.seq]._to_legacy_message(*to), now_s)
        return _Step.STAY

    def _on_clear(self, frame: Frame, now_s: float, out: Output) -> _Step:
        mission_type, to = frame.msg.mission_type, self._to_peer(frame)
        types = list(self._store) if mission_type == mav.MAV_MISSION_TYPE_ALL else [mission_type]
        if not all(t in self._store for t in types):
            out.messages.append(_ack(*to, mav.MAV_MISSION_UNSUPPORTED, mission_type))
            return _Step.STAY
        self._done = None
        for t in types:
            self._store[t] = ()
            out.events.append(MissionCleared(t))
        self._answer(out, to, _ack(*to, mav.MAV_MISSION_ACCEPTED, mission_type), now_s)
        return _Step.STAY

    def _on_set_current(self, frame: Frame, now_s: float, out: Output) -> _Step:
        if 0 <= frame.msg.seq < len(self._store[MISSION]):
            out.events.append(MissionSetCurrent(frame.msg.seq))
        return _Step.STAY
