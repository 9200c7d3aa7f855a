"""The hover score of a recording: ``controllers.metrics.hover_score`` on the vehicle time base
(docs/architecture.md, "Hover score"); this module only picks its inputs from the log.

Objective: the one given, else the last ``{"kind": "objective", "data": {"enu_m": [e, n, u]}}`` in
``/gcs/events``, else (1, 1, 1) m ENU. Window: the one given (vehicle s), else the gust window that
``controllers.metrics.gust_window`` finds from WIND_COV's horizontal speed, else the whole record.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from controllers.metrics import HoverScore, MetricsError, hover_score
from gcs.analysis.errors import AnalysisError, WindowError
from gcs.analysis.load import Flight, wind_columns
from gcs.recorder.writer import EVENTS_TOPIC

DEFAULT_OBJECTIVE_ENU_M = (1.0, 1.0, 1.0)


def recorded_objective(flight: Flight) -> tuple[float, float, float] | None:
    """The last objective point (ENU m) recorded in ``/gcs/events``, or None."""
    found: tuple[float, float, float] | None = None
    for _log, _pub, obj in flight.topics.get(EVENTS_TOPIC, ()):
        if obj.get("kind") != "objective":
            continue
        enu = obj.get("data", {}).get("enu_m")
        if isinstance(enu, list) and len(enu) == 3 and all(isinstance(v, int | float) for v in enu):
            found = (float(enu[0]), float(enu[1]), float(enu[2]))
    return found


def check_window(flight: Flight, window_s: Sequence[float]) -> tuple[float, float]:
    """A ``--window`` (vehicle s) that must be finite, ordered and overlap the position record.

    Raises:
        WindowError: otherwise (the message says why, with the flight's span).
    """
    t0, t1 = float(window_s[0]), float(window_s[1])
    if not (math.isfinite(t0) and math.isfinite(t1) and t0 < t1):
        raise WindowError(f"window {t0:g}:{t1:g} s must have finite T0 < T1")
    first, last = flight.span_s
    if t1 < first or t0 > last:
        raise WindowError(f"window {t0:g}:{t1:g} s lies outside the flight ({first:.2f}:{last:.2f} s vehicle "
                          f"time) of {flight.path}")
    return t0, t1


def score(flight: Flight, *, objective_enu_m: Sequence[float] | None = None,
          window_s: Sequence[float] | None = None) -> HoverScore:
    """The hover score of a flight (objective and window as in the module docstring).

    Raises:
        WindowError: a given window outside the flight. AnalysisError: nothing to score (all NaN).
    """
    obj = objective_enu_m if objective_enu_m is not None else recorded_objective(flight)
    obj = DEFAULT_OBJECTIVE_ENU_M if obj is None else obj
    point = (float(obj[0]), float(obj[1]), float(obj[2]))
    try:
        if window_s is not None:
            return hover_score(flight.pos_t_s, flight.pos_enu_m, point, window_s=check_window(flight, window_s))
        wind = wind_columns(flight)
        return hover_score(flight.pos_t_s, flight.pos_enu_m, point, wind_t_s=None if wind is None else wind[0],
                           wind_h_speed_m_s=None if wind is None else wind[1])
    except MetricsError as exc:
        raise AnalysisError(f"{flight.path}: {exc}") from exc
