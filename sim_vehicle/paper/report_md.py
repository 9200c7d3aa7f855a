"""The reproduction report's page: ``report.md`` from ``sim_vehicle.paper.report.build_report``'s document.

Only the document's numbers appear (formatted, never typed in); the paper's are ``reproduce.PAPER``'s (Table 3)
and its claims in words. Figures are linked by file name, relative to the page, which sits beside them.
"""

from __future__ import annotations

import math
from typing import Any

from link.law_style import law_style
from sim_vehicle.paper.sim1_table3 import TABLE3_KEYS, fig4_shape, paper_shape

SECTIONS = {"holds": "What holds", "sim1": "Simulation I: the roll step (Table 3, Figs. 3–5)",
            "sim2": "Simulation II: the circle under noise and wind (Figs. 7–10)",
            "exp1": "Experiment I, emulated: hover under a gust (Figs. 12–13)"}
CAPTIONS = {
    "fig3_adaptive_gain.png": "Fig. 3: the adaptive factor L(σ) for several α and β, and the gain K/L(σ)",
    "fig4_sim1_roll.png": "Fig. 4: (A) roll against the 30° step, (B) roll error, and the sliding surface σ4",
    "fig5_sim1_input.png": "Fig. 5: (A) the roll input U2 per law, (B) the roll phase plane with the sliding line",
    "fig7_sim2_noise.png": "Fig. 7: the sensor noise of the runs",
    "fig8_sim2_wind.png": "Fig. 8: the wind velocity per axis",
    "fig9_sim2_tracking.png": "Fig. 9: the path, the position against the reference, the error and the attitude",
    "fig10_sim2_inputs.png": "Fig. 10: U1..U4 per law",
    "sim2_chatter.png": "ours: total variation per second of each input (hatched where an STA law chatters as "
                        "much as CSMC or more)",
    "fig12_exp1_track.png": "Fig. 12: the track in 3-D and x–y, and a zoom of the gust window on the objective",
    "fig13_exp1_position_attitude.png": "Fig. 13: position error per axis, wind, attitude and |e|",
    "exp1_inputs.png": "ours: U1..U4 per law (the paper draws no Experiment I input figure)",
}


def f(v: Any, nd: int = 2) -> str:
    """A number at ``nd`` decimals; '—' for a missing or non-finite one; booleans yes/no."""
    if v is None:
        return "—"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return f"{v:.{nd}f}" if math.isfinite(v) else "—"
    return str(v)


def table(head: list[str], rows: list[list[str]]) -> list[str]:
    """A Markdown table; a ``|`` inside a cell (|e|) is escaped so that it does not split the cell."""
    def row(cells: list[str]) -> str:
        return "| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |"

    return [row(head), "|" + "---|" * len(head)] + [row(r) for r in rows]


def _name(law: str) -> str:
    return law_style(law).label


def _figures(names: list[str]) -> list[str]:
    out: list[str] = []
    for n in names:
        cap = CAPTIONS.get(n, n)
        out += [f"**{cap}** (`{n}`)", "", f"![{cap}]({n})", ""]
    return out or ["(no figures drawn)", ""]


def _holds(claims: list[dict[str, Any]]) -> list[str]:
    verdict = {True: "**holds**", False: "**does not hold**", None: "not decided (a figure is missing)"}
    rows = [[c["scenario"], c["claim"], verdict[c["holds"]], c["rule"], c["evidence"]] for c in claims]
    n_ok = sum(c["holds"] is True for c in claims)
    n_no = sum(c["holds"] is False for c in claims)
    return [f"{n_ok} of the paper's claims hold in this run, {n_no} do not, "
            f"{len(claims) - n_ok - n_no} cannot be decided. The rules are ours (the paper states its claims in "
            "words); each verdict is computed from the tables below.", ""] + table(
        ["scenario", "the paper's claim", "verdict", "rule", "our numbers"], rows) + [""]


def _cell(m: dict[str, Any]) -> str:
    if m.get("diverged_at_s") is not None:
        fs = m.get("fine_step") or {}
        tail = (f"diverges at {f(fs.get('diverged_at_s'))} s" if fs.get("diverged_at_s") is not None else
                " / ".join(f(fs.get(k)) for k in TABLE3_KEYS))
        return f"diverges at {f(m['diverged_at_s'])} s; at h = {fs.get('h_s', 0):g} s: {tail}"
    return " / ".join(f(m.get(k)) for k in TABLE3_KEYS)


