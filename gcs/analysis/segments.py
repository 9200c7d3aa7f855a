"""Control-law segments of one flight, each scored on its own (README "gcs analyse", "Law segments").

The law can change in flight (the ``CTL_LAW`` parameter, docs/mavlink-profile.md). Where it changed is read
from what the vehicle says it flew, never from what the ground station asked for:

* ``"ctl"``: the ``CTL`` DEBUG_FLOAT_ARRAY's index 37 (``link.profile.Ctl.LAW``), the law that produced each
  50 Hz sample, on the vehicle clock. A segment is a run of samples with the same law; a sample whose value is
  not a law code is skipped. A segment starts at its first sample and ends where the next one starts (the last
  at the last CTL sample), so segments tile the record without overlap.
* ``"param_value"`` (a log without CTL, or whose CTL names no law): the vehicle's PARAM_VALUE of ``CTL_LAW``
  (an INT32, bytewise as PX4's: ``link.params.values.decode_value``), placed by receive time; a segment runs from
  one echo that changes the law to the next (the last to the end of the position record). Before the first echo
  the law is not known: no segment.

The ground station's ``law`` events in ``/gcs/events`` (what was asked) are matched to the segment of that law:
``requested_t_s`` is the one nearest the segment's start (within ``REQUEST_MATCH_S``; the client records it once
the vehicle's PARAM_VALUE confirmed the switch, so it usually lies just after the start).

Scoring: ``controllers.metrics.hover_score`` (the whole-flight score's function and objective) on the position
samples with start <= t < end inside the flight's hover window (``--window``, the gust, or the whole record:
``window_source`` as the flight's). No settle time is cut at a segment start: the switch is bumpless
(``sim_vehicle/autopilot/handover.py``), the transient after it is the new law's own response and counts for it,
as everything in the window counts in the whole-flight score; ``time_to_within_0p1_s`` is measured from the
segment's scored start, so it reads as the time to (re)settle after the switch. ``steady_state_m`` is the mean
over the segment's last 5 s. A segment whose part in the window lasts less than ``MIN_SCORED_S`` (the settle
rule's 2 s hold, ``gcs.experiment.settle.HOLD_S``) or holds fewer than ``MIN_SAMPLES`` position samples is not
scored: ``hover`` is None and ``unscored`` says why, with the duration.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from controllers.metrics import HoverScore, MetricsError, chatter_index, hover_score
from gcs.analysis.load import Flight, ctl_columns
from gcs.recorder.writer import EVENTS_TOPIC
from link.params.values import decode_value
from link.profile import LAW_PARAM, Ctl, law_name

#: s of a segment's part in the hover window below which it is not scored (the settle rule's hold).
MIN_SCORED_S = 2.0
#: position samples a segment needs in the window to be scored.
MIN_SAMPLES = 10
#: s: how far from a segment's start a ``law`` event of its law may be to count as the request that started it.
REQUEST_MATCH_S = 5.0


@dataclass(frozen=True)
class LawSegment:
    """One law's stretch of a flight (names as in the JSON ``segments`` elements).

    ``t_s``: [start, end] vehicle s; ``log_s``: the same, wall s since the file's first received message;
    ``window_s``: the scored part (segment ∩ hover window), or None when nothing of it is in the window;
    ``samples``: position samples in ``window_s``; ``hover``: its score or None (then ``unscored`` says why);
    ``chatter_index``: U1..U4 total variation per s over ``window_s`` (None without two CTL samples there)."""

    law: str
    source: str
    t_s: list[float]
    log_s: list[float]
    duration_s: float
    ctl_samples: int
    window_s: list[float] | None
    samples: int
    hover: HoverScore | None
    unscored: str | None
    chatter_index: list[float] | None
    requested_t_s: float | None

    def to_dict(self) -> dict[str, Any]:
        return {"law": self.law, "source": self.source, "t_s": self.t_s, "log_s": self.log_s,
                "duration_s": self.duration_s, "ctl_samples": self.ctl_samples, "window_s": self.window_s,
                "samples": self.samples, "hover": None if self.hover is None else self.hover.to_dict(),
                "unscored": self.unscored, "chatter_index": self.chatter_index, "requested_t_s": self.requested_t_s}


def ctl_runs(t_s: np.ndarray, codes: np.ndarray) -> list[tuple[str, float, float, int]]:
    """(law, start, end, samples) runs of equal law codes in time order; end = the next run's start (the last:
    the last sample). Values that are not law codes are skipped."""
    order = np.argsort(t_s, kind="stable")
    runs: list[list[Any]] = []
    for t, code in zip(t_s[order].tolist(), codes[order].tolist(), strict=True):
        law = law_name(code) if math.isfinite(code) else None
        if law is None:
            continue
        if runs and runs[-1][0] == law:
            runs[-1][2] = t
            runs[-1][3] += 1
        else:
            if runs:
                runs[-1][2] = t
            runs.append([law, t, t, 1])
    return [(str(r[0]), float(r[1]), float(r[2]), int(r[3])) for r in runs]


def param_runs(flight: Flight) -> list[tuple[str, float, float, int]]:
    """(law, start, end, 0) from the vehicle's PARAM_VALUE echoes of CTL_LAW (receive time), changes only."""
    msgs = [m for m in flight.vehicle_messages("PARAM_VALUE") if m[2].get("param_id") == LAW_PARAM]
    if not msgs:
        return []
    t = flight.to_vehicle_time([m[0] for m in msgs])
    runs: list[list[Any]] = []
    for ts, (_log, _pub, obj) in sorted(zip(t.tolist(), msgs, strict=True), key=lambda x: x[0]):
        law = law_name(_param_number(obj))
        if law is None or (runs and runs[-1][0] == law):
            continue
        if runs:
            runs[-1][2] = ts
        runs.append([law, ts, None, 0])
    if runs:
        runs[-1][2] = max(float(runs[-1][1]), flight.span_s[1])
    return [(str(r[0]), float(r[1]), float(r[2]), 0) for r in runs]


