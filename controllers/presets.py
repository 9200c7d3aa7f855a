"""Named gain sets: the paper's Tables 2, 4 and 5, and the project's ``default`` tuning.

``default`` is the one tuning per law that the vehicle and every Experiment I run use, for the full
plant (rotational drag on, rotor limits, control sampled at 100 Hz). How it was derived from the
paper's gains is written in the README ("Default tuning").
"""

from __future__ import annotations

import math
from dataclasses import replace

from controllers.errors import ControllerParamError
from controllers.params import LAW_NAMES, ControlParams, PlantModel

_NO_LIMIT = 1.0e6
_PAPER_ATT_FRAMES = ("accel", "accel", "accel", "actuator", "actuator", "actuator")

PAPER_SIM1 = ControlParams(  # Table 2: roll step, degrees, no saturation
    c=(5.0,) * 6,
    k=(60.0,) * 6,
    k1=(30.0,) * 6,
    k2=(30.0,) * 6,
    alpha=0.5,
    beta=0.9,
    frame=("accel",) * 6,
    u_min=(-_NO_LIMIT,) * 4,
    u_max=(_NO_LIMIT,) * 4,
    degrees=True,
)

PAPER_SIM2 = ControlParams(  # Table 4: circle tracking
    c=(2.5,) * 6,
    k=(0.5, 0.5, 0.5, 0.01, 0.01, 0.01),
    k1=(1.0, 1.0, 1.0, 0.02, 0.02, 0.02),
    k2=(0.01, 0.01, 0.01, 0.03, 0.03, 0.03),
    alpha=0.9,
    beta=0.4,
    frame=_PAPER_ATT_FRAMES,
    u_min=(0.0, -0.2, -0.2, -0.05),
    u_max=(2.0, 0.2, 0.2, 0.05),
)

PAPER_EXP1 = ControlParams(  # Table 5: hardware-tuned hover gains (for a plant without rotational drag)
    c=(1.0,) * 6,
    k=(10.0, 10.0, 10.0, 0.3, 0.3, 0.001),
    k1=(15.0, 15.0, 15.0, 0.4, 0.4, 0.01),
    k2=(0.5, 0.5, 0.5, 1e-4, 1e-4, 1e-4),
    alpha=0.5,
    beta=0.3,
    frame=_PAPER_ATT_FRAMES,
    u_min=(0.0, -0.2, -0.2, -0.05),
    u_max=(2.0, 0.2, 0.2, 0.05),
    model=PlantModel(drag="none"),
)

# ---- default: the full plant (rotational drag, rotor limits, 100 Hz sampled control) ----
# Same gain frames as Tables 4-5 (position "accel", attitude "actuator"), tilt limited to 35°.
_DEFAULT_COMMON = ControlParams(  # what the three default tunings share; each replaces its law and gains
    frame=_PAPER_ATT_FRAMES,
    u_min=(0.0, -0.2, -0.2, -0.05),
    u_max=(2.0, 0.2, 0.2, 0.05),
    tilt_max_rad=math.radians(35.0),
    alpha=0.5,  # Table 5
    beta=0.3,  # Table 5
)
DEFAULT_CSMC = replace(
    _DEFAULT_COMMON,
    law="csmc",
    c=(0.8, 0.8, 1.5, 1.5, 1.5, 4.0),
    k=(3.2, 3.2, 1.5, 0.06, 0.06, 0.001),
)
DEFAULT_STA = replace(  # TSTA and ASTRL share their gains, as in the paper
    _DEFAULT_COMMON,
    law="astrl",
    c=(0.8, 0.8, 1.5, 4.0, 4.0, 4.0),
    k1=(2.0, 2.0, 3.0, 0.03, 0.03, 0.002),
    k2=(1.0, 1.0, 1.0, 0.05, 0.05, 0.001),
)
DEFAULT_PID = replace(
    _DEFAULT_COMMON,
    law="pid",
    pid_kp=(4.0, 4.0, 6.0, 250.0, 250.0, 40.0),
    pid_ki=(3.0, 3.0, 2.0, 0.0, 0.0, 0.0),
    pid_kd=(5.0, 5.0, 4.0, 20.0, 20.0, 10.0),
    pid_ilim=(0.5, 0.5, 2.0, 0.5, 0.5, 0.5),
)
DEFAULT_BY_LAW: dict[str, ControlParams] = {
    "csmc": DEFAULT_CSMC,
    "tsta": replace(DEFAULT_STA, law="tsta"),
    "astrl": DEFAULT_STA,
    "pid": DEFAULT_PID,
}

PRESETS: dict[str, ControlParams] = {
    "paper-sim1": PAPER_SIM1,
    "paper-sim2": PAPER_SIM2,
    "paper-exp1": PAPER_EXP1,
}


PRESET_NAMES: tuple[str, ...] = ("paper-sim1", "paper-sim2", "paper-exp1", "default")


def preset(name: str, law: str = "astrl") -> ControlParams:
    """The named gain set driven by ``law``; unknown names raise ``ControllerParamError``.

    ``default`` holds one tuning per law; the paper's presets share one gain set among the laws (their
    PID baseline gains are the ControlParams defaults).
    """
    if law not in LAW_NAMES:
        raise ControllerParamError(f"unknown law {law!r}; choose one of {list(LAW_NAMES)}")
    if name == "default":
        return DEFAULT_BY_LAW[law]
    try:
        base = PRESETS[name]
    except KeyError:
        raise ControllerParamError(f"unknown preset {name!r}; choose one of {PRESET_NAMES}") from None
    return replace(base, law=law)