def _shape_row(label: str, s: dict[str, Any], laws: list[str], rel: str) -> list[str]:
    over = " ".join(f(s["overshoot"].get(k)) for k in laws)
    return [label, over, f"`{s['peak_order']}`" if s["peak_order"] else "—",
            f"`{s['settling_order']}`" if s["settling_order"] else "—",
            f"`{s['arrival_order']}`" if s["arrival_order"] else "—", rel]


def _sim1(doc: dict[str, Any]) -> list[str]:
    run, mdoc = doc["sim1"], doc.get("sim1_models")
    paper = run["paper"]
    out = [f"Preset `{run['preset']}`, {f(run['duration_s'], 3)} s, step of 30° at 4 s; times from the step. "
           f"Paper: {paper['source']}.", "", "### Table 3, ours beside the paper's", ""]
    rows = []
    for law, m in run["laws"].items():
        ref = paper.get(law, {}) if isinstance(paper.get(law), dict) else {}
        rows.append([_name(law)] + [f"{f(m[k])} ({f(ref.get(k))})" for k in TABLE3_KEYS]
                    + [f(m["t98_s"]), f(m["settling_5pct_s"]), f(m["chatter_count"]), f(m["chatter_amplitude"], 5)])
    out += table(["law", "arrival s (paper)", "peak ° (paper)", "settling 2 % s (paper)", "t98 s", "settling 5 % s",
                  "chatter count", "chatter amplitude N"], rows) + [""]
    laws = [k for k in run["laws"] if k in ("csmc", "tsta", "astrl")]
    out += ["### Fig. 4's shape", "", "Overshoot: the peak leaves the 2 % band above 30°. Orders: ascending, laws "
            "equal at two decimals joined by `=`.", ""]
    out += table(["", f"overshoot {' '.join(_name(k) for k in laws)}", "peak order", "settling order",
                  "arrival order", "worst rel. distance a / p / s"],
                 [_shape_row("Table 3", paper_shape(), laws, "—"),
                  _shape_row("ours", fig4_shape({k: run["laws"][k] for k in laws}, 30.0), laws,
                             _rel(mdoc["models"]["eq1"]) if mdoc and "eq1" in mdoc["models"] else "—")]) + [""]
    if mdoc:
        out += ["### Table 3 model-variant summary", "",
                f"Simulation I under each model variant (README \"Simulation I model variants\"; the sweeps and the "
                f"conclusion: docs/paper.md §12), preset `{mdoc['preset']}`, {f(mdoc['duration_s'], 3)} s. Each law's "
                "cell is arrival / peak / 2 % settling (s, °, s).", ""]
        ps = mdoc["paper"]
        rows = [["Table 3"] + [" / ".join(f(ps[k][x]) for x in TABLE3_KEYS) for k in laws]
                + _shape_row("", ps["fig4"], laws, "—")[1:4] + ["—"]]
        for label, m in mdoc["models"].items():
            rows.append([f"`{label}`"] + [_cell(m["laws"][k]) for k in laws]
                        + _shape_row("", m["fig4"], laws, "")[1:4] + [_rel(m)])
        head = ["model"] + [_name(k) for k in laws] + ["overshoot", "peak order", "settling order",
                                                       "worst rel. a / p / s"]
        out += table(head, rows) + [""]
    return out + ["### Figures", ""] + _figures(doc["figures"].get("sim1", []))


def _rel(m: dict[str, Any]) -> str:
    return " / ".join(f(v) for v in m["vs_table3"]["worst_rel_by_figure"].values())


def _claims_in_words(paper: dict[str, Any]) -> list[str]:
    return [f"Paper: {paper['source']}. Its claims, decided in \"What holds\": "
            + "; ".join(paper.get("claims", [])) + ".", ""]


def _tv_rows(per_law: dict[str, list[float]], prefix: list[str]) -> list[list[str]]:
    return [prefix + [_name(law)] + [f(v, 3) for v in tv] for law, tv in per_law.items()]


