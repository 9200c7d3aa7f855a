"""The autopilot's own estimator (no ground truth): attitude from gyro + accel + mag, position and velocity
from GPS + baro + accel; and what it costs in an Experiment I-like hover through the in-memory HIL loop."""

from __future__ import annotations

import argparse
import math

import numpy as np
import pytest

from controllers.metrics import hover_score
from link.frames import DEFAULT_HOME, enu_to_ned, euler_enu_to_ned, flu_to_frd, ned_to_enu
from sim_vehicle.autopilot.estimator import Estimator, EstimatorConfig
from sim_vehicle.hil.fc.cli import build
from sim_vehicle.hil.simulator.bridge import Bridge, BridgeConfig
from sim_vehicle.physics.sensors import NO_NOISE, SensorSpec, SensorSuite, body_rates_flu, isa_altitude_m
from sim_vehicle.vehicle.wind_control import apply_gust_command

DT = 0.004


def _feed(est: Estimator, suite: SensorSuite, x: np.ndarray, acc_enu: np.ndarray, k: int) -> None:
    r = suite.imu(x, acc_enu, DT)
    est.imu(DT, tuple(r.gyro_frd_rad_s), tuple(r.accel_frd_m_s2), tuple(r.mag_frd_gauss),
            isa_altitude_m(r.pressure_hpa) - DEFAULT_HOME[2])
    if k % 25 == 0:
        from link.frames import geodetic_to_enu

        g = suite.gps(x)
        if g.fix_type < 3:  # before the receiver's first fix (5 s): nothing to fuse, as the HIL client does
            return
        est.gps(tuple(geodetic_to_enu(g.lat_deg, g.lon_deg, g.alt_m, DEFAULT_HOME)), tuple(ned_to_enu(g.vel_ned_m_s)),
                g.eph_cm / 100, g.epv_cm / 100)


def _angle_err(est: Estimator, x: np.ndarray) -> np.ndarray:
    want = euler_enu_to_ned(float(x[3]), float(x[4]), float(x[5]))
    return np.array([math.remainder(a - b, 2 * math.pi) for a, b in zip(est.euler_ned(), want, strict=True)])


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_attitude_converges_from_a_wrong_start_with_noise_and_gyro_bias(seed: int) -> None:
    """Within 2° after 30 s (measured over seeds 0-11 at 60 s: 0.1-1.6° worst axis). The gyro bias is learned
    only partly in that time (its error after 60 s is still 40-100 % of the bias on those seeds): the test
    claimed it was learned from one lucky seed before, and no longer does."""
    x = np.zeros(12)
    x[3], x[4], x[5] = 0.05, -0.08, 1.2  # a tilted, turned vehicle at rest
    suite = SensorSuite(rng=np.random.default_rng(seed), home=DEFAULT_HOME,
                        spec=SensorSpec(gyro_bias_rad_s=0.01))  # a 5x larger gyro bias than the default
    est = Estimator()
    wrong = x.copy()
    wrong[3], wrong[4], wrong[5] = 0.3, 0.2, 0.4
    est.reset_to(wrong)
    for k in range(1, 30 * 250 + 1):
        _feed(est, suite, x, np.zeros(3), k)
    err = _angle_err(est, x)
    assert np.all(np.abs(err) < 0.035), err  # roll, pitch, yaw within 2° (from errors of 14°, 16° and 46°)


def test_initialises_from_accelerometer_and_magnetometer() -> None:
    x = np.zeros(12)
    x[3], x[4], x[5] = -0.1, 0.15, -2.0
    suite = SensorSuite(rng=np.random.default_rng(1), home=DEFAULT_HOME, spec=NO_NOISE)
    est = Estimator()
    _feed(est, suite, x, np.zeros(3), 1)
    assert est.att_ready and not est.ready
    assert np.all(np.abs(_angle_err(est, x)) < 1e-3), _angle_err(est, x)


def test_position_and_velocity_follow_a_moving_vehicle() -> None:
    """A level vehicle flying straight and level at 1.5 m/s, 1 m up, with the bridge's sensor noise (an
    accelerating level vehicle would fool the accelerometer's tilt reference, as a real one's does not).
    Horizontal position is judged against where the GPS says the vehicle is (truth + the GPS's slow error,
    which no estimator can see: it is 0.3 m, and the true error with it); height (the barometer leads it) and
    velocity against the truth."""
    suite = SensorSuite(rng=np.random.default_rng(2), home=DEFAULT_HOME)
    est = Estimator()
    errs_p, errs_v = [], []
    for k in range(0, 40 * 250):
        t = k * DT
        x = np.zeros(12)
        x[0:3] = [1.2 * t - 20.0, -0.9 * t + 10.0, 1.0]
        x[6:9] = [1.2, -0.9, 0.0]
        x[5] = 0.3
        acc = np.zeros(3)
        _feed(est, suite, x, acc, k)
        if t > 5.0:
            s = est.state_enu()
            errs_p.append(s[0:3] - x[0:3] - suite.gps_error_enu_m * [1, 1, 0])  # height: baro-led
            errs_v.append(s[6:9] - x[6:9])
    rms_p = np.sqrt(np.mean(np.square(errs_p), axis=0))
    rms_v = np.sqrt(np.mean(np.square(errs_v), axis=0))
    assert np.all(rms_p < [0.1, 0.1, 0.12]), rms_p  # the GPS's jitter is 0.02 m (h) / 0.03 m (v)
    assert np.all(rms_v < 0.1), rms_v