def _param_number(obj: dict[str, Any]) -> float | None:
    """A PARAM_VALUE's value: integers travel bytewise (PX4, ``link.params.values``); None if unreadable."""
    value, ptype = obj.get("param_value"), obj.get("param_type")
    if not isinstance(value, int | float) or not isinstance(ptype, int):
        return None
    try:
        out = decode_value(float(value), ptype)
    except ValueError:
        return None
    return out if math.isfinite(out) else None


def law_requests(flight: Flight) -> list[tuple[float, str]]:
    """(vehicle s, law) of every ``law`` event the ground station recorded."""
    msgs = [m for m in flight.topics.get(EVENTS_TOPIC, ()) if m[2].get("kind") == "law"]
    if not msgs:
        return []
    t = flight.to_vehicle_time([m[0] for m in msgs])
    out = []
    for ts, (_log, _pub, obj) in zip(t.tolist(), msgs, strict=True):
        law = obj.get("data", {}).get("law")
        if isinstance(law, str):
            out.append((float(ts), law.lower()))
    return out


def _log_s(flight: Flight, t_s: float) -> float:
    """Vehicle s -> wall s since the file's first received message (through the position samples)."""
    first_ns = min((msgs[0][0] for k, msgs in flight.topics.items() if msgs and k != EVENTS_TOPIC),
                   default=int(flight.pos_log_ns[0]))
    log_ns = float(np.interp(t_s, flight.pos_t_s, flight.pos_log_ns.astype(float)))
    return (log_ns - first_ns) / 1e9


def score_segment(flight: Flight, objective: list[float], window: tuple[float, float], start: float, end: float,
                  last: bool, ctl: tuple[np.ndarray, np.ndarray] | None,
                  ) -> tuple[list[float] | None, int, HoverScore | None, str | None, list[float] | None]:
    """(window_s, samples, score, why not scored, chatter index) of [start, end) ∩ window ([start, end] when
    ``last``) with the same rules as the whole-flight score (module docstring)."""
    a, b = max(start, window[0]), min(end, window[1])
    if a > b or (a == b and not last):
        return None, 0, None, f"outside the hover window ({window[0]:.2f}:{window[1]:.2f} s)", None
    t, p = flight.pos_t_s, flight.pos_enu_m
    upper = (t <= b) if (last or b < end) else (t < b)
    sel = (t >= a) & upper & np.all(np.isfinite(p), axis=1)
    n = int(np.count_nonzero(sel))
    chatter = None
    if ctl is not None:
        ct, rows = ctl
        csel = (ct >= a) & ((ct <= b) if (last or b < end) else (ct < b))
        if np.count_nonzero(csel) >= 2 and ct[csel].max() > ct[csel].min():
            chatter = chatter_index(ct[csel], rows[csel][:, Ctl.U], a, b)
    span = b - a
    if span < MIN_SCORED_S or n < MIN_SAMPLES:
        return ([a, b], n, None, f"too short: {span:.2f} s and {n} position sample(s) in the hover window "
                f"(needs {MIN_SCORED_S:g} s and {MIN_SAMPLES})", chatter)
    try:
        hs = hover_score(t[sel], p[sel], (objective[0], objective[1], objective[2]), window_s=(a, b))
    except MetricsError as exc:  # defensive: the selection above is not empty
        return [a, b], n, None, f"cannot be scored: {exc}", chatter
    return [a, b], n, hs, None, chatter


def law_segments(flight: Flight, hover: HoverScore) -> list[LawSegment]:
    """The flight's law segments, each scored against the whole-flight score's objective and window."""
    ctl = ctl_columns(flight)
    runs, source = (ctl_runs(ctl[0], ctl[1][:, Ctl.LAW]) if ctl is not None else []), "ctl"
    if not runs:  # no CTL, or none of its samples names a law
        runs, source = param_runs(flight), "param_value"
    requests = law_requests(flight)
    window = (float(hover.window_s[0]), float(hover.window_s[1]))
    out = []
    for k, (law, start, end, count) in enumerate(runs):
        last = k == len(runs) - 1
        w, n, hs, why, chatter = score_segment(flight, hover.objective_enu_m, window, start, end, last, ctl)
        if hs is not None:  # the segment's window came from the flight's window: keep its source
            hs = replace(hs, window_source=hover.window_source)
        asked = [ts for ts, name in requests if name == law and abs(ts - start) <= REQUEST_MATCH_S]
        out.append(LawSegment(law=law, source=source, t_s=[start, end], log_s=[_log_s(flight, start),
                                                                                _log_s(flight, end)],
                              duration_s=end - start, ctl_samples=count, window_s=w, samples=n, hover=hs,
                              unscored=why, chatter_index=chatter,
                              requested_t_s=min(asked, key=lambda ts: abs(ts - start)) if asked else None))
    return out
