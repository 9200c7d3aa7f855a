"""The seam between the vehicle and its plant: what ``Vehicle`` needs of the plant side (docs/architecture.md,
"Contracts between packages"). ``physics.plant.PlantSim`` has it in memory, ``hil.fc.remote_plant.RemotePlant``
under HIL.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np


class PlantLike(Protocol):
    """The plant side of the seam as the vehicle uses it.

    ``t_s``: simulation time of the state ``measure()`` returns; ``h_s``: the control period (s) that ends
    at ``t_s``'s next step; ``step(w_sq)``: apply squared rotor speeds (rad²/s², our rotor order) for one
    period; ``w_sq``: the rotor speeds² being delivered (SERVO_OUTPUT_RAW); ``x``: the state, ENU (12,);
    ``simulates_wind`` (optional, read with ``getattr``; False when absent, except for the vehicle's own
    ``PlantSim``): True when ``wind_m_s`` is the true wind and gusts can be applied.
    Only the vehicle (telemetry's ground truth, the wind commands) reads ``x`` and ``wind_m_s``; the autopilot
    gets ``measure()``.
    """

    @property
    def t_s(self) -> float: ...

    @property
    def h_s(self) -> float: ...

    @property
    def w_sq(self) -> np.ndarray: ...

    @property
    def x(self) -> np.ndarray: ...

    @property
    def wind_m_s(self) -> np.ndarray | None: ...

    def measure(self) -> np.ndarray: ...

    def step(self, w_sq_cmd: np.ndarray) -> None: ...