def test_state_layout_is_our_enu_12_state() -> None:
    est = Estimator(EstimatorConfig())
    x = np.array([1.0, 2.0, 3.0, 0.1, -0.2, 0.7, 0.4, 0.5, 0.6, 0.0, 0.0, 0.0])
    est.reset_to(x)
    est.rate_frd = tuple(flu_to_frd(body_rates_flu(np.r_[x[:9], 0.05, -0.03, 0.2])))
    s = est.state_enu()
    np.testing.assert_allclose(s[:9], x[:9], atol=1e-9)
    np.testing.assert_allclose(s[9:], [0.05, -0.03, 0.2], atol=1e-9)
    assert np.allclose(enu_to_ned(s[6:9]), [0.5, 0.4, -0.6])


def _hover(state: str, seed: int = 0) -> tuple[float, float]:
    """Experiment I-like, shortened: take off to 1 m, go to (1, 1, 1), gust 3-5 m/s from 225° for 8 s.
    Returns the hover score (rms_3d_m) of the reported state and of the true state."""
    b = Bridge(BridgeConfig(seed=seed))
    c = build(argparse.Namespace(home=None, airframe="mambo", state=state, law="astrl", preset="default", seed=seed,
                                 sim="tcpout://127.0.0.1:4560"))
    b.fc_connected("mem")
    b.receive_fc(b"".join(c.connected()), 0.0)
    ap = c.vehicle.autopilot
    phase, t_s, rep, tru, wind, gps_err = 0, [], [], [], [], []
    t_arm = math.inf  # the estimator is ready at the GPS's first fix (5 s); the truth at once
    while c.plant.t_s < t_arm + 16.5:
        r = c.receive_sim(b"".join(b.step(0.0).to_fc), 0.0)
        b.receive_fc(b"".join(r.to_sim), 0.0)
        t = c.plant.t_s
        if phase == 0 and c.plant.using != "none" and t >= 0.5:
            assert ap.arm(True, False) == 0 and ap.start_takeoff(1.0) == 0
            phase, t_arm = 1, t
        elif phase == 1 and t >= t_arm + 3.5:
            ap.reposition(np.array([1.0, 1.0, 1.0]), None)
            phase = 2
        elif phase == 2 and t >= t_arm + 7.5:
            assert apply_gust_command(b.plant, (3.0, 5.0, 225.0, 8.0, 0.0)).accepted
            phase = 3
        if phase >= 2:
            t_s.append(t)
            rep.append(c.plant.x[:3].copy())
            tru.append(b.plant.x[:3].copy())
            wind.append(float(np.hypot(*b.plant.wind_m_s[:2])))
            gps_err.append(b.sensors.gps_error_enu_m[:2])  # horizontal: the height follows the barometer
    w = dict(wind_t_s=np.array(t_s), wind_h_speed_m_s=np.array(wind))
    return (hover_score(np.array(t_s), np.array(rep), (1, 1, 1), **w).rms_3d_m,
            hover_score(np.array(t_s), np.array(tru), (1, 1, 1), **w).rms_3d_m,
            float(np.sqrt(np.mean(np.sum(np.square(gps_err), axis=1)))))


@pytest.mark.timeout(120)
def test_hover_cost_of_the_estimator_against_ground_truth() -> None:
    """On the estimator the vehicle holds its *estimate* at the objective about as well as on the truth, and
    its *true* position is off by what the GPS is off horizontally (its slow error, 0.3 m per axis: a GPS
    hover's error whoever flies it), plus the control error."""
    truth_rep, truth_true, _ = _hover("truth")
    est_rep, est_true, gps = _hover("estimator")
    print(f"hover rms_3d (seed 0): truth {truth_rep:.4f} m reported / {truth_true:.4f} m true; "
          f"estimator {est_rep:.4f} m reported / {est_true:.4f} m true; GPS slow horizontal error {gps:.4f} m rms")
    assert truth_true < 0.06 and abs(truth_rep - truth_true) < 0.005
    assert est_rep < 0.16  # it flies on its own estimate, at a price
    assert abs(est_true - math.hypot(gps, est_rep)) < 0.1, (est_true, gps, est_rep)
    assert est_true > truth_true


@pytest.mark.timeout(120)
def test_estimated_vertical_velocity_has_no_steady_offset_in_a_hover() -> None:
    """The vertical filter estimates the accelerometer's bias: hovering at 1 m on the estimator alone, the
    reported climb rate averages within 1 cm/s of the truth (a (p, v) filter was 4.5 cm/s off here, seed 0, and
    held the vehicle 5 cm low)."""
    b = Bridge(BridgeConfig(seed=0))
    c = build(argparse.Namespace(home=None, airframe="mambo", state="estimator", law="astrl", preset="default",
                                 seed=0, sim="tcpout://127.0.0.1:4560"))
    b.fc_connected("mem")
    b.receive_fc(b"".join(c.connected()), 0.0)
    ap = c.vehicle.autopilot
    armed, vz_err, z_true = False, [], []
    while c.plant.t_s < 30.0:
        r = c.receive_sim(b"".join(b.step(0.0).to_fc), 0.0)
        b.receive_fc(b"".join(r.to_sim), 0.0)
        if not armed and c.plant.using != "none" and c.plant.t_s >= 0.5:
            assert ap.arm(True, False) == 0 and ap.start_takeoff(1.0) == 0
            armed = True
        if c.plant.t_s > 10.0:
            vz_err.append(c.plant.x[8] - b.plant.x[8])
            z_true.append(b.plant.x[2])
    assert abs(float(np.mean(vz_err))) < 0.01, np.mean(vz_err)
    assert abs(float(np.mean(z_true)) - 1.0) < 0.02, np.mean(z_true)
