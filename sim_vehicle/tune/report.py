"""``sim-vehicle tune``'s outputs: ``preset.json`` (a complete preset every ``--preset`` reads), ``report.json``
(every trial, the start and the tuned gains on the training and the held-out seeds) and the printed table.

Both files are deterministic: no wall-clock field, the bootstrap CIs seeded (``controllers.metrics``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from controllers.params import ControlParams
from controllers.presets import PRESET_NAMES
from sim_vehicle.paper.scenarios import SCENARIOS
from sim_vehicle.presets import PresetError, read_preset_meta, write_preset
from sim_vehicle.tune.objective import ON_LIMIT_MAX, ON_LIMIT_METRIC, summary
from sim_vehicle.tune.space import C_ATT, MULTIPLIER_RANGE
from sim_vehicle.tune.tuner import TuneResult


def _duration_s(result: TuneResult) -> float:
    c = result.config
    return c.duration_s if c.duration_s is not None else SCENARIOS[c.scenario]().duration_s


def _figures(result: TuneResult, label: str) -> dict[str, Any]:
    rows = result.rows
    return {part: (summary(rows[(label, part)]) if (label, part) in rows else None) for part in ("train", "test")}


def build_report(result: TuneResult) -> dict[str, Any]:
    """The ``report.json`` document (the README's "sim-vehicle tune" gives every key)."""
    c = result.config
    doc: dict[str, Any] = {
        "law": c.law, "scenario": c.scenario, "airframe": c.airframe, "start_preset": c.start,
        "train_seeds": list(c.train_seeds), "test_seeds": list(c.test_seeds), "duration_s": _duration_s(result),
        "sampler": {"name": "TPESampler", "seed": c.seed}, "trials_requested": c.trials, "same_c": c.same_c,
        "constraint": {"metric": ON_LIMIT_METRIC, "max": ON_LIMIT_MAX},
        "search_space": {g.name: list(MULTIPLIER_RANGE) for g in result.groups},
    }
    if c.same_c:
        doc["fixed"] = {"c[3:6]": [result.start["astrl"].c[i] for i in C_ATT]}
    doc |= {
        "trials": [t.to_json() for t in result.trials],
        "feasible_trials": sum(t.score.feasible for t in result.trials),
        "best_trial": None if result.best is None else result.best.number,
        "start": _figures(result, "start"), "tuned": _figures(result, "tuned"),
        "interrupted": result.interrupted,
    }
    return doc


def _chain(start: str) -> list[dict[str, Any]]:
    """The ``tuned`` entries of the start file and of the files it was tuned from (``--start`` chains), without
    their own ``before`` lists: oldest first."""
    if start in PRESET_NAMES:
        return []
    try:
        tuned = read_preset_meta(start)
    except PresetError:
        return []
    if not tuned:
        return []
    before = tuned.get("before")
    own = {k: v for k, v in tuned.items() if k != "before"}
    return [*(before if isinstance(before, list) else []), own]


def preset_contents(result: TuneResult) -> tuple[dict[str, ControlParams], str, dict[str, Any]]:
    """What ``preset.json`` holds: every law's Mambo-frame gains (the tuned law's replaced), its name and its
    ``tuned`` metadata (``interrupted``: Ctrl+C stopped the tune, so ``trials`` is fewer than asked; ``before``:
    the ``tuned`` entries of the ``--start`` file chain, oldest first)."""
    c = result.config
    gains = dict(result.start) | {c.law: result.tuned}
    tuned = {"law": c.law, "scenario": c.scenario, "tuned_on_airframe": c.airframe,
             "train_seeds": list(c.train_seeds), "trials": len(result.trials),
             "interrupted": result.interrupted, "start_preset": c.start, "same_c": c.same_c,
             "best_trial": None if result.best is None else result.best.number,
             "multipliers": None if result.best is None else dict(result.best.multipliers),
             "before": _chain(c.start)}
    return gains, f"tuned-{c.law}", tuned


def _f(v: Any) -> str:
    return "—" if v is None else f"{v:.4g}"


def _cells(s: dict[str, Any] | None) -> str:
    if s is None:
        return f"{'(not flown)':>44s}"
    ci = "—" if s["ci95"] is None else f"[{_f(s['ci95'][0])}, {_f(s['ci95'][1])}]"
    return f"{s['n']:4d} {_f(s['mean']):>9s} {ci:>20s} {_f(s['max_on_limit_fraction']):>8s}"


def format_table(doc: dict[str, Any]) -> str:
    """The report as the table ``sim-vehicle tune`` prints."""
    tr, te = doc["train_seeds"], doc["test_seeds"]
    done = len(doc["trials"])
    lines = [f"tune {doc['law']} {doc['scenario']} ({doc['airframe']})  start={doc['start_preset']}"
             f"{'  same-c' if doc['same_c'] else ''}  trials {done}/{doc['trials_requested']}  "
             f"feasible {doc['feasible_trials']}  constraint: {ON_LIMIT_METRIC} <= {doc['constraint']['max']}"]
    head = f"{'n':>4s} {'mean':>9s} {'ci95':>20s} {'on-limit':>8s}"
    lines.append(f"  {'rms_3d_m (m)':12s} {f'train {tr[0]}:{tr[1]}':44s}   test {te[0]}:{te[1]}")
    lines.append(f"  {'':12s} {head}   {head}")
    for label in ("start", "tuned"):
        lines.append(f"  {label:12s} {_cells(doc[label]['train'])}   {_cells(doc[label]['test'])}")
    best = doc["best_trial"]
    if best is None:
        lines.append("  no feasible trial: the start preset is kept")
    else:
        m = doc["trials"][best]["params"]
        lines.append(f"  best trial {best}: " + "  ".join(f"{k}={v:.4g}" for k, v in m.items()))
    if doc["interrupted"]:
        lines.append("  interrupted: figures after the last finished trial were not flown")
    return "\n".join(lines)


def write_outputs(result: TuneResult, out: Path) -> tuple[Path, Path]:
    """Write ``out/preset.json`` and ``out/report.json``; returns their paths."""
    from sim_vehicle.paper.reproduce import to_json_text

    out.mkdir(parents=True, exist_ok=True)
    preset_path, report_path = out / "preset.json", out / "report.json"
    gains, name, meta = preset_contents(result)
    write_preset(preset_path, gains, name=name, meta=meta)
    report_path.write_text(to_json_text(build_report(result)))
    return preset_path, report_path
