"""Plant, mixer, actuators, ground and the ODE3 integrator."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from sim_vehicle.physics.airframes import MAMBO
from sim_vehicle.physics.dynamics import accelerations, actuate, plant_deriv
from sim_vehicle.physics.integrator import ode3
from sim_vehicle.physics.kernel import make_workspace, plant_step
from sim_vehicle.physics.mixer import mix, rotor_speeds, unmix
from sim_vehicle.physics.params import Plant

HOVER = np.array([MAMBO.m * MAMBO.g, 0.0, 0.0, 0.0])


def test_derived_rotor_coefficients() -> None:
    assert MAMBO.b == pytest.approx(4.7200e-8, rel=1e-4)
    assert MAMBO.k == pytest.approx(1.1393e-10, rel=1e-4)
    np.testing.assert_allclose(rotor_speeds(HOVER, MAMBO.b, MAMBO.k), [1809.0] * 4, rtol=1e-3)


@given(st.floats(-100, 100), st.floats(-100, 100), st.floats(0.1, 100), st.floats(-math.pi, math.pi))
def test_hover_equilibrium(x: float, y: float, z: float, yaw: float) -> None:
    state = np.zeros(12)
    state[:3] = (x, y, z)
    state[5] = yaw
    for drag in ("signed_square", "paper_square", "linear", "none"):
        q = Plant(drag=drag).vector()
        np.testing.assert_allclose(accelerations(state, HOVER, q), 0.0, atol=1e-12)


@given(st.floats(0.3, 1.2), st.floats(-0.05, 0.05), st.floats(-0.05, 0.05), st.floats(-1e-4, 1e-4))
def test_mixer_round_trip(u1: float, u2: float, u3: float, u4: float) -> None:
    u = np.array([u1, u2, u3, u4])
    w_sq = np.zeros(4)
    unmix(u, MAMBO.b, MAMBO.k, w_sq)
    back = np.zeros(4)
    mix(w_sq, MAMBO.b, MAMBO.k, back)
    np.testing.assert_allclose(back[:3], u[:3], rtol=1e-12, atol=1e-14)  # N: cancellation against U1
    np.testing.assert_allclose(back[3], u[3], rtol=1e-12, atol=1e-17)  # N m


def test_rotor_limits_cap_what_is_delivered() -> None:
    u_act, w_sq = np.zeros(4), np.zeros(4)
    actuate(np.array([5.0, 0.0, 0.0, 0.0]), Plant().vector(), u_act, w_sq)
    assert u_act[0] == pytest.approx(4 * MAMBO.b * MAMBO.omega_max**2)  # 1.31 N, the Parrot maximum
    assert u_act[0] == pytest.approx(1.3066, rel=1e-3)
    actuate(np.array([0.0, 0.0, 0.0, 0.0]), Plant().vector(), u_act, w_sq)
    assert u_act[0] == pytest.approx(4 * MAMBO.b * MAMBO.omega_min**2)  # idle thrust
    actuate(np.array([5.0, 0.1, 0.0, 0.0]), Plant(rotor_limits=False).vector(), u_act, w_sq)
    np.testing.assert_allclose(u_act, [5.0, 0.1, 0.0, 0.0])


def test_gyroscopic_and_coupling_signs() -> None:
    q = Plant(drag="none", ground=False).vector()
    x = np.zeros(12)
    x[2] = 1.0
    x[10] = 0.5  # pitch rate
    dx = np.zeros(12)
    plant_deriv(x, HOVER, 100.0, np.zeros(3), np.zeros(3), q, dx)
    assert dx[9] == pytest.approx(-MAMBO.Jr / MAMBO.Ix * 100.0 * 0.5)  # φ̈ = −Jr Ω θ̇ / Ix


def test_roll_moves_y_negative_and_pitch_moves_x_positive() -> None:
    q = Plant(ground=False).vector()
    x = np.zeros(12)
    x[2], x[3] = 1.0, 0.1
    assert accelerations(x, HOVER, q)[1] < 0.0  # ÿ ∝ −sin φ at ψ = 0 (docs/paper.md §9 #2)
    x[3], x[4] = 0.0, 0.1
    assert accelerations(x, HOVER, q)[0] > 0.0


def test_wind_from_225_pushes_toward_north_east() -> None:
    from sim_vehicle.physics.wind import wind_unit_from

    q = Plant(wind_model="linear+quadratic", ground=False).vector()
    a = accelerations(np.array([0, 0, 1.0] + [0.0] * 9), HOVER, q, wind=4.0 * wind_unit_from(225.0))
    assert a[0] > 0 and a[1] > 0 and a[0] == pytest.approx(a[1])
    f = a[0] * MAMBO.m * math.sqrt(2)  # horizontal force magnitude
    lin, quad = 0.01 * 4.0, 0.5 * 1.184 * 7.2e-3 * 16.0
    assert f == pytest.approx(lin + quad, rel=1e-9)


def test_ground_holds_a_vehicle_without_enough_thrust() -> None:
    q = Plant().vector()
    x = np.zeros(12)
    x[6], x[8] = 0.3, -0.5  # touching down while sliding
    ws = make_workspace()
    u = np.array([0.3, 0.0, 0.0, 0.0])
    for _ in range(10):
        plant_step(x, u, 0.0, np.zeros(3), np.zeros(3), q, 0.002, *ws[:4])
    assert x[2] == 0.0 and x[8] == 0.0 and x[6] == 0.0
    plant_step(x, np.array([1.0, 0.0, 0.0, 0.0]), 0.0, np.zeros(3), np.zeros(3), q, 0.01, *ws[:4])
    assert x[2] > 0.0 and x[8] > 0.0  # more thrust than weight lifts off


def test_roll_only_plant_moves_only_roll() -> None:
    q = Plant(roll_only=True).vector()
    dx = np.zeros(12)
    x = np.zeros(12)
    x[9] = 0.3
    plant_deriv(x, np.array([0.0, 0.01, 0.01, 0.001]), 0.0, np.ones(3), np.zeros(3), q, dx)
    assert dx[3] == 0.3 and dx[9] != 0.0
    assert np.count_nonzero(dx) == 2


def test_ode3_is_third_order_on_exponential_decay() -> None:
    errs = []
    for h in (0.1, 0.05, 0.025):
        n = int(round(2.0 / h))
        y = ode3(lambda t, y: -y, np.array([1.0]), 0.0, h, n)
        errs.append(abs(y[-1, 0] - math.exp(-2.0)))
    orders = [math.log2(errs[i] / errs[i + 1]) for i in range(2)]
    np.testing.assert_allclose(orders, 3.0, atol=0.1)


def test_kernel_plant_step_is_third_order() -> None:
    """The kernel's own ODE3 on a vertical climb against linear drag, which has a closed form."""
    q = Plant(ground=False, drag="linear").vector()
    m, g, r6 = MAMBO.m, MAMBO.g, MAMBO.r[5]
    u1 = 0.8
    tau = m / r6
    v_inf = (u1 / m - g) * tau
    t_end = 2.0
    z_exact = v_inf * (t_end - tau * (1.0 - math.exp(-t_end / tau)))
    errs = []
    for h in (0.2, 0.1, 0.05):
        x = np.zeros(12)
        ws = make_workspace()
        for _ in range(int(round(t_end / h))):
            plant_step(x, np.array([u1, 0.0, 0.0, 0.0]), 0.0, np.zeros(3), np.zeros(3), q, h, *ws[:4])
        errs.append(abs(x[2] - z_exact))
    orders = [math.log2(errs[i] / errs[i + 1]) for i in range(2)]
    np.testing.assert_allclose(orders, 3.0, atol=0.15)
