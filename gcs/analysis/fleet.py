"""Many recordings at once (``gcs analyse ... --summary PATH.parquet``, README "gcs analyse"): one summary row per
file and the per-law comparison table of the hover score.

:func:`analyse_task` is what one Dask task runs on a worker (a module-level function, so workers import it by
name): it never raises for a bad file, it returns the error's one-line message instead. :func:`summary_row`
turns its result into a row (the parquet columns, :data:`COLUMNS`), :func:`law_table` groups the rows by law
(mean, std, median and a 95 % bootstrap CI of the mean of ``rms_3d_m``, ``scipy.stats.bootstrap``) and
:func:`render_table` prints it. A file whose hover window fell back to the whole record (no gust in its wind
samples, ``window_source`` "whole-record": take-off included) keeps its row but stays out of the table
(:func:`left_out` lists it, :func:`render_left_out` says so); a ``--window`` makes every file's window "given".
Nothing here starts a process: ``gcs.analysis.cluster`` does.
"""

from __future__ import annotations

import logging
import math
import os
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from controllers.metrics import WINDOW_WHOLE_RECORD, ci95_of_mean
from gcs.analysis.report import FileReport

log = logging.getLogger(__name__)

#: The summary's columns, in order, with their Arrow type names ("string", "double", "int64", "bool").
COLUMNS: tuple[tuple[str, str], ...] = (
    ("file", "string"), ("error", "string"), ("law", "string"),
    ("rms_3d_m", "double"), ("max_abs_m", "double"), ("steady_state_m", "double"),
    ("fraction_within_0p1", "double"), ("time_to_within_0p1_s", "double"),
    ("window_t0_s", "double"), ("window_t1_s", "double"), ("window_source", "string"),
    ("objective_e_m", "double"), ("objective_n_m", "double"), ("objective_u_m", "double"),
    ("received", "int64"), ("lost", "int64"), ("loss_fraction", "double"), ("bursts", "int64"),
    ("longest_burst", "int64"), ("longest_silence_s", "double"), ("link_gaps", "int64"),
    ("duration_s", "double"), ("messages", "int64"), ("recovered", "bool"), ("clock_restarts", "int64"),
    ("skipped_messages", "int64"), ("bogus_timestamps", "int64"),
)


@dataclass(frozen=True)
class TaskResult:
    """What one file gave: its report (None on error), the error's message, the PNGs written on the worker."""

    path: str
    report: FileReport | None
    error: str | None
    pngs: list[str] = field(default_factory=list)


def analyse_task(path: str, objective: Sequence[float] | None = None, window: Sequence[float] | None = None,
                 plot_dir: str | None = None, plot_prefix: str | None = None) -> TaskResult:
    """Analyse one file on a worker (or in-process); a bad file gives ``error``, never an exception."""
    from gcs.analysis.cli import analyse_path

    got, error = analyse_path(Path(path), objective=objective, window=window)
    if got is None:
        return TaskResult(path=path, report=None, error=error)
    flight, report = got
    pngs: list[str] = []
    if plot_dir is not None:
        from gcs.analysis.plots import write_plots

        os.makedirs(plot_dir, exist_ok=True)
        pngs = [str(p) for p in write_plots(flight, report, Path(plot_dir), prefix=plot_prefix or Path(path).stem)]
    return TaskResult(path=path, report=report, error=None, pngs=pngs)


def _link_figures(report: FileReport) -> dict[str, Any]:
    """Received, lost, bursts summed over the file's sources; the longest burst and silence over them."""
    src = report.link.sources
    received = sum(int(s["received"]) for s in src)
    lost = sum(int(s["lost"]) for s in src)
    return {"received": received, "lost": lost,
            "loss_fraction": lost / (received + lost) if received + lost else 0.0,
            "bursts": sum(int(s["bursts"]) for s in src),
            "longest_burst": max((int(s["longest_burst"]) for s in src), default=0),
            "longest_silence_s": float(report.link.longest_silence_s), "link_gaps": len(report.link.gaps)}


