"""Controller parameters: one frozen dataclass, validated, packed into a flat vector for the kernel.

Channel order everywhere is the paper's ``i = 1..6`` = (x, y, z, φ, θ, ψ), 0-based here.
Input order is (U1 [N], U2 [N], U3 [N], U4 [N·m]) as in the paper's Eq. 2.

The compiled control functions take the parameters as one ``float64`` vector (``ControlParams.vector()``);
the ``P_*`` constants below are the offsets into it. They are module globals, so numba folds them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from typing import Any

import numpy as np

from controllers.errors import ControllerParamError

LAW_NAMES: tuple[str, ...] = ("csmc", "tsta", "astrl", "pid")
LAW_CSMC, LAW_TSTA, LAW_ASTRL, LAW_PID = 0, 1, 2, 3

FRAME_NAMES: tuple[str, ...] = ("accel", "actuator")
FRAME_ACCEL, FRAME_ACTUATOR = 0, 1

#: Rotational aerodynamic term D(v) of docs/paper.md §1.3.
DRAG_NAMES: tuple[str, ...] = ("signed_square", "paper_square", "linear", "none")
DRAG_SIGNED_SQUARE, DRAG_PAPER_SQUARE, DRAG_LINEAR, DRAG_NONE = 0, 1, 2, 3

# ---- vector layout (offsets into ControlParams.vector()) ----
P_LAW = 0
P_C = 1  # 6: sliding slopes c_i
P_K = 7  # 6: CSMC gains K
P_K1 = 13  # 6: super-twisting k1
P_K2 = 19  # 6: super-twisting k2
P_ALPHA = 25
P_BETA = 26
P_LMIN = 27
P_FRAME = 28  # 6: FRAME_ACCEL / FRAME_ACTUATOR per channel
P_UMIN = 34  # 4
P_UMAX = 38  # 4
P_U1_FLOOR = 44
P_TILT_MAX = 45  # rad
P_ATT_SCALE = 46  # 1 (radians) or 180/pi (degree mode of Simulation I)
P_M = 47
P_G = 48
P_L = 49
P_IX = 50
P_IY = 51
P_IZ = 52
P_R = 53  # 6: r1..r6
P_DRAG = 59
P_PID_KP = 60  # 6: x y z φ θ ψ
P_PID_KI = 66  # 6
P_PID_KD = 72  # 6
P_PID_ILIM = 78  # 6: integrator clamps (m·s for position, rad·s for attitude)
P_SIZE = 84

#: Sizes of the kernel's per-call output blocks.
N_CHANNELS = 6
N_INPUTS = 4
#: Diagnostic vector written by ``control``: σ (6), e (6), ė (6), L (6), desired attitude φ_d θ_d ψ_d (3).
D_SIGMA, D_E, D_EDOT, D_L, D_ATT = 0, 6, 12, 18, 24
D_SIZE = 27


#: Which laws read each ``ControlParams`` field (from ``smc.smc_control`` and ``pid.pid_control``, through the
#: ``P_*`` offsets each reads; ``tests/controllers/test_law_fields.py`` checks it against the code). ``law``
#: selects the law; ``l_min`` None means α, which only ASTRL's L(σ) reads. PID reads ``model``'s m, g, l, Ix,
#: Iy, Iz but not its r or drag (``MODEL_FIELD_LAWS``).
_SMC = ("csmc", "tsta", "astrl")
FIELD_LAWS: dict[str, tuple[str, ...]] = {
    "law": LAW_NAMES,
    "c": _SMC,
    "k": ("csmc",),
    "k1": ("tsta", "astrl"),
    "k2": ("tsta", "astrl"),
    "alpha": ("astrl",),
    "beta": ("astrl",),
    "l_min": ("astrl",),
    "frame": _SMC,
    "u_min": LAW_NAMES,
    "u_max": LAW_NAMES,
    "u1_floor": LAW_NAMES,
    "tilt_max_rad": LAW_NAMES,
    "degrees": _SMC,
    "model": LAW_NAMES,
    "pid_kp": ("pid",),
    "pid_ki": ("pid",),
    "pid_kd": ("pid",),
    "pid_ilim": ("pid",),
}
#: The same for the fields of ``PlantModel`` (``ControlParams.model``).
MODEL_FIELD_LAWS: dict[str, tuple[str, ...]] = {
    "m": LAW_NAMES, "g": LAW_NAMES, "l": LAW_NAMES, "Ix": LAW_NAMES, "Iy": LAW_NAMES, "Iz": LAW_NAMES,
    "r": _SMC, "drag": _SMC,
}


def laws_using(field_name: str) -> tuple[str, ...]:
    """The laws whose control reads the ``ControlParams`` field ``field_name`` (``FIELD_LAWS``); raises
    ``KeyError`` for a name that is not a field."""
    return FIELD_LAWS[field_name]


def _six(value: Any, name: str) -> tuple[float, ...]:
    arr = np.broadcast_to(np.asarray(value, dtype=float), (6,))
    return tuple(float(v) for v in arr)


def _check_finite(name: str, values: tuple[float, ...]) -> None:
    for v in values:
        if not math.isfinite(v):
            raise ControllerParamError(f"{name} must be finite, got {values}")


def _check_positive(name: str, values: tuple[float, ...], allow_zero: bool = False) -> None:
    _check_finite(name, values)
    for v in values:
        if v < 0.0 or (v == 0.0 and not allow_zero):
            bound = ">= 0" if allow_zero else "> 0"
            low = "[0" if allow_zero else "(0"
            raise ControllerParamError(f"{name} must be {bound} (allowed range {low}, inf)), got {values}")


@dataclass(frozen=True, kw_only=True)
class PlantModel:
    """The controller's nominal model of the vehicle (docs/paper.md §1.5, Table 1). SI units."""

    m: float = 0.0630  # kg
    g: float = 9.8066  # m/s^2
    l: float = 0.0624  # m, centre to rotor  # noqa: E741
    Ix: float = 0.0583e-3  # kg m^2
    Iy: float = 0.0717e-3  # kg m^2
    Iz: float = 0.1000e-3  # kg m^2
    r: tuple[float, ...] = (0.01,) * 6  # r1..r3 rotational, r4..r6 translational (N s/m)
    drag: str = "signed_square"  # D(v) form, DRAG_NAMES

    def __post_init__(self) -> None:
        object.__setattr__(self, "r", _six(self.r, "r"))
        for name in ("m", "g", "l", "Ix", "Iy", "Iz"):
            _check_positive(name, (getattr(self, name),))
        _check_positive("r", self.r, allow_zero=True)
        if self.drag not in DRAG_NAMES:
            raise ControllerParamError(f"drag must be one of {DRAG_NAMES}, got {self.drag!r}")


