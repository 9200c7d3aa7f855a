"""What a trial of ``sim-vehicle tune`` is worth: a campaign of one gain set on a seed range, and its score.

The objective is the mean ``rms_3d_m`` over the seeds; the constraint is that no input sits on a saturation
limit for more than ``ON_LIMIT_MAX`` of the hover window in any run (``u_on_limit_fraction``, U1..U4). A run
whose ``rms_3d_m`` is not finite (the vehicle diverged) makes the gain set infeasible.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from controllers.metrics import ci95_of_mean
from controllers.params import ControlParams
from sim_vehicle.campaign.runner import CampaignResult, Row, run_campaign
from sim_vehicle.campaign.spec import CampaignSpec

#: The constraint: the largest share of the hover window an input may sit on a limit.
ON_LIMIT_MAX = 0.05
ON_LIMIT_METRIC = "u_on_limit_fraction"


@dataclass(frozen=True)
class GainsSpec(CampaignSpec):
    """A campaign spec whose law flies ``gains`` (Mambo frame; the airframe rescales them as for a preset)
    instead of a preset's. It pickles to a Dask worker like its base."""

    gains: ControlParams | None = None

    def base_params(self, law: str) -> ControlParams:
        if self.gains is None or law != self.gains.law:
            return super().base_params(law)
        if self.airframe == "mambo":
            return self.gains
        from sim_vehicle.autopilot.params import scale_to_airframe
        from sim_vehicle.physics.airframes import AIRFRAMES

        return scale_to_airframe(self.gains, AIRFRAMES[self.airframe])


@dataclass(frozen=True)
class Score:
    """A gain set's figures over a seed range.

    Attributes:
        n: runs flown.
        mean_rms_3d_m: mean of ``rms_3d_m`` over all runs (m); None when a run's is not finite (or no runs).
        max_on_limit_fraction: the largest ``u_on_limit_fraction`` over runs and inputs U1..U4, in [0, 1].
        n_diverged: runs whose ``rms_3d_m`` is not finite.
    """

    n: int
    mean_rms_3d_m: float | None
    max_on_limit_fraction: float | None
    n_diverged: int

    @property
    def feasible(self) -> bool:
        return (self.n > 0 and self.n_diverged == 0 and self.mean_rms_3d_m is not None
                and self.max_on_limit_fraction is not None and self.max_on_limit_fraction <= ON_LIMIT_MAX)

    def constraints(self) -> dict[str, float]:
        """Optuna constraint values (feasible when all are <= 0): the on-limit excess and the share of runs
        that diverged."""
        on_limit = 1.0 if self.max_on_limit_fraction is None else self.max_on_limit_fraction - ON_LIMIT_MAX
        return {"on_limit": on_limit, "diverged": self.n_diverged / self.n if self.n else 1.0}


#: The score of a gain set that ControlParams rejects (not flown).
INVALID = Score(n=0, mean_rms_3d_m=None, max_on_limit_fraction=None, n_diverged=0)


def _finite(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def max_on_limit(rows: list[Row]) -> float | None:
    """The largest on-limit share over the rows and inputs; None when no row has a finite one."""
    values = [float(v) for r in rows for v in (r.get(ON_LIMIT_METRIC) or []) if _finite(v)]
    return max(values) if values else None


def score(rows: list[Row]) -> Score:
    """The score of a campaign's rows (one gain set, one law)."""
    rms = [r.get("rms_3d_m") for r in rows]
    diverged = sum(not _finite(v) for v in rms)
    mean = float(np.mean(np.array(rms, dtype=float))) if rows and not diverged else None
    return Score(n=len(rows), mean_rms_3d_m=mean, max_on_limit_fraction=max_on_limit(rows), n_diverged=diverged)


def summary(rows: list[Row]) -> dict[str, Any]:
    """``{"n", "mean", "ci95", "max_on_limit_fraction", "diverged"}`` of ``rms_3d_m`` over the rows: mean and
    CI (``controllers.metrics.ci95_of_mean``, as ``sim-vehicle campaign``'s report) over the finite values."""
    x = np.array([r["rms_3d_m"] for r in rows if _finite(r.get("rms_3d_m"))], dtype=float)
    return {"n": len(rows), "mean": float(np.mean(x)) if x.size else None, "ci95": ci95_of_mean(x),
            "max_on_limit_fraction": max_on_limit(rows), "diverged": len(rows) - int(x.size)}


class Flyer:
    """Flies one law's gain sets as campaigns (on ``client``, or in this process when it is None) and keeps
    the rows of every finished campaign, so that a gain set flown twice on the same seeds is flown once."""

    def __init__(self, *, scenario: str, law: str, airframe: str, duration_s: float | None, client: Any = None,
                 numba_threads: int | None = None) -> None:
        self.scenario, self.law, self.airframe, self.duration_s = scenario, law, airframe, duration_s
        self.client, self.numba_threads = client, numba_threads
        self._done: dict[tuple[ControlParams, tuple[int, int]], list[Row]] = {}

    def spec(self, gains: ControlParams, seeds: tuple[int, int]) -> GainsSpec:
        return GainsSpec(self.scenario, (self.law,), seeds, preset=f"tune:{self.law}", airframe=self.airframe,
                         duration_s=self.duration_s, gains=gains)

    def cached(self, gains: ControlParams, seeds: tuple[int, int]) -> list[Row] | None:
        return self._done.get((gains, seeds))

    def fly(self, gains: ControlParams, seeds: tuple[int, int]) -> CampaignResult:
        """The campaign of ``gains`` on ``seeds``; ``interrupted`` when Ctrl+C stopped it (then not kept)."""
        rows = self.cached(gains, seeds)
        if rows is not None:
            return CampaignResult(rows, len(rows))
        result = run_campaign(self.spec(gains, seeds).validate(), self.client, numba_threads=self.numba_threads)
        if not result.interrupted:
            self._done[(gains, seeds)] = result.rows
        return result
