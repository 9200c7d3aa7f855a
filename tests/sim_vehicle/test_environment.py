"""Wind and sensor-noise models: directions, ranges, resampling, determinism, bad values."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim_vehicle.errors import SimParamError
from sim_vehicle.physics.sensors import SensorNoise
from sim_vehicle.physics.wind import GaussianWind, GustWind, SteadyWind, wind_unit_from


def test_wind_direction_is_where_it_comes_from() -> None:
    np.testing.assert_allclose(wind_unit_from(225.0), [math.sqrt(0.5), math.sqrt(0.5), 0.0], atol=1e-12)
    np.testing.assert_allclose(wind_unit_from(0.0), [0.0, -1.0, 0.0], atol=1e-12)  # a north wind blows south
    np.testing.assert_allclose(wind_unit_from(270.0), [1.0, 0.0, 0.0], atol=1e-12)  # a west wind blows east


def test_gust_process() -> None:
    gust = GustWind(speed_min_m_s=3.0, speed_max_m_s=5.0, from_deg=225.0, vertical_m_s=0.5, t_on_s=5.0, t_off_s=30.0)
    t = np.arange(4000) * 0.01
    v = gust.velocity(t, np.random.default_rng(1))
    on = (t >= 5.0) & (t < 30.0)
    speed = np.hypot(v[:, 0], v[:, 1])
    assert np.all(speed[~on] == 0.0) and np.all(v[~on, 2] == 0.0)
    assert speed[on].min() >= 3.0 and speed[on].max() <= 5.0
    np.testing.assert_allclose(v[on, 0], v[on, 1])  # from 225°: equal east and north parts
    assert np.all(v[on, 2] == 0.5)
    slots = speed[on].reshape(-1, 10)  # 10 samples of 10 ms per 0.1 s slot
    assert np.all(slots == slots[:, :1])
    assert len(np.unique(slots[:, 0])) == 250  # a fresh draw every slot
    v2 = gust.velocity(t, np.random.default_rng(1))
    np.testing.assert_array_equal(v, v2)


@pytest.mark.parametrize(("lo", "hi"), [(5.0, 3.0), (-1.0, 2.0), (math.nan, 2.0)])
def test_gust_rejects_bad_speeds(lo: float, hi: float) -> None:
    with pytest.raises(SimParamError):
        GustWind(speed_min_m_s=lo, speed_max_m_s=hi, from_deg=0.0)


def test_gaussian_wind_is_bounded() -> None:
    v = GaussianWind().velocity(np.arange(20000), np.random.default_rng(0))
    assert np.all(np.abs(v) <= [0.5, 0.8, 0.5])
    np.testing.assert_allclose(v.std(axis=0), np.array([0.5, 0.8, 0.5]) / 3, rtol=0.05)


def test_steady_wind() -> None:
    v = SteadyWind(speed_m_s=2.0, from_deg=90.0).velocity(np.arange(3), np.random.default_rng(0))
    np.testing.assert_allclose(v, [[-2.0, 0.0, 0.0]] * 3, atol=1e-12)  # an east wind blows west


def test_sensor_noise_layout_and_seed() -> None:
    n = SensorNoise()
    np.testing.assert_allclose(n.std, [0.01, 0.01, 0.01, 1e-3, 1e-3, 1e-3, 0.01, 0.01, 0.01, 1.5e-3, 1.5e-3, 1.5e-3])
    a = n.sample(50000, np.random.default_rng(3))
    np.testing.assert_allclose(a.std(axis=0), n.std, rtol=0.03)
    np.testing.assert_array_equal(a[:10], n.sample(10, np.random.default_rng(3)))
    with pytest.raises(SimParamError, match="pos_xy_m"):
        SensorNoise(pos_xy_m=-1.0)
