"""Our MAVLink profile, in one place: what our vehicle, bridge, ground station and analysis agree on beyond
the common dialect (docs/mavlink-profile.md).

* the control laws: ``CTL_LAW`` codes and names;
* the ``CTL`` DEBUG_FLOAT_ARRAY (array_id 1): its layout as named indices;
* the wind-gust command (MAV_CMD_USER_1 = 31010) as a value with its one validation;
* PX4's flight-mode tables (``custom_mode = main << 16 | sub << 24``);
* the identities: the vehicle is system 1, component 1; the HIL bridge speaks as component 25.

Pure data and functions: no I/O. ``controllers`` keeps its own kernel law index (``controllers.params``);
``sim_vehicle`` maps between the two and a test asserts they agree.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from link.dialect import mav
from link.errors import LinkError
from link.heartbeat import px4_mode_from_custom

# -- identity ----

#: The vehicle's system and component id (PX4's defaults, what MAVSDK and QGC look for first).
VEHICLE_SYSID, VEHICLE_COMPID = 1, mav.MAV_COMP_ID_AUTOPILOT1
#: The HIL bridge's own component toward ground stations (MAV_COMP_ID_USER1): it owns the wind.
BRIDGE_COMPID = mav.MAV_COMP_ID_USER1

# -- control laws ----

#: The parameter that selects the law (only our vehicle has it; PX4 and ArduPilot do not).
LAW_PARAM = "CTL_LAW"

#: CTL_LAW value -> name (the index is the code).
LAW_NAMES: tuple[str, ...] = ("csmc", "tsta", "astrl", "pid")
#: name -> CTL_LAW value.
LAW_CODES: dict[str, int] = {name: code for code, name in enumerate(LAW_NAMES)}


def law_code(name: str) -> int:
    """CTL_LAW value of a law name (any case). Raises ValueError for an unknown name."""
    code = LAW_CODES.get(name.lower())
    if code is None:
        raise ValueError(f"unknown control law {name!r} (expected one of {', '.join(LAW_NAMES)})")
    return code


def law_name(code: float | None) -> str | None:
    """Name of a CTL_LAW value as it arrives (a float on the wire); None when it is not a law code."""
    if code is None or not math.isfinite(code) or abs(code) >= 2**31:
        return None
    k = int(round(code))
    return LAW_NAMES[k] if 0 <= k < len(LAW_NAMES) else None


# -- the CTL array ----

#: DEBUG_FLOAT_ARRAY name and array_id of the controller's internals.
CTL_ARRAY_NAME, CTL_ARRAY_ID = "CTL", 1
_CH = "xyzrpY"  # channels x, y, z, roll, pitch, yaw (ENU/FLU, SI, rad)


class Ctl:
    """Indices into the CTL array (slices for the per-channel blocks)."""

    U = slice(0, 4)  # U1..U4: thrust N, torques N·m
    SIGMA = slice(4, 10)  # sliding variables per channel
    E = slice(10, 16)  # tracking errors
    EDOT = slice(16, 22)  # their rates
    L = slice(22, 28)  # ASTRL's adaptive gains (1.0 for the other laws)
    W = slice(28, 34)  # super-twisting integral states
    ATT_D = slice(34, 37)  # desired roll, pitch, yaw, rad
    LAW = 37  # CTL_LAW code of the law that produced this sample
    SIZE = 38


#: index -> name of every CTL value (the README's and the MCAP reader's column names).
CTL_LAYOUT: tuple[str, ...] = tuple(
    ["U1", "U2", "U3", "U4"] + [f"{block}_{c}" for block in ("sigma", "e", "edot", "L", "w") for c in _CH]
    + ["phi_d", "theta_d", "psi_d", "law"])
assert len(CTL_LAYOUT) == Ctl.SIZE and CTL_LAYOUT[Ctl.LAW] == "law"


def ctl_law(data: Sequence[float] | None) -> str | None:
    """The law named by a CTL sample, or None (short array, not a code)."""
    if data is None or len(data) <= Ctl.LAW:
        return None
    return law_name(float(data[Ctl.LAW]))


# -- the wind gust ----

#: The gust command: MAV_CMD_USER_1, sent to the component that streams WIND_COV.
MAV_CMD_GUST = mav.MAV_CMD_USER_1
#: Limits of a gust: horizontal speed, m/s; vertical speed, m/s (either sign).
GUST_MAX_M_S = 30.0
GUST_MAX_VERTICAL_M_S = 10.0


class GustError(LinkError, ValueError):
    """A gust outside the profile's limits; the message is one line a person can act on."""


