"""Metrics on synthetic signals with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controllers import metrics
from controllers.metrics import MetricsError, gust_window, gust_window_source, hover_score

T = np.arange(0.0, 30.0, 0.01)  # 3000 samples at 100 Hz
OBJ = (1.0, 1.0, 1.0)


def test_hover_constant_offset() -> None:
    p = np.tile([1.3, 0.6, 1.0], (T.size, 1))  # offset (0.3, -0.4, 0): |e| = 0.5
    hs = hover_score(T, p, OBJ)
    assert hs.rms_3d_m == pytest.approx(0.5)
    np.testing.assert_allclose(hs.rms_m, [0.3, 0.4, 0.0], atol=1e-12)
    np.testing.assert_allclose(hs.mean_abs_m, [0.3, 0.4, 0.0], atol=1e-12)
    assert hs.max_abs_m == pytest.approx(0.5)
    assert hs.steady_state_m == pytest.approx(0.5)
    assert hs.time_to_within_0p1_s is None
    assert hs.fraction_within_0p1 == 0.0
    assert hs.window_s == [0.0, pytest.approx(29.99)]  # no wind: the whole file
    assert hs.window_source == "whole-record"
    assert hs.objective_enu_m == [1.0, 1.0, 1.0]


def test_hover_sinusoid() -> None:
    a = 0.2
    p = np.tile(np.array(OBJ), (T.size, 1))
    p[:, 0] += a * np.sin(2 * math.pi * 0.5 * T)  # whole periods over 30 s
    hs = hover_score(T, p, OBJ)
    assert hs.rms_3d_m == pytest.approx(a / math.sqrt(2), rel=1e-3)
    assert hs.mean_abs_m[0] == pytest.approx(2 * a / math.pi, rel=1e-3)
    assert hs.max_abs_m == pytest.approx(a, rel=1e-4)
    # |sin| <= 0.5 for a third of the time
    assert hs.fraction_within_0p1 == pytest.approx(1.0 / 3.0, abs=5e-3)


def test_hover_step_into_band() -> None:
    p = np.tile(np.array(OBJ), (T.size, 1))
    p[T < 12.0, 2] += 0.5  # 0.5 m high until t = 12 s, then on the objective
    hs = hover_score(T, p, OBJ, window_s=(5.0, 30.0))
    assert hs.window_s == [5.0, 30.0] and hs.window_source == "given"
    assert hs.time_to_within_0p1_s == pytest.approx(7.0)  # enters at 12 s and stays
    assert hs.fraction_within_0p1 == pytest.approx(18.0 / 25.0, abs=1e-3)
    assert hs.steady_state_m == 0.0
    np.testing.assert_allclose(hs.rms_m, [0.0, 0.0, 0.5 * math.sqrt(7.0 / 25.0)], rtol=2e-3)


def test_hover_window_from_the_gust() -> None:
    t = np.arange(3000) * 0.01
    wind_t = np.arange(300) * 0.1
    speed = np.where((np.arange(300) >= 50) & (np.arange(300) < 200), 4.0, 0.0)  # on over [5, 20) s
    p = np.tile(np.array(OBJ), (t.size, 1))
    p[1000:2000, 0] += 0.2  # off the objective over [10, 20) s
    hs = hover_score(t, p, OBJ, wind_t_s=wind_t, wind_h_speed_m_s=speed)
    assert hs.window_s[0] == pytest.approx(5.0)
    assert hs.window_s[1] == pytest.approx(19.99)  # last position sample whose latest wind (19.9 s) is on
    assert hs.window_source == "gust" and hs.to_dict()["window_source"] == "gust"
    assert gust_window_source(t, wind_t, speed) == (hs.window_s[0], hs.window_s[1], "gust")
    assert gust_window(t, wind_t, speed) == (hs.window_s[0], hs.window_s[1])
    assert hs.rms_3d_m == pytest.approx(0.2 * math.sqrt(1000 / 1500), rel=1e-9)
    assert hs.steady_state_m == pytest.approx(0.2)


def test_hover_window_calm_wind_is_whole_file() -> None:
    hs = hover_score(T, np.tile(np.array(OBJ), (T.size, 1)), OBJ, wind_t_s=T, wind_h_speed_m_s=np.full(T.size, 0.3))
    assert hs.window_s == [0.0, pytest.approx(29.99)] and hs.window_source == "whole-record"
    assert hs.time_to_within_0p1_s == 0.0 and hs.fraction_within_0p1 == 1.0


def test_hover_bad_inputs() -> None:
    p = np.zeros((T.size, 3))
    with pytest.raises(MetricsError, match="no position samples inside the window"):
        hover_score(T, p, OBJ, window_s=(40.0, 50.0))
    with pytest.raises(MetricsError, match="T0 < T1"):
        hover_score(T, p, OBJ, window_s=(10.0, 5.0))
    with pytest.raises(MetricsError, match="shape"):
        hover_score(T, p[:, :2], OBJ)
    with pytest.raises(MetricsError, match="objective"):
        hover_score(T, p, (1.0, math.nan, 1.0))


def test_hover_ignores_nan_samples() -> None:
    p = np.tile(np.array(OBJ), (T.size, 1))
    p[100] = np.nan
    hs = hover_score(T, p, OBJ)
    assert hs.rms_3d_m == 0.0 and math.isfinite(hs.max_abs_m)


def test_step_response_figures() -> None:
    t = np.arange(0.0, 10.0, 0.01)
    y = np.where(t < 1.0, 0.0, 30.0 * (1.0 - np.exp(-(t - 1.0) / 0.5)))
    assert metrics.rise_time(t, y, 0.0, 30.0, 1.0, 0.98) == pytest.approx(0.5 * math.log(50), abs=0.01)
    assert metrics.settling_time(t, y, 30.0, 30.0, 1.0, 0.02) == pytest.approx(0.5 * math.log(50), abs=0.01)
    assert metrics.settling_time(t, y, 30.0, 30.0, 1.0, 0.05) == pytest.approx(0.5 * math.log(20), abs=0.01)
    assert metrics.arrival_time(t, y, 30.0, 1.0) is None  # never reaches 100 %
    assert metrics.peak(t, y, 1.0) < 30.0


def test_chatter_count_thresholds_small_flips() -> None:
    big = np.tile([0.0, 2e-3], 50)  # |Δu| = 2e-3: every interior step flips
    small = np.tile([0.0, 1e-4], 50)
    assert metrics.chatter_count(big) == 98
    assert metrics.chatter_count(small) == 0
    assert metrics.chatter_count(big, start=50) == 48
    assert metrics.chatter_amplitude(big) == pytest.approx(2e-3)


def test_chatter_index_is_total_variation_per_second() -> None:
    t = np.arange(0.0, 100.0, 0.01)
    u = np.stack([np.sin(2 * math.pi * t), np.zeros_like(t)], axis=1)
    ci = metrics.chatter_index(t, u, 60.0, 100.0)
    assert ci[0] == pytest.approx(4.0, rel=2e-3)  # 4 per period, 1 Hz
    assert ci[1] == 0.0


def test_convergence_time() -> None:
    t = np.arange(0.0, 10.0, 0.1)
    e = np.exp(-t)
    assert metrics.convergence_time(t, e, 0.1) == pytest.approx(2.3)
    assert metrics.convergence_time(t, np.ones_like(t), 0.1) is None
    assert metrics.convergence_time(t, np.zeros_like(t), 0.1) == 0.0


def test_ci95_of_mean_edges_and_a_real_interval() -> None:
    from controllers.metrics import ci95_of_mean

    assert ci95_of_mean([]) is None and ci95_of_mean([0.3]) is None
    assert ci95_of_mean([0.2, 0.2, 0.2]) == [0.2, 0.2]
    x = np.random.default_rng(3).normal(0.1, 0.02, 40)
    lo, hi = ci95_of_mean(x)  # type: ignore[misc]
    assert lo < float(np.mean(x)) < hi and hi - lo < 0.05
    assert ci95_of_mean(x) == [lo, hi]  # seeded: the same values give the same interval


@pytest.mark.parametrize("n", [3, 101, 400])
def test_ci95_of_mean_in_batches_is_scipys_interval_drawn_all_at_once(n: int) -> None:
    """Drawing the resamples in batches (bounded memory, faster for big campaigns) gives exactly the interval of
    one draw of all 9999: the reports' numbers did not move when batching came in."""
    from scipy.stats import bootstrap

    from controllers.metrics import BOOTSTRAP_RESAMPLES, BOOTSTRAP_SEED, ci95_of_mean

    x = np.random.default_rng(n).gamma(2.0, 0.02, size=n)
    whole = bootstrap((x,), np.mean, confidence_level=0.95, n_resamples=BOOTSTRAP_RESAMPLES,
                      rng=np.random.default_rng(BOOTSTRAP_SEED)).confidence_interval
    assert ci95_of_mean(x) == [float(whole.low), float(whole.high)]
