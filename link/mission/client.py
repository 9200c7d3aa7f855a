"""The ground-station side of the mission microservice (sans-IO): upload, download, clear."""

from __future__ import annotations

from collections.abc import Sequence
from enum import Enum
from typing import Any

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
    _ack,
    _Machine,
    _Step,
    _Timer,
)

from link.codec import Frame
from link.dialect import MAVLinkMessage, mav
from link.errors import LocalProtocolError
from link.service import Output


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
