"""Async MAVLink ground-station client: ``Vehicle.connect(url)``, state snapshots and streams, commands.

Example::

    async with await Vehicle.connect("udpin://0.0.0.0:14550") as v:
        await v.arm()
        await v.takeoff(2.0)
"""

from __future__ import annotations

from gcs.client.actions import LAWS
from gcs.client.errors import (
                               CommandDenied,
                               CommandError,
                               CommandFailed,
                               CommandTimeout,
                               CommandUnsupported,
                               ConnectTimeout,
                               GcsError,
                               MissionError,
                               ParamError,
)
from gcs.client.health import LinkHealth
from gcs.client.state import Geodetic, Home, MissionProgress, State, StatusText, Wind
from gcs.client.threaded import ThreadedVehicle
from gcs.client.vehicle import Vehicle
from link.mission import MissionItem

__all__ = ["LAWS", "CommandDenied", "CommandError", "CommandFailed", "CommandTimeout", "CommandUnsupported",
           "ConnectTimeout", "Geodetic", "GcsError", "Home", "LinkHealth", "MissionError", "MissionItem",
           "MissionProgress", "ParamError", "State", "StatusText", "ThreadedVehicle", "Vehicle", "Wind"]