def _sim2(doc: dict[str, Any]) -> list[str]:
    run = doc["sim2"]
    w = next(iter(run["laws"].values()))["window_s"] if run["laws"] else [None, None]
    out = [f"Preset `{run['preset']}`, seed {run['seed']}, {f(run['duration_s'], 3)} s; window {f(w[0], 1)}–"
           f"{f(w[1], 1)} s.", ""] + _claims_in_words(run["paper"]) + ["### Figures of merit", ""]
    rows = [[_name(law), f(m["convergence_s"]), ", ".join(f(1000 * v, 1) for v in m["rms_m"]),
             f(m["max_tilt_deg"]), ", ".join(f"[{f(lo, 3)}, {f(hi, 3)}]" for lo, hi in zip(m["u_min"], m["u_max"],
                                                                                            strict=True))]
            for law, m in run["laws"].items()]
    out += table(["law", "convergence s", "RMS error x, y, z mm", "max tilt °", "U1..U4 range (N, N, N, N·m)"],
                 rows) + [""]
    out += ["### Chattering: total variation per second of each input over the window", ""]
    out += table(["law", "U1 N/s", "U2 N/s", "U3 N/s", "U4 N·m/s"],
                 _tv_rows({k: m["chatter_index"] for k, m in run["laws"].items()}, [])) + [""]
    return out + ["### Figures", ""] + _figures(doc["figures"].get("sim2", []))


def _exp1(doc: dict[str, Any]) -> list[str]:
    presets = doc["presets"]["exp1"]
    first = doc["exp1"][presets[0]]
    out = [f"Presets {', '.join(f'`{p}`' for p in presets)}, seed {first['seed']}, {f(first['duration_s'], 3)} s; "
           "the hover score over the gust window; e = position − objective (ENU).", ""]
    out += _claims_in_words(first["paper"]) + ["### Figures of merit", ""]
    rows = []
    for p in presets:
        for law, m in doc["exp1"][p]["laws"].items():
            h = m["hover"]
            rows.append([f"`{p}`", _name(law), f(h["rms_3d_m"], 4), ", ".join(f(v, 4) for v in h["mean_abs_m"]),
                         f(h["max_abs_m"], 3), f(h["steady_state_m"], 4), f(h["fraction_within_0p1"]),
                         f(h["time_to_within_0p1_s"]), ", ".join(f"{100 * v:.0f} %" for v in m["u_on_limit_fraction"])])
    out += table(["preset", "law", "rms_3d_m", "mean |e| e, n, u m", "max |e| m", "steady m",
                  "within 0.1 m", "time to 0.1 m s", "on a limit U1..U4"], rows) + [""]
    out += ["### Chattering: total variation per second of each input over the hover window", ""]
    rows = [r for p in presets for r in _tv_rows(doc["exp1_chatter_index"][p], [f"`{p}`"])]
    out += table(["preset", "law", "U1 N/s", "U2 N/s", "U3 N/s", "U4 N·m/s"], rows) + [""]
    out += ["One seed: the verdicts over 100 held-out seeds, tuned gains and CSMC at the paper's one c included: "
            "the README, \"Experiment I: held-out numbers and the paper's claims\" (bench/heldout_exp1.py).", ""]
    return out + [f"### Figures (preset `{presets[0]}`)", ""] + _figures(doc["figures"].get("exp1", []))


def render(doc: dict[str, Any]) -> str:
    """The Markdown page of a report document."""
    parts = [k for k in ("sim1", "sim2", "exp1") if k in doc]
    dur = "each scenario's own duration" if doc["duration_s"] is None else f"{f(doc['duration_s'], 3)} s"
    presets = "; ".join(f"{k} {', '.join(f'`{p}`' for p in ([v] if isinstance(v, str) else v))}"
                        for k, v in doc["presets"].items())
    out = ["# Reproduction report: Ahn et al., *Drones* 2023, 7, 522, beside our runs", "",
           f"Made by `{doc['command']}`: seed {doc['seed']}, laws {', '.join(doc['laws'])}, {dur}; presets: "
           f"{presets}. Every number on this page was computed by that run; the paper's values beside ours are its "
           "Table 3 (the paper gives Simulation II and Experiment I in words).", "",
           "Contents: " + " · ".join(f"[{SECTIONS[k]}](#{_anchor(SECTIONS[k])})" for k in ["holds", *parts]), "",
           f"## {SECTIONS['holds']}", ""] + _holds(doc["claims"])
    render_part = {"sim1": _sim1, "sim2": _sim2, "exp1": _exp1}
    for k in parts:
        out += [f"## {SECTIONS[k]}", ""] + render_part[k](doc)
    return "\n".join(out).rstrip() + "\n"


def _anchor(title: str) -> str:
    """GitHub's heading anchor: lower case, punctuation dropped, spaces to hyphens."""
    keep = "".join(ch for ch in title.lower() if ch.isalnum() or ch in " -_")
    return keep.replace(" ", "-")
