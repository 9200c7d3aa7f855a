"""The sim_vehicle package's exceptions."""

from __future__ import annotations


class SimVehicleError(Exception):
    """Base of every error raised by ``sim_vehicle``."""


class SimParamError(SimVehicleError, ValueError):
    """A plant, wind, noise or scenario parameter is out of range; the message names it."""