def summary_row(path: str, report: FileReport | None, error: str | None = None) -> dict[str, Any]:
    """One row of the summary (every key of :data:`COLUMNS`; None where a file has no such figure)."""
    row: dict[str, Any] = dict.fromkeys(name for name, _type in COLUMNS)
    row["file"] = path
    if report is None:
        row["error"] = error or "cannot be analysed"
        return row
    h = report.hover
    row.update({"law": None if report.controller is None else report.controller.law,
                "rms_3d_m": h.rms_3d_m, "max_abs_m": h.max_abs_m, "steady_state_m": h.steady_state_m,
                "fraction_within_0p1": h.fraction_within_0p1, "time_to_within_0p1_s": h.time_to_within_0p1_s,
                "window_t0_s": h.window_s[0], "window_t1_s": h.window_s[1], "window_source": h.window_source,
                "objective_e_m": h.objective_enu_m[0], "objective_n_m": h.objective_enu_m[1],
                "objective_u_m": h.objective_enu_m[2], "duration_s": report.summary.duration_s,
                "messages": report.messages, "recovered": report.recovered,
                "clock_restarts": report.clock_restarts,
                "skipped_messages": sum((report.skipped_messages or {}).values()),
                "bogus_timestamps": report.bogus_timestamps})
    row.update(_link_figures(report))
    return {k: (float(v) if isinstance(v, np.floating) else v) for k, v in row.items()}


def _scored(r: dict[str, Any]) -> bool:
    """An analysed file that names a law and has a finite score (whatever its window)."""
    v = r.get("rms_3d_m")
    return r.get("error") is None and bool(r.get("law")) and v is not None and math.isfinite(v)


def left_out(rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """``[{"file", "law", "window_source"}]``: the scored files that :func:`law_table` leaves out because their
    window is the whole record (no gust found), in row order."""
    return [{"file": r["file"], "law": r["law"], "window_source": r["window_source"]} for r in rows
            if _scored(r) and r.get("window_source") == WINDOW_WHOLE_RECORD]


def law_table(rows: Sequence[dict[str, Any]]) -> dict[str, dict[str, Any]] | None:
    """``{law: {"n", "rms_3d_m": {"mean", "std", "median", "ci95"}}}`` over the analysed files that name a law,
    have a finite score and a window that is not the whole-record fallback, laws sorted; None unless two or more
    laws are present (nothing to compare)."""
    by_law: dict[str, list[float]] = {}
    for r in rows:
        if _scored(r) and r.get("window_source") != WINDOW_WHOLE_RECORD:
            by_law.setdefault(str(r["law"]), []).append(float(r["rms_3d_m"]))
    if len(by_law) < 2:
        return None
    out: dict[str, dict[str, Any]] = {}
    for law in sorted(by_law):
        x = np.array(by_law[law])
        out[law] = {"n": int(x.size), "rms_3d_m": {
            "mean": float(np.mean(x)), "std": float(np.std(x, ddof=1)) if x.size > 1 else None,
            "median": float(np.median(x)), "ci95": ci95_of_mean(x)}}
    return out


def render_table(table: dict[str, dict[str, Any]]) -> str:
    """The comparison table as text (one line per law; ``-`` where a figure needs two or more files)."""
    def f(v: float | None) -> str:
        return "-" if v is None else f"{v:.4f}"

    lines = ["hover score rms_3d_m per law (95 % bootstrap CI of the mean):",
             f"  {'law':<8} {'n':>4} {'mean':>8} {'std':>8} {'median':>8}  ci95"]
    for law, t in table.items():
        s = t["rms_3d_m"]
        ci = "-" if s["ci95"] is None else f"[{s['ci95'][0]:.4f}, {s['ci95'][1]:.4f}]"
        lines.append(f"  {law:<8} {t['n']:>4} {f(s['mean']):>8} {f(s['std']):>8} {f(s['median']):>8}  {ci}")
    return "\n".join(lines)


def render_left_out(out: Sequence[dict[str, Any]]) -> str:
    """The line that says how many files the table left out and why ("" when none)."""
    if not out:
        return ""
    laws = ", ".join(f"{law} {n}" for law, n in sorted(Counter(str(o["law"]) for o in out).items()))
    return (f"  left out: {len(out)} file(s) ({laws}) with no gust in their wind samples, scored over the whole "
            "record (take-off included); --window T0:T1 scores every file over one window")


def write_summary(path: Path, rows: Sequence[dict[str, Any]]) -> None:
    """Write the rows as a parquet file (pyarrow), through a temporary file renamed into place."""
    import pyarrow as pa  # type: ignore[import-untyped]
    import pyarrow.parquet as pq  # type: ignore[import-untyped]

    types = {"string": pa.string(), "double": pa.float64(), "int64": pa.int64(), "bool": pa.bool_()}
    schema = pa.schema([(name, types[kind]) for name, kind in COLUMNS])
    table = pa.Table.from_pylist([dict(r) for r in rows], schema=schema)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        pq.write_table(table, tmp)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
