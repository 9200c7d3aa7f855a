"""Named gain sets: the paper's Tables 2, 4 and 5, and the project's ``default`` tuning; and the pure half of
preset files (a parsed JSON document -> gains per law; reading and writing files is ``sim_vehicle.presets``).

``default`` is the one tuning per law that the vehicle and every Experiment I run use, for the full
plant (rotational drag on, rotor limits, control sampled at 100 Hz). How it was derived from the
paper's gains is written in the README ("Default tuning"). The file format is in the README ("Preset files").
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import MISSING, fields, replace
from typing import Any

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


# ---- preset documents (the parsed JSON of a preset file; README "Preset files") ----
#: The ``"format"`` of the preset files this version writes and reads.
PRESET_FORMAT = "astrl-preset/1"
#: The airframe whose frame a preset file's gains are in (as the named presets: the Mambo's).
PRESET_AIRFRAME = "mambo"


def _is_number(v: object) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _field_value(owner: str, name: str, value: object, default: object) -> object:
    """One JSON value checked against the type of the field's default; lists become tuples, ints floats."""
    where = f"{owner}{name}"
    if isinstance(default, tuple):
        names = isinstance(default[0], str)
        items: list[Any] = list(value) if isinstance(value, list | tuple) else []
        ok = isinstance(value, list | tuple) and len(items) == len(default) and all(
            isinstance(x, str) if names else _is_number(x) for x in items)
        if not ok:
            what = "names" if names else "numbers"
            raise ControllerParamError(f"{where} must be a list of {len(default)} {what}, got {value!r}")
        return tuple(items) if names else tuple(float(x) for x in items)
    if isinstance(default, bool) or isinstance(default, str):
        if not isinstance(value, type(default)):
            raise ControllerParamError(f"{where} must be a {'true/false' if isinstance(default, bool) else 'name'}, "
                                       f"got {value!r}")
        return value
    if value is None and default is None:  # optional numbers (l_min, u1_floor): null = the derived value
        return None
    if not _is_number(value):
        raise ControllerParamError(f"{where} must be a number{' or null' if default is None else ''}, got {value!r}")
    return float(value)  # type: ignore[arg-type]


def _fields_from(cls: type, d: Mapping[str, Any], owner: str, base: Any) -> dict[str, Any]:
    """Every field of ``cls``: ``base``'s, with those ``d`` gives checked and set."""
    known = {f.name: f for f in fields(cls)}
    extra = sorted(set(d) - set(known))
    if extra:
        raise ControllerParamError(f"unknown {'model ' if owner else 'gain '}field(s) {', '.join(map(str, extra))}")
    kw: dict[str, Any] = {name: getattr(base, name) for name in known}
    for key, value in d.items():
        f = known[key]
        if f.default is MISSING:  # the nested model
            if not isinstance(value, Mapping):
                raise ControllerParamError(f"{key} must be an object of PlantModel fields, got {value!r}")
            kw[key] = PlantModel(**_fields_from(PlantModel, value, f"{key}.", getattr(base, key)))
        else:
            kw[key] = _field_value(owner, key, value, f.default)
    return kw


def params_from_dict(d: Mapping[str, Any], law: str | None = None, *,
                     base: ControlParams | None = None) -> ControlParams:
    """The inverse of ``ControlParams.to_dict``: a field the dict does not give (also of the nested ``model``)
    keeps ``base``'s value (None: the ControlParams defaults); unknown fields and values of the wrong JSON type
    are an error. ``law`` (when given) is the law the gains fly, whatever the dict's own ``law`` says.

    Raises ``ControllerParamError`` with a one-line message naming the field.
    """
    if not isinstance(d, Mapping):
        raise ControllerParamError(f"gains must be an object of ControlParams fields, got {type(d).__name__}")
    kw = _fields_from(ControlParams, d, "", ControlParams() if base is None else base)
    if law is not None:
        kw["law"] = law
    return ControlParams(**kw)


def tunings_from_doc(doc: object) -> dict[str, ControlParams]:
    """The gains of every law (``LAW_NAMES``) from a parsed preset document; a law the document does not hold
    keeps the ``default`` gains, and so does a field a law's entry does not give. Accepted: ``{"format":
    PRESET_FORMAT, "name", "airframe", "tuned", "laws": {law: gains}}`` (``name`` and ``tuned`` are free
    metadata), ``{"laws": {law: gains}}`` and the plain ``{law: gains}``; ``gains`` as ``ControlParams.to_dict``
    writes them (Mambo frame).

    Raises ``ControllerParamError`` (one line): another ``format``, another ``airframe``, a law that is not one,
    an unknown or ill-typed gain field, gains out of range.
    """
    if not isinstance(doc, Mapping):
        raise ControllerParamError(f"a preset is a JSON object of law -> gains, got {type(doc).__name__}")
    if "format" in doc and doc["format"] != PRESET_FORMAT:
        raise ControllerParamError(f"format {doc['format']!r} is not {PRESET_FORMAT!r}, the one this version reads")
    if "laws" in doc:
        laws = doc["laws"]
        if "airframe" in doc and doc["airframe"] != PRESET_AIRFRAME:
            raise ControllerParamError(f"airframe {doc['airframe']!r}: preset gains are in the {PRESET_AIRFRAME}'s "
                                       "frame (another airframe rescales them)")
    elif "format" in doc:
        raise ControllerParamError('no "laws" object of law -> gains')
    else:
        laws = doc  # the plain {law: gains}
    if not isinstance(laws, Mapping):
        raise ControllerParamError(f'"laws" must be an object of law -> gains, got {type(laws).__name__}')
    unknown = [str(k) for k in laws if k not in LAW_NAMES]
    if unknown:
        raise ControllerParamError(f"unknown law(s) {', '.join(unknown)}; the laws are {', '.join(LAW_NAMES)}")
    out: dict[str, ControlParams] = {}
    for law in LAW_NAMES:
        if law not in laws:
            out[law] = DEFAULT_BY_LAW[law]
            continue
        try:
            out[law] = params_from_dict(laws[law], law, base=DEFAULT_BY_LAW[law])
        except ControllerParamError as exc:
            raise ControllerParamError(f"{law}: {exc}") from None
    return out
