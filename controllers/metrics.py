"""Control-performance figures as pure functions on numpy arrays (docs/paper.md §5-7, docs/architecture.md).

Shared by ``sim-vehicle reproduce``, the ground station's offline analysis and its live hover score, so
this module imports numpy only. Times are seconds; a figure that never happens is ``None``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
import numpy.typing as npt

from controllers.errors import ControllerError


class MetricsError(ControllerError, ValueError):
    """Inputs a metric cannot be computed from (empty window, mismatched shapes)."""


def _arr(a: npt.ArrayLike) -> np.ndarray:
    return np.asarray(a, dtype=float)


def arrival_time(t_s: np.ndarray, y: np.ndarray, target: float, t0_s: float) -> float | None:
    """First time after t0 at which y reaches ``target`` (100 % of a step), measured from t0."""
    t, y = _arr(t_s), _arr(y)
    after = t >= t0_s
    y0 = y[after][0] if after.any() else target
    hit = after & ((y >= target) if target >= y0 else (y <= target))
    return float(t[np.argmax(hit)] - t0_s) if hit.any() else None


def rise_time(t_s: np.ndarray, y: np.ndarray, y0: float, target: float, t0_s: float,
              fraction: float = 0.98) -> float | None:
    """First time after t0 at which y has covered ``fraction`` of the step y0 → target (t98 by default)."""
    level = y0 + fraction * (target - y0)
    return arrival_time(t_s, y, level, t0_s)


def peak(t_s: np.ndarray, y: np.ndarray, t0_s: float) -> float:
    """Largest value of y at or after t0 (Table 3's 'overshoot' column is this peak value)."""
    t, y = _arr(t_s), _arr(y)
    return float(np.max(y[t >= t0_s]))


def settling_index(t_s: np.ndarray, y: np.ndarray, target: float, band: float, t0_s: float) -> int | None:
    """Index of the first sample after which |y − target| ≤ band for the rest of the run (None if never)."""
    t, y = _arr(t_s), _arr(y)
    idx = np.nonzero(t >= t0_s)[0]
    if idx.size == 0:
        return None
    out = np.abs(y[idx] - target) > band
    if out[-1]:
        return None
    if not out.any():
        return int(idx[0])
    return int(idx[np.nonzero(out)[0][-1] + 1])


def settling_time(t_s: np.ndarray, y: np.ndarray, target: float, step: float, t0_s: float,
                  fraction: float = 0.02) -> float | None:
    """Time from t0 after which y stays within ``fraction``·|step| of the target (2 % band by default)."""
    k = settling_index(t_s, y, target, fraction * abs(step), t0_s)
    return None if k is None else float(_arr(t_s)[k] - t0_s)


def chatter_count(u: np.ndarray, start: int = 0, threshold: float = 5e-4) -> int:
    """Thresholded chattering count (docs/paper.md §5): sign changes of Δu at which both |Δu[k]| and
    |Δu[k−1]| ≥ ``threshold`` (N), counted from sample ``start`` on. u is sampled once per step."""
    du = np.diff(_arr(u)[start:])
    if du.size < 2:
        return 0
    a, b = du[1:], du[:-1]
    return int(np.count_nonzero((a * b < 0.0) & (np.abs(a) >= threshold) & (np.abs(b) >= threshold)))


def chatter_amplitude(u: np.ndarray, start: int = 0) -> float:
    """RMS of Δu from sample ``start`` on (N)."""
    du = np.diff(_arr(u)[start:])
    return float(np.sqrt(np.mean(du**2))) if du.size else 0.0


def chatter_index(t_s: np.ndarray, u: np.ndarray, t0_s: float, t1_s: float) -> list[float]:
    """Total variation per second of each input column over [t0, t1] (docs/paper.md §6). u: (S, m)."""
    t, u = _arr(t_s), _arr(u)
    sel = (t >= t0_s) & (t <= t1_s)
    if np.count_nonzero(sel) < 2:
        raise MetricsError(f"chatter window [{t0_s}, {t1_s}] s holds fewer than two samples")
    span = float(t[sel][-1] - t[sel][0])
    tv = np.sum(np.abs(np.diff(u[sel], axis=0)), axis=0)
    return [float(v) for v in tv / span]


def convergence_time(t_s: np.ndarray, err_norm: np.ndarray, tol: float = 0.1) -> float | None:
    """Last time the error norm is above ``tol`` (0 if never; None if it still is at the end)."""
    t, e = _arr(t_s), _arr(err_norm)
    above = np.nonzero(e > tol)[0]
    if above.size == 0:
        return 0.0
    if above[-1] == e.size - 1:
        return None
    return float(t[above[-1]])


def rms(x: np.ndarray, axis: int = 0) -> np.ndarray:
    """Root mean square along ``axis``."""
    out: np.ndarray = np.sqrt(np.mean(_arr(x) ** 2, axis=axis))
    return out


# ---------------------------------------------------------------- hover score (Experiment I)

HOVER_BAND_M = 0.1
GUST_ON_M_S = 0.5
STEADY_SPAN_S = 5.0

#: Where a hover score's window came from (``HoverScore.window_source``): given by the caller, the gust found in
#: the wind samples, or the whole record because there was no wind data or no wind above ``GUST_ON_M_S``.
WINDOW_GIVEN, WINDOW_GUST, WINDOW_WHOLE_RECORD = "given", "gust", "whole-record"


@dataclass(frozen=True)
class HoverScore:
    """The hover score of docs/architecture.md; field names are the JSON names. Vectors are [e, n, u] in
    metres."""

    rms_3d_m: float
    rms_m: list[float]
    mean_abs_m: list[float]
    max_abs_m: float
    steady_state_m: float
    time_to_within_0p1_s: float | None
    fraction_within_0p1: float
    window_s: list[float]
    objective_enu_m: list[float]
    window_source: str = WINDOW_GIVEN  # WINDOW_GIVEN | WINDOW_GUST | WINDOW_WHOLE_RECORD

    def to_dict(self) -> dict[str, object]:
        return asdict(self)


def gust_window(t_s: np.ndarray, wind_t_s: np.ndarray | None, wind_h_speed_m_s: np.ndarray | None,
                threshold_m_s: float = GUST_ON_M_S) -> tuple[float, float]:
    """Window from the first to the last position sample at which the latest wind sample's horizontal
    speed is above the threshold; the whole span when there is no wind data or no wind above it."""
    t0, t1, _source = gust_window_source(t_s, wind_t_s, wind_h_speed_m_s, threshold_m_s)
    return t0, t1


def gust_window_source(t_s: np.ndarray, wind_t_s: np.ndarray | None, wind_h_speed_m_s: np.ndarray | None,
                       threshold_m_s: float = GUST_ON_M_S) -> tuple[float, float, str]:
    """:func:`gust_window` and where it came from: ``(t0, t1, WINDOW_GUST)`` when the wind went above the
    threshold, else ``(first, last, WINDOW_WHOLE_RECORD)``."""
    t = _arr(t_s)
    if t.size == 0:
        raise MetricsError("no position samples")
    whole = (float(t[0]), float(t[-1]), WINDOW_WHOLE_RECORD)
    if wind_t_s is None or wind_h_speed_m_s is None or np.size(wind_t_s) == 0:
        return whole
    wt, ws = _arr(wind_t_s), _arr(wind_h_speed_m_s)
    order = np.argsort(wt, kind="stable")
    wt, ws = wt[order], ws[order]
    k = np.searchsorted(wt, t, side="right") - 1
    latest = np.where(k >= 0, ws[np.clip(k, 0, None)], 0.0)
    on = np.nonzero(latest > threshold_m_s)[0]
    if on.size == 0:
        return whole
    return float(t[on[0]]), float(t[on[-1]]), WINDOW_GUST


def hover_score(t_s: np.ndarray, pos_enu_m: np.ndarray, objective_enu_m: tuple[float, float, float] = (1.0, 1.0, 1.0),
                *, window_s: tuple[float, float] | None = None, wind_t_s: np.ndarray | None = None,
                wind_h_speed_m_s: np.ndarray | None = None) -> HoverScore:
    """Score hover error against an objective point (docs/architecture.md, "Hover score").

    Args:
        t_s: vehicle time of each position sample, s, shape (S,).
        pos_enu_m: positions, ENU m, shape (S, 3).
        objective_enu_m: the objective point, ENU m.
        window_s: (T0, T1) to score over; else the gust window from the wind samples, else everything
            (``window_source`` says which: ``"given"``, ``"gust"``, ``"whole-record"``).
        wind_t_s, wind_h_speed_m_s: wind sample times (s) and horizontal speeds (m/s), shape (W,).
    """
    t, p = _arr(t_s), _arr(pos_enu_m)
    if p.ndim != 2 or p.shape[1] != 3 or p.shape[0] != t.size:
        raise MetricsError(f"positions must have shape (S, 3) matching t (S,), got {p.shape} and {t.shape}")
    obj = _arr(objective_enu_m)
    if obj.shape != (3,) or not np.all(np.isfinite(obj)):
        raise MetricsError(f"objective must be 3 finite numbers, got {objective_enu_m}")
    if window_s is None:
        t0, t1, source = gust_window_source(t, wind_t_s, wind_h_speed_m_s)
    else:
        t0, t1, source = float(window_s[0]), float(window_s[1]), WINDOW_GIVEN
        if not (math.isfinite(t0) and math.isfinite(t1) and t0 < t1):
            raise MetricsError(f"window must be T0:T1 with T0 < T1, got {window_s}")
    sel = (t >= t0) & (t <= t1) & np.all(np.isfinite(p), axis=1)
    if not sel.any():
        raise MetricsError(f"no position samples inside the window [{t0}, {t1}] s")
    tw, e = t[sel], p[sel] - obj
    dist = np.linalg.norm(e, axis=1)
    inside = dist <= HOVER_BAND_M
    if not inside[-1]:
        t_in = None
    elif inside.all():
        t_in = 0.0
    else:
        t_in = float(tw[np.nonzero(~inside)[0][-1] + 1] - t0)
    steady = dist[tw >= min(t1, tw[-1]) - STEADY_SPAN_S]
    return HoverScore(
        rms_3d_m=float(np.sqrt(np.mean(dist**2))),
        rms_m=[float(v) for v in rms(e)],
        mean_abs_m=[float(v) for v in np.mean(np.abs(e), axis=0)],
        max_abs_m=float(dist.max()),
        steady_state_m=float(steady.mean()),
        time_to_within_0p1_s=t_in,
        fraction_within_0p1=float(np.mean(inside)),
        window_s=[t0, t1],
        objective_enu_m=[float(v) for v in obj],
        window_source=source,
    )


#: Resamples and seed of ``ci95_of_mean``: seeded, so the same values give the same interval on every run.
BOOTSTRAP_RESAMPLES = 9999
BOOTSTRAP_SEED = 0
#: Resamples drawn at a time: the same interval as all at once (the same draws in the same order), in memory
#: bounded by 250 x n instead of 9999 x n indices (a 10,000-seed campaign's report).
BOOTSTRAP_BATCH = 250


def ci95_of_mean(x: npt.ArrayLike) -> list[float] | None:
    """95 % bootstrap confidence interval of the mean (``scipy.stats.bootstrap``, BCa, seeded): ``[lo, hi]``;
    ``[x, x]`` when every value is the same; None below two values or when the interval is not finite. Shared by
    ``sim-vehicle campaign``'s report and ``gcs analyse``'s per-law table."""
    import warnings

    from scipy.stats import bootstrap  # imported here: the rest of this module needs numpy only

    a = _arr(x).ravel()
    if a.size < 2:
        return None
    if np.all(a == a[0]):
        return [float(a[0]), float(a[0])]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # BCa on a handful of values may warn; the interval is still returned
        res = bootstrap((a,), np.mean, confidence_level=0.95, n_resamples=BOOTSTRAP_RESAMPLES,
                        batch=BOOTSTRAP_BATCH, rng=np.random.default_rng(BOOTSTRAP_SEED))
    lo, hi = float(res.confidence_interval.low), float(res.confidence_interval.high)
    return [lo, hi] if math.isfinite(lo) and math.isfinite(hi) else None
