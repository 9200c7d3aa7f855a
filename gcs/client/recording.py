"""The client's recorder hook: what it needs of ``gcs.recorder.Recorder`` and how it calls it.

``RecordHook`` is the one collaborator the link and the services share for recording: a recorder that
fails (closed under us by another thread, disk full) is logged once and never stops the link.
"""

from __future__ import annotations

import functools
import logging
import time
from collections.abc import Callable
from typing import Any, Protocol

from link.codec import Frame
from link.dialect import MAVLinkMessage

log = logging.getLogger(__name__)

#: ``record_event(kind, data)``: what a service is given to write ``/gcs/events``.
RecordEvent = Callable[[str, dict[str, Any]], None]


class RecorderLike(Protocol):
    """What the client needs of ``gcs.recorder.Recorder`` (a protocol: the client does not import it)."""

    def record_rx(self, frame: Frame, log_time_ns: int, publish_time_ns: int | None = None, *,
                  verdict: str | None = None) -> None: ...
    def record_tx(self, msg: MAVLinkMessage, raw: bytes, log_time_ns: int) -> None: ...
    def record_raw(self, direction: str, raw: bytes, log_time_ns: int, *, verdict: str | None = None,
                   refused: bool = False) -> None: ...
    def event(self, kind: str, data: dict[str, Any], log_time_ns: int) -> None: ...
    def maybe_flush(self, log_time_ns: int) -> None: ...


class RecordHook:
    """Holds the recorder in use (None: not recording); every write goes through ``_call``."""

    def __init__(self, recorder: RecorderLike | None = None) -> None:
        self._recorder = recorder
        self._failed = False  # a recorder error was logged (once per recorder)

    @property
    def recorder(self) -> RecorderLike | None:
        return self._recorder

    @recorder.setter
    def recorder(self, recorder: RecorderLike | None) -> None:
        self._recorder = recorder
        self._failed = False

    def rx(self, frame: Frame, log_time_ns: int, verdict: str | None = None) -> None:
        """A received frame and its live signing verdict (None: not verified, we have no key)."""
        rec = self._recorder
        if rec is not None:
            if verdict is None:  # the common case without a key: no partial on the hot path
                self._call(rec.record_rx, frame, log_time_ns)
            else:
                self._call(functools.partial(rec.record_rx, verdict=verdict), frame, log_time_ns)

    def rx_raw(self, raw: bytes, log_time_ns: int, verdict: str | None = None, *, refused: bool = False) -> None:
        """A received frame of a message id the dialect does not know, or (``refused``) one the signing policy
        refused: ``/mavlink/raw`` only, with its verdict."""
        rec = self._recorder
        if rec is not None:
            if verdict is None and not refused:
                self._call(rec.record_raw, "rx", raw, log_time_ns)
            else:
                self._call(functools.partial(rec.record_raw, verdict=verdict, refused=refused), "rx", raw,
                           log_time_ns)

    def tx(self, msg: MAVLinkMessage, raw: bytes) -> None:
        rec = self._recorder
        if rec is not None:
            self._call(rec.record_tx, msg, raw, time.time_ns())

    def event(self, kind: str, data: dict[str, Any]) -> None:
        """Write an entry to ``/gcs/events`` when recording."""
        rec = self._recorder
        if rec is not None:
            self._call(rec.event, kind, data, time.time_ns())

    def flush(self) -> None:
        rec = self._recorder
        if rec is not None:
            self._call(rec.maybe_flush, time.time_ns())

    def _call(self, write: Callable[..., None], *args: Any) -> None:
        try:
            write(*args)
        except Exception as exc:
            if not self._failed:
                self._failed = True
                log.warning("recording failed (link goes on): %s: %s", type(exc).__name__, exc)
