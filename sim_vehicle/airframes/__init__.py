"""Airframes: one module each, a unit on every line."""

from sim_vehicle.airframes.mambo import MAMBO

AIRFRAMES = {"mambo": MAMBO}

__all__ = ["AIRFRAMES", "MAMBO"]
