"""Files users exchange with other ground stations: parameters and plans (pure functions, no I/O but files).

* Parameters (``params_file``): QGroundControl's ``.params`` and MAVProxy's ``NAME VALUE`` files, autodetected
  on reading; ``params_ops``: diff (file vs vehicle, file vs file) and load onto a vehicle with a result per
  parameter.
* Plans (``plan``, ``plan_json``, ``wpl``): QGroundControl's ``.plan`` (mission, geofence, rally points) and
  ``QGC WPL 110``, to and from ``link.mission.MissionItem`` lists.
* ``formats``: the extension -> format table. Every reader raises ``FileFormatError`` (``PATH:LINE: reason``).
"""

from __future__ import annotations

from gcs.files.errors import FileFormatError
from gcs.files.formats import (
    PARAM_EXTENSIONS,
    PLAN_EXTENSIONS,
    format_plan,
    lost_in,
    param_format_for,
    parse_any_plan,
    plan_format_for,
    read_any_plan,
)
from gcs.files.params_file import ParamEntry, ParamFile, format_params, parse_params, read_params, write_params
from gcs.files.plan import Plan

__all__ = ["PARAM_EXTENSIONS", "PLAN_EXTENSIONS", "FileFormatError", "ParamEntry", "ParamFile", "Plan",
           "format_params", "format_plan", "lost_in", "param_format_for", "parse_any_plan", "parse_params",
           "plan_format_for", "read_any_plan", "read_params", "write_params"]
