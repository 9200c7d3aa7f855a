"""Async MAVLink ground-station client: ``Vehicle.connect(url)``, state snapshots and streams, commands.

Example::

    async with await Vehicle.connect("udpin://0.0.0.0:14550") as v:
        await v.arm()
        await v.takeoff(2.0)

Services, as MAVSDK's ``drone.action`` / ``drone.param`` / ``drone.mission``: ``v.action`` (``Actions``),
``v.param`` (``Params``), ``v.mission`` (``Missions``), ``v.commands`` (``Commands``); the flat methods
(``v.arm()``, ``v.get_param()``…) delegate to them.
"""

from __future__ import annotations

from gcs.client.actions import LAWS, Actions
from gcs.client.commands import Commands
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
                               ParamNotFound,
)
from gcs.client.health import LinkHealth
from gcs.client.metadata import Metadata, MetadataResult
from gcs.client.missions import Missions
from gcs.client.params import Params
from gcs.client.state import Geodetic, Home, MissionProgress, State, StatusText, Wind
from gcs.client.threaded import ThreadedVehicle
from gcs.client.vehicle import Vehicle
from link.mission import MissionItem
from link.profile import GustCommand, GustError

__all__ = ["LAWS", "Actions", "CommandDenied", "CommandError", "CommandFailed", "CommandTimeout",
           "CommandUnsupported", "Commands", "ConnectTimeout", "Geodetic", "GcsError", "GustCommand",
           "GustError", "Home", "LinkHealth", "Metadata", "MetadataResult", "MissionError", "MissionItem",
           "MissionProgress", "Missions",
           "ParamError", "ParamNotFound", "Params", "State", "StatusText", "ThreadedVehicle", "Vehicle", "Wind"]
