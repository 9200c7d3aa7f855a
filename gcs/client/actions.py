"""Flight actions of ``gcs.client.Vehicle`` (a mixin: ``self`` is the Vehicle): each one command."""

from __future__ import annotations

import logging
import math

from gcs.client.errors import (
    CommandFailed,
    CommandUnsupported,
)
from link import frames
from link.dialect import mav
from link.profile import LAW_CODES, MAIN_AUTO, MAV_CMD_GUST, SUB_LOITER, GustCommand, law_code

log = logging.getLogger(__name__)

#: CTL_LAW values, name -> code (``link.profile.LAW_CODES``; exported as ``gcs.client.LAWS``).
LAWS = LAW_CODES


class ActionsMixin:
    """arm, take off, land, modes, goto, gust, law switch: thin wrappers over ``Vehicle.command``."""


    async def arm(self) -> None:
        """COMPONENT_ARM_DISARM 1. Raises CommandDenied when the arming checks fail."""
        await self.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)

    async def disarm(self) -> None:
        """COMPONENT_ARM_DISARM 0 (refused in the air)."""
        await self.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 0)

    async def takeoff(self, alt_m: float | None = None) -> None:
        """NAV_TAKEOFF to ``alt_m`` m above home; None: the vehicle's MIS_TAKEOFF_ALT (param7 NaN).

        Returns when the command is accepted, not when the height is reached.
        """
        alt = math.nan
        if alt_m is not None:
            home = self._state.home
            alt = home.alt_m + alt_m if home is not None else float(alt_m)  # AMSL, as PX4; else height
        await self.command(mav.MAV_CMD_NAV_TAKEOFF, math.nan, math.nan, math.nan, math.nan, math.nan,
                           math.nan, alt)

    async def land(self) -> None:
        """NAV_LAND here."""
        await self.command(mav.MAV_CMD_NAV_LAND, math.nan, math.nan, math.nan, math.nan, math.nan, math.nan,
                           math.nan)

    async def rtl(self) -> None:
        """NAV_RETURN_TO_LAUNCH."""
        await self.command(mav.MAV_CMD_NAV_RETURN_TO_LAUNCH)

    async def hold(self) -> None:
        """DO_SET_MODE to AUTO.LOITER (1, 4, 3)."""
        await self.set_mode(MAIN_AUTO, SUB_LOITER)

    async def set_mode(self, main_mode: int, sub_mode: int = 0) -> None:
        """DO_SET_MODE with PX4 main/sub mode (custom mode flag set)."""
        await self.command(mav.MAV_CMD_DO_SET_MODE, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, main_mode,
                           sub_mode)

    async def goto(self, e_m: float, n_m: float, u_m: float, *, yaw_deg: float | None = None) -> None:
        """DO_REPOSITION to the local ENU point (m from home) as COMMAND_INT, GLOBAL_RELATIVE_ALT_INT.

        Raises:
            CommandFailed: no HOME_POSITION received yet (the ENU origin is unknown).
        """
        home = self._state.home
        if home is None:
            raise CommandFailed("goto needs the vehicle's HOME_POSITION, none received yet",
                                command=mav.MAV_CMD_DO_REPOSITION)
        lat, lon, _ = frames.enu_to_geodetic([e_m, n_m, 0.0], (home.lat_deg, home.lon_deg, home.alt_m))
        yaw = math.nan if yaw_deg is None else float(yaw_deg)
        await self.command(mav.MAV_CMD_DO_REPOSITION, -1.0, mav.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE, 0.0, yaw,
                           round(lat * 1e7), round(lon * 1e7), float(u_m), use_int=True,
                           frame=mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT)

    async def start_mission(self) -> None:
        """MISSION_START 0, 0: fly the whole mission from its first item."""
        await self.command(mav.MAV_CMD_MISSION_START, 0, 0)

    async def set_message_rate(self, msg_id: int, hz: float) -> None:
        """SET_MESSAGE_INTERVAL: ``hz`` > 0 a rate, 0 the default, < 0 off."""
        interval = -1.0 if hz < 0 else 0.0 if hz == 0 else 1e6 / hz
        await self.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, interval)

    async def gust(self, min_m_s: float, max_m_s: float, from_deg: float, duration_s: float = 0.0,
                   vertical_m_s: float = 0.0) -> None:
        """The vehicle's wind gust (MAV_CMD_USER_1 31010), sent to the component that streams WIND_COV.

        Args:
            min_m_s, max_m_s: horizontal speed range, m/s (redrawn every 0.1 s of vehicle time).
            from_deg: where the wind comes from, deg clockwise from north (225: blows toward NE).
            duration_s: s of vehicle time, 0 until cleared.
            vertical_m_s: vertical wind, m/s, up +.

        Raises:
            CommandUnsupported: no component streams WIND_COV (nothing is sent), or the vehicle says so.
        """
        if self._wind_compid is None:
            raise CommandUnsupported("no component streams WIND_COV: the vehicle has no gust command",
                                     command=MAV_CMD_GUST)
        await self.command(MAV_CMD_GUST, min_m_s, max_m_s, from_deg, duration_s, vertical_m_s, math.nan,
                           math.nan, component=self._wind_compid)
        self.record_event("gust", {"min_m_s": min_m_s, "max_m_s": max_m_s, "from_deg": from_deg,
                                   "duration_s": duration_s, "vertical_m_s": vertical_m_s})

    async def clear_gust(self) -> None:
        """End the gust (p1 = p2 = 0)."""
        await self.gust(0.0, 0.0, 0.0)

    async def set_law(self, name: str) -> None:
        """Set CTL_LAW: ``"csmc"``, ``"tsta"``, ``"astrl"`` or ``"pid"``. Raises ValueError otherwise."""
        key = name.lower()
        if key not in LAWS:
            raise ValueError(f"unknown control law {name!r} (expected one of {', '.join(LAWS)})")
        await self.set_param("CTL_LAW", LAWS[key])
        self._state.law = LAWS[key]
        self.record_event("law", {"law": key, "ctl_law": LAWS[key]})

    def set_objective(self, e_m: float, n_m: float, u_m: float) -> None:
        """Record the objective point (ENU m) that the hover score measures against (``/gcs/events``)."""
        self.record_event("objective", {"enu_m": [float(e_m), float(n_m), float(u_m)]})
