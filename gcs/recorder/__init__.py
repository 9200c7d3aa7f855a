"""MCAP recording of a ground-station session (layout and clocks: docs/architecture.md, "Ground station").

* :mod:`gcs.recorder.writer` — :class:`Recorder` and the raw-frame encoding.
* :mod:`gcs.recorder.schemas` — JSON Schemas generated from pymavlink's field definitions.
* :mod:`gcs.recorder.foxglove` — Foxglove LocationFix / FrameTransform / PoseInFrame.
* :mod:`gcs.recorder.reader` — reading finished and truncated files into numpy columns.
"""

from __future__ import annotations

from gcs.recorder.reader import RecordingReadError, columns, raw_frames, read_topics
from gcs.recorder.writer import Recorder, RecorderClosedError, RecorderError

__all__ = ["Recorder", "RecorderClosedError", "RecorderError", "RecordingReadError", "columns", "raw_frames",
           "read_topics"]
