"""Pure control math: the paper's sliding-mode laws (CSMC, TSTA, ASTRL), a PID baseline, metrics.

Imports numpy and scipy (numba, when present, only compiles the same functions).
"""

from controllers.errors import ControllerError, ControllerParamError
from controllers.law import control, control_step
from controllers.params import LAW_NAMES, ControlParams, PlantModel

__all__ = [
    "LAW_NAMES",
    "ControlParams",
    "ControllerError",
    "ControllerParamError",
    "PlantModel",
    "control",
    "control_step",
]
