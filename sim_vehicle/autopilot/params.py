"""The vehicle's parameters: PX4 names where PX4 has one, ArduPilot's SIM_WIND_*, and the gains.

Gain names (≤ 16 chars): ``CSMC_C_<ch>``, ``CSMC_K_<ch>``, ``STA_C_<ch>``, ``STA_K1_<ch>``, ``STA_K2_<ch>``
(TSTA and ASTRL share them, as in the paper), ``ASTRL_ALPHA``, ``ASTRL_BETA``, ``PID_KP_<ch>``,
``PID_KI_<ch>``, ``PID_KD_<ch>`` with <ch> one of X, Y, Z, ROLL, PTCH, YAW. Their defaults are the
``default`` preset (or the preset given on the command line: a name or a preset file, ``sim_vehicle.presets``).
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

from controllers.params import ControlParams, PlantModel
from link.params import INT32, REAL32, ParamSpec
from link.profile import LAW_CODES, LAW_NAMES
from sim_vehicle.physics.airframes import MAMBO
from sim_vehicle.physics.params import Airframe
from sim_vehicle.presets import load_tunings

CHANNELS = ("X", "Y", "Z", "ROLL", "PTCH", "YAW")
_GAIN_FIELDS = {  # param prefix -> (law-set, ControlParams field)
    "CSMC_C": ("csmc", "c"),
    "CSMC_K": ("csmc", "k"),
    "STA_C": ("sta", "c"),
    "STA_K1": ("sta", "k1"),
    "STA_K2": ("sta", "k2"),
    "PID_KP": ("pid", "pid_kp"),
    "PID_KI": ("pid", "pid_ki"),
    "PID_KD": ("pid", "pid_kd"),
}
_GAIN_TEXT = {"CSMC_C": "CSMC sliding-surface slope c", "CSMC_K": "CSMC switching gain K",
              "STA_C": "TSTA/ASTRL sliding-surface slope c", "STA_K1": "TSTA/ASTRL super-twisting gain k1",
              "STA_K2": "TSTA/ASTRL super-twisting gain k2", "PID_KP": "PID proportional gain",
              "PID_KI": "PID integral gain", "PID_KD": "PID derivative gain"}
_GAIN_GROUP = {"csmc": "CSMC", "sta": "TSTA and ASTRL", "pid": "PID"}
_CHANNEL_TEXT = {"X": "x (east)", "Y": "y (north)", "Z": "z (up)", "ROLL": "roll", "PTCH": "pitch", "YAW": "yaw"}
_POSITIVE = 1e-9  # gains and slopes must be > 0; PID gains may be 0
#: CTL_LAW's codes are our MAVLink profile's (``link.profile.LAW_CODES``), not the kernel's index
_CTL_LAW_DOC = "control law: " + ", ".join(f"{code} {name.upper()}" for code, name in enumerate(LAW_NAMES))


def base_specs() -> list[ParamSpec]:
    """Everything but the gains, with the description, unit and group a ground station shows
    (``link.component_metadata``; PX4's wording where the name is PX4's)."""
    law_values = tuple((code, name.upper()) for code, name in enumerate(LAW_NAMES))
    return [
        ParamSpec("MIS_TAKEOFF_ALT", 2.5, REAL32, 0.3, 100.0, "Takeoff height above home", "m", group="Mission"),
        ParamSpec("RTL_RETURN_ALT", 10.0, REAL32, 0.5, 150.0, "Return altitude above home", "m",
                  group="Return Mode"),
        ParamSpec("CTL_LAW", LAW_CODES["astrl"], INT32, 0, len(LAW_NAMES) - 1, "Control law", values=law_values,
                  group="Control Law", long_desc=_CTL_LAW_DOC + "; switchable in flight (bumpless hand-over)"),
        ParamSpec("SIM_WIND_SPD", 0.0, REAL32, 0.0, 30.0, "Steady wind speed", "m/s", group="Simulator"),
        ParamSpec("SIM_WIND_DIR", 0.0, REAL32, 0.0, 360.0, "Steady wind direction (from)", "deg",
                  group="Simulator", long_desc="Where the wind blows from, clockwise from north"),
        ParamSpec("SIM_WIND_TURB", 0.0, REAL32, 0.0, 10.0, "Turbulence standard deviation per axis", "m/s",
                  group="Simulator"),
        ParamSpec("COM_DL_LOSS_T", 10.0, REAL32, 1.0, 300.0, "GCS heartbeat loss time before hold", "s",
                  group="Commander", long_desc="Wall-clock time without the controlling ground station's "
                  "HEARTBEAT before the vehicle holds"),
        ParamSpec("COM_DLL_LAND_T", 10.0, REAL32, 0.0, 300.0, "Time in hold after GCS loss before landing", "s",
                  group="Commander"),
        ParamSpec("COM_OF_LOSS_T", 1.0, REAL32, 0.1, 60.0, "Offboard set-point loss time before hold", "s",
                  group="Commander", long_desc="Wall-clock time without SET_POSITION_TARGET_LOCAL_NED in offboard"),
        ParamSpec("COM_DISARM_LAND", 2.0, REAL32, -1.0, 20.0, "Auto-disarm time after landing", "s",
                  group="Commander", long_desc="A negative value disables auto-disarm"),
        ParamSpec("MPC_XY_CRUISE", 2.0, REAL32, 0.1, 10.0, "Horizontal cruise speed", "m/s",
                  group="Multicopter Position Control"),
        ParamSpec("MPC_Z_VEL_MAX_UP", 1.0, REAL32, 0.1, 5.0, "Climb speed", "m/s",
                  group="Multicopter Position Control"),
        ParamSpec("MPC_Z_VEL_MAX_DN", 0.7, REAL32, 0.1, 5.0, "Descent speed", "m/s",
                  group="Multicopter Position Control"),
        ParamSpec("MPC_LAND_SPEED", 0.5, REAL32, 0.1, 3.0, "Landing speed", "m/s",
                  group="Multicopter Position Control"),
        ParamSpec("NAV_ACC_RAD", 0.3, REAL32, 0.05, 10.0, "Default waypoint acceptance radius", "m",
                  group="Mission"),
        ParamSpec("SIM_BAT_DRAIN", 600.0, REAL32, 1.0, 86400.0, "Simulated battery drain time, full to empty armed",
                  "s", group="Simulator"),
        ParamSpec("SIM_BAT_MIN_PCT", 50.0, REAL32, 0.0, 100.0, "Simulated battery minimum charge", "%",
                  group="Simulator", long_desc="The simulated battery never drains below this"),
        ParamSpec("BAT_LOW_THR", 0.15, REAL32, 0.0, 0.5, "Battery low threshold", "norm", group="Battery",
                  long_desc="Fraction of full charge; arming is refused below it"),
        ParamSpec("SYS_AUTOSTART", 4001, INT32, 0, 9_999_999, "Airframe id", group="System",
                  long_desc="PX4's generic quadrotor (4001); informative only"),
        ParamSpec("GF_ACTION", 2, INT32, 0, 5, "Geofence violation action", group="Geofence",
                  values=((0, "None"), (1, "Warning"), (2, "Hold mode"), (3, "Return mode"), (4, "Terminate"),
                          (5, "Land mode")),
                  long_desc="What the vehicle does when it leaves the fence (PX4's values); announced by STATUSTEXT"),
        ParamSpec("GF_MAX_HOR_DIST", 0.0, REAL32, 0.0, 10000.0, "Max horizontal distance from home", "m",
                  group="Geofence", long_desc="0 disables the check"),
        ParamSpec("GF_MAX_VER_DIST", 0.0, REAL32, 0.0, 10000.0, "Max height above home", "m",
                  group="Geofence", long_desc="0 disables the check"),
    ]


def gain_specs(tunings: dict[str, ControlParams]) -> list[ParamSpec]:
    """Gain parameters with defaults from the per-law tunings ("csmc", "tsta"/"astrl", "pid")."""
    specs: list[ParamSpec] = []
    for prefix, (which, fld) in _GAIN_FIELDS.items():
        src = tunings["astrl" if which == "sta" else which]
        lo = 0.0 if which == "pid" else _POSITIVE
        for ch, value in zip(CHANNELS, getattr(src, fld), strict=True):
            specs.append(ParamSpec(f"{prefix}_{ch}", float(value), REAL32, lo, 1e4,
                                   f"{_GAIN_TEXT[prefix]}, {_CHANNEL_TEXT[ch]}", _gain_unit(prefix, src, ch),
                                   group=_GAIN_GROUP[which], long_desc=_gain_long(prefix, which, src, ch)))
    specs.append(ParamSpec("ASTRL_ALPHA", tunings["astrl"].alpha, REAL32, 1e-6, 1.0 - 1e-6,
                           "ASTRL adaptive-gain exponent alpha", group="ASTRL",
                           long_desc="alpha in (0, 1) of the adaptive gain L(sigma) (docs/paper.md)"))
    specs.append(ParamSpec("ASTRL_BETA", tunings["astrl"].beta, REAL32, 1e-6, 100.0,
                           "ASTRL adaptive-gain rate beta", group="ASTRL",
                           long_desc="beta > 0 of the adaptive gain L(sigma) (docs/paper.md)"))
    return specs


def _gain_unit(prefix: str, p: ControlParams, ch: str) -> str:
    """The slope c of s = de/dt + c e is 1/s; the other gains' units depend on the channel's frame and the
    preset's degree setting (docs/paper.md §2.4), so they are said in words (``_gain_long``), not as a unit."""
    return "1/s" if prefix.endswith("_C") else ""


