"""``gcs experiment``: the paper's Experiment I flown end to end over MAVLink (README "gcs experiment").

For each law: a seeded ``sim-vehicle`` (``--preset``, ``default`` unless given) on a free loopback port, the
client library (``gcs.client.Vehicle``) recording to ``<OUT>/<law>.mcap``, and the phases law → objective → arm →
takeoff → goto → settle → gust → land. Then every file is scored with the offline analysis (``gcs.analysis``), a
comparison table is printed, and ``--json`` / ``--plot`` are written.

* :mod:`gcs.experiment.cli` — ``register(sub)`` and ``run(args)`` (argument checks, outputs).
* :mod:`gcs.experiment.runner` — the vehicle process, the flight phases, the "settled" rule.
* :mod:`gcs.experiment.progress` — the progress display (rich on a TTY, one line per phase otherwise).
* :mod:`gcs.experiment.table` — scoring, the comparison table and the JSON document.
* :mod:`gcs.experiment.plots` — the Figure 12/13-style PNGs.

This package keeps its heavy imports inside functions so that ``gcs --help`` stays fast.
"""

from __future__ import annotations

from gcs.experiment.cli import register, run

__all__ = ["register", "run"]
