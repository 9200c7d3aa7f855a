"""``sim_vehicle.autopilot.navigator`` alone: the set-point generator moves toward its target within its speed
and acceleration limits (horizontal and vertical apart, climb and descent apart), on a straight line, without
overshoot, and arrives at rest exactly on the target.

The acceleration limit holds on every step but the last: the step that lands on the target stops dead from the
braking profile's last speed (about sqrt(2·a·v·dt), 0.25 m/s at the defaults), as ``_approach`` is written."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sim_vehicle.autopilot.navigator import Limits, Setpoint

DT_S = 0.01
TOL = 1e-9


def moving(pos: np.ndarray, target: np.ndarray, axes: slice) -> np.ndarray:
    """Mask over steps (len(pos) - 1): True where the step did not land on the target (on ``axes``)."""
    return ~np.all(pos[1:, axes] == np.asarray(target)[axes], axis=1)


def run(sp: Setpoint, limits: Limits, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Step ``n`` times; (positions, velocities, accelerations), each (n + 1, 3) with the start first."""
    pos, vel, acc = [sp.pos.copy()], [sp.vel.copy()], [sp.acc.copy()]
    for _ in range(n):
        sp.step(DT_S, limits)
        pos.append(sp.pos.copy())
        vel.append(sp.vel.copy())
        acc.append(sp.acc.copy())
    return np.array(pos), np.array(vel), np.array(acc)


def test_horizontal_move_is_a_trapezoid_that_ends_at_rest_on_the_target() -> None:
    lim = Limits(xy_speed_m_s=2.0, acc_m_s2=1.5)
    sp = Setpoint(np.zeros(3))
    sp.target = np.array([5.0, 0.0, 0.0])
    pos, vel, acc = run(sp, lim, 600)
    speed = np.linalg.norm(vel[:, :2], axis=1)
    assert speed.max() == pytest.approx(2.0, abs=1e-9)  # it reaches the cruise speed and never exceeds it
    steps = moving(pos, sp.target, slice(0, 2))
    assert np.all(np.abs(np.diff(vel[:, 0]))[steps] <= lim.acc_m_s2 * DT_S + TOL)
    # acc is what the velocity did (0 on the landing step)
    np.testing.assert_allclose(acc[1:, 0][steps], (np.diff(vel[:, 0]) / DT_S)[steps], atol=1e-9)
    assert np.all(pos[:, 0] <= 5.0 + TOL)  # no overshoot
    assert np.all(np.diff(pos[:, 0]) >= -TOL)  # never backs up
    arrived = int(np.argmax((pos[:, 0] == 5.0) & (speed == 0.0)))
    assert arrived > 0
    # trapezoid: 2.5 m at cruise + accelerating and braking (v²/a) = 5/2 + 2/1.5 s, less the last ~0.17 s of
    # braking that the landing step cuts short (it stops from ~0.25 m/s)
    assert 5.0 / 2.0 + 2.0 / 1.5 - 0.2 <= arrived * DT_S <= 5.0 / 2.0 + 2.0 / 1.5
    assert sp.arrived()
    np.testing.assert_array_equal(sp.pos, [5.0, 0.0, 0.0])


@pytest.mark.parametrize(("dz_m", "v_max_m_s"), [(2.0, 1.0), (-2.0, 0.7)])  # MPC_Z_VEL_MAX_UP / _DN
def test_climb_and_descent_have_their_own_speed_limits(dz_m: float, v_max_m_s: float) -> None:
    lim = Limits(up_speed_m_s=1.0, down_speed_m_s=0.7)
    sp = Setpoint(np.array([0.0, 0.0, 3.0]))
    sp.target = np.array([0.0, 0.0, 3.0 + dz_m])
    pos, vel, _ = run(sp, lim, 800)
    assert np.max(np.abs(vel[:, 2])) == pytest.approx(v_max_m_s, abs=1e-9)
    assert pos[-1, 2] == 3.0 + dz_m
    assert np.all(vel[:, :2] == 0.0)