def _gain_long(prefix: str, which: str, p: ControlParams, ch: str) -> str:
    i = CHANNELS.index(ch)
    if which == "pid":
        return f"Default from the preset; the {ch} channel's PID, in the preset's units"
    frame = p.frame[i]
    where = ("accelerations (added before the inverse input matrix)" if frame == "accel"
             else "input units, N or N m (added after the inverse input matrix)")
    deg = ", errors in degrees" if p.degrees and i >= 3 else ""
    return f"Default from the preset; channel {ch} works in the {frame!r} frame: {where}{deg} (docs/paper.md 2.4)"


def apply_gain(tunings: dict[str, ControlParams], name: str, value: float) -> dict[str, ControlParams] | None:
    """New tunings with one gain parameter changed, or None if ``name`` is not a gain.

    Raises ``controllers.ControllerParamError`` when the result is not a valid gain set.
    """
    if name in ("ASTRL_ALPHA", "ASTRL_BETA"):
        change: dict[str, Any] = {"alpha" if name == "ASTRL_ALPHA" else "beta": value}
        return tunings | {law: replace(tunings[law], **change) for law in ("tsta", "astrl")}
    for prefix, (which, fld) in _GAIN_FIELDS.items():
        if name.startswith(prefix + "_") and name[len(prefix) + 1:] in CHANNELS:
            i = CHANNELS.index(name[len(prefix) + 1:])
            laws = ("tsta", "astrl") if which == "sta" else (which,)
            out = dict(tunings)
            for law in laws:
                vals = list(getattr(out[law], fld))
                vals[i] = value
                change = {fld: tuple(vals)}
                out[law] = replace(out[law], **change)
            return out
    return None


