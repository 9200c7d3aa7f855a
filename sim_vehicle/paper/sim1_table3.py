"""``sim-vehicle reproduce sim1 --model ...``: each Simulation I variant against Table 3 and Fig. 4's shape.

The JSON is documented in the README ("reproduce JSON", model runs). Every figure is computed from a run; the
paper's side (``PAPER["sim1"]``) is only compared with.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

from controllers.errors import ControllerParamError
from sim_vehicle.paper.reproduce import PAPER, SIM1_KEYS, LawRun, sim1_metrics
from sim_vehicle.paper.scenarios import SCENARIOS, Scenario
from sim_vehicle.paper.sim1_models import VARIANTS, ModelSpec, roll_loop, setup_for, simulate_model
from sim_vehicle.paper.simulate import Trajectory
from sim_vehicle.presets import load_tunings

TABLE3_KEYS = ("arrival_s", "peak_deg", "settling_2pct_s")
#: A diverged run is flown again with a step this many times finer, to tell the loop from the solver.
FINE_FACTOR = 10


def order(values: dict[str, float | None]) -> str | None:
    """The laws in ascending order of a figure, ``"astrl<tsta<csmc"``; laws equal at the paper's printed
    precision (two decimals) joined by ``=``. None when a law has no value."""
    if not values or any(v is None for v in values.values()):
        return None
    rounded = sorted(((round(float(v), 2), k) for k, v in values.items()), key=lambda p: (p[0], p[1]))  # type: ignore[arg-type]
    out = rounded[0][1]
    for (prev, _), (cur, name) in zip(rounded, rounded[1:], strict=False):
        out += ("=" if cur == prev else "<") + name
    return out


def fig4_shape(per_law: dict[str, dict[str, Any]], step_deg: float) -> dict[str, Any]:
    """Fig. 4's shape from Table 3-type figures: who overshoots (the peak leaves the 2 % band above the step)
    and the order of the laws in arrival, peak and settling."""
    peaks = {k: m.get("peak_deg") for k, m in per_law.items()}
    return {
        "overshoot": {k: None if p is None else bool(p > 1.02 * step_deg) for k, p in peaks.items()},
        "arrival_order": order({k: m.get("arrival_s") for k, m in per_law.items()}),
        "peak_order": order(peaks),
        "settling_order": order({k: m.get("settling_2pct_s") for k, m in per_law.items()}),
    }


def vs_table3(per_law: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """Ours minus the paper per law and Table 3 figure; the worst relative distance |ours − paper|/paper per
    figure (over the laws) and over all nine; ``missing``: figures the runs do not have (an arrival never
    reached, a diverged run)."""
    paper = PAPER["sim1"]
    diff: dict[str, dict[str, float | None]] = {}
    rel: dict[str, list[float]] = {k: [] for k in TABLE3_KEYS}
    missing = 0
    for law, m in per_law.items():
        ref = paper.get(law)
        if not isinstance(ref, dict):
            continue
        diff[law] = {}
        for key in TABLE3_KEYS:
            ours = m.get(key)
            if ours is None:
                diff[law][key] = None
                missing += 1
                continue
            diff[law][key] = float(ours) - float(ref[key])
            rel[key].append(abs(float(ours) - float(ref[key])) / abs(float(ref[key])))
    every = [v for vs in rel.values() for v in vs]
    return {"ours_minus_paper": diff, "worst_rel_by_figure": {k: max(v) if v else None for k, v in rel.items()},
            "worst_rel_distance": max(every) if every else None, "missing": missing}


def _metrics(scenario: Scenario, tr: Trajectory, diverged: float | None) -> dict[str, Any]:
    m = sim1_metrics(scenario, tr) if diverged is None else dict.fromkeys(SIM1_KEYS)
    m["diverged_at_s"] = diverged
    return m


def _part_doc(name: str, value: float | None) -> dict[str, Any]:
    v = VARIANTS[name]
    return {"name": name, "summary": v.summary, "param": v.param, "value": value, "unit": v.unit or None,
            "source": v.source or None}


def run_model(spec: ModelSpec, scenario: Scenario, tunings: dict[str, Any], laws: tuple[str, ...],
              duration_s: float) -> tuple[dict[str, Any], list[LawRun]]:
    """One variant for every law: its figures, their distance to Table 3, Fig. 4's shape; and the runs."""
    out_laws: dict[str, Any] = {}
    runs: list[LawRun] = []
    h_used = scenario.h_s
    for law in laws:
        params = tunings[law]
        tr, div = simulate_model(spec, scenario, params, duration_s)
        m = _metrics(scenario, tr, div)
        m["fine_step"] = None
        if div is not None:  # the loop or the solver? the same loop with a 10x finer step
            setup = setup_for(spec, scenario, params)
            fine = replace(setup, h_s=setup.h_s / FINE_FACTOR)
            ftr, fdiv = roll_loop(scenario, fine, duration_s)
            fm = _metrics(scenario, ftr, fdiv)
            m["fine_step"] = {"h_s": fine.h_s, "diverged_at_s": fdiv} | {k: fm[k] for k in TABLE3_KEYS}
        if spec.name != "eq1":
            h_used = setup_for(spec, scenario, params).h_s
        out_laws[law] = m
        runs.append(LawRun(law, params, tr))
    doc = {
        "model": {"name": spec.name, "parts": [_part_doc(n, x) for n, x in spec.parts]},
        "h_s": h_used,
        "laws": out_laws,
        "fig4": fig4_shape(out_laws, float(scenario.meta["step_deg"])),  # type: ignore[arg-type]
        "vs_table3": vs_table3(out_laws),
    }
    return doc, runs


