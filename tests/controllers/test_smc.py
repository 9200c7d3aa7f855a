"""The paper's control-law parts, alone and wired together."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from controllers import ControllerParamError, ControlParams, control_step
from controllers.interface import hold_reference
from controllers.params import LAW_ASTRL, LAW_CSMC, LAW_TSTA
from controllers.presets import PRESET_NAMES, preset
from controllers.smc import adaptive_gain, reaching_law, sliding_surface, virtual_attitude, wrap_pi

alphas = st.floats(min_value=0.01, max_value=0.99)
betas = st.floats(min_value=0.05, max_value=3.0)
sigmas = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False)


@given(sigmas, alphas, betas)
def test_adaptive_gain_stays_between_alpha_and_one(sigma: float, alpha: float, beta: float) -> None:
    lv = adaptive_gain(sigma, alpha, beta, alpha)
    assert alpha <= lv <= 1.0


@given(alphas, betas)
def test_adaptive_gain_is_one_on_the_surface(alpha: float, beta: float) -> None:
    assert adaptive_gain(0.0, alpha, beta, alpha) == 1.0


@given(st.floats(0.0, 1e4), st.floats(0.0, 1e4), alphas, betas)
def test_adaptive_gain_is_monotone_and_symmetric_in_sigma(a: float, b: float, alpha: float, beta: float) -> None:
    lo, hi = min(a, b), max(a, b)
    assert adaptive_gain(hi, alpha, beta, alpha) <= adaptive_gain(lo, alpha, beta, alpha)
    assert adaptive_gain(-a, alpha, beta, alpha) == adaptive_gain(a, alpha, beta, alpha)


def test_adaptive_gain_sanity_values_of_table_2() -> None:
    # docs/paper.md §2.3: α = 0.5, β = 0.9
    np.testing.assert_allclose(adaptive_gain(1.0, 0.5, 0.9, 0.5), 0.68394, atol=1e-5)
    np.testing.assert_allclose(adaptive_gain(10.0, 0.5, 0.9, 0.5), 0.5002, atol=1e-4)
    assert adaptive_gain(150.0, 0.5, 0.9, 0.5) == 0.5
    assert adaptive_gain(1.0, 0.5, 0.9, 0.9) == 0.9  # the lower clamp binds


def test_sliding_surface_is_c_e_plus_edot() -> None:
    assert sliding_surface(5.0, -30.0, 0.0) == -150.0
    assert sliding_surface(2.5, 1.0, -2.0) == 0.5


def test_reaching_laws_match_equations_11_12_15() -> None:
    r, wd, lv = reaching_law(LAW_CSMC, -2.0, 0.7, 60.0, 30.0, 30.0, 0.5, 0.9, 0.5)
    assert (r, wd, lv) == (-60.0, 0.0, 1.0)
    r, wd, lv = reaching_law(LAW_TSTA, 4.0, 0.5, 60.0, 30.0, 20.0, 0.5, 0.9, 0.5)
    np.testing.assert_allclose((r, wd, lv), (30.0 * 2.0 + 0.5, 20.0, 1.0))
    r, wd, lv = reaching_law(LAW_ASTRL, 4.0, 0.5, 60.0, 30.0, 20.0, 0.5, 0.9, 0.5)
    L = 0.5 + 0.5 * math.exp(-(4.0**0.9))
    np.testing.assert_allclose((r, wd, lv), (30.0 / L * 2.0 + 0.5, 20.0 / L, L))
    assert reaching_law(LAW_TSTA, 0.0, 0.25, 1.0, 1.0, 1.0, 0.5, 0.9, 0.5)[:2] == (0.25, 0.0)  # sgn(0) = 0


def test_virtual_attitude_signs_follow_eq3() -> None:
    m, u1 = 0.063, 0.063 * 9.8066
    phi, th = virtual_attitude(1.0, 0.0, u1, 0.0, m, 0.06, math.pi / 2)
    assert phi == pytest.approx(0.0, abs=1e-15) and th == pytest.approx(1.0 / 9.8066)  # +x accel: pitch up
    phi, th = virtual_attitude(0.0, 1.0, u1, 0.0, m, 0.06, math.pi / 2)
    assert phi == pytest.approx(-1.0 / 9.8066) and th == pytest.approx(0.0, abs=1e-15)  # +y accel: roll left
    phi, th = virtual_attitude(0.0, 1.0, u1, math.pi / 2, m, 0.06, math.pi / 2)
    assert th == pytest.approx(1.0 / 9.8066)  # facing north, +y is forward
    phi, th = virtual_attitude(5.0, 0.0, 0.0, 0.0, m, 0.06, 0.3)
    assert th == 0.3  # U1 = 0 uses the floor, the tilt clip binds; no division by zero


def test_wrap_pi_range() -> None:
    for a, want in ((math.pi, math.pi), (-math.pi, math.pi), (3 * math.pi, math.pi), (-4.0, 2 * math.pi - 4.0)):
        assert wrap_pi(a) == pytest.approx(want)


@pytest.mark.parametrize("law", ["csmc", "tsta", "astrl", "pid"])
def test_hover_at_the_reference_needs_exactly_the_weight(law: str) -> None:
    p = preset("default", law)
    x = np.zeros(12)
    x[:3] = (1.0, 2.0, 3.0)
    u, w_dot, diag = control_step(0.0, x, np.zeros(6), hold_reference((1.0, 2.0, 3.0)), p)
    np.testing.assert_allclose(u, [p.model.m * p.model.g, 0.0, 0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(w_dot, 0.0, atol=0.0)
    np.testing.assert_allclose(diag[18:24], 1.0)  # L(0) = 1 (PID reports 1 too)


@pytest.mark.parametrize("law", ["csmc", "tsta", "astrl", "pid"])
@pytest.mark.parametrize("w0", [-100.0, 0.0, 100.0])
def test_inputs_are_saturated(law: str, w0: float) -> None:
    p = preset("default", law)
    x = np.zeros(12)
    x[:3] = (-50.0, 80.0, -40.0)
    x[9:] = (30.0, -30.0, 30.0)
    u, _, _ = control_step(0.0, x, np.full(6, w0), hold_reference((0.0, 0.0, 0.0)), p)
    assert np.all(u >= np.array(p.u_min)) and np.all(u <= np.array(p.u_max))
    assert np.all(np.isfinite(u))


@pytest.mark.parametrize("law", ["tsta", "astrl", "pid"])
def test_far_below_the_reference_gives_full_thrust(law: str) -> None:
    x = np.zeros(12)
    x[2] = -40.0
    u, _, _ = control_step(0.0, x, np.zeros(6), hold_reference((0.0, 0.0, 0.0)), preset("default", law))
    assert u[0] == preset("default", law).u_max[0]


def test_climb_command_signs() -> None:
    """Below the reference the STA laws add thrust and their z integrator runs negative (w = −v)."""
    ref = hold_reference((0.0, 0.0, 1.0))
    u, w_dot, _ = control_step(0.0, np.zeros(12), np.zeros(6), ref, preset("default", "tsta"))
    assert u[0] > 0.063 * 9.8066
    assert w_dot[2] < 0.0


@pytest.mark.parametrize(
    ("kwargs", "needle"),
    [
        ({"alpha": 0.0}, "alpha must be in the open interval (0, 1)"),
        ({"alpha": 1.0}, "alpha must be in the open interval (0, 1)"),
        ({"alpha": math.nan}, "alpha"),
        ({"beta": 0.0}, "beta must be > 0"),
        ({"beta": -1.0}, "beta must be > 0"),
        ({"k1": (1.0, 1.0, -1.0, 1.0, 1.0, 1.0)}, "k1 (super-twisting gain) must be > 0"),
        ({"k2": 0.0}, "k2 (super-twisting gain) must be > 0"),
        ({"k": math.nan}, "k (CSMC gain) must be finite"),
        ({"c": 0.0}, "c (sliding slope) must be > 0"),
        ({"c": math.inf}, "c (sliding slope) must be finite"),
        ({"law": "lqr"}, "law must be one of"),
        ({"frame": "body"}, "frame entries must be one of"),
        ({"u_min": (0.0, 0.2, -0.2, -0.05)}, "u_min must be below u_max"),
        ({"u1_floor": 0.0}, "u1_floor must be > 0"),
        ({"l_min": 1.5}, "l_min must be in (0, 1]"),
        ({"tilt_max_rad": 2.0}, "tilt_max_rad must be in (0, pi/2]"),
    ],
)
def test_bad_parameters_name_the_parameter_and_range(kwargs: dict[str, object], needle: str) -> None:
    with pytest.raises(ControllerParamError) as err:
        ControlParams(**kwargs)  # type: ignore[arg-type]
    assert needle in str(err.value)
    assert isinstance(err.value, ValueError)


def test_unknown_preset_and_law_are_named() -> None:
    with pytest.raises(ControllerParamError, match="unknown preset 'fast'"):
        preset("fast")
    with pytest.raises(ControllerParamError, match="unknown law 'lqr'"):
        preset("default", "lqr")
    assert set(PRESET_NAMES) == {"paper-sim1", "paper-sim2", "paper-exp1", "default"}


def test_paper_presets_carry_the_tables() -> None:
    s1, s2, e1 = preset("paper-sim1"), preset("paper-sim2"), preset("paper-exp1")
    got = (s1.c[3], s1.k[3], s1.k1[3], s1.k2[3], s1.alpha, s1.beta, s1.degrees)
    assert got == (5.0, 60.0, 30.0, 30.0, 0.5, 0.9, True)
    assert s2.k == (0.5, 0.5, 0.5, 0.01, 0.01, 0.01) and s2.k2 == (0.01, 0.01, 0.01, 0.03, 0.03, 0.03)
    assert s2.frame == ("accel", "accel", "accel", "actuator", "actuator", "actuator")
    assert e1.k1 == (15.0, 15.0, 15.0, 0.4, 0.4, 0.01) and e1.beta == 0.3 and e1.model.drag == "none"
