"""The ground-station side of the mission microservice (sans-IO): upload, download, clear.

Timers (``MissionTimeouts``, seconds of the caller's ``now_s``): the waiting side re-sends its last
message after ``RttEstimator.wait_s`` of silence (250 ms on a fast link, 4 round trips on a slow one):
MISSION_COUNT, MISSION_REQUEST_LIST, MISSION_CLEAR_ALL, the item request it waits on, or, once every
item is sent, the last item (the vehicle then repeats its ACK). Between upload items the vehicle drives
the re-requests. There is no retry count: an operation fails when the vehicle has not answered within
``first_answer_s``, or, once it has, after ``silence_s`` without progress. A failed or cancelled upload
or download sends MISSION_ACK(OPERATION_CANCELLED) ``cancel_copies`` times.
"""

from __future__ import annotations

from collections.abc import Sequence
from enum import Enum
from typing import Any

from link.codec import Frame
from link.dialect import MAVLinkMessage, mav
from link.errors import LocalProtocolError
from link.mission.items import (
    MISSION,
    TIMEOUT,
    MissionClearDone,
    MissionDownloadDone,
    MissionItem,
    MissionTimeout,
    MissionUploadDone,
)
from link.mission.machine import (
    MissionTimeouts,
    RttEstimator,
    _ack,
    _Machine,
    _Step,
)
from link.service import Output

