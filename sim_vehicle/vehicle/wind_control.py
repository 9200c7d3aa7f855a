"""Wind from a ground station: the gust command (``link.profile.MAV_CMD_GUST``, MAV_CMD_USER_1) and the
``SIM_WIND_*`` parameters.

Shared by the one-process vehicle (``sim_vehicle.vehicle.core``) and the HIL bridge (``sim_vehicle.hil``),
which both own a ``PlantSim`` and speak the same MAVLink surface for wind (README, "Commands").
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

from link.params import ParamSpec
from link.profile import GustCommand, GustError
from sim_vehicle.autopilot.params import base_specs
from sim_vehicle.physics.plant import PlantSim

WIND_PARAM_NAMES: tuple[str, ...] = ("SIM_WIND_SPD", "SIM_WIND_DIR", "SIM_WIND_TURB")


@dataclass(frozen=True)
class GustOutcome:
    """What a gust command did: ``accepted`` (else DENIED), a STATUSTEXT (≤ 50 chars) and its level."""

    accepted: bool
    text: str
    warning: bool = False


def wind_param_specs() -> list[ParamSpec]:
    """The ``SIM_WIND_*`` parameter specs, exactly as the vehicle has them (speed m/s, from deg, turb m/s)."""
    return [s for s in base_specs() if s.name in WIND_PARAM_NAMES]


def apply_wind_param(plant: PlantSim, name: str, get: Callable[[str], float]) -> bool:
    """Apply a changed ``SIM_WIND_*`` parameter (read through ``get``) to the plant; False for other names."""
    if name in ("SIM_WIND_SPD", "SIM_WIND_DIR"):
        plant.set_steady_wind(get("SIM_WIND_SPD"), get("SIM_WIND_DIR"))
        return True
    if name == "SIM_WIND_TURB":
        plant.turbulence_m_s = get("SIM_WIND_TURB")
        return True
    return False


def apply_gust_command(plant: PlantSim, p: Sequence[float]) -> GustOutcome:
    """The gust command (``link.profile.MAV_CMD_GUST``), its params read and validated by
    ``link.profile.GustCommand.from_params`` (the one validation of a gust): p1 min m/s, p2 max m/s, p3 from
    deg (clockwise from north), p4 duration s of simulation time (0/NaN = until cleared), p5 vertical m/s,
    up + (NaN = 0). p1 = p2 = 0 clears. A gust the profile refuses (±inf or NaN speeds, out of its limits)
    is denied with the reason and changes nothing.
    """
    try:
        gust = GustCommand.from_params(p)
    except GustError as exc:
        return GustOutcome(False, f"Gust denied: {exc}", warning=True)
    plant.set_gust(gust)
    if gust.clears:
        return GustOutcome(True, "Gust cleared")
    return GustOutcome(True, f"Gust {gust.min_m_s:.1f}-{gust.max_m_s:.1f} m/s from {gust.from_deg:.0f} deg")
