"""Plant parameters: the airframe (physical constants) and the plant options, packed for the kernel.

``Plant.vector()`` gives the flat float64 vector the compiled kernel reads; the ``Q_*`` constants are
its offsets.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from controllers.params import DRAG_NAMES, PlantModel
from sim_vehicle.errors import SimParamError

WIND_MODELS: tuple[str, ...] = ("linear", "linear+quadratic", "force")

Q_M, Q_G, Q_L, Q_IX, Q_IY, Q_IZ, Q_JR = 0, 1, 2, 3, 4, 5, 6
Q_R = 7  # 6: r1..r6
Q_DRAG = 13  # rotational drag form (controllers.params.DRAG_*)
Q_B, Q_K = 14, 15  # rotor thrust and torque coefficients
Q_WMIN, Q_WMAX = 16, 17  # rotor speed limits, rad/s
Q_ROTOR_LIMITS = 18  # 1: clip rotor speeds to [omega_min, omega_max]
Q_GYRO = 19  # 1: gyroscopic term from the rotor speeds
Q_QUAD = 20  # coefficient of the quadratic wind drag 1/2 rho Cd A (kg/m), 0 = off
Q_GROUND = 21  # 1: ground contact at z = 0
Q_ROLL_ONLY = 22  # 1: only the roll DOF moves (Simulation I)
Q_LP = 23  # pitch moment arm, m (= Q_L unless the airframe's arms differ, as on the Iris)
Q_SIZE = 24


@dataclass(frozen=True, kw_only=True)
class Airframe:
    """Physical constants of one quadrotor. SI units (see ``sim_vehicle.physics.airframes.mambo``).

    ``l`` is the roll moment arm (|y| of each rotor, m); ``l_pitch`` the pitch moment arm (|x| of each
    rotor, m), None for a symmetric airframe (then ``l``). The rotors sit at (±l_pitch, ±l) in FLU.
    """

    name: str
    m: float
    g: float
    l: float  # noqa: E741
    Ix: float
    Iy: float
    Iz: float
    Jr: float
    r: tuple[float, ...]
    b: float
    k: float
    omega_min: float
    omega_max: float
    rho_air: float
    cd_area: float
    l_pitch: float | None = None

    @property
    def arm_pitch_m(self) -> float:
        """Pitch moment arm, m: ``l_pitch``, or ``l`` for a symmetric airframe."""
        return self.l if self.l_pitch is None else self.l_pitch

    @property
    def hover_thrust_n(self) -> float:
        return self.m * self.g

    def model(self, drag: str = "signed_square") -> PlantModel:
        """The controller's nominal model of this airframe."""
        return PlantModel(m=self.m, g=self.g, l=self.l, Ix=self.Ix, Iy=self.Iy, Iz=self.Iz, r=self.r,
                          drag=drag)


def _default_airframe() -> Airframe:
    from sim_vehicle.physics.airframes.mambo import MAMBO

    return MAMBO


@dataclass(frozen=True, kw_only=True)
class Plant:
    """The simulated vehicle: an airframe plus the modelling options of docs/paper.md §1 and §8.

    Attributes:
        airframe: physical constants.
        drag: rotational aerodynamic term D(·), one of ``DRAG_NAMES`` ("signed_square" default).
        wind_model: "linear" (r·v_rel), "linear+quadratic" (plus ½ρC_dA|v_rel|v_rel) or "force"
            (an external force series; the wind velocity is then ignored).
        rotor_limits: clip each rotor speed to [omega_min, omega_max] (the Parrot motor range).
        gyro: include the gyroscopic term Jr·Ω.
        ground: ground contact at z = 0 (the vehicle rests there while thrust < weight).
        roll_only: only the roll degree of freedom moves (Simulation I, docs/paper.md §5).
    """

    airframe: Airframe = field(default_factory=_default_airframe)
    drag: str = "signed_square"
    wind_model: str = "linear"
    rotor_limits: bool = True
    gyro: bool = True
    ground: bool = True
    roll_only: bool = False

    def __post_init__(self) -> None:
        if self.drag not in DRAG_NAMES:
            raise SimParamError(f"drag must be one of {DRAG_NAMES}, got {self.drag!r}")
        if self.wind_model not in WIND_MODELS:
            raise SimParamError(f"wind_model must be one of {WIND_MODELS}, got {self.wind_model!r}")

    def vector(self) -> np.ndarray:
        a = self.airframe
        q = np.zeros(Q_SIZE)
        q[Q_M], q[Q_G], q[Q_L] = a.m, a.g, a.l
        q[Q_IX], q[Q_IY], q[Q_IZ], q[Q_JR] = a.Ix, a.Iy, a.Iz, a.Jr
        q[Q_R : Q_R + 6] = a.r
        q[Q_DRAG] = DRAG_NAMES.index(self.drag)
        q[Q_B], q[Q_K] = a.b, a.k
        q[Q_WMIN], q[Q_WMAX] = a.omega_min, a.omega_max
        q[Q_ROTOR_LIMITS] = float(self.rotor_limits)
        q[Q_GYRO] = float(self.gyro)
        q[Q_QUAD] = 0.5 * a.rho_air * a.cd_area if self.wind_model == "linear+quadratic" else 0.0
        q[Q_GROUND] = float(self.ground)
        q[Q_ROLL_ONLY] = float(self.roll_only)
        q[Q_LP] = a.arm_pitch_m
        return q

    @property
    def hover_omega_rad_s(self) -> float:
        a = self.airframe
        return math.sqrt(a.m * a.g / (4.0 * a.b))
