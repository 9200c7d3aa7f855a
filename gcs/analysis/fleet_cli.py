"""``gcs analyse ... --summary PATH.parquet | --workers N | --scheduler ADDR``: the files on Dask, one task each.

Every input gives rows: a bad one (missing, not MCAP, truncated beyond use, no position data) one row with its
``error`` and its own ``gcs analyse: error: ...`` line on stderr, never the end of the run. Then the text
reports of the analysed files (as without Dask), the per-law table when the files carry two or more laws
(stdout; stderr with ``--json -``), the JSON (``files`` as without Dask, plus ``laws``: the table, and
``laws_left_out``) and the summary. A file scored over the whole record because no gust was found in it (its
``window_source`` "whole-record") gets a ``gcs analyse: warning: ...`` line on stderr and stays out of the table,
whose last line says how many were left out and why. Exit status as without Dask: 0 all analysed, 1 some,
2 none (the summary is still written), 2 for a bad option or an unreachable scheduler. Ctrl+C: ``gcs.analysis.cli.run``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from controllers.metrics import WINDOW_WHOLE_RECORD
from gcs.analysis.cli import Count, _expand, _fail, print_reports, write_json
from gcs.analysis.cluster import SchedulerError, run_tasks
from gcs.analysis.fleet import law_table, left_out, render_left_out, render_table, summary_row, write_summary


def run_fleet(args: argparse.Namespace, count: Count | None = None) -> int:
    """Expand the inputs, analyse the files on Dask, write the outputs; the exit status. ``count`` follows the
    progress (for the line after Ctrl+C)."""
    count = Count() if count is None else count
    rows: list[tuple[int, dict[str, Any]]] = []  # (place among the inputs' files, row)
    paths: list[str] = []
    for given in args.files:
        files, error = _expand(given)
        if error is not None:
            _fail(error)
            rows.append((len(paths), summary_row(str(given), None, error)))
        paths += [str(p) for p in files]
    prefixes = [f"{k}_{Path(p).stem}" if len(paths) > 1 else Path(p).stem for k, p in enumerate(paths)]
    count.total = len(paths)

    def progress(done: int, _total: int) -> None:
        count.done = done

    try:
        results = run_tasks(paths, workers=args.workers, scheduler=args.scheduler, objective=args.objective,
                            window=args.window, plot_dir=None if args.plot is None else str(args.plot),
                            plot_prefixes=prefixes, progress=progress)
    except SchedulerError as exc:
        return _fail(str(exc))
    reports, pngs = [], []
    for k, res in enumerate(results):
        if res.error is not None:
            _fail(res.error)
        else:
            reports.append(res.report)
            pngs += res.pngs
            _warn_whole_record(res.report)
        rows.append((k, summary_row(res.path, res.report, res.error)))
    rows.sort(key=lambda kr: kr[0])  # stable: an input's error row stays before the files that follow it
    ordered = [r for _k, r in rows]
    table, out = law_table(ordered), left_out(ordered)
    count.writing = True
    if reports:
        _outputs(args, reports, table, out, pngs)
    if args.summary is not None:
        write_summary(args.summary, ordered)
    if not reports:
        return 2
    return 1 if any(r["error"] is not None for r in ordered) else 0


def _warn_whole_record(report: Any) -> None:
    """The warning line of a file scored over the whole record (no gust found)."""
    h = report.hover
    if h.window_source == WINDOW_WHOLE_RECORD:
        print(f"gcs analyse: warning: {report.path}: no gust in its wind samples, hover window is the whole record "
              f"({h.window_s[0]:.2f}:{h.window_s[1]:.2f} s, take-off included); left out of the per-law table",
              file=sys.stderr)


def _outputs(args: argparse.Namespace, reports: list[Any], table: dict[str, Any] | None,
             out: list[dict[str, Any]], pngs: list[str]) -> None:
    info = sys.stderr if args.json == "-" else sys.stdout
    print_reports(args, reports)
    gap = "\n" if info is sys.stdout else ""
    if table is not None:
        print(gap + render_table(table) + ("\n" + render_left_out(out) if out else ""), file=info)
    elif out:  # the files left out may be why there is no table
        print(gap + "no per-law table (it needs two or more laws among the files that count):\n"
              + render_left_out(out), file=info)
    from gcs.analysis.compare import comparison, render_comparison

    segs = comparison(reports)  # the law segments' comparison, as without Dask
    if segs is not None:
        print(gap + render_comparison(segs), file=info)
    if args.json is not None:
        extra: dict[str, Any] = {} if table is None else {"laws": table}
        extra = {**extra, "laws_left_out": out} if table is not None or out else extra
        write_json(args.json, reports, {**extra, **({} if segs is None else {"comparison": segs})} or None)
    for png in pngs:
        print(f"wrote {png}", file=info)
