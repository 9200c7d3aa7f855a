"""The plant side of the seam, stepped online: physics, wind (steady, turbulence, gust) and sensors.

Input: commanded squared rotor speeds per control period. Output: the measured state (true state plus
sensor noise) that the autopilot sees, and the true wind that WIND_COV reports.
"""

from __future__ import annotations

import math

import numpy as np

from controllers._jit import background, pure_python
from link.profile import GustCommand
from sim_vehicle.physics.kernel import make_workspace as _make_workspace
from sim_vehicle.physics.kernel import plant_period as _plant_period
from sim_vehicle.physics.params import Plant
from sim_vehicle.physics.sensors import SensorNoise
from sim_vehicle.physics.wind import GaussianWind, GustWind, SteadyWind, WindStream

# plain Python until compiled: the vehicle never waits for numba (controllers._jit.background)
plant_period = background(_plant_period)
make_workspace = pure_python(_make_workspace)  # called once per plant: never worth a compilation


class PlantSim:
    """Online plant. ``x`` is the true state (12,), ENU; ``t_s`` simulation time.

    Its wind is the scenarios' models (``physics.wind``) sampled one control period at a time: a steady
    ``SteadyWind``, turbulence as a ``GaussianWind`` of σ = ``turbulence_m_s`` per axis (clipped at 3σ, as the
    paper's), and a gust as a ``GustWind`` from the time it was set, drawn through a ``WindStream`` from
    ``gust_rng``. Sensor noise and turbulence draw from ``rng``, in that order within a period.
    """

    def __init__(self, *, plant: Plant, rng: np.random.Generator, noise: SensorNoise | None = None,
                 h_s: float = 0.01, n_sub: int = 5, gust_rng: np.random.Generator | None = None) -> None:
        self.plant = plant
        self.q = plant.vector()
        self.rng = rng
        # Gusts draw from a generator of their own, so that a gust's speeds depend on the seed and on how
        # many gusts came before, not on the control tick at which the command arrived (which the link
        # decides): the same seed gives the same gust however the ground station's timing falls. By default
        # it is seeded from ``rng``; pass one to draw what a scenario's gust draws (``paper.simulate``).
        self.gust_rng = np.random.default_rng(rng.integers(2**63)) if gust_rng is None else gust_rng
        self.noise = noise
        self.h_s, self.n_sub = h_s, n_sub
        self.x = np.zeros(12)
        self.t_s = 0.0
        self.ws = make_workspace()
        self.steady = SteadyWind(speed_m_s=0.0, from_deg=0.0)
        self._turbulence: GaussianWind | None = None
        self.gust: GustCommand | None = None
        self._gust: WindStream | None = None
        self._gust_end_s = math.inf
        self.wind_m_s = np.zeros(3)
        self.w_sq = np.zeros(4)

    @property
    def steady_m_s(self) -> np.ndarray:
        """The steady wind's velocity, ENU m/s, shape (3,)."""
        return self.steady.velocity_at(0.0, self.rng)

    def set_steady_wind(self, speed_m_s: float, from_deg: float) -> None:
        self.steady = SteadyWind(speed_m_s=speed_m_s, from_deg=from_deg)

    @property
    def turbulence_m_s(self) -> float:
        """Turbulence standard deviation per axis, m/s (0: none)."""
        return 0.0 if self._turbulence is None else self._turbulence.bound_m_s[0] / 3.0

    @turbulence_m_s.setter
    def turbulence_m_s(self, sigma_m_s: float) -> None:
        self._turbulence = GaussianWind(bound_m_s=(3.0 * sigma_m_s,) * 3) if sigma_m_s > 0.0 else None

    def set_gust(self, gust: GustCommand | None) -> None:
        """Start ``gust`` now (already validated: ``GustCommand`` checks on construction), for its duration of
        simulation time; None or a clearing command ends the gust."""
        if gust is None or gust.clears:
            self.gust, self._gust = None, None
            return
        end_s = math.inf if gust.duration_s == 0.0 else self.t_s + gust.duration_s
        model = GustWind(speed_min_m_s=gust.min_m_s, speed_max_m_s=gust.max_m_s, from_deg=gust.from_deg,
                         vertical_m_s=gust.vertical_m_s, t_on_s=self.t_s, t_off_s=end_s)
        self.gust, self._gust, self._gust_end_s = gust, WindStream(model, self.gust_rng), end_s

    def _wind(self) -> np.ndarray:
        v = self.steady.velocity_at(self.t_s, self.rng)
        if self._turbulence is not None:
            v += self._turbulence.velocity_at(self.t_s, self.rng)
        if self._gust is not None:
            if self.t_s >= self._gust_end_s:
                self.gust, self._gust = None, None
            else:
                v += self._gust.velocity_at(self.t_s)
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