#: s after an upload's ACK during which an ACCEPTED ACK may be a vehicle's repeat of it (MissionServer
#: repeats its final ACK twice, 0.1 s apart): a clear started meanwhile does not take one as its answer.
STALE_ACK_S = 0.5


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
        timeouts: the default ``MissionTimeouts`` (each operation may pass its own); see the module docstring.
    """

    _table = _CLIENT_TABLE
    _idle = _Op.IDLE

    def __init__(self, *, sysid: int, compid: int, target_system: int, target_component: int,
                 timeouts: MissionTimeouts | None = None) -> None:
        super().__init__(sysid, compid)
        self.target_system, self.target_component = target_system, target_component
        self.timeouts = timeouts or MissionTimeouts()
        self.rtt = RttEstimator()  # kept across operations: the link's round trip, measured
        self._t = self.timeouts
        self._type, self._count, self._sent_last, self._high = MISSION, 0, False, -1
        self._items: tuple[MissionItem, ...] = ()
        self._opening: MAVLinkMessage | None = None  # COUNT, REQUEST_LIST or CLEAR_ALL of the operation
        self._got: list[MissionItem] = []
        self._start_s = self._progress_s = self._next_send_s = 0.0
        self._answered = self._uploading = False
        self._upload_end_s = -1e9
        self._asked_s: float | None = None  # when the awaited message was sent, if sent once (else no sample)

    @property
    def busy(self) -> bool:
        """True while an operation runs (a new one raises ``LocalProtocolError``)."""
        return self._state is not _Op.IDLE

    @property
    def progress(self) -> tuple[int, int]:
        """(items transferred, items in the operation) of the running or last operation."""
        if self._uploading:
            return self._high + 1, len(self._items)
        return len(self._got), self._count

    @property
    def last_progress_s(self) -> float:
        """``now_s`` of the operation's last progress (its start before the vehicle answered)."""
        return self._progress_s

    def upload(self, items: Sequence[MissionItem], now_s: float, mission_type: int = MISSION, *,
               timeouts: MissionTimeouts | None = None) -> Output:
        """Start uploading ``items`` (seq 0..n-1, all of ``mission_type``): sends MISSION_COUNT."""
        return self._call("upload", (tuple(items), mission_type), now_s, timeouts)

    def download(self, now_s: float, mission_type: int = MISSION, *, timeouts: MissionTimeouts | None = None) -> Output:
        """Start downloading ``mission_type``: sends MISSION_REQUEST_LIST."""
        return self._call("download", mission_type, now_s, timeouts)

    def clear(self, now_s: float, mission_type: int = MISSION, *, timeouts: MissionTimeouts | None = None) -> Output:
        """Clear ``mission_type`` on the vehicle: sends MISSION_CLEAR_ALL."""
        return self._call("clear", mission_type, now_s, timeouts)

    def cancel(self, now_s: float) -> Output:
        """Abandon the running operation: MISSION_ACK(OPERATION_CANCELLED) for an upload or download (a
        clear is one message; nothing to cancel), and idle at once. Nothing when idle."""
        out = Output()
        if self.busy:
            if _OPERATION[self._state] != "clear":
                self._send_cancel(out)
            self._state = _Op.IDLE
        return out

    def _call(self, key: str, arg: Any, now_s: float, timeouts: MissionTimeouts | None) -> Output:
        if self.busy:
            raise LocalProtocolError(f"mission {key} while busy ({self._state.value})")
        self._t = timeouts or self.timeouts
        out = self._run(key, arg, now_s)
        assert out is not None  # every operation has an IDLE row
        return out

    def _due(self, now_s: float) -> bool:
        return now_s >= min(self._next_send_s, self._fail_s())

    def _fail_s(self) -> float:
        return self._progress_s + self._t.silence_s if self._answered else self._start_s + self._t.first_answer_s

    def _accepts(self, frame: Frame) -> bool:
        return (frame.src_system == self.target_system and self.target_component in (0, frame.src_component)
                and super()._accepts(frame) and frame.msg.mission_type == self._type)

    def _heard(self, now_s: float, progress: bool) -> None:
        """The vehicle answered: with ``progress`` it is the answer we waited for (a round-trip sample if
        what it answers was sent once), else a repeat or a re-request."""
        if progress and self._asked_s is not None:
            self.rtt.sample(now_s - self._asked_s)
        self._asked_s = None
        self._answered = True
        if progress:
            self._progress_s = now_s
        self._next_send_s = now_s + self.rtt.wait_s(self._t)

    def _sent(self, now_s: float, fresh: bool) -> None:
        self._asked_s = now_s if fresh else None
        self._next_send_s = now_s + self.rtt.wait_s(self._t)

    def _request(self, seq: int) -> MAVLinkMessage:
        return mav.MAVLink_mission_request_int_message(self.target_system, self.target_component, seq,
                                                       self._type)

    def _start_upload(self, arg: tuple[tuple[MissionItem, ...], int], now_s: float, out: Output) -> _Step:
        items, mission_type = arg
        for i, item in enumerate(items):
            if item.seq != i or item.mission_type != mission_type:
                raise LocalProtocolError(f"item {i} has seq {item.seq} and mission_type {item.mission_type};"
                                         f" expected seq {i} and mission_type {mission_type}")
        self._items, self._sent_last, self._high, self._uploading = items, False, -1, True
        return self._open(mission_type, now_s, out, mav.MAVLink_mission_count_message(
            self.target_system, self.target_component, len(items), mission_type))

    def _start_download(self, mission_type: int, now_s: float, out: Output) -> _Step:
        self._count, self._got, self._uploading = 0, [], False
        return self._open(mission_type, now_s, out, mav.MAVLink_mission_request_list_message(
            self.target_system, self.target_component, mission_type))

    def _start_clear(self, mission_type: int, now_s: float, out: Output) -> _Step:
        self._count, self._got, self._uploading = 0, [], False
        return self._open(mission_type, now_s, out, mav.MAVLink_mission_clear_all_message(
            self.target_system, self.target_component, mission_type))

    def _open(self, mission_type: int, now_s: float, out: Output, opening: MAVLinkMessage) -> _Step:
        self._type, self._opening = mission_type, opening
        self._start_s = self._progress_s = now_s
        self._answered = False
        self._sent(now_s, fresh=True)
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
        fresh = seq > self._high
        self._heard(now_s, progress=fresh)
        self._high = max(self._high, seq)
        self._sent_last = self._sent_last or seq == len(self._items) - 1
        out.messages.append(self._item_msg(seq, legacy=frame.name == "MISSION_REQUEST"))
        self._sent(now_s, fresh=fresh)
        return _Step.NEXT

    def _on_upload_ack(self, frame: Frame, now_s: float, out: Output) -> _Step:
        if frame.msg.type == mav.MAV_MISSION_ACCEPTED and self._items and not self._sent_last:
            return _Step.STAY  # an ACCEPTED before our last item: a late repeat of an earlier transaction
        out.events.append(MissionUploadDone(self._type, frame.msg.type))
        self._upload_end_s = now_s
        return _Step.END

    def _on_count(self, frame: Frame, now_s: float, out: Output) -> _Step:
        self._count = frame.msg.count
        self._heard(now_s, progress=True)
        if self._count == 0:
            return self._download_done(out)
        out.messages.append(self._request(0))
        self._sent(now_s, fresh=True)
        return _Step.NEXT

    def _on_item(self, frame: Frame, now_s: float, out: Output) -> _Step:
        item, expected = MissionItem.from_message(frame.msg), len(self._got)
        if item.seq < expected or item.seq >= self._count:  # duplicate or nonsense
            return _Step.STAY
        if item.seq > expected:  # out of order: ask again for the one we need
            out.messages.append(self._request(expected))
            self._sent(now_s, fresh=False)
            return _Step.STAY
        self._got.append(item)
        self._heard(now_s, progress=True)
        if len(self._got) == self._count:
            return self._download_done(out)
        out.messages.append(self._request(len(self._got)))
        self._sent(now_s, fresh=True)
        return _Step.STAY

    def _download_done(self, out: Output) -> _Step:
        out.messages.append(_ack(self.target_system, self.target_component, mav.MAV_MISSION_ACCEPTED,
                                 self._type))
        out.events.append(MissionDownloadDone(self._type, tuple(self._got)))
        return _Step.END

    def _on_download_ack(self, frame: Frame, now_s: float, out: Output) -> _Step:
        if frame.msg.type == mav.MAV_MISSION_ACCEPTED:  # a download ends with our ACK: a late upload repeat
            return _Step.STAY
        out.events.append(MissionDownloadDone(self._type, (), frame.msg.type))
        return _Step.END

    def _on_clear_ack(self, frame: Frame, now_s: float, out: Output) -> _Step:
        if frame.msg.type == mav.MAV_MISSION_ACCEPTED and now_s - self._upload_end_s < STALE_ACK_S:
            return _Step.STAY  # maybe the upload's repeated ACK; our CLEAR_ALL re-send gets a fresh one
        out.events.append(MissionClearDone(self._type, frame.msg.type))
        return _Step.END

    def _on_timeout(self, arg: None, now_s: float, out: Output) -> _Step:
        if now_s >= self._fail_s():
            return self._time_out(now_s, out)
        if self._state is _Op.DL_ITEMS:
            out.messages.append(self._request(len(self._got)))
        elif self._state is not _Op.UP_ITEMS and self._opening is not None:  # COUNT, LIST or CLEAR_ALL
            out.messages.append(self._opening)
        elif self._sent_last:  # waiting for the ACK: it may be lost, and the last item re-triggers it
            out.messages.append(self._item_msg(len(self._items) - 1, legacy=False))
        self._sent(now_s, fresh=False)  # (between items the vehicle drives the re-requests)
        return _Step.STAY

    def _time_out(self, now_s: float, out: Output) -> _Step:
        operation = _OPERATION[self._state]
        if not self._answered:
            reason = f"no answer within {self._t.first_answer_s:g} s"
        elif operation == "upload" and self._sent_last:
            reason = f"no MISSION_ACK within {self._t.silence_s:g} s of the last item"
        else:
            done, total = self.progress
            reason = f"no progress for {self._t.silence_s:g} s after {done} of {total} items"
        if operation != "clear":  # tell the vehicle to drop (or, if it already stored, undo) the transaction
            self._send_cancel(out)
            reason += "; cancelled on the vehicle"
        out.events.append(MissionTimeout(self._type, operation, reason))
        return _Step.END

    def _send_cancel(self, out: Output) -> None:
        msg = _ack(self.target_system, self.target_component, mav.MAV_MISSION_OPERATION_CANCELLED, self._type)
        out.messages.extend([msg] * self._t.cancel_copies)
