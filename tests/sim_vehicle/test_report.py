"""``sim-vehicle reproduce all|SCENARIO --report DIR``: the page's sections, every figure it links written beside
it, its numbers those of the run (report.json), the claims' rules, and a report path that cannot be written.

Short runs, in process; the figures are checked as files, never as pixels."""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import pytest
from markdown_it import MarkdownIt

from sim_vehicle.cli import main
from sim_vehicle.paper import claims
from sim_vehicle.paper.report import ReportRequest, build_report
from sim_vehicle.paper.report_md import SECTIONS, f, render
from sim_vehicle.paper.sim1_models import parse_models
from tests.cli_main import call_main

PNG = b"\x89PNG\r\n\x1a\n"
FIGURES = {
    "sim1": ["fig3_adaptive_gain.png", "fig4_sim1_roll.png", "fig5_sim1_input.png"],
    "sim2": ["fig7_sim2_noise.png", "fig8_sim2_wind.png", "fig9_sim2_tracking.png", "fig10_sim2_inputs.png",
             "sim2_chatter.png"],
    "exp1": ["fig12_exp1_track.png", "fig13_exp1_position_attitude.png", "exp1_inputs.png"],
}
SUBSECTIONS = {
    "sim1": ["### Table 3, ours beside the paper's", "### Fig. 4's shape", "### Table 3 model-variant summary"],
    "sim2": ["### Figures of merit", "### Chattering"],
    "exp1": ["### Figures of merit", "### Chattering"],
}
LINK = re.compile(r"!\[[^\]]*\]\(([^)]+)\)")


def _headings(page: str) -> list[str]:
    return [line for line in page.splitlines() if line.startswith("#")]


def _part(page: str, scenario: str) -> str:
    """The page from the scenario's heading to the next one of its level."""
    start = page.index(f"## {SECTIONS[scenario]}")
    nxt = page.find("\n## ", start + 3)
    return page[start:] if nxt < 0 else page[start:nxt]


def test_all_writes_every_section_and_every_figure_it_links(tmp_path: Path, capsys: pytest.CaptureFixture[str]
                                                            ) -> None:
    out = tmp_path / "rep"
    code, stdout, err = call_main(main, ["reproduce", "all", "--duration", "6", "--model", "eq1,no-eq+plant-nodrag",
                                         "--report", str(out)], capsys)
    assert code == 0, err
    page = (out / "report.md").read_text()
    doc = json.loads((out / "report.json").read_text())
    heads = _headings(page)
    for key in ("holds", "sim1", "sim2", "exp1"):
        assert f"## {SECTIONS[key]}" in heads
    for sc, subs in SUBSECTIONS.items():
        for sub in subs:
            assert sub in _part(page, sc), (sc, sub)
    linked = LINK.findall(page)
    assert sorted(linked) == sorted(n for names in FIGURES.values() for n in names)
    tokens = MarkdownIt("commonmark").enable("table").parse(page)  # as a renderer reads it
    images = [c.attrGet("src") for t in tokens if t.type == "inline" for c in t.children or [] if c.type == "image"]
    assert images == linked
    # What holds, Table 3, Fig. 4's shape, the model variants, sim2's merit and chattering, exp1's merit and chattering
    assert sum(t.type == "table_open" for t in tokens) == 8
    for name in linked:  # relative to the page, beside it
        assert "/" not in name and (out / name).read_bytes()[:8] == PNG
    # the page states how it was made; its numbers are the run's
    assert doc["presets"] == {"sim1": "paper-sim1", "sim2": "paper-sim2", "exp1": ["default", "paper-exp1"]}
    assert "seed 0" in page and "`paper-sim2`" in page and "--duration 6" in page
    for law, m in doc["sim1"]["laws"].items():
        assert f"{f(m['peak_deg'])} ({f(doc['sim1']['paper'][law]['peak_deg'])})" in _part(page, "sim1")
    for m in doc["exp1"]["default"]["laws"].values():
        assert f(m["hover"]["rms_3d_m"], 4) in _part(page, "exp1")
    assert list(doc["sim1_models"]["models"]) == ["eq1", "no-eq+plant-nodrag"]
    holds = _part(page, "holds")
    assert len(doc["claims"]) >= 16
    assert sum(line.startswith("| ") for line in holds.splitlines()) == len(doc["claims"]) + 1  # + the head
    for c in doc["claims"]:
        assert c["evidence"] in holds.replace("\\|", "|")
    assert f"wrote {out / 'report.md'}" in stdout


