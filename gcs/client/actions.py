"""``Actions``: the flight actions of ``gcs.client.Vehicle`` (``vehicle.action``), each one command.

arm, take off, land, modes, goto, gust, law switch. Collaborators: ``Commands`` (the transaction),
``Params`` (the law is a parameter), the live ``State`` (home, law), ``record_event`` and a getter of the
component that streams WIND_COV (the gust's target).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable

import numpy as np

from gcs.client.commands import Commands
from gcs.client.errors import CommandFailed, CommandUnsupported
from gcs.client.params import Params
from gcs.client.recording import RecordEvent
from gcs.client.state import State
from link import frames
from link.dialect import mav
from link.profile import LAW_CODES, LAW_PARAM, MAIN_AUTO, MAV_CMD_GUST, SUB_LOITER, GustCommand, law_code

log = logging.getLogger(__name__)

#: CTL_LAW values, name -> code (``link.profile.LAW_CODES``; exported as ``gcs.client.LAWS``).
LAWS = LAW_CODES

__all__ = ["LAWS", "MAV_CMD_GUST", "Actions"]


class Actions:
    """Thin wrappers over ``Commands.command`` (and ``Params.set`` for the law)."""

    def __init__(self, commands: Commands, params: Params, state: State, *, record_event: RecordEvent,
                 wind_component: Callable[[], int | None]) -> None:
        self._commands = commands
        self._params = params
        self._state = state
        self._record_event = record_event
        self._wind_component = wind_component

    async def arm(self) -> None:
        """COMPONENT_ARM_DISARM 1. Raises CommandDenied when the arming checks fail."""
        await self._commands.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)

    async def disarm(self) -> None:
        """COMPONENT_ARM_DISARM 0 (refused in the air)."""
        await self._commands.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 0)

    async def takeoff(self, alt_m: float | None = None) -> None:
        """NAV_TAKEOFF to ``alt_m`` m above home; None: the vehicle's MIS_TAKEOFF_ALT (param7 NaN).

        Returns when the command is accepted, not when the height is reached.
        """
        alt = math.nan
        if alt_m is not None:
            home = self._state.home
            alt = home.alt_m + alt_m if home is not None else float(alt_m)  # AMSL, as PX4; else height
        await self._commands.command(mav.MAV_CMD_NAV_TAKEOFF, *[math.nan] * 6, alt)

    async def land(self) -> None:
        """NAV_LAND here."""
        await self._commands.command(mav.MAV_CMD_NAV_LAND, *[math.nan] * 7)

    async def rtl(self) -> None:
        """NAV_RETURN_TO_LAUNCH."""
        await self._commands.command(mav.MAV_CMD_NAV_RETURN_TO_LAUNCH)

    async def hold(self) -> None:
        """DO_SET_MODE to AUTO.LOITER (1, 4, 3)."""
        await self.set_mode(MAIN_AUTO, SUB_LOITER)

    async def set_mode(self, main_mode: int, sub_mode: int = 0) -> None:
        """DO_SET_MODE with PX4 main/sub mode (custom mode flag set)."""
        await self._commands.command(mav.MAV_CMD_DO_SET_MODE, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                                     main_mode, sub_mode)

    async def goto(self, e_m: float, n_m: float, u_m: float, *, yaw_deg: float | None = None) -> None:
        """DO_REPOSITION to the local ENU point (m from home) as COMMAND_INT in MAV_FRAME_GLOBAL, altitude AMSL
        (home's + ``u_m``), as MAVSDK's ``goto_location`` sends it: PX4 (v1.18) takes COMMAND_INT's z as AMSL
        whatever the frame, so a relative-altitude frame sent it to 1 m *above sea level* (it landed).

        Raises:
            CommandFailed: no HOME_POSITION received yet (the ENU origin is unknown).
        """
        home = self._state.home
        if home is None:
            raise CommandFailed("goto needs the vehicle's HOME_POSITION, none received yet",
                                command=mav.MAV_CMD_DO_REPOSITION)
        home_lla = (home.lat_deg, home.lon_deg, home.alt_m)
        lat, lon, _ = frames.enu_to_geodetic(np.array((e_m, n_m, 0.0)), home_lla)
        yaw = math.nan if yaw_deg is None else float(yaw_deg)
        await self._commands.command(mav.MAV_CMD_DO_REPOSITION, -1.0, mav.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE,
                                     0.0, yaw, round(lat * 1e7), round(lon * 1e7), home.alt_m + float(u_m),
                                     use_int=True, frame=mav.MAV_FRAME_GLOBAL)

    async def start_mission(self) -> None:
        """MISSION_START 0, 0: fly the whole mission from its first item."""
        await self._commands.command(mav.MAV_CMD_MISSION_START, 0, 0)

    async def set_message_rate(self, msg_id: int, hz: float) -> None:
        """SET_MESSAGE_INTERVAL: ``hz`` > 0 a rate, 0 the default, < 0 off."""
        interval = -1.0 if hz < 0 else 0.0 if hz == 0 else 1e6 / hz
        await self._commands.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, interval)

    async def gust(self, min_m_s: float, max_m_s: float, from_deg: float, duration_s: float = 0.0,
                   vertical_m_s: float = 0.0) -> None:
        """The vehicle's wind gust (``link.profile.GustCommand``, MAV_CMD_USER_1 31010), sent to the
        component that streams WIND_COV.

        Args:
            min_m_s, max_m_s: horizontal speed range, m/s (redrawn every 0.1 s of vehicle time).
            from_deg: where the wind comes from, deg clockwise from north (225: blows toward NE).
            duration_s: s of vehicle time, 0 until cleared.
            vertical_m_s: vertical wind, m/s, up +.

        Raises:
            link.profile.GustError (a ValueError): a value the profile refuses (nothing is sent).
            CommandUnsupported: no component streams WIND_COV (nothing is sent), or the vehicle says so.
        """
        await self.send_gust(GustCommand(min_m_s, max_m_s, from_deg, duration_s, vertical_m_s))

    async def send_gust(self, gust: GustCommand) -> None:
        """Send a validated gust (as ``gust``)."""
        compid = self._wind_component()
        if compid is None:
            raise CommandUnsupported("no component streams WIND_COV: the vehicle has no gust command",
                                     command=MAV_CMD_GUST)
        await self._commands.command(MAV_CMD_GUST, *gust.to_params(), component=compid)
        self._record_event("gust", {"min_m_s": gust.min_m_s, "max_m_s": gust.max_m_s,
                                    "from_deg": gust.from_deg, "duration_s": gust.duration_s,
                                    "vertical_m_s": gust.vertical_m_s})

    async def clear_gust(self) -> None:
        """End the gust (p1 = p2 = 0)."""
        await self.gust(0.0, 0.0, 0.0)

    async def set_law(self, name: str) -> None:
        """Set CTL_LAW: ``"csmc"``, ``"tsta"``, ``"astrl"`` or ``"pid"``. Raises ValueError otherwise."""
        code = law_code(name)
        await self._params.set(LAW_PARAM, code)
        self._state.law = code
        self._record_event("law", {"law": name.lower(), "ctl_law": code})

    def set_objective(self, e_m: float, n_m: float, u_m: float) -> None:
        """Record the objective point (ENU m) that the hover score measures against (``/gcs/events``)."""
        self._record_event("objective", {"enu_m": [float(e_m), float(n_m), float(u_m)]})
