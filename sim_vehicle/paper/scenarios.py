"""The paper's scenarios as data (docs/paper.md §5-7), plus the waypoint square used to check the tuning.

A scenario fixes the plant options, the evaluation rule, the step size, the reference, the wind and the
sensor noise; the gains come separately (a preset), so any law can fly any scenario.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from controllers.interface import (
    REF_ACC,
    REF_ATT_MODE,
    REF_POS,
    REF_ROLL,
    REF_SIZE,
    REF_VEL,
)
from sim_vehicle.physics.kernel import MODE_CONTINUOUS, MODE_SAMPLED
from sim_vehicle.physics.params import Plant
from sim_vehicle.physics.sensors import SensorNoise
from sim_vehicle.physics.wind import GaussianWind, GustWind, WindModel

Reference = Callable[[np.ndarray], np.ndarray]  # t_s (S,) -> ref (S, REF_SIZE)


def roll_step_reference(t_step_s: float = 4.0, amplitude_deg: float = 30.0) -> Reference:
    """Simulation I: φ_d = 0 before t_step, ``amplitude_deg`` after; position and the other angles held."""

    def ref(t_s: np.ndarray) -> np.ndarray:
        r = np.zeros((np.size(t_s), REF_SIZE))
        r[:, REF_ATT_MODE] = 1.0
        r[:, REF_ROLL] = np.where(np.asarray(t_s) >= t_step_s - 1e-9, math.radians(amplitude_deg), 0.0)
        return r

    return ref


def circle_reference(radius_m: float = 12.0, rate_rad_s: float = 0.06 * math.pi, z_m: float = 9.0) -> Reference:
    """Simulation II (Eq. 36): x = R sin(ωt), y = R cos(ωt), z = 9 m, with analytic derivatives."""

    def ref(t_s: np.ndarray) -> np.ndarray:
        t = np.asarray(t_s, dtype=float)
        s, c = np.sin(rate_rad_s * t), np.cos(rate_rad_s * t)
        r = np.zeros((t.size, REF_SIZE))
        r[:, REF_POS], r[:, REF_POS + 1], r[:, REF_POS + 2] = radius_m * s, radius_m * c, z_m
        r[:, REF_VEL], r[:, REF_VEL + 1] = radius_m * rate_rad_s * c, -radius_m * rate_rad_s * s
        r[:, REF_ACC], r[:, REF_ACC + 1] = -radius_m * rate_rad_s**2 * s, -radius_m * rate_rad_s**2 * c
        return r

    return ref


def hold_reference(point_enu_m: tuple[float, float, float]) -> Reference:
    """Hold one point (Experiment I's objective)."""

    def ref(t_s: np.ndarray) -> np.ndarray:
        r = np.zeros((np.size(t_s), REF_SIZE))
        r[:, REF_POS : REF_POS + 3] = point_enu_m
        return r

    return ref


def waypoint_reference(points_enu_m: tuple[tuple[float, float, float], ...], dwell_s: float) -> Reference:
    """Jump the set-point to each waypoint in turn, holding each for ``dwell_s`` (the last one forever)."""
    pts = np.asarray(points_enu_m, dtype=float)

    def ref(t_s: np.ndarray) -> np.ndarray:
        idx = np.minimum((np.asarray(t_s) // dwell_s).astype(int), len(pts) - 1)
        r = np.zeros((np.size(t_s), REF_SIZE))
        r[:, REF_POS : REF_POS + 3] = pts[idx]
        return r

    return ref


@dataclass(frozen=True, kw_only=True)
class Scenario:
    """One simulation set-up.

    Attributes:
        name: short id ("sim1", "sim2", "exp1", "square").
        duration_s: default length (s).
        h_s: control period and, in continuous mode, the ODE3 step (s).
        n_sub: plant ODE3 sub-steps per control period (sampled mode).
        mode: ``MODE_CONTINUOUS`` or ``MODE_SAMPLED`` (docs/paper.md §2.6).
        plant: plant options.
        reference: t_s -> reference rows.
        x0: initial state (12,), ENU.
        winds: wind models summed.
        noise: sensor noise, or None.
        preset: the gain set used when none is given.
        window_s: metric window (start, end) in s, clipped to the run.
    """

    name: str
    duration_s: float
    h_s: float
    n_sub: int
    mode: int
    plant: Plant
    reference: Reference
    x0: tuple[float, ...] = (0.0,) * 12
    winds: tuple[WindModel, ...] = ()
    noise: SensorNoise | None = None
    preset: str = "default"
    window_s: tuple[float, float] = (0.0, math.inf)
    meta: dict[str, object] = field(default_factory=dict)


EXP1_OBJECTIVE_ENU_M = (1.0, 1.0, 1.0)
EXP1_GUST = GustWind(speed_min_m_s=3.0, speed_max_m_s=5.0, from_deg=225.0, t_on_s=5.0, t_off_s=30.0)


def sim1() -> Scenario:
    """Simulation I: +30° roll step at 4 s, roll DOF only, degree mode, continuous ODE3 at h = 0.01 s."""
    return Scenario(
        name="sim1", duration_s=20.0, h_s=0.01, n_sub=1, mode=MODE_CONTINUOUS,
        plant=Plant(rotor_limits=False, gyro=False, ground=False, roll_only=True),
        reference=roll_step_reference(), preset="paper-sim1", window_s=(4.0, math.inf),
        meta={"t_step_s": 4.0, "step_deg": 30.0},
    )


def sim2() -> Scenario:
    """Simulation II: circle of Eq. 36 from rest at the origin, noise and wind on, linear wind drag."""
    return Scenario(
        name="sim2", duration_s=100.0, h_s=0.01, n_sub=1, mode=MODE_CONTINUOUS,
        plant=Plant(rotor_limits=False, wind_model="linear"),
        reference=circle_reference(), winds=(GaussianWind(),), noise=SensorNoise(),
        preset="paper-sim2", window_s=(60.0, 100.0),
    )


def exp1(*, sampled: bool = True) -> Scenario:
    """Experiment I emulation (docs/paper.md §7) on the full plant: from the ground to (1, 1, 1) m, gust
    3-5 m/s from 225° during [5, 30) s, scored over [5, 30] s; control at 100 Hz, plant 5 × 2 ms."""
    return Scenario(
        name="exp1", duration_s=30.0, h_s=0.01, n_sub=5 if sampled else 1,
        mode=MODE_SAMPLED if sampled else MODE_CONTINUOUS,
        plant=Plant(wind_model="linear+quadratic"), reference=hold_reference(EXP1_OBJECTIVE_ENU_M),
        winds=(EXP1_GUST,), noise=SensorNoise(), preset="default", window_s=(5.0, 30.0),
        meta={"objective_enu_m": EXP1_OBJECTIVE_ENU_M},
    )


SQUARE_WAYPOINTS_ENU_M = ((1.0, 1.0, 1.0), (3.0, 1.0, 1.0), (3.0, 3.0, 1.0), (1.0, 3.0, 1.0))


def square(dwell_s: float = 6.0) -> Scenario:
    """Four waypoints 2 m apart at 1 m height, flown from the ground on the full plant, no wind."""
    return Scenario(
        name="square", duration_s=dwell_s * len(SQUARE_WAYPOINTS_ENU_M), h_s=0.01, n_sub=5, mode=MODE_SAMPLED,
        plant=Plant(wind_model="linear+quadratic"),
        reference=waypoint_reference(SQUARE_WAYPOINTS_ENU_M, dwell_s), noise=SensorNoise(), preset="default",
        meta={"waypoints_enu_m": SQUARE_WAYPOINTS_ENU_M, "dwell_s": dwell_s},
    )


SCENARIOS: dict[str, Callable[[], Scenario]] = {"sim1": sim1, "sim2": sim2, "exp1": exp1, "square": square}