def test_a_diagonal_move_stays_on_the_straight_line_with_axis_groups_limited_apart() -> None:
    lim = Limits(xy_speed_m_s=2.0, up_speed_m_s=1.0)
    sp = Setpoint(np.zeros(3))
    sp.target = np.array([3.0, 4.0, 2.0])
    pos, vel, _ = run(sp, lim, 800)
    assert np.max(np.linalg.norm(vel[:, :2], axis=1)) <= 2.0 + TOL  # the horizontal speed, not per axis
    assert np.max(np.abs(vel[:, 2])) <= 1.0 + TOL
    cross = pos[:, 0] * 4.0 - pos[:, 1] * 3.0  # distance from the line through the origin and (3, 4), times 5
    assert np.max(np.abs(cross)) <= 1e-9
    np.testing.assert_array_equal(pos[-1], [3.0, 4.0, 2.0])


def test_a_new_target_in_motion_does_not_jump_the_velocity() -> None:
    lim = Limits(xy_speed_m_s=2.0, acc_m_s2=1.5)
    sp = Setpoint(np.zeros(3))
    sp.target = np.array([10.0, 0.0, 0.0])
    p1, v1, _ = run(sp, lim, 200)  # cruising east
    sp.target = np.array([sp.pos[0], 5.0, 0.0])  # now north
    p2, v2, _ = run(sp, lim, 600)
    vel, pos = np.vstack([v1, v2[1:]]), np.vstack([p1, p2[1:]])
    dv = np.linalg.norm(np.diff(vel[:, :2], axis=0), axis=1)[moving(pos, sp.target, slice(0, 2))]
    assert np.max(dv) <= lim.acc_m_s2 * DT_S + TOL
    assert sp.arrived()


def test_reset_puts_the_set_point_at_rest_with_itself_as_target() -> None:
    sp = Setpoint(np.zeros(3))
    sp.target = np.array([5.0, 0.0, 1.0])
    run(sp, Limits(), 50)
    assert not sp.arrived()
    sp.reset(np.array([1.0, 2.0, 0.0]))
    np.testing.assert_array_equal(sp.pos, [1.0, 2.0, 0.0])
    np.testing.assert_array_equal(sp.target, sp.pos)
    assert np.all(sp.vel == 0.0) and np.all(sp.acc == 0.0)
    assert sp.arrived()
    pos, _, _ = run(sp, Limits(), 10)
    assert np.all(pos == [1.0, 2.0, 0.0])  # at rest on its target it stays


@settings(max_examples=40)
@given(target=st.tuples(*[st.floats(-20.0, 20.0)] * 3), v_xy=st.floats(0.1, 10.0), v_up=st.floats(0.1, 5.0),
       v_dn=st.floats(0.1, 5.0), acc=st.floats(0.5, 5.0))
def test_limits_hold_for_any_target(target: tuple[float, float, float], v_xy: float, v_up: float, v_dn: float,
                                    acc: float) -> None:
    lim = Limits(xy_speed_m_s=v_xy, up_speed_m_s=v_up, down_speed_m_s=v_dn, acc_m_s2=acc)
    sp = Setpoint(np.zeros(3))
    sp.target = np.array(target)
    pos, vel, _ = run(sp, lim, 300)
    assert np.max(np.linalg.norm(vel[:, :2], axis=1)) <= v_xy + 1e-9
    assert np.max(vel[:, 2]) <= v_up + 1e-9 and np.min(vel[:, 2]) >= -v_dn - 1e-9
    xy, z = moving(pos, sp.target, slice(0, 2)), moving(pos, sp.target, slice(2, 3))
    assert np.all(np.linalg.norm(np.diff(vel[:, :2], axis=0), axis=1)[xy] <= acc * DT_S + 1e-9)
    assert np.all(np.abs(np.diff(vel[:, 2]))[z] <= acc * DT_S + 1e-9)
    for k in (0, 1, 2):  # never past the target on any axis (it starts at 0 and moves along a straight line)
        t = target[k]
        if t == 0:
            assert np.all(np.abs(pos[:, k]) <= 1e-9)
        else:
            assert np.all(pos[:, k] * np.sign(t) <= abs(t) + 1e-9)
