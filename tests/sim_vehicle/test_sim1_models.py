"""Simulation I model variants (``reproduce sim1 --model``, docs/paper.md §12): the roll loop is the kernel's loop
when nothing changes, every variant runs, and each one's computed orderings. No Table 3 number of the paper is
asserted as an output of ours."""

from __future__ import annotations

import json
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from controllers.presets import PAPER_SIM1
from sim_vehicle.cli import main
from sim_vehicle.errors import SimParamError
from sim_vehicle.paper.reproduce import SIM1_KEYS, reproduce
from sim_vehicle.paper.scenarios import sim1
from sim_vehicle.paper.sim1_models import VARIANTS, parse_models, roll_loop, setup_for, spec
from sim_vehicle.paper.sim1_table3 import order, reproduce_models
from sim_vehicle.paper.simulate import simulate
from tests.cli_main import call_main

LAWS = ("csmc", "tsta", "astrl")


@cache
def figures(label: str, duration_s: float = 20.0) -> dict[str, Any]:
    """The model document of one variant (all three laws; 20 s, or shorter where the figures settle earlier)."""
    doc, _ = reproduce_models(parse_models(label), LAWS, duration_s=duration_s)
    return doc["models"][next(iter(doc["models"]))]  # type: ignore[no-any-return]


def fig(label: str, law: str, key: str, duration_s: float = 20.0) -> Any:
    return figures(label, duration_s)["laws"][law][key]


@pytest.mark.parametrize("law", LAWS)
def test_the_roll_loop_unchanged_is_the_kernels_run_bit_for_bit(law: str) -> None:
    sc, p = sim1(), PAPER_SIM1.with_law(law)
    a = simulate(sc, p, duration_s=8.0)
    b, diverged = roll_loop(sc, setup_for(spec("eq1"), sc, p), 8.0)
    assert diverged is None
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.u, b.u)
    np.testing.assert_array_equal(a.w, b.w)


def test_every_variant_runs_and_gives_every_field() -> None:
    for name in VARIANTS:
        m = figures(name, 5.0)
        assert set(m) == {"model", "h_s", "laws", "fig4", "vs_table3"}
        assert m["model"]["name"] == name and m["model"]["parts"][0]["summary"] == VARIANTS[name].summary
        for law in LAWS:
            assert set(m["laws"][law]) == set(SIM1_KEYS) | {"diverged_at_s", "fine_step"}
        assert set(m["fig4"]) == {"overshoot", "arrival_order", "peak_order", "settling_order"}
        assert set(m["vs_table3"]) == {"ours_minus_paper", "worst_rel_by_figure", "worst_rel_distance", "missing"}


def test_eq1_under_model_is_the_default_run() -> None:
    doc, _ = reproduce("sim1", LAWS)
    for law in LAWS:
        for key in SIM1_KEYS:
            assert fig("eq1", law, key) == doc["laws"][law][key]
    assert figures("eq1")["fig4"]["overshoot"] == dict.fromkeys(LAWS, False)


def test_no_cancellation_slows_every_law_keeps_the_settling_order_and_lets_the_sta_laws_overshoot() -> None:
    for law in LAWS:
        assert fig("no-cancel", law, "settling_2pct_s") > fig("eq1", law, "settling_2pct_s") + 0.5
    assert figures("no-cancel")["fig4"]["settling_order"] == "astrl<tsta<csmc"
    ov = figures("no-cancel")["fig4"]["overshoot"]
    assert ov == {"csmc": False, "tsta": True, "astrl": True}
    assert fig("no-cancel", "tsta", "peak_deg") > fig("no-cancel", "astrl", "peak_deg")


def test_over_cancelled_drag_and_a_degree_input_diverge_at_any_step() -> None:
    for name in ("plant-nodrag", "deg-input"):
        for law in LAWS:
            assert fig(name, law, "diverged_at_s", 5.0) is not None
            assert fig(name, law, "peak_deg", 5.0) is None
            assert fig(name, law, "fine_step", 5.0)["diverged_at_s"] is not None  # the loop, not the solver


