"""``run_tune``: Optuna's TPE sampler proposes gain multipliers for one law; each trial is a campaign on the
training seeds (``sim_vehicle.campaign``, on Dask or in this process); the best feasible trial is then flown,
with the start, on the held-out test seeds.

Deterministic: the sampler has a fixed seed, trials run one after another (each is parallel over its seeds)
and a campaign's rows are the same wherever they are flown, so the same configuration gives the same trials,
the same gains and the same figures.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from controllers.errors import ControllerError
from controllers.params import LAW_NAMES, ControlParams
from sim_vehicle.campaign.runner import Row
from sim_vehicle.campaign.spec import AIRFRAME_NAMES, CampaignError
from sim_vehicle.presets import load_tunings
from sim_vehicle.tune.objective import INVALID, Flyer, Score, score
from sim_vehicle.tune.space import MULTIPLIER_RANGE, Group, TuneError, apply_multipliers, search_groups, with_same_c

log = logging.getLogger(__name__)

#: The scenarios tune accepts: the constraint (time on a limit over the hover window) is Experiment I's.
TUNE_SCENARIOS: tuple[str, ...] = ("exp1",)


@dataclass(frozen=True, kw_only=True)
class TuneConfig:
    """What to tune (the CLI's options; see the README's "sim-vehicle tune").

    Attributes:
        law: the law tuned (``csmc``, ``tsta``, ``astrl``, ``pid``).
        scenario: ``exp1``.
        airframe: ``mambo`` or ``iris`` (the Mambo-frame gains rescaled by the campaign).
        train_seeds, test_seeds: half-open seed ranges (A, B), which must not overlap.
        trials: how many trials (trial 0 is the start).
        start: a preset name or a preset file; the gains trial 0 flies and the laws not tuned keep.
        duration_s: run length, None for the scenario's.
        same_c: CSMC only: its attitude slopes c[3..5] fixed to the start's ASTRL ones, not searched.
        seed: the TPE sampler's seed.
    """

    law: str
    scenario: str = "exp1"
    airframe: str = "mambo"
    train_seeds: tuple[int, int] = (0, 32)
    test_seeds: tuple[int, int] = (1000, 1032)
    trials: int = 40
    start: str = "default"
    duration_s: float | None = None
    same_c: bool = False
    seed: int = 0

    def validate(self) -> TuneConfig:
        """Check everything before anything flies; raises ``TuneError`` (or ``PresetError``) with one line."""
        if self.law not in LAW_NAMES:
            raise TuneError(f"unknown law {self.law!r}; choose from {', '.join(LAW_NAMES)}")
        if self.scenario not in TUNE_SCENARIOS:
            raise TuneError(f"tune supports --scenario {', '.join(TUNE_SCENARIOS)} only (its constraint, time "
                            f"on an input limit over the hover window, is Experiment I's), not {self.scenario!r}")
        if self.airframe not in AIRFRAME_NAMES:
            raise TuneError(f"unknown airframe {self.airframe!r}; choose from {', '.join(AIRFRAME_NAMES)}")
        for name, (a, b) in (("train", self.train_seeds), ("test", self.test_seeds)):
            if not 0 <= a < b:
                raise TuneError(f"empty {name} seed range {a}:{b}; give A:B with 0 <= A < B (half-open)")
        (a, b), (c, d) = self.train_seeds, self.test_seeds
        if a < d and c < b:
            raise TuneError(f"train seeds {a}:{b} and test seeds {c}:{d} overlap; the test seeds must be held out")
        if self.trials < 1:
            raise TuneError(f"trials must be >= 1, got {self.trials}")
        if self.seed < 0:
            raise TuneError(f"seed must be >= 0, got {self.seed}")
        if self.duration_s is not None and not (math.isfinite(self.duration_s) and self.duration_s > 0.0):
            raise TuneError(f"duration must be a positive number of seconds, got {self.duration_s}")
        search_groups(self.law, same_c=self.same_c)
        self.start_gains()  # the preset (name or file) must be readable for every law
        return self

    def start_gains(self) -> dict[str, ControlParams]:
        """The start preset's Mambo-frame gains of every law."""
        return load_tunings(self.start)


@dataclass(frozen=True)
class TrialRecord:
    """One finished trial: its number, multipliers, gains (None when ControlParams rejected them) and score."""

    number: int
    multipliers: dict[str, float]
    gains: ControlParams | None
    score: Score

    def to_json(self) -> dict[str, Any]:
        s = self.score
        return {"number": self.number, "params": dict(self.multipliers), "train_rms_3d_m": s.mean_rms_3d_m,
                "feasible": s.feasible, "max_on_limit_fraction": s.max_on_limit_fraction}


