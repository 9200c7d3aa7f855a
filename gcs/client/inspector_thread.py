"""``ThreadedInspector``: a ``ThreadedVehicle``'s ``MessageInspector`` seen from the user interface's thread.

The inspector lives on the link thread and is fed there, frame by frame, with no lock. The UI never reads it
directly: while the UI keeps asking (``snapshot()`` within the last ``IDLE_S``), the link thread builds an
``InspectorSnapshot`` every ``PUBLISH_PERIOD_S`` (sooner when what is asked changes) and publishes it with one
reference store, as ``ThreadedVehicle`` publishes ``state``; ``snapshot()`` returns the latest one at once, so
a slow redraw never waits for the link and the link never waits for a redraw. Picking a field
(``watch``/``unwatch``) is scheduled onto the link loop. Nobody asking costs the link thread nothing beyond a
check every ``POLL_S``.
"""

from __future__ import annotations

import asyncio
import contextlib
import math
import time

from gcs.client.inspector import DEFAULT_SPAN_S, MAX_SERIES, FieldKey, InspectorSnapshot, MessageInspector, MessageKey

#: s between two published snapshots while the UI asks.
PUBLISH_PERIOD_S = 0.2
#: s between two checks of the link thread's publisher.
POLL_S = 0.05
#: s without a ``snapshot()`` call after which no more are made.
IDLE_S = 2.0


class ThreadedInspector:
    """``tv.inspector``: ``snapshot(detail=..., span_s=...)``, ``watch(key)``, ``unwatch(key)`` from any thread."""

    def __init__(self, loop: asyncio.AbstractEventLoop, inspector: MessageInspector) -> None:
        self._loop = loop
        self._inspector = inspector
        self._published = InspectorSnapshot(now_s=0.0)
        self._request: tuple[MessageKey | None, float, int] = (None, DEFAULT_SPAN_S, 60)  # replaced whole
        self._asked_s = -math.inf  # time.monotonic() of the last snapshot() call
        self._changes = 0  # bumped by each request change and each watch / unwatch

    async def publish(self) -> None:
        """The link loop's publisher (``ThreadedVehicle`` runs it until it closes)."""
        last_s, seen = -math.inf, -1
        while True:
            now = time.monotonic()
            if now - self._asked_s < IDLE_S and (now - last_s >= PUBLISH_PERIOD_S or seen != self._changes):
                seen = self._changes
                detail, span_s, width = self._request
                self._published = self._inspector.snapshot(detail=detail, span_s=span_s, summary_width=width)
                last_s = now
            await asyncio.sleep(POLL_S)

    def snapshot(self, *, detail: MessageKey | None = None, span_s: float = DEFAULT_SPAN_S,
                 summary_width: int = 60) -> InspectorSnapshot:
        """The latest published snapshot (empty before the first, which follows within POLL_S); it may still be
        of an earlier ``detail`` (see its ``detail``)."""
        request = (detail, span_s, summary_width)
        if request != self._request:
            self._request = request
            self._changes += 1
        self._asked_s = time.monotonic()
        return self._published

    def watch(self, key: FieldKey) -> bool:
        """Pick ``key`` for a live series (on the link loop); False when MAX_SERIES are picked already."""
        picked = {s.key for s in self._published.series}
        if key not in picked and len(picked) >= MAX_SERIES:
            return False
        self._call(self._inspector.watch, key)
        return True

    def unwatch(self, key: FieldKey) -> None:
        self._call(self._inspector.unwatch, key)

    def _call(self, fn: object, key: FieldKey) -> None:
        def run() -> None:
            fn(key)  # type: ignore[operator]
            self._changes += 1
        with contextlib.suppress(RuntimeError):  # the link loop is closed: nothing to pick any more
            self._loop.call_soon_threadsafe(run)
