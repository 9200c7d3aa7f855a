"""Reaching-time tests R-1 to R-3 and L-1 of docs/paper.md §3.5 (R-4 is in tests/sim_vehicle)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.integrate
import scipy.linalg

from controllers import ControllerParamError
from controllers.reaching_time import (
    frozen_astrl_reaching_time,
    lyapunov_bound,
    simulate_reaching_time,
    sta_matrix,
    sta_reaching_time,
)

REFERENCE = [  # (k1, k2, σ0, v0) -> T (s), docs/paper.md §3.5
    ((30, 30, -150, 0), 1.41952),
    ((30, 30, -2.618, 0), 0.187530),
    ((4, 1, 1, 0), 0.81322),
    ((2, 0.5, 1, 0), 1.47152),  # double eigenvalue
    ((3, 1, -2, 0.7), 1.83365),
    ((2, 1, 1, 0), 1.34783),  # complex
    ((1, 1, 1, -0.3), 2.71778),  # complex
    ((1, 0.01, 30, 0), 20.5966),
    ((0.02, 0.03, 0.1, 0), 40.269),  # complex
    ((0.4, 1e-4, 0.5, 0), 7.0208),  # stiff: closed form only
]


def _quadrature(k1: float, k2: float, sigma0: float, v0: float) -> float:
    a = sta_matrix(k1, k2)
    xi0 = np.array([math.copysign(math.sqrt(abs(sigma0)), sigma0), v0])
    val, _ = scipy.integrate.quad(lambda eta: abs((scipy.linalg.expm(a * eta) @ xi0)[0]), 0, np.inf, limit=400)
    return float(val)


@pytest.mark.parametrize(("args", "want"), REFERENCE)
def test_r1_closed_form_matches_reference_values(args: tuple[float, ...], want: float) -> None:
    assert sta_reaching_time(*args) == pytest.approx(want, rel=1e-4)


@pytest.mark.filterwarnings("ignore::scipy.integrate.IntegrationWarning")
@pytest.mark.parametrize(("args", "want"), REFERENCE[:9])
def test_r1_closed_form_matches_quadrature(args: tuple[float, ...], want: float) -> None:
    assert sta_reaching_time(*args) == pytest.approx(_quadrature(*args), rel=1e-4)


@pytest.mark.parametrize("args", [(30, 30, -150, 0), (4, 1, 1, 0), (2, 1, 1, 0), (3, 1, -2, 0.7)])
def test_r2_closed_form_matches_simulation(args: tuple[float, ...]) -> None:
    t_sim = simulate_reaching_time(*args, h=1e-4)
    assert t_sim == pytest.approx(sta_reaching_time(*args), rel=5e-3)


@pytest.mark.parametrize(("alpha", "beta", "sigma0"), [(0.5, 0.9, -150.0), (0.5, 0.9, -2.618), (0.5, 0.9, 1.0),
                                                        (0.5, 0.9, 30.0), (0.3, 0.5, -10.0), (0.8, 1.5, 5.0)])
def test_r3_astrl_lies_between_frozen_and_tsta(alpha: float, beta: float, sigma0: float) -> None:
    t_tsta = sta_reaching_time(30, 30, sigma0)
    t_astrl = simulate_reaching_time(30, 30, sigma0, alpha=alpha, beta=beta)
    t_frozen = frozen_astrl_reaching_time(30, 30, alpha, beta, sigma0)
    assert t_frozen <= t_astrl < t_tsta


def test_r3_reference_numbers() -> None:
    assert simulate_reaching_time(30, 30, -150, alpha=0.5, beta=0.9) == pytest.approx(1.066, abs=2e-3)
    assert frozen_astrl_reaching_time(30, 30, 0.5, 0.9, -150) == pytest.approx(0.747, abs=1e-3)


def test_l1_lyapunov_bound_is_valid_and_loose() -> None:
    rng = np.random.default_rng(7)
    for _ in range(40):
        k1, k2 = rng.uniform(0.5, 40.0), rng.uniform(0.1, 40.0)
        sigma0, v0 = rng.uniform(-100, 100), rng.uniform(-5, 5)
        p = scipy.linalg.solve_continuous_lyapunov(sta_matrix(k1, k2).T, -np.eye(2))
        assert np.all(np.linalg.eigvalsh(p) > 0)
        assert sta_reaching_time(k1, k2, sigma0, v0) <= lyapunov_bound(k1, k2, sigma0, v0)
    assert lyapunov_bound(30, 30, -150) == pytest.approx(481.5, rel=1e-3)


@pytest.mark.parametrize("bad", [{"k1": 0.0}, {"k2": -1.0}, {"k1": math.nan}, {"sigma0": math.inf}])
def test_bad_reaching_time_arguments(bad: dict[str, float]) -> None:
    args = {"k1": 1.0, "k2": 1.0, "sigma0": 1.0} | bad
    with pytest.raises(ControllerParamError, match=next(iter(bad))):
        sta_reaching_time(**args)
