"""``sim-vehicle tune`` in this process (tiny: 2 seeds of 7 s, a few trials): the search space, the constraint,
determinism, report.json, preset.json through ``sim-vehicle campaign``, and the bad inputs (one line, exit 2)."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from controllers.errors import ControllerParamError
from controllers.params import LAW_NAMES, laws_using
from controllers.presets import preset
from sim_vehicle.campaign import CampaignSpec, run_campaign
from sim_vehicle.campaign.spec import load_preset
from sim_vehicle.cli import main
from sim_vehicle.tune import GROUPS, MULTIPLIER_RANGE, TuneConfig, TuneError, build_report, run_tune, search_groups
from sim_vehicle.tune import tuner as tuner_module
from sim_vehicle.tune.objective import ON_LIMIT_MAX, Flyer, score
from sim_vehicle.tune.report import preset_contents
from sim_vehicle.tune.space import apply_multipliers, with_same_c
from tests.cli_main import call_main

TINY = {"train_seeds": (0, 2), "test_seeds": (10, 12), "trials": 3, "duration_s": 7.0}
TINY_ARGV = ["--scenario", "exp1", "--train-seeds", "0:2", "--test-seeds", "10:12", "--trials", "3",
             "--duration", "7", "--workers", "0"]


def _mean_rms(spec: CampaignSpec) -> float:
    return float(np.mean([r["rms_3d_m"] for r in run_campaign(spec).rows]))


@pytest.mark.parametrize("law", LAW_NAMES)
def test_each_group_scales_exactly_its_entries(law: str) -> None:
    base = preset("default", law)
    for g in GROUPS[law]:
        p = apply_multipliers(base, (g,), {g.name: 2.0})
        for name in ("c", "k", "k1", "k2", "pid_kp", "pid_ki", "pid_kd"):
            for i, (new, old) in enumerate(zip(getattr(p, name), getattr(base, name), strict=True)):
                assert new == (2.0 * old if name == g.field and i in g.indices else old), (g.name, name, i)
    everything = {g.name: 1.0 for g in GROUPS[law]}
    assert apply_multipliers(base, GROUPS[law], everything) == base  # all 1.0 is the start, exactly


def test_trial_zero_is_the_start_exactly_and_flies_its_campaign() -> None:
    result = run_tune(TuneConfig(law="astrl", **TINY))  # type: ignore[arg-type]
    t0 = result.trials[0]
    assert t0.multipliers == {g.name: 1.0 for g in GROUPS["astrl"]}
    assert t0.gains == preset("default", "astrl")
    plain = CampaignSpec("exp1", ("astrl",), (0, 2), duration_s=7.0)  # sim-vehicle campaign, default preset
    assert t0.score.mean_rms_3d_m == _mean_rms(plain)
    lo, hi = MULTIPLIER_RANGE
    for t in result.trials[1:]:
        assert all(lo <= m <= hi for m in t.multipliers.values()) and t.multipliers != t0.multipliers


def test_same_c_fixes_csmcs_attitude_slope_to_astrls() -> None:
    names = [g.name for g in search_groups("csmc", same_c=True)]
    assert "c_att" not in names and names == [g.name for g in GROUPS["csmc"] if g.name != "c_att"]
    result = run_tune(TuneConfig(law="csmc", same_c=True, **TINY))  # type: ignore[arg-type]
    astrl_c = preset("default", "astrl").c
    assert preset("default", "csmc").c[3:] != astrl_c[3:]  # the test means something
    for t in result.trials:
        assert t.gains is not None and t.gains.c[3:] == astrl_c[3:]
    assert result.trials[0].gains == with_same_c(preset("default", "csmc"), preset("default", "astrl"))
    doc = build_report(result)
    assert doc["same_c"] is True and doc["fixed"] == {"c[3:6]": list(astrl_c[3:])}
    assert "c_att" not in doc["search_space"]
    with pytest.raises(TuneError, match="--same-c is for csmc only"):
        TuneConfig(law="astrl", same_c=True).validate()


def test_a_proposal_that_saturates_is_infeasible() -> None:
    start = preset("default", "csmc")
    flyer = Flyer(scenario="exp1", law="csmc", airframe="mambo", duration_s=7.0)
    calm = score(flyer.fly(start, (0, 2)).rows)
    hard = score(flyer.fly(apply_multipliers(start, GROUPS["csmc"], {g.name: 4.0 for g in GROUPS["csmc"]}),
                           (0, 2)).rows)
    assert calm.feasible and calm.max_on_limit_fraction is not None and calm.max_on_limit_fraction <= ON_LIMIT_MAX
    assert hard.max_on_limit_fraction is not None and hard.max_on_limit_fraction > 0.2
    assert not hard.feasible and hard.mean_rms_3d_m is not None  # finite error, but on a limit too long
    assert hard.constraints()["on_limit"] > 0.0 >= calm.constraints()["on_limit"]


def test_a_diverged_run_makes_the_gain_set_infeasible() -> None:
    ok = {"rms_3d_m": 0.05, "u_on_limit_fraction": [0.0, 0.01, 0.0, 0.0]}
    for bad in (math.nan, math.inf, None):
        s = score([ok, ok | {"rms_3d_m": bad}])
        assert s.n_diverged == 1 and s.mean_rms_3d_m is None and not s.feasible
        assert s.constraints()["diverged"] == 0.5
    assert score([ok, ok]).feasible and score([ok, ok]).constraints() == {"on_limit": 0.01 - ON_LIMIT_MAX,
                                                                          "diverged": 0.0}


def test_rejected_gains_are_an_infeasible_trial_not_a_crash(monkeypatch: pytest.MonkeyPatch) -> None:
    real = tuner_module.apply_multipliers

    def reject_after_the_start(base, groups, multipliers):  # type: ignore[no-untyped-def]
        if any(m != 1.0 for m in multipliers.values()):
            raise ControllerParamError("k1 (super-twisting gain) must be > 0")
        return real(base, groups, multipliers)

    monkeypatch.setattr(tuner_module, "apply_multipliers", reject_after_the_start)
    result = run_tune(TuneConfig(law="astrl", **TINY))  # type: ignore[arg-type]
    assert len(result.trials) == 3 and result.best is not None and result.best.number == 0
    doc = build_report(result)
    assert [t["feasible"] for t in doc["trials"]] == [True, False, False]
    assert doc["trials"][1]["train_rms_3d_m"] is None and doc["trials"][1]["max_on_limit_fraction"] is None


ASTRL_ARGV = ["tune", "--law", "astrl", *TINY_ARGV]


@pytest.fixture(scope="module")
def tuned(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``sim-vehicle tune --law astrl`` (tiny) once for this module's tests: its output directory."""
    out = tmp_path_factory.mktemp("tune") / "astrl"
    assert main([*ASTRL_ARGV, "--out", str(out)]) == 0
    return out


