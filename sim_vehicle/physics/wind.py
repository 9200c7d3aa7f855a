"""Wind models (docs/paper.md §7-8). All randomness comes from an injected generator.

Each model turns sample times (s, shape (S,)) into per-step values held over one control period:
wind velocities in ENU m/s, shape (S, 3).
Draws are made in time order, so drawing a run in chunks gives exactly the same numbers as drawing
it at once (``Generator.standard_normal`` and ``uniform`` carry no state between calls); a gust's speed
slot that straddles two chunks is drawn once when the chunks go through one :class:`WindStream` (the
online plant's way of sampling a model, one control period at a time).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from sim_vehicle.errors import SimParamError


def wind_unit_from(from_deg: float) -> np.ndarray:
    """Unit ENU vector the air moves *toward*, for a wind coming *from* ``from_deg`` (clockwise from north).

    225° (from the south-west) blows toward +x (east) and +y (north), as the paper's gust does.
    """
    to = math.radians(from_deg + 180.0)
    return np.array([math.sin(to), math.cos(to), 0.0])


def _finite(name: str, *values: float) -> None:
    for v in values:
        if not math.isfinite(v):
            raise SimParamError(f"{name} must be finite, got {v}")


@dataclass(frozen=True, kw_only=True)
class GustWind:
    """The gust process: speed uniform in [min, max] m/s, resampled every ``resample_s`` (ZOH), blowing
    from ``from_deg`` during [t_on_s, t_off_s), plus a constant vertical speed (m/s, up +)."""

    speed_min_m_s: float
    speed_max_m_s: float
    from_deg: float
    vertical_m_s: float = 0.0
    t_on_s: float = 0.0
    t_off_s: float = math.inf
    resample_s: float = 0.1

    def __post_init__(self) -> None:
        _finite("gust speed", self.speed_min_m_s, self.speed_max_m_s, self.from_deg, self.vertical_m_s)
        if not 0.0 <= self.speed_min_m_s <= self.speed_max_m_s:
            raise SimParamError(
                f"gust speeds need 0 <= min <= max, got min={self.speed_min_m_s}, max={self.speed_max_m_s}")
        if not self.resample_s > 0.0:
            raise SimParamError(f"resample_s must be > 0, got {self.resample_s}")

    def velocity(self, t_s: np.ndarray, rng: np.random.Generator, held: GustHeld | None = None) -> np.ndarray:
        """Wind velocity at each sample time (ascending), ENU m/s, shape (S, 3). One speed draw per resample
        slot. ``held``: the last slot drawn by earlier calls and its speed (a :class:`WindStream` carries it),
        so that a slot already drawn is not drawn again; None: ``t_s`` is the whole series."""
        t_s = np.asarray(t_s, dtype=float)
        out = np.zeros((t_s.size, 3))
        on = (t_s >= self.t_on_s) & (t_s < self.t_off_s)
        if not on.any():
            return out
        slot = np.floor((t_s[on] - self.t_on_s) / self.resample_s + 1e-9).astype(np.int64)
        first, last = int(slot[0]), int(slot[-1])
        if held is not None and held.slot is not None and held.slot <= first:
            base = held.slot  # slot ``base`` is drawn already: draw only the slots after it
            speeds = np.empty(last - base + 1)
            speeds[0] = held.speed_m_s
            speeds[1:] = rng.uniform(self.speed_min_m_s, self.speed_max_m_s, size=last - base)
        else:
            base = first
            speeds = rng.uniform(self.speed_min_m_s, self.speed_max_m_s, size=last - first + 1)
        if held is not None:
            held.slot, held.speed_m_s = last, float(speeds[-1])
        s = speeds[slot - base]
        out[on] = s[:, None] * wind_unit_from(self.from_deg)
        out[on, 2] = self.vertical_m_s
        return out

    def velocity_at(self, t_s: float, rng: np.random.Generator, held: GustHeld) -> np.ndarray:
        """``velocity`` for one sample time after those ``held`` has seen, shape (3,): the same draws and
        numbers, without the array overhead (the online plant calls it every control period)."""
        out = np.zeros(3)
        if not self.t_on_s <= t_s < self.t_off_s:
            return out
        slot = math.floor((t_s - self.t_on_s) / self.resample_s + 1e-9)
        if held.slot is None or slot < held.slot:
            held.speed_m_s = float(rng.uniform(self.speed_min_m_s, self.speed_max_m_s, size=1)[0])
        elif slot > held.slot:
            drawn = rng.uniform(self.speed_min_m_s, self.speed_max_m_s, size=slot - held.slot)
            held.speed_m_s = float(drawn[-1])
        held.slot = slot
        out[:] = held.speed_m_s * wind_unit_from(self.from_deg)
        out[2] = self.vertical_m_s
        return out


@dataclass(frozen=True, kw_only=True)
class GaussianWind:
    """White Gaussian wind per axis, redrawn every step, σ = bound/3, clipped to ±bound (docs/paper.md §6)."""

    bound_m_s: tuple[float, float, float] = (0.5, 0.8, 0.5)

    def velocity(self, t_s: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        b = np.asarray(self.bound_m_s, dtype=float)
        v = rng.standard_normal((np.size(t_s), 3)) * (b / 3.0)
        return np.clip(v, -b, b)

    def velocity_at(self, t_s: float, rng: np.random.Generator) -> np.ndarray:
        """``velocity`` for one sample, shape (3,): the same draw, without the array overhead."""
        v = rng.standard_normal(3)
        bound = self.bound_m_s
        return np.array([min(max(x * (b / 3.0), -b), b) for x, b in zip(v.tolist(), bound, strict=True)])


@dataclass(frozen=True, kw_only=True)
class SteadyWind:
    """Constant wind of ``speed_m_s`` from ``from_deg`` (ArduPilot's SIM_WIND_SPD / SIM_WIND_DIR)."""

    speed_m_s: float
    from_deg: float

    def velocity(self, t_s: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        return np.broadcast_to(self.speed_m_s * wind_unit_from(self.from_deg), (np.size(t_s), 3)).copy()

    def velocity_at(self, t_s: float, rng: np.random.Generator) -> np.ndarray:
        """``velocity`` for one sample, shape (3,)."""
        return self.speed_m_s * wind_unit_from(self.from_deg)


WindModel = GustWind | GaussianWind | SteadyWind


@dataclass
class GustHeld:
    """What a :class:`WindStream` of a gust remembers between calls: the last slot drawn and its speed."""

    slot: int | None = None
    speed_m_s: float = 0.0


@dataclass
class WindStream:
    """One wind model sampled online from its own generator, a period (or a chunk) at a time, in time order.

    The values equal ``model.velocity`` over the whole series drawn at once with a generator in the same
    state, however the series is cut: the online plant's gust is the scenarios' ``GustWind``, with the same
    draws.
    """

    model: WindModel
    rng: np.random.Generator
    held: GustHeld = field(default_factory=GustHeld)

    def velocity(self, t_s: np.ndarray) -> np.ndarray:
        """Wind velocity at the sample times (later than those of earlier calls), ENU m/s, shape (S, 3)."""
        if isinstance(self.model, GustWind):
            return self.model.velocity(t_s, self.rng, self.held)
        return self.model.velocity(t_s, self.rng)

    def velocity_at(self, t_s: float) -> np.ndarray:
        """``velocity`` for one sample time, shape (3,) (the online plant's per-period call)."""
        if isinstance(self.model, GustWind):
            return self.model.velocity_at(t_s, self.rng, self.held)
        return self.model.velocity_at(t_s, self.rng)


def wind_series(models: tuple[WindModel, ...], t_s: np.ndarray,
                rngs: list[np.random.Generator]) -> np.ndarray:
    """Sum of the wind models at the sample times, each drawing from its own generator, shape (S, 3)."""
    out = np.zeros((np.size(t_s), 3))
    for model, rng in zip(models, rngs, strict=True):
        out += model.velocity(t_s, rng)
    return out
