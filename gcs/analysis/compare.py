"""The law comparison of ``gcs analyse``: every law segment of every analysed file, grouped by law (README
"gcs analyse", "Law segments").

Present when two or more laws appear among the segments (of one flight or across files); one flight flown with
one law has nothing to compare. Per law, over its *scored* segments (``gcs.analysis.segments``): how many
segments (scored and in all) and files, the scored time, the position samples, ``rms_3d_m`` and
``fraction_within_0p1`` pooled over the samples (Σ n·rms² / Σ n, Σ n·fraction / Σ n: as if the segments were
one window), the largest ``max_abs_m``, the chattering index averaged over the segments weighted by their scored
time, and the windows' sources. A law whose segments were all too short to score keeps its row, with no figures.
Segments of one flight see different parts of the flight (a gust's onset, its tail): README "Limits".
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from controllers.metrics import WINDOW_WHOLE_RECORD
from gcs.analysis.report import FileReport


def comparison(reports: Sequence[FileReport]) -> dict[str, Any] | None:
    """``{"laws": {law: {...}}, "segments": [{"file", "law", "t_s", "rms_3d_m" | None, "unscored"}]}``, laws sorted;
    None unless two or more laws appear among the segments."""
    by_law: dict[str, list[tuple[str, Any]]] = {}
    for r in reports:
        for seg in r.segments or ():
            by_law.setdefault(seg.law, []).append((r.path, seg))
    if len(by_law) < 2:
        return None
    laws: dict[str, Any] = {}
    for law in sorted(by_law):
        segs = by_law[law]
        scored = [(path, s) for path, s in segs if s.hover is not None]
        n = sum(s.samples for _p, s in scored)
        dur = sum(s.window_s[1] - s.window_s[0] for _p, s in scored)
        chat = [(s.window_s[1] - s.window_s[0], s.chatter_index) for _p, s in scored if s.chatter_index is not None]
        cw = sum(w for w, _c in chat)
        laws[law] = {
            "segments": len(segs), "scored": len(scored), "files": len({p for p, _s in segs}),
            "scored_s": dur, "samples": n,
            "rms_3d_m": math.sqrt(sum(s.samples * s.hover.rms_3d_m ** 2 for _p, s in scored) / n) if n else None,
            "max_abs_m": max((s.hover.max_abs_m for _p, s in scored), default=None),
            "fraction_within_0p1": sum(s.samples * s.hover.fraction_within_0p1 for _p, s in scored) / n if n else None,
            "chatter_index": [sum(w * c[i] for w, c in chat) / cw for i in range(4)] if cw > 0 else None,
            "window_sources": sorted({s.hover.window_source for _p, s in scored}),
        }
    rows = [{"file": r.path, "law": s.law, "t_s": s.t_s, "duration_s": s.duration_s,
             "rms_3d_m": None if s.hover is None else s.hover.rms_3d_m, "unscored": s.unscored}
            for r in reports for s in r.segments or ()]
    return {"laws": laws, "segments": rows}


def render_comparison(table: dict[str, Any]) -> str:
    """The comparison as text: one line per law, then a note on whole-record windows when any is pooled."""
    def f(v: float | None, fmt: str = ".4f") -> str:
        return "-" if v is None else format(v, fmt)

    lines = ["law comparison over the law segments (rms and fraction pooled over the scored samples):",
             f"  {'law':<6} {'segs':>5} {'files':>5} {'scored s':>8} {'rms_3d m':>9} {'max m':>7} {'in 0.1 m':>8}"
             "  chatter U1 U2 U3 U4 [/s]"]
    whole = []
    for law, t in table["laws"].items():
        chat = "-" if t["chatter_index"] is None else " ".join(f"{v:.3g}" for v in t["chatter_index"])
        lines.append(f"  {law:<6} {t['scored']:>2}/{t['segments']:<2} {t['files']:>5} {t['scored_s']:>8.1f} "
                     f"{f(t['rms_3d_m']):>9} {f(t['max_abs_m'], '.3f'):>7} {f(t['fraction_within_0p1'], '.2f'):>8}"
                     f"  {chat}")
        if WINDOW_WHOLE_RECORD in t["window_sources"]:
            whole.append(law)
    unscored = [s for s in table["segments"] if s["rms_3d_m"] is None]
    if unscored:
        lines.append(f"  not scored: {len(unscored)} segment(s) ("
                     + ", ".join(f"{s['law']} {s['duration_s']:.2f} s" for s in unscored) + ")")
    if whole:
        lines.append(f"  whole-record windows (no gust found; take-off included) pooled for: {', '.join(whole)}")
    return "\n".join(lines)
