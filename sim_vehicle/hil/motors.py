"""HIL_ACTUATOR_CONTROLS → squared rotor speeds: PX4's quad-X motor order onto our mixer's rotor order.

PX4 (docs/hil.md): motor 1 front-right CCW, 2 rear-left CCW, 3 front-left CW, 4 rear-right CW, thrust linear
in the control value (``THR_MDL_FAC`` = 0). Our mixer (``sim_vehicle.physics.mixer``): rotor 1 rear-left CCW,
2 rear-right CW, 3 front-right CCW, 4 front-left CW. So PX4 motor m drives our rotor ``PX4_TO_ROTOR[m - 1] +
1``, with the same position and the same spin direction, and ω² = c·ω_max² for a control value c ∈ [0, 1].
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

#: our rotor index (0-based) driven by PX4 motor index 0..3 (motor 1..4): FR→3, RL→1, FL→4, RR→2
PX4_TO_ROTOR: tuple[int, int, int, int] = (2, 0, 3, 1)
MODE_FLAG_ARMED = 128  # MAV_MODE_FLAG_SAFETY_ARMED in HIL_ACTUATOR_CONTROLS.mode


@dataclass(frozen=True)
class MotorCommand:
    """Squared rotor speeds in our rotor order (rad²/s², shape (4,)) and what was wrong with the input.

    ``refused``: a motor value was NaN or ±inf (the command is not used); ``clamped``: a finite value was
    outside [0, 1] and was clamped; ``armed``: mode bit 128.
    """

    w_sq: np.ndarray
    armed: bool
    refused: bool = False
    clamped: bool = False


def motor_command(controls: Sequence[float], mode: int, omega_max_rad_s: float) -> MotorCommand:
    """Map the first four ``controls`` (PX4 motor order, [0, 1]) to ω² (our order); disarmed → all 0."""
    armed = bool(int(mode) & MODE_FLAG_ARMED)
    c = [float(v) for v in controls[:4]]
    w_sq = np.zeros(4)
    if not all(math.isfinite(v) for v in c):
        return MotorCommand(w_sq, armed, refused=True)
    clamped = any(v < 0.0 or v > 1.0 for v in c)
    if not armed:
        return MotorCommand(w_sq, armed, clamped=clamped)
    w2max = omega_max_rad_s * omega_max_rad_s
    for i, v in enumerate(c):
        w_sq[PX4_TO_ROTOR[i]] = min(max(v, 0.0), 1.0) * w2max
    return MotorCommand(w_sq, armed, clamped=clamped)
