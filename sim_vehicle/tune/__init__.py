"""Held-out gain tuning (``sim-vehicle tune``): Optuna proposes gain multipliers for one law, each trial a
campaign on training seeds (``sim_vehicle.campaign``); the best feasible gains and the start are flown on
held-out seeds.

``run_tune(TuneConfig(law="astrl"), client)`` tunes (``client=None``: in this process); ``write_outputs``
writes ``preset.json`` and ``report.json``.
"""

from sim_vehicle.tune.report import build_report, format_table, preset_contents, write_outputs
from sim_vehicle.tune.space import GROUPS, MULTIPLIER_RANGE, Group, TuneError, search_groups
from sim_vehicle.tune.tuner import TrialRecord, TuneConfig, TuneResult, run_tune

__all__ = ["GROUPS", "MULTIPLIER_RANGE", "Group", "TrialRecord", "TuneConfig", "TuneError", "TuneResult",
           "build_report", "format_table", "preset_contents", "run_tune", "search_groups", "write_outputs"]