@dataclass(frozen=True)
class TuneResult:
    """What ``run_tune`` found.

    Attributes:
        config: the configuration.
        groups: the searched groups.
        start: the start preset's gains of every law (Mambo frame).
        trials: the finished trials, in order.
        best: the feasible trial with the lowest training mean (ties: the earlier), None if none is feasible.
        tuned: the tuned law's gains: the best trial's, else the start's.
        rows: (gains label, seeds) -> campaign rows, for the report's start/tuned figures; a figure not
            flown (after Ctrl+C) is missing.
        interrupted: Ctrl+C stopped it before the end.
    """

    config: TuneConfig
    groups: tuple[Group, ...]
    start: dict[str, ControlParams]
    trials: list[TrialRecord]
    best: TrialRecord | None
    tuned: ControlParams
    rows: dict[tuple[str, str], list[Row]] = field(default_factory=dict)
    interrupted: bool = False


#: Called after every trial with (the trial, the trials asked for, the best trial so far).
TrialProgress = Callable[[TrialRecord, int, TrialRecord | None], None]


def _best(trials: list[TrialRecord]) -> TrialRecord | None:
    feasible = [t for t in trials if t.score.feasible]
    return min(feasible, key=lambda t: (t.score.mean_rms_3d_m, t.number)) if feasible else None


def _trial(study: Any, number: int, base: ControlParams, groups: tuple[Group, ...], flyer: Flyer,
           seeds: tuple[int, int]) -> TrialRecord | None:
    """Ask, fly and tell one trial; None when Ctrl+C interrupted its campaign."""
    lo, hi = MULTIPLIER_RANGE
    trial = study.ask()
    multipliers = {g.name: float(trial.suggest_float(g.name, lo, hi, log=True)) for g in groups}
    gains: ControlParams | None
    try:
        gains = apply_multipliers(base, groups, multipliers)
    except (ControllerError, CampaignError) as exc:  # an invalid proposal is an infeasible trial
        log.info("trial %d: gains rejected: %s", number, exc)
        gains, s = None, INVALID
    else:
        result = flyer.fly(gains, seeds)
        if result.interrupted:
            return None
        s = score(result.rows)
    for key, value in s.constraints().items():
        trial.set_constraint(key, value)
    study.tell(trial, s.mean_rms_3d_m if s.mean_rms_3d_m is not None else math.inf)
    return TrialRecord(number, multipliers, gains, s)


def run_tune(config: TuneConfig, client: Any = None, *, numba_threads: int | None = None,
             progress: TrialProgress | None = None) -> TuneResult:
    """Tune ``config.law``: ``config.trials`` trials on the training seeds, then the start and the tuned gains
    on the test seeds. ``client``: a ``distributed.Client``, or None to fly in this process. Ctrl+C
    (KeyboardInterrupt) stops after cancelling the running campaign; the result holds the trials done,
    ``interrupted=True``, and nothing more is flown."""
    import optuna

    config.validate()
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    groups = search_groups(config.law, same_c=config.same_c)
    start = config.start_gains()
    base = with_same_c(start["csmc"], start["astrl"]) if config.same_c else start[config.law]
    flyer = Flyer(scenario=config.scenario, law=config.law, airframe=config.airframe,
                  duration_s=config.duration_s, client=client, numba_threads=numba_threads)
    study = optuna.create_study(direction="minimize", sampler=optuna.samplers.TPESampler(seed=config.seed))
    study.enqueue_trial({g.name: 1.0 for g in groups})  # trial 0: the start
    trials: list[TrialRecord] = []
    interrupted = False
    try:
        for number in range(config.trials):
            rec = _trial(study, number, base, groups, flyer, config.train_seeds)
            if rec is None:
                interrupted = True
                break
            trials.append(rec)
            if progress is not None:
                progress(rec, config.trials, _best(trials))
    except KeyboardInterrupt:
        interrupted = True
    best = _best(trials)
    tuned = best.gains if best is not None and best.gains is not None else start[config.law]
    rows: dict[tuple[str, str], list[Row]] = {}
    for label, gains in (("start", start[config.law]), ("tuned", tuned)):
        for part, seeds in (("train", config.train_seeds), ("test", config.test_seeds)):
            got = flyer.cached(gains, seeds)
            if got is None and not interrupted:
                try:
                    result = flyer.fly(gains, seeds)
                except KeyboardInterrupt:
                    interrupted = True
                    continue
                interrupted = result.interrupted
                got = None if interrupted else result.rows
            if got is not None:
                rows[(label, part)] = got
    return TuneResult(config, groups, start, trials, best, tuned, rows, interrupted)