def test_same_arguments_give_the_same_bytes(tuned: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, stdout, err = call_main(main, [*ASTRL_ARGV, "--out", tmp_path / "again"], capsys)
    assert code == 0, err
    assert "wrote" in stdout and "tuned" in stdout
    assert len([ln for ln in err.splitlines() if ln.startswith("tune astrl trial")]) == 3
    for name in ("preset.json", "report.json"):
        assert (tmp_path / "again" / name).read_bytes() == (tuned / name).read_bytes(), name
    other = run_tune(TuneConfig(law="astrl", seed=1, **TINY))  # type: ignore[arg-type]  # other proposals
    assert other.trials[1].multipliers != json.loads((tuned / "report.json").read_text())["trials"][1]["params"]


def test_report_schema_and_figures(tuned: Path) -> None:
    doc = json.loads((tuned / "report.json").read_text())
    assert list(doc) == ["law", "scenario", "airframe", "start_preset", "train_seeds", "test_seeds", "duration_s",
                         "sampler", "trials_requested", "same_c", "constraint", "search_space", "trials",
                         "feasible_trials", "best_trial", "start", "tuned", "interrupted"]
    assert doc["constraint"] == {"metric": "u_on_limit_fraction", "max": 0.05}
    assert doc["search_space"] == {g.name: [0.25, 4.0] for g in GROUPS["astrl"]}
    assert (doc["train_seeds"], doc["test_seeds"], doc["duration_s"]) == ([0, 2], [10, 12], 7.0)
    trials = doc["trials"]
    assert [t["number"] for t in trials] == [0, 1, 2] and not doc["interrupted"]
    for t in trials:
        assert list(t) == ["number", "params", "train_rms_3d_m", "feasible", "max_on_limit_fraction"]
        assert t["feasible"] == (t["train_rms_3d_m"] is not None and t["max_on_limit_fraction"] <= 0.05)
    feasible = [t for t in trials if t["feasible"]]
    best = min(feasible, key=lambda t: t["train_rms_3d_m"])
    assert doc["best_trial"] == best["number"] != 0  # the tiny run found better gains than the start
    assert doc["feasible_trials"] == len(feasible)
    assert doc["tuned"]["train"]["mean"] == best["train_rms_3d_m"]
    assert doc["start"]["train"]["mean"] == trials[0]["train_rms_3d_m"]
    for label in ("start", "tuned"):
        for part in ("train", "test"):
            s = doc[label][part]
            assert list(s) == ["n", "mean", "ci95", "max_on_limit_fraction", "diverged"]
            assert s["n"] == 2 and s["diverged"] == 0 and s["ci95"][0] <= s["mean"] <= s["ci95"][1]
    test_start = CampaignSpec("exp1", ("astrl",), (10, 12), duration_s=7.0)
    assert doc["start"]["test"]["mean"] == _mean_rms(test_start)  # the held-out seeds, flown as a campaign


def test_preset_json_flies_in_campaign_and_keeps_the_other_laws(tuned: Path, tmp_path: Path,
                                                                capsys: pytest.CaptureFixture[str]) -> None:
    out = tuned
    doc, path = json.loads((out / "report.json").read_text()), out / "preset.json"
    pre = json.loads(path.read_text())
    assert pre["format"] == "astrl-preset/1" and pre["name"] == "tuned-astrl" and pre["airframe"] == "mambo"
    assert pre["tuned"]["law"] == "astrl" and pre["tuned"]["best_trial"] == doc["best_trial"]
    assert pre["tuned"]["interrupted"] is False and pre["tuned"]["trials"] == doc["trials_requested"]
    assert list(pre["laws"]) == list(LAW_NAMES)
    for law in ("csmc", "tsta", "pid"):  # not tuned: the start's gains, complete
        assert pre["laws"][law] == preset("default", law).to_dict() and load_preset(str(path), law) == preset(
            "default", law)
    assert load_preset(str(path), "astrl") != preset("default", "astrl")
    for seeds, part in (("0:2", "train"), ("10:12", "test")):
        code, _, err = call_main(main, ["campaign", "exp1", "--laws", "astrl", "--seeds", seeds, "--duration", "7",
                                        "--preset", path, "--workers", "0", "--out", tmp_path / f"c-{part}"], capsys)
        assert code == 0, err
        camp = json.loads((tmp_path / f"c-{part}" / "report.json").read_text())
        assert camp["laws"]["astrl"]["rms_3d_m"]["mean"] == doc["tuned"][part]["mean"]  # the very same figure


def test_start_chains_presets_into_one_complete_file(tuned: Path, tmp_path: Path,
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    first = tuned / "preset.json"
    out = tmp_path / "pid"
    code, _, err = call_main(main, ["tune", "--law", "pid", *TINY_ARGV, "--start", first, "--out", out], capsys)
    assert code == 0, err
    a, b = json.loads(first.read_text()), json.loads((out / "preset.json").read_text())
    assert b["laws"]["astrl"] == a["laws"]["astrl"]  # the first law's tuned gains are kept
    assert b["laws"]["csmc"] == a["laws"]["csmc"] == preset("default", "csmc").to_dict()
    assert b["tuned"]["law"] == "pid" and b["tuned"]["start_preset"] == str(first)
    assert b["tuned"]["before"] == [{k: v for k, v in a["tuned"].items() if k != "before"}]
    assert a["tuned"]["before"] == []  # the first was tuned from a named preset


def test_iris_trial_zero_is_the_rescaled_start() -> None:
    result = run_tune(replace(TuneConfig(law="tsta", airframe="iris", **TINY), trials=1))  # type: ignore[arg-type]
    assert result.trials[0].gains == preset("default", "tsta")  # Mambo frame in the preset
    iris = CampaignSpec("exp1", ("tsta",), (0, 2), airframe="iris", duration_s=7.0)
    mambo = CampaignSpec("exp1", ("tsta",), (0, 2), duration_s=7.0)
    assert result.trials[0].score.mean_rms_3d_m == _mean_rms(iris) != _mean_rms(mambo)


def test_ctrl_c_keeps_the_trials_done() -> None:
    def progress(rec, total, best):  # type: ignore[no-untyped-def]
        if rec.number == 1:
            raise KeyboardInterrupt

    result = run_tune(TuneConfig(law="pid", **TINY), progress=progress)  # type: ignore[arg-type]
    assert result.interrupted and [t.number for t in result.trials] == [0, 1]
    doc = build_report(result)
    assert doc["interrupted"] is True and doc["start"]["test"] is None and doc["tuned"]["test"] is None
    assert doc["start"]["train"]["mean"] == doc["trials"][0]["train_rms_3d_m"]  # flown before the interrupt
    _, _, meta = preset_contents(result)
    assert meta["interrupted"] is True and meta["trials"] == 2  # preset.json says so too


BAD = [
    (["--law", "astrl", "--scenario", "exp1", "--train-seeds", "4:4"], "empty seed range"),
    (["--law", "astrl", "--scenario", "exp1", "--test-seeds", "9:3"], "empty seed range"),
    (["--law", "astrl", "--scenario", "exp1", "--train-seeds", "0:10", "--test-seeds", "5:20"], "overlap"),
    (["--law", "astrl", "--scenario", "exp1", "--trials", "0"], "trials must be"),
    (["--law", "nope", "--scenario", "exp1"], "unknown law 'nope'"),
    (["--law", "astrl", "--scenario", "exp1", "--start", "nosuch"], "unknown preset 'nosuch'"),
    (["--law", "astrl", "--scenario", "exp1", "--airframe", "x500"], "invalid choice"),
    (["--law", "astrl", "--scenario", "sim2"], "exp1 only"),
    (["--law", "astrl", "--scenario", "exp1", "--same-c"], "--same-c is for csmc only"),
    (["--law", "astrl", "--scenario", "exp1", "--workers", "-1"], "workers must be"),
    (["--law", "astrl", "--scenario", "exp1", "--duration", "-3"], "duration must be"),
    (["--law", "astrl"], "--scenario"),
]


@pytest.mark.parametrize(("argv", "message"), BAD, ids=[" ".join(a) for a, _ in BAD])
def test_bad_input_is_one_line_and_exit_2(argv: list[str], message: str, tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    workers = [] if "--workers" in argv else ["--workers", "0"]
    code, _, err = call_main(main, ["tune", *argv, *workers, "--out", tmp_path / "o"], capsys)
    assert code == 2
    assert message in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "o").exists()  # nothing was written


def test_an_output_path_that_is_a_file_is_one_line_and_exit_2(tmp_path: Path,
                                                               capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "f").write_text("keep me")
    code, _, err = call_main(main, ["tune", "--law", "pid", *TINY_ARGV, "--out", tmp_path / "f"], capsys)
    assert code == 2 and "not a directory" in err and len(err.strip().splitlines()) == 1, err
    assert (tmp_path / "f").read_text() == "keep me"


@pytest.mark.parametrize("law", LAW_NAMES)
def test_every_searched_group_is_a_field_its_law_reads(law: str) -> None:
    assert all(law in laws_using(g.field) for g in GROUPS[law])
