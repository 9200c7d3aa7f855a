"""The plant side of the seam, stepped online: physics, wind (steady, turbulence, gust) and sensors.

Input: commanded squared rotor speeds per control period. Output: the measured state (true state plus
sensor noise) that the autopilot sees, and the true wind that WIND_COV reports.
"""

from __future__ import annotations

import math

import numpy as np

from sim_vehicle.physics.sensors import SensorNoise
from sim_vehicle.physics.wind import wind_unit_from
from sim_vehicle.errors import SimParamError
from controllers._jit import background, pure_python
from sim_vehicle.physics.kernel import make_workspace as _make_workspace
from sim_vehicle.physics.kernel import plant_period as _plant_period
from sim_vehicle.physics.params import Plant

# plain Python until compiled: the vehicle never waits for numba (controllers._jit.background)
plant_period = background(_plant_period)
make_workspace = pure_python(_make_workspace)  # called once per plant: never worth a compilation
GUST_RESAMPLE_S = 0.1
MAX_GUST_M_S = 30.0
MAX_VERTICAL_M_S = 10.0


class Gust:
    """An active gust: speed uniform in [min, max] m/s, resampled every 0.1 s of simulation time."""

    def __init__(self, *, speed_min_m_s: float, speed_max_m_s: float, from_deg: float, duration_s: float,
                 vertical_m_s: float, start_s: float) -> None:
        for name, v in (("min speed", speed_min_m_s), ("max speed", speed_max_m_s), ("direction", from_deg),
                        ("duration", duration_s), ("vertical speed", vertical_m_s)):
            if not math.isfinite(v):
                raise SimParamError(f"gust {name} must be finite, got {v}")
        if not 0.0 <= speed_min_m_s <= speed_max_m_s <= MAX_GUST_M_S:
            raise SimParamError(f"gust speeds need 0 <= min <= max <= {MAX_GUST_M_S} m/s, "
                                f"got {speed_min_m_s}..{speed_max_m_s}")
        if duration_s < 0.0:
            raise SimParamError(f"gust duration must be >= 0 s (0 = until cleared), got {duration_s}")
        if abs(vertical_m_s) > MAX_VERTICAL_M_S:
            raise SimParamError(f"gust vertical speed must be within ±{MAX_VERTICAL_M_S} m/s, got {vertical_m_s}")
        self.speed_min_m_s, self.speed_max_m_s = speed_min_m_s, speed_max_m_s
        self.from_deg = from_deg % 360.0
        self.vertical_m_s = vertical_m_s
        self.end_s = math.inf if duration_s == 0.0 else start_s + duration_s
        self.next_draw_s = start_s
        self.speed_m_s = 0.0

    def velocity(self, t_s: float, rng: np.random.Generator) -> np.ndarray:
        if t_s >= self.next_draw_s - 1e-9:
            self.speed_m_s = float(rng.uniform(self.speed_min_m_s, self.speed_max_m_s))
            self.next_draw_s += GUST_RESAMPLE_S
        v = self.speed_m_s * wind_unit_from(self.from_deg)
        v[2] = self.vertical_m_s
        return v


class PlantSim:
    """Online plant. ``x`` is the true state (12,), ENU; ``t_s`` simulation time."""

    def __init__(self, *, plant: Plant, rng: np.random.Generator, noise: SensorNoise | None = None,
                 h_s: float = 0.01, n_sub: int = 5) -> None:
        self.plant = plant
        self.q = plant.vector()
        self.rng = rng
        # Gusts draw from a generator of their own, so that a gust's speeds depend on the seed and on how
        # many gusts came before, not on the control tick at which the command arrived (which the link
        # decides): the same seed gives the same gust however the ground station's timing falls.
        self.gust_rng = np.random.default_rng(rng.integers(2**63))
        self.noise = noise
        self.h_s, self.n_sub = h_s, n_sub
        self.x = np.zeros(12)
        self.t_s = 0.0
        self.ws = make_workspace()
        self.steady_m_s = np.zeros(3)
        self.turbulence_m_s = 0.0
        self.gust: Gust | None = None
        self.wind_m_s = np.zeros(3)
        self.w_sq = np.zeros(4)

    def set_steady_wind(self, speed_m_s: float, from_deg: float) -> None:
        self.steady_m_s = speed_m_s * wind_unit_from(from_deg)

    def set_gust(self, gust: Gust | None) -> None:
        self.gust = gust

    def _wind(self) -> np.ndarray:
        v = self.steady_m_s.copy()
        if self.turbulence_m_s > 0.0:
            v += self.rng.standard_normal(3) * self.turbulence_m_s
        if self.gust is not None:
            if self.t_s >= self.gust.end_s:
                self.gust = None
            else:
                v += self.gust.velocity(self.t_s, self.gust_rng)
        return v

    def measure(self) -> np.ndarray:
        """The state the autopilot sees: true state plus one draw of sensor noise, shape (12,)."""
        if self.noise is None:
            return self.x.copy()
        return self.x + self.noise.sample(1, self.rng)[0]

    def step(self, w_sq_cmd: np.ndarray) -> None:
        """Advance one control period with the commanded squared rotor speeds (rad²/s², shape (4,))."""
        self.wind_m_s = self._wind()
        plant_period(self.x, np.asarray(w_sq_cmd, dtype=float), self.wind_m_s, self.q, self.h_s, self.n_sub,
                     self.ws)
        self.w_sq = self.ws[9].copy()
        self.t_s += self.h_s

    @property
    def delivered_u(self) -> np.ndarray:
        return self.ws[8].copy()
