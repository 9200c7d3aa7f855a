"""One closed loop: the paper's sampled runs (``simulate``) and the flying vehicle (``PlantSim`` and
``Autopilot``) turn the same seed into the same trajectory; the online gust draws what the scenarios' draws.

The comparison hovers at the objective, so that the vehicle's set-point generator (which smooths every
target change; ``simulate`` feeds the reference directly) is at rest on the target and hands the law exactly
the scenario's hold reference: from there on both paths run the same functions (the law, ``physics.loop``'s
rotor commands and delivery, the plant's ODE3 sub-steps) on the same numbers, so they agree exactly.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from controllers._jit import wait_compiled
from controllers.interface import REF_SIZE, hold_reference
from controllers.law import control_step
from controllers.params import D_SIZE
from controllers.presets import preset
from link.dialect import mav
from link.frames import DEFAULT_HOME
from link.profile import GustCommand
from sim_vehicle.autopilot import flight
from sim_vehicle.autopilot.autopilot import Autopilot
from sim_vehicle.autopilot.modes import LANDED_IN_AIR
from sim_vehicle.autopilot.params import base_specs
from sim_vehicle.paper.scenarios import EXP1_OBJECTIVE_ENU_M, Scenario, exp1
from sim_vehicle.paper.simulate import Trajectory, plant_for, simulate
from sim_vehicle.physics import plant as plant_mod
from sim_vehicle.physics.plant import PlantSim
from sim_vehicle.physics.wind import GaussianWind, GustWind, SteadyWind, WindModel, WindStream
from sim_vehicle.vehicle.wind_control import apply_gust_command, apply_wind_param

GUST_ON_S = 0.5
GUST = GustCommand(3.0, 5.0, 225.0)  # until cleared
DURATION_S = 3.0


def _hover_scenario() -> Scenario:
    x0 = tuple(EXP1_OBJECTIVE_ENU_M) + (0.0,) * 9
    gust = GustWind(speed_min_m_s=GUST.min_m_s, speed_max_m_s=GUST.max_m_s, from_deg=GUST.from_deg,
                    vertical_m_s=GUST.vertical_m_s, t_on_s=GUST_ON_S)
    return replace(exp1(), x0=x0, winds=(gust,), duration_s=DURATION_S)


def _compiled() -> None:
    """The vehicle's kernels compiled (or loaded from the cache) before the comparison, so that it compares
    machine code with machine code (the plain-Python versions agree to rounding, not to the bit)."""
    plant = PlantSim(plant=exp1().plant, rng=np.random.default_rng(0))
    plant_mod.plant_period(plant.x.copy(), np.ones(4), np.zeros(3), plant.q.copy(), 0.01, 5,
                           tuple(a.copy() for a in plant.ws))
    z4, z6 = np.zeros(4), np.zeros(6)
    flight.control(0.0, np.zeros(12), z6.copy(), np.zeros(REF_SIZE), preset("default", "astrl").vector(),
                   z4.copy(), z6.copy(), np.zeros(D_SIZE))
    flight.rotor_commands(np.array([10.0, 0.0, 0.0, 0.0]), 1e-5, 1e-7, 1.0, 1e6, z4.copy())
    flight.wrap_pi(0.0)
    assert wait_compiled(600.0)


def _fly_vehicle(law: str, seed: int, *, sc: Scenario | None = None,
                 wind_params: dict[str, float] | None = None) -> dict[str, np.ndarray]:
    """The vehicle's control path, stepped in-process as ``sim_vehicle.vehicle.core.Vehicle.control`` does:
    measure, ``Autopilot.step``, ``PlantSim.step``; the gust is commanded through the wire's params.

    Generators as ``simulate`` spawns them (noise, then one per wind model): the plant's own generator is
    the noise one, or, with ``wind_params`` (``SIM_WIND_*``: steady wind, then turbulence, then the gust,
    and no sensor noise), the turbulence one; the gust's is the last."""
    sc = _hover_scenario() if sc is None else sc
    params = preset(sc.preset, law)
    seqs = np.random.SeedSequence(seed).spawn(1 + len(sc.winds))
    own = seqs[0 if wind_params is None else 2]
    plant = PlantSim(plant=plant_for(sc, params), rng=np.random.default_rng(own), noise=sc.noise, h_s=sc.h_s,
                     n_sub=sc.n_sub, gust_rng=np.random.default_rng(seqs[-1]))
    for name in wind_params or {}:
        assert apply_wind_param(plant, name, (wind_params or {}).__getitem__)
    plant.x[:] = sc.x0
    af = plant.plant.airframe
    defaults = {s.name: s.default for s in base_specs()}
    ap = Autopilot(tunings={law: params}, law=law, home=DEFAULT_HOME, param=defaults.__getitem__, b=af.b,
                   k=af.k, omega_min=af.omega_min, omega_max=af.omega_max, h_s=sc.h_s)
    ap.step(0.0, plant.x.copy(), 0.0)  # disarmed: sees the true state (no noise drawn), commands nothing
    assert ap.arm(True, force=False) == mav.MAV_RESULT_ACCEPTED  # set-point at rest on the objective
    ap.landed_state = LANDED_IN_AIR  # as after a takeoff to the objective
    n = int(round(DURATION_S / sc.h_s))
    out = {k: np.zeros((n, m)) for k, m in (("x", 12), ("u", 4), ("u_act", 4), ("wind", 3))}
    for k in range(n):
        if k == int(round(GUST_ON_S / sc.h_s)):
            assert apply_gust_command(plant, GUST.to_params()).accepted
        out["x"][k] = plant.x
        w_sq = ap.step(plant.t_s, plant.measure(), k * sc.h_s)
        out["u"][k] = ap.u
        plant.step(w_sq)
        out["u_act"][k], out["wind"][k] = plant.delivered_u, plant.wind_m_s
    return out


