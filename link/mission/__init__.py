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
    "MissionUploadDone",
    "MissionUploadFailed",
    "MissionUploaded",
    "TIMEOUT",
]