def paper_shape() -> dict[str, Any]:
    """Fig. 4's shape as Table 3 gives it (the same rules applied to the paper's numbers)."""
    paper = {k: v for k, v in PAPER["sim1"].items() if isinstance(v, dict)}
    return fig4_shape(paper, 30.0)


def reproduce_models(models: tuple[ModelSpec, ...], laws: tuple[str, ...], *, preset_name: str | None = None,
                     seed: int = 0, duration_s: float | None = None
                     ) -> tuple[dict[str, Any], dict[str, list[LawRun]]]:
    """Simulation I under each variant. Returns the JSON document and the runs per model label."""
    scenario = SCENARIOS["sim1"]()
    pname = preset_name or scenario.preset
    tunings = load_tunings(pname)
    if "pid" in laws:  # the variants change the sliding-mode laws' loop; Table 3 has no PID row
        raise ControllerParamError("--model compares the paper's laws csmc, tsta, astrl; pid has no Table 3 row")
    unknown = [law for law in laws if law not in tunings]
    if unknown:
        raise ControllerParamError(f"unknown law {', '.join(unknown)}; choose from {', '.join(tunings)}")
    d = scenario.duration_s if duration_s is None else duration_s
    out: dict[str, Any] = {}
    all_runs: dict[str, list[LawRun]] = {}
    for spec in models:
        if spec.label in out:
            continue
        out[spec.label], all_runs[spec.label] = run_model(spec, scenario, tunings, laws, d)
    doc = {
        "scenario": "sim1",
        "seed": seed,  # sim1 draws nothing; kept so the document reads like the default run's
        "preset": pname,
        "duration_s": round(d, 9),
        "models": out,
        "paper": PAPER["sim1"] | {"fig4": paper_shape()},
    }
    return doc, all_runs


def _f(v: Any, nd: int = 2) -> str:
    if v is None:
        return "—"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.{nd}f}" if math.isfinite(v) else "—"
    return str(v)


def format_models(doc: dict[str, Any]) -> str:
    """Per model: arrival / peak / settling per law with Table 3 beside, the overshoot and the orders."""
    paper = doc["paper"]
    ps = paper["fig4"]
    lines = [f"sim1 models  preset={doc['preset']}  duration={_f(doc['duration_s'], 3)} s",
             f"paper: {paper['source']}",
             f"paper Fig. 4 shape: overshoot {ps['overshoot']}, peak {ps['peak_order']}, "
             f"settling {ps['settling_order']}, arrival {ps['arrival_order']}"]
    for label, m in doc["models"].items():
        summary = "; ".join(p["summary"] for p in m["model"]["parts"])
        lines.append(f"  {label}: {summary} (h = {m['h_s']:g} s)")
        for law, fig in m["laws"].items():
            ref = paper.get(law, {})
            cells = [f"{k} {_f(fig[k])} ({_f(ref.get(k))})" for k in TABLE3_KEYS]
            note = ""
            if fig["diverged_at_s"] is not None:
                fs = fig["fine_step"]
                note = f"  diverged at {_f(fig['diverged_at_s'])} s; at h = {fs['h_s']:g} s: " + (
                    f"diverged at {_f(fs['diverged_at_s'])} s" if fs["diverged_at_s"] is not None else
                    ", ".join(f"{k} {_f(fs[k])}" for k in TABLE3_KEYS))
            lines.append(f"    {law:6s} " + "  ".join(cells) + note)
        s, vt = m["fig4"], m["vs_table3"]
        lines.append(f"    shape: overshoot {s['overshoot']}, peak {s['peak_order']}, settling "
                     f"{s['settling_order']}, arrival {s['arrival_order']}; worst |ours − paper|/paper "
                     + ", ".join(f"{k} {_f(v)}" for k, v in vt["worst_rel_by_figure"].items())
                     + f" ({vt['missing']} figures missing)")
    return "\n".join(lines)
