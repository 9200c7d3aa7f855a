"""``sim-vehicle reproduce all|sim1|sim2|exp1 --report DIR``: one run's whole comparison with the paper.

``build_report`` flies the scenarios (Simulation I also under its model variants, Experiment I under the chosen
preset and under Table 5's), draws every figure into the directory, decides the Section 5 claims
(``sim_vehicle.paper.claims``) and returns one document; ``write_report`` writes it as ``report.json`` and the
page ``report.md`` (``sim_vehicle.paper.report_md``) beside the PNGs. Nothing on the page is pasted: every
number is one of the document's, computed in that run (README "The reproduction report").
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from controllers import metrics
from sim_vehicle.paper.claims import PAPER_LAWS, exp1_claims, sim1_claims, sim2_claims
from sim_vehicle.paper.reproduce import LawRun, metric_window, reproduce, to_json_text
from sim_vehicle.paper.scenarios import SCENARIOS
from sim_vehicle.paper.sim1_models import ModelSpec, parse_models
from sim_vehicle.paper.sim1_table3 import reproduce_models

SCENARIO_ORDER = ("sim1", "sim2", "exp1")
#: The model variants of the report's Table 3 summary when none are given: every single variant at its
#: default parameter, and the two combinations docs/paper.md §12 concludes on.
DEFAULT_MODELS = ("eq1,no-cancel,plant-nodrag,lag,rad,deg-input,deg-plant,sampled,step,sat,x-arm,inertia,no-eq,"
                  "no-eq+plant-nodrag,no-eq+plant-nodrag+x-arm")
#: Experiment I is also flown with the paper's own gains (Table 5), whose results the paper describes.
PAPER_EXP1 = "paper-exp1"
FORMAT = "astrl-report/1"


@dataclass(frozen=True)
class ReportRequest:
    """What to fly: the scenarios, the laws, the preset (None: each scenario's own), seed, duration (None:
    each scenario's), the Simulation I model variants (None: ``DEFAULT_MODELS``) and the command as typed."""

    scenarios: tuple[str, ...]
    laws: tuple[str, ...]
    preset: str | None = None
    seed: int = 0
    duration_s: float | None = None
    models: tuple[ModelSpec, ...] | None = None
    command: str = ""


def exp1_chatter(runs: list[LawRun]) -> dict[str, list[float]]:
    """Each law's total variation per second of U1..U4 over Experiment I's hover window."""
    sc = SCENARIOS["exp1"]()
    out: dict[str, list[float]] = {}
    for r in runs:
        t0, t1 = metric_window(r.traj, sc.h_s, *sc.window_s)
        out[r.law] = metrics.chatter_index(r.traj.t_s, r.traj.u, t0, t1)
    return out


def window_tilt(runs: list[LawRun]) -> dict[str, float]:
    """Each law's max |φ|, |θ| (deg) over Simulation II's metric window: the tracking, not the approach."""
    sc = SCENARIOS["sim2"]()
    out: dict[str, float] = {}
    for r in runs:
        t0, t1 = metric_window(r.traj, sc.h_s, *sc.window_s)
        sel = (r.traj.t_s >= t0) & (r.traj.t_s <= t1)
        out[r.law] = float(np.degrees(np.max(np.abs(r.traj.x[sel, 3:5]))))
    return out


def _draw(name: str, runs: list[LawRun], out_dir: Path | None) -> list[str]:
    if out_dir is None:
        return []
    from sim_vehicle.paper.plots import FIGURES  # matplotlib only when drawing

    return [p.name for p in FIGURES[name](SCENARIOS[name](), runs, out_dir)]


def build_report(req: ReportRequest, fig_dir: Path | None) -> dict[str, Any]:
    """Fly ``req`` and draw its figures into ``fig_dir`` (None: none); returns the report document."""
    laws, seed, dur = req.laws, req.seed, req.duration_s
    doc: dict[str, Any] = {"format": FORMAT, "command": req.command, "seed": req.seed,
                           "duration_s": req.duration_s, "laws": list(laws), "presets": {}, "figures": {},
                           "claims": []}
    if "sim1" in req.scenarios:
        run_doc, runs = reproduce("sim1", laws, preset_name=req.preset, seed=seed, duration_s=dur)
        model_laws = tuple(law for law in laws if law in PAPER_LAWS)
        models = req.models if req.models is not None else parse_models(DEFAULT_MODELS)
        mdoc = (reproduce_models(models, model_laws, preset_name=req.preset, seed=seed, duration_s=dur)[0]
                if model_laws else None)
        doc["presets"]["sim1"] = run_doc["preset"]
        doc["sim1"], doc["sim1_models"] = run_doc, mdoc
        eq1 = mdoc["models"].get("eq1") if mdoc else None
        doc["claims"] += sim1_claims(run_doc, eq1["vs_table3"] if eq1 else None)
        doc["figures"]["sim1"] = _draw("sim1", runs, fig_dir)
    if "sim2" in req.scenarios:
        run_doc, runs = reproduce("sim2", laws, preset_name=req.preset, seed=seed, duration_s=dur)
        doc["presets"]["sim2"] = run_doc["preset"]
        doc["sim2"] = run_doc
        doc["sim2_window_tilt_deg"] = window_tilt(runs)
        doc["claims"] += sim2_claims(run_doc, doc["sim2_window_tilt_deg"])
        doc["figures"]["sim2"] = _draw("sim2", runs, fig_dir)
    if "exp1" in req.scenarios:
        main = req.preset or SCENARIOS["exp1"]().preset
        doc["presets"]["exp1"] = [main] + ([PAPER_EXP1] if main != PAPER_EXP1 else [])
        doc["exp1"], doc["exp1_chatter_index"] = {}, {}
        for i, name in enumerate(doc["presets"]["exp1"]):
            run_doc, runs = reproduce("exp1", laws, preset_name=name, seed=seed, duration_s=dur)
            doc["exp1"][name], doc["exp1_chatter_index"][name] = run_doc, exp1_chatter(runs)
            doc["claims"] += exp1_claims(run_doc, doc["exp1_chatter_index"][name], name)
            if i == 0:  # the figures are of the first preset's runs
                doc["figures"]["exp1"] = _draw("exp1", runs, fig_dir)
    doc["claims"] = [c.to_dict() for c in doc["claims"]]
    return doc


def check_report_dir(path: Path) -> None:
    """Create ``path`` if needed; SimVehicleError (one line) when the report cannot be written there."""
    import os

    from sim_vehicle.errors import SimVehicleError

    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise SimVehicleError(f"cannot create report directory {path}: {exc.strerror or exc}") from None
    page = path / "report.md"
    if not os.access(path, os.W_OK | os.X_OK) or page.is_dir() or (page.exists() and not os.access(page, os.W_OK)):
        raise SimVehicleError(f"report directory {path} is not writable")


def write_report(doc: dict[str, Any], out_dir: Path) -> list[Path]:
    """``report.md`` and ``report.json`` into ``out_dir`` (its figures are already there)."""
    from sim_vehicle.paper.report_md import render

    page, data = out_dir / "report.md", out_dir / "report.json"
    page.write_text(render(doc))
    data.write_text(to_json_text(doc))
    return [page, data]
