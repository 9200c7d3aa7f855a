"""HIL sensor models: known answers for the frames and the ISA atmosphere, noise statistics, seeding."""

from __future__ import annotations

import math

import numpy as np
import pytest

from link.frames import DEFAULT_HOME
from sim_vehicle.physics.sensors import (
    HOME_FIELD_NED_GAUSS,
    NO_NOISE,
    WMM_EPOCH_YEAR,
    SensorSpec,
    SensorSuite,
    body_rates_flu,
    earth_field_ned_gauss,
    field_frd,
    isa_altitude_m,
    isa_pressure_hpa,
    isa_temperature_c,
    specific_force_frd,
)

HOME = (37.2939, 126.9754, 60.0)
ZURICH = (47.397742, 8.545594, 488.0)  # PX4 SITL's default home
G = 9.80665

# NOAA/NCEI + BGS, "The US/UK World Magnetic Model for 2025-2030: Technical Report", test values table
# (WMM2025_TEST_VALUES.txt shipped with WMM2025COF.zip): decimal year, height above the WGS-84 ellipsoid km,
# geodetic lat, lon deg -> X, Y, Z, H, F nT, I, D deg. Printed to 0.1 nT and 0.01 deg. Transcribed from the
# report's table as reproduced identically by several independent WMM2025 ports' test suites.
WMM2025_TEST_VALUES = [
    (2025.0, 0.0, 80.0, 0.0, 6521.6, 145.9, 54791.5, 6523.2, 55178.5, 83.21, 1.28),
    (2025.0, 0.0, 0.0, 120.0, 39677.8, -109.6, -10580.2, 39677.9, 41064.3, -14.93, -0.16),
    (2025.0, 0.0, -80.0, 240.0, 6117.5, 15751.9, -52022.5, 16898.1, 54698.2, -72.00, 68.78),
    (2025.0, 100.0, 80.0, 0.0, 6216.0, 92.4, 52598.8, 6216.7, 52964.9, 83.26, 0.85),
    (2025.0, 100.0, 0.0, 120.0, 37688.6, -96.2, -10152.1, 37688.7, 39032.1, -15.08, -0.15),
    (2025.0, 100.0, -80.0, 240.0, 5907.6, 14780.3, -49540.7, 15917.1, 52035.0, -72.19, 68.21),
    (2027.5, 0.0, 80.0, 0.0, 6500.8, 294.5, 54869.4, 6507.5, 55253.9, 83.24, 2.59),
    (2027.5, 0.0, 0.0, 120.0, 39701.6, -167.4, -10381.8, 39702.0, 41036.9, -14.65, -0.24),
    (2027.5, 0.0, -80.0, 240.0, 6200.7, 15730.3, -51783.7, 16908.3, 54474.2, -71.92, 68.49),
    (2027.5, 100.0, 80.0, 0.0, 6196.7, 233.8, 52670.5, 6201.1, 53034.3, 83.29, 2.16),
    (2027.5, 100.0, 0.0, 120.0, 37711.5, -148.7, -9969.8, 37711.8, 39007.4, -14.81, -0.23),
    (2027.5, 100.0, -80.0, 240.0, 5984.0, 14760.1, -49317.7, 15927.0, 51825.7, -72.10, 67.93),
]