@dataclass(frozen=True, kw_only=True)
class ControlParams:
    """Everything one control law needs, for all six channels.

    Attributes:
        law: "csmc", "tsta", "astrl" or "pid".
        c: sliding slopes c_i > 0 (1/s), shape (6,).
        k: CSMC gains K (frame units), shape (6,).
        k1, k2: super-twisting gains (frame units), shape (6,).
        alpha: ASTRL α in (0, 1). beta: ASTRL β > 0. l_min: lower clamp of L(σ), in (0, 1].
        frame: per channel "accel" (R added before G⁻¹) or "actuator" (R in input units), docs/paper.md §2.4.
        u_min, u_max: input saturation for (U1 N, U2 N, U3 N, U4 N·m).
        u1_floor: U1 used in the virtual-attitude division is at least this (N).
        tilt_max_rad: clip of φ_d, θ_d (rad).
        degrees: attitude errors, surfaces and gains in degrees (Simulation I, docs/paper.md §5).
        model: the nominal plant model used by the equivalent control.
        pid_kp, pid_ki, pid_kd, pid_ilim: the PID baseline's gains (position: 1/s², 1/s³, 1/s; attitude:
            the same per rad, applied as angular accelerations) and integrator clamps.
    """

    law: str = "astrl"
    c: tuple[float, ...] = (1.0,) * 6
    k: tuple[float, ...] = (1.0,) * 6
    k1: tuple[float, ...] = (1.0,) * 6
    k2: tuple[float, ...] = (1.0,) * 6
    alpha: float = 0.5
    beta: float = 0.5
    l_min: float | None = None  # None: = alpha (no effect, docs/paper.md §2.3)
    frame: tuple[str, ...] = ("accel",) * 6
    u_min: tuple[float, ...] = (0.0, -0.2, -0.2, -0.05)
    u_max: tuple[float, ...] = (2.0, 0.2, 0.2, 0.05)
    u1_floor: float | None = None  # None: 0.1 m g
    tilt_max_rad: float = math.pi / 2
    degrees: bool = False
    model: PlantModel = field(default_factory=PlantModel)
    pid_kp: tuple[float, ...] = (4.0, 4.0, 6.0, 250.0, 250.0, 40.0)
    pid_ki: tuple[float, ...] = (3.0, 3.0, 2.0, 0.0, 0.0, 0.0)
    pid_kd: tuple[float, ...] = (5.0, 5.0, 4.0, 20.0, 20.0, 10.0)
    pid_ilim: tuple[float, ...] = (0.5, 0.5, 2.0, 0.5, 0.5, 0.5)

    def __post_init__(self) -> None:
        if self.law not in LAW_NAMES:
            raise ControllerParamError(f"law must be one of {LAW_NAMES}, got {self.law!r}")
        for name in ("c", "k", "k1", "k2", "pid_kp", "pid_ki", "pid_kd", "pid_ilim"):
            object.__setattr__(self, name, _six(getattr(self, name), name))
        _check_positive("c (sliding slope)", self.c)
        _check_positive("k (CSMC gain)", self.k)
        _check_positive("k1 (super-twisting gain)", self.k1)
        _check_positive("k2 (super-twisting gain)", self.k2)
        for name in ("pid_kp", "pid_ki", "pid_kd", "pid_ilim"):
            _check_positive(name, getattr(self, name), allow_zero=True)
        if not (math.isfinite(self.alpha) and 0.0 < self.alpha < 1.0):
            raise ControllerParamError(f"alpha must be in the open interval (0, 1), got {self.alpha}")
        if not (math.isfinite(self.beta) and self.beta > 0.0):
            raise ControllerParamError(f"beta must be > 0 (allowed range (0, inf)), got {self.beta}")
        if self.l_min is not None and not (math.isfinite(self.l_min) and 0.0 < self.l_min <= 1.0):
            raise ControllerParamError(f"l_min must be in (0, 1], got {self.l_min}")
        frame = tuple(np.broadcast_to(np.asarray(self.frame, dtype=object), (6,)))
        for f in frame:
            if f not in FRAME_NAMES:
                raise ControllerParamError(f"frame entries must be one of {FRAME_NAMES}, got {f!r}")
        object.__setattr__(self, "frame", tuple(str(f) for f in frame))
        u_min = tuple(float(v) for v in self.u_min)
        u_max = tuple(float(v) for v in self.u_max)
        if len(u_min) != 4 or len(u_max) != 4:
            raise ControllerParamError("u_min and u_max need 4 entries (U1..U4)")
        _check_finite("u_min", u_min)
        _check_finite("u_max", u_max)
        if any(lo >= hi for lo, hi in zip(u_min, u_max, strict=True)):
            raise ControllerParamError(f"u_min must be below u_max for every input, got {u_min} / {u_max}")
        object.__setattr__(self, "u_min", u_min)
        object.__setattr__(self, "u_max", u_max)
        if self.u1_floor is not None and not (math.isfinite(self.u1_floor) and self.u1_floor > 0.0):
            raise ControllerParamError(f"u1_floor must be > 0 N (allowed range (0, inf)), got {self.u1_floor}")
        if not (math.isfinite(self.tilt_max_rad) and 0.0 < self.tilt_max_rad <= math.pi / 2):
            raise ControllerParamError(f"tilt_max_rad must be in (0, pi/2], got {self.tilt_max_rad}")

    @property
    def law_id(self) -> int:
        return LAW_NAMES.index(self.law)

    def with_law(self, law: str) -> ControlParams:
        """The same tuning driven by another law."""
        return replace(self, law=law)

    def vector(self) -> np.ndarray:
        """Pack into the flat float64 vector of shape (P_SIZE,) that the compiled kernel reads."""
        m = self.model
        p = np.zeros(P_SIZE)
        p[P_LAW] = self.law_id
        p[P_C : P_C + 6] = self.c
        p[P_K : P_K + 6] = self.k
        p[P_K1 : P_K1 + 6] = self.k1
        p[P_K2 : P_K2 + 6] = self.k2
        p[P_ALPHA] = self.alpha
        p[P_BETA] = self.beta
        p[P_LMIN] = self.alpha if self.l_min is None else self.l_min
        p[P_FRAME : P_FRAME + 6] = [FRAME_NAMES.index(f) for f in self.frame]
        p[P_UMIN : P_UMIN + 4] = self.u_min
        p[P_UMAX : P_UMAX + 4] = self.u_max
        p[P_U1_FLOOR] = 0.1 * m.m * m.g if self.u1_floor is None else self.u1_floor
        p[P_TILT_MAX] = self.tilt_max_rad
        p[P_ATT_SCALE] = 180.0 / math.pi if self.degrees else 1.0
        p[P_M], p[P_G], p[P_L] = m.m, m.g, m.l
        p[P_IX], p[P_IY], p[P_IZ] = m.Ix, m.Iy, m.Iz
        p[P_R : P_R + 6] = m.r
        p[P_DRAG] = DRAG_NAMES.index(m.drag)
        p[P_PID_KP : P_PID_KP + 6] = self.pid_kp
        p[P_PID_KI : P_PID_KI + 6] = self.pid_ki
        p[P_PID_KD : P_PID_KD + 6] = self.pid_kd
        p[P_PID_ILIM : P_PID_ILIM + 6] = self.pid_ilim
        return p

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON view (tuples as lists, the model nested)."""
        out: dict[str, Any] = {}
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, PlantModel):
                v = {g.name: (list(x) if isinstance(x := getattr(v, g.name), tuple) else x) for g in fields(v)}
            elif isinstance(v, tuple):
                v = list(v)
            out[f.name] = v
        return out


assert set(FIELD_LAWS) == {f.name for f in fields(ControlParams)}
assert set(MODEL_FIELD_LAWS) == {f.name for f in fields(PlantModel)}
