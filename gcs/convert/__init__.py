"""tlog (MAVProxy / QGroundControl / Mission Planner telemetry log) <-> MCAP in our layout (``gcs.recorder``),
and PX4 ULog -> MCAP.

Modules: :mod:`gcs.convert.tlog` (tlog records, resync), :mod:`gcs.convert.mcap_raw` (``/mavlink/raw`` of
finished and truncated files), :mod:`gcs.convert.core` (the two conversions), :mod:`gcs.convert.cli`
(``gcs convert IN OUT``), :mod:`gcs.convert.ulog` and :mod:`gcs.convert.ulog_read` (PX4 ULog:
pyulog reads it).
"""

#: The ground station's source system in a tlog (MAVProxy, QGroundControl, Mission Planner, gcs).
DEFAULT_GCS_SYSID = 255