def test_the_lag_overshoots_more_as_tau_grows_and_astrl_at_h_001_is_the_solvers_failure() -> None:
    # τ = 0.02 s: ASTRL's ODE3 run at the paper's step diverges, the 10x finer step does not
    f = fig("lag", "astrl", "fine_step", 8.0)
    assert fig("lag", "astrl", "diverged_at_s", 8.0) is not None and f["diverged_at_s"] is None
    assert f["peak_deg"] > 30.6
    peaks = [fig(f"lag={tau}", "tsta", "peak_deg", 8.0) for tau in (0.05, 0.1)]
    assert fig("lag", "tsta", "peak_deg", 8.0) < peaks[0] < peaks[1]
    assert fig("lag=0.1", "csmc", "peak_deg", 8.0) < fig("lag=0.1", "tsta", "peak_deg", 8.0)  # unlike Table 3


def test_radian_gains_leave_csmc_off_the_band_and_the_sta_laws_faster() -> None:
    assert fig("rad", "csmc", "settling_2pct_s") is None
    for law in ("tsta", "astrl"):
        assert fig("rad", law, "settling_2pct_s") < fig("eq1", law, "settling_2pct_s")


def test_sampling_the_step_or_a_finer_step_change_settling_little() -> None:
    for label in ("sampled", "step"):  # every law settles within 3 s of the step at 4 s
        for law in LAWS:
            assert abs(fig(label, law, "settling_2pct_s", 8.0) - fig("eq1", law, "settling_2pct_s")) < 0.1
            assert fig(label, law, "peak_deg", 8.0) < 30.1
    assert figures("step", 8.0)["h_s"] == 0.001


def test_less_roll_authority_slows_every_law_in_the_same_order() -> None:
    for law in LAWS:
        assert fig("x-arm", law, "settling_2pct_s") > fig("eq1", law, "settling_2pct_s")
    assert figures("x-arm")["fig4"]["settling_order"] == "astrl<tsta<csmc"


def test_without_the_equivalent_control_the_order_holds_and_settling_slows() -> None:
    assert figures("no-eq")["fig4"]["settling_order"] == "astrl<tsta<csmc"
    for law in LAWS:
        assert fig("no-eq", law, "settling_2pct_s") > fig("eq1", law, "settling_2pct_s")


def test_the_u2_limit_is_respected() -> None:
    doc, runs = reproduce_models(parse_models("sat=0.05"), LAWS)
    for r in runs["sat=0.05"]:
        assert np.nanmax(np.abs(r.traj.u[:, 1])) <= 0.05 + 1e-12
    assert doc["models"]["sat=0.05"]["fig4"]["settling_order"] is not None


def test_a_combination_applies_both_parts() -> None:
    sc, p = sim1(), PAPER_SIM1.with_law("tsta")
    s = setup_for(parse_models("no-cancel+lag=0.05")[0], sc, p)
    assert s.tau_s == 0.05
    assert s.p[59] == 3.0  # P_DRAG: the controller's model has D = none
    m = figures("no-cancel+lag=0.05", 5.0)
    assert m["model"]["name"] == "no-cancel+lag" and [x["value"] for x in m["model"]["parts"]] == [None, 0.05]


def test_order_joins_laws_equal_at_two_decimals() -> None:
    assert order({"csmc": 3.6, "tsta": 3.47, "astrl": 3.4701}) == "astrl=tsta<csmc"
    assert order({"csmc": 50.57, "tsta": 37.17, "astrl": 30.82}) == "astrl<tsta<csmc"
    assert order({"csmc": 1.0, "tsta": None}) is None


@pytest.mark.parametrize(("text", "needle"), [
    ("lqr", "unknown model 'lqr'"),
    ("lag=-1", "tau must be > 0"),
    ("lag=x", "tau must be a number"),
    ("eq1=3", "takes no value"),
    ("eq1+lag", "cannot be combined"),
    ("lag+lag=0.1", "names a variant twice"),
    ("sampled+step", "both sampled and step"),
    (",", "no model given"),
])
def test_parse_errors_name_the_problem(text: str, needle: str) -> None:
    with pytest.raises(SimParamError, match=needle.replace("(", r"\(")):
        parse_models(text)


