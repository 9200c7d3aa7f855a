"""HIL sensor models: known answers for the frames and the ISA atmosphere, noise statistics, seeding."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim_vehicle.hil.sensors import (
    HOME_FIELD_NED_GAUSS,
    NO_NOISE,
    SensorSpec,
    SensorSuite,
    body_rates_flu,
    field_frd,
    isa_altitude_m,
    isa_pressure_hpa,
    isa_temperature_c,
    specific_force_frd,
)

HOME = (37.2939, 126.9754, 60.0)
G = 9.80665


def _x(**kw: float) -> np.ndarray:
    x = np.zeros(12)
    for i, name in enumerate(("e", "n", "u", "phi", "th", "psi", "ve", "vn", "vu", "dphi", "dth", "dpsi")):
        x[i] = kw.get(name, 0.0)
    return x


def test_isa_known_answers() -> None:
    assert isa_pressure_hpa(0.0) == pytest.approx(1013.25, abs=1e-9)
    assert isa_pressure_hpa(1000.0) == pytest.approx(898.75, abs=0.05)  # ISA table
    assert isa_pressure_hpa(11000.0) == pytest.approx(226.32, abs=0.1)
    assert isa_temperature_c(1000.0) == pytest.approx(8.5, abs=1e-9)
    for h in (-100.0, 60.0, 2500.0):
        assert isa_altitude_m(isa_pressure_hpa(h)) == pytest.approx(h, abs=1e-6)


def test_specific_force_at_rest_and_tilted() -> None:
    np.testing.assert_allclose(specific_force_frd(_x(), np.zeros(3)), [0.0, 0.0, -G], atol=1e-12)
    phi = 0.3  # right side down (FLU roll = FRD roll): the accelerometer sees (0, -g sin φ, -g cos φ)
    np.testing.assert_allclose(specific_force_frd(_x(phi=phi), np.zeros(3)), [0, -G * math.sin(phi), -G * math.cos(phi)],
                               atol=1e-12)
    th = 0.2  # FLU pitch +: nose down (FRD pitch −0.2): gravity pulls toward the nose, f_x = −g sin 0.2
    np.testing.assert_allclose(specific_force_frd(_x(th=th), np.zeros(3)), [-G * math.sin(th), 0, -G * math.cos(th)],
                               atol=1e-12)
    # free fall measures nothing; 1 m/s² up adds to it
    np.testing.assert_allclose(specific_force_frd(_x(), np.array([0, 0, -G])), [0, 0, 0], atol=1e-12)
    np.testing.assert_allclose(specific_force_frd(_x(), np.array([0, 0, 1.0])), [0, 0, -G - 1.0], atol=1e-12)


def test_body_rates_from_euler_rates() -> None:
    np.testing.assert_allclose(body_rates_flu(_x(dpsi=1.0)), [0, 0, 1.0], atol=1e-12)
    np.testing.assert_allclose(body_rates_flu(_x(th=0.2, dpsi=1.0)), [-math.sin(0.2), 0, math.cos(0.2)], atol=1e-12)
    np.testing.assert_allclose(body_rates_flu(_x(dphi=0.5, dth=-0.25)), [0.5, -0.25, 0], atol=1e-12)


def test_magnetometer_frame() -> None:
    # facing north (ENU yaw 90°): body FRD = NED
    np.testing.assert_allclose(field_frd(_x(psi=math.pi / 2)), HOME_FIELD_NED_GAUSS, atol=1e-12)
    # facing east (ENU yaw 0, the start): forward = east, right = south
    n, e, d = HOME_FIELD_NED_GAUSS
    np.testing.assert_allclose(field_frd(_x()), [e, -n, d], atol=1e-12)
    assert np.linalg.norm(HOME_FIELD_NED_GAUSS) == pytest.approx(0.510, abs=0.002)


def test_noise_statistics_and_bias_drift() -> None:
    s = SensorSuite(rng=np.random.default_rng(3), home=HOME)
    acc = np.array([s.imu(_x(), np.zeros(3), 0.004).accel_frd_m_s2 for _ in range(5000)])
    np.testing.assert_allclose(acc.std(axis=0), 0.05, rtol=0.1)
    np.testing.assert_allclose(acc.mean(axis=0), [0, 0, -G], atol=0.08)  # bias σ 0.02
    b0 = s.gyro_bias_frd.copy()
    for _ in range(20):
        s._drift(30.0)
    assert 0 < np.abs(s.gyro_bias_frd - b0).max() < 0.02  # it wanders, but stays within ~ a few σ


def test_no_noise_is_exact_and_seeds_repeat() -> None:
    s = SensorSuite(rng=np.random.default_rng(0), home=HOME, spec=NO_NOISE)
    r = s.imu(_x(u=10.0), np.zeros(3), 0.004)
    np.testing.assert_allclose(r.accel_frd_m_s2, [0, 0, -G], atol=1e-12)
    assert r.pressure_hpa == pytest.approx(isa_pressure_hpa(70.0), abs=1e-9)
    assert r.pressure_alt_m == pytest.approx(70.0, abs=1e-6)
    g = s.gps(_x())
    assert (g.lat_deg, g.lon_deg, g.alt_m) == pytest.approx(HOME, abs=1e-6)
    a = SensorSuite(rng=np.random.default_rng(5), home=HOME).imu(_x(), np.zeros(3), 0.004)
    b = SensorSuite(rng=np.random.default_rng(5), home=HOME).imu(_x(), np.zeros(3), 0.004)
    c = SensorSuite(rng=np.random.default_rng(6), home=HOME).imu(_x(), np.zeros(3), 0.004)
    assert np.array_equal(a.accel_frd_m_s2, b.accel_frd_m_s2) and not np.array_equal(a.accel_frd_m_s2, c.accel_frd_m_s2)


def test_gps_noise_in_metres() -> None:
    s = SensorSuite(rng=np.random.default_rng(1), home=HOME)
    lat = np.array([s.gps(_x()).lat_deg for _ in range(2000)])
    north_m = (lat - HOME[0]) * math.pi / 180 * 6_371_000
    assert north_m.std() == pytest.approx(0.3, rel=0.1)


def test_spec_rejects_negative() -> None:
    with pytest.raises(ValueError, match="gps_h_m"):
        SensorSpec(gps_h_m=-1.0)