def _assert_same(v: dict[str, np.ndarray], tr: Trajectory) -> None:
    np.testing.assert_array_equal(v["wind"], tr.wind_m_s)  # the same wind, drawn online
    np.testing.assert_array_equal(v["u"], tr.u)  # the law's output, after the shared yaw limit
    np.testing.assert_array_equal(v["u_act"], tr.u_act)  # what the rotors delivered
    np.testing.assert_array_equal(v["x"], tr.x)  # the trajectory
    assert np.abs(tr.x[:, :3] - EXP1_OBJECTIVE_ENU_M).max() < 0.5  # and it is a hover, not two equal crashes


@pytest.mark.parametrize("law", ["csmc", "tsta", "astrl", "pid"])
def test_same_seed_same_trajectory_through_simulate_and_the_vehicle(law: str) -> None:
    _compiled()
    seed = 11
    sc = _hover_scenario()
    tr = simulate(sc, preset(sc.preset, law), seed=seed)
    v = _fly_vehicle(law, seed)
    on = tr.t_s >= GUST_ON_S
    assert np.all(np.linalg.norm(tr.wind_m_s[on, :2], axis=1) >= 3.0) and not tr.wind_m_s[~on].any()
    _assert_same(v, tr)
    if law == "csmc":  # its switching saturates the rotors now and then: the yaw limit and idle floor act
        assert _yaw_limited_periods(sc, law, seed, tr) > 10


def _yaw_limited_periods(sc: Scenario, law: str, seed: int, tr: Trajectory) -> int:
    """Periods in which the shared step's yaw limit changed the law's U4 (the step the two loops used to
    differ in: the kernel had no yaw limit and no idle floor), recomputed from the run's states and draws."""
    params = preset(sc.preset, law)
    assert sc.noise is not None
    noise = sc.noise.sample(tr.t_s.size, np.random.default_rng(np.random.SeedSequence(seed).spawn(2)[0]))
    ref = hold_reference(EXP1_OBJECTIVE_ENU_M)
    raw_u4 = [control_step(t, x + n, w, ref, params)[0][3]
              for t, x, n, w in zip(tr.t_s, tr.x, noise, tr.w, strict=True)]
    return int(np.count_nonzero(np.abs(np.array(raw_u4) - tr.u[:, 3]) > 1e-12))


def test_steady_wind_and_turbulence_of_the_sim_wind_params_are_the_scenario_models() -> None:
    """SIM_WIND_SPD/DIR and SIM_WIND_TURB on the vehicle are a scenario's SteadyWind and GaussianWind (bound
    3σ): with the gust on top, the same seed flies the same trajectory (no sensor noise here: the vehicle
    draws noise and turbulence from one generator, a scenario from one each)."""
    _compiled()
    base = _hover_scenario()
    sc = replace(base, noise=None, winds=(SteadyWind(speed_m_s=1.5, from_deg=200.0),
                                          GaussianWind(bound_m_s=(0.75, 0.75, 0.75)), *base.winds))
    tr = simulate(sc, preset(sc.preset, "astrl"), seed=3)
    v = _fly_vehicle("astrl", 3, sc=sc, wind_params={"SIM_WIND_SPD": 1.5, "SIM_WIND_DIR": 200.0,
                                                     "SIM_WIND_TURB": 0.25})
    assert np.unique(tr.wind_m_s, axis=0).shape[0] == tr.t_s.size  # turbulence redrawn every period
    _assert_same(v, tr)


