"""The modes this autopilot flies, on PX4's layout (``link.profile``: custom_mode = main << 16 | sub << 24), and
the landed states, as MAVSDK and QGC expect them."""

from __future__ import annotations

from enum import Enum

from link.dialect import mav
from link.profile import (
    MAIN_AUTO,
    MAIN_OFFBOARD,
    MAIN_POSCTL,
    SUB_LAND,
    SUB_LOITER,
    SUB_MISSION,
    SUB_READY,
    SUB_RTL,
    SUB_TAKEOFF,
    px4_mode_name,
)


class Mode(Enum):
    """The modes this autopilot flies, as (main, sub) PX4 pairs."""

    READY = (MAIN_AUTO, SUB_READY)
    TAKEOFF = (MAIN_AUTO, SUB_TAKEOFF)
    LOITER = (MAIN_AUTO, SUB_LOITER)
    MISSION = (MAIN_AUTO, SUB_MISSION)
    RTL = (MAIN_AUTO, SUB_RTL)
    LAND = (MAIN_AUTO, SUB_LAND)
    OFFBOARD = (MAIN_OFFBOARD, 0)
    POSCTL = (MAIN_POSCTL, 0)

    @property
    def custom_mode(self) -> int:
        main, sub = self.value
        return (main << 16) | (sub << 24)

    @property
    def label(self) -> str:
        """PX4's name of the mode: ``AUTO.LOITER``, ``OFFBOARD``, ... (``link.profile.px4_mode_name``)."""
        return px4_mode_name(self.custom_mode)


def mode_from_px4(main: int, sub: int) -> Mode | None:
    """The mode for a DO_SET_MODE (main, sub) pair; POSCTL and OFFBOARD ignore the sub mode."""
    if main == MAIN_POSCTL:
        return Mode.POSCTL
    if main == MAIN_OFFBOARD:
        return Mode.OFFBOARD
    for m in Mode:
        if m.value == (main, sub):
            return m
    return None


LANDED_ON_GROUND = mav.MAV_LANDED_STATE_ON_GROUND
LANDED_IN_AIR = mav.MAV_LANDED_STATE_IN_AIR
LANDED_TAKEOFF = mav.MAV_LANDED_STATE_TAKEOFF
LANDED_LANDING = mav.MAV_LANDED_STATE_LANDING
