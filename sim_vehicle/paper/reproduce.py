"""``sim-vehicle reproduce``: run a paper scenario for each law and compute the paper's figures.

The JSON written here is a stable contract (README, "reproduce JSON"): no wall-clock or date fields, so
the same seed gives byte-identical files.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from controllers import metrics
from controllers.errors import ControllerParamError
from controllers.params import ControlParams
from sim_vehicle.paper.scenarios import SCENARIOS, Scenario
from sim_vehicle.paper.simulate import Trajectory, simulate
from sim_vehicle.presets import load_tunings

REPRODUCIBLE = ("sim1", "sim2", "exp1")
DEFAULT_LAWS = ("csmc", "tsta", "astrl")

#: The paper's own numbers (Table 3) and claims. Table 3 names SMC/STA/ASTA = CSMC/TSTA/ASTRL.
PAPER: dict[str, dict[str, Any]] = {
    "sim1": {
        "source": "Table 3 (arrival and settling measured from the step at 4 s; overshoot column = peak)",
        "csmc": {"arrival_s": 3.60, "peak_deg": 50.57, "settling_2pct_s": 7.05},
        "tsta": {"arrival_s": 3.47, "peak_deg": 37.17, "settling_2pct_s": 5.11},
        "astrl": {"arrival_s": 3.47, "peak_deg": 30.82, "settling_2pct_s": 4.41},
    },
    "sim2": {
        "source": "Section 5.2 (qualitative; the paper gives no numbers)",
        "claims": [
            "ASTRL converges fastest in x and y and handles z best",
            "TSTA and ASTRL roll and pitch are less perturbed than CSMC",
            "CSMC inputs chatter; TSTA and ASTRL inputs are continuous",
        ],
    },
    "exp1": {
        "source": "Section 5, Experiment I on a Parrot Mambo (qualitative; no table)",
        "claims": [
            "every law keeps a bounded hover error under a 3-5 m/s fan gust",
            "ASTRL stays closest to the waypoint",
            "CSMC keeps a steady z error",
        ],
    },
}


@dataclass(frozen=True)
class LawRun:
    """One law's run: its name, its gains, its trajectory and the seed of its noise and wind draws."""

    law: str
    params: ControlParams
    traj: Trajectory
    seed: int = 0


def _none_if_nan(v: float | None) -> float | None:
    return None if v is None or not math.isfinite(v) else float(v)


#: sim1's figures per law, in the JSON's order (README, "reproduce JSON").
SIM1_KEYS = ("arrival_s", "t98_s", "peak_deg", "settling_2pct_s", "settling_5pct_s", "chatter_count",
             "chatter_amplitude")


def sim1_metrics(scenario: Scenario, tr: Trajectory) -> dict[str, Any]:
    """Table 3 figures for the roll step (degrees, times from the step instant)."""
    t_step = float(scenario.meta["t_step_s"])  # type: ignore[arg-type]
    amp = float(scenario.meta["step_deg"])  # type: ignore[arg-type]
    phi = np.degrees(tr.x[:, 3])
    if tr.t_s[-1] < t_step:
        return dict.fromkeys(SIM1_KEYS)
    k2 = metrics.settling_index(tr.t_s, phi, amp, 0.02 * amp, t_step)
    u2 = tr.u[:, 1]
    return {
        "arrival_s": metrics.arrival_time(tr.t_s, phi, amp, t_step),
        "t98_s": metrics.rise_time(tr.t_s, phi, 0.0, amp, t_step, 0.98),
        "peak_deg": metrics.peak(tr.t_s, phi, t_step),
        "settling_2pct_s": metrics.settling_time(tr.t_s, phi, amp, amp, t_step, 0.02),
        "settling_5pct_s": metrics.settling_time(tr.t_s, phi, amp, amp, t_step, 0.05),
        "chatter_count": None if k2 is None else metrics.chatter_count(u2, k2),
        "chatter_amplitude": None if k2 is None else metrics.chatter_amplitude(u2, k2),
    }


def metric_window(tr: Trajectory, h_s: float, t0: float, t1: float) -> tuple[float, float]:
    """The spec's window clipped to the run [0, duration]; when nothing of it is left, the last 40 % of it."""
    end = float(round(tr.t_s[-1] / h_s) + 1) * h_s
    if t0 < end - h_s / 2:
        return t0, min(t1, end)
    return min(0.6 * end, float(tr.t_s[-1])), end


def sim2_metrics(scenario: Scenario, tr: Trajectory) -> dict[str, Any]:
    """Tracking figures for the circle: convergence, RMS over 60-100 s, tilt, input ranges, chattering."""
    ref = scenario.reference(tr.t_s)
    e = tr.x[:, :3] - ref[:, :3]
    t0, t1 = metric_window(tr, scenario.h_s, *scenario.window_s)
    sel = (tr.t_s >= t0) & (tr.t_s <= t1)
    return {
        "convergence_s": metrics.convergence_time(tr.t_s, np.linalg.norm(e, axis=1), 0.1),
        "rms_m": [float(v) for v in metrics.rms(e[sel])],
        "max_tilt_deg": float(np.degrees(np.max(np.abs(tr.x[:, 3:5])))),
        "u_min": [float(v) for v in tr.u.min(axis=0)],
        "u_max": [float(v) for v in tr.u.max(axis=0)],
        "chatter_index": metrics.chatter_index(tr.t_s, tr.u, t0, t1),
        "window_s": [t0, t1],
    }