def test_one_scenario_writes_its_part_and_the_same_json(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    for sc in ("sim1", "exp1"):
        plain, with_report = tmp_path / f"{sc}-plain.json", tmp_path / f"{sc}-report.json"
        assert call_main(main, ["reproduce", sc, "--duration", "6", "--json", str(plain)], capsys)[0] == 0
        args = ["reproduce", sc, "--duration", "6", "--json", str(with_report), "--report", str(tmp_path / sc)]
        if sc == "sim1":
            args += ["--model", "eq1"]
        code, _, err = call_main(main, args, capsys)
        assert code == 0, err
        if sc == "exp1":  # --json is reproduce's own document, unchanged by --report
            assert with_report.read_bytes() == plain.read_bytes()
        else:  # with --model: the model document, as without --report
            assert list(json.loads(with_report.read_text())["models"]) == ["eq1"]
        page = (tmp_path / sc / "report.md").read_text()
        others = [k for k in ("sim1", "sim2", "exp1") if k != sc]
        assert f"## {SECTIONS[sc]}" in page and not any(f"## {SECTIONS[k]}" in page for k in others)
        assert LINK.findall(page) == FIGURES[sc]
        assert all((tmp_path / sc / n).is_file() for n in FIGURES[sc])


def test_the_page_is_the_documents_numbers() -> None:
    req = ReportRequest(("sim1", "exp1"), ("csmc", "tsta", "astrl"), seed=3, duration_s=6.0,
                        models=parse_models("eq1"), command="sim-vehicle reproduce test")
    doc = build_report(req, None)
    page = render(doc)
    assert "(no figures drawn)" in page and "## " + SECTIONS["sim2"] not in page
    assert doc["exp1"]["default"]["seed"] == 3 and "seed 3" in page
    for law, m in doc["sim1"]["laws"].items():
        assert f"| {law.upper()} | {f(m['arrival_s'])} (" in page
    for p in doc["presets"]["exp1"]:
        for law, tv in doc["exp1_chatter_index"][p].items():
            assert " | ".join(f(v, 3) for v in tv) in page, (p, law)
    verdicts = [c["holds"] for c in doc["claims"]]
    n_ok, n_no = verdicts.count(True), verdicts.count(False)
    assert f"{n_ok} of the paper's claims hold in this run, {n_no} do not" in page


def _exp1_doc(z: dict[str, float], rms: dict[str, float]) -> dict[str, Any]:
    return {"laws": {k: {"hover": {"max_abs_m": 0.2, "rms_3d_m": rms[k], "mean_abs_m": [0.1, 0.1, z[k]]}}
                     for k in z}}


def test_claim_rules_decide_on_the_numbers() -> None:
    tv_ok = {"csmc": [3.0, 1.0, 1.0, 2.0], "tsta": [1.0, 0.5, 0.5, 1.0], "astrl": [1.0, 0.5, 0.5, 1.9]}
    tv_u4 = tv_ok | {"astrl": [1.0, 0.5, 0.5, 2.5]}
    z_steady = {"csmc": 0.05, "tsta": 0.002, "astrl": 0.001}
    rms = {"csmc": 0.1, "tsta": 0.05, "astrl": 0.03}
    by_claim = {c.claim: c for c in claims.exp1_claims(_exp1_doc(z_steady, rms), tv_ok, "t")}
    assert by_claim["CSMC keeps a steady z error"].holds is True
    assert by_claim["ASTRL stays closest to the objective"].holds is True
    assert by_claim["TSTA and ASTRL reduce chattering in all inputs"].holds is True
    by_claim = {c.claim: c for c in claims.exp1_claims(_exp1_doc(z_steady | {"csmc": 0.003}, rms | {"astrl": 0.06}),
                                                        tv_u4, "t")}
    assert by_claim["CSMC keeps a steady z error"].holds is False  # above the STA laws' but below 1 cm
    assert by_claim["ASTRL stays closest to the objective"].holds is False
    chat = by_claim["TSTA and ASTRL reduce chattering in all inputs"]
    assert chat.holds is False and chat.evidence.endswith("not in U4")
    lost = _exp1_doc(z_steady | {"csmc": 0.5}, rms)
    lost["laws"]["csmc"]["hover"]["max_abs_m"] = 40.0  # a large z error of a vehicle that lost the point
    z_claim = next(c for c in claims.exp1_claims(lost, tv_ok, "t") if c.claim == "CSMC keeps a steady z error")
    assert z_claim.holds is False and "not holding the point" in z_claim.evidence
    peaks = {"csmc": 50.0, "tsta": 37.0, "astrl": 30.8}
    sim1 = {"laws": {k: {"settling_2pct_s": s, "arrival_s": 3.5, "peak_deg": peaks[k], "chatter_count": 0}
                     for k, s in (("csmc", 7.0), ("tsta", 5.0), ("astrl", 4.0))}}
    c = {x.claim[:20]: x for x in claims.sim1_claims(sim1, None)}
    assert c["ASTRL settles fastes"].holds is True
    assert c["ASTRL and TSTA arriv"].holds is False  # CSMC arrives at the same instant
    assert c["every law overshoots"].holds is True
    assert c["CSMC's input U2 chat"].holds is False  # CSMC does not chatter here
    sim1["laws"]["tsta"]["settling_2pct_s"] = None
    assert claims.sim1_claims(sim1, None)[0].holds is None  # a figure missing: not decided


@pytest.mark.parametrize("make", ["file", "page-is-dir"])
def test_a_report_path_that_cannot_be_written(make: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    if make == "file":
        blocker = tmp_path / "file"
        blocker.write_text("x")
        target = blocker / "sub"
    else:
        target = tmp_path / "rep"
        (target / "report.md").mkdir(parents=True)
    json_path = tmp_path / "out.json"
    code, out, err = call_main(main, ["reproduce", "all", "--json", str(json_path), "--report", str(target)], capsys)
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1, err
    assert lines[0].startswith("sim-vehicle reproduce: error: ") and "report directory" in lines[0]
    assert out == "" and not json_path.exists()  # nothing ran, nothing written


def test_model_with_sim2_report_is_refused_before_anything_runs(tmp_path: Path,
                                                                capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = call_main(main, ["reproduce", "sim2", "--model", "eq1", "--report", str(tmp_path / "r")], capsys)
    assert code == 2 and "--model applies to sim1 only" in err and out == ""
    assert not (tmp_path / "r" / "report.md").exists()


def test_all_without_report_prints_every_table_and_json_dash_is_the_report_document(
        capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = call_main(main, ["reproduce", "all", "--duration", "5", "--model", "eq1", "--json", "-"], capsys)
    assert code == 0, err
    doc = json.loads(out)  # stdout holds the JSON alone; the tables went to stderr
    assert doc["format"] == "astrl-report/1" and doc["figures"] == {"sim1": [], "sim2": [], "exp1": []}
    for head in ("sim1  preset=paper-sim1", "sim2  preset=paper-sim2", "exp1  preset=default",
                 "exp1  preset=paper-exp1"):
        assert head in err
    assert sum(line.startswith("  sim1: ") or line.startswith("  sim2: ") or line.startswith("  exp1 (")
               for line in err.splitlines()) == len(doc["claims"])
