"""Closed-loop checks: Simulations I and II against docs/paper.md §5-6, and the default preset's numbers."""

from __future__ import annotations

import numpy as np
import pytest

from controllers import metrics
from controllers.presets import preset
from controllers.reaching_time import simulate_reaching_time, sta_reaching_time
from sim_vehicle.paper.reproduce import on_limit_fraction, reproduce
from sim_vehicle.paper.scenarios import SQUARE_WAYPOINTS_ENU_M, exp1, sim1, square
from sim_vehicle.paper.simulate import simulate, simulate_batch

LAWS = ("csmc", "tsta", "astrl")
ALL_LAWS = ("csmc", "tsta", "astrl", "pid")


@pytest.fixture(scope="module")
def sim1_doc() -> dict:
    doc, _ = reproduce("sim1", LAWS)
    return doc["laws"]


@pytest.fixture(scope="module")
def sim1_runs() -> dict:
    return {law: simulate(sim1(), preset("paper-sim1", law)) for law in LAWS}


def test_sim1_settling_order_astrl_tsta_csmc(sim1_doc: dict) -> None:
    s = {law: sim1_doc[law]["settling_2pct_s"] for law in LAWS}
    assert s["astrl"] < s["tsta"] < s["csmc"]


def test_sim1_magnitudes(sim1_doc: dict) -> None:
    assert sim1_doc["csmc"]["t98_s"] == pytest.approx(2.8, abs=0.3)
    assert sim1_doc["tsta"]["t98_s"] == pytest.approx(1.13, abs=0.1)
    assert sim1_doc["astrl"]["t98_s"] == pytest.approx(0.94, abs=0.1)
    assert sim1_doc["astrl"]["peak_deg"] <= sim1_doc["tsta"]["peak_deg"] + 0.01
    assert sim1_doc["tsta"]["peak_deg"] <= sim1_doc["csmc"]["peak_deg"] + 0.1


def test_sim1_final_error(sim1_runs: dict) -> None:
    final = {law: abs(np.degrees(tr.x[-1, 3]) - 30.0) for law, tr in sim1_runs.items()}
    assert final["tsta"] < 0.05 and final["astrl"] < 0.05 and final["csmc"] < 0.6


def test_sim1_csmc_chatters_ten_times_more(sim1_doc: dict) -> None:
    c = sim1_doc["csmc"]["chatter_count"]
    assert c >= 1000  # ≈ 1300 flips of |ΔU2| ≥ 5e-4 N after settling
    assert c >= 10 * sim1_doc["tsta"]["chatter_count"] and c >= 10 * sim1_doc["astrl"]["chatter_count"]
    assert sim1_doc["csmc"]["chatter_amplitude"] > 10 * sim1_doc["tsta"]["chatter_amplitude"]


def test_r4_closed_loop_reaching_times(sim1_runs: dict) -> None:
    """docs/paper.md §3.5 R-4: CSMC reaches σ4 = 0 at |σ0|/k = 2.50 s after the step; TSTA and ASTRL settle
    |σ4| < 0.05 deg/s before their unperturbed reaching times."""
    h = 0.01
    tr = sim1_runs["csmc"]
    after = tr.t_s > 4.0 + h / 2
    k = np.argmax(after & (np.abs(tr.sigma[:, 3]) <= 0.6 + 1e-9))  # within one CSMC step of the surface
    assert tr.t_s[k] - 4.0 == pytest.approx(150.0 / 60.0, abs=h)
    for law, bound in (("tsta", sta_reaching_time(30, 30, -150)),
                       ("astrl", simulate_reaching_time(30, 30, -150, alpha=0.5, beta=0.9))):
        tr = sim1_runs[law]
        ks = metrics.settling_index(tr.t_s, tr.sigma[:, 3], 0.0, 0.05, 4.0)
        assert ks is not None and tr.t_s[ks] - 4.0 < bound


def test_sim2_convergence_order_and_limits() -> None:
    doc, runs = reproduce("sim2", LAWS)
    c = {law: doc["laws"][law]["convergence_s"] for law in LAWS}
    assert c["astrl"] <= c["tsta"] < c["csmc"]
    assert c["tsta"] < 15.0 and c["csmc"] > 40.0
    p = preset("paper-sim2")
    for r in runs:
        assert np.all(r.traj.u >= np.array(p.u_min)) and np.all(r.traj.u <= np.array(p.u_max))
        assert np.all(np.isfinite(r.traj.x))
    for law in ("tsta", "astrl"):
        assert max(doc["laws"][law]["rms_m"]) < 0.01  # millimetres once converged
        assert 0.5 < doc["laws"][law]["u_min"][0] and doc["laws"][law]["u_max"][0] < 1.0


# ---------------------------------------------------------------- the default preset (full plant)


@pytest.mark.parametrize("law", ALL_LAWS)
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_default_preset_holds_the_objective_under_the_gust(law: str, seed: int) -> None:
    p = preset("default", law)
    sc = exp1()
    tr = simulate(sc, p, seed=seed)
    hs = metrics.hover_score(tr.t_s, tr.x[:, :3], (1.0, 1.0, 1.0), window_s=sc.window_s)
    assert hs.rms_3d_m < 0.3
    hover = (tr.t_s >= 5.0) & (tr.t_s <= 30.0)
    assert max(on_limit_fraction(tr.u[hover], p)) <= 0.05
    assert np.all(np.isfinite(tr.x))
    assert tr.x[499, 2] > 0.8  # it climbed from the ground before the gust


@pytest.mark.parametrize("law", ALL_LAWS)
def test_default_preset_flies_the_square(law: str) -> None:
    sc = square()
    tr = simulate(sc, preset("default", law), seed=0)
    dwell = float(sc.meta["dwell_s"])  # type: ignore[arg-type]
    for i, wp in enumerate(SQUARE_WAYPOINTS_ENU_M):
        seg = (tr.t_s >= i * dwell) & (tr.t_s < (i + 1) * dwell)
        assert np.linalg.norm(tr.x[seg, :3] - np.asarray(wp), axis=1).min() < 0.3


def test_batch_steps_exactly_like_single_runs() -> None:
    p = preset("default", "astrl")
    seeds = [3, 11, 12]
    batch = simulate_batch(exp1(), p, seeds, duration_s=6.0, chunk_steps=37)
    for i, s in enumerate(seeds):
        single = simulate(exp1(), p, seed=s, duration_s=6.0)
        np.testing.assert_array_equal(batch.pos_enu_m[i], single.x[:, :3])
        np.testing.assert_array_equal(batch.u[i], single.u)


def test_same_seed_same_run_other_seed_other_run() -> None:
    p = preset("default", "tsta")
    a = simulate(exp1(), p, seed=5, duration_s=8.0)
    b = simulate(exp1(), p, seed=5, duration_s=8.0)
    c = simulate(exp1(), p, seed=6, duration_s=8.0)
    np.testing.assert_array_equal(a.x, b.x)
    assert not np.array_equal(a.x, c.x)
