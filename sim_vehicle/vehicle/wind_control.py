"""Wind from a ground station: the gust command (MAV_CMD_USER_1) and the ``SIM_WIND_*`` parameters.

Shared by the one-process vehicle (``sim_vehicle.vehicle.core``) and the HIL bridge (``sim_vehicle.hil``), which
both own a ``PlantSim`` and speak the same MAVLink surface for wind (README, "Commands").
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from link.params import ParamSpec
from sim_vehicle.autopilot.params import base_specs
from sim_vehicle.errors import SimParamError
from sim_vehicle.physics.plant import Gust, PlantSim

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
    """MAV_CMD_USER_1: p1 min m/s, p2 max m/s, p3 from deg (clockwise from north), p4 duration s of
    simulation time (0/NaN = until cleared), p5 vertical m/s, up + (NaN = 0). p1 = p2 = 0 clears.

    ±inf params are for the caller to deny first (the vehicle denies them for every command); here they
    fail ``Gust``'s finiteness check.
    """
    lo, hi, frm = p[0], p[1], p[2]
    dur = 0.0 if math.isnan(p[3]) else p[3]
    vert = 0.0 if math.isnan(p[4]) else p[4]
    if lo == 0.0 and hi == 0.0:
        plant.set_gust(None)
        return GustOutcome(True, "Gust cleared")
    try:
        gust = Gust(speed_min_m_s=lo, speed_max_m_s=hi, from_deg=frm, duration_s=dur, vertical_m_s=vert,
                    start_s=plant.t_s)
    except SimParamError as exc:
        return GustOutcome(False, f"Gust denied: {exc}"[:50], warning=True)
    plant.set_gust(gust)
    return GustOutcome(True, f"Gust {lo:.1f}-{hi:.1f} m/s from {gust.from_deg:.0f} deg")