# WMM2025 at Zurich (ZURICH above) for 2026.0, the field PX4 compares its magnetometer with there: declination
# 3.55 deg E, inclination 63.52 deg, total 0.4836 G. Source: this WMM2025 synthesis (pygeomag 1.1.0 with the
# WMM_2025.COF coefficients), whose correctness is pinned by the official table above (not an independent
# figure; the plausibility check is the ~3.5 deg E that NOAA's calculator gives for Zurich in 2025-2026). The
# bridge's old fixed Suwon field had declination -8.5 deg: 12 deg off here.
ZURICH_DEC_DEG, ZURICH_INC_DEG, ZURICH_TOTAL_G = 3.55, 63.52, 0.4836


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
    np.testing.assert_allclose(specific_force_frd(_x(phi=phi), np.zeros(3)),
                               [0, -G * math.sin(phi), -G * math.cos(phi)],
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
    # HOME_FIELD_NED_GAUSS is the WMM2025 field at the default home (Suwon): -8.9° declination, 0.513 G
    assert HOME_FIELD_NED_GAUSS == earth_field_ned_gauss(*DEFAULT_HOME)
    assert math.degrees(math.atan2(e, n)) == pytest.approx(-8.91, abs=0.01)
    assert np.linalg.norm(HOME_FIELD_NED_GAUSS) == pytest.approx(0.5126, abs=0.0001)


@pytest.mark.parametrize("row", WMM2025_TEST_VALUES, ids=lambda r: f"{r[0]}-{r[1]:g}km-{r[2]:g},{r[3]:g}")
def test_earth_field_matches_official_wmm2025_test_values(row: tuple[float, ...]) -> None:
    year, alt_km, lat, lon, x, y, z, h, f, inc, dec = row
    n, e, d = earth_field_ned_gauss(lat, lon, alt_km * 1000.0, year)  # metres in (the 100 km rows check it)
    xn, yn, zn = n * 1e5, e * 1e5, d * 1e5  # gauss -> nT
    tol_nt = 0.051  # the table is rounded to 0.1 nT
    assert (xn, yn, zn) == pytest.approx((x, y, z), abs=tol_nt)
    assert math.hypot(xn, yn) == pytest.approx(h, abs=tol_nt)
    assert math.sqrt(xn * xn + yn * yn + zn * zn) == pytest.approx(f, abs=tol_nt)
    assert math.degrees(math.atan2(zn, math.hypot(xn, yn))) == pytest.approx(inc, abs=0.0051)
    assert math.degrees(math.atan2(yn, xn)) == pytest.approx(dec, abs=0.0051)


def test_earth_field_fixed_epoch() -> None:
    assert WMM_EPOCH_YEAR == 2026.0
    assert earth_field_ned_gauss(*ZURICH) == earth_field_ned_gauss(*ZURICH, decimal_year=2026.0)
    # the secular variation is real (so the fixed epoch matters): ~0.1 deg/yr of declination at Zurich
    n0, e0, _ = earth_field_ned_gauss(*ZURICH, decimal_year=2025.0)
    n1, e1, _ = earth_field_ned_gauss(*ZURICH, decimal_year=2029.0)
    assert 0.1 < math.degrees(math.atan2(e1, n1) - math.atan2(e0, n0)) < 2.0


def test_suite_field_from_home_zurich() -> None:
    s = SensorSuite(rng=np.random.default_rng(0), home=ZURICH, spec=NO_NOISE)
    n, e, d = s.field_ned_gauss
    assert math.degrees(math.atan2(e, n)) == pytest.approx(ZURICH_DEC_DEG, abs=0.5)
    assert math.degrees(math.atan2(d, math.hypot(n, e))) == pytest.approx(ZURICH_INC_DEG, abs=0.5)
    assert math.sqrt(n * n + e * e + d * d) == pytest.approx(ZURICH_TOTAL_G, abs=0.001)
    # level at rest facing north (ENU yaw 90°): body FRD = NED, so the reading is the NED field itself
    r = s.imu(_x(psi=math.pi / 2), np.zeros(3), 0.004)
    np.testing.assert_allclose(r.mag_frd_gauss, [n, e, d], atol=1e-12)
    # level at rest at ENU yaw 0 (facing east, the plant's start): forward = east, right = south
    r = s.imu(_x(), np.zeros(3), 0.004)
    np.testing.assert_allclose(r.mag_frd_gauss, [e, -n, d], atol=1e-12)
    # the suite's hot path agrees with field_frd for an arbitrary attitude
    x = _x(phi=0.3, th=-0.2, psi=1.1)
    np.testing.assert_allclose(s.imu(x, np.zeros(3), 0.004).mag_frd_gauss, field_frd(x, s.field_ned_gauss),
                               atol=1e-12)


def test_suite_field_default_and_override() -> None:
    default = SensorSuite(rng=np.random.default_rng(0), home=DEFAULT_HOME)
    assert default.field_ned_gauss == HOME_FIELD_NED_GAUSS
    given = (0.2, 0.0, 0.4)
    s = SensorSuite(rng=np.random.default_rng(0), home=ZURICH, spec=NO_NOISE, field_ned_gauss=given)
    assert s.field_ned_gauss == given
    r = s.imu(_x(psi=math.pi / 2), np.zeros(3), 0.004)
    np.testing.assert_allclose(r.mag_frd_gauss, given, atol=1e-12)


@pytest.mark.parametrize("lat", [90.5, -91.0, 180.0])
def test_earth_field_rejects_bad_latitude(lat: float) -> None:
    with pytest.raises(ValueError, match=r"latitude must be within \[-90, 90\] degrees"):
        earth_field_ned_gauss(lat, 8.5, 488.0)
    with pytest.raises(ValueError, match="latitude"):
        SensorSuite(rng=np.random.default_rng(0), home=(lat, 8.5, 488.0))


def test_earth_field_rejects_other_bad_input() -> None:
    with pytest.raises(ValueError, match="lon_deg must be finite"):
        earth_field_ned_gauss(47.0, math.nan, 0.0)
    with pytest.raises(ValueError, match="altitude"):
        earth_field_ned_gauss(47.0, 8.0, 900_000.0)
    with pytest.raises(ValueError, match="life span"):
        earth_field_ned_gauss(47.0, 8.0, 0.0, decimal_year=2031.0)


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


def _north_m(lat_deg: np.ndarray) -> np.ndarray:
    return (lat_deg - HOME[0]) * math.pi / 180 * 6_371_000


def test_gps_error_is_slow_with_the_stated_sigma() -> None:
    """The slow error's σ is 0.3 m per horizontal axis over a long record; from one fix to the next it
    moves by millimetres (plus the 2 cm jitter), not by decimetres as white noise would."""
    s = SensorSuite(rng=np.random.default_rng(1), home=HOME)
    north = _north_m(np.array([s.gps(_x()).lat_deg for _ in range(100_000)]))  # 10 000 s = 333 τ
    assert north.std() == pytest.approx(0.3, rel=0.15)
    step = np.diff(north)
    assert step.std() == pytest.approx(math.sqrt(2) * 0.02, rel=0.15)  # the jitter's, and nearly nothing else


def test_gps_velocity_carries_the_error_rate() -> None:
    """Position and velocity tell one story: over 10 s the position error moves by what the velocity error
    integrates to (within the jitter and the velocity's white noise)."""
    spec = SensorSpec(gps_jitter_h_m=0.0, gps_jitter_v_m=0.0, gps_vel_m_s=0.0)
    s = SensorSuite(rng=np.random.default_rng(4), home=HOME, spec=spec)
    fixes = [s.gps(_x()) for _ in range(20_000)]
    north = _north_m(np.array([g.lat_deg for g in fixes]))
    vn = np.array([g.vel_ned_m_s[0] for g in fixes])
    moved = north[100::100] - north[:-100:100]
    integrated = np.add.reduceat(vn[1:], np.arange(0, len(vn) - 1, 100))[: len(moved)] * 0.1
    assert np.std(vn) == pytest.approx(0.3 / 30.0, rel=0.2)  # σ·ω
    assert np.abs(moved - integrated).max() < 0.02 * np.abs(moved).max() + 1e-3


def _px4_drift_rate(north: np.ndarray, east: np.ndarray, dt: float = 0.1) -> np.ndarray:
    """PX4's on-ground GNSS drift check, as its gnss_checks.cpp computes it: the position's rate of change,
    low-passed over 10 s, with the filter state clamped to 10x the 0.1 m/s limit; horizontal norm."""
    c, lim = dt / 10.0, 1.0
    fn = fe = 0.0
    out = np.empty(len(north) - 1)
    for k in range(1, len(north)):
        fn = min(lim, max(-lim, (north[k] - north[k - 1]) / dt * c + fn * (1 - c)))
        fe = min(lim, max(-lim, (east[k] - east[k - 1]) / dt * c + fe * (1 - c)))
        out[k - 1] = math.hypot(fn, fe)
    return out


def test_gps_passes_px4s_drift_check_where_white_noise_fails() -> None:
    """30 min on the ground: our GPS stays under EKF2_REQ_HDRIFT (0.1 m/s) all the time; white noise of
    the same 0.3 m σ (the model before) goes over it (the "GPS Horizontal Pos Drift too high" PX4 showed)."""
    s = SensorSuite(rng=np.random.default_rng(2), home=HOME)
    fixes = [s.gps(_x()) for _ in range(18_000)]
    lat = np.array([g.lat_deg for g in fixes])
    lon = np.array([g.lon_deg for g in fixes])
    north = _north_m(lat)
    east = (lon - HOME[1]) * math.pi / 180 * 6_371_000 * math.cos(math.radians(HOME[0]))
    assert _px4_drift_rate(north, east)[100:].max() < 0.05
    white = np.random.default_rng(2).standard_normal((2, 18_000)) * 0.3
    assert _px4_drift_rate(white[0], white[1])[100:].max() > 0.1


def test_spec_rejects_negative() -> None:
    with pytest.raises(ValueError, match="gps_h_m"):
        SensorSpec(gps_h_m=-1.0)
