"""Offline analysis of MCAP flight logs (``gcs analyse``; README "gcs analyse", docs/architecture.md "Hover
score").

* :mod:`gcs.analysis.load` — a recording as numpy columns on the vehicle time base (:class:`Flight`).
* :mod:`gcs.analysis.hover` — objective and window from the log, ``controllers.metrics.hover_score``.
* :mod:`gcs.analysis.controller` — chattering index and sliding slopes from the ``CTL`` array.
* :mod:`gcs.analysis.tracking` — distance to the active mission leg, per leg.
* :mod:`gcs.analysis.link` — loss, bursts and silences per source (``link.loss``: sequence + time), rates.
* :mod:`gcs.analysis.clock` — restarts vs bogus samples of the vehicle clock; :mod:`gcs.analysis.validate` — the
  per-message check that skips malformed messages.
* :mod:`gcs.analysis.summary` — duration, mode timeline, events.
* :mod:`gcs.analysis.segments` — the control-law segments of a flight, each scored; :mod:`gcs.analysis.compare` —
  the laws compared over the segments of all files.
* :mod:`gcs.analysis.report` — :class:`FileReport` (``to_dict()`` = one JSON ``files`` element), text.
* :mod:`gcs.analysis.plots` — PNGs (matplotlib, Agg); :mod:`gcs.analysis.plots_law` — attitude set-point, U PSD.
  :mod:`gcs.analysis.cli` — the subcommand.
* Many files on Dask: :mod:`gcs.analysis.fleet` (the task, the summary rows, the per-law table),
  :mod:`gcs.analysis.cluster` (LocalCluster or ``--scheduler``), :mod:`gcs.analysis.fleet_cli` (the command).

Public API: :func:`analyse_file`, :func:`score_hover`, :class:`FileReport`, :func:`load_flight`,
:func:`analyse_flight`, the errors.
"""

from __future__ import annotations

from gcs.analysis.errors import AnalysisError, NoPositionError, ObjectiveError, WindowError
from gcs.analysis.load import Flight, load_flight
from gcs.analysis.report import FileReport, analyse_file, analyse_flight, render_text, score_hover

__all__ = ["AnalysisError", "FileReport", "Flight", "NoPositionError", "ObjectiveError", "WindowError",
           "analyse_file", "analyse_flight", "load_flight", "render_text", "score_hover"]