def exp1_metrics(scenario: Scenario, tr: Trajectory, params: ControlParams) -> dict[str, Any]:
    """The hover score over the gust window, plus how often each input sat on its limit there."""
    t0, t1 = metric_window(tr, scenario.h_s, *scenario.window_s)
    objective = tuple(scenario.meta["objective_enu_m"])  # type: ignore[arg-type]
    hs = metrics.hover_score(tr.t_s, tr.x[:, :3], objective, window_s=(t0, t1))  # type: ignore[arg-type]
    sel = (tr.t_s >= t0) & (tr.t_s <= t1)
    return {"hover": hs.to_dict(), "u_on_limit_fraction": on_limit_fraction(tr.u[sel], params)}


def on_limit_fraction(u: np.ndarray, params: ControlParams) -> list[float]:
    """Share of samples at which each input (U1..U4) equals its lower or upper saturation limit."""
    lo, hi = np.asarray(params.u_min), np.asarray(params.u_max)
    tol = 1e-9 * np.maximum(1.0, np.abs(hi - lo))
    on = (np.abs(u - lo) <= tol) | (np.abs(u - hi) <= tol)
    return [float(v) for v in on.mean(axis=0)]


def reproduce(name: str, laws: tuple[str, ...], *, preset_name: str | None = None, seed: int = 0,
              duration_s: float | None = None) -> tuple[dict[str, Any], list[LawRun]]:
    """Run scenario ``name`` for each law; returns the JSON document and the runs (for plots).

    ``preset_name``: a preset name or a preset file (``sim_vehicle.presets``; None: the scenario's); the JSON's
    ``preset`` is it as given. Raises ``sim_vehicle.presets.PresetError``."""
    scenario = SCENARIOS[name]()
    pname = preset_name or scenario.preset
    tunings = load_tunings(pname)
    unknown = [law for law in laws if law not in tunings]
    if unknown:
        raise ControllerParamError(f"unknown law {', '.join(unknown)}; choose from {', '.join(tunings)}")
    runs = [LawRun(law, tunings[law], simulate(scenario, tunings[law], seed=seed, duration_s=duration_s), seed)
            for law in laws]
    out_laws: dict[str, Any] = {}
    for r in runs:
        if name == "sim1":
            out_laws[r.law] = sim1_metrics(scenario, r.traj)
        elif name == "sim2":
            out_laws[r.law] = sim2_metrics(scenario, r.traj)
        else:
            out_laws[r.law] = exp1_metrics(scenario, r.traj, r.params)
    doc = {
        "scenario": name,
        "seed": seed,
        "preset": pname,
        "duration_s": round(runs[0].traj.t_s.size * scenario.h_s, 9) if runs else None,  # steps x h, no float noise
        "laws": out_laws,
        "paper": PAPER[name],
    }
    return doc, runs


def _fmt(v: Any, unit: str = "") -> str:
    if v is None:
        return "—"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if v != 0.0 and (abs(v) < 0.01 or abs(v) >= 1e4):
            return f"{v:.3g}{unit}"
        return f"{v:.3f}{unit}"
    if isinstance(v, list):
        return "[" + ", ".join(_fmt(x) for x in v) + "]"
    return str(v)


def format_table(doc: dict[str, Any]) -> str:
    """Human-readable table: per law, ours beside the paper's figure where the paper has one."""
    name, laws, paper = doc["scenario"], doc["laws"], doc["paper"]
    lines = [f"{name}  preset={doc['preset']}  seed={doc['seed']}  duration={_fmt(doc['duration_s'])} s",
             f"paper: {paper['source']}"]
    for law, m in laws.items():
        lines.append(f"  {law}")
        flat = m["hover"] | {"u_on_limit_fraction": m["u_on_limit_fraction"]} if "hover" in m else m
        for key, val in flat.items():
            ref = paper.get(law, {}).get(key) if isinstance(paper.get(law), dict) else None
            beside = f"   (paper {_fmt(ref)})" if ref is not None else ""
            lines.append(f"    {key:24s} {_fmt(val)}{beside}")
    for claim in paper.get("claims", []):
        lines.append(f"  paper claims: {claim}")
    return "\n".join(lines)


def to_json_text(doc: dict[str, Any]) -> str:
    """Deterministic JSON (NaN and ±inf as null)."""
    import json

    def clean(v: Any) -> Any:
        if isinstance(v, float):
            return v if math.isfinite(v) else None
        if isinstance(v, dict):
            return {k: clean(x) for k, x in v.items()}
        if isinstance(v, list | tuple):
            return [clean(x) for x in v]
        return v

    return json.dumps(clean(doc), indent=2, allow_nan=False) + "\n"