@dataclass(frozen=True)
class GustCommand:
    """A gust: speed uniform in [``min_m_s``, ``max_m_s``] (redrawn every 0.1 s of vehicle time), from
    ``from_deg`` (clockwise from north, the wind's origin; normalised to [0, 360)), for ``duration_s`` of
    vehicle time (0: until cleared), ``vertical_m_s`` up +. ``min_m_s == max_m_s == 0`` clears the gust.

    Raises ``GustError`` on construction when a value is not finite or out of range.
    """

    min_m_s: float
    max_m_s: float
    from_deg: float
    duration_s: float = 0.0
    vertical_m_s: float = 0.0

    def __post_init__(self) -> None:
        values = (("min speed", self.min_m_s), ("max speed", self.max_m_s), ("direction", self.from_deg),
                  ("duration", self.duration_s), ("vertical speed", self.vertical_m_s))
        for what, v in values:
            if not math.isfinite(v):
                raise GustError(f"gust {what} must be finite, got {v}")
        if not 0.0 <= self.min_m_s <= self.max_m_s <= GUST_MAX_M_S:
            raise GustError(f"gust speeds need 0 <= min <= max <= {GUST_MAX_M_S:g} m/s, "
                            f"got {self.min_m_s:g}..{self.max_m_s:g}")
        if self.duration_s < 0.0:
            raise GustError(f"gust duration must be >= 0 s (0: until cleared), got {self.duration_s:g}")
        if abs(self.vertical_m_s) > GUST_MAX_VERTICAL_M_S:
            raise GustError(f"gust vertical speed must be within +/-{GUST_MAX_VERTICAL_M_S:g} m/s, "
                            f"got {self.vertical_m_s:g}")
        object.__setattr__(self, "from_deg", self.from_deg % 360.0)

    @property
    def clears(self) -> bool:
        """True for the clearing command (both speeds 0)."""
        return self.min_m_s == 0.0 and self.max_m_s == 0.0

    def to_params(self) -> tuple[float, float, float, float, float, float, float]:
        """COMMAND_LONG param1..7: min, max, from, duration, vertical, NaN, NaN."""
        return (self.min_m_s, self.max_m_s, self.from_deg, self.duration_s, self.vertical_m_s,
                math.nan, math.nan)

    @classmethod
    def from_params(cls, p: Sequence[float]) -> GustCommand:
        """From COMMAND_LONG/INT params (at least 5): NaN duration or vertical speed means 0; p1 = p2 = 0
        clears (the other params then do not matter). Raises GustError."""
        if len(p) < 5:
            raise GustError(f"a gust needs 5 params, got {len(p)}")
        lo, hi = float(p[0]), float(p[1])
        if lo == 0.0 and hi == 0.0:
            return cls(0.0, 0.0, 0.0)
        dur = 0.0 if math.isnan(p[3]) else float(p[3])
        vert = 0.0 if math.isnan(p[4]) else float(p[4])
        return cls(lo, hi, float(p[2]), dur, vert)


# -- PX4 flight modes (px4_custom_mode, px4_mode_from_custom: link.heartbeat) ----

