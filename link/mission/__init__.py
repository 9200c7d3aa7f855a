"""MAVLink mission microservice, sans-IO: ``MissionServer`` (vehicle) and ``MissionClient`` (GCS).

Both sides are fed decoded ``Frame``s with ``handle(frame, now_s)`` and woken with ``poll(now_s)``;
both return ``link.service.Output``. One transaction runs at a time on each side, and every state
transition is a row of the side's table (``_SERVER_TABLE``, ``_CLIENT_TABLE``): ``(state, input) ->
(handler, next state)``. A handler answers ``_Step.STAY`` (ignored, duplicate or retried),
``_Step.NEXT`` (go to the row's next state) or ``_Step.END`` (back to idle). Inputs are message names,
the client's calls ("upload", "download", "clear") and ``TIMEOUT`` from ``poll``.

The protocol (https://mavlink.io/en/services/mission.html and docs/clients.md §3D):
upload is COUNT -> REQUEST_INT(0..n-1) / ITEM_INT -> ACK, driven by the receiver; download is
REQUEST_LIST -> COUNT -> REQUEST_INT / ITEM_INT -> ACK, driven by the client; clear is CLEAR_ALL ->
ACK. Legacy MISSION_REQUEST is answered with legacy MISSION_ITEM (as the spec, PX4 and ArduPilot do:
a client that asks with MISSION_REQUEST waits for MISSION_ITEM), and legacy MISSION_ITEM is accepted.

Loss handling and timers: the client's are in ``link.mission.client`` (``MissionTimeouts``: re-sends
after 250 ms or 4 measured round trips, no retry count, failure after 2.5 s without a first answer or 5 s
without progress, a failed or cancelled transfer cancelled on the wire); the server's in
``link.mission.server`` (re-requests every 250 ms until 5 s of silence, as PX4; answers a client cannot
ask for again are repeated; an upload cancelled after it was stored is undone).
"""

from __future__ import annotations

from link.mission.client import (
    MissionClient,
)
from link.mission.items import (
    FENCE,
    MISSION,
    RALLY,
    TIMEOUT,
    MissionClearDone,
    MissionCleared,
    MissionDownloadDone,
    MissionItem,
    MissionSetCurrent,
    MissionTimeout,
    MissionUploadDone,
    MissionUploaded,
    MissionUploadFailed,
)
from link.mission.machine import (
    MissionTimeouts,
    RttEstimator,
)
from link.mission.server import (
    MissionServer,
)

__all__ = [
    "FENCE",
    "MISSION",
    "RALLY",
    "MissionClearDone",
    "MissionCleared",
    "MissionClient",
    "MissionDownloadDone",
    "MissionItem",
    "MissionServer",
    "MissionSetCurrent",
    "MissionTimeout",
    "MissionTimeouts",
    "MissionUploadDone",
    "MissionUploadFailed",
    "MissionUploaded",
    "RttEstimator",
    "TIMEOUT",
]