@pytest.mark.parametrize(("argv", "needle"), [
    (["reproduce", "sim1", "--model", "lqr"], "unknown model 'lqr'"),
    (["reproduce", "sim1", "--model", "lag=0"], "tau must be > 0"),
    (["reproduce", "sim2", "--model", "lag"], "--model applies to sim1 only"),
    (["reproduce", "exp1", "--model", "eq1"], "--model applies to sim1 only"),
    (["reproduce", "sim1", "--law", "astrl,pid", "--model", "lag"], "pid has no Table 3 row"),
])
def test_bad_model_arguments_give_one_line_and_exit_2(argv: list[str], needle: str,
                                                      capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = call_main(main, argv, capsys)
    assert code == 2
    assert err.count("\n") == 1 and needle in err and err.startswith("sim-vehicle reproduce: error:")
    assert out == ""


def test_model_json_through_the_command(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "m.json"
    code, out, _ = call_main(main, ["reproduce", "sim1", "--law", "tsta,astrl", "--model", "eq1",
                                    "--model", "no-cancel,eq1", "--json", path], capsys)
    assert code == 0 and "no-cancel" in out
    doc = json.loads(path.read_text())
    assert set(doc) == {"scenario", "seed", "preset", "duration_s", "models", "paper"}
    assert list(doc["models"]) == ["eq1", "no-cancel"]  # a model named twice runs once
    assert list(doc["models"]["eq1"]["laws"]) == ["tsta", "astrl"]
    assert doc["paper"]["fig4"]["peak_order"] == "astrl<tsta<csmc"  # the paper's shape, from its Table 3
    d = doc["models"]["eq1"]["vs_table3"]["ours_minus_paper"]["astrl"]["settling_2pct_s"]
    assert d == pytest.approx(doc["models"]["eq1"]["laws"]["astrl"]["settling_2pct_s"]
                              - doc["paper"]["astrl"]["settling_2pct_s"])


def test_a_bare_reaching_law_on_a_drag_free_plant_gives_the_papers_peak_order_and_more_with_more_inertia() -> None:
    base = "no-eq+plant-nodrag"
    m = figures(base, 10.0)
    assert m["fig4"]["peak_order"] == "astrl<tsta<csmc" and m["fig4"]["settling_order"] == "astrl<tsta<csmc"
    assert m["fig4"]["overshoot"]["csmc"] and m["fig4"]["overshoot"]["tsta"]
    for law in LAWS:  # the sweep of docs/paper.md §12: every peak grows with the plant's inertia
        peaks = [fig(f"{base}+inertia={k}", law, "peak_deg", 10.0) for k in (2, 4)]
        assert fig(base, law, "peak_deg", 10.0) < peaks[0] < peaks[1]
        assert fig(f"{base}+inertia=4", law, "arrival_s", 10.0) < 2.5  # but it arrives earlier than Table 3 says


def test_no_eq_leaves_only_the_reaching_term_in_either_gain_frame() -> None:
    from dataclasses import replace

    from controllers.law import control_step
    from sim_vehicle.paper.sim1_models import LoopSetup, _Loop

    sc = sim1()
    for frame in ("accel", "actuator"):
        p = replace(PAPER_SIM1.with_law("csmc"), frame=(frame,) * 6)
        s = setup_for(spec("no-eq"), sc, p)
        assert isinstance(s, LoopSetup) and s.no_eq
        lp = _Loop(s)
        y = np.zeros(22)
        y[9] = 0.3  # a roll rate: the equivalent control would add −c·ė and cancel the drag
        ref = sc.reference(np.array([5.0]))[0]
        lp.law(5.0, y, ref)
        u_full, _, diag = control_step(5.0, y[:12], y[12:18], ref, s.p)
        r = p.k[3] * np.sign(diag[3])  # CSMC's reaching term, in the frame's units
        want = -(p.model.Ix / p.model.l) * r / (180 / np.pi) if frame == "accel" else -r
        assert lp.u[1] == pytest.approx(want) and lp.u[1] != pytest.approx(u_full[1])


def test_plot_with_models_writes_one_directory_per_model_and_none_for_a_diverged_one(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = call_main(main, ["reproduce", "sim1", "--model", "no-cancel,deg-input", "--duration", "6",
                                    "--plot", tmp_path], capsys)
    assert code == 0
    pngs = sorted(p.name for p in (tmp_path / "no-cancel").glob("*.png"))
    assert "fig4_sim1_roll.png" in pngs and "fig5_sim1_input.png" in pngs
    assert all((tmp_path / "no-cancel" / n).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for n in pngs)
    assert not (tmp_path / "deg-input").exists() and "deg-input: not drawn (a law diverged)" in out
