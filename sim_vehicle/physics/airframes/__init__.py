"""Airframes: one module each, a unit on every line."""

from sim_vehicle.physics.airframes.iris import IRIS
from sim_vehicle.physics.airframes.mambo import MAMBO

AIRFRAMES = {"mambo": MAMBO, "iris": IRIS}

__all__ = ["AIRFRAMES", "IRIS", "MAMBO"]
