"""Scoring of the recorded flights (``gcs.analysis``), the comparison table and the JSON document.

Table (stdout), one row per law, headed by the JSON names of the hover score::

    law     rms_3d_m       mean_abs_m[e n u]  max_abs_m  steady_state_m  time_to_within_0p1_s  ...
    csmc      0.1375  0.0836  0.0926  0.0081     0.2946          0.1321                     -  ...
    tsta   failed: settle: not settled within 40 s of vehicle time

(the last column, ``fraction_within_0p1``, cut here)

Metres with 4 decimals, seconds with 2, the fraction with 3; ``-`` for a null (never within 0.1 m).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from gcs.experiment.runner import GUST_MARGIN_S, SETTLE_TIMEOUT_S, Config, LawResult
from gcs.experiment.settle import (
    AVERAGE_S,
    GPS_RADIUS_M,
    HOLD_S,
    MIN_COVERAGE,
    RADIUS_M,
    SAMPLE_SPAN_S,
    SPEED_M_S,
    STILL_M,
)
from link.signing_session import key_id

GUST_WINDOW_SLACK_S = 0.5  # s: a scored window further than this from --duration gets a warning
LINK_LOSS_WARN = 0.01  # a law whose recording lost more than this fraction of the vehicle's messages gets a warning
COLUMNS = ("rms_3d_m", "mean_abs_m[e n u]", "max_abs_m", "steady_state_m", "time_to_within_0p1_s",
           "fraction_within_0p1")


def score_results(results: list[LawResult], duration_s: float) -> dict[str, tuple[Any, Any]]:
    """Score every flown file with the offline analysis (objective from ``/gcs/events``, window = the gust
    seen in WIND_COV). Fills ``result.hover`` and ``result.link`` for the laws that flew (status ok), and a
    warning when the window is not ``duration_s`` long; a file that cannot be scored turns its law into a
    failure. Returns ``{law: (flight, report)}`` for the plots."""
    from gcs.analysis import AnalysisError, analyse_flight, load_flight
    from gcs.recorder.reader import RecordingReadError
    from gcs.recorder.schemas import json_safe

    scored: dict[str, tuple[Any, Any]] = {}
    for r in results:
        if r.status != "ok":
            _link_of_failed(r)
            continue
        try:
            flight = load_flight(r.file)
            report = analyse_flight(flight)
        except (AnalysisError, RecordingReadError, OSError) as exc:
            r.status, r.error = "failed", f"scoring: {' '.join(str(exc).split())}"
            continue
        r.hover = json_safe(report.to_dict()["hover"])
        r.signing = None if report.signing is None else json_safe(report.signing.to_dict())
        _add_link(r, flight, report.link)
        w0, w1 = report.hover.window_s
        if abs((w1 - w0) - duration_s) > GUST_WINDOW_SLACK_S:
            r.warnings.append(f"the gust window is {w1 - w0:.2f} s of vehicle time, not {duration_s:g} s "
                              "(WIND_COV lost, or the gust command ran twice after a lost ACK)")
        r.timeline = {k: v - flight.t0_boot_s for k, v in r.timeline.items()}  # -> the file's vehicle time
        scored[r.law] = (flight, report)
    return scored


def link_figures(flight: Any, link: Any) -> dict[str, Any] | None:
    """The vehicle source's link figures of a recording: ``received``, ``lost``, ``loss_fraction`` (as
    before), ``bursts`` (runs of consecutive lost frames), ``longest_burst`` (frames), ``longest_silence_s``
    (wall s between two consecutive frames) and ``lossy`` (loss above ``LINK_LOSS_WARN``). From the source
    entry of ``gcs.analysis``'s link report (``link``); figures that report does not give (yet) are counted
    here from the recorded sequence numbers in receive order, with its rule (a step 1 < d <= 128 loses d - 1)."""
    src = [x for x in link.sources if (x["sysid"], x["compid"]) == flight.source]
    if not src:
        return None
    s = src[0]
    out: dict[str, Any] = {k: s[k] for k in ("received", "lost", "loss_fraction")}
    missing = [k for k in ("bursts", "longest_burst", "longest_silence_s") if k not in s]
    local = _count_bursts(flight) if missing else {}
    for k in ("bursts", "longest_burst", "longest_silence_s"):
        out[k] = s[k] if k in s else local[k]
    out["lossy"] = float(out["loss_fraction"]) > LINK_LOSS_WARN
    return out


def _count_bursts(flight: Any) -> dict[str, Any]:
    """bursts, longest_burst, longest_silence_s of the vehicle source from the recorded ``_seq`` and log times."""
    import numpy as np

    from gcs.recorder.writer import RAW_TOPIC, RX_PREFIX

    rows = [(m[0], int(m[2].get("_seq", 0))) for topic, msgs in flight.topics.items()
            if topic.startswith(RX_PREFIX) and topic != RAW_TOPIC for m in msgs
            if isinstance(m[2], dict) and (m[2].get("_sysid"), m[2].get("_compid")) == flight.source]
    rows.sort(key=lambda x: x[0])  # stable: the order of equal log times stays as recorded
    if len(rows) < 2:
        return {"bursts": 0, "longest_burst": 0, "longest_silence_s": 0.0}
    log_ns = np.array([x[0] for x in rows], dtype=np.int64)
    d = np.mod(np.diff(np.array([x[1] for x in rows], dtype=np.int64)), 256)
    runs = d[(d > 1) & (d <= 128)] - 1
    return {"bursts": int(runs.size), "longest_burst": int(runs.max()) if runs.size else 0,
            "longest_silence_s": float(np.diff(log_ns).max() / 1e9)}


def _add_link(r: LawResult, flight: Any, link: Any) -> None:
    r.link = link_figures(flight, link)
    if r.link is not None and r.link["lossy"]:
        r.warnings.append(f"{100 * float(r.link['loss_fraction']):.1f} % of the vehicle's messages were "
                          "lost (a loaded machine? try a lower --speed): the score has gaps")


def _link_of_failed(r: LawResult) -> None:
    """Link figures of a law that did not fly to the end (its recording explains a failed settle)."""
    from gcs.analysis import AnalysisError, load_flight
    from gcs.analysis.link import link_report
    from gcs.recorder.reader import RecordingReadError

    if not r.file.is_file():
        return
    try:
        flight = load_flight(r.file)
        _add_link(r, flight, link_report(flight))
    except (AnalysisError, RecordingReadError, OSError, ValueError, KeyError, TypeError):
        return  # nothing to say about a file that does not load (a law that failed before any position)


def render_link(results: list[LawResult]) -> list[str]:
    """One line per law with link figures: received, lost, bursts, the longest silence."""
    lines = []
    for r in results:
        k = r.link
        if k is None:
            continue
        lines.append(f"link: {r.law}: {k['received']:,} received, {k['lost']:,} lost "
                     f"({100 * float(k['loss_fraction']):.2f} %) in {k['bursts']:,} bursts "
                     f"(longest {k['longest_burst']:,}), longest silence {float(k['longest_silence_s']):.2f} s"
                     + (" LOSSY" if k["lossy"] else ""))
    return lines


def _m(x: float) -> str:
    return f"{x:.4f}"


def render_table(results: list[LawResult]) -> str:
    """The comparison table (no trailing newline)."""
    head = ["law", *COLUMNS]
    rows: list[list[str] | str] = []
    for r in results:
        h = r.hover
        if r.status != "ok" or h is None:
            rows.append(f"{r.law:<6} {r.status}: {r.error or 'no score'}")
            continue
        t_in = h["time_to_within_0p1_s"]
        rows.append([r.law, _m(h["rms_3d_m"]), "  ".join(_m(v) for v in h["mean_abs_m"]), _m(h["max_abs_m"]),
                     _m(h["steady_state_m"]), "-" if t_in is None else f"{t_in:.2f}",
                     f"{h['fraction_within_0p1']:.3f}"])
    widths = [max([len(head[i])] + [len(row[i]) for row in rows if isinstance(row, list)])
              for i in range(len(head))]
    widths[0] = max(widths[0], 6)

    def fmt(cells: list[str]) -> str:
        return "  ".join(c.ljust(w) if i == 0 else c.rjust(w) for i, (c, w) in enumerate(zip(cells, widths,
                                                                                           strict=True)))

    lines = [fmt(head)] + [row if isinstance(row, str) else fmt(row) for row in rows]
    return "\n".join(line.rstrip() for line in lines)


def best_law(results: list[LawResult]) -> str | None:
    """The law with the lowest ``rms_3d_m`` among the scored ones (None if none)."""
    ok = [r for r in results if r.status == "ok" and r.hover is not None]
    return min(ok, key=lambda r: r.hover["rms_3d_m"]).law if ok else None  # type: ignore[index]


def document(cfg: Config, results: list[LawResult]) -> dict[str, Any]:
    """The ``--json`` document (README "gcs experiment")."""
    laws: dict[str, Any] = {}
    for r in results:
        laws[r.law] = {"status": r.status, "error": r.error, "file": str(r.file), "law_set": r.law_set,
                       "vehicle_log": None if r.vehicle_log is None else str(r.vehicle_log),
                       "timeline_s": {k: round(v, 3) for k, v in r.timeline.items()},  # ms, no float noise
                       "link": r.link, "warnings": list(r.warnings),
                       "settled_by": r.settled_by, "settled_off_m": r.settled_off_m,
                       "hover": r.hover, "signing": r.signing}
    return {
        "objective_enu_m": list(cfg.objective_enu_m),
        "gust": {"min_m_s": cfg.gust_min_m_s, "max_m_s": cfg.gust_max_m_s, "from_deg": cfg.gust_from_deg,
                 "duration_s": cfg.duration_s},
        "duration_s": cfg.duration_s,
        "speed": None if cfg.connect else cfg.speed,
        "seed": None if cfg.connect else cfg.seed,
        "preset": None if cfg.connect else cfg.preset,
        "connect": cfg.connect,
        "signing_key_id": None if cfg.signing_key is None else key_id(cfg.signing_key),
        "settle": {"radius_m": RADIUS_M, "speed_m_s": SPEED_M_S, "speed_average_s": AVERAGE_S, "hold_s": HOLD_S,
                   "timeout_s": SETTLE_TIMEOUT_S, "gust_margin_s": GUST_MARGIN_S,
                   "min_coverage": MIN_COVERAGE, "sample_span_s": SAMPLE_SPAN_S,
                   "still_radius_m": GPS_RADIUS_M, "still_m": STILL_M},
        "out": str(cfg.out),
        "laws": laws,
        "best_law": best_law(results),
    }


def write_json(path: Path, doc: dict[str, Any]) -> None:
    import json

    from gcs.recorder.schemas import json_safe

    path.write_text(json.dumps(json_safe(doc), indent=2, allow_nan=False) + "\n")
