"""A campaign's outputs: ``runs.parquet`` (one row per run), ``report.json`` (per law: the runs' count, and per
scalar metric the count of runs where it is defined, their mean, std, median and the 95 % bootstrap CI of the
mean; per pair of laws: the paired difference of ``rms_3d_m`` over the seeds both ran) and the same as a printed
table.

The report is deterministic: the bootstrap draws from a fixed seed, so the same rows give the same bytes.
"""

from __future__ import annotations

import math
from itertools import combinations
from pathlib import Path
from typing import Any

import numpy as np

from controllers.metrics import ci95_of_mean
from sim_vehicle.campaign.runner import PRIMARY_METRIC, Row
from sim_vehicle.campaign.spec import CampaignSpec

ID_COLUMNS = ("law", "seed", "preset", "scenario")


def write_parquet(rows: list[Row], spec: CampaignSpec, path: Path) -> None:
    """``runs.parquet``: ``law``, ``seed`` (int64), ``preset``, ``scenario``, one float64 column per
    ``--param``, then the metrics (float64, list<float64> for vectors, string for text such as
    ``window_source``; null where undefined)."""
    import pyarrow as pa  # type: ignore[import-untyped]
    import pyarrow.parquet as pq  # type: ignore[import-untyped]

    names: list[str] = list(ID_COLUMNS) + list(spec.param_names)
    for row in rows:
        names.extend(k for k in row if k not in names)
    types: list[pa.Field] = []
    for name in names:
        if name in ("law", "preset", "scenario") or any(isinstance(row.get(name), str) for row in rows):
            t = pa.string()  # the ids, and text figures such as the hover score's window_source
        elif name == "seed":
            t = pa.int64()
        elif any(isinstance(row.get(name), list) for row in rows):
            t = pa.list_(pa.float64())
        else:
            t = pa.float64()
        types.append(pa.field(name, t))
    schema = pa.schema(types)
    table = pa.Table.from_pylist([{k: _clean(row.get(k)) for k in names} for row in rows], schema=schema)
    pq.write_table(table, path)


def _clean(v: Any) -> Any:
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, list):
        return [None if isinstance(x, float) and not math.isfinite(x) else x for x in v]
    return v


def scalar_metrics(rows: list[Row], spec: CampaignSpec) -> list[str]:
    """The metrics that are one number per run (the report's statistics are over these)."""
    skip = set(ID_COLUMNS) | set(spec.param_names)
    names: list[str] = []
    for row in rows:
        names.extend(k for k, v in row.items() if k not in skip and k not in names
                     and (v is None or isinstance(v, int | float)) and not isinstance(v, bool))
    return [n for n in names if any(isinstance(r.get(n), int | float) for r in rows)]


def _stats(x: np.ndarray) -> dict[str, Any]:
    """The statistics of one metric over the runs where it is defined (``n`` of them: a run that never got
    within 0.1 m has no ``time_to_within_0p1_s``, so that metric's ``n`` can be below the law's)."""
    return {"n": int(x.size), "mean": float(np.mean(x)), "std": float(np.std(x, ddof=1)) if x.size > 1 else None,
            "median": float(np.median(x)), "ci95": ci95_of_mean(x)}


def group_label(law: str, spec: CampaignSpec, values: tuple[float, ...]) -> str:
    """The report's key of one law at one parameter combination: ``astrl``, or ``astrl k1[0]=2.0`` when swept."""
    swept = ",".join(f"{n}={v!r}" for n, v in zip(spec.param_names, values, strict=True))
    return f"{law} {swept}" if swept else law


def _values(row: Row, spec: CampaignSpec) -> tuple[float, ...]:
    return tuple(float(row[n]) for n in spec.param_names)


def build_report(rows: list[Row], spec: CampaignSpec) -> dict[str, Any]:
    """The ``report.json`` document; ``interrupted`` when fewer rows than runs came back (Ctrl+C)."""
    metrics = scalar_metrics(rows, spec)
    laws: dict[str, Any] = {}
    by_group: dict[tuple[str, tuple[float, ...]], dict[int, Row]] = {}
    for row in rows:
        by_group.setdefault((row["law"], _values(row, spec)), {})[row["seed"]] = row
    for (law, values), seeds in by_group.items():
        entry: dict[str, Any] = {"n": len(seeds)}
        for m in metrics:
            x = np.array([r[m] for r in seeds.values() if isinstance(r.get(m), int | float)
                          and math.isfinite(r[m])], dtype=float)
            entry[m] = _stats(x) if x.size else None
        laws[group_label(law, spec, values)] = entry
    paired: dict[str, Any] = {}
    for values in spec.param_grid():
        present = [law for law in spec.laws if (law, values) in by_group]
        for a, b in combinations(present, 2):
            ra, rb = by_group[(a, values)], by_group[(b, values)]
            common = sorted(s for s in set(ra) & set(rb)
                            if _finite(ra[s].get(PRIMARY_METRIC)) and _finite(rb[s].get(PRIMARY_METRIC)))
            d = np.array([ra[s][PRIMARY_METRIC] - rb[s][PRIMARY_METRIC] for s in common], dtype=float)
            key = group_label(f"{a}-{b}", spec, values)
            paired[key] = {"metric": PRIMARY_METRIC, "n": int(d.size),
                           "mean_diff": float(np.mean(d)) if d.size else None,
                           "ci95": ci95_of_mean(d), "fraction_won": float(np.mean(d < 0.0)) if d.size else None}
    total = len(spec.runs())
    return {"scenario": spec.scenario, "preset": spec.preset_name, "seeds": list(spec.seeds),
            "duration_s": spec.duration_s, "runs_done": len(rows), "runs_total": total,
            "interrupted": len(rows) < total, "laws": laws, "paired": paired}


def _finite(v: Any) -> bool:
    return isinstance(v, int | float) and math.isfinite(v)


def _f(v: Any) -> str:
    return "—" if v is None else f"{v:.4g}"


def format_report(doc: dict[str, Any], total: int, done: int) -> str:
    """The report as a table: one line per law and metric, then the paired differences."""
    lines = [f"campaign {doc['scenario']}  preset={doc['preset']}  seeds={doc['seeds'][0]}:{doc['seeds'][1]}  "
             f"runs {done}/{total}"]
    lines.append(f"  {'law':24s} {'metric':22s} {'n':>5s} {'mean':>10s} {'std':>10s} {'median':>10s}  ci95")
    for label, entry in doc["laws"].items():
        for m, s in entry.items():
            if m == "n" or s is None:
                continue
            ci = "—" if s["ci95"] is None else f"[{_f(s['ci95'][0])}, {_f(s['ci95'][1])}]"
            lines.append(f"  {label:24s} {m:22s} {s['n']:5d} {_f(s['mean']):>10s} {_f(s['std']):>10s} "
                         f"{_f(s['median']):>10s}  {ci}")
    if doc["paired"]:
        lines.append(f"  paired {PRIMARY_METRIC} (a - b over common seeds; won = a lower)")
        for key, p in doc["paired"].items():
            ci = "—" if p["ci95"] is None else f"[{_f(p['ci95'][0])}, {_f(p['ci95'][1])}]"
            lines.append(f"  {key:24s} n={p['n']:<5d} mean_diff={_f(p['mean_diff'])}  ci95={ci}  "
                         f"fraction_won={_f(p['fraction_won'])}")
    return "\n".join(lines)