def law_name(ctl_law: float) -> str:
    """CTL_LAW value -> law name (``link.profile.LAW_NAMES``). Raises ValueError for a value that is no code."""
    if not math.isfinite(ctl_law) or not 0 <= int(ctl_law) < len(LAW_NAMES):
        raise ValueError(f"CTL_LAW must be 0..{len(LAW_NAMES) - 1}, got {ctl_law}")
    return LAW_NAMES[int(ctl_law)]


def tunings_for(name_or_file: str, airframe: Airframe = MAMBO) -> dict[str, ControlParams]:
    """The preset's gains per law (a preset name or a preset file, ``sim_vehicle.presets.load_tunings``), for
    ``airframe``: the Mambo gets the presets unchanged; another airframe gets its own nominal model (m, g, l, I,
    r) and the presets rescaled to it (``scale_to_airframe``). Raises ``sim_vehicle.presets.PresetError``."""
    tunings = load_tunings(name_or_file)
    if airframe is MAMBO:
        return tunings
    return {law: scale_to_airframe(p, airframe) for law, p in tunings.items()}


def scale_to_airframe(p: ControlParams, af: Airframe) -> ControlParams:
    """A Mambo tuning moved to another airframe: the controller's model becomes ``af``'s; gains in the
    acceleration frame (position) are kept (they act on accelerations); gains in the actuator frame
    (attitude: input units) and the input limits are scaled by G⁻¹ of the new model over the Mambo's
    (roll/pitch: I/l, yaw: Iz; U1..U3 limits: weight; U4: Iz). [assumption: not tuned on the Iris.]"""
    m0 = p.model
    model = PlantModel(m=af.m, g=af.g, l=af.l, Ix=af.Ix, Iy=af.Iy, Iz=af.Iz, r=af.r, drag=m0.drag)
    att = (af.Ix / af.l / (m0.Ix / m0.l), af.Iy / af.l / (m0.Iy / m0.l), af.Iz / m0.Iz)
    scale = (1.0, 1.0, 1.0) + att
    def sc(v: tuple[float, ...]) -> tuple[float, ...]:
        return tuple(x * (s if f == "actuator" else 1.0) for x, s, f in zip(v, scale, p.frame, strict=True))
    w = af.m / m0.m
    u_scale = (w, w, w, af.Iz / m0.Iz)
    return replace(p, model=model, k=sc(p.k), k1=sc(p.k1), k2=sc(p.k2),
                   u_min=tuple(u * s for u, s in zip(p.u_min, u_scale, strict=True)),
                   u_max=tuple(u * s for u, s in zip(p.u_max, u_scale, strict=True)))