#: PX4 main modes (px4_custom_mode.h).
MAIN_MANUAL, MAIN_ALTCTL, MAIN_POSCTL, MAIN_AUTO, MAIN_ACRO, MAIN_OFFBOARD = 1, 2, 3, 4, 5, 6
MAIN_STABILIZED, MAIN_RATTITUDE, MAIN_TERMINATION, MAIN_ALTITUDE_CRUISE = 7, 8, 10, 11
#: PX4 AUTO sub modes.
SUB_READY, SUB_TAKEOFF, SUB_LOITER, SUB_MISSION, SUB_RTL, SUB_LAND = 1, 2, 3, 4, 5, 6
SUB_FOLLOW_TARGET, SUB_PRECLAND, SUB_VTOL_TAKEOFF = 8, 9, 10
#: PX4 POSCTL sub modes (0 is plain POSCTL).
SUB_POSCTL_ORBIT, SUB_POSCTL_SLOW = 1, 2

MAIN_MODES: dict[int, str] = {MAIN_MANUAL: "MANUAL", MAIN_ALTCTL: "ALTCTL", MAIN_POSCTL: "POSCTL",
                              MAIN_AUTO: "AUTO", MAIN_ACRO: "ACRO", MAIN_OFFBOARD: "OFFBOARD",
                              MAIN_STABILIZED: "STABILIZED", MAIN_RATTITUDE: "RATTITUDE",
                              MAIN_TERMINATION: "TERMINATION", MAIN_ALTITUDE_CRUISE: "ALTITUDE_CRUISE"}
AUTO_SUB_MODES: dict[int, str] = {SUB_READY: "READY", SUB_TAKEOFF: "TAKEOFF", SUB_LOITER: "LOITER",
                                  SUB_MISSION: "MISSION", SUB_RTL: "RTL", SUB_LAND: "LAND",
                                  SUB_FOLLOW_TARGET: "FOLLOW_TARGET", SUB_PRECLAND: "PRECLAND",
                                  SUB_VTOL_TAKEOFF: "VTOL_TAKEOFF",
                                  **{10 + k: f"EXTERNAL{k}" for k in range(1, 9)}}  # PX4's external modes
POSCTL_SUB_MODES: dict[int, str] = {SUB_POSCTL_ORBIT: "ORBIT", SUB_POSCTL_SLOW: "SLOW"}
#: main mode -> its named sub modes (the others have none).
_SUB_MODES: dict[int, dict[int, str]] = {MAIN_AUTO: AUTO_SUB_MODES, MAIN_POSCTL: POSCTL_SUB_MODES}


def px4_mode_name(custom_mode: int) -> str:
    """``"AUTO.LOITER"``, ``"OFFBOARD"``, ``"POSCTL.ORBIT"``...; unknown modes as ``"MODE(main,sub)"``."""
    main, sub = px4_mode_from_custom(custom_mode)
    name = MAIN_MODES.get(main)
    if name is None:
        return f"MODE({main},{sub})"
    if main == MAIN_AUTO:
        return f"AUTO.{AUTO_SUB_MODES.get(sub, str(sub))}"
    if main == MAIN_POSCTL and sub in POSCTL_SUB_MODES:
        return f"POSCTL.{POSCTL_SUB_MODES[sub]}"
    return name


def px4_mode_from_name(name: str) -> tuple[int, int]:
    """Inverse of :func:`px4_mode_name` for the named modes: ``(main, sub)``. Raises ValueError."""
    main_name, _, sub_name = name.upper().partition(".")
    mains = {v: k for k, v in MAIN_MODES.items()}
    if main_name not in mains:
        raise ValueError(f"unknown PX4 mode {name!r}")
    main = mains[main_name]
    if main == MAIN_AUTO or (main in _SUB_MODES and sub_name):
        subs = {v: k for k, v in _SUB_MODES[main].items()}
        if sub_name not in subs:
            raise ValueError(f"unknown PX4 {main_name} sub mode {name!r}")
        return main, subs[sub_name]
    return main, 0