def test_an_other_seed_gives_an_other_trajectory() -> None:
    """The comparison above can fail: the vehicle with another seed leaves the kernel's trajectory."""
    _compiled()
    sc = _hover_scenario()
    tr = simulate(sc, preset(sc.preset, "astrl"), seed=11)
    v = _fly_vehicle("astrl", 12)
    assert np.abs(v["x"][1:, :3] - tr.x[1:, :3]).max() > 1e-6


@pytest.mark.parametrize("model", [
    GustWind(speed_min_m_s=3.0, speed_max_m_s=5.0, from_deg=225.0, vertical_m_s=0.5, t_on_s=0.23,
             t_off_s=2.61),
    GaussianWind(bound_m_s=(0.5, 0.8, 0.5)),
    SteadyWind(speed_m_s=2.0, from_deg=30.0),
])
def test_each_wind_model_sampled_period_by_period_equals_the_whole_series(model: WindModel) -> None:
    """The online plant's per-period path (``WindStream.velocity_at``) draws what a scenario draws at once."""
    t = np.arange(400) * 0.01
    whole = model.velocity(t, np.random.default_rng(5))
    stream = WindStream(model, np.random.default_rng(5))
    np.testing.assert_array_equal(np.array([stream.velocity_at(float(x)) for x in t]), whole)
    distinct = np.unique(whole, axis=0).shape[0]
    assert distinct == 1 and whole.any() if isinstance(model, SteadyWind) else distinct > 20


@pytest.mark.parametrize("chunk", [1, 7, 10, 33])
def test_gust_drawn_online_in_chunks_equals_the_whole_series(chunk: int) -> None:
    gust = GustWind(speed_min_m_s=3.0, speed_max_m_s=5.0, from_deg=225.0, vertical_m_s=0.5, t_on_s=0.23,
                    t_off_s=2.61)
    t = np.arange(400) * 0.01
    whole = gust.velocity(t, np.random.default_rng(3))
    stream = WindStream(gust, np.random.default_rng(3))
    parts = np.concatenate([stream.velocity(t[i : i + chunk]) for i in range(0, t.size, chunk)])
    np.testing.assert_array_equal(parts, whole)
    on = (t >= 0.23) & (t < 2.61)
    assert np.unique(np.linalg.norm(whole[on, :2], axis=1)).size == 24  # one draw per 0.1 s
    assert not whole[~on].any()


def test_gust_command_checked_once_by_the_profile() -> None:
    """The vehicle's gust command is ``GustCommand.from_params``: its refusals are the vehicle's denials, and
    a denied gust leaves the running one as it was."""
    plant = PlantSim(plant=exp1().plant, rng=np.random.default_rng(0))
    assert apply_gust_command(plant, GUST.to_params()).accepted and plant.gust == GUST
    for bad in ((3.0, 40.0, 0.0, 0.0, 0.0), (5.0, 3.0, 0.0, 0.0, 0.0), (3.0, math.inf, 0.0, 0.0, 0.0),
                (3.0, 5.0, 0.0, -1.0, 0.0), (3.0, 5.0, 0.0, 0.0, 11.0), (math.nan, 5.0, 0.0, 0.0, 0.0)):
        with pytest.raises(ValueError) as exc:
            GustCommand.from_params(bad)
        res = apply_gust_command(plant, bad + (math.nan, math.nan))
        assert not res.accepted and res.warning and res.text == f"Gust denied: {exc.value}"
        assert plant.gust == GUST
    res = apply_gust_command(plant, (0.0, 0.0, math.nan, math.nan, math.nan, math.nan, math.nan))
    assert res.accepted and res.text == "Gust cleared" and plant.gust is None
    plant.step(np.zeros(4))
    assert not plant.wind_m_s.any()


def test_gust_ends_after_its_duration() -> None:
    plant = PlantSim(plant=exp1().plant, rng=np.random.default_rng(0))
    cmd = GustCommand(2.0, 2.0, 90.0, duration_s=0.05, vertical_m_s=-1.0)
    assert apply_gust_command(plant, cmd.to_params()).accepted
    for _ in range(5):  # t = 0, 0.01, ..., 0.04 s
        plant.step(np.zeros(4))
        np.testing.assert_allclose(plant.wind_m_s, [-2.0, 0.0, -1.0], atol=1e-12)  # from the east: westward
    plant.step(np.zeros(4))
    assert not plant.wind_m_s.any() and plant.gust is None
