"""``sim-vehicle campaign`` in this process (``--workers 0``): rows equal to reproduce's JSON, the parquet and
report formats, parameter sweeps, preset files and the bad inputs (one line, exit 2)."""

from __future__ import annotations

import json
import math
import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from controllers.params import LAW_NAMES, laws_using
from controllers.presets import preset
from sim_vehicle.campaign import CampaignError, CampaignSpec, build_report, run_campaign, run_chunk
from sim_vehicle.campaign.plots import write_plots
from sim_vehicle.campaign.report import format_report
from sim_vehicle.cli import main
from sim_vehicle.paper.reproduce import reproduce, to_json_text
from sim_vehicle.presets import load_preset, params_from_dict
from tests.cli_main import call_main

EXP1_KEYS = ("rms_3d_m", "max_abs_m", "steady_state_m", "fraction_within_0p1", "rms_m", "window_s")


def _reproduce_json(scenario: str, law: str, seed: int, duration_s: float) -> dict:
    """What ``sim-vehicle reproduce SCENARIO --law LAW --seed S --duration D --json`` writes, read back."""
    doc, _ = reproduce(scenario, (law,), seed=seed, duration_s=duration_s)
    return json.loads(to_json_text(doc))["laws"][law]


def test_exp1_rows_are_reproduces_figures_bit_for_bit() -> None:
    spec = CampaignSpec("exp1", ("astrl", "csmc"), (3, 6), duration_s=7.0)
    result = run_campaign(spec)
    assert not result.interrupted and result.total == 6
    assert [(r["law"], r["seed"]) for r in result.rows] == [(law, s) for law in ("astrl", "csmc") for s in (3, 4, 5)]
    for row in result.rows:
        ref = _reproduce_json("exp1", row["law"], row["seed"], 7.0)
        for key in EXP1_KEYS:
            assert row[key] == ref["hover"][key], key
        assert row["u_on_limit_fraction"] == ref["u_on_limit_fraction"]
    assert len({r["rms_3d_m"] for r in result.rows}) == 6  # every seed is its own realization


@pytest.mark.parametrize("scenario", ["sim2", "square"])
def test_tracking_scenarios_carry_reproduces_tracking_figures(scenario: str) -> None:
    result = run_campaign(CampaignSpec(scenario, ("tsta",), (1, 2), duration_s=6.0))
    (row,) = result.rows
    sc_preset = "paper-sim2" if scenario == "sim2" else "default"
    assert row["preset"] == sc_preset and row["scenario"] == scenario
    if scenario == "sim2":
        ref = _reproduce_json("sim2", "tsta", 1, 6.0)
        for key in ("rms_m", "max_tilt_deg", "u_min", "u_max", "chatter_index", "window_s"):
            assert row[key] == ref[key], key
    assert row["rms_3d_m"] == math.sqrt(sum(v * v for v in row["rms_m"]))


