"""``sim_vehicle.autopilot.handover`` alone: the integrators it picks make the new law's output at the
switch state equal the old law's last output (thrust, torques and the desired tilt), except where the module
says they cannot (CSMC has no integrators; from CSMC only the thrust; a PID's integrators are clamped)."""

from __future__ import annotations

import numpy as np
import pytest

from controllers.interface import REF_POS, REF_SIZE, REF_YAW, X_ATT, X_POS, X_RATE, X_SIZE, X_VEL
from controllers.law import control
from controllers.params import D_ATT, D_SIZE, P_PID_ILIM
from controllers.presets import preset
from sim_vehicle.autopilot.handover import handover_integrators


def switch_state(seed: int) -> tuple[np.ndarray, np.ndarray]:
    """A hover-like state near a reference, drawn from ``seed``: (x (12,), ref (REF_SIZE,))."""
    rng = np.random.default_rng(seed)
    x = np.zeros(X_SIZE)
    x[X_POS:X_POS + 3] = [0.1, -0.1, 2.0] + rng.normal(0.0, 0.05, 3)
    x[X_ATT:X_ATT + 3] = rng.normal(0.0, 0.05, 3)
    x[X_VEL:X_VEL + 3] = rng.normal(0.0, 0.1, 3)
    x[X_RATE:X_RATE + 3] = rng.normal(0.0, 0.1, 3)
    ref = np.zeros(REF_SIZE)
    ref[REF_POS:REF_POS + 3] = [0.0, 0.0, 2.0]
    ref[REF_YAW] = 0.02
    return x, ref


def output(law: str, x: np.ndarray, w: np.ndarray, ref: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(U1..U4, desired roll/pitch) of ``law`` (default preset) at (x, w, ref)."""
    u, w_dot, d = np.zeros(4), np.zeros(6), np.zeros(D_SIZE)
    control(0.0, x, w.copy(), ref, preset("default", law).vector(), u, w_dot, d)
    return u, d[D_ATT:D_ATT + 2].copy()


def last_output(law: str, x: np.ndarray, ref: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    u, w_dot, d = np.zeros(4), np.zeros(6), np.zeros(D_SIZE)
    control(0.0, x, w.copy(), ref, preset("default", law).vector(), u, w_dot, d)
    return u, d


W_OLD = np.array([-0.3, 0.2, 0.1, 0.01, -0.01, 0.002])  # integrators that hold a share (wind, a payload)
SMC_SWITCHES = [("astrl", "tsta"), ("tsta", "astrl"), ("pid", "astrl"), ("pid", "tsta")]


def handed_over(old: str, new: str, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(u_prev, tilt_prev, u_new, tilt_new): the old law's last output and the new law's at the same state."""
    x, ref = switch_state(seed)
    u_prev, d_prev = last_output(old, x, ref, W_OLD)
    w_new = handover_integrators(0.0, x, ref, preset("default", new).vector(), u_prev, d_prev)
    u_new, tilt_new = output(new, x, w_new, ref)
    # it is the integrators doing it: from rest the new law's output differs
    u_rest, tilt_rest = output(new, x, np.zeros(6), ref)
    assert np.max(np.abs(np.r_[u_rest - u_prev, tilt_rest - d_prev[D_ATT:D_ATT + 2]])) > 1e-3
    return u_prev, d_prev[D_ATT:D_ATT + 2], u_new, tilt_new


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize(("old", "new"), SMC_SWITCHES)
def test_new_law_continues_the_old_thrust_and_tilt_exactly(old: str, new: str, seed: int) -> None:
    u_prev, tilt_prev, u_new, tilt_new = handed_over(old, new, seed)
    assert u_new[0] == pytest.approx(u_prev[0], abs=1e-9)
    np.testing.assert_allclose(tilt_new, tilt_prev, rtol=0, atol=1e-9)


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize(("old", "new"), SMC_SWITCHES)
def test_new_law_continues_the_old_torques_exactly(old: str, new: str, seed: int) -> None:
    u_prev, _, u_new, _ = handed_over(old, new, seed)
    np.testing.assert_allclose(u_new[1:], u_prev[1:], rtol=0, atol=1e-9)


@pytest.mark.parametrize(("old", "seed"), [("astrl", 0), ("tsta", 1)])
def test_to_pid_the_thrust_continues_and_the_integrators_stay_in_their_clamps(old: str, seed: int) -> None:
    """The default PID has no attitude integral (Ki = 0 for roll, pitch, yaw): its torques cannot match."""
    x, ref = switch_state(seed)
    u_prev, d_prev = last_output(old, x, ref, W_OLD)
    p_pid = preset("default", "pid").vector()
    w_new = handover_integrators(0.0, x, ref, p_pid, u_prev, d_prev)
    assert np.all(np.abs(w_new) <= p_pid[P_PID_ILIM:P_PID_ILIM + 6] + 1e-12)
    u_new, _ = output("pid", x, w_new, ref)
    assert u_new[0] == pytest.approx(u_prev[0], abs=1e-9)


def test_from_csmc_only_the_thrust_is_handed_over() -> None:
    x, ref = switch_state(0)
    u_avg = np.array([0.7, 0.001, -0.002, 0.0003])  # CSMC's averaged output
    d_prev = np.zeros(D_SIZE)
    p_astrl = preset("default", "astrl").vector()
    w_new = handover_integrators(0.0, x, ref, p_astrl, u_avg, d_prev, thrust_only=True)
    assert w_new[2] != 0.0
    assert np.all(np.delete(w_new, 2) == 0.0)  # the other integrators start at rest
    u_new, _ = output("astrl", x, w_new, ref)
    assert u_new[0] == pytest.approx(u_avg[0], abs=1e-9)


def test_to_csmc_there_is_nothing_to_hand_over() -> None:
    x, ref = switch_state(0)
    u_prev, d_prev = last_output("astrl", x, ref, np.full(6, 0.1))
    w_new = handover_integrators(0.0, x, ref, preset("default", "csmc").vector(), u_prev, d_prev)
    assert np.all(w_new == 0.0)


def test_pid_integrators_are_clamped_to_their_limits() -> None:
    x, ref = switch_state(0)
    u_prev, d_prev = last_output("astrl", x, ref, np.zeros(6))
    u_prev = u_prev.copy()
    u_prev[0] *= 3.0  # a thrust the PID could reach only with its z integrator far past its clamp
    p_pid = preset("default", "pid").vector()
    lim = p_pid[P_PID_ILIM:P_PID_ILIM + 6]
    w_new = handover_integrators(0.0, x, ref, p_pid, u_prev, d_prev)
    assert np.all(np.abs(w_new) <= lim + 1e-12)
    assert abs(w_new[2]) == pytest.approx(lim[2])


def test_non_finite_inputs_give_integrators_at_rest_not_nan() -> None:
    x, ref = switch_state(0)
    u_prev, d_prev = last_output("astrl", x, ref, np.zeros(6))
    u_bad = u_prev.copy()
    u_bad[1] = np.nan
    w_new = handover_integrators(0.0, x, ref, preset("default", "tsta").vector(), u_bad, d_prev)
    assert np.all(np.isfinite(w_new))
    assert w_new[3] == 0.0  # the roll integrator, solved for the NaN roll torque