def test_cli_writes_the_parquet_and_the_report(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "camp"
    code, stdout, err = call_main(main, ["campaign", "exp1", "--laws", "astrl,csmc", "--seeds", "0:5",
                                         "--duration", "6", "--workers", "0", "--out", out,
                                         "--json", tmp_path / "r.json", "--plot", tmp_path / "plots"], capsys)
    assert code == 0, err
    table = pq.read_table(out / "runs.parquet")
    assert table.column_names[:4] == ["law", "seed", "preset", "scenario"]
    assert str(table.schema.field("seed").type) == "int64"
    assert str(table.schema.field("rms_3d_m").type) == "double"
    assert str(table.schema.field("window_source").type) == "string"  # a text figure of the hover score
    rows = table.to_pylist()
    assert len(rows) == 10 and {r["preset"] for r in rows} == {"default"}
    assert {r["window_source"] for r in rows} == {"given"}  # exp1 scores over the scenario's window
    doc = json.loads((out / "report.json").read_text())
    assert (tmp_path / "r.json").read_bytes() == (out / "report.json").read_bytes()
    for law in ("astrl", "csmc"):
        x = np.array([r["rms_3d_m"] for r in rows if r["law"] == law])
        s = doc["laws"][law]["rms_3d_m"]
        assert doc["laws"][law]["n"] == 5
        assert s["mean"] == pytest.approx(x.mean(), rel=1e-12)
        assert s["median"] == pytest.approx(np.median(x), rel=1e-12)
        assert s["std"] == pytest.approx(x.std(ddof=1), rel=1e-12)
        assert s["ci95"][0] < s["mean"] < s["ci95"][1]
    a = {r["seed"]: r["rms_3d_m"] for r in rows if r["law"] == "astrl"}
    b = {r["seed"]: r["rms_3d_m"] for r in rows if r["law"] == "csmc"}
    d = np.array([a[s] - b[s] for s in sorted(a)])
    paired = doc["paired"]["astrl-csmc"]
    assert paired["mean_diff"] == pytest.approx(d.mean(), rel=1e-12)
    assert paired["fraction_won"] == pytest.approx(float(np.mean(d < 0)))
    assert paired["ci95"][0] <= paired["mean_diff"] <= paired["ci95"][1]
    assert "astrl-csmc" in stdout and "rms_3d_m" in stdout
    assert "10/10 runs" in err  # the progress line
    assert sorted(p.name for p in (tmp_path / "plots").iterdir()) == ["campaign_distributions.png",
                                                                     "campaign_paired.png"]


def test_paired_is_over_the_seeds_both_laws_ran() -> None:
    spec = CampaignSpec("exp1", ("astrl", "pid"), (0, 4))
    rows = [{"law": "astrl", "seed": s, "preset": "default", "scenario": "exp1", "rms_3d_m": 0.1 + s}
            for s in range(4)]
    rows += [{"law": "pid", "seed": s, "preset": "default", "scenario": "exp1", "rms_3d_m": 0.5 * s}
             for s in (1, 2, 3)]  # seed 0 of pid did not finish
    doc = build_report(rows, spec)
    p = doc["paired"]["astrl-pid"]
    d = np.array([(0.1 + s) - 0.5 * s for s in (1, 2, 3)])
    assert p["n"] == 3 and p["mean_diff"] == pytest.approx(d.mean())
    assert p["fraction_won"] == 0.0  # astrl's error is the larger on every common seed
    assert doc["laws"]["astrl"]["n"] == 4 and doc["laws"]["pid"]["n"] == 3


def test_a_metrics_n_counts_the_runs_where_it_is_defined() -> None:
    spec = CampaignSpec("exp1", ("csmc",), (0, 4))
    times = [None, 3.0, None, 5.0]  # two runs never stayed within 0.1 m
    rows = [{"law": "csmc", "seed": s, "preset": "default", "scenario": "exp1", "rms_3d_m": 0.1 + 0.01 * s,
             "time_to_within_0p1_s": t} for s, t in enumerate(times)]
    doc = build_report(rows, spec)
    entry = doc["laws"]["csmc"]
    assert entry["n"] == 4 and entry["rms_3d_m"]["n"] == 4
    assert entry["time_to_within_0p1_s"]["n"] == 2 and entry["time_to_within_0p1_s"]["mean"] == 4.0
    table = format_report(doc, 4, 4).splitlines()
    (line,) = [ln for ln in table if "time_to_within_0p1_s" in ln]
    assert line.split()[2] == "2", line  # the table's n is the metric's, not the law's


def test_param_sweep_is_one_run_per_value_with_its_column(tmp_path: Path,
                                                          capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = call_main(main, ["campaign", "exp1", "--laws", "astrl", "--seeds", "2:4", "--duration", "6",
                                    "--param", "k1[2]=3.0,4.0", "--workers", "0", "--out", tmp_path,
                                    "--plot", tmp_path / "plots"], capsys)
    assert code == 0, err
    assert sorted(p.name for p in (tmp_path / "plots").iterdir()) == ["campaign_distributions.png"]  # one law
    rows = pq.read_table(tmp_path / "runs.parquet").to_pylist()
    assert [(r["k1[2]"], r["seed"]) for r in rows] == [(3.0, 2), (3.0, 3), (4.0, 2), (4.0, 3)]
    base = preset("default", "astrl")
    swept = CampaignSpec("exp1", ("astrl",), (2, 4), params=(("k1[2]", (4.0,)),)).control_params("astrl", (4.0,))
    assert swept.k1 == base.k1[:2] + (4.0,) + base.k1[3:]
    by_value = {v: [r["rms_3d_m"] for r in rows if r["k1[2]"] == v] for v in (3.0, 4.0)}
    assert by_value[3.0] != by_value[4.0]
    doc = json.loads((tmp_path / "report.json").read_text())
    assert set(doc["laws"]) == {"astrl k1[2]=3.0", "astrl k1[2]=4.0"}


def _synthetic_rows(spec: CampaignSpec) -> list[dict]:
    rng = np.random.default_rng(1)
    return [{"law": r.law, "seed": r.seed, "rms_3d_m": float(rng.uniform(0.05, 0.15)),
             **dict(zip(spec.param_names, r.values, strict=True))} for r in spec.runs()]


def test_sweep_plots_are_written_and_grow_with_the_groups(tmp_path: Path) -> None:
    small = CampaignSpec("exp1", ("tsta", "astrl"), (0, 8), params=(("k1[2]", (2.0, 3.0, 4.0)),))
    large = CampaignSpec("exp1", ("csmc", "tsta", "astrl", "pid"), (0, 8),
                         params=(("tilt_max_rad", (0.3, 0.5, 0.8, 1.2)),))
    sizes = {}
    for name, spec in (("small", small), ("large", large)):
        (tmp_path / name).mkdir()
        paths = write_plots(_synthetic_rows(spec), spec, tmp_path / name)
        assert [p.name for p in paths] == ["campaign_distributions.png", "campaign_paired.png"]
        sizes[name] = [plt_image_shape(p) for p in paths]
    (dist_s, pair_s), (dist_l, pair_l) = sizes["small"], sizes["large"]
    assert dist_l[1] > dist_s[1]  # wider: 4 panels of 4 boxes against 2 of 3
    assert pair_l[0] > 2 * pair_s[0]  # 6 law pairs are 6 rows of 4 values, not one row of 24 panels
    assert pair_l[1] < 2 * pair_s[1]


def plt_image_shape(path: Path) -> tuple[int, int]:
    """(height, width) in pixels of a PNG."""
    import matplotlib.image

    return tuple(matplotlib.image.imread(path).shape[:2])  # type: ignore[return-value]


def test_a_preset_file_round_trips_the_gains(tmp_path: Path) -> None:
    tuned = replace(preset("default", "astrl"), k1=(2.5, 2.5, 3.0, 0.03, 0.03, 0.002))
    path = tmp_path / "preset.json"
    path.write_text(json.dumps({"laws": {"astrl": tuned.to_dict()}}))
    assert load_preset(str(path), "astrl") == tuned
    assert load_preset(str(path), "pid") == preset("default", "pid")  # not in the file: default's gains
    assert params_from_dict(tuned.to_dict(), "astrl") == tuned
    a = run_campaign(CampaignSpec("exp1", ("astrl",), (0, 1), preset=str(path), duration_s=6.0)).rows
    b = run_campaign(CampaignSpec("exp1", ("astrl",), (0, 1), duration_s=6.0)).rows
    assert a[0]["preset"] == str(path) and a[0]["rms_3d_m"] != b[0]["rms_3d_m"]


def test_gust_range_changes_the_wind() -> None:
    calm = CampaignSpec("exp1", ("astrl",), (0, 1), duration_s=8.0, gust_m_s=(0.0, 0.0))
    assert all(getattr(w, "speed_max_m_s", 0.0) == 0.0 for w in calm.scenario_obj().winds)
    windy = replace(calm, gust_m_s=(6.0, 8.0))
    assert run_campaign(calm).rows[0]["rms_3d_m"] < run_campaign(windy).rows[0]["rms_3d_m"]


BAD = [
    (["exp1", "--laws", "astrl", "--seeds", "5:5"], "empty seed range"),
    (["exp1", "--laws", "astrl", "--seeds", "6:2"], "empty seed range"),
    (["exp1", "--laws", "astrl", "--seeds", "x"], "seeds must be A:B"),
    (["sim9", "--laws", "astrl", "--seeds", "0:2"], "invalid choice"),
    (["exp1", "--laws", "astrl,foo", "--seeds", "0:2"], "unknown law"),
    (["exp1", "--laws", "astrl", "--seeds", "0:2", "--param", "nope=1"], "unknown parameter 'nope'"),
    (["exp1", "--laws", "astrl", "--seeds", "0:2", "--param", "k1[7]=1"], "k1 has 6 entries"),
    (["exp1", "--laws", "astrl", "--seeds", "0:2", "--param", "alpha=1.5"], "alpha must be in"),
    (["exp1", "--laws", "astrl", "--seeds", "0:2", "--param", "alpha"], "NAME=V1,V2"),
    (["exp1", "--laws", "tsta,astrl", "--seeds", "0:2", "--param", "alpha=0.4,0.5"],
     "parameter alpha is not used by tsta (only astrl read alpha)"),
    (["exp1", "--laws", "all", "--seeds", "0:2", "--param", "c[3]=1,2"],
     "parameter c[3] is not used by pid (only csmc,tsta,astrl read c)"),
    (["exp1", "--laws", "astrl,pid", "--seeds", "0:2", "--param", "u1_floor=0.1", "--param", "k=1,2"],
     "parameter k is not used by astrl,pid (only csmc read k)"),
    (["exp1", "--laws", "astrl", "--seeds", "0:2", "--preset", "nosuch"], "unknown preset 'nosuch'"),
    (["square", "--laws", "astrl", "--seeds", "0:2", "--gust", "1:2"], "no gust"),
    (["exp1", "--laws", "astrl", "--seeds", "0:2", "--gust", "3:1"], "gust must be"),
    (["exp1", "--laws", "astrl", "--seeds", "0:2", "--workers", "-1"], "workers must be"),
]


@pytest.mark.parametrize(("argv", "message"), BAD, ids=[" ".join(a) for a, _ in BAD])
def test_bad_input_is_one_line_and_exit_2(argv: list[str], message: str, tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    code, stdout, err = call_main(main, ["campaign", *argv, "--workers", "0", "--out", tmp_path / "o"]
                                  if "--workers" not in argv else ["campaign", *argv, "--out", tmp_path / "o"],
                                  capsys)
    assert code == 2
    assert message in err and len(err.strip().splitlines()) == 1, err
    assert err.startswith("sim-vehicle campaign: error: "), err  # argparse's and the later checks' alike
    assert not (tmp_path / "o").exists()  # nothing was written


SWEEPABLE = [("alpha", 0.4), ("beta", 0.7), ("l_min", 0.6), ("u1_floor", 0.1), ("tilt_max_rad", 0.5),
             ("c[1]", 2.3), ("k", 2.0), ("k1[2]", 3.3), ("k2", 2.0), ("pid_kp[0]", 3.3), ("pid_ki", 1.0),
             ("pid_kd", 2.0), ("pid_ilim", 0.4), ("u_min[0]", 0.01), ("u_max", 2.5)]


@pytest.mark.parametrize(("name", "value"), SWEEPABLE)
@pytest.mark.parametrize("law", LAW_NAMES)
def test_a_sweep_is_refused_exactly_for_a_law_that_does_not_read_the_field(name: str, value: float,
                                                                           law: str) -> None:
    spec = CampaignSpec("exp1", (law,), (0, 1), params=((name, (value,)),))
    field = name.split("[")[0]
    if law in laws_using(field):
        spec.validate()
        assert spec.control_params(law, (value,)) != spec.base_params(law)  # the sweep changes its gains
    else:
        with pytest.raises(CampaignError, match=rf"^parameter {re.escape(name)} is not used by {law} \(only "):
            spec.validate()


def test_a_bad_preset_file_is_named(tmp_path: Path) -> None:
    path = tmp_path / "p.json"
    path.write_text(json.dumps({"astrl": {"k9": 1.0}}))
    with pytest.raises(CampaignError, match="unknown gain field"):
        CampaignSpec("exp1", ("astrl",), (0, 1), preset=str(path)).validate()


def test_a_task_flies_the_gains_it_is_given_not_a_file_on_the_worker(tmp_path: Path) -> None:
    tuned = replace(preset("default", "astrl"), k1=(2.5, 2.5, 3.0, 0.03, 0.03, 0.002))
    path = tmp_path / "preset.json"
    path.write_text(json.dumps({"astrl": tuned.to_dict()}))
    spec = CampaignSpec("exp1", ("astrl",), (0, 2), preset=str(path), duration_s=6.0)
    here = run_campaign(spec).rows  # resolves the file where the campaign starts
    path.unlink()  # a remote worker has no such file
    assert run_chunk(spec, spec.runs(), tuned) == here


def test_tasks_take_every_run_once_round_robin_over_laws_and_values() -> None:
    from sim_vehicle.campaign.runner import chunks

    spec = CampaignSpec("exp1", ("astrl", "pid"), (0, 7), params=(("k1[0]", (1.0, 2.0)),))
    tasks = chunks(spec.runs(), 1)
    assert sorted((r.law, r.values, r.seed) for t in tasks for r in t) == sorted(
        (r.law, r.values, r.seed) for r in spec.runs())
    assert all(len({(r.law, r.values) for r in t}) == 1 for t in tasks)
    groups = [(t[0].law, t[0].values) for t in tasks]
    assert groups[:4] == [("astrl", (1.0,)), ("astrl", (2.0,)), ("pid", (1.0,)), ("pid", (2.0,))]
    assert [t[0].seed for t in tasks[:4]] == [0, 0, 0, 0]


def test_an_interrupt_keeps_the_runs_that_finished() -> None:
    spec = CampaignSpec("exp1", ("astrl", "csmc"), (0, 3), duration_s=6.0)
    seen: list[int] = []

    def progress(done: int, total: int) -> None:
        seen.append(done)
        if done >= 3:  # the first two tasks (seeds 0 and 1 of astrl, then of csmc) are in: Ctrl+C
            raise KeyboardInterrupt

    result = run_campaign(spec, progress=progress)
    assert result.interrupted and result.total == 6
    # tasks go round robin over the laws, so what finished holds the same seeds of both laws
    assert [(r["law"], r["seed"]) for r in result.rows] == [("astrl", 0), ("astrl", 1), ("csmc", 0), ("csmc", 1)]
    assert result.rows == run_campaign(replace(spec, seeds=(0, 2))).rows
    doc = build_report(result.rows, spec)
    assert doc["interrupted"] and (doc["runs_done"], doc["runs_total"]) == (4, 6)
    assert doc["paired"]["astrl-csmc"]["n"] == 2
    assert not build_report(run_campaign(replace(spec, seeds=(0, 1))).rows, replace(spec, seeds=(0, 1)))["interrupted"]
